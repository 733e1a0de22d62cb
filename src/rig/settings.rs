//! The rig's settings (`[rig]` in the config file) and their checks: the loop's pacing and
//! timing contract, the start state, the watchdog, the motor, and the overload policy that judges
//! a real-time run.

use serde::{Deserialize, Serialize};

use super::controller::ReferenceGains;
use super::sensors::{SensorError, SensorParams};
use crate::model::amb::AmbParams;

/// The largest `rig.command_delay_ticks`.
pub const MAX_DELAY_TICKS: u32 = 32;

/// How the loop is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopMode {
    /// Paced by the wall clock; late answers held, overruns counted, the overload policy judges.
    Realtime,
    /// Lockstep that never runs ahead of the wall clock × speed: nothing is ever late.
    Paced,
    /// Each tick waits for its due answer.
    Lockstep,
    /// No waiting: what has arrived drives the plant.
    Free,
}

/// The state the rig starts in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartState {
    /// Centred, levitated, spinning at the motor's set speed.
    Levitated,
    /// Resting on the bottom catcher bearing's axial face, at standstill (for lift-off tests).
    Resting,
}

/// What the watchdog does when the controller falls silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WatchdogPolicy {
    /// Keep applying the last good command.
    HoldLast,
    /// Disable every amplifier (what a real rig does; the default).
    AmplifiersOff,
}

/// The spin motor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Speed it holds while levitated [rev/min] (Table 3: 40,000).
    pub set_speed_rev_per_min: f64,
    /// Proportional speed gain [N m per rad/s].
    pub speed_gain_n_m_s_per_rad: f64,
    /// Torque limit [N m] (assumed: a few-kW high-speed PM motor: 1 N m ≈ 4 kW at 40,000 rev/min).
    pub max_torque_n_m: f64,
    /// Whether the drive trips when a magnetic bearing fails (a real drive's interlock).
    pub trip_on_bearing_failure: bool,
}

/// The rig's configuration (`[rig]` in the config file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// Tick rate [Hz] (10 kHz default; 1–50 kHz).
    pub tick_rate_hz: f64,
    pub mode: LoopMode,
    pub start: StartState,
    /// Seed of every noise stream.
    pub seed: u64,
    /// Controller silence after which the watchdog acts [s].
    pub watchdog_timeout_s: f64,
    pub watchdog_policy: WatchdogPolicy,
    /// Ground truth is recorded every this many ticks.
    pub ground_truth_decimation: u32,
    /// Rows of the FE film's next factor built at each tick's end, per damper
    /// ([`crate::model::sfd_fe::FeSfd::prepare`]); 0: none, every matrix update factorises
    /// inside the tick.
    pub film_prepare_rows_per_tick: u32,
    /// Build those factors whole on a thread of their own (one a damper) instead of a slice a
    /// tick; the rows only have to be non-zero. The same bits either way.
    pub film_prepare_thread: bool,
    /// A `finite_element` film runs as its table (`finite_element_table`, built at start-up):
    /// a film update then costs the same whatever the journal does, which a fixed-period loop
    /// needs; the preparation above is then idle. Absent: false.
    #[serde(default)]
    pub film_table: bool,
    /// The rig's integration method, replacing `integrator.method` (the offline default) when
    /// given: the IMEX pair treats the held film's damping implicitly, the mode that bounds an
    /// explicit method's step through a drop's whirl (docs/integrator.md §1.3, §2.4).
    #[serde(default)]
    pub integrator_method: Option<crate::sim::ode::Method>,
    /// Fixed steps a tick (replacing `integrator.fixed_step_s`) when above 0, so that a tick's
    /// cost no longer follows the motion: the real-time configuration. 0: adaptive steps under
    /// the tolerances. Absent: 0.
    #[serde(default)]
    pub steps_per_tick: u32,
    /// The timing contract's delay d: the answer to sample k drives the plant from tick k + d on
    /// (1..=32; [`super::runner`]). Absent: 3.
    #[serde(default = "default_command_delay_ticks")]
    pub command_delay_ticks: u32,
    /// Realtime: how long a tick waits past its start for a due answer that has not come, before
    /// it counts it late and holds the last one [s] (at most half the period). Absent: 0.
    #[serde(default)]
    pub command_wait_s: f64,
    /// When a realtime run stops being valid. Absent: [`OverloadPolicy::default`].
    #[serde(default)]
    pub overload: OverloadPolicy,
    pub motor: MotorParams,
    pub amb: AmbParams,
    pub sensors: SensorParams,
    pub controller: ReferenceGains,
    /// The UDP fast link's addresses (`serve --link udp`). Absent: loopback, 7600 and 7601.
    #[serde(default)]
    pub udp: UdpSettings,
}

/// Where the UDP fast link's two ends are: the rig takes commands on `bind` and sends samples
/// to `controller`, and takes commands from that address only.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UdpSettings {
    pub bind: String,
    pub controller: String,
}

impl Default for UdpSettings {
    fn default() -> Self {
        Self { bind: "127.0.0.1:7600".into(), controller: "127.0.0.1:7601".into() }
    }
}

impl UdpSettings {
    /// The two addresses, or the key that does not hold one.
    pub fn addresses(&self) -> Result<(std::net::SocketAddr, std::net::SocketAddr), String> {
        let parse = |key: &str, v: &str| {
            v.parse::<std::net::SocketAddr>()
                .map_err(|e| format!("rig.udp.{key} = {v:?}: not an IP:PORT address ({e})"))
        };
        Ok((parse("bind", &self.bind)?, parse("controller", &self.controller)?))
    }
}

/// A `[rig]` setting outside its range, named by its config key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigConfigError {
    #[error("rig.{key} = {value}: must be {expected}")]
    Range { key: String, value: f64, expected: String },
    #[error("rig.amb.{0}")]
    Amb(#[from] crate::model::amb::AmbParamError),
    #[error("rig.sensors: {0}")]
    Sensors(#[from] SensorError),
}

impl RigConfigError {
    pub(crate) fn range(key: impl Into<String>, value: f64, expected: impl Into<String>) -> Self {
        Self::Range { key: key.into(), value, expected: expected.into() }
    }
}

impl RigConfig {
    /// The largest control current a command may ask for [A]: the larger coil limit.
    pub fn command_limit_a(&self) -> f64 {
        self.amb.radial.max_coil_current_a.max(self.amb.axial.max_coil_current_a)
    }

    pub fn validate(&self) -> Result<(), RigConfigError> {
        if !(self.tick_rate_hz.is_finite() && (1000.0..=50_000.0).contains(&self.tick_rate_hz)) {
            return Err(RigConfigError::range("tick_rate_hz", self.tick_rate_hz, "in [1000, 50000] Hz"));
        }
        if !(self.watchdog_timeout_s.is_finite() && self.watchdog_timeout_s > 0.0) {
            return Err(RigConfigError::range("watchdog_timeout_s", self.watchdog_timeout_s, "> 0"));
        }
        if self.ground_truth_decimation == 0 {
            return Err(RigConfigError::range("ground_truth_decimation", 0.0, ">= 1"));
        }
        if !(1..=MAX_DELAY_TICKS).contains(&self.command_delay_ticks) {
            return Err(RigConfigError::range(
                "command_delay_ticks",
                f64::from(self.command_delay_ticks),
                format!("within 1..={}", MAX_DELAY_TICKS),
            ));
        }
        let half = 0.5 / self.tick_rate_hz;
        if !(self.command_wait_s.is_finite() && (0.0..=half).contains(&self.command_wait_s)) {
            return Err(RigConfigError::range(
                "command_wait_s",
                self.command_wait_s,
                format!("within 0..={half:e} s (half the period)"),
            ));
        }
        self.overload.validate()?;
        if self.steps_per_tick > 10_000 {
            return Err(RigConfigError::range(
                "steps_per_tick",
                f64::from(self.steps_per_tick),
                "in 0..=10000",
            ));
        }
        let m = &self.motor;
        if !(m.set_speed_rev_per_min.is_finite() && (0.0..=100_000.0).contains(&m.set_speed_rev_per_min)) {
            return Err(RigConfigError::range(
                "motor.set_speed_rev_per_min",
                m.set_speed_rev_per_min,
                "in [0, 100000]",
            ));
        }
        if !(m.max_torque_n_m.is_finite() && m.max_torque_n_m >= 0.0) {
            return Err(RigConfigError::range("motor.max_torque_n_m", m.max_torque_n_m, ">= 0"));
        }
        if !(m.speed_gain_n_m_s_per_rad.is_finite() && m.speed_gain_n_m_s_per_rad >= 0.0) {
            return Err(RigConfigError::range(
                "motor.speed_gain_n_m_s_per_rad",
                m.speed_gain_n_m_s_per_rad,
                ">= 0",
            ));
        }
        self.amb.validate()?;
        self.sensors.validate()?;
        let c = &self.controller;
        for (k, v) in [
            ("probe_sensitivity_v_per_m", c.probe_sensitivity_v_per_m),
            ("derivative_cutoff_hz", c.derivative_cutoff_hz),
            ("max_control_current_a", c.max_control_current_a),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(RigConfigError::range(format!("controller.{k}"), v, "> 0"));
            }
        }
        Ok(())
    }
}

fn default_command_delay_ticks() -> u32 {
    3
}

/// What the loop does once its run is invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InvalidAction {
    /// End the run after the tick that made it invalid.
    Stop,
    /// Keep running, flagged invalid.
    Continue,
}

/// When a realtime run stops being a valid real-time run (`[rig.overload]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverloadPolicy {
    /// Wall time after arming in which overruns and late answers are counted but tolerated [s].
    pub startup_window_s: f64,
    /// Overruns in a row that make the run invalid.
    pub max_consecutive_overruns: u32,
    /// Overruns within any one second of wall time that make the run invalid.
    pub max_overruns_per_s: u32,
    /// The longest the rig may hold a command because its successors came late [s]: a longer
    /// run of late answers in a row makes the run invalid.
    pub max_late_hold_s: f64,
    /// The largest share of the ticks within any one second of wall time whose answer may come
    /// late.
    pub max_late_fraction: f64,
    pub on_invalid: InvalidAction,
}

impl Default for OverloadPolicy {
    fn default() -> Self {
        Self {
            startup_window_s: 0.2,
            max_consecutive_overruns: 20,
            max_overruns_per_s: 2000,
            max_late_hold_s: 1.0e-3,
            max_late_fraction: 0.02,
            on_invalid: InvalidAction::Stop,
        }
    }
}

impl OverloadPolicy {
    /// Late answers in a row that make a run at `tick_rate_hz` invalid: one more than the ticks
    /// `max_late_hold_s` covers.
    pub fn late_in_a_row(&self, tick_rate_hz: f64) -> u32 {
        (self.max_late_hold_s * tick_rate_hz + 1e-9).floor() as u32 + 1
    }

    /// Late answers within one second that a run at `tick_rate_hz` may have.
    pub fn late_per_s(&self, tick_rate_hz: f64) -> u32 {
        ((self.max_late_fraction * tick_rate_hz).floor() as u32).max(1)
    }

    pub fn validate(&self) -> Result<(), RigConfigError> {
        if !(self.max_late_hold_s.is_finite() && self.max_late_hold_s > 0.0 && self.max_late_hold_s <= 1.0) {
            return Err(RigConfigError::range(
                "overload.max_late_hold_s",
                self.max_late_hold_s,
                "within (0, 1] s",
            ));
        }
        if !(self.max_late_fraction.is_finite()
            && self.max_late_fraction > 0.0
            && self.max_late_fraction <= 1.0)
        {
            return Err(RigConfigError::range(
                "overload.max_late_fraction",
                self.max_late_fraction,
                "within (0, 1]",
            ));
        }
        if !(self.startup_window_s.is_finite() && self.startup_window_s >= 0.0) {
            return Err(RigConfigError::range("overload.startup_window_s", self.startup_window_s, "≥ 0"));
        }
        for (k, v) in [
            ("max_consecutive_overruns", self.max_consecutive_overruns),
            ("max_overruns_per_s", self.max_overruns_per_s),
        ] {
            if !(1..=1_000_000).contains(&v) {
                return Err(RigConfigError::range(
                    format!("overload.{k}"),
                    f64::from(v),
                    "within 1..=1000000",
                ));
            }
        }
        Ok(())
    }
}
