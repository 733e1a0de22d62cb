//! The rig's actuators over one tick: the magnetic bearings' amplifiers and coils, and the spin
//! motor's speed loop.

use crate::model::amb::{self, AmbAxisParams, AmbParams, AmplifierMode, CoilState};
use crate::model::flywheel::{amb_axis, ix, FlywheelModel};

use super::super::controller::Command;
use super::super::settings::MotorParams;

/// The rotor's displacement along the five bearing axes (top x, y, bottom x, y at the magnetic
/// bearings' planes `planes_m`, then axial) [m].
pub(super) fn axis_displacements_m(
    y: &[f64; crate::model::flywheel::N],
    planes_m: [f64; 2],
) -> [f64; amb_axis::COUNT] {
    let (top, _) = FlywheelModel::rotor_point(y, planes_m[0]);
    let (bot, _) = FlywheelModel::rotor_point(y, planes_m[1]);
    [top[0], top[1], bot[0], bot[1], y[ix::ZR]]
}

/// Drives every axis's two coils over one tick `dt_s`: the amplifiers follow the command plus
/// the side-load current (split about the bias) unless a fault or the watchdog turns them off,
/// each coil's current moving against its own air gap. Returns each coil's mean current over the
/// tick, which carries the force (a trip empties the coil at once).
#[allow(clippy::too_many_arguments)]
pub(super) fn drive_coils(
    params: &AmbParams,
    coils: &mut [[CoilState; 2]; amb_axis::COUNT],
    command: &Command,
    side_load_a: &[f64; amb_axis::COUNT],
    amp_fault: &[Option<AmplifierMode>; amb_axis::COUNT],
    amplifiers_off: bool,
    x_axis_m: [f64; amb_axis::COUNT],
    dt_s: f64,
) -> [[f64; 2]; amb_axis::COUNT] {
    let mut mean = [[0.0; 2]; amb_axis::COUNT];
    for k in 0..amb_axis::COUNT {
        let p: &AmbAxisParams = if k == amb_axis::AXIAL { &params.axial } else { &params.radial };
        let ic = command.control_current_a[k] + side_load_a[k];
        let (rp, rm) = amb::axis_currents(p.bias_current_a, ic, p.max_coil_current_a);
        let mode = if amplifiers_off {
            AmplifierMode::Tripped
        } else {
            amp_fault[k].unwrap_or(AmplifierMode::Normal)
        };
        let gaps = [p.nominal_gap_m - x_axis_m[k], p.nominal_gap_m + x_axis_m[k]];
        for (c, (r, g)) in [(0, (rp, gaps[0])), (1, (rm, gaps[1]))] {
            let before = coils[k][c].current_a;
            amb::step_coil(p, &mut coils[k][c], r, g, dt_s, mode);
            // A trip empties the coil at once; otherwise the current moves smoothly and its mean
            // over the tick carries the force.
            mean[k][c] =
                if mode == AmplifierMode::Tripped { 0.0 } else { 0.5 * (before + coils[k][c].current_a) };
        }
    }
    mean
}

/// The spin motor's torque [N m]: a proportional speed loop on the rotor's spin rate `w_rad_s`,
/// limited to the motor's torque.
pub(super) fn motor_torque_n_m(m: &MotorParams, w_rad_s: f64) -> f64 {
    let w_set = m.set_speed_rev_per_min * std::f64::consts::TAU / 60.0;
    (m.speed_gain_n_m_s_per_rad * (w_set - w_rad_s)).clamp(-m.max_torque_n_m, m.max_torque_n_m)
}
