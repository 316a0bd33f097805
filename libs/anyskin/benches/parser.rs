//! `cargo bench -p feelforce-anyskin`: glove parser throughput, frames/s, clean and faulty.

use std::hint::black_box;
use std::time::Instant;

use feelforce_anyskin::emulator::{crlf_float, emulated_frame};
use feelforce_anyskin::force::ForceEstimator;
use feelforce_anyskin::parser::{FrameParser, ParserConfig, WireFormat, encode};

fn stream(format: WireFormat, frames: u64, faulty: bool) -> Vec<u8> {
    let mut out = Vec::new();
    for i in 0..frames {
        let mut f = emulated_frame(i, 5);
        if faulty && i % 50 == 7 {
            out.extend_from_slice(b"\x00\xffgarbage\r\n");
        }
        if faulty && i % 50 == 21 {
            f[1].bx = crlf_float();
        }
        out.extend(encode(format, &f));
    }
    out
}

fn measure(format: WireFormat, faulty: bool) -> (f64, f64) {
    let frames = 200_000;
    let bytes = stream(format, frames, faulty);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut p = FrameParser::new(ParserConfig {
            format,
            ..ParserConfig::default()
        })
        .unwrap();
        let mut force = ForceEstimator::new(0, 5).unwrap();
        let mut out = Vec::with_capacity(1024);
        let t = Instant::now();
        for chunk in bytes.chunks(4096) {
            p.push(chunk, &mut out);
            for f in out.drain(..) {
                black_box(force.push(&f).unwrap());
            }
        }
        best = best.min(t.elapsed().as_secs_f64());
        assert!(p.stats().frames >= frames - frames / 25);
    }
    (frames as f64 / best, bytes.len() as f64 / best / 1e6)
}

fn main() {
    println!("| stream | frames/s | MB/s | x the board's 200 Hz |");
    println!("|---|---|---|---|");
    for (name, format, faulty) in [
        ("binary, clean", WireFormat::Binary, false),
        ("binary, 4% faults", WireFormat::Binary, true),
        ("ascii, clean", WireFormat::Ascii, false),
    ] {
        let (fps, mbs) = measure(format, faulty);
        println!("| {name} | {fps:.0} | {mbs:.1} | {:.0} |", fps / 200.0);
    }
}
