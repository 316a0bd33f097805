use super::*;
use feelforce_schemas::{Header, ImageEncoding};

fn cfg(args: &[&str]) -> Config {
    let mut all = vec!["ff-keypoint-detector"];
    all.extend_from_slice(args);
    Config::parse_from(all)
}

fn image(camera: &str, w: u32, h: u32) -> Image {
    Image {
        header: Header::new(5, camera),
        encoding: ImageEncoding::Bgr8,
        width: w,
        height: h,
        data: vec![0; (w * h * 3) as usize].into(),
    }
}

#[test]
fn configuration_errors_name_the_setting() {
    for (args, want) in [
        (&["--point-set", "hand"][..], "FF_DETECTOR_POINT_SET"),
        (&["--mode", "video"][..], "FF_DETECTOR_MODE"),
        (&["--complexity", "3"][..], "FF_DETECTOR_COMPLEXITY"),
        (&["--image-size", "640"][..], "WIDTHxHEIGHT"),
        (&["--image-size", "0x480"][..], "WIDTHxHEIGHT"),
        (&["--workers", "0"][..], "FF_DETECTOR_WORKERS"),
        (&["--workers", "17"][..], "FF_DETECTOR_WORKERS=17"),
        (&["--threads", "65"][..], "FF_DETECTOR_THREADS=65"),
        (&["--min-detection=-1"][..], "FF_DETECTOR_MIN_DETECTION=-1"),
        (
            &["--min-presence", "nan"][..],
            "FF_DETECTOR_MIN_PRESENCE=NaN",
        ),
    ] {
        // checked before the models are looked for
        let c = cfg(&[args, &["--models", "/nonexistent"]].concat());
        let e = c.validate().unwrap_err();
        assert!(e.to_string().contains(want), "{args:?}: {e}");
        let e = KeypointDetector::new(&c).err().unwrap();
        assert!(e.to_string().contains(want), "{args:?}: {e}");
        assert!(e.is_fatal(), "{args:?}");
    }
    assert!(cfg(&[]).validate().is_ok());
    assert_eq!(parse_size(" 640x480 ").unwrap(), Some((640, 480)));
}

#[test]
fn frames_without_a_hand_keep_their_rows_and_bad_frames_are_refused() {
    let mut det = KeypointDetector::new(&cfg(&[
        "--cameras",
        "camera_1,camera_2",
        "--image-size",
        "64x48",
        "--point-set",
        "ftf9",
    ]))
    .unwrap();
    let k = det.push(&image("camera_1", 64, 48)).unwrap();
    assert_eq!(k.points.len(), 9);
    assert!(
        k.points
            .iter()
            .all(|p| !p.visible && p.u_px.is_nan() && p.confidence == 0.0)
    );
    assert_eq!(
        (k.header.frame_id.as_str(), k.header.stamp_ns),
        ("camera_1", 5)
    );
    let e = det.push(&image("camera_9", 64, 48)).unwrap_err();
    assert!(e.to_string().contains("camera_9") && !e.is_fatal(), "{e}");
    let e = det.push(&image("camera_2", 640, 480)).unwrap_err();
    assert!(
        e.to_string().contains("640x480") && e.to_string().contains("64x48"),
        "{e}"
    );
    let mut short = image("camera_2", 64, 48);
    short.data = short.data[..100].into();
    let e = det.push(&short).unwrap_err();
    assert!(e.to_string().contains("bytes"), "{e}");
    assert_eq!(det.counts()["camera_1"], (1, 0));
}
