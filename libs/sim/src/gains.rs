//! The hand actuators' gains, shared by the scene (the MJCF actuators) and the simulation
//! (the controls it computes).

/// A hand actuator on its fingers' tendon (the mean finger opening):
/// `force = gain * ctrl - stiffness * length - 50 * velocity`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HandGains {
    pub(crate) gain: f64,
    pub(crate) stiffness_n_m: f64,
}

/// The Panda's hand: panda_hand.xml's actuator (24, 600 N/m) made 5x stiffer. With the
/// package's 600 N/m a position command can press a 3 cm object with at most ~5 N per
/// finger (the spring law at a zero-width command), below what the cap task needs; the
/// Franka Hand's position control is stiff. 5x keeps the fingers critically damped.
pub(crate) const PANDA_HAND: HandGains = HandGains {
    gain: 120.0,
    stiffness_n_m: 3000.0,
};
/// The synthetic human hand's actuator (it squeezes by force; the gains set how it opens).
pub(crate) const HUMAN_HAND: HandGains = HandGains {
    gain: 24.0,
    stiffness_n_m: 600.0,
};
/// Lowest hand control: at least -6 * 24 = -144 N on the tendon, past the 140 N force limit.
pub(crate) const MIN_CTRL: f64 = -6.0;
