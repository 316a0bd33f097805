//! `cargo bench -p feelforce-vision`: sustained fps of the camera source's read path on a
//! 640x480 video file, against OpenCV's bare `VideoCapture::read` in the same run.

use std::time::Instant;

use feelforce_schemas::Header;
use feelforce_vision::capture::{Capture, CaptureRequest, SourceSpec, VideoSink};
use feelforce_vision::convert::image_from_mat;
use feelforce_vision::opencv::core::{CV_8UC3, Mat, Scalar};
use feelforce_vision::opencv::prelude::*;
use feelforce_vision::opencv::videoio::{CAP_ANY, VideoCapture};

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 300;
    let mut table = Vec::new();
    for codec in [*b"MJPG", *b"XVID"] {
        let path = dir
            .path()
            .join(format!("{}.avi", String::from_utf8_lossy(&codec)));
        let mut sink = VideoSink::create(&path, 640, 480, 30.0, codec).unwrap();
        for i in 0..frames {
            let mut m =
                Mat::new_rows_cols_with_default(480, 640, CV_8UC3, Scalar::all(40.0)).unwrap();
            let r = feelforce_vision::opencv::core::Rect::new(i % 560, 200, 80, 80);
            feelforce_vision::opencv::imgproc::rectangle(&mut m, r, Scalar::all(220.0), -1, 8, 0)
                .unwrap();
            sink.write(&m).unwrap();
        }
        sink.finish().unwrap();
        // Baseline: OpenCV alone.
        let t = Instant::now();
        let mut cap = VideoCapture::from_file(path.as_path(), CAP_ANY).unwrap();
        let mut m = Mat::default();
        let mut n = 0;
        while cap.read(&mut m).unwrap() && !m.empty() {
            n += 1;
        }
        let base = n as f64 / t.elapsed().as_secs_f64();
        // Ours: Capture + conversion to the feelforce Image (what camera-source sends).
        let t = Instant::now();
        let mut cap =
            Capture::open(&SourceSpec::Video(path.clone()), CaptureRequest::default()).unwrap();
        let mut k = 0i64;
        while let Some(m) = cap.read().unwrap() {
            let img = image_from_mat(
                &m,
                Header {
                    stamp_ns: k,
                    frame_id: "camera_1".into(),
                    seq: Some(k),
                },
                false,
            )
            .unwrap();
            std::hint::black_box(img);
            k += 1;
        }
        let ours = k as f64 / t.elapsed().as_secs_f64();
        assert_eq!(n, k);
        table.push((String::from_utf8_lossy(&codec).into_owned(), base, ours));
    }
    println!(
        "| 640x480 video | OpenCV read (frames/s) | camera-source read + Image (frames/s) | ratio | x 30 fps |"
    );
    println!("|---|---|---|---|---|");
    for (codec, base, ours) in table {
        println!(
            "| {codec} | {base:.0} | {ours:.0} | {:.2} | {:.1} |",
            ours / base,
            ours / 30.0
        );
    }
}
