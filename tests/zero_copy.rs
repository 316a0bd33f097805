//! Full-frame copies from the camera source to the hand detector's networks (issue #23).
//!
//! The path as the nodes run it, in this process: `ff-camera-source`'s `CameraSource` reads a
//! 640x480 MJPG video (bgr8), the frame is encoded as the node sends it (`into_arrow`), dora's
//! copy into its shared memory is made here explicitly (what `send_output` does with an Arrow
//! array), the array is decoded as `ff-keypoint-detector` decodes its input (`from_arrow`) and
//! given to its `KeypointDetector` (the MediaPipe models on ONNX Runtime).
//!
//! Counted two ways: every allocation of at least a frame's size, by Rust, OpenCV or ONNX
//! Runtime (this binary interposes the C allocator; a copy of a frame into a new buffer needs
//! one), and that the bytes stay at the same address from hop to hop. Allowed: dora's own copy,
//! and the first frame of a video (its size is not known before it is decoded).

#![allow(clippy::missing_safety_doc)]

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use arrow::array::{Array, UInt8Array};
use clap::Parser as _;
use feelforce_schemas::{ArrowMessage, Image};
use feelforce_vision::opencv::core::{Mat, Size};
use feelforce_vision::opencv::prelude::*;

const W: i32 = 640;
const H: i32 = 480;
const FRAME_BYTES: usize = (W * H * 3) as usize;

static COUNTING: AtomicBool = AtomicBool::new(false);
static FRAME_ALLOCS: AtomicU64 = AtomicU64::new(0);

// The C allocator, interposed: this binary's `malloc` family is the process's (libopencv,
// libonnxruntime and Rust's allocator all call it), counted and passed on to glibc's. Each
// function's safety contract is the C standard's for the function of its name.
unsafe extern "C" {
    fn __libc_malloc(n: usize) -> *mut c_void;
    fn __libc_calloc(n: usize, size: usize) -> *mut c_void;
    fn __libc_realloc(p: *mut c_void, n: usize) -> *mut c_void;
    fn __libc_memalign(align: usize, n: usize) -> *mut c_void;
    fn __libc_free(p: *mut c_void);
}

fn note(n: usize) {
    if n >= FRAME_BYTES && COUNTING.load(Ordering::Relaxed) {
        FRAME_ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn malloc(n: usize) -> *mut c_void {
    note(n);
    unsafe { __libc_malloc(n) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
    note(n.saturating_mul(size));
    unsafe { __libc_calloc(n, size) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn realloc(p: *mut c_void, n: usize) -> *mut c_void {
    note(n);
    unsafe { __libc_realloc(p, n) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn free(p: *mut c_void) {
    unsafe { __libc_free(p) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn memalign(align: usize, n: usize) -> *mut c_void {
    note(n);
    unsafe { __libc_memalign(align, n) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn aligned_alloc(align: usize, n: usize) -> *mut c_void {
    note(n);
    unsafe { __libc_memalign(align, n) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn posix_memalign(out: *mut *mut c_void, align: usize, n: usize) -> i32 {
    if !align.is_power_of_two() || !align.is_multiple_of(std::mem::size_of::<*mut c_void>()) {
        return libc::EINVAL;
    }
    note(n);
    let p = unsafe { __libc_memalign(align, n) };
    if p.is_null() {
        return libc::ENOMEM;
    }
    unsafe { *out = p };
    0
}

/// Frame-sized allocations (Rust's or C/C++'s) made by `f`.
fn frame_allocs<T>(f: impl FnOnce() -> T) -> (T, u64) {
    FRAME_ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let out = f();
    COUNTING.store(false, Ordering::SeqCst);
    (out, FRAME_ALLOCS.load(Ordering::SeqCst))
}

/// A 640x480 MJPG video of a real hand photo moving.
fn hand_video(dir: &std::path::Path, frames: usize) -> std::path::PathBuf {
    let photos = feelforce_hands::photos::photo_dir().expect("FF_HAND_PHOTOS (scripts/setup.sh)");
    let photo = feelforce_hands::photos::load_photo(&photos, "handDst.jpg").unwrap();
    let mut resized = Mat::default();
    feelforce_vision::opencv::imgproc::resize_def(&photo, &mut resized, Size::new(W, H)).unwrap();
    let path = dir.join("hand.avi");
    let mut sink =
        feelforce_vision::capture::VideoSink::create(&path, W as u32, H as u32, 30.0, *b"MJPG")
            .unwrap();
    for f in feelforce_hands::photos::moving_sequence(&resized, frames).unwrap() {
        sink.write(&f).unwrap();
    }
    sink.finish().unwrap()
}

#[test]
fn camera_frames_reach_the_detector_with_no_copy_but_doras() {
    let dir = tempfile::tempdir().unwrap();
    let video = hand_video(dir.path(), 12);
    let mut source = feelforce_camera_source::CameraSource::open(
        feelforce_camera_source::Config::try_parse_from([
            "ff-camera-source",
            "--source",
            video.to_str().unwrap(),
            "--pace",
            "unpaced",
            "--camera-id",
            "camera_1",
        ])
        .unwrap(),
    )
    .unwrap();
    let mut detector = feelforce_keypoint_detector::KeypointDetector::new(
        &feelforce_keypoint_detector::Config::try_parse_from([
            "ff-keypoint-detector",
            "--cameras",
            "camera_1",
            "--image-size",
            "640x480",
        ])
        .unwrap(),
    )
    .unwrap();
    // the first frame: its size is learnt (one copy out of OpenCV's Mat); the first two: the
    // models warm up (the palm model, then the landmark model on the tracked region, whose first
    // run grows ONNX Runtime's memory arena by one frame-sized block)
    for _ in 0..2 {
        let first = source.next(|| 0).unwrap().unwrap();
        detector.push(&first.image).unwrap();
    }

    let mut frames = 0;
    let mut hands = 0;
    loop {
        let (frame, read_allocs) = frame_allocs(|| source.next(|| 0).unwrap());
        let Some(frame) = frame else { break };
        // the capture: one buffer per frame, which OpenCV's decoder writes into
        assert_eq!(
            read_allocs, 1,
            "frame {frames}: allocations in the camera read"
        );
        let image = frame.image;
        let pixels = image.data.as_ptr();

        // the node's encoding: the array's values are the image's bytes
        let ((array, meta), enc_allocs) = frame_allocs(|| image.into_arrow().unwrap());
        assert_eq!(enc_allocs, 0, "frame {frames}: allocations in the encoding");
        let values = array.as_any().downcast_ref::<UInt8Array>().unwrap();
        assert_eq!(values.values().as_ptr(), pixels, "encoded without a copy");

        // dora's copy into its shared memory (not ours to remove)
        let shared = UInt8Array::from(values.values().to_vec());
        let in_dora = shared.values().as_ptr();
        let shared: std::sync::Arc<dyn Array> = std::sync::Arc::new(shared);

        // the detector's decoding, its Mat and the networks
        let ((decoded, keypoints), det_allocs) = frame_allocs(|| {
            let decoded = Image::from_arrow(shared.as_ref(), &meta).unwrap();
            let keypoints = detector.push(&decoded).unwrap();
            (decoded, keypoints)
        });
        assert_eq!(decoded.data.as_ptr(), in_dora, "decoded without a copy");
        let view = feelforce_vision::convert::mat_view(&decoded).unwrap();
        assert_eq!(
            view.data(),
            in_dora,
            "OpenCV reads the decoded bytes where they are"
        );
        assert_eq!(
            det_allocs, 0,
            "frame {frames}: frame-sized allocations in decoding and detection"
        );
        hands += usize::from(keypoints.points.iter().any(|p| p.confidence > 0.0));
        frames += 1;
    }
    assert_eq!(frames, 10);
    assert!(
        hands >= 8,
        "the detector found the hand in {hands} of {frames} frames"
    );
}
