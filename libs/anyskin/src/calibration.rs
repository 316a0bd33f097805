//! Sensor norm -> newtons.
//!
//! The paper's appendix calibrates by pressing the skin on a scale (0-5 N, several contact
//! modes) and pairing the scale reading with the sensor norm. [`ForceCalibration::fit`] fits a
//! polynomial of degree 1-3 by least squares and keeps its RMS residual; the YAML file is
//!
//! ```yaml
//! kind: polynomial
//! input_unit: raw_norm
//! unit: N
//! coefficients: [c0, c1, c2]   # newtons = c0 + c1 x + c2 x^2
//! samples: 40
//! rms_residual_n: 0.08
//! input_range: [0.0, 812.5]
//! ```
//!
//! Outside `input_range` the polynomial extrapolates; [`ForceCalibration::apply`] clamps the
//! result at 0 N (a norm-based force is never negative).

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::{AnySkinError, Result};

/// A fitted sensor-norm -> newton map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceCalibration {
    /// Always `polynomial`.
    pub kind: String,
    /// Unit of the input (`raw_norm`).
    pub input_unit: String,
    /// Unit of the output (`N`).
    pub unit: String,
    /// Ascending coefficients.
    pub coefficients: Vec<f64>,
    /// Pairs the fit used.
    pub samples: usize,
    /// RMS of the fit residuals, newtons.
    pub rms_residual_n: f64,
    /// Smallest and largest sensor norm among the pairs.
    pub input_range: [f64; 2],
}

impl ForceCalibration {
    /// Least-squares polynomial of `degree` (1..=3) through `(sensor_norm, newtons)` pairs.
    pub fn fit(pairs: &[(f64, f64)], degree: usize) -> Result<Self> {
        if !(1..=3).contains(&degree) {
            return Err(AnySkinError::Fit(format!(
                "degree {degree} (expected 1, 2 or 3)"
            )));
        }
        if let Some((x, y)) = pairs
            .iter()
            .find(|(x, y)| !(x.is_finite() && y.is_finite()))
        {
            return Err(AnySkinError::Fit(format!("non-finite pair ({x}, {y})")));
        }
        if pairs.len() < degree + 2 {
            return Err(AnySkinError::Fit(format!(
                "{} pairs for degree {degree}; need at least {} (more, across the range, is better)",
                pairs.len(),
                degree + 2
            )));
        }
        let lo = pairs.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
        let hi = pairs.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
            return Err(AnySkinError::Fit(
                "all sensor norms are equal: press with different forces".into(),
            ));
        }
        // Fit on x scaled to [0, 1] for conditioning, then expand back.
        let scale = hi.abs().max(lo.abs());
        let a = DMatrix::from_fn(pairs.len(), degree + 1, |r, c| {
            (pairs[r].0 / scale).powi(c as i32)
        });
        let b = DVector::from_iterator(pairs.len(), pairs.iter().map(|p| p.1));
        let svd = a.clone().svd(true, true);
        let sol = svd
            .solve(&b, 1e-12)
            .map_err(|e| AnySkinError::Fit(format!("least squares failed: {e}")))?;
        let coefficients: Vec<f64> = sol
            .iter()
            .enumerate()
            .map(|(i, c)| c / scale.powi(i as i32))
            .collect();
        let resid = &a * &sol - &b;
        let rms = (resid.norm_squared() / pairs.len() as f64).sqrt();
        Ok(Self {
            kind: "polynomial".into(),
            input_unit: "raw_norm".into(),
            unit: "N".into(),
            coefficients,
            samples: pairs.len(),
            rms_residual_n: rms,
            input_range: [lo, hi],
        })
    }

    /// Newtons for a sensor norm; `None` when the input or the result is not finite.
    pub fn apply(&self, sensor_norm: f64) -> Option<f64> {
        if !sensor_norm.is_finite() {
            return None;
        }
        let y = self
            .coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * sensor_norm + c);
        y.is_finite().then_some(y.max(0.0))
    }

    /// Check a parsed calibration.
    fn validate(&self) -> std::result::Result<(), String> {
        if self.kind != "polynomial" {
            return Err(format!(
                "kind `{}` (only `polynomial` is supported)",
                self.kind
            ));
        }
        if self.input_unit != "raw_norm" || self.unit != "N" {
            return Err(format!(
                "maps {} -> {} (expected raw_norm -> N)",
                self.input_unit, self.unit
            ));
        }
        if self.coefficients.is_empty() || self.coefficients.len() > 4 {
            return Err(format!(
                "{} coefficients (expected 2 to 4)",
                self.coefficients.len()
            ));
        }
        if !self.coefficients.iter().all(|c| c.is_finite()) {
            return Err("a coefficient is not finite".into());
        }
        Ok(())
    }

    /// Parse YAML text.
    pub fn from_yaml(text: &str, path: &Path) -> Result<Self> {
        let bad = |why: String| AnySkinError::CalibrationFile {
            path: path.to_owned(),
            why,
        };
        // a calibration nests 2 deep; libyaml is slow on deep flow nesting: refuse it first
        feelforce_schemas::untrusted::check_yaml_nesting(text, 8).map_err(bad)?;
        let cal: Self = serde_yaml::from_str(text).map_err(|e| bad(e.to_string()))?;
        cal.validate().map_err(bad)?;
        Ok(cal)
    }

    /// Read a YAML file.
    pub fn load(path: &Path) -> Result<Self> {
        // a calibration is a few hundred bytes: at most 64 KiB are read
        let text = feelforce_schemas::untrusted::read_text_capped(path, 64 << 10).map_err(|e| {
            AnySkinError::CalibrationFile {
                path: path.to_owned(),
                why: format!("{e} (fit one with `feelforce force-calibration`)"),
            }
        })?;
        Self::from_yaml(&text, path)
    }

    /// YAML text.
    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).expect("a calibration always serialises")
    }

    /// Write a YAML file.
    pub fn save(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_yaml()).map_err(|e| AnySkinError::CalibrationFile {
            path: path.to_owned(),
            why: e.to_string(),
        })
    }
}
