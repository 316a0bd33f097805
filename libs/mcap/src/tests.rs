//! Write/read tests, including damaged files.

use std::sync::Arc;
use std::time::Duration;

use arrow::array::{ArrayRef, UInt8Array, UInt64Array};
use feelforce_schemas::{Meta, MetaValue};

use crate::*;

fn write_file(path: &std::path::Path, n: u64, finish: bool) -> Vec<u8> {
    let opts = WriteOptions {
        chunk_bytes: 4096,
        flush_interval: Duration::from_secs(3600),
        ..Default::default()
    };
    let mut w = LogWriter::create(path, opts).unwrap();
    for i in 0..n {
        let mut meta = Meta::new();
        meta.insert("seq".into(), MetaValue::Int(i as i64));
        let a: ArrayRef = Arc::new(UInt64Array::from(vec![i; 100]));
        w.write("counter", &a, &meta, 1000 + i, i).unwrap();
        if i % 3 == 0 {
            let b: ArrayRef = Arc::new(UInt8Array::from(vec![i as u8; 10]));
            w.write("bytes", &b, &Meta::new(), 1000 + i, i).unwrap();
        }
    }
    if finish {
        w.finish().unwrap();
    } else {
        w.flush().unwrap();
        std::mem::forget(w);
    }
    std::fs::read(path).unwrap()
}

fn messages(bytes: &[u8]) -> (Vec<LoggedMessage>, Vec<Problem>) {
    let mut m = Vec::new();
    let mut p = Vec::new();
    for item in LogReader::new(bytes).unwrap() {
        match item {
            ReadItem::Message(x) => m.push(x),
            ReadItem::Problem(x) => p.push(x),
        }
    }
    (m, p)
}

fn counters(msgs: &[LoggedMessage]) -> Vec<u64> {
    msgs.iter()
        .filter(|m| m.channel.topic == "counter")
        .map(|m| {
            let (a, _) = codec::decode("counter", &m.data).unwrap();
            a.as_any().downcast_ref::<UInt64Array>().unwrap().value(0)
        })
        .collect()
}

#[test]
fn a_finished_file_reads_back_completely_and_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = write_file(&dir.path().join("a.mcap"), 200, true);
    let (msgs, problems) = messages(&bytes);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(counters(&msgs), (0..200).collect::<Vec<_>>());
    assert_eq!(
        msgs.iter().filter(|m| m.channel.topic == "bytes").count(),
        67
    );
    // The reference reader of the mcap crate agrees, and finds the summary.
    let official: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<std::result::Result<_, _>>()
        .unwrap();
    assert_eq!(official.len(), 267);
    assert!(mcap::Summary::read(&bytes).unwrap().is_some());
}

#[test]
fn an_unfinished_file_yields_all_flushed_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = write_file(&dir.path().join("a.mcap"), 100, false);
    let (msgs, problems) = messages(&bytes);
    assert_eq!(counters(&msgs), (0..100).collect::<Vec<_>>());
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].what.contains("without a footer"));
}

#[test]
fn a_truncated_file_reports_the_offset_and_keeps_the_complete_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = write_file(&dir.path().join("a.mcap"), 200, true);
    let cut = bytes.len() / 2;
    let (msgs, problems) = messages(&bytes[..cut]);
    let got = counters(&msgs);
    assert!(got.len() > 50 && got.len() < 200, "{}", got.len());
    assert_eq!(got, (0..got.len() as u64).collect::<Vec<_>>());
    assert!(
        problems.iter().any(|p| p.what.contains("truncated")),
        "{problems:?}"
    );
    assert!(problems.iter().all(|p| p.offset as usize <= cut));
}

#[test]
fn a_damaged_chunk_is_skipped_and_reading_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = write_file(&dir.path().join("a.mcap"), 200, true);
    // Flip bytes in the middle of the data section: inside some chunk's compressed payload.
    let mid = bytes.len() / 3;
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0x5a;
    }
    let (msgs, problems) = messages(&bytes);
    let got = counters(&msgs);
    assert!(!problems.is_empty());
    assert!(problems.iter().all(|p| p.offset > 0), "{problems:?}");
    assert!(got.len() < 200 && got.len() > 100, "{}", got.len());
    // What is read is in order, and includes messages after the damage.
    assert!(got.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(*got.last().unwrap(), 199);
}

#[test]
fn garbage_is_not_an_mcap_file() {
    let err = LogReader::new(b"hello world, not mcap").err().unwrap();
    assert!(err.to_string().contains("magic"), "{err}");
}

#[test]
fn random_bytes_after_the_magic_never_panic() {
    let mut state = 0x1234_5678_u64;
    for len in [0usize, 1, 8, 9, 17, 100, 1000, 5000] {
        let mut buf = MAGIC.to_vec();
        for _ in 0..len {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            buf.push(state as u8);
        }
        let n = LogReader::new(&buf).unwrap().count();
        assert!(n >= 1);
    }
}

#[test]
fn image_payloads_also_get_foxglove_channels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("img.mcap");
    let mut w = LogWriter::create(
        &path,
        WriteOptions {
            foxglove_images: true,
            ..Default::default()
        },
    )
    .unwrap();
    let mut meta = Meta::new();
    meta.insert("encoding".into(), MetaValue::Str("rgb8".into()));
    meta.insert("width".into(), MetaValue::Int(2));
    meta.insert("height".into(), MetaValue::Int(1));
    let img: ArrayRef = Arc::new(UInt8Array::from(vec![1u8, 2, 3, 4, 5, 6]));
    w.write("camera_1", &img, &meta, 5, 5).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (msgs, problems) = messages(&bytes);
    assert!(problems.is_empty());
    let fox = msgs
        .iter()
        .find(|m| m.channel.topic == "camera_1/foxglove")
        .unwrap();
    assert_eq!(fox.channel.schema_name, "foxglove.RawImage");
    assert_eq!(fox.channel.message_encoding, "json");
    let v: serde_json::Value = serde_json::from_slice(&fox.data).unwrap();
    assert_eq!(v["step"], 6);
    assert_eq!(v["data"], "AQIDBAUG");
}
