//! The levitated plant, linearised about its operating point: the rotor, the motor and the
//! flywheel on their hubs with gyroscopics at a spin speed, the magnetic bearings' current gain
//! and negative stiffness at the weight-carrying point, the coils' current loops and the probes.
//!
//! Levitated, nothing touches: the catcher bearings' races, the films and the thermal networks
//! are not coupled to the rotor (and so not in the model), the spin is held by the motor's speed
//! loop (a cyclic coordinate), and gravity and the unbalance are inputs that do not change the
//! linear dynamics. What remains is 15 coordinates (x, y, z, θx, θy of each body) and their
//! rates, and one control current a magnetic-bearing axis:
//!
//! M q̈ + (C + Ω G) q̇ + (K − K_x) q = B_i i_c,   i̇_c = ω_c (u − i_c),   y = S P q
//!
//! with the hubs' K and C exactly as the nonlinear model applies them (the cross-coupled
//! stiffness included, so K is not symmetric), K_x the bearings' negative stiffness at their
//! planes, ω_c = 2π f_bw the current loop's bandwidth, P the rotor's displacement at the bearing
//! planes and S the probes' sensitivities. The signs are the rig's: +Z down, a positive control
//! current pushes toward +X, +Y, +Z, a probe reads positive for a displacement toward its axis's
//! positive side.

use nalgebra::DMatrix;

use crate::model::amb::{self, PairLaw};
use crate::model::flywheel::amb_axis;
use crate::model::params::{BodyParams, HubParams};
use crate::rig::RigConfig;
use crate::rig_params::RigParams;

/// Levitated coordinates: x, y, z, θx, θy of the rotor, the motor and the flywheel.
pub const NQ: usize = 15;
/// Control axes (inputs, probes, coil loops).
pub const NA: usize = amb_axis::COUNT;
/// Continuous states: the coordinates, their rates, the control currents.
pub const NX: usize = 2 * NQ + NA;

/// Start of each body's block in q.
pub const ROTOR: usize = 0;
pub const MOTOR: usize = 5;
pub const FLYWHEEL: usize = 10;
/// Offsets inside a body's block.
pub const X: usize = 0;
pub const Y: usize = 1;
pub const Z: usize = 2;
pub const TX: usize = 3;
pub const TY: usize = 4;

/// The axes' names, in the rig's order.
pub const AXES: [&str; NA] = amb_axis::NAMES;
const BODY_NAMES: [&str; 3] = ["rotor", "motor", "flywheel"];
const COORD_NAMES: [&str; 5] = ["x", "y", "z", "theta_x", "theta_y"];

/// Why the plant could not be linearised.
#[derive(Debug, thiserror::Error)]
pub enum LinearError {
    #[error("speed {0} rev/min: must be finite and >= 0")]
    Speed(f64),
    #[error("the {axis} axis cannot carry its load: {reason}")]
    OperatingPoint { axis: &'static str, reason: String },
}

/// Where the plant is linearised, per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    pub speed_rad_s: f64,
    /// Control current that carries the axis's static load [A] (the weight on the axial axis).
    pub control_current_a: [f64; NA],
    /// ∂F/∂i_c there [N/A].
    pub current_gain_n_per_a: [f64; NA],
    /// ∂F/∂x there [N/m], positive: destabilising.
    pub negative_stiffness_n_per_m: [f64; NA],
    /// The current loop's closed-loop rate ω_c [rad/s].
    pub current_loop_rad_s: [f64; NA],
    /// Probe sensitivity [V/m].
    pub probe_v_per_m: [f64; NA],
    /// Plane of each radial axis along Z [m] (the axial axis: the rotor's z, plane 0).
    pub plane_z_m: [f64; NA],
}

/// The mechanical matrices in the coordinates q ([`NQ`]).
#[derive(Debug, Clone)]
pub struct Mechanics {
    pub mass: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    /// Gyroscopic matrix per unit spin rate: the term is Ω G q̇.
    pub gyroscopic: DMatrix<f64>,
    /// Hubs' stiffness less the bearings' negative stiffness.
    pub stiffness: DMatrix<f64>,
    /// Generalised force per ampere of each axis's control current (NQ × NA).
    pub force_per_amp: DMatrix<f64>,
    /// Rotor displacement along each axis at its plane per coordinate (NA × NQ).
    pub axis_displacement: DMatrix<f64>,
}

/// The linear plant: ẋ = A x + B u, y = C x + D u, with named states, inputs and outputs.
#[derive(Debug, Clone)]
pub struct LinearPlant {
    pub speed_rev_per_min: f64,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub states: Vec<String>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub op: OperatingPoint,
    pub mech: Mechanics,
}

/// The name of coordinate `i` of q, e.g. `flywheel.theta_x`.
pub fn coordinate_name(i: usize) -> String {
    format!("{}.{}", BODY_NAMES[i / 5], COORD_NAMES[i % 5])
}

/// The operating point of the rig's magnetic bearings: radial axes at the bias (they carry
/// nothing), the axial axis at the control current that carries the levitated weight.
pub fn operating_point(
    params: &RigParams,
    cfg: &RigConfig,
    speed_rev_per_min: f64,
) -> Result<OperatingPoint, LinearError> {
    if !(speed_rev_per_min.is_finite() && speed_rev_per_min >= 0.0) {
        return Err(LinearError::Speed(speed_rev_per_min));
    }
    let weight = (params.rotor.mass_kg + params.motor.mass_kg + params.flywheel.mass_kg)
        * params.scenario.gravity_m_s2;
    let planes = params.rotor.mb_planes_m();
    let mut op = OperatingPoint {
        speed_rad_s: speed_rev_per_min * std::f64::consts::TAU / 60.0,
        control_current_a: [0.0; NA],
        current_gain_n_per_a: [0.0; NA],
        negative_stiffness_n_per_m: [0.0; NA],
        current_loop_rad_s: [0.0; NA],
        probe_v_per_m: [0.0; NA],
        plane_z_m: [planes[0], planes[0], planes[1], planes[1], 0.0],
    };
    for k in 0..NA {
        let axial = k == amb_axis::AXIAL;
        let a = if axial { &cfg.amb.axial } else { &cfg.amb.radial };
        // The weight pulls +Z; the axis answers with −W, as the rig's start does (F = k_i i_c
        // exactly at the centred rotor below saturation).
        let ic = if axial { -weight / amb::linearised(a).current_stiffness_n_per_a } else { 0.0 };
        let (ip, im) = amb::axis_currents(a.bias_current_a, ic, a.max_coil_current_a);
        if (ip - (a.bias_current_a + ic)).abs() > 1e-12 || (im - (a.bias_current_a - ic)).abs() > 1e-12 {
            return Err(LinearError::OperatingPoint {
                axis: AXES[k],
                reason: format!(
                    "its coils would need {:.3} and {:.3} A, outside [0, {}] A",
                    a.bias_current_a + ic,
                    a.bias_current_a - ic,
                    a.max_coil_current_a
                ),
            });
        }
        let slopes = PairLaw::new(a).slopes(ip, im, 0.0);
        op.control_current_a[k] = ic;
        op.current_gain_n_per_a[k] = slopes.control_gain_n_per_a();
        op.negative_stiffness_n_per_m[k] = slopes.d_x;
        op.current_loop_rad_s[k] = std::f64::consts::TAU * a.current_loop_bandwidth_hz;
        op.probe_v_per_m[k] = cfg.sensors.probe(k).sensitivity_v_per_m;
        if op.current_gain_n_per_a[k] == 0.0 {
            return Err(LinearError::OperatingPoint {
                axis: AXES[k],
                reason: "its magnets are saturated at the operating point".into(),
            });
        }
    }
    Ok(op)
}

/// Adds `scale · Tᵀ W T` into `m`, with T given as rows of (coordinate, coefficient).
fn add_congruence(m: &mut DMatrix<f64>, t: &[&[(usize, f64)]], w: &[[f64; 2]; 2], scale: f64) {
    for (r, row_r) in t.iter().enumerate() {
        for (c, row_c) in t.iter().enumerate() {
            for &(i, ti) in row_r.iter() {
                for &(j, tj) in row_c.iter() {
                    m[(i, j)] += scale * ti * w[r][c] * tj;
                }
            }
        }
    }
}

/// The hub of `body` (its block at `base`) between it and the rotor, as the nonlinear model
/// applies it: translation d = (x_b − x_r − a θy_r, y_b − y_r + a θx_r) at the body's axial
/// offset a, rotation (θx_b − θx_r, θy_b − θy_r), axial z_b − z_r.
fn add_hub(k: &mut DMatrix<f64>, c: &mut DMatrix<f64>, base: usize, body: &BodyParams) {
    let h: &HubParams = &body.hub;
    let a = body.axial_offset_m;
    let dx: &[(usize, f64)] = &[(base + X, 1.0), (ROTOR + X, -1.0), (ROTOR + TY, -a)];
    let dy: &[(usize, f64)] = &[(base + Y, 1.0), (ROTOR + Y, -1.0), (ROTOR + TX, a)];
    let rx: &[(usize, f64)] = &[(base + TX, 1.0), (ROTOR + TX, -1.0)];
    let ry: &[(usize, f64)] = &[(base + TY, 1.0), (ROTOR + TY, -1.0)];
    let dz: &[(usize, f64)] = &[(base + Z, 1.0), (ROTOR + Z, -1.0)];
    let trans = [dx, dy];
    let rot = [rx, ry];
    add_congruence(k, &trans, &[[h.kt_xx_n_per_m, h.kt_xy_n_per_m], [h.kt_yx_n_per_m, h.kt_yy_n_per_m]], 1.0);
    add_congruence(c, &trans, &[[h.ct_x_n_s_per_m, 0.0], [0.0, h.ct_y_n_s_per_m]], 1.0);
    add_congruence(
        k,
        &rot,
        &[[h.kr_xx_n_m_per_rad, h.kr_xy_n_m_per_rad], [h.kr_yx_n_m_per_rad, h.kr_yy_n_m_per_rad]],
        1.0,
    );
    add_congruence(c, &rot, &[[h.cr_x_n_m_s_per_rad, 0.0], [0.0, h.cr_y_n_m_s_per_rad]], 1.0);
    add_congruence(k, &[dz, dz], &[[h.axial_stiffness_n_per_m, 0.0], [0.0, 0.0]], 1.0);
    add_congruence(c, &[dz, dz], &[[h.axial_damping_n_s_per_m, 0.0], [0.0, 0.0]], 1.0);
}

/// The rotor's displacement along axis `k` at its plane, as (coordinate, coefficient): a body
/// point at offset z moves by (x + z θy, y − z θx).
fn axis_row(k: usize, z: f64) -> Vec<(usize, f64)> {
    match k {
        amb_axis::AXIAL => vec![(ROTOR + Z, 1.0)],
        k if k % 2 == 0 => vec![(ROTOR + X, 1.0), (ROTOR + TY, z)],
        _ => vec![(ROTOR + Y, 1.0), (ROTOR + TX, -z)],
    }
}

impl Mechanics {
    pub fn new(params: &RigParams, op: &OperatingPoint) -> Self {
        let mut mass = DMatrix::zeros(NQ, NQ);
        let mut gyroscopic = DMatrix::zeros(NQ, NQ);
        let r = &params.rotor;
        let bodies = [
            (ROTOR, r.mass_kg, r.transverse_moi_kg_m2, r.polar_moi_kg_m2),
            (MOTOR, params.motor.mass_kg, params.motor.transverse_moi_kg_m2, params.motor.polar_moi_kg_m2),
            (
                FLYWHEEL,
                params.flywheel.mass_kg,
                params.flywheel.transverse_moi_kg_m2,
                params.flywheel.polar_moi_kg_m2,
            ),
        ];
        for (base, m, it, ip) in bodies {
            for i in [X, Y, Z] {
                mass[(base + i, base + i)] = m;
            }
            mass[(base + TX, base + TX)] = it;
            mass[(base + TY, base + TY)] = it;
            // I_t θ̈x = … − I_p Ω θ̇y, I_t θ̈y = … + I_p Ω θ̇x.
            gyroscopic[(base + TX, base + TY)] = ip;
            gyroscopic[(base + TY, base + TX)] = -ip;
        }
        let mut stiffness = DMatrix::zeros(NQ, NQ);
        let mut damping = DMatrix::zeros(NQ, NQ);
        add_hub(&mut stiffness, &mut damping, MOTOR, &params.motor);
        add_hub(&mut stiffness, &mut damping, FLYWHEEL, &params.flywheel);
        let mut force_per_amp = DMatrix::zeros(NQ, NA);
        let mut axis_displacement = DMatrix::zeros(NA, NQ);
        for k in 0..NA {
            let row = axis_row(k, op.plane_z_m[k]);
            for &(i, ti) in &row {
                axis_displacement[(k, i)] = ti;
                force_per_amp[(i, k)] = ti * op.current_gain_n_per_a[k];
                for &(j, tj) in &row {
                    stiffness[(i, j)] -= ti * op.negative_stiffness_n_per_m[k] * tj;
                }
            }
        }
        Self { mass, damping, gyroscopic, stiffness, force_per_amp, axis_displacement }
    }
}

impl LinearPlant {
    /// The rig's levitated plant at `speed_rev_per_min`.
    pub fn new(params: &RigParams, cfg: &RigConfig, speed_rev_per_min: f64) -> Result<Self, LinearError> {
        let op = operating_point(params, cfg, speed_rev_per_min)?;
        let mech = Mechanics::new(params, &op);
        // The mass matrix is diagonal.
        let minv = DMatrix::from_diagonal(&mech.mass.diagonal().map(|m| 1.0 / m));
        let mut a = DMatrix::zeros(NX, NX);
        let mut b = DMatrix::zeros(NX, NA);
        let mut c = DMatrix::zeros(NA, NX);
        a.view_mut((0, NQ), (NQ, NQ)).fill_with_identity();
        a.view_mut((NQ, 0), (NQ, NQ)).copy_from(&(-&minv * &mech.stiffness));
        let cg = &mech.damping + &mech.gyroscopic * op.speed_rad_s;
        a.view_mut((NQ, NQ), (NQ, NQ)).copy_from(&(-&minv * cg));
        a.view_mut((NQ, 2 * NQ), (NQ, NA)).copy_from(&(&minv * &mech.force_per_amp));
        for k in 0..NA {
            a[(2 * NQ + k, 2 * NQ + k)] = -op.current_loop_rad_s[k];
            b[(2 * NQ + k, k)] = op.current_loop_rad_s[k];
            for i in 0..NQ {
                c[(k, i)] = op.probe_v_per_m[k] * mech.axis_displacement[(k, i)];
            }
        }
        let mut states: Vec<String> = (0..NQ).map(coordinate_name).collect();
        states.extend((0..NQ).map(|i| format!("d/dt {}", coordinate_name(i))));
        states.extend(AXES.iter().map(|n| format!("{n}.control_current")));
        Ok(Self {
            speed_rev_per_min,
            a,
            b,
            c,
            d: DMatrix::zeros(NA, NA),
            states,
            inputs: AXES.iter().map(|n| format!("{n}.control_current_command")).collect(),
            outputs: AXES.iter().map(|n| format!("probe.{n}")).collect(),
            op,
            mech,
        })
    }
}
