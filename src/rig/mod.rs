//! The virtual rig: magnetic bearings, sensors, faults, the watchdog and the fixed-rate loop,
//! around the drop physics. Library code behind ports (the [`controller::Controller`] trait, an
//! injected [`clock::Clock`]) so it runs and is tested without any network.
//!
//! One tick = one fixed period: take the controller's command (its answer to the previous tick:
//! a one-sample delay), activate due faults, drive the amplifiers and coils over the period,
//! advance the physics exactly one period (adaptive sub-steps inside, the magnetic forces from
//! the coil currents at the rotor's live position), sample the sensors. What the tick's clock is
//! (real or mock) and whether it waits for the wall (`realtime`), for the controller
//! (`lockstep`) or for nothing (`free`) belongs to the caller's loop ([`run_loop`]).
//!
//! Left to others: the network transport (`crate::transport`), detector scoring (`crate::soak`).

pub mod clock;
pub mod controller;
pub mod faults;
pub mod film;
pub mod runner;
pub mod sensors;

use serde::{Deserialize, Serialize};

use crate::model::amb::{self, AmbParams, AmplifierMode, CoilState};
use crate::model::damper::FilmModel;
use crate::model::flywheel::{amb_axis, ix, AmbActuators, FlywheelModel, ModelError, Modes, NQ};
use crate::model::params::DamperModelKind;
use crate::rig_params::RigParams;
use crate::sim::drop::{initial_state, sample_at, Sample};
use crate::sim::ode::{IntegrationError, Integrator};
use crate::sim::pis::PiTracker;
use crate::sim::system::SystemIntegrator;
use controller::{Command, Observation, ReferenceGains};
use faults::{Fault, FaultEntry, FaultManager, MbFailure, MbSelect};
use sensors::{SensorBank, SensorError, SensorParams};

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
    /// (1..=32; [`runner`]). Absent: 3.
    #[serde(default = "default_command_delay_ticks")]
    pub command_delay_ticks: u32,
    /// Realtime: how long a tick waits past its start for a due answer that has not come, before
    /// it counts it late and holds the last one [s] (at most half the period). Absent: 0.
    #[serde(default)]
    pub command_wait_s: f64,
    /// When a realtime run stops being valid. Absent: [`runner::OverloadPolicy::default`].
    #[serde(default)]
    pub overload: runner::OverloadPolicy,
    pub motor: MotorParams,
    pub amb: AmbParams,
    pub sensors: SensorParams,
    pub controller: ReferenceGains,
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
        if !(1..=runner::MAX_DELAY_TICKS).contains(&self.command_delay_ticks) {
            return Err(RigConfigError::range(
                "command_delay_ticks",
                f64::from(self.command_delay_ticks),
                format!("within 1..={}", runner::MAX_DELAY_TICKS),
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

/// Something that happened, for `events.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum RigEvent {
    FaultInjected {
        time_s: f64,
        id: u32,
        at_s: f64,
        fault: Fault,
    },
    FaultActivated {
        time_s: f64,
        id: u32,
        fault: Fault,
    },
    FaultCleared {
        time_s: f64,
        id: u32,
    },
    FirstContact {
        time_s: f64,
    },
    Watchdog {
        time_s: f64,
        silent_s: f64,
        policy: WatchdogPolicy,
    },
    CommandRejected {
        time_s: f64,
        reason: String,
    },
    MotorTripped {
        time_s: f64,
    },
    /// The controller answered sample `tick`: the run starts (or goes on after a pause).
    Armed {
        time_s: f64,
        tick: u64,
    },
    /// The overload policy judged the run invalid.
    RunInvalid {
        time_s: f64,
        reason: String,
    },
    /// The physics could not advance tick `tick` (the integrator's error): the run ends here.
    PhysicsError {
        time_s: f64,
        tick: u64,
        reason: String,
    },
}

/// Why the rig could not be built.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error(transparent)]
    Config(#[from] RigConfigError),
    #[error("rig.film_prepare_thread: cannot start it: {0}")]
    PrepareThread(String),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("sensors: {0}")]
    Sensors(#[from] SensorError),
}

/// The full truth of one instant, for users scoring their fault detection.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GroundTruth {
    pub tick: u64,
    #[serde(flatten)]
    pub sample: Sample,
    /// True rotor displacement at the probes [µm], axis order of the probes.
    pub probe_true_um: [f64; amb_axis::COUNT],
    pub control_current_a: [f64; amb_axis::COUNT],
    pub coil_current_a: [[f64; 2]; amb_axis::COUNT],
    pub radial_contact: [bool; 2],
    pub axial_contact: bool,
    pub active_faults: u32,
    pub watchdog_fired: bool,
    pub motor_tripped: bool,
}

/// The rig.
pub struct Rig {
    pub model: FlywheelModel,
    pub integrator: SystemIntegrator,
    pub cfg: RigConfig,
    pub sensors: SensorBank,
    pub faults: FaultManager,
    pub events: Vec<RigEvent>,
    tick: u64,
    dt_s: f64,
    coils: [[CoilState; 2]; amb_axis::COUNT],
    amp_fault: [Option<AmplifierMode>; amb_axis::COUNT],
    command: Command,
    last_command_tick: u64,
    watchdog_fired: bool,
    rejected_commands: u64,
    controller_lost: bool,
    motor_tripped: bool,
    side_load_a: [f64; amb_axis::COUNT],
    bearing_failed_at: Option<f64>,
    first_contact_s: Option<f64>,
    levitated_max_orbit_m: [f64; 2],
    /// PIs of the drop that follows a bearing failure (tracked from the failure on).
    pub drop_tracker: Option<PiTracker>,
    /// The film's preparing threads (stopped and joined when the rig is dropped).
    film_threads: film::FilmThreads,
    obs: Observation,
    due: Vec<FaultEntry>,
    /// When the run will end [s]: the drop PIs' final-whirl window ends there.
    run_end_s: f64,
    /// Length of the drop PIs' final-whirl window [s] (`scenario.whirl_window_s`).
    whirl_window_s: f64,
}

impl Rig {
    pub fn new(params: RigParams, cfg: RigConfig) -> Result<Self, RigError> {
        cfg.validate()?;
        let mut p = params;
        // The rig spins at its motor's set speed; nothing moves radially at start.
        p.scenario.initial_speed_rev_per_min = match cfg.start {
            StartState::Levitated => cfg.motor.set_speed_rev_per_min,
            StartState::Resting => 0.0,
        };
        p.scenario.initial_radial_velocity_m_s = 0.0;
        p.scenario.side_load_n = 0.0;
        if cfg.film_table && p.sfd.model == DamperModelKind::FiniteElement {
            p.sfd.model = DamperModelKind::FiniteElementTable;
        }
        if let Some(m) = cfg.integrator_method {
            p.integrator.method = m;
        }
        if cfg.steps_per_tick > 0 {
            p.integrator.fixed_step_s = 1.0 / (cfg.tick_rate_hz * f64::from(cfg.steps_per_tick));
        }
        let p = p.drop_params();
        let mut y0 = initial_state(&p);
        let tol = p.integrator;
        let whirl_window_s = p.scenario.whirl_window_s;
        let mut model = FlywheelModel::with_film_tables(p.model, &film::TABLES)?;
        let mut film_threads = film::FilmThreads::default();
        if let (FilmModel::FiniteElement(films), true) = (&mut model.film, cfg.film_prepare_thread) {
            // A tabulated film factorises nothing.
            for fe in films.fe.iter_mut().filter(|_| films.table.is_none()) {
                film_threads.start(fe).map_err(|e| RigError::PrepareThread(e.to_string()))?;
            }
        }
        let a = &cfg.amb;
        // Start with the weight carried: the axial control current that balances it.
        let weight =
            (model.p.rotor.mass_kg + model.p.motor.mass_kg + model.p.flywheel.mass_kg) * model.p.gravity_m_s2;
        let ki_ax = amb::linearised(&a.axial).current_stiffness_n_per_a;
        let mut coils = [[CoilState::default(); 2]; amb_axis::COUNT];
        for (k, c) in coils.iter_mut().enumerate() {
            let p_ax = if k == amb_axis::AXIAL { &a.axial } else { &a.radial };
            let ic = if k == amb_axis::AXIAL && cfg.start == StartState::Levitated {
                -weight / ki_ax
            } else {
                0.0
            };
            let (ip, im) = amb::axis_currents(p_ax.bias_current_a, ic, p_ax.max_coil_current_a);
            *c = [CoilState { current_a: ip }, CoilState { current_a: im }];
        }
        if cfg.start == StartState::Resting {
            // On the axial face, at the static penetration under the weight.
            let ct = &model.p.contact;
            let s = crate::model::contact::static_penetration_m(
                ct.axial_stiffness_n_per_m_pow,
                ct.exponent,
                weight,
            );
            y0[ix::ZR] = model.p.catcher.axial_clearance_m + s;
            y0[ix::ZM] += y0[ix::ZR];
            y0[ix::ZF] += y0[ix::ZR];
        }
        model.amb = Some(AmbActuators::new(
            a,
            std::array::from_fn(|k| [coils[k][0].current_a, coils[k][1].current_a]),
        ));
        use crate::sim::ode::HybridSystem;
        model.after_step(0.0, &y0, &Modes::free());
        let mut modes = Modes::free();
        if cfg.start == StartState::Resting {
            modes.axial_contact = true;
        }
        let integrator = Integrator::new(&mut model, 0.0, y0, modes, tol, 1e-6);
        let sensors = SensorBank::new(cfg.sensors, cfg.seed)?;
        let mut command = Command::default();
        if cfg.start == StartState::Levitated {
            command.control_current_a[amb_axis::AXIAL] = -weight / ki_ax;
        }
        let dt_s = 1.0 / cfg.tick_rate_hz;
        let mut rig = Self {
            model,
            integrator,
            sensors,
            faults: FaultManager::default(),
            events: Vec::new(),
            tick: 0,
            dt_s,
            coils,
            amp_fault: [None; amb_axis::COUNT],
            command,
            last_command_tick: 0,
            watchdog_fired: false,
            rejected_commands: 0,
            controller_lost: false,
            motor_tripped: false,
            side_load_a: [0.0; amb_axis::COUNT],
            bearing_failed_at: None,
            first_contact_s: None,
            levitated_max_orbit_m: [0.0; 2],
            drop_tracker: None,
            film_threads,
            obs: Observation::default(),
            due: Vec::with_capacity(8),
            run_end_s: f64::INFINITY,
            whirl_window_s,
            cfg,
        };
        // Sample 0: what the controller is shown before the first tick (arming).
        rig.observe(None, false);
        Ok(rig)
    }

    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }
    pub fn ticks(&self) -> u64 {
        self.tick
    }
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_commands
    }
    /// The watchdog has fired and its policy is in force.
    pub fn watchdog_fired(&self) -> bool {
        self.watchdog_fired
    }
    pub fn controller_lost(&self) -> bool {
        self.controller_lost
    }
    pub fn first_contact_s(&self) -> Option<f64> {
        self.first_contact_s
    }
    pub fn bearing_failed_at_s(&self) -> Option<f64> {
        self.bearing_failed_at
    }
    /// Largest radial excursion at the (top, bottom) catcher planes while healthy (before any
    /// fault, watchdog trip or contact) [m].
    pub fn levitated_max_orbit_m(&self) -> [f64; 2] {
        self.levitated_max_orbit_m
    }
    /// Tells the rig when the run ends, so a drop's final whirl rate (PI 4) is taken over the
    /// last window before it.
    pub fn set_run_end(&mut self, end_s: f64) {
        self.run_end_s = end_s;
    }

    /// The ids of the faults active now.
    pub fn active_fault_ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.faults.active().map(|e| e.id)
    }

    /// The thermocouples' readings due at `t_s` (None: that channel is not due), each due
    /// reading taken once.
    pub fn sample_due_thermocouples(&mut self, t_s: f64) -> [Option<sensors::ThermocoupleReading>; 3] {
        self.sensors.sample_due_thermocouples(t_s)
    }

    /// The motor's set speed [rev/min].
    pub fn set_speed_rev_per_min(&self) -> f64 {
        self.cfg.motor.set_speed_rev_per_min
    }

    /// Sets the motor's set speed [rev/min]; the speed loop follows it from the next tick. The
    /// caller has checked it is within the motor's range.
    pub fn set_motor_speed(&mut self, rev_per_min: f64) {
        self.cfg.motor.set_speed_rev_per_min = rev_per_min;
    }

    /// How many film-preparing threads the rig runs (`rig.film_prepare_thread` on the direct FE
    /// film: one a damper).
    pub fn film_threads(&self) -> usize {
        self.film_threads.len()
    }

    /// FNV-1a over the bits of the state vector: equal digests, equal trajectories.
    pub fn state_digest(&self) -> u64 {
        state_digest(&self.integrator.y)
    }

    /// The last observation (what the controller was given).
    pub fn observation(&self) -> &Observation {
        &self.obs
    }

    /// Registers a fault (now or at `at_s`); returns its id.
    pub fn inject(&mut self, fault: Fault, at_s: Option<f64>) -> u32 {
        let now = self.time_s();
        let id = self.faults.inject(fault, at_s, now);
        let at = at_s.unwrap_or(now).max(now);
        self.events.push(RigEvent::FaultInjected { time_s: now, id, at_s: at, fault });
        id
    }

    /// Clears fault `id`: its effect ends at once.
    pub fn clear_fault(&mut self, id: u32) -> bool {
        match self.faults.clear(id) {
            Some(e) => {
                self.undo(&e.fault);
                self.events.push(RigEvent::FaultCleared { time_s: self.time_s(), id });
                true
            }
            None => false,
        }
    }

    pub fn clear_all_faults(&mut self) {
        let mut out = Vec::new();
        self.faults.clear_all(&mut out);
        for e in out {
            self.undo(&e.fault);
            self.events.push(RigEvent::FaultCleared { time_s: self.time_s(), id: e.id });
        }
    }

    fn axes(which: MbSelect) -> &'static [usize] {
        match which {
            MbSelect::Top => &[amb_axis::TOP_X, amb_axis::TOP_Y],
            MbSelect::Bottom => &[amb_axis::BOTTOM_X, amb_axis::BOTTOM_Y],
            MbSelect::Axial => &[amb_axis::AXIAL],
            MbSelect::All => &[0, 1, 2, 3, 4],
        }
    }

    fn apply(&mut self, fault: &Fault) {
        let t = self.time_s();
        match *fault {
            Fault::MagneticBearing { which, failure } => {
                let mode = match failure {
                    MbFailure::PowerLoss => AmplifierMode::PowerLoss,
                    MbFailure::Trip => AmplifierMode::Tripped,
                    MbFailure::Stuck { voltage_v } => AmplifierMode::Stuck { voltage_v },
                };
                for &k in Self::axes(which) {
                    self.amp_fault[k] = Some(mode);
                }
                if self.bearing_failed_at.is_none() {
                    self.bearing_failed_at = Some(t);
                    self.drop_tracker =
                        Some(PiTracker::new(&self.model, self.run_end_s, self.whirl_window_s));
                }
                if self.cfg.motor.trip_on_bearing_failure && !self.motor_tripped {
                    self.motor_tripped = true;
                    self.events.push(RigEvent::MotorTripped { time_s: t });
                }
            }
            Fault::SideLoad { bearing, axis, force_n } => {
                let k = Self::axes(bearing.select())[axis.index()];
                let ki = amb::linearised(&self.cfg.amb.radial).current_stiffness_n_per_a;
                self.side_load_a[k] += force_n / ki;
            }
            Fault::Sensor { channel, fault } => {
                // The spec parser only builds faults the channel accepts; a mismatch is ignored.
                let _ = self.sensors.set_fault(channel, fault);
            }
            Fault::Unbalance { body, eccentricity_m, phase_deg } => {
                self.model.set_unbalance(matches!(body, faults::Body::Flywheel), eccentricity_m, phase_deg);
            }
            Fault::ControllerLoss => self.controller_lost = true,
        }
    }

    fn undo(&mut self, fault: &Fault) {
        match *fault {
            Fault::MagneticBearing { which, .. } => {
                for &k in Self::axes(which) {
                    self.amp_fault[k] = None;
                }
            }
            Fault::SideLoad { bearing, axis, force_n } => {
                let k = Self::axes(bearing.select())[axis.index()];
                let ki = amb::linearised(&self.cfg.amb.radial).current_stiffness_n_per_a;
                self.side_load_a[k] -= force_n / ki;
            }
            Fault::Sensor { channel, .. } => self.sensors.clear_fault(channel),
            Fault::Unbalance { body, .. } => {
                self.model.restore_unbalance(matches!(body, faults::Body::Flywheel))
            }
            Fault::ControllerLoss => self.controller_lost = false,
        }
    }

    /// Checks a command: every control current finite and within the controller's limit.
    fn check(&self, c: &Command) -> Result<(), String> {
        let lim = self.cfg.amb.radial.max_coil_current_a.max(self.cfg.amb.axial.max_coil_current_a);
        for (k, v) in c.control_current_a.iter().enumerate() {
            if !v.is_finite() {
                return Err(format!("axis {k}: control current {v} is not finite"));
            }
            if v.abs() > lim {
                return Err(format!("axis {k}: control current {v} A exceeds ±{lim} A"));
            }
        }
        Ok(())
    }

    /// One tick: `command` is the answer due now (None: none came), the silence counted in ticks
    /// since the last one.
    pub fn tick(&mut self, command: Option<&Command>) -> Result<&Observation, IntegrationError> {
        let silent_s = (self.tick - self.last_command_tick) as f64 * self.dt_s;
        self.tick_timed(command, silent_s)
    }

    /// One tick: `command` is the answer due now (None: none came); `silent_s` is how long the
    /// controller has been silent as the caller's loop counts it (wall time in real time), which
    /// the watchdog judges when no command came.
    pub fn tick_timed(
        &mut self,
        command: Option<&Command>,
        silent_s: f64,
    ) -> Result<&Observation, IntegrationError> {
        let t0 = self.time_s();
        let phi0 = self.integrator.y[ix::PHR];
        // Faults due now.
        self.due.clear();
        let mut due = std::mem::take(&mut self.due);
        self.faults.activate_due(t0, &mut due);
        for e in &due {
            self.events.push(RigEvent::FaultActivated { time_s: t0, id: e.id, fault: e.fault });
            self.apply(&e.fault);
        }
        self.due = due;

        // The command, or the watchdog.
        match command {
            Some(c) if !self.controller_lost => match self.check(c) {
                Ok(()) => {
                    self.command = *c;
                    self.last_command_tick = self.tick;
                    self.watchdog_fired = false;
                }
                Err(reason) => {
                    self.rejected_commands += 1;
                    if self.rejected_commands <= 10 {
                        self.events.push(RigEvent::CommandRejected { time_s: t0, reason });
                    }
                }
            },
            _ => {
                let silent = silent_s;
                if silent >= self.cfg.watchdog_timeout_s && !self.watchdog_fired {
                    self.watchdog_fired = true;
                    self.events.push(RigEvent::Watchdog {
                        time_s: t0,
                        silent_s: silent,
                        policy: self.cfg.watchdog_policy,
                    });
                }
            }
        }
        let amplifiers_off = self.watchdog_fired && self.cfg.watchdog_policy == WatchdogPolicy::AmplifiersOff;

        // Amplifiers and coils over the tick; the force uses each coil's mean current.
        let y = &self.integrator.y;
        let zp = self.model.mb_planes_m();
        let x_axis = {
            let (top, _) = FlywheelModel::rotor_point(y, zp[0]);
            let (bot, _) = FlywheelModel::rotor_point(y, zp[1]);
            [top[0], top[1], bot[0], bot[1], y[ix::ZR]]
        };
        let mut mean = [[0.0; 2]; amb_axis::COUNT];
        for k in 0..amb_axis::COUNT {
            let p = if k == amb_axis::AXIAL { &self.cfg.amb.axial } else { &self.cfg.amb.radial };
            let ic = self.command.control_current_a[k] + self.side_load_a[k];
            let (rp, rm) = amb::axis_currents(p.bias_current_a, ic, p.max_coil_current_a);
            let mode = if amplifiers_off {
                AmplifierMode::Tripped
            } else {
                self.amp_fault[k].unwrap_or(AmplifierMode::Normal)
            };
            let gaps = [p.nominal_gap_m - x_axis[k], p.nominal_gap_m + x_axis[k]];
            for (c, (r, g)) in [(0, (rp, gaps[0])), (1, (rm, gaps[1]))] {
                let before = self.coils[k][c].current_a;
                amb::step_coil(p, &mut self.coils[k][c], r, g, self.dt_s, mode);
                // A trip empties the coil at once; otherwise the current moves smoothly and its
                // mean over the tick carries the force.
                mean[k][c] = if mode == AmplifierMode::Tripped {
                    0.0
                } else {
                    0.5 * (before + self.coils[k][c].current_a)
                };
            }
        }
        if let Some(a) = &mut self.model.amb {
            a.coil_current_a = mean;
        }
        // Spin motor.
        let w = self.integrator.y[NQ + ix::PHR];
        let m = &self.cfg.motor;
        self.model.loads.spin_torque_n_m = if self.motor_tripped {
            0.0
        } else {
            let w_set = m.set_speed_rev_per_min * std::f64::consts::TAU / 60.0;
            (m.speed_gain_n_m_s_per_rad * (w_set - w)).clamp(-m.max_torque_n_m, m.max_torque_n_m)
        };

        // Physics, exactly one period.
        self.integrator.restart(&mut self.model);
        let t1 = (self.tick + 1) as f64 * self.dt_s;
        let first = &mut self.first_contact_s;
        let tracker = &mut self.drop_tracker;
        let events = &mut self.events;
        self.integrator.advance_to(&mut self.model, t1, |v, md: &mut FlywheelModel| {
            let d = md.diagnostics();
            if first.is_none()
                && (d.catcher[0].normal_force_n > 0.0
                    || d.catcher[1].normal_force_n > 0.0
                    || d.axial.force_n > 0.0)
            {
                *first = Some(v.t_end);
                events.push(RigEvent::FirstContact { time_s: v.t_end });
            }
            if let Some(tr) = tracker {
                tr.observe(v.t_end, v.y_end, d);
            }
        })?;
        self.tick += 1;
        // The film's next factor, a slice a tick, after the physics (deterministic: it depends
        // only on the tick sequence).
        let rows = self.cfg.film_prepare_rows_per_tick as usize;
        if let (FilmModel::FiniteElement(films), true) = (&mut self.model.film, rows > 0) {
            for fe in films.fe.iter_mut().filter(|_| films.table.is_none()) {
                fe.prepare(rows);
            }
        }

        // Orbit while healthy.
        let y = &self.integrator.y;
        // Healthy: no fault has started, the watchdog is quiet and nothing has touched yet.
        let healthy = self.faults.list().iter().all(|e| e.state == faults::FaultState::Scheduled)
            && !self.watchdog_fired
            && self.first_contact_s.is_none();
        if healthy {
            for (j, z) in self.model.catcher_planes_m().into_iter().enumerate() {
                let (p, _) = FlywheelModel::rotor_point(y, z);
                self.levitated_max_orbit_m[j] = self.levitated_max_orbit_m[j].max(p[0].hypot(p[1]));
            }
        }

        // Sensors.
        let key = self.sensors.keyphasor(phi0, self.integrator.y[ix::PHR], t0, t1).is_some();
        self.observe(Some(self.dt_s), key);
        Ok(&self.obs)
    }

    /// Samples the sensors at the present state into the observation; the thermocouples' lag
    /// advances by `thermo_dt_s` when given.
    fn observe(&mut self, thermo_dt_s: Option<f64>, keyphasor: bool) {
        let y = &self.integrator.y;
        let zp = self.model.mb_planes_m();
        let (top, _) = FlywheelModel::rotor_point(y, zp[0]);
        let (bot, _) = FlywheelModel::rotor_point(y, zp[1]);
        let truth = [top[0], top[1], bot[0], bot[1], y[ix::ZR]];
        let probes = self.sensors.sample_probes(&truth);
        let mut currents = [0.0; 10];
        for k in 0..amb_axis::COUNT {
            currents[2 * k] = self.coils[k][0].current_a;
            currents[2 * k + 1] = self.coils[k][1].current_a;
        }
        let coil = self.sensors.sample_coil_currents(&currents);
        if let Some(dt) = thermo_dt_s {
            let temps = [
                FlywheelModel::temperatures(y, 0)[crate::model::thermal::OUTER_RACE],
                FlywheelModel::temperatures(y, 1)[crate::model::thermal::OUTER_RACE],
                FlywheelModel::temperatures(y, 1)[crate::model::thermal::HOUSING],
            ];
            self.sensors.update_thermocouples(&temps, dt);
        }
        let speed = self.sensors.sample_speed(y[NQ + ix::PHR] * 60.0 / std::f64::consts::TAU);
        self.obs = Observation {
            tick: self.tick,
            time_s: self.time_s(),
            probe_v: std::array::from_fn(|k| if probes[k].valid { probes[k].volts } else { f64::NAN }),
            coil_current_a: std::array::from_fn(|k| {
                [coil[2 * k].measured_current_a, coil[2 * k + 1].measured_current_a]
            }),
            speed_rev_per_min: if speed.valid { speed.speed_rpm } else { f64::NAN },
            keyphasor,
        };
    }

    /// The ground truth now (evaluates the model once).
    pub fn ground_truth(&mut self) -> GroundTruth {
        let it = &self.integrator;
        let (t, y, modes) = (it.t, it.y, it.modes);
        let sample = sample_at(&mut self.model, t, &y, &modes);
        let zp = self.model.mb_planes_m();
        let (top, _) = FlywheelModel::rotor_point(&y, zp[0]);
        let (bot, _) = FlywheelModel::rotor_point(&y, zp[1]);
        GroundTruth {
            tick: self.tick,
            sample,
            probe_true_um: [top[0] * 1e6, top[1] * 1e6, bot[0] * 1e6, bot[1] * 1e6, y[ix::ZR] * 1e6],
            control_current_a: std::array::from_fn(|k| {
                self.command.control_current_a[k] + self.side_load_a[k]
            }),
            coil_current_a: std::array::from_fn(|k| [self.coils[k][0].current_a, self.coils[k][1].current_a]),
            radial_contact: modes.radial_contact,
            axial_contact: modes.axial_contact,
            active_faults: self.faults.active().count() as u32,
            watchdog_fired: self.watchdog_fired,
            motor_tripped: self.motor_tripped,
        }
    }
}

/// FNV-1a over the bits of a state vector.
pub fn state_digest(y: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in y {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// Timing of an in-process loop's ticks (task execution time per tick, as real-time targets
/// record it).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopStats {
    pub ticks: u64,
    pub overruns: u64,
    /// How far the loop fell behind the wall clock at worst [µs] (realtime mode).
    pub max_lag_us: f64,
    #[serde(skip)]
    pub tet_ns: Vec<u64>,
    /// Everything the loop counted.
    #[serde(skip)]
    pub report: runner::RunReport,
}

impl LoopStats {
    /// Percentile of the task execution time [µs].
    pub fn tet_percentile_us(&self, q: f64) -> f64 {
        runner::percentile_us(&self.tet_ns, q)
    }
}

/// Runs `ticks` ticks with an in-process controller through the one loop ([`runner::run`]),
/// paced as `mode` says on `clock`; the controller answers each sample at once, so every mode
/// keeps the timing contract (the answer to sample k drives tick k + `rig.command_delay_ticks`).
/// `on_tick` sees the rig after every tick.
pub fn run_loop<C: clock::Clock, K: controller::Controller, F: FnMut(&mut Rig)>(
    rig: &mut Rig,
    controller: &mut K,
    clock: &C,
    mode: LoopMode,
    ticks: u64,
    on_tick: F,
) -> Result<LoopStats, runner::LoopError> {
    let mut port = runner::InProcess::new(controller, clock, on_tick);
    let mut opts = runner::RunOptions::new(mode, rig.cfg.tick_rate_hz);
    opts.ticks = Some(ticks);
    opts.keep_tet = true;
    let mut report = runner::run(rig, &mut port, clock, opts)?;
    Ok(LoopStats {
        ticks: report.status.ticks,
        overruns: report.status.overruns,
        max_lag_us: report.status.max_lag_us,
        tet_ns: std::mem::take(&mut report.tet_ns),
        report: runner::RunReport { tet_ns: Vec::new(), ..report },
    })
}
