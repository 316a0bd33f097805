//! Capture from files and folders OpenCV itself writes; errors for what cannot be opened.

use feelforce_vision::capture::{Capture, CaptureRequest, DropCounter, SourceSpec, VideoSink};
use feelforce_vision::opencv::core::{CV_8UC3, Mat, Scalar};
use feelforce_vision::opencv::prelude::*;

fn frame(i: i32) -> Mat {
    // A bright square that moves 10 px per frame over a dark background.
    let mut m = Mat::new_rows_cols_with_default(480, 640, CV_8UC3, Scalar::all(20.0)).unwrap();
    let r = feelforce_vision::opencv::core::Rect::new(20 + 10 * i, 200, 60, 60);
    feelforce_vision::opencv::imgproc::rectangle(
        &mut m,
        r,
        Scalar::new(40.0, 200.0, 240.0, 0.0),
        -1,
        8,
        0,
    )
    .unwrap();
    m
}

fn bright_x(m: &Mat) -> i32 {
    let row = 230;
    (0..m.cols())
        .find(|&x| {
            m.at_2d::<feelforce_vision::opencv::core::Vec3b>(row, x)
                .unwrap()[2]
                > 128
        })
        .unwrap_or(-1)
}

/// A 640x480 30 fps MJPG video of `n` frames of the moving square, and its source spec.
fn square_video(dir: &std::path::Path, n: i32) -> (std::path::PathBuf, SourceSpec) {
    let path = dir.join("cam_1.avi");
    let mut sink = VideoSink::create(&path, 640, 480, 30.0, *b"MJPG").unwrap();
    for i in 0..n {
        sink.write(&frame(i)).unwrap();
    }
    sink.finish().unwrap();
    let spec = SourceSpec::parse(path.to_str().unwrap()).unwrap();
    (path, spec)
}

/// PNG files `frame_NNN.png` of the moving square, written in the order given.
fn png_frames(dir: &std::path::Path, order: &[i32]) {
    for &i in order {
        let p = dir.join(format!("frame_{i:03}.png"));
        feelforce_vision::opencv::imgcodecs::imwrite(
            p.to_str().unwrap(),
            &frame(i),
            &feelforce_vision::opencv::core::Vector::new(),
        )
        .unwrap();
    }
}

#[test]
fn a_video_written_by_opencv_reads_back_frame_by_frame_and_rewinds() {
    let dir = tempfile::tempdir().unwrap();
    let (path, spec) = square_video(dir.path(), 25);
    assert_eq!(spec, SourceSpec::Video(path.clone()));
    let mut cap = Capture::open(&spec, CaptureRequest::default()).unwrap();
    assert_eq!(cap.fps(), Some(30.0));
    assert_eq!(cap.frame_count(), Some(25));
    let mut xs = Vec::new();
    while let Some(m) = cap.read().unwrap() {
        assert_eq!((m.cols(), m.rows()), (640, 480));
        xs.push(bright_x(&m));
    }
    assert_eq!(xs.len(), 25);
    for (i, x) in xs.iter().enumerate() {
        assert!(
            (x - (20 + 10 * i as i32)).abs() <= 2,
            "frame {i}: square at {x}"
        );
    }
    cap.rewind().unwrap();
    let first = cap.read().unwrap().unwrap();
    assert!((bright_x(&first) - 20).abs() <= 2);
}

#[test]
fn a_folder_of_images_reads_in_name_order() {
    let dir = tempfile::tempdir().unwrap();
    png_frames(dir.path(), &[3, 0, 2, 1]);
    std::fs::write(dir.path().join("notes.txt"), "not an image").unwrap();
    let spec = SourceSpec::parse(dir.path().to_str().unwrap()).unwrap();
    let mut cap = Capture::open(&spec, CaptureRequest::default()).unwrap();
    assert_eq!(cap.frame_count(), Some(4));
    let mut xs = Vec::new();
    while let Some(m) = cap.read().unwrap() {
        xs.push(bright_x(&m));
    }
    assert_eq!(xs, vec![20, 30, 40, 50], "PNG is lossless");
}

#[test]
fn sources_that_cannot_open_are_errors_naming_them() {
    let e = SourceSpec::parse("/nonexistent/video.avi")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/video.avi"), "{e}");
    let e = Capture::open(
        &SourceSpec::parse("/dev/video97").unwrap(),
        CaptureRequest::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("/dev/video97") && e.contains("missing or busy"),
        "{e}"
    );
    let e = Capture::open(&SourceSpec::Index(63), CaptureRequest::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("camera 63"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let bogus = dir.path().join("bogus.avi");
    std::fs::write(&bogus, b"RIFF....AVI garbage").unwrap();
    let e = Capture::open(
        &SourceSpec::parse(bogus.to_str().unwrap()).unwrap(),
        CaptureRequest::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("bogus.avi"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    let e = Capture::open(
        &SourceSpec::parse(empty.path().to_str().unwrap()).unwrap(),
        CaptureRequest::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("no images"), "{e}");
    assert!(SourceSpec::parse("-1").is_err());
}

#[test]
fn drop_counter_counts_gaps_in_capture_stamps() {
    let mut d = DropCounter::new(30.0);
    let p = 33_333_333i64;
    assert_eq!(d.frame(0), 0);
    assert_eq!(d.frame(p), 0);
    assert_eq!(d.frame(2 * p + 3_000_000), 0, "jitter is not a drop");
    assert_eq!(d.frame(5 * p), 2);
    assert_eq!(d.frame(6 * p), 0);
    assert_eq!(d.dropped(), 2);
}

#[test]
fn bgr_frames_are_decoded_into_buffers_of_their_own_and_match_the_mat_read() {
    let dir = tempfile::tempdir().unwrap();
    let (_, spec) = square_video(dir.path(), 6);
    let mut by_mat = Capture::open(&spec, CaptureRequest::default()).unwrap();
    let mut by_vec = Capture::open(&spec, CaptureRequest::default()).unwrap();
    let mut n = 0;
    while let Some(f) = by_vec.read_bgr().unwrap() {
        let m = by_mat.read().unwrap().unwrap();
        assert_eq!((f.width, f.height), (640, 480));
        assert_eq!(
            f.data,
            m.data_bytes().unwrap(),
            "frame {n}: the same pixels"
        );
        n += 1;
    }
    assert!(by_mat.read().unwrap().is_none());
    assert_eq!(n, 6);
    // the first frame is copied out of OpenCV's Mat (its size was unknown), the rest are
    // decoded straight into their buffers
    assert_eq!(by_vec.read_counts(), (5, 1));
    by_vec.rewind().unwrap();
    assert!(by_vec.read_bgr().unwrap().is_some());
}

#[test]
fn a_folders_images_are_read_as_bgr_frames_with_one_copy() {
    let dir = tempfile::tempdir().unwrap();
    png_frames(dir.path(), &[0, 1]);
    let spec = SourceSpec::parse(dir.path().to_str().unwrap()).unwrap();
    let mut cap = Capture::open(&spec, CaptureRequest::default()).unwrap();
    let f = cap.read_bgr().unwrap().unwrap();
    assert_eq!(f.data.len(), 640 * 480 * 3);
    assert!(cap.read_bgr().unwrap().is_some());
    assert!(cap.read_bgr().unwrap().is_none());
    assert_eq!(cap.read_counts(), (0, 2));
}
