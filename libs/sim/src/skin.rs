//! Simulated AnySkin sensors: five magnetometers under an elastomer pad. The glove's skin (on
//! the human thumb) and the robot fingertip's skin are separate instances ([`SkinModel::glove`],
//! [`SkinModel::robot_finger`]), each with its own gain, saturation, shear response, field
//! offsets, noise and drift, so a force read on one does not carry to the other by
//! construction: the units are matched by a force calibration of each sensor (a press on a
//! scale, [`scale_press`], whose sensor norms and scale readings `feelforce sim
//! force-calibration` fits with feelforce-anyskin's `ForceCalibration`).
//!
//! Response of the centre magnetometer (index 0, the one the force is read from) to a pad
//! contact with normal force `n` and shear `s` (N): the field moves along `press_dir` by
//! `gain * n / (1 + n / saturation)` (an elastomer stiffens as it is compressed) and along
//! `shear_dir` by `shear_gain * s`; the neighbours by `neighbour_share` of that. Every axis adds
//! Gaussian noise and a slow drift.

use feelforce_schemas::Magnetometer;

use crate::tasks::Rng;

/// Contact on a sensor pad, newtons.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PadForce {
    /// Normal force (sum over the pad's contacts).
    pub normal_n: f64,
    /// Tangential force magnitude (sum over the pad's contacts).
    pub shear_n: f64,
}

/// One simulated AnySkin.
#[derive(Debug, Clone, PartialEq)]
pub struct SkinModel {
    /// Field change per newton of normal force at small forces, raw units.
    pub gain_per_n: f64,
    /// Force at which the normal response is half of `gain_per_n` times the force, N.
    pub saturation_n: f64,
    /// Field change per newton of shear, raw units.
    pub shear_per_n: f64,
    /// Share of the centre's change the four neighbours see.
    pub neighbour_share: f64,
    /// The field at rest per magnetometer, raw units.
    pub offsets: [[f64; 3]; 5],
    /// Direction of the centre's change under pressure (unit vector).
    pub press_dir: [f64; 3],
    /// Direction of its change under shear (unit vector).
    pub shear_dir: [f64; 3],
    /// Noise per axis, raw units (standard deviation).
    pub noise: f64,
    /// Baseline drift, raw units per second.
    pub drift_per_s: f64,
    /// The board's temperature reading, degrees C.
    pub temperature_c: f64,
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / n)
}

impl SkinModel {
    /// The glove's skin on the human thumb pad: a thin pad, 12 raw units per newton at small
    /// forces.
    pub fn glove() -> Self {
        Self {
            gain_per_n: 12.0,
            saturation_n: 30.0,
            shear_per_n: 5.0,
            neighbour_share: 0.15,
            offsets: [
                [112.0, -48.0, 905.0],
                [-60.0, 75.0, 640.0],
                [30.0, 95.0, 700.0],
                [88.0, -20.0, 610.0],
                [-15.0, -70.0, 655.0],
            ],
            press_dir: unit([0.18, -0.1, 0.98]),
            shear_dir: unit([0.9, 0.4, 0.1]),
            noise: 0.4,
            drift_per_s: 0.05,
            temperature_c: 33.0,
        }
    }

    /// The robot fingertip's skin: a thicker elastomer on the Franka finger, 8 raw units per
    /// newton at small forces, saturating sooner, its magnet mounted differently.
    pub fn robot_finger() -> Self {
        Self {
            gain_per_n: 8.0,
            saturation_n: 18.0,
            shear_per_n: 3.5,
            neighbour_share: 0.2,
            offsets: [
                [-35.0, 140.0, 820.0],
                [70.0, -55.0, 590.0],
                [-90.0, 20.0, 735.0],
                [15.0, 110.0, 660.0],
                [60.0, 85.0, 600.0],
            ],
            press_dir: unit([-0.25, 0.15, 0.95]),
            shear_dir: unit([0.3, 0.95, -0.05]),
            noise: 0.6,
            drift_per_s: -0.08,
            temperature_c: 29.5,
        }
    }

    /// The preset of a sensor id: `glove` or `robot_finger`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "glove" => Some(Self::glove()),
            "robot_finger" => Some(Self::robot_finger()),
            _ => None,
        }
    }

    /// The normal response without noise or drift, raw units (the field's move along
    /// `press_dir`).
    pub fn normal_response(&self, normal_n: f64) -> f64 {
        let n = normal_n.max(0.0);
        self.gain_per_n * n / (1.0 + n / self.saturation_n)
    }

    /// One frame at simulated time `t_s` for the pad's contact; noise from `rng`.
    pub fn frame(&self, pad: PadForce, t_s: f64, rng: &mut Rng) -> Vec<Magnetometer> {
        let press = self.normal_response(pad.normal_n);
        let shear = self.shear_per_n * pad.shear_n.max(0.0);
        self.offsets
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let share = if i == 0 { 1.0 } else { self.neighbour_share };
                let mut v = [0.0; 3];
                for k in 0..3 {
                    v[k] = b[k]
                        + self.drift_per_s * t_s
                        + share * (press * self.press_dir[k] + shear * self.shear_dir[k])
                        + self.noise * rng.gauss();
                }
                Magnetometer {
                    temperature_c: self.temperature_c as f32,
                    bx: v[0] as f32,
                    by: v[1] as f32,
                    bz: v[2] as f32,
                }
            })
            .collect()
    }
}

/// The scale's readings of a calibration press, N: from 0 up to `max_n` and back in `steps`
/// levels each way.
pub fn scale_levels(max_n: f64, steps: usize) -> Vec<f64> {
    let steps = steps.max(1);
    let up = (0..=steps).map(|i| max_n * i as f64 / steps as f64);
    let down = (0..steps).rev().map(|i| max_n * i as f64 / steps as f64);
    up.chain(down).collect()
}

/// Frames of pressing the pad straight down onto a scale (the project's force calibration, as
/// on the rig): `rest_frames` frames untouched (the reader's baseline), then `frames_per_level`
/// frames at each scale level of [`scale_levels`] (no shear: a straight press). Returns every
/// frame with the scale's reading at its instant, at `hz` from 0 s.
pub fn scale_press(
    model: &SkinModel,
    levels_n: &[f64],
    rest_frames: usize,
    frames_per_level: usize,
    hz: f64,
    seed: u64,
) -> Vec<(f64, Vec<Magnetometer>)> {
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    let mut i = 0usize;
    let mut push = |n: f64, out: &mut Vec<(f64, Vec<Magnetometer>)>, rng: &mut Rng| {
        let t = i as f64 / hz;
        i += 1;
        let pad = PadForce {
            normal_n: n,
            shear_n: 0.0,
        };
        out.push((n, model.frame(pad, t, rng)));
    };
    for _ in 0..rest_frames {
        push(0.0, &mut out, &mut rng);
    }
    for &n in levels_n {
        for _ in 0..frames_per_level {
            push(n, &mut out, &mut rng);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm0(f: &[Magnetometer], b: &[Magnetometer]) -> f64 {
        let d = [
            f64::from(f[0].bx - b[0].bx),
            f64::from(f[0].by - b[0].by),
            f64::from(f[0].bz - b[0].bz),
        ];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    #[test]
    fn the_two_sensors_read_the_same_press_differently() {
        let (g, r) = (SkinModel::glove(), SkinModel::robot_finger());
        let mut rng = Rng::new(1);
        let quiet = |m: &SkinModel| SkinModel {
            noise: 0.0,
            drift_per_s: 0.0,
            ..m.clone()
        };
        let (gq, rq) = (quiet(&g), quiet(&r));
        let pad = PadForce {
            normal_n: 4.0,
            shear_n: 0.0,
        };
        let rest = PadForce::default();
        let gn = norm0(
            &gq.frame(pad, 0.0, &mut rng),
            &gq.frame(rest, 0.0, &mut rng),
        );
        let rn = norm0(
            &rq.frame(pad, 0.0, &mut rng),
            &rq.frame(rest, 0.0, &mut rng),
        );
        assert!((gn - gq.normal_response(4.0)).abs() < 1e-3, "{gn}");
        assert!((gn - 12.0 * 4.0 / (1.0 + 4.0 / 30.0)).abs() < 1e-3);
        assert!(rn < 0.75 * gn, "robot finger {rn} vs glove {gn}");
        // shear moves the field too: an uncalibrated reading includes it
        let sheared = PadForce {
            normal_n: 4.0,
            shear_n: 2.0,
        };
        let gs = norm0(
            &gq.frame(sheared, 0.0, &mut rng),
            &gq.frame(rest, 0.0, &mut rng),
        );
        assert!(gs > gn + 1.0, "{gs} vs {gn}");
        // saturation: twice the force gives less than twice the reading
        assert!(gq.normal_response(10.0) < 2.0 * gq.normal_response(5.0));
        assert_eq!(SkinModel::preset("glove"), Some(g));
        assert_eq!(SkinModel::preset("robot_finger"), Some(r));
        assert_eq!(SkinModel::preset("thumb"), None);
    }

    #[test]
    fn a_scale_press_rests_first_then_goes_up_and_down() {
        let levels = scale_levels(10.0, 5);
        assert_eq!(
            levels,
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 8.0, 6.0, 4.0, 2.0, 0.0]
        );
        let frames = scale_press(&SkinModel::glove(), &levels, 5, 3, 100.0, 7);
        assert_eq!(frames.len(), 5 + 3 * levels.len());
        assert!(frames[..5].iter().all(|(n, _)| *n == 0.0));
        assert_eq!(frames[5 + 3 * 5].0, 10.0);
        assert!(frames.iter().all(|(_, f)| f.len() == 5));
        // seeded
        assert_eq!(
            frames,
            scale_press(&SkinModel::glove(), &levels, 5, 3, 100.0, 7)
        );
    }
}
