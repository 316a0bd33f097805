//! A rendered scene shared by the tests: a textured table plane and two textured objects that
//! move by known transforms in front of a known pinhole camera.
#![allow(dead_code)]

use feelforce_geometry::PinholeCamera;
use feelforce_scene::render::{Occluder, noise_texture, project, render_scene};
use feelforce_vision::render::PlaneTexture;
use nalgebra::{Isometry3, Matrix3, Point2, Translation3, UnitQuaternion, Vector3};
use opencv::core::Mat;

pub struct Scene {
    pub camera: PinholeCamera,
    pub background: PlaneTexture,
    pub background_pose: Isometry3<f64>,
    pub objects: Vec<PlaneTexture>,
}

impl Scene {
    pub fn new(seed: u64) -> Self {
        let camera = PinholeCamera::new(
            "camera_1",
            640,
            480,
            Matrix3::new(600.0, 0.0, 319.5, 0.0, 600.0, 239.5, 0.0, 0.0, 1.0),
            &[],
            Isometry3::identity(),
        )
        .expect("camera");
        Self {
            camera,
            background: noise_texture(seed, 900, 700, 600.0).expect("bg"),
            background_pose: Isometry3::translation(-0.75, -0.58, 1.0),
            objects: vec![
                noise_texture(seed + 1, 200, 160, 1600.0).expect("obj"),
                noise_texture(seed + 2, 150, 150, 1500.0).expect("obj"),
            ],
        }
    }

    pub fn render(&self, poses: &[Isometry3<f64>], occluders: &[Occluder]) -> Mat {
        let objs: Vec<_> = self
            .objects
            .iter()
            .zip(poses)
            .map(|(t, p)| (t, *p))
            .collect();
        render_scene(
            &self.camera,
            (&self.background, &self.background_pose),
            &objs,
            occluders,
        )
        .expect("render")
    }

    pub fn project(&self, pose: &Isometry3<f64>, plane_m: Point2<f64>) -> Point2<f64> {
        project(&self.camera, pose, plane_m).expect("in front")
    }

    /// Points well inside object `o` (plane metres), a 3 x 2 grid.
    pub fn object_points(&self, o: usize) -> Vec<Point2<f64>> {
        let t = &self.objects[o];
        let (w, h) = (t.width_m(), t.height_m());
        (0..6)
            .map(|k| {
                Point2::new(
                    w * (0.25 + 0.25 * (k % 3) as f64),
                    h * (0.3 + 0.4 * (k / 3) as f64),
                )
            })
            .collect()
    }
}

/// Pose of object `o` at time `s` in [0, 1]: translation, in-plane rotation, a little tilt.
pub fn moving_pose(o: usize, s: f64) -> Isometry3<f64> {
    let (x0, y0) = if o == 0 { (-0.16, -0.10) } else { (0.05, 0.02) };
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (0.35 - 0.2 * o as f64) * s)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.15 * s);
    Isometry3::from_parts(
        Translation3::new(
            x0 + 0.06 * s,
            y0 + 0.03 * s * (1.0 - 2.0 * o as f64),
            0.75 - 0.08 * s,
        ),
        rot,
    )
}

pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
