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

/// The paper's bare loop, as the authors run it, for comparison: `g <- g + k (F_hat - F)` on
/// the command `g` (-1 open .. +1 closed), no step limit, ceiling, cap or timeout, until
/// `|F_hat - F| <= eps`. Like [`crate::Controller`] it reads the mean of the later half of
/// `settle_samples` readings per iteration (the authors' code averages 200).
#[derive(Debug, Clone)]
pub struct PaperLoop {
    /// Gain, command per force unit (paper 0.001).
    pub k: f64,
    /// Tolerance (paper 5).
    pub eps: f64,
    /// Readings per iteration.
    pub settle_samples: u32,
    command: f64,
    target: f64,
    samples: u32,
    sum: f64,
    count: u32,
    iterations: u32,
    converged: bool,
}

impl PaperLoop {
    /// The loop with the paper's gain and tolerance, open, closing toward `target`.
    pub fn new(target: f64, settle_samples: u32) -> Self {
        Self {
            k: 0.001,
            eps: 5.0,
            settle_samples: settle_samples.max(1),
            command: -1.0,
            target,
            samples: 0,
            sum: 0.0,
            count: 0,
            iterations: 0,
            converged: false,
        }
    }

    /// The closure (0 open .. 1 closed) of the command.
    pub fn closure(&self) -> f64 {
        (self.command + 1.0) / 2.0
    }

    /// Iterations so far.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// Whether the loop has ended within eps.
    pub fn converged(&self) -> bool {
        self.converged
    }

    /// One reading; returns true when this reading ended the loop.
    pub fn on_force(&mut self, force: f64) -> bool {
        if self.converged {
            return false;
        }
        self.samples += 1;
        if self.samples > self.settle_samples / 2 {
            self.sum += force;
            self.count += 1;
        }
        if self.samples < self.settle_samples {
            return false;
        }
        let f = self.sum / f64::from(self.count.max(1));
        (self.samples, self.sum, self.count) = (0, 0.0, 0);
        let err = self.target - f;
        if err.abs() <= self.eps {
            self.converged = true;
            return true;
        }
        self.iterations += 1;
        // the gripper's own range bounds the command
        self.command = (self.command + self.k * err).clamp(-1.0, 1.0);
        false
    }
}
