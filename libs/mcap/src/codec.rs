//! The message encoding: one Arrow IPC stream per message.
//!
//! A message is a complete Arrow IPC stream (schema message, one record batch, end-of-stream
//! marker) with a single column named `data` that holds the dora payload array. The dora
//! metadata travels in the schema's custom metadata under [`META_KEY`] as JSON, so any Arrow
//! reader (pyarrow: `pa.ipc.open_stream(data).read_all()`) decodes a message on its own, and
//! metadata survives record/replay bit for bit.
//!
//! The channel's MCAP schema record (encoding [`SCHEMA_ENCODING`]) holds an IPC stream with just
//! the schema of the `data` column, for tools that want the type without reading a message.

use std::collections::HashMap;
use std::sync::Arc;

use arrow::array::{ArrayRef, RecordBatch};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::ipc::reader::StreamReader;
use arrow::ipc::writer::StreamWriter;
use feelforce_schemas::{Meta, MetaValue};
use serde_json::{Map, Value, json};

use crate::{LogError, Result};

/// MCAP message encoding of feelforce channels.
pub const MESSAGE_ENCODING: &str = "arrow.ipc";
/// MCAP schema encoding of feelforce channels.
pub const SCHEMA_ENCODING: &str = "arrow.ipc.schema";
/// Schema custom-metadata key that carries the message metadata as JSON.
pub const META_KEY: &str = "ff.meta";
/// Name of the payload column.
pub const DATA_COLUMN: &str = "data";

fn schema_for(dt: &DataType, meta_json: Option<String>) -> Schema {
    let field = Field::new(DATA_COLUMN, dt.clone(), true);
    let mut md = HashMap::new();
    if let Some(j) = meta_json {
        md.insert(META_KEY.to_owned(), j);
    }
    Schema::new_with_metadata(vec![field], md)
}

/// The schema record's bytes for a payload type: an IPC stream holding only the schema.
pub fn schema_bytes(dt: &DataType) -> Result<Vec<u8>> {
    let schema = schema_for(dt, None);
    let mut out = Vec::new();
    let mut w = StreamWriter::try_new(&mut out, &schema).map_err(|source| LogError::Arrow {
        context: "schema",
        source,
    })?;
    w.finish().map_err(|source| LogError::Arrow {
        context: "schema",
        source,
    })?;
    drop(w);
    Ok(out)
}

/// Encodes one payload and its metadata as a self-contained IPC stream.
pub fn encode(array: &ArrayRef, meta: &Meta) -> Result<Vec<u8>> {
    let schema = Arc::new(schema_for(
        array.data_type(),
        Some(meta_to_json(meta).to_string()),
    ));
    let err = |source| LogError::Arrow {
        context: "encode",
        source,
    };
    let batch = RecordBatch::try_new(schema.clone(), vec![array.clone()]).map_err(err)?;
    let mut out = Vec::with_capacity(array.get_array_memory_size() + 512);
    let mut w = StreamWriter::try_new(&mut out, &schema).map_err(err)?;
    w.write(&batch).map_err(err)?;
    w.finish().map_err(err)?;
    drop(w);
    Ok(out)
}

/// Checks the framing of an Arrow IPC stream before any of it is read: every message's
/// metadata length and body length must lie within `bytes` (Arrow's reader allocates what a
/// message declares before it reads it: a crafted length would be an allocation of up to
/// 2^63 bytes, an abort).
fn check_framing(bytes: &[u8]) -> std::result::Result<(), String> {
    let mut pos = 0usize;
    let word = |at: usize| -> Option<i32> {
        Some(i32::from_le_bytes(
            bytes.get(at..at.checked_add(4)?)?.try_into().ok()?,
        ))
    };
    while pos < bytes.len() {
        let Some(mut len) = word(pos) else {
            return Err(format!("truncated message length at byte {pos}"));
        };
        let mut start = pos + 4;
        if len == -1 {
            // the continuation marker, then the length
            len = word(start).ok_or(format!("truncated message length at byte {start}"))?;
            start += 4;
        }
        if len == 0 {
            return Ok(()); // end of stream
        }
        let meta_end = usize::try_from(len)
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= bytes.len())
            .ok_or(format!(
                "message at byte {pos} declares {len} bytes of metadata, {} remain",
                bytes.len() - start.min(bytes.len())
            ))?;
        let msg = arrow::ipc::root_as_message(&bytes[start..meta_end])
            .map_err(|e| format!("message at byte {pos}: bad metadata: {e}"))?;
        let body = msg.bodyLength();
        // a record batch's buffers must lie within its body, its row counts be plausible
        if let Some(batch) = msg.header_as_record_batch() {
            let within =
                |o: i64, l: i64| o >= 0 && l >= 0 && o.checked_add(l).is_some_and(|e| e <= body);
            if let Some(buffers) = batch.buffers()
                && let Some(b) = buffers.iter().find(|b| !within(b.offset(), b.length()))
            {
                return Err(format!(
                    "message at byte {pos}: a buffer at {} of {} bytes lies outside its {body}-byte body",
                    b.offset(),
                    b.length()
                ));
            }
            let rows_max = body.saturating_mul(8).saturating_add(1 << 16);
            let too_long = |n: i64| !(0..=rows_max).contains(&n);
            if too_long(batch.length())
                || batch.nodes().is_some_and(|nodes| {
                    nodes
                        .iter()
                        .any(|n| too_long(n.length()) || too_long(n.null_count()))
                })
            {
                return Err(format!(
                    "message at byte {pos}: a length of rows that its {body}-byte body cannot hold"
                ));
            }
        }
        let end = usize::try_from(body)
            .ok()
            .and_then(|b| meta_end.checked_add(b))
            .filter(|&e| e <= bytes.len())
            .ok_or(format!(
                "message at byte {pos} declares a body of {body} bytes, {} remain",
                bytes.len() - meta_end
            ))?;
        pos = end;
    }
    Ok(())
}

/// Decodes a message written by [`encode`]. `topic` only labels errors. Lengths the bytes
/// declare are checked against the bytes first: a crafted message is an error, never an
/// allocation of what it claims.
pub fn decode(topic: &str, bytes: &[u8]) -> Result<(ArrayRef, Meta)> {
    let bad = |reason: String| LogError::BadMessage {
        topic: topic.to_owned(),
        reason,
    };
    check_framing(bytes).map_err(|e| bad(format!("not Arrow IPC: {e}")))?;
    // Arrow's IPC reader panics on some malformed messages (an unknown type, a buffer sliced
    // past its end): such a message is an error here, not the end of the process
    std::panic::catch_unwind(|| decode_checked(bytes))
        .unwrap_or_else(|_| Err("malformed Arrow IPC (the Arrow reader rejected it)".into()))
        .map_err(bad)
}

fn decode_checked(bytes: &[u8]) -> std::result::Result<(ArrayRef, Meta), String> {
    let mut reader =
        StreamReader::try_new(bytes, None).map_err(|e| format!("not Arrow IPC: {e}"))?;
    let schema = reader.schema();
    if schema.fields().len() != 1 || schema.field(0).name() != DATA_COLUMN {
        return Err(format!(
            "expected one column `{DATA_COLUMN}`, got {:?}",
            schema.fields().iter().map(|f| f.name()).collect::<Vec<_>>()
        ));
    }
    let meta = match schema.metadata().get(META_KEY) {
        Some(j) => meta_from_json(j)?,
        None => Meta::new(),
    };
    let batch = reader
        .next()
        .ok_or_else(|| "no record batch".to_string())?
        .map_err(|e| format!("record batch: {e}"))?;
    Ok((batch.column(0).clone(), meta))
}

fn float_json(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        json!(v.to_string())
    }
}

fn float_from(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.parse().ok(),
        _ => None,
    }
}

/// Metadata as tagged JSON (`{"key": {"int": 5}}`), lossless for every [`MetaValue`]
/// (non-finite floats are written as strings, `"NaN"`, `"inf"`).
pub fn meta_to_json(meta: &Meta) -> Value {
    let mut m = Map::new();
    for (k, v) in meta {
        let tagged = match v {
            MetaValue::Bool(b) => json!({ "bool": b }),
            MetaValue::Int(i) => json!({ "int": i }),
            MetaValue::Float(f) => json!({ "float": float_json(*f) }),
            MetaValue::Str(s) => json!({ "str": s }),
            MetaValue::IntList(l) => json!({ "int_list": l }),
            MetaValue::FloatList(l) => {
                json!({ "float_list": l.iter().map(|f| float_json(*f)).collect::<Vec<_>>() })
            }
            MetaValue::StrList(l) => json!({ "str_list": l }),
        };
        m.insert(k.clone(), tagged);
    }
    Value::Object(m)
}

/// Inverse of [`meta_to_json`].
pub fn meta_from_json(s: &str) -> std::result::Result<Meta, String> {
    let v: Value = serde_json::from_str(s).map_err(|e| format!("metadata JSON: {e}"))?;
    let Value::Object(obj) = v else {
        return Err("metadata JSON must be an object".into());
    };
    let mut meta = Meta::new();
    for (k, tagged) in obj {
        let bad = || format!("metadata key `{k}`: unrecognised value {tagged}");
        let Some((tag, val)) = tagged.as_object().and_then(|o| o.iter().next()) else {
            return Err(bad());
        };
        let list = |f: &dyn Fn(&Value) -> Option<MetaValue>| -> Option<Vec<MetaValue>> {
            val.as_array()?.iter().map(f).collect()
        };
        let mv = match tag.as_str() {
            "bool" => val.as_bool().map(MetaValue::Bool),
            "int" => val.as_i64().map(MetaValue::Int),
            "float" => float_from(val).map(MetaValue::Float),
            "str" => val.as_str().map(|s| MetaValue::Str(s.to_owned())),
            "int_list" => list(&|x| x.as_i64().map(MetaValue::Int)).map(|l| {
                MetaValue::IntList(
                    l.into_iter()
                        .filter_map(|v| {
                            if let MetaValue::Int(i) = v {
                                Some(i)
                            } else {
                                None
                            }
                        })
                        .collect(),
                )
            }),
            "float_list" => val
                .as_array()
                .and_then(|a| a.iter().map(float_from).collect::<Option<Vec<_>>>())
                .map(MetaValue::FloatList),
            "str_list" => val
                .as_array()
                .and_then(|a| {
                    a.iter()
                        .map(|x| x.as_str().map(str::to_owned))
                        .collect::<Option<Vec<_>>>()
                })
                .map(MetaValue::StrList),
            _ => None,
        };
        let mv = mv.ok_or_else(bad)?;
        meta.insert(k, mv);
    }
    Ok(meta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow::array::{Float32Array, UInt8Array};

    #[test]
    fn message_roundtrips_payload_and_every_metadata_type() {
        let arr: ArrayRef = Arc::new(Float32Array::from(vec![1.0, f32::NAN, 3.5]));
        let mut meta = Meta::new();
        meta.insert("b".into(), MetaValue::Bool(true));
        meta.insert("i".into(), MetaValue::Int(-5));
        meta.insert("f".into(), MetaValue::Float(f64::NEG_INFINITY));
        meta.insert("s".into(), MetaValue::Str("x\"y".into()));
        meta.insert("il".into(), MetaValue::IntList(vec![1, 2]));
        meta.insert("fl".into(), MetaValue::FloatList(vec![0.5, f64::NAN]));
        meta.insert("sl".into(), MetaValue::StrList(vec!["a".into()]));
        let bytes = encode(&arr, &meta).unwrap();
        let (back, meta2) = decode("t", &bytes).unwrap();
        assert_eq!(back.to_data(), arr.to_data());
        assert_eq!(meta2.len(), meta.len());
        for (k, v) in &meta {
            match (v, &meta2[k]) {
                (MetaValue::FloatList(a), MetaValue::FloatList(b)) => {
                    assert_eq!(a[0], b[0]);
                    assert!(b[1].is_nan());
                }
                (a, b) => assert_eq!(a, b),
            }
        }
    }

    #[test]
    fn garbage_bytes_are_an_error_naming_the_topic() {
        let err = decode("camera_1", &[1, 2, 3, 4, 5, 6, 7, 8, 9]).unwrap_err();
        assert!(err.to_string().contains("camera_1"), "{err}");
        let arr: ArrayRef = Arc::new(UInt8Array::from(vec![1u8; 64]));
        let bytes = encode(&arr, &Meta::new()).unwrap();
        assert!(decode("t", &bytes[..bytes.len() / 2]).is_err());
    }
}
