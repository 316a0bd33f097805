//! Scene points through real dataflows: a rendered two-camera recording of textured objects on
//! a textured table (objects moving by known transforms) is replayed into ff-point-tracker with
//! an annotation made on *another* demo (the objects elsewhere), so the tracker must propagate
//! the points to the stream's first frame, then track them; ff-triangulator turns them into 3D
//! points, which must match the known object points in the base frame.

use feelforce_geometry::{Calibration, PinholeCamera, base_from_camera_looking_at};
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_scene::render::{noise_texture, render_scene};
use feelforce_scene::{AnnotatedPoint, Annotation, CameraAnnotation};
use feelforce_schemas::{ArrowMessage, Header, Keypoints2d, Points3d};
use feelforce_tests::{Flow, decode_all, read_recording, text};
use feelforce_vision::convert::image_from_mat;
use feelforce_vision::opencv::core::Mat;
use feelforce_vision::render::PlaneTexture;
use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};

fn camera(id: &str, eye: Point3<f64>) -> PinholeCamera {
    PinholeCamera::new(
        id,
        640,
        480,
        Matrix3::new(600.0, 0.0, 319.5, 0.0, 600.0, 239.5, 0.0, 0.0, 1.0),
        &[],
        base_from_camera_looking_at(eye, Point3::new(0.45, 0.0, 0.0), Vector3::z()),
    )
    .expect("camera")
}

/// A texture lying face up at `xy` (base frame, metres) turned by `yaw`, top at height `z`.
fn lying(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    // Plane z (into the texture) points down; plane x along base x turned by yaw.
    let face_up = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
    ));
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * face_up,
    )
}

struct World {
    cams: Vec<PinholeCamera>,
    table: PlaneTexture,
    objects: Vec<PlaneTexture>,
}

impl World {
    fn new() -> Self {
        Self {
            cams: vec![
                camera("camera_1", Point3::new(0.45, -0.55, 0.6)),
                camera("camera_2", Point3::new(0.95, 0.35, 0.55)),
            ],
            table: noise_texture(5, 800, 640, 800.0).expect("table"),
            objects: vec![
                noise_texture(6, 150, 110, 1000.0).expect("box"),
                noise_texture(7, 120, 120, 1000.0).expect("box"),
            ],
        }
    }

    fn render(&self, cam: usize, poses: &[Isometry3<f64>]) -> Mat {
        let c = &self.cams[cam];
        let inv = c.base_from_camera.inverse();
        let table = inv * lying(0.0, 0.4, 0.0, 0.0);
        let objs: Vec<_> = self
            .objects
            .iter()
            .zip(poses)
            .map(|(t, p)| (t, inv * p))
            .collect();
        render_scene(c, (&self.table, &table), &objs, &[]).expect("render")
    }

    /// The tracked points: 4 per object, in plane metres.
    fn plane_points(&self) -> Vec<(usize, Point2<f64>)> {
        let mut v = Vec::new();
        for (o, t) in self.objects.iter().enumerate() {
            for (fx, fy) in [(0.3, 0.3), (0.7, 0.3), (0.3, 0.7), (0.7, 0.7)] {
                v.push((o, Point2::new(fx * t.width_m(), fy * t.height_m())));
            }
        }
        v
    }

    fn base_points(&self, poses: &[Isometry3<f64>]) -> Vec<Point3<f64>> {
        self.plane_points()
            .iter()
            .map(|(o, p)| poses[*o] * Point3::new(p.x, p.y, 0.0))
            .collect()
    }
}

fn poses_at(i: usize) -> [Isometry3<f64>; 2] {
    let s = i as f64 / 30.0;
    [
        lying(0.35 + 0.08 * s, -0.12 + 0.03 * s, 0.03, 0.1 + 0.3 * s),
        lying(0.52, 0.2 - 0.05 * s, 0.05, -0.2),
    ]
}

/// The annotation, made on another demo (objects elsewhere), with its frames; returns the names.
fn write_annotation(world: &World, path: &std::path::Path) -> Vec<String> {
    let dir = path.parent().expect("dir");
    let other = [
        lying(0.42, -0.02, 0.03, -0.3),
        lying(0.55, 0.12, 0.05, 0.25),
    ];
    let other_truth = world.base_points(&other);
    let names: Vec<String> = (0..other_truth.len()).map(|k| format!("p{k}")).collect();
    let mut ann = Annotation {
        version: 1,
        source: Some("other_demo.mcap".into()),
        frame_index: 0,
        cameras: Default::default(),
    };
    for (c, cam) in world.cams.iter().enumerate() {
        let img = world.render(c, &other);
        let file = format!("scene.{}.png", cam.id);
        assert!(
            feelforce_vision::opencv::imgcodecs::imwrite_def(dir.join(&file), &img).expect("png")
        );
        let points = other_truth
            .iter()
            .zip(&names)
            .map(|(p, n)| {
                let px = cam.project(p).expect("in view");
                AnnotatedPoint {
                    name: n.clone(),
                    u_px: px.x,
                    v_px: px.y,
                    confidence: None,
                    needs_review: false,
                }
            })
            .collect();
        ann.cameras.insert(
            cam.id.clone(),
            CameraAnnotation {
                width: 640,
                height: 480,
                image: Some(file),
                stamp_ns: None,
                points,
            },
        );
    }
    ann.save(path).expect("annotation");
    names
}

/// A two-camera recording of `frames` rendered frames of the moving objects.
fn write_demo(world: &World, path: &std::path::Path, frames: usize) {
    let mut w = LogWriter::create(path, WriteOptions::default()).expect("mcap");
    for i in 0..frames {
        let stamp = 1_000_000_000 + i as i64 * 33_333_333;
        for (c, cam) in world.cams.iter().enumerate() {
            let img = image_from_mat(
                &world.render(c, &poses_at(i)),
                Header::new(stamp, cam.id.clone()).with_seq(i as i64),
                false,
            )
            .expect("image");
            let (a, m) = img.to_arrow().expect("arrow");
            w.write(&cam.id, &a, &m, stamp as u64, stamp as u64)
                .expect("write");
        }
    }
    w.finish().expect("finish");
}

#[test]
fn propagate_points_cli_writes_a_per_demo_annotation_at_the_true_pixels() {
    let dir = tempfile::tempdir().expect("tmp");
    let world = World::new();
    let names = write_annotation(&world, &dir.path().join("scene.yml"));
    write_demo(&world, &dir.path().join("demo_007.mcap"), 2);
    let out = std::process::Command::new(feelforce_tests::node_bin("feelforce"))
        .args(["propagate-points", "--annotation"])
        .arg(dir.path().join("scene.yml"))
        .arg(dir.path().join("demo_007.mcap"))
        .arg("--out-dir")
        .arg(dir.path().join("annotations"))
        .output()
        .expect("feelforce");
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("16 of 16 points placed"), "{stdout}");
    let path = dir.path().join("annotations/demo_007.scene.yml");
    let a = Annotation::load(&path).expect("propagated annotation");
    assert_eq!(a.point_names(), names);
    let truth = world.base_points(&poses_at(0));
    for cam in &world.cams {
        for (p, t) in a.cameras[&cam.id].points.iter().zip(&truth) {
            let px = cam.project(t).expect("in view");
            let e = (Point2::new(p.u_px, p.v_px) - px).norm();
            assert!(e < 1.0, "{} {}: {e:.2} px off", cam.id, p.name);
            assert!(!p.needs_review && p.confidence.unwrap_or(0.0) >= 0.7);
        }
        // The demo's own first frame is written beside it, so the file can be annotated again.
        assert!(a.load_image(&path, &cam.id).expect("frame").is_some());
    }
}

#[test]
fn annotated_points_are_propagated_tracked_and_triangulated_in_a_dataflow() {
    let flow = Flow::new(
        r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/demo.mcap", FF_REPLAY_SPEED: "0" }
    outputs: [camera_1, camera_2]
  - id: tracker
    path: ff-point-tracker
    env: { FF_TRACKER_ANNOTATION: "{dir}/scene.yml" }
    inputs:
      camera_1: { source: replay/camera_1, queue_size: 1000, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 1000, queue_policy: backpressure }
    outputs: [points]
  - id: triangulator
    path: ff-triangulator
    env: { FF_TRIANGULATOR_CALIBRATION: "{dir}/calibration.yml" }
    inputs:
      scene: { source: tracker/points, queue_size: 1000, queue_policy: backpressure }
    outputs: [points]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      points_2d: { source: tracker/points, queue_size: 1000, queue_policy: backpressure }
      points_3d: { source: triangulator/points, queue_size: 1000, queue_policy: backpressure }
"#,
    );
    let world = World::new();
    let cal = Calibration {
        frame_id: "base".into(),
        cameras: world
            .cams
            .iter()
            .map(|c| (c.id.clone(), c.clone()))
            .collect(),
    };
    std::fs::write(flow.path("calibration.yml"), cal.to_yaml()).expect("calibration");

    let names = write_annotation(&world, &flow.path("scene.yml"));
    let frames = 30;
    write_demo(&world, &flow.path("demo.mcap"), frames);

    let out = flow.run(180);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let p2: Vec<Keypoints2d> = decode_all(&rec["points_2d"]);
    assert_eq!(p2.len(), 2 * frames, "one point message per image");
    assert!(
        p2.iter()
            .all(|k| k.point_set == "scene" && k.points.len() == names.len())
    );
    let p3: Vec<Points3d> = decode_all(&rec["points_3d"]);
    assert_eq!(p3.len(), frames, "one 3D set per frame pair");
    let mut errs = Vec::new();
    let mut invalid = 0;
    for set in &p3 {
        let i = ((set.header.stamp_ns - 1_000_000_000) as f64 / 33_333_333.0).round() as usize;
        let truth = world.base_points(&poses_at(i));
        for (p, t) in set.points.iter().zip(&truth) {
            if p.valid {
                errs.push((p.position_m - t).norm());
            } else {
                invalid += 1;
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    let med = errs[errs.len() / 2];
    let worst = errs[errs.len() - 1];
    let lost: Vec<(String, usize, usize)> = p2
        .iter()
        .flat_map(|k| {
            let i = ((k.header.stamp_ns - 1_000_000_000) as f64 / 33_333_333.0).round() as usize;
            k.points
                .iter()
                .enumerate()
                .filter(|(_, p)| !p.visible)
                .map(move |(j, _)| (k.header.frame_id.clone(), i, j))
        })
        .collect();
    assert!(
        invalid <= frames * names.len() / 20,
        "{invalid} invalid 3D points; lost 2D (camera, frame, point): {lost:?}"
    );
    assert!(
        med < 0.002 && worst < 0.006,
        "3D error median {med} m, worst {worst} m"
    );
}
