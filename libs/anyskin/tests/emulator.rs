//! The emulator writes real frames into a real pseudo-terminal; read them back raw.

use std::fs::File;
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::time::Duration;

use feelforce_anyskin::emulator::{Fault, Script, emulated_frame, run};
use feelforce_anyskin::parser::{FrameParser, ParserConfig, WireFormat};

fn read_until_hangup(
    link: &std::path::Path,
    parser: &mut FrameParser,
    frames: &mut Vec<Vec<feelforce_schemas::Magnetometer>>,
) {
    // Wait for the link, open the slave, read until EIO (the master closed).
    let mut tries = 0;
    let mut port = loop {
        match std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NOCTTY)
            .open(link)
        {
            Ok(f) => break f,
            Err(_) if tries < 400 => {
                tries += 1;
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => panic!("{}: {e}", link.display()),
        }
    };
    let mut buf = [0u8; 512];
    loop {
        match Read::read(&mut port as &mut File, &mut buf) {
            Ok(0) => break,
            Ok(n) => parser.push(&buf[..n], frames),
            Err(_) => break,
        }
    }
}

#[test]
fn pty_stream_with_faults_and_a_replug_arrives_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("anyskin0");
    for format in [WireFormat::Binary, WireFormat::Ascii] {
        let mut faults = vec![
            (10, Fault::Garbage(b"\x00\x01\r\n\xfe".to_vec())),
            (20, Fault::Truncated),
            (30, Fault::NonFinite),
            (40, Fault::Overheated),
            (50, Fault::Disconnect(Duration::from_millis(50))),
        ];
        if format == WireFormat::Binary {
            faults.push((25, Fault::CrlfInFloats));
        }
        let script = Script {
            frames: 80,
            hz: 400.0,
            format,
            magnetometers: 5,
            faults,
            reader_timeout: Duration::from_secs(10),
        };
        let expected = script.expected_frames();
        assert_eq!(
            expected.len(),
            if format == WireFormat::Binary { 77 } else { 76 }
        );
        let s2 = script.clone();
        let l2 = link.clone();
        let writer = std::thread::spawn(move || run(&s2, &l2).unwrap());
        let mut parser = FrameParser::new(ParserConfig {
            format,
            ..ParserConfig::default()
        })
        .unwrap();
        let mut frames = Vec::new();
        read_until_hangup(&link, &mut parser, &mut frames);
        parser.reset();
        read_until_hangup(&link, &mut parser, &mut frames);
        let report = writer.join().unwrap();
        assert_eq!(report.replugs, 1);
        assert_eq!(report.frames_written, 80);
        let want: Vec<_> = expected
            .iter()
            .map(|&i| {
                let mut f = emulated_frame(i, 5);
                if i == 25 && format == WireFormat::Binary {
                    f[1].bx = feelforce_anyskin::emulator::crlf_float();
                }
                f
            })
            .collect();
        assert_eq!(frames.len(), want.len(), "{format:?}");
        assert_eq!(frames, want, "{format:?}");
        let s = parser.stats();
        assert_eq!(
            (s.rejected_non_finite, s.rejected_temperature),
            (1, 1),
            "{format:?}: {s:?}"
        );
        assert!(!link.exists(), "the link is removed at the end");
    }
}

#[test]
fn no_reader_is_a_timeout_error() {
    let dir = tempfile::tempdir().unwrap();
    let script = Script {
        frames: 1,
        hz: 0.0,
        format: WireFormat::Binary,
        magnetometers: 5,
        faults: vec![],
        reader_timeout: Duration::from_millis(100),
    };
    let e = run(&script, &dir.path().join("p")).unwrap_err();
    assert!(e.to_string().contains("nobody opened the port"), "{e}");
}
