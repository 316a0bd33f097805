//! Camera images.
//!
//! Payload: a flat `UInt8` array of pixel bytes (row-major, interleaved channels, no padding) or
//! of a JPEG file. This is the dora-hub image convention, so dora-hub's plot/camera nodes
//! interoperate. Metadata: `encoding`, `width`, `height`, plus the header (`frame_id` = camera id).

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, UInt8Array};
use arrow::buffer::{Buffer, ScalarBuffer};
use arrow::datatypes::DataType;

use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// Pixel encoding of an [`Image`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageEncoding {
    /// 3 bytes per pixel, blue first (OpenCV's native order).
    Bgr8,
    /// 3 bytes per pixel, red first.
    Rgb8,
    /// 1 byte per pixel.
    Mono8,
    /// A complete JPEG file; `width`/`height` give the decoded size.
    Jpeg,
}

impl ImageEncoding {
    /// The metadata string (`bgr8`, `rgb8`, `mono8`, `jpeg`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Bgr8 => "bgr8",
            Self::Rgb8 => "rgb8",
            Self::Mono8 => "mono8",
            Self::Jpeg => "jpeg",
        }
    }

    /// Parses the metadata string; `None` for an unknown encoding.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "bgr8" => Self::Bgr8,
            "rgb8" => Self::Rgb8,
            "mono8" => Self::Mono8,
            "jpeg" | "jpg" => Self::Jpeg,
            _ => return None,
        })
    }

    /// Bytes per pixel of a raw encoding; `None` for JPEG.
    pub fn bytes_per_pixel(self) -> Option<usize> {
        match self {
            Self::Bgr8 | Self::Rgb8 => Some(3),
            Self::Mono8 => Some(1),
            Self::Jpeg => None,
        }
    }
}

/// An image's bytes: a shared, immutable Arrow buffer. Cloning it, encoding it into an Arrow
/// array and decoding it from one share the bytes (no copy); a `Vec<u8>` becomes one without a
/// copy too. It reads as a `&[u8]`.
#[derive(Clone, PartialEq, Eq, Default)]
pub struct Pixels(Buffer);

impl Pixels {
    /// The bytes' address (for tests that check that a path shares rather than copies).
    pub fn as_ptr(&self) -> *const u8 {
        self.0.as_ptr()
    }

    /// The Arrow buffer.
    pub fn buffer(&self) -> &Buffer {
        &self.0
    }

    /// The bytes as a vector: without a copy when this is their only owner and they were
    /// allocated by a `Vec` (then the vector can be changed in place), else a copy.
    pub fn into_vec(self) -> Vec<u8> {
        self.0
            .into_vec::<u8>()
            .unwrap_or_else(|b| b.as_slice().to_vec())
    }
}

impl std::ops::Deref for Pixels {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        self.0.as_slice()
    }
}

impl AsRef<[u8]> for Pixels {
    fn as_ref(&self) -> &[u8] {
        self.0.as_slice()
    }
}

impl From<Vec<u8>> for Pixels {
    /// The vector's allocation becomes the buffer: no copy.
    fn from(v: Vec<u8>) -> Self {
        Self(Buffer::from_vec(v))
    }
}

impl FromIterator<u8> for Pixels {
    fn from_iter<I: IntoIterator<Item = u8>>(iter: I) -> Self {
        Vec::from_iter(iter).into()
    }
}

impl From<&[u8]> for Pixels {
    /// A copy of the bytes.
    fn from(v: &[u8]) -> Self {
        Self(Buffer::from(v))
    }
}

impl From<Buffer> for Pixels {
    fn from(b: Buffer) -> Self {
        Self(b)
    }
}

impl std::fmt::Debug for Pixels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Pixels({} bytes)", self.0.len())
    }
}

/// One camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Capture stamp, camera id in `frame_id`, frame counter in `seq`.
    pub header: Header,
    /// Pixel layout.
    pub encoding: ImageEncoding,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixel bytes (raw) or the JPEG file, shared (see [`Pixels`]).
    pub data: Pixels,
}

impl Image {
    /// The metadata of a valid image.
    fn checked_meta(&self) -> Result<Meta> {
        self.check_size(self.data.len())?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::ENCODING.into(),
            MetaValue::Str(self.encoding.as_str().into()),
        );
        meta.insert(keys::WIDTH.into(), MetaValue::Int(self.width.into()));
        meta.insert(keys::HEIGHT.into(), MetaValue::Int(self.height.into()));
        Ok(meta)
    }

    fn check_size(&self, len: usize) -> Result<()> {
        if let Some(bpp) = self.encoding.bytes_per_pixel() {
            let expected = self.width as usize * self.height as usize * bpp;
            if len != expected {
                return Err(SchemaError::WrongShape {
                    kind: Self::KIND,
                    field: "data",
                    expected: format!(
                        "{expected} bytes ({}x{}x{bpp} {})",
                        self.width,
                        self.height,
                        self.encoding.as_str()
                    ),
                    actual: len,
                });
            }
        } else if len < 4 || self.data.get(..2) != Some(&[0xFF, 0xD8]) {
            return Err(SchemaError::BadValue {
                kind: Self::KIND,
                field: "data",
                row: 0,
                reason: "not a JPEG file (no SOI marker FF D8)".into(),
            });
        }
        Ok(())
    }
}

impl ArrowMessage for Image {
    const KIND: &'static str = "image";

    fn data_type() -> DataType {
        DataType::UInt8
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        // the array shares the pixel buffer: no copy
        self.clone().into_arrow()
    }

    fn into_arrow(self) -> Result<(ArrayRef, Meta)> {
        let meta = self.checked_meta()?;
        // the pixel buffer becomes the Arrow buffer: no copy
        let values = ScalarBuffer::<u8>::from(self.data.0);
        Ok((Arc::new(UInt8Array::new(values, None)), meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let Some(bytes) = array.as_any().downcast_ref::<UInt8Array>() else {
            return Err(SchemaError::WrongType {
                kind: Self::KIND,
                expected: "UInt8".into(),
                actual: array.data_type().clone(),
            });
        };
        let enc = r.str(keys::ENCODING)?;
        let encoding = ImageEncoding::parse(enc).ok_or_else(|| {
            r.bad(
                keys::ENCODING,
                format!("unknown encoding `{enc}` (expected bgr8, rgb8, mono8 or jpeg)"),
            )
        })?;
        let img = Image {
            header: r.header()?,
            encoding,
            width: r.u32(keys::WIDTH)?,
            height: r.u32(keys::HEIGHT)?,
            // the array's buffer, shared (a slice of it when the array is one): no copy
            data: Pixels(bytes.values().inner().clone()),
        };
        img.check_size(img.data.len())?;
        Ok(img)
    }
}
