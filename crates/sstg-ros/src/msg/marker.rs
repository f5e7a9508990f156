use super::{ColorRgba, CompressedImage, Duration, Header, Message, Point, Pose, SchemaPart, Vector3};
use crate::cdr::{Reader, Writer};
use crate::error::Result;

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UvCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

impl Message for UvCoordinate {
    const TYPE: &'static str = "visualization_msgs/msg/UVCoordinate";
    const SCHEMA: SchemaPart =
        SchemaPart { name: "visualization_msgs/UVCoordinate", definition: "float32 u\nfloat32 v\n", deps: &[] };
    fn write(&self, w: &mut Writer) {
        w.f32(self.u);
        w.f32(self.v);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { u: r.f32()?, v: r.f32()? })
    }
}

/// `visualization_msgs/msg/MeshFile`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MeshFile {
    /// File name.
    pub filename: String,
    /// File bytes.
    pub data: Vec<u8>,
}

impl Message for MeshFile {
    const TYPE: &'static str = "visualization_msgs/msg/MeshFile";
    const SCHEMA: SchemaPart =
        SchemaPart { name: "visualization_msgs/MeshFile", definition: "string filename\nuint8[] data\n", deps: &[] };
    fn write(&self, w: &mut Writer) {
        w.string(&self.filename);
        w.bytes(&self.data);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Self { filename: r.string()?, data: r.bytes()? })
    }
}

/// `visualization_msgs/msg/Marker` (the same fields in Humble and Jazzy).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Marker {
    /// Header.
    pub header: Header,
    /// Namespace.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// [`Marker::ARROW`], [`Marker::SPHERE`], [`Marker::LINE_STRIP`], [`Marker::TEXT_VIEW_FACING`], ...
    pub kind: i32,
    /// [`Marker::ADD`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose.
    pub pose: Pose,
    /// Scale.
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRgba,
    /// Lifetime (0 = forever).
    pub lifetime: Duration,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// Points (line strips, lists).
    pub points: Vec<Point>,
    /// Per-point colours.
    pub colors: Vec<ColorRgba>,
    /// Texture resource.
    pub texture_resource: String,
    /// Texture.
    pub texture: CompressedImage,
    /// Texture coordinates.
    pub uv_coordinates: Vec<UvCoordinate>,
    /// Text (text markers).
    pub text: String,
    /// Mesh resource.
    pub mesh_resource: String,
    /// Mesh file.
    pub mesh_file: MeshFile,
    /// Use the mesh's materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// An arrow.
    pub const ARROW: i32 = 0;
    /// A sphere.
    pub const SPHERE: i32 = 2;
    /// A cylinder.
    pub const CYLINDER: i32 = 3;
    /// A line strip.
    pub const LINE_STRIP: i32 = 4;
    /// Text facing the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// Add or modify.
    pub const ADD: i32 = 0;
    /// Delete every marker.
    pub const DELETEALL: i32 = 3;
}

const MARKER_DEFINITION: &str = "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\n\
int32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n\
geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n\
sensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\nstring text\n\
string mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n";

impl Message for Marker {
    const TYPE: &'static str = "visualization_msgs/msg/Marker";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "visualization_msgs/Marker",
        definition: MARKER_DEFINITION,
        deps: &[
            &Header::SCHEMA,
            &Pose::SCHEMA,
            &Vector3::SCHEMA,
            &ColorRgba::SCHEMA,
            &Duration::SCHEMA,
            &Point::SCHEMA,
            &CompressedImage::SCHEMA,
            &UvCoordinate::SCHEMA,
            &MeshFile::SCHEMA,
        ],
    };
    fn write(&self, w: &mut Writer) {
        self.header.write(w);
        w.string(&self.ns);
        w.i32(self.id);
        w.i32(self.kind);
        w.i32(self.action);
        self.pose.write(w);
        self.scale.write(w);
        self.color.write(w);
        self.lifetime.write(w);
        w.bool(self.frame_locked);
        w.count(self.points.len());
        for p in &self.points {
            p.write(w);
        }
        w.count(self.colors.len());
        for c in &self.colors {
            c.write(w);
        }
        w.string(&self.texture_resource);
        self.texture.write(w);
        w.count(self.uv_coordinates.len());
        for uv in &self.uv_coordinates {
            uv.write(w);
        }
        w.string(&self.text);
        w.string(&self.mesh_resource);
        self.mesh_file.write(w);
        w.bool(self.mesh_use_embedded_materials);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let header = Header::read(r)?;
        let ns = r.string()?;
        let (id, kind, action) = (r.i32()?, r.i32()?, r.i32()?);
        let pose = Pose::read(r)?;
        let scale = Vector3::read(r)?;
        let color = ColorRgba::read(r)?;
        let lifetime = Duration::read(r)?;
        let frame_locked = r.bool()?;
        let n = r.count()?;
        let points = (0..n).map(|_| Point::read(r)).collect::<Result<_>>()?;
        let n = r.count()?;
        let colors = (0..n).map(|_| ColorRgba::read(r)).collect::<Result<_>>()?;
        let texture_resource = r.string()?;
        let texture = CompressedImage::read(r)?;
        let n = r.count()?;
        let uv_coordinates = (0..n).map(|_| UvCoordinate::read(r)).collect::<Result<_>>()?;
        Ok(Self {
            header,
            ns,
            id,
            kind,
            action,
            pose,
            scale,
            color,
            lifetime,
            frame_locked,
            points,
            colors,
            texture_resource,
            texture,
            uv_coordinates,
            text: r.string()?,
            mesh_resource: r.string()?,
            mesh_file: MeshFile::read(r)?,
            mesh_use_embedded_materials: r.bool()?,
        })
    }
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MarkerArray {
    /// Markers.
    pub markers: Vec<Marker>,
}

impl Message for MarkerArray {
    const TYPE: &'static str = "visualization_msgs/msg/MarkerArray";
    const SCHEMA: SchemaPart = SchemaPart {
        name: "visualization_msgs/MarkerArray",
        definition: "visualization_msgs/Marker[] markers\n",
        deps: &[&Marker::SCHEMA],
    };
    fn write(&self, w: &mut Writer) {
        w.count(self.markers.len());
        for m in &self.markers {
            m.write(w);
        }
    }
    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let n = r.count()?;
        Ok(Self { markers: (0..n).map(|_| Marker::read(r)).collect::<Result<_>>()? })
    }
}
