//! The paper's performance indices (Section 3), tracked at every accepted integration step and
//! every event, not only at output samples, so short peaks are not missed.
//!
//! How each is computed:
//! 1. `peak_normal_force_n`: the largest radial rotor/inner-race normal force F_n of Eq. 2 at
//!    either catcher bearing over the run (the axial shoulder force is reported separately as
//!    `peak_axial_force_n` in the extras).
//! 2. `peak_impulse_n_s`: the time integral of F_n over the run, ∫F_n dt, for each catcher
//!    bearing; the larger of the two.
//! 3. `min_mb_air_gap_mm`: the magnetic-bearing radial gap (Table 3, 0.508 mm) minus the largest
//!    radial excursion of the rotor centre at either magnetic-bearing plane.
//! 4. `final_whirl_rev_per_min`: the mean whirl rate of the rotor centre about the bottom
//!    catcher bearing's centre (the housing axis) over the last `scenario.whirl_window_s` of the
//!    run: the unwrapped change of the orbit angle divided by the window. Negative = backward
//!    (opposite to the spin).
//!
//! 5.–7. `max_drag_power_w`, `max_rub_power_w`, `max_total_power_w`: the largest value over the
//!    run of the drag power Σ T_d ω_b, the rub power Σ F_t V_rel (Eq. 15: the radial
//!    rotor/inner-race contacts), and their sum (Eq. 16), each summed over both catcher bearings
//!    at the same instant. The bottom bearing's axial face friction is not in Eq. 15: its peak
//!    power and heat are `max_axial_rub_power_w` and `axial_rub_heat_j` in the extras (the
//!    thermal network takes that heat in all the same).
//!
//! 8.–10. `drag_heat_j`, `rub_heat_j`, `total_heat_j`: the time integrals of those powers at the
//!    end of the run (heat only accumulates, so the maximum is the final value).
//!
//! 11.–14. `dt_inner_race_c`, `dt_inner_lubricant_c`, `dt_ball_c`, `dt_outer_lubricant_c`: the
//!    bottom catcher bearing's node temperatures T_i, T_Li, T_b, T_Le at the end of the run minus
//!    the initial temperature (Section 3 and reference-case.md: bottom CB, end of run).

use serde::{Deserialize, Serialize};

use crate::model::flywheel::{acc, Diagnostics, FlywheelModel, N, TEMP};
use crate::model::thermal;

/// PIs 1–10, in the paper's order (field order is the JSON order).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PerformanceIndices {
    pub peak_normal_force_n: f64,
    pub peak_impulse_n_s: f64,
    pub min_mb_air_gap_mm: f64,
    pub final_whirl_rev_per_min: f64,
    pub max_drag_power_w: f64,
    pub max_rub_power_w: f64,
    pub max_total_power_w: f64,
    pub drag_heat_j: f64,
    pub rub_heat_j: f64,
    pub total_heat_j: f64,
    /// PIs 11–14: temperature rises of the bottom catcher bearing at the end of the run [°C]:
    /// inner race ΔT_i, inner-race/ball lubricant ΔT_Li, ball ΔT_b, outer-race/ball lubricant ΔT_Le.
    pub dt_inner_race_c: f64,
    pub dt_inner_lubricant_c: f64,
    pub dt_ball_c: f64,
    pub dt_outer_lubricant_c: f64,
}

/// Values beside the PIs that explain a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Extras {
    pub peak_axial_force_n: f64,
    /// ∫ F_cz dt of the bottom bearing's axial contact (it carries the rotor's weight) [N s].
    pub axial_impulse_n_s: f64,
    pub peak_normal_force_top_n: f64,
    pub peak_normal_force_bottom_n: f64,
    pub first_contact_s: Option<f64>,
    pub final_rotor_speed_rev_per_min: f64,
    pub final_race_speed_rev_per_min: [f64; 2],
    pub max_eccentricity_ratio: [f64; 2],
    /// Peak friction power of the bottom bearing's axial face [W].
    pub max_axial_rub_power_w: f64,
    /// Friction heat of the bottom bearing's axial face, ∫ F_ta V_a dt [J].
    pub axial_rub_heat_j: f64,
    /// The most backward instantaneous whirl rate of the rotor centre about the housing axis,
    /// (x ẏ − y ẋ)/r², at either catcher plane while it touches that bearing [rev/min] (0 when it
    /// never whirls backward in contact). PI 4 is the mean over the last window only.
    pub peak_backward_whirl_rev_per_min: f64,
}

/// Running maxima and the whirl window.
#[derive(Debug, Clone)]
pub struct PiTracker {
    mb_gap_m: f64,
    mb_planes_m: [f64; 2],
    initial_temperature_c: f64,
    whirl_start_s: f64,
    max_fn: [f64; 2],
    max_fa: f64,
    max_mb_excursion_m: f64,
    max_drag_w: f64,
    max_rub_w: f64,
    max_total_w: f64,
    max_axial_rub_w: f64,
    /// Most negative contact whirl rate so far [rad/s].
    min_contact_whirl_rad_s: f64,
    max_ecc: [f64; 2],
    first_contact_s: Option<f64>,
    whirl_angle: Option<(f64, f64, f64)>, // (t_start, unwrapped angle at start, current unwrapped)
    last_angle: f64,
    last: Option<LastPoint>,
}

/// What [`PiTracker::finish`] reads from the last observed point: a few values, not the whole
/// state and diagnostics, so that an observation copies little.
#[derive(Debug, Clone, Copy, Default)]
struct LastPoint {
    t_s: f64,
    drag_heat_j: f64,
    rub_heat_j: f64,
    axial_rub_heat_j: f64,
    impulse_n_s: [f64; 2],
    axial_impulse_n_s: f64,
    /// Bottom catcher: inner race, inner lubricant, ball, outer lubricant [°C].
    temps_c: [f64; 4],
    rotor_speed_rad_s: f64,
    race_speed_rad_s: [f64; 2],
}

impl PiTracker {
    /// The final-whirl window is the last `whirl_window_s` before `duration_s`.
    pub fn new(model: &FlywheelModel, duration_s: f64, whirl_window_s: f64) -> Self {
        Self {
            mb_gap_m: model.p.rotor.mb_radial_gap_m,
            initial_temperature_c: model.p.initial_temperature_c,
            mb_planes_m: model.mb_planes_m(),
            whirl_start_s: duration_s - whirl_window_s,
            max_fn: [0.0; 2],
            max_fa: 0.0,
            max_mb_excursion_m: 0.0,
            max_drag_w: 0.0,
            max_rub_w: 0.0,
            max_total_w: 0.0,
            max_axial_rub_w: 0.0,
            min_contact_whirl_rad_s: 0.0,
            max_ecc: [0.0; 2],
            first_contact_s: None,
            whirl_angle: None,
            last_angle: 0.0,
            last: None,
        }
    }

    /// Records one point (after an accepted step or an event).
    pub fn observe(&mut self, t: f64, y: &[f64; N], d: &Diagnostics) {
        for j in 0..2 {
            let c = &d.catcher[j];
            self.max_fn[j] = self.max_fn[j].max(c.normal_force_n);
            self.max_ecc[j] = self.max_ecc[j].max(c.eccentricity_ratio);
            if c.normal_force_n > 0.0 {
                if self.first_contact_s.is_none() {
                    self.first_contact_s = Some(t);
                }
                // In contact the centre is at least the clearance away from the axis: r² > 0.
                let (p, v) = (c.rotor_position_m, c.rotor_velocity_m_s);
                let whirl = (p[0] * v[1] - p[1] * v[0]) / (p[0] * p[0] + p[1] * p[1]);
                self.min_contact_whirl_rad_s = self.min_contact_whirl_rad_s.min(whirl);
            }
        }
        self.max_fa = self.max_fa.max(d.axial.force_n);
        for &z in &self.mb_planes_m {
            let (p, _) = FlywheelModel::rotor_point(y, z);
            self.max_mb_excursion_m = self.max_mb_excursion_m.max(crate::model::planar_norm(p[0], p[1]));
        }
        let drag = d.catcher[0].drag_power_w + d.catcher[1].drag_power_w;
        let rub = d.catcher[0].rub_power_w + d.catcher[1].rub_power_w;
        self.max_drag_w = self.max_drag_w.max(drag);
        self.max_rub_w = self.max_rub_w.max(rub);
        self.max_total_w = self.max_total_w.max(drag + rub);
        self.max_axial_rub_w = self.max_axial_rub_w.max(d.axial.rub_power_w);

        if t >= self.whirl_start_s {
            let p = d.catcher[1].rotor_position_m;
            let ang = p[1].atan2(p[0]);
            match &mut self.whirl_angle {
                None => self.whirl_angle = Some((t, ang, ang)),
                Some((_, _, cur)) => {
                    let mut da = ang - self.last_angle;
                    da -= std::f64::consts::TAU * (da / std::f64::consts::TAU).round();
                    *cur += da;
                }
            }
            self.last_angle = ang;
        }
        let b = TEMP[1];
        self.last = Some(LastPoint {
            t_s: t,
            drag_heat_j: y[acc::DRAG[0]] + y[acc::DRAG[1]],
            rub_heat_j: y[acc::RUB[0]] + y[acc::RUB[1]],
            axial_rub_heat_j: y[acc::AXIAL_RUB],
            impulse_n_s: [y[acc::IMPULSE[0]], y[acc::IMPULSE[1]]],
            axial_impulse_n_s: y[acc::AXIAL_IMPULSE],
            temps_c: [
                y[b + thermal::INNER_RACE],
                y[b + thermal::INNER_LUBRICANT],
                y[b + thermal::BALL],
                y[b + thermal::OUTER_LUBRICANT],
            ],
            rotor_speed_rad_s: d.rotor_speed_rad_s,
            race_speed_rad_s: [d.catcher[0].race_speed_rad_s, d.catcher[1].race_speed_rad_s],
        });
    }

    /// The PIs of the run so far (final values use the last observed point).
    pub fn finish(&self) -> (PerformanceIndices, Extras) {
        let (t_end, last) = match &self.last {
            Some(l) => (l.t_s, *l),
            None => (0.0, LastPoint { temps_c: [self.initial_temperature_c; 4], ..LastPoint::default() }),
        };
        let whirl = match self.whirl_angle {
            Some((t0, a0, a1)) if t_end > t0 => (a1 - a0) / (t_end - t0) * 60.0 / std::f64::consts::TAU,
            _ => 0.0,
        };
        let (drag, rub) = (last.drag_heat_j, last.rub_heat_j);
        let rpm = 60.0 / std::f64::consts::TAU;
        (
            PerformanceIndices {
                peak_normal_force_n: self.max_fn[0].max(self.max_fn[1]),
                peak_impulse_n_s: last.impulse_n_s[0].max(last.impulse_n_s[1]),
                min_mb_air_gap_mm: (self.mb_gap_m - self.max_mb_excursion_m) * 1e3,
                final_whirl_rev_per_min: whirl,
                max_drag_power_w: self.max_drag_w,
                max_rub_power_w: self.max_rub_w,
                max_total_power_w: self.max_total_w,
                drag_heat_j: drag,
                rub_heat_j: rub,
                total_heat_j: drag + rub,
                dt_inner_race_c: last.temps_c[0] - self.initial_temperature_c,
                dt_inner_lubricant_c: last.temps_c[1] - self.initial_temperature_c,
                dt_ball_c: last.temps_c[2] - self.initial_temperature_c,
                dt_outer_lubricant_c: last.temps_c[3] - self.initial_temperature_c,
            },
            Extras {
                peak_axial_force_n: self.max_fa,
                axial_impulse_n_s: last.axial_impulse_n_s,
                peak_normal_force_top_n: self.max_fn[0],
                peak_normal_force_bottom_n: self.max_fn[1],
                first_contact_s: self.first_contact_s,
                final_rotor_speed_rev_per_min: last.rotor_speed_rad_s * rpm,
                final_race_speed_rev_per_min: [
                    last.race_speed_rad_s[0] * rpm,
                    last.race_speed_rad_s[1] * rpm,
                ],
                max_eccentricity_ratio: self.max_ecc,
                max_axial_rub_power_w: self.max_axial_rub_w,
                axial_rub_heat_j: last.axial_rub_heat_j,
                peak_backward_whirl_rev_per_min: self.min_contact_whirl_rad_s * rpm,
            },
        )
    }
}
