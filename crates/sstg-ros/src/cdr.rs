//! Plain CDR (XCDR1), little-endian, as ROS 2's default middleware writes it.
//!
//! A payload starts with the encapsulation header `00 01 00 00`; every primitive is aligned to its own size
//! counted from the first byte after the header; strings are a `u32` length including the NUL, the bytes and
//! the NUL; sequences are a `u32` count then the elements; fixed arrays have no count; no trailing padding.

use crate::error::{Error, Result};

/// The CDR little-endian encapsulation header.
pub const HEADER: [u8; 4] = [0, 1, 0, 0];

/// Builds one CDR payload.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    /// A payload holding only the encapsulation header.
    pub fn new() -> Self {
        Self { buf: HEADER.to_vec() }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint8`, `byte`, `char` or `bool`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// An `int8`.
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A `uint8[]` (or `int8[]` reinterpreted).
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    /// A `float64[]`.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }
    /// A sequence count.
    pub fn count(&mut self, n: usize) {
        self.u32(n as u32);
    }
    /// The finished payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR payload.
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    type_name: &'static str,
}

impl<'a> Reader<'a> {
    /// Checks the encapsulation header (little-endian CDR only).
    pub fn new(buf: &'a [u8], type_name: &'static str) -> Result<Self> {
        let r = Self { buf, pos: 4, type_name };
        match buf.get(..4) {
            Some([0, 1, _, _]) => Ok(r),
            Some(h) => Err(r.err(format!("encapsulation {h:02x?} is not little-endian plain CDR (00 01)"))),
            None => Err(r.err("payload shorter than the 4-byte header".into())),
        }
    }

    fn err(&self, problem: String) -> Error {
        Error::Cdr { type_name: self.type_name, problem, offset: self.pos }
    }

    fn align(&mut self, n: usize) {
        while !(self.pos - 4).is_multiple_of(n) {
            self.pos += 1;
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|e| *e <= self.buf.len());
        let Some(end) = end else {
            return Err(self.err(format!("needs {n} more bytes, {} left", self.buf.len().saturating_sub(self.pos))));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    /// A `uint8`.
    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    /// An `int8`.
    pub fn i8(&mut self) -> Result<i8> {
        Ok(self.take(1)?[0] as i8)
    }
    /// A `bool`.
    pub fn bool(&mut self) -> Result<bool> {
        Ok(self.u8()? != 0)
    }
    /// A `uint32`.
    pub fn u32(&mut self) -> Result<u32> {
        self.align(4);
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// An `int32`.
    pub fn i32(&mut self) -> Result<i32> {
        Ok(self.u32()? as i32)
    }
    /// A `float32`.
    pub fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_bits(self.u32()?))
    }
    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64> {
        self.align(8);
        let b = self.take(8)?;
        Ok(f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }
    /// A `string` (length 0 is accepted as empty, as some writers emit it).
    pub fn string(&mut self) -> Result<String> {
        let n = self.u32()? as usize;
        if n == 0 {
            return Ok(String::new());
        }
        let b = self.take(n)?;
        let text = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(text.to_vec()).map_err(|_| self.err("string is not UTF-8".into()))
    }
    /// A `uint8[]`.
    pub fn bytes(&mut self) -> Result<Vec<u8>> {
        let n = self.u32()? as usize;
        Ok(self.take(n)?.to_vec())
    }
    /// A `float64[]`.
    pub fn f64_seq(&mut self) -> Result<Vec<f64>> {
        let n = self.count()?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// A sequence count, checked against the bytes left.
    pub fn count(&mut self) -> Result<usize> {
        let n = self.u32()? as usize;
        if n > self.buf.len() {
            return Err(self.err(format!("sequence of {n} elements cannot fit in {} bytes", self.buf.len())));
        }
        Ok(n)
    }
}
