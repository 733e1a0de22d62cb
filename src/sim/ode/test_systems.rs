//! Small hybrid systems with closed-form solutions, and the tolerances, that the integrator's
//! unit tests share.

use super::{HybridSystem, Integrator, Method, Tolerances};

/// Harmonic oscillator with a wall at x = −0.5 (perfectly elastic bounce as an event).
pub(super) struct Bouncer {
    pub(super) bounces: u32,
}
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct NoModes;

impl HybridSystem<2, 1> for Bouncer {
    type Modes = NoModes;
    fn rhs(&mut self, _t: f64, y: &[f64; 2], _m: &NoModes, dy: &mut [f64; 2]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }
    fn event_values(&self, _m: &NoModes, _g: &mut [f64; 1]) {}
    fn handle_event(&mut self, _t: f64, _y: &[f64; 2], _m: &mut NoModes, _w: usize) {
        self.bounces += 1;
    }
    fn absolute_tolerance(&self, _tol: &Tolerances, a: &mut [f64; 2]) {
        *a = [1e-12; 2];
    }
}

pub(super) fn tol() -> Tolerances {
    Tolerances {
        rtol: 1e-10,
        // The systems here set their components' absolute tolerances themselves.
        atol_position_m: 1e-12,
        atol_angle_rad: 1e-12,
        atol_velocity_m_s: 1e-12,
        atol_rate_rad_s: 1e-12,
        atol_energy_j: 1e-12,
        atol_temperature_c: 1e-12,
        min_step_s: 1e-12,
        max_step_s: 0.1,
        max_events_per_instant: 10,
        method: Method::DormandPrince5,
        jacobian_max_age: 1,
        fixed_step_s: 0.0,
    }
}

/// Integrates the unit oscillator to 100 targets 0.137 s apart, asserting that each is landed
/// on exactly and that x and v stay within `bound` of cos t and −sin t; returns the integrator.
pub(super) fn oscillator_landing_on_targets(tol: Tolerances, bound: f64) -> Integrator<2, 1, NoModes> {
    let mut s = Bouncer { bounces: 0 };
    let mut it: Integrator<2, 1, NoModes> = Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, 1e-3);
    for k in 1..=100 {
        let t = k as f64 * 0.137;
        it.advance_to(&mut s, t, |_, _| {}).unwrap();
        assert_eq!(it.t, t);
        assert!((it.y[0] - t.cos()).abs() < bound, "x at {t}");
        assert!((it.y[1] + t.sin()).abs() < bound, "v at {t}");
    }
    it
}

/// A ball falling under unit gravity, with the event "height crosses zero" located.
pub(super) struct Falling {
    pub(super) last: [f64; 2],
    /// Whether the event's value is offered from the state (`state_event_value`).
    pub(super) state_only: bool,
}
impl HybridSystem<2, 1> for Falling {
    type Modes = bool;
    fn rhs(&mut self, _t: f64, y: &[f64; 2], _m: &bool, dy: &mut [f64; 2]) {
        self.last = *y;
        dy[0] = y[1];
        dy[1] = -1.0;
    }
    fn event_values(&self, m: &bool, g: &mut [f64; 1]) {
        g[0] = if *m { 1.0 } else { self.last[0] };
    }
    fn state_event_value(&self, _t: f64, y: &[f64; 2], m: &bool, _w: usize) -> Option<f64> {
        self.state_only.then_some(if *m { 1.0 } else { y[0] })
    }
    fn handle_event(&mut self, _t: f64, _y: &[f64; 2], m: &mut bool, _w: usize) {
        *m = true;
    }
    fn absolute_tolerance(&self, _tol: &Tolerances, a: &mut [f64; 2]) {
        *a = [1e-12; 2];
    }
}
