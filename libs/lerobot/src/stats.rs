//! Per-feature statistics as LeRobot computes them: per element over all frames, population
//! std, numpy-style linearly interpolated quantiles q01, q10, q50, q90, q99.

use serde_json::{Map, Value, json};

/// Statistics of one feature (vectors per element; scalars as one-element lists).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureStats {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    pub count: u64,
    /// q01, q10, q50, q90, q99.
    pub quantiles: [Vec<f64>; 5],
    /// Integer features write min/max as integers.
    pub integer: bool,
}

pub const QUANTILES: [(f64, &str); 5] = [
    (0.01, "q01"),
    (0.10, "q10"),
    (0.50, "q50"),
    (0.90, "q90"),
    (0.99, "q99"),
];

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

impl FeatureStats {
    /// Statistics of `values`, `width` values per frame.
    pub fn compute(values: &[f64], width: usize, integer: bool) -> Self {
        let width = width.max(1);
        let n = values.len() / width;
        let mut s = FeatureStats {
            min: vec![0.0; width],
            max: vec![0.0; width],
            mean: vec![0.0; width],
            std: vec![0.0; width],
            count: n as u64,
            quantiles: Default::default(),
            integer,
        };
        for q in s.quantiles.iter_mut() {
            *q = vec![0.0; width];
        }
        let mut column = Vec::with_capacity(n);
        for j in 0..width {
            column.clear();
            column.extend((0..n).map(|i| values[i * width + j]));
            column.sort_by(|a, b| a.total_cmp(b));
            let mean = column.iter().sum::<f64>() / n.max(1) as f64;
            let var = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
            s.min[j] = column.first().copied().unwrap_or(0.0);
            s.max[j] = column.last().copied().unwrap_or(0.0);
            s.mean[j] = mean;
            s.std[j] = var.sqrt();
            for (k, (q, _)) in QUANTILES.iter().enumerate() {
                s.quantiles[k][j] = quantile(&column, *q);
            }
        }
        s
    }

    /// The stats.json object of this feature.
    pub fn to_json(&self) -> Value {
        let ints = |v: &[f64]| Value::from(v.iter().map(|x| *x as i64).collect::<Vec<_>>());
        let floats = |v: &[f64]| Value::from(v.to_vec());
        let mut m = Map::new();
        m.insert(
            "min".into(),
            if self.integer {
                ints(&self.min)
            } else {
                floats(&self.min)
            },
        );
        m.insert(
            "max".into(),
            if self.integer {
                ints(&self.max)
            } else {
                floats(&self.max)
            },
        );
        m.insert("mean".into(), floats(&self.mean));
        m.insert("std".into(), floats(&self.std));
        m.insert("count".into(), json!([self.count]));
        for (k, (_, name)) in QUANTILES.iter().enumerate() {
            m.insert((*name).into(), floats(&self.quantiles[k]));
        }
        Value::Object(m)
    }

    /// Reads min and max back (other stats are optional for readers).
    pub fn from_json(v: &Value) -> Option<(Vec<f64>, Vec<f64>)> {
        let list = |k: &str| -> Option<Vec<f64>> {
            v.get(k)?.as_array()?.iter().map(|x| x.as_f64()).collect()
        };
        Some((list("min")?, list("max")?))
    }
}
