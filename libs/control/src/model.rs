//! A gripper squeezing an object, for testing and benchmarking the controller: the fingers
//! follow the commanded opening with a first-order lag and a speed limit; the object is a spring
//! (force = stiffness * squeeze, in sensor units) that starts at its width; the sensor adds
//! Gaussian-ish noise and a delay of whole samples.

/// Model parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperModel {
    /// Fully open width, metres (Franka Hand: 0.08).
    pub max_width_m: f64,
    /// Object width, metres (no contact above it).
    pub object_width_m: f64,
    /// Force units per metre of squeeze.
    pub stiffness: f64,
    /// Noise standard deviation, force units.
    pub noise: f64,
    /// Sensor delay, samples.
    pub delay: usize,
    /// Finger time constant, seconds.
    pub tau_s: f64,
    /// Finger speed limit, m/s.
    pub max_speed_m_s: f64,
}

impl Default for GripperModel {
    fn default() -> Self {
        Self {
            max_width_m: 0.08,
            object_width_m: 0.05,
            stiffness: 8000.0,
            noise: 1.0,
            delay: 2,
            tau_s: 0.02,
            max_speed_m_s: 0.1,
        }
    }
}

/// The simulated plant.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Parameters.
    pub model: GripperModel,
    width: f64,
    pipe: std::collections::VecDeque<f64>,
    rng: u64,
    /// Largest true (noise-free) force so far.
    pub peak_force: f64,
}

impl Plant {
    /// Fingers fully open; `seed` for the noise.
    pub fn new(model: GripperModel, seed: u64) -> Self {
        Self {
            model,
            width: model.max_width_m,
            pipe: std::collections::VecDeque::new(),
            rng: seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407)
                | 1,
            peak_force: 0.0,
        }
    }

    fn uniform(&mut self) -> f64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(2685821657736338717) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The true force now.
    pub fn true_force(&self) -> f64 {
        (self.model.stiffness * (self.model.object_width_m - self.width)).max(0.0)
    }

    /// Advance `dt_s` with the fingers driven toward `closure`; returns the sensor reading.
    pub fn step(&mut self, dt_s: f64, closure: f64) -> f64 {
        let m = self.model;
        let target = (1.0 - closure.clamp(0.0, 1.0)) * m.max_width_m;
        let mut v = (target - self.width) / m.tau_s.max(1e-6);
        v = v.clamp(-m.max_speed_m_s, m.max_speed_m_s);
        self.width += v * dt_s;
        let f = self.true_force();
        self.peak_force = self.peak_force.max(f);
        // Sum of 4 uniforms: roughly normal, sd scaled to `noise`.
        let n: f64 = (0..4).map(|_| self.uniform()).sum::<f64>() - 2.0;
        self.pipe.push_back(f + n * m.noise * (3.0f64).sqrt());
        if self.pipe.len() > m.delay {
            self.pipe.pop_front().unwrap_or(0.0)
        } else {
            0.0
        }
    }
}
