//! Import of the authors' `calib.npy`: a NumPy `.npy` file holding a pickled dict
//! `{camera: {"int": 3x3, "dist_coeff": 5, "ext": 4x4 base->camera}}`.
//!
//! This is a small, safe pickle reader: it interprets the opcodes NumPy and `pickle` emit for
//! dicts, lists, tuples, numbers, strings and `numpy` arrays (`_reconstruct` + `BUILD`), and
//! never calls anything: globals are only names. Anything else is an error naming the opcode
//! and offset. Camera keys: strings are kept (`"cam_1"`); integers `n` become `camera_<n>`.

use std::path::Path;

use feelforce_schemas::isometry_from_row_major;
use nalgebra::{Isometry3, Matrix3};

use feelforce_pickle::{Value, ndarray, unpickle};

use crate::{Calibration, GeometryError, PinholeCamera, Result};

fn object_array_item(v: &Value) -> std::result::Result<&Value, String> {
    let Value::Object {
        state: Some(state), ..
    } = v
    else {
        return Err("the .npy payload is not an object array".into());
    };
    let Value::Tuple(st) = &**state else {
        return Err("bad object array".into());
    };
    match st.get(4) {
        Some(Value::List(items)) if items.len() == 1 => Ok(&items[0]),
        _ => Err("expected a 0-d object array holding one dict (np.save of a dict)".into()),
    }
}

fn parse_npy(bytes: &[u8]) -> std::result::Result<Value, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = bytes
        .get(start..start + hlen)
        .ok_or("truncated .npy header")?;
    let header = String::from_utf8_lossy(header);
    if !header.contains("'|O'") {
        return Err(format!(
            "the array is not a pickled object (header {})",
            header.trim()
        ));
    }
    unpickle(&bytes[start + hlen..])
}

fn matrix(
    v: Option<&Value>,
    name: &str,
    rows: usize,
    cols: usize,
) -> std::result::Result<Vec<f64>, String> {
    let v = v.ok_or(format!("missing `{name}`"))?;
    let (shape, vals) = ndarray(v).map_err(|e| format!("`{name}`: {e}"))?;
    if vals.len() != rows * cols {
        return Err(format!(
            "`{name}` has shape {shape:?}, expected {rows}x{cols}"
        ));
    }
    Ok(vals)
}

/// Reads the authors' `calib.npy` (image size is not in the file: pass it, 640x480 for the
/// RealSense colour stream they use).
pub fn import_calib_npy(path: &Path, width: u32, height: u32) -> Result<Calibration> {
    let bad = |reason: String| GeometryError::Calibration {
        path: path.display().to_string(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    let root = parse_npy(&bytes).map_err(&bad)?;
    let dict = object_array_item(&root).map_err(&bad)?;
    let Value::Dict(cams) = dict else {
        return Err(bad("the pickled object is not a dict".into()));
    };
    let mut cameras = std::collections::BTreeMap::new();
    for (key, entry) in cams {
        let id = match key {
            Value::Str(s) => s.clone(),
            Value::Int(n) => format!("camera_{n}"),
            other => {
                return Err(bad(format!(
                    "camera key {other:?} is neither a string nor an integer"
                )));
            }
        };
        let Value::Dict(fields) = entry else {
            return Err(bad(format!("camera `{id}` is not a dict")));
        };
        let get = |k: &str| {
            fields
                .iter()
                .find(|(f, _)| *f == Value::Str(k.into()))
                .map(|(_, v)| v)
        };
        let ctx = |e: String| bad(format!("camera `{id}`: {e}"));
        let k = matrix(get("int"), "int", 3, 3).map_err(ctx)?;
        let ext = matrix(get("ext"), "ext", 4, 4).map_err(ctx)?;
        let dist = match get("dist_coeff") {
            Some(v) => ndarray(v).map_err(|e| ctx(format!("`dist_coeff`: {e}")))?.1,
            None => Vec::new(),
        };
        let base_from_camera: Isometry3<f64> =
            isometry_from_row_major(&ext).map_err(|e| ctx(format!("`ext`: {e}")))?;
        let cam = PinholeCamera::new(
            id.clone(),
            width,
            height,
            Matrix3::from_row_slice(&k),
            &dist,
            base_from_camera,
        )
        .map_err(|e| ctx(e.to_string()))?;
        cameras.insert(id, cam);
    }
    if cameras.is_empty() {
        return Err(bad("no cameras in the dict".into()));
    }
    Ok(Calibration {
        frame_id: "base".into(),
        cameras,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_never_panics() {
        let mut s = 0x9e37_79b9_u64;
        for len in [0usize, 5, 10, 64, 300, 2000] {
            let mut b = b"\x93NUMPY\x01\x00\x10\x00{'descr': '|O'}".to_vec();
            for _ in 0..len {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                b.push(s as u8);
            }
            let _ = parse_npy(&b);
            let _ = unpickle(&b[10..]);
        }
        assert!(parse_npy(b"hello").is_err());
    }
}
