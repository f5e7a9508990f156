use super::{Header, Message, RegionOfInterest, SchemaPart};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, …
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3×3.
    pub k: [f64; 9],
    /// Rectification, row-major 3×3.
    pub r: [f64; 9],
    /// Projection, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

impl Message for CameraInfo {
    const TYPE: &'static str = "sensor_msgs/msg/CameraInfo";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "sensor_msgs/CameraInfo",
        definition: "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\n\
                     float64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n",
        deps: &[&Header::SCHEMA, &RegionOfInterest::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64_seq(&self.d);
        for v in self.k.iter().chain(&self.r).chain(&self.p) {
            w.f64(*v);
        }
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        self.roi.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let header = Header::read(r)?;
        let (height, width, distortion_model, d) = (r.u32()?, r.u32()?, r.string()?, r.f64_seq()?);
        let mut k = [0.0; 9];
        let mut rr = [0.0; 9];
        let mut p = [0.0; 12];
        for v in k.iter_mut().chain(rr.iter_mut()).chain(p.iter_mut()) {
            *v = r.f64()?;
        }
        Ok(Self {
            header,
            height,
            width,
            distortion_model,
            d,
            k,
            r: rr,
            p,
            binning_x: r.u32()?,
            binning_y: r.u32()?,
            roi: RegionOfInterest::read(r)?,
        })
    }
}
