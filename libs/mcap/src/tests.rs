//! Write/read tests, including damaged files.

use std::io::Read;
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

fn collect(reader: LogReader<'_>) -> (Vec<LoggedMessage>, Vec<Problem>) {
    let mut m = Vec::new();
    let mut p = Vec::new();
    for item in reader {
        match item {
            ReadItem::Message(x) => m.push(x),
            ReadItem::Problem(x) => p.push(x),
        }
    }
    (m, p)
}

/// The messages and problems of `bytes`, read in memory; read from a file with the same bytes
/// (record by record from disk) gives the same.
fn messages(bytes: &[u8]) -> (Vec<LoggedMessage>, Vec<Problem>) {
    let (m, p) = collect(LogReader::new(bytes).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("same.mcap");
    std::fs::write(&path, bytes).unwrap();
    let (fm, fp) = collect(LogReader::open(&path).unwrap());
    assert_eq!(fp, p, "problems read from the file");
    assert_eq!(fm.len(), m.len(), "messages read from the file");
    assert!(
        fm.iter()
            .zip(&m)
            .all(|(a, b)| a.data == b.data && a.offset == b.offset && a.channel == b.channel)
    );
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
fn the_summarys_time_range_is_read_from_its_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.mcap");
    let bytes = write_file(&path, 200, true);
    let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
    let want = Some((stats.message_start_time, stats.message_end_time));
    assert_eq!(want, Some((1000, 1199)));
    assert_eq!(LogReader::new(&bytes).unwrap().time_range_ns(), want);
    assert_eq!(LogReader::open(&path).unwrap().time_range_ns(), want);
    // an unfinished file has none
    let path = dir.path().join("b.mcap");
    write_file(&path, 20, false);
    assert_eq!(LogReader::open(&path).unwrap().time_range_ns(), None);
}

/// A file cut short while it is being read (a recorder overwriting it, a user's `truncate`) is
/// a reported problem: a memory map would have faulted the reader with SIGBUS.
#[test]
fn a_file_truncated_while_it_is_read_is_a_problem_not_a_fault() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.mcap");
    let bytes = write_file(&path, 400, true);
    let mut reader = LogReader::open(&path).unwrap();
    let mut got = 0;
    for item in reader.by_ref() {
        if let ReadItem::Message(_) = item {
            got += 1;
            break;
        }
    }
    assert_eq!(got, 1);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(bytes.len() as u64 / 3)
        .unwrap();
    let (rest, problems) = collect(reader);
    assert!(rest.len() < 399, "{}", rest.len());
    assert!(
        problems
            .iter()
            .any(|p| p.what.contains("truncated while it was read")),
        "{problems:?}"
    );
}

#[test]
fn a_missing_file_and_a_short_file_are_errors_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.mcap");
    let e = LogReader::open(&missing).err().unwrap().to_string();
    assert!(e.contains("nope.mcap"), "{e}");
    let short = dir.path().join("short.mcap");
    std::fs::write(&short, b"\x89MC").unwrap();
    let e = LogReader::open(&short).err().unwrap().to_string();
    assert!(e.contains("short.mcap") && e.contains("magic"), "{e}");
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
fn encoded_messages_get_their_own_channels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("enc.mcap");
    let mut w = LogWriter::create(&path, WriteOptions::default()).unwrap();
    let a: ArrayRef = Arc::new(UInt8Array::from(vec![1u8, 2, 3]));
    w.write("camera_1", &a, &Meta::new(), 5, 5).unwrap();
    for (t, data) in [(6u64, &b"{\"force\":1}"[..]), (7, &b"{\"force\":2}"[..])] {
        let msg = Encoded {
            topic: "foxglove/force/plot",
            schema_name: "feelforce.force",
            schema_encoding: "jsonschema",
            schema_data: br#"{"type":"object"}"#,
            message_encoding: "json",
            data,
        };
        w.write_encoded(&msg, t, t).unwrap();
    }
    let stats = w.finish().unwrap();
    assert_eq!(stats["foxglove/force/plot"].messages, 2);
    let bytes = std::fs::read(&path).unwrap();
    let (msgs, problems) = messages(&bytes);
    assert!(problems.is_empty(), "{problems:?}");
    let fox: Vec<_> = msgs
        .iter()
        .filter(|m| m.channel.topic == "foxglove/force/plot")
        .collect();
    assert_eq!(fox.len(), 2);
    assert_eq!(fox[0].channel.schema_name, "feelforce.force");
    assert_eq!(fox[0].channel.message_encoding, "json");
    assert_eq!(&fox[1].data[..], b"{\"force\":2}");
    assert_eq!((fox[0].sequence, fox[1].sequence), (0, 1));
}

/// Caps this test process's address space once (RLIMIT_AS 2 GiB): an allocation the bounds
/// missed aborts the test instead of taking the machine's memory.
fn memory_limit() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let lim = libc::rlimit {
            rlim_cur: 2 << 30,
            rlim_max: libc::RLIM_INFINITY,
        };
        // SAFETY: setrlimit with a valid struct; lowering the soft limit is always allowed.
        unsafe { libc::setrlimit(libc::RLIMIT_AS, &lim) };
    });
}

/// An MCAP file holding one chunk record with this header and data.
fn chunk_file(uncompressed_size: u64, compression: &str, data: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes());
    body.extend_from_slice(&1u64.to_le_bytes());
    body.extend_from_slice(&uncompressed_size.to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes());
    body.extend_from_slice(&(compression.len() as u32).to_le_bytes());
    body.extend_from_slice(compression.as_bytes());
    body.extend_from_slice(&(data.len() as u64).to_le_bytes());
    body.extend_from_slice(data);
    let mut f = crate::read::MAGIC.to_vec();
    f.push(0x06);
    f.extend_from_slice(&(body.len() as u64).to_le_bytes());
    f.extend_from_slice(&body);
    f
}

/// The issue's crafted files: a chunk that declares 2^40 uncompressed bytes, a zstd bomb (64 MiB
/// of zeros in a few KB, declared as 1 MiB), a record that claims 2^40 bytes: each a problem
/// with its offset, the process alive under a 2 GiB limit.
#[test]
fn crafted_chunk_sizes_and_bombs_are_problems_not_aborts() {
    memory_limit();
    let (m, p) = messages(&chunk_file(
        1 << 40,
        "zstd",
        &[0x28, 0xb5, 0x2f, 0xfd, 0, 0],
    ));
    assert!(m.is_empty());
    assert!(
        p.iter().any(|p| p.what.contains("uncompressed bytes")),
        "{p:?}"
    );
    let bomb = zstd::encode_all(std::io::repeat(0).take(64 << 20), 19).unwrap();
    assert!(bomb.len() < 64 << 10, "{} bytes", bomb.len());
    let (m, p) = messages(&chunk_file(1 << 20, "zstd", &bomb));
    assert!(m.is_empty());
    assert!(!p.is_empty(), "the bomb is damage");
    let (_, p) = messages(&chunk_file(100, "", &[0u8; 10]));
    assert!(p.iter().any(|p| p.what.contains("holds 10")), "{p:?}");
    let mut f = crate::read::MAGIC.to_vec();
    f.push(0x05);
    f.extend_from_slice(&(1u64 << 40).to_le_bytes());
    f.extend_from_slice(&[0u8; 64]);
    let (_, p) = messages(&f);
    assert!(p[0].what.contains("claims 1099511627776 bytes"), "{p:?}");
}

/// A message whose Arrow IPC framing declares more than it holds: refused before Arrow
/// allocates it.
#[test]
fn arrow_messages_that_declare_too_much_are_errors() {
    memory_limit();
    let a: ArrayRef = Arc::new(UInt64Array::from(vec![7u64; 100]));
    let good = codec::encode(&a, &Meta::new()).unwrap();
    assert!(codec::decode("t", &good).is_ok());
    // the first message's metadata length
    let mut bad = good.clone();
    bad[4..8].copy_from_slice(&i32::MAX.to_le_bytes());
    let e = codec::decode("t", &bad).unwrap_err().to_string();
    assert!(e.contains("metadata"), "{e}");
    // every i64 in the record batch's metadata set to 2^40 in turn: the body length among them
    let first = 8 + i32::from_le_bytes(good[4..8].try_into().unwrap()) as usize;
    let second_meta =
        8 + i32::from_le_bytes(good[first + 4..first + 8].try_into().unwrap()) as usize;
    let mut refused = 0;
    for at in first + 8..first + second_meta - 8 {
        let mut b = good.clone();
        b[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        if codec::decode("t", &b).is_err() {
            refused += 1;
        }
    }
    assert!(refused > 0);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 400, failure_persistence: None, ..Default::default() })]

    /// A real recording with random bytes overwritten: every item read, every message decoded
    /// or refused, never a panic or an abort.
    #[test]
    fn damaged_recordings_never_panic(edits in proptest::collection::vec((0usize..1 << 16, proptest::prelude::any::<u8>()), 1..24)) {
        memory_limit();
        let dir = tempfile::tempdir().unwrap();
        let mut f = write_file(&dir.path().join("a.mcap"), 30, true);
        let n = f.len();
        for (at, b) in edits {
            f[at % n] = b;
        }
        if let Ok(r) = LogReader::new(&f) {
            for item in r {
                if let ReadItem::Message(m) = item {
                    let _ = codec::decode(&m.channel.topic, &m.data);
                }
            }
        }
    }

    /// feelforce messages (an image, a robot state, object points) with random bytes
    /// overwritten: decoded and read as their kind, or refused, never a panic.
    #[test]
    fn damaged_arrow_messages_never_panic(which in 0usize..3, edits in proptest::collection::vec((0usize..8192, proptest::prelude::any::<u8>()), 1..16)) {
        use feelforce_schemas::{ArrowMessage, Header, Image, ImageEncoding, Point3dObs, Points3d, RobotState, ForceUnit};
        memory_limit();
        let (a, meta) = match which {
            0 => Image { header: Header::new(5, "camera_1"), encoding: ImageEncoding::Bgr8, width: 8, height: 4, data: vec![7; 96].into() }.to_arrow(),
            1 => RobotState { header: Header::new(5, "base"), base_from_ee: nalgebra::Isometry3::identity(), gripper_closed: true, gripper_width_m: 0.02, force: 1.0, force_unit: ForceUnit::Newton, keypoints: vec![nalgebra::Point3::new(0.1, 0.2, 0.3); 9] }.to_arrow(),
            _ => Points3d { header: Header::new(5, "base"), point_set: "scene".into(), points: vec![Point3dObs { position_m: nalgebra::Point3::new(0.5, 0.0, 0.1), valid: true, reprojection_error_px: Some(0.3) }; 3] }.to_arrow(),
        }.unwrap();
        let mut b = codec::encode(&a, &meta).unwrap();
        let n = b.len();
        for (at, v) in edits {
            b[at % n] = v;
        }
        if let Ok((array, meta)) = codec::decode("t", &b) {
            let _ = Image::from_arrow(array.as_ref(), &meta);
            let _ = RobotState::from_arrow(array.as_ref(), &meta);
            let _ = Points3d::from_arrow(array.as_ref(), &meta);
        }
    }
}
