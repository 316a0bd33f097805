//! A demonstration folder in the authors' exact layout, written the way their collector writes
//! it (Python's pickle with a PosixPath inside, h5py with gzip, OpenCV video), imports with the
//! same numbers.

use std::path::{Path, PathBuf};
use std::process::Command;

use feelforce_import::{ImportOptions, import_demo, unix_ns};
use feelforce_mcap::{LogReader, ReadItem};
use feelforce_schemas::{AnySkinFrame, ArrowMessage, ForceSample, Image};
use feelforce_vision::capture::{Capture, SourceSpec, VideoSink};
use feelforce_vision::opencv::core::{CV_8UC3, Mat, Scalar};
use feelforce_vision::opencv::prelude::*;

fn python() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    assert!(p.is_file(), "{} missing: run scripts/setup.sh", p.display());
    p
}

const T0: f64 = 1_717_000_000.0; // unix seconds

/// Writes the folder; `frames` per camera, `timestamps` per camera (may differ to test the
/// mismatch report), 200 Hz glove over the same span.
fn write_folder(dir: &Path, frames: [i32; 2], timestamps: [usize; 2], glove_rows: usize) {
    for (k, cam) in [1, 2].into_iter().enumerate() {
        let mut sink = VideoSink::create(
            &dir.join(format!("cam_{cam}_rgb_video.avi")),
            640,
            480,
            30.0,
            *b"XVID",
        )
        .or_else(|_| {
            VideoSink::create(
                &dir.join(format!("cam_{cam}_rgb_video.avi")),
                640,
                480,
                30.0,
                *b"MJPG",
            )
        })
        .unwrap();
        for i in 0..frames[k] {
            let mut m =
                Mat::new_rows_cols_with_default(480, 640, CV_8UC3, Scalar::all(30.0)).unwrap();
            let r =
                feelforce_vision::opencv::core::Rect::new(40 + 8 * i, 100 + 60 * k as i32, 80, 80);
            feelforce_vision::opencv::imgproc::rectangle(
                &mut m,
                r,
                Scalar::new(200.0, 120.0, 50.0, 0.0),
                -1,
                8,
                0,
            )
            .unwrap();
            sink.write(&m).unwrap();
        }
        sink.finish().unwrap();
    }
    let script = format!(
        r#"
import pickle, time, pathlib, numpy as np, h5py, sys
d = pathlib.Path(sys.argv[1])
t0 = {T0}
for cam, n in ((1, {t1}), (2, {t2})):
    ts = [ (t0 + 0.0333 * i + 0.004 * cam) * 1000.0 for i in range(n) ]   # milliseconds
    meta = dict(cam_idx=cam, width=640, height=480, fps=30, filename=d / f"cam_{{cam}}_rgb_video.avi",
                record_start_time=t0, record_end_time=t0 + 4, num_image_frames=n, timestamps=ts)
    with open(d / f"cam_{{cam}}_rgb_video.metadata", "wb") as f:
        pickle.dump(meta, f)
rows = {rows}
ts = np.array([t0 + 0.005 * i for i in range(rows)], dtype=np.float64)
vals = np.zeros((rows, 15), dtype=np.float32)
for i in range(rows):
    for m in range(5):
        vals[i, 3*m:3*m+3] = (100 + 10*m, -50 + 5*m, 200 - 20*m)
    vals[i, 2] += 150.0 * np.sin(np.pi * min(i, 100) / 100.0) if i >= 20 else 0.0
hist = np.repeat(vals[:, None, :], 2, axis=1)
with h5py.File(d / "reskin_sensor_values.h5", "w") as hf:
    for key, data in (("timestamp", ts), ("sensor_values", vals), ("sensor_history", hist)):
        hf.create_dataset(key, data=data, compression="gzip", compression_opts=6)
"#,
        t1 = timestamps[0],
        t2 = timestamps[1],
        rows = glove_rows
    );
    let out = Command::new(python())
        .arg("-c")
        .arg(script)
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read(path: &Path) -> std::collections::BTreeMap<String, Vec<(Vec<u8>, u64)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut by: std::collections::BTreeMap<String, Vec<(Vec<u8>, u64)>> = Default::default();
    for item in LogReader::new(&bytes).unwrap() {
        match item {
            ReadItem::Message(m) => by
                .entry(m.channel.topic.clone())
                .or_default()
                .push((m.data.to_vec(), m.log_time)),
            ReadItem::Problem(p) => panic!("{p:?}"),
        }
    }
    by
}

fn decode<M: ArrowMessage>(topic: &str, data: &[u8]) -> M {
    let (a, meta) = feelforce_mcap::codec::decode(topic, data).unwrap();
    M::from_arrow(a.as_ref(), &meta).unwrap()
}

#[test]
fn an_authors_demo_folder_imports_with_its_stamps_frames_and_forces() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path(), [40, 40], [40, 40], 300);
    let out = dir.path().join("demo.mcap");
    let report = import_demo(dir.path(), &out, &ImportOptions::default()).unwrap();
    assert_eq!(report.frames["camera_1"], 40);
    assert_eq!(report.frames["camera_2"], 40);
    assert_eq!(report.unmatched["camera_1"], 0);
    assert_eq!(report.glove_frames, 300);
    assert_eq!(report.force_samples, 295);
    assert_eq!(report.backwards_stamps, 0);
    let rec = read(&out);
    // Written in stamp order across topics.
    let mut all: Vec<u64> = rec.values().flatten().map(|(_, t)| *t).collect();
    let sorted = {
        let mut s = all.clone();
        s.sort();
        s
    };
    all.sort_by_key(|t| *t);
    assert_eq!(all, sorted);
    for (k, cam) in ["camera_1", "camera_2"].into_iter().enumerate() {
        let mut cap = Capture::open(
            &SourceSpec::Video(dir.path().join(format!("cam_{}_rgb_video.avi", k + 1))),
            Default::default(),
        )
        .unwrap();
        for (i, (data, _)) in rec[cam].iter().enumerate() {
            let im: Image = decode(cam, data);
            let want_ns =
                unix_ns((T0 + 0.0333 * i as f64 + 0.004 * (k + 1) as f64) * 1000.0).unwrap();
            assert!(
                (im.header.stamp_ns - want_ns).abs() < 1_000,
                "{cam} frame {i}"
            );
            assert_eq!(im.header.seq, Some(i as i64));
            let frame = cap.read().unwrap().unwrap();
            assert_eq!(
                &im.data[..],
                frame.data_bytes().unwrap(),
                "{cam} frame {i}: pixels"
            );
        }
    }
    let glove: Vec<AnySkinFrame> = rec["glove"]
        .iter()
        .map(|(d, _)| decode("glove", d))
        .collect();
    assert_eq!(glove[7].magnetometers[3].by, -35.0);
    assert!(
        glove[0].magnetometers[0].temperature_c.is_nan(),
        "temperature was not recorded"
    );
    assert!((glove[10].header.stamp_ns - unix_ns(T0 + 0.05).unwrap()).abs() < 1_000);
    let force: Vec<ForceSample> = rec["force"]
        .iter()
        .map(|(d, _)| decode("force", d))
        .collect();
    for (k, f) in force.iter().enumerate() {
        let i = k + 5;
        let want = if i >= 20 {
            150.0 * (std::f64::consts::PI * (i.min(100) as f64) / 100.0).sin()
        } else {
            0.0
        };
        assert!(
            (f.force - want).abs() < 1e-3,
            "row {i}: {} vs {want}",
            f.force
        );
    }
}

#[test]
fn mismatches_are_reported_and_bad_folders_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path(), [30, 30], [28, 30], 50);
    let out = dir.path().join("demo.mcap");
    let report = import_demo(dir.path(), &out, &ImportOptions::default()).unwrap();
    assert_eq!(report.frames["camera_1"], 28);
    assert_eq!(
        report.unmatched["camera_1"], 2,
        "two frames had no timestamp"
    );
    let bytes = std::fs::read(&out).unwrap();
    let meta = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .flatten()
        .find_map(|r| match r {
            mcap::records::Record::Metadata(m) if m.name == "feelforce.import" => {
                Some(m.metadata.clone())
            }
            _ => None,
        });
    assert_eq!(meta.unwrap()["camera_1.unmatched"], "2");

    let empty = tempfile::tempdir().unwrap();
    let e = import_demo(
        empty.path(),
        &empty.path().join("x.mcap"),
        &ImportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("cam_<n>_rgb_video.avi"), "{e}");
    std::fs::write(
        dir.path().join("reskin_sensor_values.h5"),
        b"not hdf5 at all",
    )
    .unwrap();
    let e = import_demo(dir.path(), &out, &ImportOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("reskin_sensor_values.h5") && e.to_string().contains("HDF5"),
        "{e}"
    );
    std::fs::write(
        dir.path().join("cam_2_rgb_video.metadata"),
        b"\x80\x04garbage",
    )
    .unwrap();
    std::fs::remove_file(dir.path().join("reskin_sensor_values.h5")).unwrap();
    let e = import_demo(dir.path(), &out, &ImportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("cam_2_rgb_video.metadata"), "{e}");
}

/// An HDF5 file whose `sensor_values` declares 2^40 x 20 values (h5py writes no data for it:
/// the file is small) is an error naming the dataset, read before anything is allocated.
#[test]
fn an_hdf5_dataset_that_declares_too_much_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let h5 = dir.path().join("reskin_sensor_values.h5");
    let script = format!(
        "import h5py\nwith h5py.File({:?}, 'w') as f:\n    f.create_dataset('timestamp', shape=(1 << 40,), dtype='f8', chunks=(1024,))\n    f.create_dataset('sensor_values', shape=(1 << 40, 20), dtype='f4', chunks=(1024, 20))\n",
        h5.display().to_string()
    );
    let ok = std::process::Command::new(python())
        .args(["-c", &script])
        .status()
        .unwrap();
    assert!(ok.success());
    assert!(std::fs::metadata(&h5).unwrap().len() < 1 << 20);
    let e = feelforce_import::read_reskin(&h5, 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("timestamp") && e.contains("at most"), "{e}");
}
