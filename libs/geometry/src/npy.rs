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

/// Largest `.npy` header read (NumPy's own reader refuses more than 10 000 bytes unless told).
pub(crate) const MAX_HEADER: usize = 10_000;
/// Largest `calib.npy` read: the authors' files are about a kilobyte; more is not a
/// calibration and is not read into memory.
pub(crate) const MAX_FILE: u64 = 16 << 20;

/// The fields of a `.npy` header (`{'descr': '|O', 'fortran_order': False, 'shape': (), }`).
#[derive(Debug, PartialEq)]
struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

/// Parses the header's Python dict literal: exactly the three keys NumPy writes, string,
/// bool and tuple-of-integers values. Errors say what was expected.
fn parse_header(text: &str) -> std::result::Result<Header, String> {
    let mut rest = text.trim_end_matches(['\n', ' ', '\0']).trim_start();
    let eat = |rest: &mut &str, tok: &str| -> bool {
        let r = rest.trim_start();
        match r.strip_prefix(tok) {
            Some(after) => {
                *rest = after;
                true
            }
            None => false,
        }
    };
    let quoted = |rest: &mut &str| -> Option<String> {
        let r = rest.trim_start();
        let q = r.chars().next().filter(|c| *c == '\'' || *c == '"')?;
        let end = r[1..].find(q)?;
        let s = r[1..1 + end].to_owned();
        *rest = &r[end + 2..];
        Some(s)
    };
    if !eat(&mut rest, "{") {
        return Err("the header is not a dict".into());
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        if eat(&mut rest, "}") {
            break;
        }
        let key = quoted(&mut rest).ok_or("expected a quoted key in the header")?;
        if !eat(&mut rest, ":") {
            return Err(format!("expected `:` after the header key `{key}`"));
        }
        match key.as_str() {
            "descr" if descr.is_none() => {
                descr = Some(quoted(&mut rest).ok_or("`descr` is not a string")?);
            }
            "fortran_order" if fortran.is_none() => {
                fortran = Some(if eat(&mut rest, "True") {
                    true
                } else if eat(&mut rest, "False") {
                    false
                } else {
                    return Err("`fortran_order` is neither True nor False".into());
                });
            }
            "shape" if shape.is_none() => {
                if !eat(&mut rest, "(") {
                    return Err("`shape` is not a tuple".into());
                }
                let mut dims = Vec::new();
                while !eat(&mut rest, ")") {
                    let r = rest.trim_start();
                    let n = r.bytes().take_while(u8::is_ascii_digit).count();
                    let dim: usize = r[..n].parse().map_err(|_| {
                        format!(
                            "`shape` holds `{}`, not a dimension",
                            r.chars().take(20).collect::<String>()
                        )
                    })?;
                    // a dict literal's length is bounded by the header's, so dims is too
                    dims.push(dim);
                    rest = &r[n..];
                    if !eat(&mut rest, ",") && !rest.trim_start().starts_with(')') {
                        return Err("`shape` is not a tuple of integers".into());
                    }
                }
                shape = Some(dims);
            }
            "descr" | "fortran_order" | "shape" => {
                return Err(format!("the header names `{key}` twice"));
            }
            other => return Err(format!("unexpected header key `{other}`")),
        }
        if !eat(&mut rest, ",") && !rest.trim_start().starts_with('}') {
            return Err("expected `,` or `}` in the header".into());
        }
    }
    if !rest.trim().is_empty() {
        return Err("bytes after the header dict".into());
    }
    Ok(Header {
        descr: descr.ok_or("the header has no `descr`")?,
        fortran_order: fortran.ok_or("the header has no `fortran_order`")?,
        shape: shape.ok_or("the header has no `shape`")?,
    })
}

/// Reads a `.npy` file's bytes: the header is checked (magic, version, length within the file
/// and at most [`MAX_HEADER`], a dict NumPy wrote, dtype `|O`, a shape of one element whose
/// product does not overflow) before the pickle after it is read by the bounded pickle reader.
/// Errors name the byte offset.
fn parse_npy(bytes: &[u8]) -> std::result::Result<Value, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic at byte 0)".into());
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        2 | 3 => {
            return Err(format!(
                "truncated .npy version {major} preamble ({} bytes)",
                bytes.len()
            ));
        }
        v => {
            return Err(format!(
                "unsupported .npy version {v} at byte 6 (1, 2 and 3 are read)"
            ));
        }
    };
    if hlen > MAX_HEADER {
        return Err(format!(
            "at byte 8: header length {hlen} is over {MAX_HEADER} bytes (not a file NumPy wrote)"
        ));
    }
    let header = bytes.get(start..start + hlen).ok_or_else(|| {
        format!(
            "at byte 8: header length {hlen} runs past the end of the file ({} bytes): truncated",
            bytes.len()
        )
    })?;
    let header = std::str::from_utf8(header).map_err(|e| {
        format!(
            "at byte {}: the header is not text",
            start + e.valid_up_to()
        )
    })?;
    let h = parse_header(header).map_err(|e| format!("header at byte {start}: {e}"))?;
    if h.descr != "|O" {
        return Err(format!(
            "the array is not a pickled object: dtype `{}`, shape {:?} (header {}); \
             np.save of a dict writes `|O`",
            h.descr,
            h.shape,
            header.trim()
        ));
    }
    let count = h
        .shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| format!("header at byte {start}: shape {:?} overflows", h.shape))?;
    if count != 1 {
        return Err(format!(
            "header at byte {start}: shape {:?} (fortran_order {}) holds {count} objects; \
             a calibration is one dict (np.save of a dict has shape ())",
            h.shape, h.fortran_order
        ));
    }
    let data = start + hlen;
    if data >= bytes.len() {
        return Err(format!(
            "at byte {data}: the file ends after its header (no pickled object): truncated"
        ));
    }
    unpickle(&bytes[data..])
        .map_err(|e| format!("the pickle at byte {data}: {e} (offsets from the pickle's start)"))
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
    let bytes = feelforce_schemas::untrusted::read_capped(path, MAX_FILE).map_err(&bad)?;
    from_npy_bytes(&bytes, width, height).map_err(bad)
}

/// [`import_calib_npy`] of a file's bytes; the error is the reason, without the path.
fn from_npy_bytes(
    bytes: &[u8],
    width: u32,
    height: u32,
) -> std::result::Result<Calibration, String> {
    let root = parse_npy(bytes)?;
    let dict = object_array_item(&root)?;
    let Value::Dict(cams) = dict else {
        return Err("the pickled object is not a dict".into());
    };
    let mut cameras = std::collections::BTreeMap::new();
    for (key, entry) in cams {
        let id = match key {
            Value::Str(s) => s.clone(),
            Value::Int(n) => format!("camera_{n}"),
            other => {
                return Err(format!(
                    "camera key {other:?} is neither a string nor an integer"
                ));
            }
        };
        let Value::Dict(fields) = entry else {
            return Err(format!("camera `{id}` is not a dict"));
        };
        let get = |k: &str| {
            fields
                .iter()
                .find(|(f, _)| *f == Value::Str(k.into()))
                .map(|(_, v)| v)
        };
        let ctx = |e: String| format!("camera `{id}`: {e}");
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
        return Err("no cameras in the dict".into());
    }
    Ok(Calibration {
        frame_id: "base".into(),
        cameras,
    })
}

#[cfg(test)]
pub(crate) mod tests;
