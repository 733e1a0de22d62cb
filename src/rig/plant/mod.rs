//! The plant step: the rig (the drop physics with its magnetic bearings, sensors and faults) built
//! from its settings and advanced one tick at a time.

mod actuators;
mod excitation;
mod fault_effects;

use crate::model::amb::{self, AmplifierMode, CoilState};
use crate::model::damper::FilmModel;
use crate::model::flywheel::{amb_axis, ix, AmbActuators, FlywheelModel, ModelError, Modes, NQ};
use crate::model::params::DamperModelKind;
use crate::rig_params::RigParams;
use crate::sim::drop::{initial_state, sample_at};
use crate::sim::ode::{IntegrationError, Integrator};
use crate::sim::pis::PiTracker;
use crate::sim::system::SystemIntegrator;

use super::controller::{Command, Observation};
use super::events::{EventSink, RigEvent};
use super::faults::{self, FaultEntry, FaultManager};
use super::film;
use super::sensors::{self, SensorBank, SensorError};
use super::settings::{RigConfig, RigConfigError, StartState, WatchdogPolicy};
use super::truth::{state_digest, GroundTruth};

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

/// The rig.
pub struct Rig {
    pub model: FlywheelModel,
    pub integrator: SystemIntegrator,
    pub cfg: RigConfig,
    pub sensors: SensorBank,
    pub faults: FaultManager,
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
    /// The test sines on the controller's probe input (excitation faults).
    excitation: excitation::Excitations,
    bearing_failed_at: Option<f64>,
    first_contact_s: Option<f64>,
    /// The rotor is (or was) levitated: from the start when it starts levitated, from its
    /// lift-off (the first tick that ends with nothing touching) when it starts resting.
    lifted_off: bool,
    /// Something touched after the lift-off.
    touched_down: bool,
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
            excitation: excitation::Excitations::default(),
            bearing_failed_at: None,
            first_contact_s: None,
            lifted_off: cfg.start == StartState::Levitated,
            touched_down: false,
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
    pub fn first_contact_s(&self) -> Option<f64> {
        self.first_contact_s
    }
    pub fn bearing_failed_at_s(&self) -> Option<f64> {
        self.bearing_failed_at
    }
    /// Largest radial excursion at the (top, bottom) catcher planes while healthy (levitated:
    /// from the start, or from the lift-off of a resting start, until any fault, watchdog trip or
    /// touchdown) [m]. An excitation is a test signal, not a fault here: the
    /// orbit keeps being taken while only excitations have started, so a sensitivity test shows
    /// the rotor stayed levitated under it.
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

    /// One tick: `command` is the answer due now (None: none came), the silence counted in ticks
    /// since the last one; what happens is said into `events`.
    pub fn tick(
        &mut self,
        command: Option<&Command>,
        events: &mut dyn EventSink,
    ) -> Result<&Observation, IntegrationError> {
        let silent_s = (self.tick - self.last_command_tick) as f64 * self.dt_s;
        self.tick_timed(command, silent_s, events)
    }

    /// One tick: `command` is the answer due now (None: none came); `silent_s` is how long the
    /// loop has delivered no answer, as it counts it (wall time in real time), which the watchdog
    /// judges when no command came. Whether a delivered command reaches the plant (a controller
    /// loss) is the rig's alone to judge.
    pub fn tick_timed(
        &mut self,
        command: Option<&Command>,
        silent_s: f64,
        events: &mut dyn EventSink,
    ) -> Result<&Observation, IntegrationError> {
        let t0 = self.time_s();
        let phi0 = self.integrator.y[ix::PHR];
        // Faults due now.
        self.due.clear();
        let mut due = std::mem::take(&mut self.due);
        self.faults.activate_due(t0, &mut due);
        for e in &due {
            events.emit(RigEvent::FaultActivated { time_s: t0, id: e.id, fault: e.fault });
            self.apply(e.id, &e.fault, events);
        }
        self.due = due;

        // The command, or the watchdog. A lost controller (the fault) reaches nothing, whatever
        // the loop delivers: its silence counts from the last command that reached the plant.
        let reaching = command.filter(|_| !self.controller_lost);
        match reaching {
            Some(c) => match c.check(self.cfg.command_limit_a()) {
                Ok(()) => {
                    self.command = *c;
                    self.last_command_tick = self.tick;
                    self.watchdog_fired = false;
                }
                Err(e) => {
                    self.rejected_commands += 1;
                    if self.rejected_commands <= 10 {
                        events.emit(RigEvent::CommandRejected { time_s: t0, reason: e.to_string() });
                    }
                }
            },
            None => {
                let silent = if command.is_some() {
                    (self.tick - self.last_command_tick) as f64 * self.dt_s
                } else {
                    silent_s
                };
                if silent >= self.cfg.watchdog_timeout_s && !self.watchdog_fired {
                    self.watchdog_fired = true;
                    events.emit(RigEvent::Watchdog {
                        time_s: t0,
                        silent_s: silent,
                        policy: self.cfg.watchdog_policy,
                    });
                }
            }
        }
        let amplifiers_off = self.watchdog_fired && self.cfg.watchdog_policy == WatchdogPolicy::AmplifiersOff;

        // Amplifiers and coils over the tick; the force uses each coil's mean current.
        let mean = actuators::drive_coils(
            &self.cfg.amb,
            &mut self.coils,
            &self.command,
            &self.side_load_a,
            &self.amp_fault,
            amplifiers_off,
            actuators::axis_displacements_m(&self.integrator.y, self.model.mb_planes_m()),
            self.dt_s,
        );
        if let Some(a) = &mut self.model.amb {
            a.coil_current_a = mean;
        }
        self.model.loads.spin_torque_n_m = if self.motor_tripped {
            0.0
        } else {
            actuators::motor_torque_n_m(&self.cfg.motor, self.integrator.y[NQ + ix::PHR])
        };

        // Physics, exactly one period.
        self.integrator.restart(&mut self.model);
        let t1 = (self.tick + 1) as f64 * self.dt_s;
        let first = &mut self.first_contact_s;
        let (lifted_off, touched_down) = (self.lifted_off, &mut self.touched_down);
        let tracker = &mut self.drop_tracker;
        self.integrator.advance_to(&mut self.model, t1, |v, md: &mut FlywheelModel| {
            let d = md.diagnostics();
            let touching = d.catcher[0].normal_force_n > 0.0
                || d.catcher[1].normal_force_n > 0.0
                || d.axial.force_n > 0.0;
            if touching && lifted_off {
                *touched_down = true;
            }
            if first.is_none() && touching {
                *first = Some(v.t_end);
                events.emit(RigEvent::FirstContact { time_s: v.t_end });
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
        let m = &self.integrator.modes;
        if !self.lifted_off && !m.radial_contact[0] && !m.radial_contact[1] && !m.axial_contact {
            self.lifted_off = true;
        }
        // Healthy: no fault other than a test signal has started, the watchdog is quiet, and the
        // rotor has lifted off and not touched since.
        let healthy = self
            .faults
            .list()
            .iter()
            .all(|e| e.state == faults::FaultState::Scheduled || e.fault.is_test_signal())
            && !self.watchdog_fired
            && self.lifted_off
            && !self.touched_down;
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
        let truth = actuators::axis_displacements_m(y, self.model.mb_planes_m());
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
        let time_s = self.time_s();
        // The excitations join the controller's input after the sensor model.
        let mut probe_v = probes.map(|p| if p.valid { p.volts } else { f64::NAN });
        self.excitation.add_to(&mut probe_v, time_s);
        self.obs = Observation {
            tick: self.tick,
            time_s,
            probe_v,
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
        let x_axis = actuators::axis_displacements_m(&y, self.model.mb_planes_m());
        GroundTruth {
            tick: self.tick,
            sample,
            probe_true_um: x_axis.map(|x| x * 1e6),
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
