//! The rotor-drop scenario of Section 3: release from levitation at speed, integrate, sample.
//!
//! At release the rotor is centred and spinning at the scenario speed; the whole assembly
//! (rotor, motor, flywheel) moves radially with the scenario's initial velocity; the motor and
//! flywheel sit in their steady synchronous unbalance response on their hubs (a levitated rotor
//! has been spinning long enough for that transient to die out), and hang axially at their static
//! sag on the hubs; the axial magnetic bearing stops carrying the weight at t = 0.

use serde::Serialize;

use crate::model::flywheel::{ix, FlywheelModel, ModelError, Modes, N, NQ, NT, TEMP};
use crate::model::params::{BodyParams, ModelParams};
use crate::sim::ode::{HybridSystem, IntegrationError, Integrator, Stats, StepView, Tolerances};
use crate::sim::pis::{Extras, PerformanceIndices, PiTracker};
use crate::sim::scenario::ScenarioParams;
use crate::sim::system::SystemIntegrator;

/// One output sample: the main signals of the drop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub rotor_speed_rev_per_min: f64,
    pub race_speed_top_rev_per_min: f64,
    pub race_speed_bottom_rev_per_min: f64,
    pub x_top_um: f64,
    pub y_top_um: f64,
    pub x_bottom_um: f64,
    pub y_bottom_um: f64,
    pub z_rotor_um: f64,
    pub normal_force_top_n: f64,
    pub normal_force_bottom_n: f64,
    pub friction_force_top_n: f64,
    pub friction_force_bottom_n: f64,
    pub axial_force_n: f64,
    /// Instantaneous whirl rate of the rotor centre at the bottom catcher plane,
    /// (x ẏ − y ẋ)/r² [rev/min].
    pub whirl_bottom_rev_per_min: f64,
    /// The same at the top catcher plane [rev/min].
    pub whirl_top_rev_per_min: f64,
    /// Radial rub power of both catcher bearings (Eq. 15) [W].
    pub rub_power_w: f64,
    /// Friction power of the bottom bearing's axial face [W].
    pub axial_rub_power_w: f64,
    pub drag_power_w: f64,
    pub eccentricity_top: f64,
    pub eccentricity_bottom: f64,
    pub rolling_top: bool,
    pub rolling_bottom: bool,
    /// Node temperatures of the top and bottom networks [°C] (`thermal::NODE_NAMES` order);
    /// written as separate CSV columns by the report.
    #[serde(skip)]
    pub temperatures_c: [[f64; NT]; 2],
}

/// The output sample at (t, y) in `modes` (evaluates the model there).
pub fn sample_at(model: &mut FlywheelModel, t: f64, y: &[f64; N], modes: &Modes) -> Sample {
    let mut dy = [0.0; N];
    model.eval(t, y, modes, &mut dy);
    let d = model.diagnostics();
    let rpm = 60.0 / std::f64::consts::TAU;
    let whirl_at = |c: usize| {
        let (p, v) = (d.catcher[c].rotor_position_m, d.catcher[c].rotor_velocity_m_s);
        let r2 = p[0] * p[0] + p[1] * p[1];
        if r2 > 0.0 {
            (p[0] * v[1] - p[1] * v[0]) / r2 * rpm
        } else {
            0.0
        }
    };
    let p = d.catcher[1].rotor_position_m;
    Sample {
        t_s: t,
        rotor_speed_rev_per_min: d.rotor_speed_rad_s * rpm,
        race_speed_top_rev_per_min: d.catcher[0].race_speed_rad_s * rpm,
        race_speed_bottom_rev_per_min: d.catcher[1].race_speed_rad_s * rpm,
        x_top_um: d.catcher[0].rotor_position_m[0] * 1e6,
        y_top_um: d.catcher[0].rotor_position_m[1] * 1e6,
        x_bottom_um: p[0] * 1e6,
        y_bottom_um: p[1] * 1e6,
        z_rotor_um: y[ix::ZR] * 1e6,
        normal_force_top_n: d.catcher[0].normal_force_n,
        normal_force_bottom_n: d.catcher[1].normal_force_n,
        friction_force_top_n: d.catcher[0].friction_force_n,
        friction_force_bottom_n: d.catcher[1].friction_force_n,
        axial_force_n: d.axial.force_n,
        whirl_bottom_rev_per_min: whirl_at(1),
        whirl_top_rev_per_min: whirl_at(0),
        rub_power_w: d.catcher[0].rub_power_w + d.catcher[1].rub_power_w,
        axial_rub_power_w: d.axial.rub_power_w,
        drag_power_w: d.catcher[0].drag_power_w + d.catcher[1].drag_power_w,
        eccentricity_top: d.catcher[0].eccentricity_ratio,
        eccentricity_bottom: d.catcher[1].eccentricity_ratio,
        rolling_top: modes.radial_contact[0]
            && modes.radial_friction[0] == crate::model::contact::Friction::Stick,
        rolling_bottom: modes.radial_contact[1]
            && modes.radial_friction[1] == crate::model::contact::Friction::Stick,
        temperatures_c: [FlywheelModel::temperatures(y, 0), FlywheelModel::temperatures(y, 1)],
    }
}

/// What a drop reads: the model's parameters, the scenario and the integrator's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DropParams {
    pub model: ModelParams,
    pub scenario: ScenarioParams,
    pub integrator: Tolerances,
}

/// A drop in progress.
pub struct DropSim {
    pub model: FlywheelModel,
    pub integrator: SystemIntegrator,
    pub tracker: PiTracker,
    pub duration_s: f64,
}

/// Results of a whole run.
#[derive(Debug, Clone, Serialize)]
pub struct DropResult {
    pub pis: PerformanceIndices,
    pub extras: Extras,
    pub simulated_time_s: f64,
    #[serde(skip)]
    pub stats: Stats,
}

/// Steady synchronous response (x, y, ẋ, ẏ at t = 0) of a body on its hub to its own unbalance,
/// with the rotor held centred: solves the complex 2×2 hub equations.
fn unbalance_response(b: &BodyParams, spin_rad_s: f64) -> [f64; 4] {
    let w = spin_rad_s;
    let h = &b.hub;
    let f = b.mass_kg * b.unbalance_eccentricity_m * w * w;
    let ph = b.unbalance_phase_deg.to_radians();
    // Complex amplitudes (re, im): F_x = f e^{iφ}, F_y = f e^{i(φ − π/2)}.
    let fx = (f * ph.cos(), f * ph.sin());
    let fy = (f * (ph - std::f64::consts::FRAC_PI_2).cos(), f * (ph - std::f64::consts::FRAC_PI_2).sin());
    let mw2 = b.mass_kg * w * w;
    let a11 = (h.kt_xx_n_per_m - mw2, w * h.ct_x_n_s_per_m);
    let a12 = (h.kt_xy_n_per_m, 0.0);
    let a21 = (h.kt_yx_n_per_m, 0.0);
    let a22 = (h.kt_yy_n_per_m - mw2, w * h.ct_y_n_s_per_m);
    let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    let sub = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0, a.1 - b.1);
    let div = |a: (f64, f64), b: (f64, f64)| {
        let d = b.0 * b.0 + b.1 * b.1;
        ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
    };
    let det = sub(mul(a11, a22), mul(a12, a21));
    let x = div(sub(mul(fx, a22), mul(a12, fy)), det);
    let y = div(sub(mul(a11, fy), mul(a21, fx)), det);
    // x(t) = Re(X e^{iωt}): x(0) = Re X, ẋ(0) = −ω Im X.
    [x.0, y.0, -w * x.1, -w * y.1]
}

/// The state at release.
pub fn initial_state(p: &DropParams) -> [f64; N] {
    let mut y = [0.0; N];
    let v = NQ;
    let sc = &p.scenario;
    for j in 0..2 {
        y[TEMP[j]..TEMP[j] + NT].fill(sc.initial_temperature_c);
    }
    let spin = sc.initial_speed_rev_per_min * std::f64::consts::TAU / 60.0;
    y[v + ix::PHR] = spin;
    let dir = sc.initial_velocity_direction_deg.to_radians();
    let (vx, vy) = (sc.initial_radial_velocity_m_s * dir.cos(), sc.initial_radial_velocity_m_s * dir.sin());
    y[v + ix::XR] = vx;
    y[v + ix::YR] = vy;
    for (base, body) in [(ix::MOTOR, &p.model.motor), (ix::FLYWHEEL, &p.model.flywheel)] {
        let r = unbalance_response(body, spin);
        y[base] = r[0];
        y[base + 1] = r[1];
        y[v + base] = r[2] + vx;
        y[v + base + 1] = r[3] + vy;
        y[base + 2] = body.mass_kg * sc.gravity_m_s2 / body.hub.axial_stiffness_n_per_m;
    }
    y
}

impl DropSim {
    /// A drop released at t = 0 with the scenario's duration. Fails only if the bearing model
    /// cannot be built (a Newton–Raphson solve of the stiffness table did not converge).
    pub fn new(p: DropParams) -> Result<Self, ModelError> {
        let y0 = initial_state(&p);
        let duration_s = p.scenario.duration_s;
        let whirl_window_s = p.scenario.whirl_window_s;
        let tol = p.integrator;
        let mut model = FlywheelModel::new(p.model)?;
        // Held sub-models (the FE film's linearisation) start from the release state.
        model.after_step(0.0, &y0, &Modes::free());
        let integrator = Integrator::new(&mut model, 0.0, y0, Modes::free(), tol, 1e-6);
        let mut tracker = PiTracker::new(&model, duration_s, whirl_window_s);
        tracker.observe(0.0, &integrator.y, model.diagnostics());
        Ok(Self { model, integrator, tracker, duration_s })
    }

    /// A drop from a given state (e.g. the virtual rig's at the instant its bearings failed),
    /// running until `t0_s + duration_s`.
    pub fn from_state(
        p: DropParams,
        t0_s: f64,
        y0: [f64; N],
        modes: Modes,
        duration_s: f64,
    ) -> Result<Self, ModelError> {
        let whirl_window_s = p.scenario.whirl_window_s;
        let tol = p.integrator;
        let mut model = FlywheelModel::new(p.model)?;
        model.after_step(t0_s, &y0, &modes);
        let integrator = Integrator::new(&mut model, t0_s, y0, modes, tol, 1e-6);
        let mut tracker = PiTracker::new(&model, t0_s + duration_s, whirl_window_s);
        tracker.observe(t0_s, &integrator.y, model.diagnostics());
        Ok(Self { model, integrator, tracker, duration_s: t0_s + duration_s })
    }

    /// Advances exactly to `t_s`, tracking the PIs at every step and event.
    pub fn advance_to(&mut self, t_s: f64) -> Result<(), IntegrationError> {
        let tracker = &mut self.tracker;
        self.integrator.advance_to(&mut self.model, t_s, |v, m: &mut FlywheelModel| {
            tracker.observe(v.t_end, v.y_end, m.diagnostics())
        })?;
        Ok(())
    }

    /// The current output sample (evaluates the model once at the current point).
    pub fn sample(&mut self) -> Sample {
        let it = &self.integrator;
        sample_at(&mut self.model, it.t, &it.y, &it.modes)
    }

    /// Runs to the scenario's end, handing `sink` a sample at t = 0 and every
    /// `output_interval_s`. Samples come from the integrator's dense output, so the output grid
    /// does not shorten the integration steps.
    pub fn run<F: FnMut(&Sample)>(
        &mut self,
        output_interval_s: f64,
        mut sink: F,
    ) -> Result<DropResult, IntegrationError> {
        sink(&self.sample());
        let mut k = 1u64;
        let mut y = [0.0; N];
        let duration = self.duration_s;
        self.run_observing(|v, m| loop {
            let t = k as f64 * output_interval_s;
            if t > v.t_end * (1.0 + 1e-12) || t > duration * (1.0 + 1e-12) {
                break;
            }
            v.interpolate(t, &mut y);
            sink(&sample_at(m, t, &y, &v.modes_during));
            k += 1;
        })
    }

    /// Runs to the end without output samples: the PIs only, which is all the parametric study
    /// and the method comparison use. Each sample is an evaluation of the model at an
    /// interpolated state (12,500 of I-3's ≈ 293,000), and nothing else depends on them, so the
    /// PIs are the same bits as [`Self::run`]'s.
    pub fn run_pis(&mut self) -> Result<DropResult, IntegrationError> {
        self.run_observing(|_, _| {})
    }

    /// Runs to the end, the PI tracker observing every step before `after` sees it.
    fn run_observing(
        &mut self,
        mut after: impl FnMut(&StepView<'_, N, Modes>, &mut FlywheelModel),
    ) -> Result<DropResult, IntegrationError> {
        let tracker = &mut self.tracker;
        self.integrator.advance_to(&mut self.model, self.duration_s, |v, m: &mut FlywheelModel| {
            tracker.observe(v.t_end, v.y_end, m.diagnostics());
            after(v, m);
        })?;
        Ok(self.result())
    }

    /// The PIs of the run so far.
    pub fn result(&self) -> DropResult {
        let (pis, extras) = self.tracker.finish();
        DropResult { pis, extras, simulated_time_s: self.integrator.t, stats: self.integrator.stats }
    }
}
