//! The controller port and the reference AMB controller.
//!
//! A controller sees what a real rig's data acquisition gives (probe volts, coil currents, speed,
//! the key-phasor) and answers each sample with one control current per magnetic-bearing axis;
//! the rig adds the bias and drives the amplifiers. When its answer acts is the timing contract's
//! ([`super::runner`]): the answer to sample k drives the plant from tick k + d on
//! (`rig.command_delay_ticks`, 3 by default).
//!
//! The reference controller is a decentralised PD per axis with a filtered derivative, plus
//! integral action and a weight feedforward on the axial axis. Gains (`[rig.controller]` in
//! `config/rig.toml`, which records how they were chosen), from the AMB's linearisation
//! F = k_i i_c + k_x x (k_i ≈ 216 N/A, k_x ≈ 1.70e6 N/m radial; 292 N/A and 2.46e6 N/m axial):
//! - radial: K_p 9500 A/m, net stiffness k_i K_p − k_x ≈ 3.5e5 N/m per axis; K_d 7 A s/m, damping
//!   k_i K_d ≈ 1.5e3 N s/m. The derivative is filtered at 2.5 kHz: a slower filter's lag, added
//!   to the contract's delay, turns the loop unstable one tick of delay sooner.
//! - axial: K_p 13550 A/m (net ≈ 1.5e6 N/m), K_d 14 A s/m, integral time 0.2 s, and the weight
//!   feedforward.
//!
//! It levitates the rotor at 40,000 rev/min for delays d = 1 to 4 (largest orbit 8.5–10.8 µm over
//! 3 s); d = 5 touches down. The flywheel's gyroscopics split the rotor's conical mode into a slow
//! backward precession (≈ 0.4 Hz, damped by the bearings' damping) and a fast forward nutation
//! (≈ 1 kHz) that the flywheel's hub damping carries; decentralised PD holds both
//! (`tests/rig.rs` shows 2 s of levitation).

use serde::{Deserialize, Serialize};

use crate::model::flywheel::amb_axis;

/// What the controller receives each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Observation {
    pub tick: u64,
    pub time_s: f64,
    /// Proximity-probe outputs [V], axis order of [`amb_axis`] (top x, top y, bottom x,
    /// bottom y, axial). NaN when a probe drops out. An excitation fault's sine is added here,
    /// after the sensor model (`crate::rig::faults`).
    pub probe_v: [f64; amb_axis::COUNT],
    /// Coil-current sensor outputs [A], per axis (+ coil, − coil).
    pub coil_current_a: [[f64; 2]; amb_axis::COUNT],
    /// Rotor speed [rev/min] from the speed sensor.
    pub speed_rev_per_min: f64,
    /// The key-phasor's once-per-revolution mark passed during the tick that ended here.
    pub keyphasor: bool,
}

/// What the controller answers: one control current per axis [A] (the rig adds ± the bias).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    pub control_current_a: [f64; amb_axis::COUNT],
}

/// Why a command is refused: the one rule, applied where a command enters (the network's decoder,
/// the rig's tick).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CommandError {
    #[error("axis {axis}: control current {value} is not finite")]
    NonFinite { axis: usize, value: f64 },
    #[error("axis {axis}: control current {value} A exceeds ±{limit} A")]
    OutOfRange { axis: usize, value: f64, limit: f64 },
}

impl Command {
    /// Every control current finite and within ±`limit_a` ([`crate::rig::RigConfig::command_limit_a`]).
    pub fn check(&self, limit_a: f64) -> Result<(), CommandError> {
        for (axis, &value) in self.control_current_a.iter().enumerate() {
            if !value.is_finite() {
                return Err(CommandError::NonFinite { axis, value });
            }
            if value.abs() > limit_a {
                return Err(CommandError::OutOfRange { axis, value, limit: limit_a });
            }
        }
        Ok(())
    }
}

/// A controller under test, in-process.
pub trait Controller {
    fn step(&mut self, obs: &Observation) -> Command;
    /// Forgets everything learnt from earlier samples (the rig was reset).
    fn reset(&mut self) {}
}

/// Gains of the reference controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceGains {
    /// Probe sensitivity the controller assumes [V/m] and the probe output at the centred
    /// rotor [V] (from the probe's datasheet, not from the simulator).
    pub probe_sensitivity_v_per_m: f64,
    pub probe_offset_v: f64,
    pub radial_kp_a_per_m: f64,
    pub radial_kd_a_s_per_m: f64,
    pub axial_kp_a_per_m: f64,
    pub axial_kd_a_s_per_m: f64,
    pub axial_ki_a_per_m_s: f64,
    /// Axial control current that carries the rotor's weight at the centred position [A]
    /// (negative: the − magnet, above, pulls up).
    pub axial_feedforward_a: f64,
    /// Derivative filter cut-off [Hz].
    pub derivative_cutoff_hz: f64,
    /// Control-current limit [A].
    pub max_control_current_a: f64,
}

/// One axis of a linear discrete-time controller, from probe volts (less the offset) to control
/// current: x⁺ = A x + B w, i = C x + D w, with `states` of the three used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLaw {
    pub states: usize,
    pub a: [[f64; 3]; 3],
    pub b: [f64; 3],
    pub c: [f64; 3],
    pub d: f64,
}

impl ReferenceGains {
    /// Axis `k` of the reference controller as the linear law its [`Controller::step`] runs, at
    /// `tick_rate_hz` (the feedforward and the current limit left out: a constant and a clamp).
    /// States: the last position, the filtered derivative, and on the axial axis the integral.
    /// With x = w / s, a the filter's pole and T the period:
    /// d_k = a d + (1 − a)(x_k − x_prev) / T,  I_k = I + T x_k,  i = −(K_p x_k + K_d d_k + K_i I_k).
    pub fn axis_law(&self, k: usize, tick_rate_hz: f64) -> AxisLaw {
        let t = 1.0 / tick_rate_hz;
        let a = (-std::f64::consts::TAU * self.derivative_cutoff_hz * t).exp();
        let s = self.probe_sensitivity_v_per_m;
        let axial = k == amb_axis::AXIAL;
        let (kp, kd) = if axial {
            (self.axial_kp_a_per_m, self.axial_kd_a_s_per_m)
        } else {
            (self.radial_kp_a_per_m, self.radial_kd_a_s_per_m)
        };
        let ki = if axial { self.axial_ki_a_per_m_s } else { 0.0 };
        let g = (1.0 - a) / t;
        // x_prev' = w/s;  d' = a d − g x_prev + g w/s;  I' = I + T w/s.
        let mut law = AxisLaw {
            states: if axial { 3 } else { 2 },
            a: [[0.0, 0.0, 0.0], [-g, a, 0.0], [0.0, 0.0, 1.0]],
            b: [1.0 / s, g / s, t / s],
            c: [kd * g, -kd * a, -ki],
            d: -(kp + kd * g + ki * t) / s,
        };
        if !axial {
            law.a[2] = [0.0; 3];
            law.b[2] = 0.0;
            law.c[2] = 0.0;
        }
        law
    }
}

/// Decentralised PD (+ axial PID) with one sample of delay.
pub struct ReferenceController {
    g: ReferenceGains,
    dt_s: f64,
    last_x: [f64; amb_axis::COUNT],
    deriv: [f64; amb_axis::COUNT],
    integral: f64,
    started: bool,
}

impl ReferenceController {
    pub fn new(g: ReferenceGains, tick_rate_hz: f64) -> Self {
        Self {
            g,
            dt_s: 1.0 / tick_rate_hz,
            last_x: [0.0; amb_axis::COUNT],
            deriv: [0.0; amb_axis::COUNT],
            integral: 0.0,
            started: false,
        }
    }
}

impl Controller for ReferenceController {
    fn reset(&mut self) {
        self.last_x = [0.0; amb_axis::COUNT];
        self.deriv = [0.0; amb_axis::COUNT];
        self.integral = 0.0;
        self.started = false;
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let g = &self.g;
        let mut cmd = Command::default();
        // First-order low-pass on the backward difference (Tustin-free, exact pole).
        let a = (-std::f64::consts::TAU * g.derivative_cutoff_hz * self.dt_s).exp();
        for k in 0..amb_axis::COUNT {
            let v = obs.probe_v[k];
            // A dropped-out probe: hold the last position rather than act on NaN.
            let x = if v.is_finite() {
                (v - g.probe_offset_v) / g.probe_sensitivity_v_per_m
            } else {
                self.last_x[k]
            };
            let raw = if self.started { (x - self.last_x[k]) / self.dt_s } else { 0.0 };
            self.deriv[k] = a * self.deriv[k] + (1.0 - a) * raw;
            self.last_x[k] = x;
            let (kp, kd) = if k == amb_axis::AXIAL {
                (g.axial_kp_a_per_m, g.axial_kd_a_s_per_m)
            } else {
                (g.radial_kp_a_per_m, g.radial_kd_a_s_per_m)
            };
            let mut i = -(kp * x + kd * self.deriv[k]);
            if k == amb_axis::AXIAL {
                self.integral += x * self.dt_s;
                i += g.axial_feedforward_a - g.axial_ki_a_per_m_s * self.integral;
            }
            cmd.control_current_a[k] = i.clamp(-g.max_control_current_a, g.max_control_current_a);
        }
        self.started = true;
        cmd
    }
}
