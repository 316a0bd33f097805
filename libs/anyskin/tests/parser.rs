//! Parser behaviour on exact byte streams, and fuzzing with arbitrary bytes.

use feelforce_anyskin::emulator::{crlf_float, emulated_frame};
use feelforce_anyskin::force::ForceEstimator;
use feelforce_anyskin::parser::{
    FrameParser, ParserConfig, WireFormat, encode, encode_ascii, encode_binary,
};
use feelforce_schemas::Magnetometer;
use proptest::prelude::*;

/// Caps this test process's address space once (RLIMIT_AS 2 GiB): a buffer that grew without
/// bound aborts the test instead of taking the machine's memory. (Per-crate copy of the
/// pickle and MCAP crates' helper: ten lines, not worth a crate of its own.)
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

fn parser(format: WireFormat) -> FrameParser {
    FrameParser::new(ParserConfig {
        format,
        ..ParserConfig::default()
    })
    .unwrap()
}

fn parse_all(p: &mut FrameParser, bytes: &[u8], chunk: usize) -> Vec<Vec<Magnetometer>> {
    let mut out = Vec::new();
    for c in bytes.chunks(chunk.max(1)) {
        p.push(c, &mut out);
    }
    out
}

#[test]
fn frame_is_82_bytes_for_five_magnetometers() {
    let bytes = encode_binary(&emulated_frame(3, 5));
    assert_eq!(bytes.len(), 82);
    assert_eq!(&bytes[80..], b"\r\n");
    assert_eq!(
        f32::from_le_bytes(bytes[0..4].try_into().unwrap()),
        emulated_frame(3, 5)[0].temperature_c
    );
    assert_eq!(parser(WireFormat::Binary).frame_len(), 82);
}

#[test]
fn clean_stream_any_chunking() {
    let frames: Vec<_> = (0..50).map(|i| emulated_frame(i, 5)).collect();
    let bytes: Vec<u8> = frames.iter().flat_map(|f| encode_binary(f)).collect();
    for chunk in [1, 2, 7, 81, 82, 83, 1000, 5000] {
        let mut p = parser(WireFormat::Binary);
        assert_eq!(parse_all(&mut p, &bytes, chunk), frames, "chunk {chunk}");
        let s = p.stats();
        assert_eq!(
            (s.frames, s.rejected(), s.resyncs, s.bytes_discarded),
            (50, 0, 0, 0)
        );
        assert_eq!(p.pending(), 0);
    }
}

#[test]
fn crlf_inside_floats_is_not_a_terminator() {
    let mut f = emulated_frame(7, 5);
    f[1].bx = crlf_float();
    f[3].bz = crlf_float();
    let bytes = encode_binary(&f);
    assert!(bytes[..80].windows(2).filter(|w| w == b"\r\n").count() >= 2);
    let stream: Vec<u8> = [
        encode_binary(&emulated_frame(6, 5)),
        bytes,
        encode_binary(&emulated_frame(8, 5)),
    ]
    .concat();
    let mut p = parser(WireFormat::Binary);
    let got = parse_all(&mut p, &stream, 5);
    assert_eq!(got, vec![emulated_frame(6, 5), f, emulated_frame(8, 5)]);
    assert_eq!(p.stats().resyncs, 0);
}

#[test]
fn stream_opened_mid_frame_and_after_garbage() {
    let full: Vec<u8> = (0..4)
        .flat_map(|i| encode_binary(&emulated_frame(i, 5)))
        .collect();
    let mut p = parser(WireFormat::Binary);
    // Start 30 bytes into frame 0: frames 1..4 arrive, 52 bytes are discarded.
    let got = parse_all(&mut p, &full[30..], 3);
    assert_eq!(
        got,
        (1..4).map(|i| emulated_frame(i, 5)).collect::<Vec<_>>()
    );
    assert_eq!(p.stats().bytes_discarded, 52);

    let mut p = parser(WireFormat::Binary);
    let garbage = b"\xff\x00\r\n\r\nnoise\r\n\x13";
    let stream = [
        encode_binary(&emulated_frame(0, 5)),
        garbage.to_vec(),
        encode_binary(&emulated_frame(1, 5)),
    ]
    .concat();
    let got = parse_all(&mut p, &stream, 11);
    assert_eq!(
        got,
        vec![emulated_frame(0, 5), emulated_frame(1, 5)],
        "the frame after garbage survives"
    );
    let s = p.stats();
    assert_eq!((s.resyncs, s.bytes_discarded), (1, garbage.len() as u64));
}

#[test]
fn short_and_long_frames_lose_only_themselves() {
    let f = |i| encode_binary(&emulated_frame(i, 5));
    let mut short = f(1)[..40].to_vec();
    short.extend_from_slice(b"\r\n");
    let mut long = f(3)[..80].to_vec();
    long.extend_from_slice(b"xyz\r\n");
    let stream = [f(0), short, f(2), long, f(4)].concat();
    let mut p = parser(WireFormat::Binary);
    let got = parse_all(&mut p, &stream, 13);
    assert_eq!(got, [0, 2, 4].map(|i| emulated_frame(i, 5)).to_vec());
    assert_eq!(p.stats().resyncs, 2);
}

#[test]
fn implausible_frames_are_rejected_and_counted() {
    let mut nan = emulated_frame(1, 5);
    nan[2].by = f32::NAN;
    let mut inf = emulated_frame(2, 5);
    inf[0].bx = f32::INFINITY;
    let mut hot = emulated_frame(3, 5);
    hot[4].temperature_c = 150.0;
    let mut huge = emulated_frame(4, 5);
    huge[1].bz = 3.0e7;
    let frames = [
        emulated_frame(0, 5),
        nan,
        inf,
        hot,
        huge,
        emulated_frame(5, 5),
    ];
    for format in [WireFormat::Binary, WireFormat::Ascii] {
        let stream: Vec<u8> = frames.iter().flat_map(|f| encode(format, f)).collect();
        let mut p = parser(format);
        let got = parse_all(&mut p, &stream, 17);
        assert_eq!(
            got,
            vec![emulated_frame(0, 5), emulated_frame(5, 5)],
            "{format:?}"
        );
        let s = p.stats();
        assert_eq!(
            (
                s.rejected_non_finite,
                s.rejected_temperature,
                s.rejected_field
            ),
            (2, 1, 1),
            "{format:?}"
        );
    }
}

#[test]
fn ascii_variant_roundtrips_exactly_and_rejects_malformed_lines() {
    let frames: Vec<_> = (0..30).map(|i| emulated_frame(i, 5)).collect();
    let mut stream: Vec<u8> = frames.iter().flat_map(|f| encode_ascii(f)).collect();
    stream.extend_from_slice(b"1\t2\t3\r\n");
    stream.extend_from_slice(b"not numbers at all\r\n\r\n");
    stream.extend(vec![b'7'; 5000]);
    stream.extend_from_slice(b"\n");
    stream.extend(encode_ascii(&emulated_frame(99, 5)));
    let mut p = parser(WireFormat::Ascii);
    let got = parse_all(&mut p, &stream, 64);
    let mut want = frames.clone();
    want.push(emulated_frame(99, 5));
    assert_eq!(got, want);
    assert_eq!(p.stats().rejected_malformed, 3);
}

#[test]
fn config_errors_name_the_setting() {
    let e = FrameParser::new(ParserConfig {
        magnetometers: 0,
        ..ParserConfig::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("magnetometers"), "{e}");
    let mut c = ParserConfig::default();
    c.plausibility.temperature_min_c = f32::NAN;
    assert!(
        FrameParser::new(c)
            .unwrap_err()
            .to_string()
            .contains("plausibility")
    );
    assert!(
        "morse"
            .parse::<WireFormat>()
            .unwrap_err()
            .to_string()
            .contains("morse")
    );
}

/// Arbitrary bytes, in arbitrary chunks: the parser never panics, keeps bounded memory, every
/// frame it yields is plausible, and the force of what it yields is finite.
fn fuzz_one(bytes: &[u8], chunk: usize, format: WireFormat) {
    memory_limit();
    let mut p = parser(format);
    let mut force = ForceEstimator::new(0, 2).unwrap();
    let mut out = Vec::new();
    for c in bytes.chunks(chunk.max(1)) {
        p.push(c, &mut out);
        assert!(
            p.pending()
                <= bytes
                    .len()
                    .min(feelforce_anyskin::parser::MAX_ASCII_LINE + 1)
                    + 82
        );
    }
    for f in &out {
        assert_eq!(f.len(), 5);
        for m in f {
            assert!(m.temperature_c.is_finite() && (0.0..=85.0).contains(&m.temperature_c));
            assert!(
                [m.bx, m.by, m.bz]
                    .iter()
                    .all(|v| v.is_finite() && v.abs() <= 1e5)
            );
        }
        if let Some(v) = force.push(f).unwrap() {
            assert!(v.is_finite() && v >= 0.0);
        }
    }
    let s = p.stats();
    assert_eq!(s.frames, out.len() as u64);
}

/// Hostile streams (issue #24) of 256 MiB without a frame boundary (no CRLF, no newline),
/// one long CRLF-free ASCII line, and terminators everywhere with implausible values: the
/// parser's buffer stays under a frame (binary) or a line plus a read (ASCII), and every byte
/// is counted as discarded.
#[test]
fn endless_streams_without_frames_keep_memory_bounded() {
    memory_limit();
    let chunk = vec![0x7fu8; 1 << 16]; // 0x7f7f7f7f is a finite but implausible f32
    let mut crlfs = vec![0xffu8; 1 << 16]; // NaNs with a terminator every 82 bytes
    for i in (80..crlfs.len() - 1).step_by(82) {
        crlfs[i..i + 2].copy_from_slice(b"\r\n");
    }
    for (format, data, max_pending) in [
        (WireFormat::Binary, &chunk, 82),
        (WireFormat::Binary, &crlfs, 82),
        (
            WireFormat::Ascii,
            &chunk,
            feelforce_anyskin::parser::MAX_ASCII_LINE + (1 << 16),
        ),
    ] {
        let mut p = parser(format);
        let mut out = Vec::new();
        for _ in 0..4096 {
            p.push(data, &mut out);
            assert!(p.pending() <= max_pending, "{format:?}: {}", p.pending());
        }
        assert!(out.is_empty());
        let s = p.stats();
        assert!(
            s.bytes_discarded + p.pending() as u64 >= (4096u64 << 16) - 82 * s.rejected(),
            "{format:?}: {s:?}"
        );
    }
}

/// Bytes that look like the real stream: valid frames, cut and spliced, with CRLFs and random
/// bytes in between; more interesting to the parser than uniform noise.
fn streamish() -> impl Strategy<Value = Vec<u8>> {
    let piece = prop_oneof![
        (0u64..1000).prop_map(|i| encode_binary(&emulated_frame(i, 5))),
        (0u64..1000, 0usize..82)
            .prop_map(|(i, n)| encode_binary(&emulated_frame(i, 5))[..n].to_vec()),
        Just(b"\r\n".to_vec()),
        proptest::collection::vec(any::<u8>(), 0..40),
        (0u64..1000).prop_map(|i| encode_ascii(&emulated_frame(i, 5))),
    ];
    proptest::collection::vec(piece, 0..8).prop_map(|v| v.concat())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1_000_000, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn fuzz_arbitrary_bytes_binary(bytes in proptest::collection::vec(any::<u8>(), 0..200), chunk in 1usize..100) {
        fuzz_one(&bytes, chunk, WireFormat::Binary);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200_000, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn fuzz_streamlike_bytes(bytes in streamish(), chunk in 1usize..200) {
        fuzz_one(&bytes, chunk, WireFormat::Binary);
        fuzz_one(&bytes, chunk, WireFormat::Ascii);
    }

    #[test]
    fn fuzz_arbitrary_bytes_ascii(bytes in proptest::collection::vec(any::<u8>(), 0..200), chunk in 1usize..100) {
        fuzz_one(&bytes, chunk, WireFormat::Ascii);
    }
}

/// The force calibration file on hostile YAML (issue #24): a billion-laughs bomb as the
/// coefficients, 100 000-deep nesting, a million coefficients, /dev/zero, and mutated text:
/// errors naming the file, never a panic.
#[test]
fn hostile_force_calibration_files_are_errors() {
    use feelforce_anyskin::calibration::ForceCalibration;
    memory_limit();
    let p = std::path::Path::new("force.yml");
    let good = "kind: polynomial\ninput_unit: raw_norm\nunit: N\ncoefficients: [0.1, 0.01]\nsamples: 40\nrms_residual_n: 0.08\ninput_range: [0.0, 812.5]\n";
    assert!(ForceCalibration::from_yaml(good, p).is_ok());
    let mut bomb = String::from("a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n");
    for i in 1..10 {
        bomb += &format!(
            "a{i}: &a{i} [{}]\n",
            vec![format!("*a{}", i - 1); 10].join(", ")
        );
    }
    let t = std::time::Instant::now();
    for text in [
        format!("{bomb}{}", good.replace("[0.1, 0.01]", "*a9")),
        good.replace(
            "[0.1, 0.01]",
            &format!("{}{}", "[".repeat(100_000), "]".repeat(100_000)),
        ),
        good.replace(
            "[0.1, 0.01]",
            &format!("[{}]", vec!["1"; 1_000_000].join(",")),
        ),
    ] {
        let e = ForceCalibration::from_yaml(&text, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("force.yml"), "{e}");
    }
    assert!(t.elapsed().as_secs() < 10, "{:?}", t.elapsed());
    let e = ForceCalibration::load(std::path::Path::new("/dev/zero")).unwrap_err();
    assert!(e.to_string().contains("over 65536 bytes"), "{e}");
    let mut s = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..3000 {
        let mut b = good.as_bytes().to_vec();
        for _ in 0..1 + s % 4 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let i = (s >> 8) as usize % b.len().max(1);
            match s % 4 {
                0 => b[i] ^= (s >> 40) as u8 | 1,
                1 => b.truncate(i),
                2 => drop(b.splice(i..i, *b"99999999999999999999e999")),
                _ => drop(b.splice(i..i, *b"&a *a [{")),
            }
            if b.is_empty() {
                break;
            }
        }
        if let Err(e) = ForceCalibration::from_yaml(&String::from_utf8_lossy(&b), p) {
            assert!(e.to_string().contains("force.yml"), "{e}");
        }
    }
}
