//! AdamW with decoupled weight decay (Loshchilov & Hutter), written here because candle-nn's
//! keeps its moments private and training must resume exactly from a checkpoint.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{Device, Tensor, Var, backprop::GradStore};

use crate::{PolicyError, Result};

/// Optimiser settings (the paper: lr 1e-4, weight decay 1e-4).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamWConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        AdamWConfig {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 1e-4,
        }
    }
}

/// The optimiser state: first and second moments per parameter and the step count.
pub struct AdamW {
    cfg: AdamWConfig,
    vars: Vec<(String, Var)>,
    m: Vec<Var>,
    v: Vec<Var>,
    step: u64,
}

impl AdamW {
    pub fn new(params: &BTreeMap<String, Var>, cfg: AdamWConfig) -> Result<Self> {
        let vars: Vec<(String, Var)> = params.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        let zeros =
            |v: &Var| -> Result<Var> { Ok(Var::from_tensor(&v.as_tensor().zeros_like()?)?) };
        Ok(AdamW {
            m: vars.iter().map(|(_, v)| zeros(v)).collect::<Result<_>>()?,
            v: vars.iter().map(|(_, v)| zeros(v)).collect::<Result<_>>()?,
            vars,
            cfg,
            step: 0,
        })
    }

    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// One update from the gradients of a loss.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step += 1;
        let c = self.cfg;
        let t = self.step as i32;
        let bc1 = 1.0 - c.beta1.powi(t);
        let bc2 = 1.0 - c.beta2.powi(t);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let m = ((self.m[i].as_tensor() * c.beta1)? + (g * (1.0 - c.beta1))?)?;
            let v = ((self.v[i].as_tensor() * c.beta2)? + (g.sqr()? * (1.0 - c.beta2))?)?;
            let m_hat = (&m / bc1)?;
            let v_hat = (&v / bc2)?;
            let decayed = (var.as_tensor() * (1.0 - c.lr * c.weight_decay))?;
            let update = (m_hat / (v_hat.sqrt()? + c.eps)?)?;
            var.set(&(decayed - (update * c.lr)?)?)?;
            self.m[i].set(&m)?;
            self.v[i].set(&v)?;
        }
        Ok(())
    }

    /// Writes the moments and the step count (safetensors; the step as a 1-element tensor).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map: HashMap<String, Tensor> = HashMap::new();
        for (i, (name, _)) in self.vars.iter().enumerate() {
            map.insert(format!("m.{name}"), self.m[i].as_tensor().clone());
            map.insert(format!("v.{name}"), self.v[i].as_tensor().clone());
        }
        map.insert(
            "step".into(),
            Tensor::new(&[self.step as f64], &Device::Cpu)?,
        );
        candle_core::safetensors::save(&map, path)
            .map_err(|e| PolicyError::file(path, format!("cannot write the optimiser state: {e}")))
    }

    /// Restores what [`AdamW::save`] wrote, for the same parameters.
    pub fn load(&mut self, path: &Path) -> Result<()> {
        let map = candle_core::safetensors::load(path, &Device::Cpu).map_err(|e| {
            PolicyError::file(path, format!("cannot read the optimiser state: {e}"))
        })?;
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (prefix, slot) in [("m", &self.m[i]), ("v", &self.v[i])] {
                let t = map.get(&format!("{prefix}.{name}")).ok_or_else(|| {
                    PolicyError::file(path, format!("optimiser state lacks {prefix}.{name}"))
                })?;
                if t.dims() != var.dims() {
                    return Err(PolicyError::file(
                        path,
                        format!("optimiser state {prefix}.{name} has the wrong shape"),
                    ));
                }
                slot.set(t)?;
            }
        }
        let step = map
            .get("step")
            .ok_or_else(|| PolicyError::file(path, "optimiser state lacks the step count"))?
            .to_vec1::<f64>()?;
        self.step = step.first().copied().unwrap_or(0.0) as u64;
        Ok(())
    }
}
