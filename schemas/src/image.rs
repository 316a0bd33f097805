//! Camera images.
//!
//! Payload: a flat `UInt8` array of pixel bytes (row-major, interleaved channels, no padding) or
//! of a JPEG file. This is the dora-hub image convention, so dora-hub's plot/camera nodes
//! interoperate. Metadata: `encoding`, `width`, `height`, plus the header (`frame_id` = camera id).

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, UInt8Array};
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
    /// Pixel bytes (raw) or the JPEG file.
    pub data: Vec<u8>,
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
        let meta = self.checked_meta()?;
        Ok((Arc::new(UInt8Array::from(self.data.clone())), meta))
    }

    fn into_arrow(self) -> Result<(ArrayRef, Meta)> {
        let meta = self.checked_meta()?;
        // the pixel buffer becomes the Arrow buffer: no copy
        Ok((Arc::new(UInt8Array::from(self.data)), meta))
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
            data: bytes.values().to_vec(),
        };
        img.check_size(img.data.len())?;
        Ok(img)
    }
}
