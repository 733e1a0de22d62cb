//! Quasi-static Hertzian model of an angular-contact ball bearing and of a back-to-back (DB)
//! duplex pair, for the catcher-bearing stiffness of the rotor-drop model (paper Sec. 2.2,
//! Eqs. 4-6, Table 2).
//!
//! What it does: Hertz point-contact stiffness of each raceway (Hamrock–Brewe approximations);
//! per-ball force equilibrium with centrifugal force and load/speed-dependent inner and outer
//! contact angles (Jones/Harris, ball centre as the unknown, Eq. 5); inner-race equilibrium
//! in five degrees of freedom by Newton–Raphson with the analytic Jacobian (Eq. 4); the
//! stiffness matrix as that Jacobian (Eq. 6, the per-ball solve differentiated implicitly);
//! the preloaded DB pair; and a speed table of the pair's radial/axial stiffness with a cheap,
//! allocation-free lookup.
//!
//! What it leaves to others: rotor/inner-race contact and friction (Eqs. 1-3), the squeeze
//! film damper, drag torque and the thermal network (which may read the ball loads and
//! contact angles from [`BearingSolution`]), thermal growth of the parts, and ring
//! flexibility. Races are rigid; only the Hertzian contacts deform.
//!
//! Hypotheses (why they hold for this catcher bearing):
//! * No ball gyroscopic moment and no contact friction/traction in the force balance. The
//!   balls are small ceramic ones (3.969 mm, about 0.1 g): at 40,000 rev/min the gyroscopic
//!   moment is about 1e-3 N m, i.e. a friction force of about 0.5 N at the contacts against
//!   ball loads of 20-50 N, a couple of per cent of the normal loads, which is below the
//!   uncertainty of the unknown groove curvatures. Dropping it also keeps the per-ball problem
//!   to two unknowns (ball-centre position), as the brief asks.
//! * Outer-raceway control for the orbit speed (Jones): centrifugal force makes the outer
//!   contact the more heavily loaded one at speed, so it has the larger friction ellipse and
//!   the ball rolls on it without spin; with no gyroscopic moment the cage speed is then
//!   `w_c / w_i = (1 - g cos a_i) / (1 + cos(a_i - a_o))` with `g = D / d_m` (Harris). At
//!   zero speed the choice is immaterial.
//! * Centrifugal force `F_c = 0.5 m d_m w_c^2` on the nominal pitch diameter (paper); its
//!   dependence on the contact angles through `w_c` is kept, and differentiated.
//! * Contact stiffnesses `K_i`, `K_o` are evaluated at the free contact angle: the angle only
//!   enters the rolling-direction curvature of the race, and moving it by 5 deg changes `K`
//!   by well under 1 %.
//! * Outer race fixed (paper); inner race rigid with five displacements
//!   `(x, y, z, theta_x, theta_y)` about the point on the axis in the plane of its groove
//!   curvature centres.
//! * Each groove is a full torus: no shoulder height, no truncation of the contact ellipse.
//!   Heavy radial or moment loads on a single row can therefore give contact angles below
//!   zero; the preloaded pair at the catcher loads stays far from that (16-20 deg).
//!
//! Numerics: every ball is solved by damped Newton (with, as a fallback near the free
//! geometry at speed, continuation in F_c from the exact rest solution); the race by damped
//! Newton with the analytic Jacobian. A loop that does not converge returns
//! [`BearingError::NotConverged`]; nothing here returns a stiffness from an unconverged state.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};
use thiserror::Error;

type Vec5 = SVector<f64, 5>;
type Mat5 = SMatrix<f64, 5, 5>;

/// Converts rev/min to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * 2.0 * PI / 60.0
}

/// Converts rad/s to rev/min.
pub fn rad_s_to_rpm(rad_s: f64) -> f64 {
    rad_s * 60.0 / (2.0 * PI)
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Everything that can go wrong; no function of this module panics on bad input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BearingError {
    /// A parameter is out of its physical range; `field` is the serde name of the field.
    #[error("invalid bearing parameter `{field}` = {value}: {reason}")]
    InvalidParameter { field: &'static str, value: f64, reason: &'static str },
    /// A call argument (load, speed grid, ...) is unusable.
    #[error("invalid input `{what}`: {reason}")]
    InvalidInput { what: &'static str, reason: &'static str },
    /// Newton–Raphson (inner race or a ball) did not converge. `preload_n` is the pair preload,
    /// or the applied axial force for a single-bearing solve; `residual` is the largest
    /// remaining force imbalance in N (moments divided by the inner groove radius).
    #[error(
        "Newton-Raphson did not converge (preload {preload_n} N, speed {speed_rad_s} rad/s): \
         {iterations} iterations, residual {residual:e} N"
    )]
    NotConverged { preload_n: f64, speed_rad_s: f64, iterations: usize, residual: f64 },
}

/// Internal failure of a Newton loop, given its context by the public caller.
#[derive(Debug, Clone, Copy)]
struct SolveFail {
    iterations: usize,
    residual: f64,
}

impl SolveFail {
    fn into_error(self, preload_n: f64, speed_rad_s: f64) -> BearingError {
        BearingError::NotConverged {
            preload_n,
            speed_rad_s,
            iterations: self.iterations,
            residual: self.residual,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Geometry and materials of one row (one bearing) of the catcher-bearing DB pair. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BallBearingParams {
    /// Number of balls in one bearing (-). Paper Table 2: 16.
    pub balls_per_row: usize,
    /// Ball diameter D (m). Not in the paper. 3.969 mm (5/32 in), a standard ball grade size:
    /// 16 balls on a 26 mm pitch circle sit 5.10 mm apart, which leaves a 1.1 mm cage bar
    /// between 3.969 mm balls, as in high-speed 7003-size spindle bearings (a 3/16 in ball
    /// would leave 0.3 mm, too thin for a cage). The 9 mm ring section keeps > 2.5 mm of steel
    /// under each raceway.
    pub ball_diameter_m: f64,
    /// Pitch diameter d_m (m). Not in the paper. (bore + OD) / 2 = (17 + 35) / 2 = 26 mm, the
    /// usual place of the ball set in a 7003-size (17 x 35 x 10) bearing.
    pub pitch_diameter_m: f64,
    /// Inner groove curvature ratio f_i = groove radius / D (-). Not in the paper. 0.52, the
    /// common value for precision angular-contact inner rings (Harris: 0.515-0.53): a close
    /// conformity that the lightly loaded, higher-stressed inner contact needs.
    pub inner_groove_curvature_ratio: f64,
    /// Outer groove curvature ratio f_o = groove radius / D (-). Not in the paper. 0.53:
    /// high-speed angular-contact bearings open the outer groove slightly (0.52-0.56) to cut
    /// spin friction where the centrifugally loaded ball rolls; total curvature
    /// B = f_i + f_o - 1 = 0.05.
    pub outer_groove_curvature_ratio: f64,
    /// Free (unloaded) contact angle alpha_0 (deg). Paper Table 2: 15 deg. With B D it fixes
    /// the diametral clearance P_d = 2 B D (1 - cos alpha_0) = 13.5 um.
    pub contact_angle_deg: f64,
    /// Ball density (kg/m^3). Paper Table 2: 3.2 g/cm^3, ceramic (Si3N4).
    pub ball_density_kg_per_m3: f64,
    /// Young's modulus of the balls (Pa). Paper Table 2: 315 GPa.
    pub ball_youngs_modulus_pa: f64,
    /// Poisson's ratio of the balls (-). Paper Table 2: 0.26.
    pub ball_poisson_ratio: f64,
    /// Young's modulus of the races (Pa). Paper Table 2: 208 GPa (bearing steel).
    pub race_youngs_modulus_pa: f64,
    /// Poisson's ratio of the races (-). Paper Table 2: 0.3.
    pub race_poisson_ratio: f64,
    /// Bore diameter (m). Paper Table 2: 1.7 cm. Used to check that the ball set fits.
    pub bore_diameter_m: f64,
    /// Outside diameter (m). Paper Table 2: 3.5 cm. Used to check that the ball set fits.
    pub outside_diameter_m: f64,
    /// Width of one bearing (m). Paper Table 2: 1.0 cm. Sets the axial distance between the
    /// two rows of the pair (faces clamped together) for the pair's moment terms.
    pub width_m: f64,
}

impl BallBearingParams {
    /// Paper Table 2 values plus the geometry the paper omits (see each field).
    pub fn table2() -> Self {
        Self {
            balls_per_row: 16,
            ball_diameter_m: 3.96875e-3,
            pitch_diameter_m: 26.0e-3,
            inner_groove_curvature_ratio: 0.52,
            outer_groove_curvature_ratio: 0.53,
            contact_angle_deg: 15.0,
            ball_density_kg_per_m3: 3200.0,
            ball_youngs_modulus_pa: 315.0e9,
            ball_poisson_ratio: 0.26,
            race_youngs_modulus_pa: 208.0e9,
            race_poisson_ratio: 0.3,
            bore_diameter_m: 17.0e-3,
            outside_diameter_m: 35.0e-3,
            width_m: 10.0e-3,
        }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), BearingError> {
        fn bad(field: &'static str, value: f64, reason: &'static str) -> BearingError {
            BearingError::InvalidParameter { field, value, reason }
        }
        fn positive(field: &'static str, v: f64) -> Result<(), BearingError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be finite and > 0"))
            }
        }
        let z = self.balls_per_row;
        if !(3..=1000).contains(&z) {
            return Err(bad("balls_per_row", z as f64, "must be 3..=1000"));
        }
        positive("ball_diameter_m", self.ball_diameter_m)?;
        positive("pitch_diameter_m", self.pitch_diameter_m)?;
        positive("bore_diameter_m", self.bore_diameter_m)?;
        positive("outside_diameter_m", self.outside_diameter_m)?;
        positive("width_m", self.width_m)?;
        let d = self.ball_diameter_m;
        let dm = self.pitch_diameter_m;
        if dm - d <= self.bore_diameter_m {
            return Err(bad("pitch_diameter_m", dm, "ball set must clear the bore (pitch - ball > bore)"));
        }
        if dm + d >= self.outside_diameter_m {
            return Err(bad(
                "pitch_diameter_m",
                dm,
                "ball set must fit in the outside diameter (pitch + ball < OD)",
            ));
        }
        // Adjacent ball centres are a chord d_m sin(pi/Z) apart; balls must not overlap.
        if dm * (PI / z as f64).sin() <= d {
            return Err(bad("balls_per_row", z as f64, "balls overlap on the pitch circle"));
        }
        for (field, f) in [
            ("inner_groove_curvature_ratio", self.inner_groove_curvature_ratio),
            ("outer_groove_curvature_ratio", self.outer_groove_curvature_ratio),
        ] {
            if !(f.is_finite() && f > 0.5 && f <= 1.0) {
                return Err(bad(field, f, "must be in (0.5, 1.0] (groove wider than the ball)"));
            }
        }
        let a = self.contact_angle_deg;
        if !(a.is_finite() && (0.0..=75.0).contains(&a)) {
            return Err(bad("contact_angle_deg", a, "must be in [0, 75] deg"));
        }
        positive("ball_density_kg_per_m3", self.ball_density_kg_per_m3)?;
        positive("ball_youngs_modulus_pa", self.ball_youngs_modulus_pa)?;
        positive("race_youngs_modulus_pa", self.race_youngs_modulus_pa)?;
        for (field, nu) in
            [("ball_poisson_ratio", self.ball_poisson_ratio), ("race_poisson_ratio", self.race_poisson_ratio)]
        {
            if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
                return Err(bad(field, nu, "must be in (-1, 0.5)"));
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Hertz point contact
// ---------------------------------------------------------------------------------------------

/// Result of the Hertz point-contact calculation for one ball/raceway contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HertzContact {
    /// K in Q = K delta^1.5 (N/m^1.5).
    pub stiffness_n_per_m1_5: f64,
    /// Ellipticity k = a/b (transverse over rolling semi-axis) (-).
    pub ellipticity: f64,
    /// Complete elliptic integral of the first kind (Hamrock–Brewe approximation) (-).
    pub elliptic_integral_first_kind: f64,
    /// Complete elliptic integral of the second kind (Hamrock–Brewe approximation) (-).
    pub elliptic_integral_second_kind: f64,
    /// Curvature sum R: 1/R = 1/R_x + 1/R_y (m).
    pub curvature_sum_radius_m: f64,
    /// Radius ratio alpha_r = R_y / R_x (-).
    pub radius_ratio: f64,
}

/// Hamrock's effective modulus E' = 2 / ((1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b) (Pa).
pub fn effective_modulus_pa(e_a_pa: f64, nu_a: f64, e_b_pa: f64, nu_b: f64) -> f64 {
    2.0 / ((1.0 - nu_a * nu_a) / e_a_pa + (1.0 - nu_b * nu_b) / e_b_pa)
}

/// Hertz point contact of two bodies with effective radii `radius_x_m` (rolling direction)
/// and `radius_y_m` (transverse), `radius_y_m >= radius_x_m` as for a ball in a groove.
/// Uses the Hamrock–Brewe (1983) approximations k = alpha_r^(2/pi),
/// E = 1 + (pi/2 - 1)/alpha_r, F = pi/2 + (pi/2 - 1) ln alpha_r, and
/// delta = F [ 9/(2 E R) (Q/(pi k E'))^2 ]^(1/3), i.e. K = pi k E' sqrt(2 E R / 9) / F^1.5.
pub fn hertz_point_contact(
    radius_x_m: f64,
    radius_y_m: f64,
    effective_modulus_pa: f64,
) -> Result<HertzContact, BearingError> {
    if !(radius_x_m.is_finite() && radius_x_m > 0.0) {
        return Err(BearingError::InvalidInput { what: "radius_x_m", reason: "must be finite and > 0" });
    }
    if !(radius_y_m.is_finite() && radius_y_m >= radius_x_m) {
        return Err(BearingError::InvalidInput {
            what: "radius_y_m",
            reason: "must be finite and >= radius_x_m",
        });
    }
    if !(effective_modulus_pa.is_finite() && effective_modulus_pa > 0.0) {
        return Err(BearingError::InvalidInput {
            what: "effective_modulus_pa",
            reason: "must be finite and > 0",
        });
    }
    let alpha_r = radius_y_m / radius_x_m;
    let r = 1.0 / (1.0 / radius_x_m + 1.0 / radius_y_m);
    let q = FRAC_PI_2 - 1.0;
    let k = alpha_r.powf(2.0 / PI);
    let e2 = 1.0 + q / alpha_r;
    let f1 = FRAC_PI_2 + q * alpha_r.ln();
    let stiffness = PI * k * effective_modulus_pa * (2.0 * e2 * r / 9.0).sqrt() / f1.powf(1.5);
    Ok(HertzContact {
        stiffness_n_per_m1_5: stiffness,
        ellipticity: k,
        elliptic_integral_first_kind: f1,
        elliptic_integral_second_kind: e2,
        curvature_sum_radius_m: r,
        radius_ratio: alpha_r,
    })
}

/// Which raceway of the bearing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Raceway {
    Inner,
    Outer,
}

/// Effective radii (R_x rolling direction, R_y transverse) of the ball/raceway contact at
/// contact angle `contact_angle_rad` (Harris' curvature sums: ball 2/D in both planes; race
/// +-2 cos(a)/(d_m -+ D cos a) circumferentially (Meusnier: the normal is tilted by a from the
/// radius), -1/(f D) across the groove).
pub fn raceway_radii_m(params: &BallBearingParams, raceway: Raceway, contact_angle_rad: f64) -> (f64, f64) {
    let d = params.ball_diameter_m;
    let dm = params.pitch_diameter_m;
    let c = contact_angle_rad.cos();
    let (race_x, f) = match raceway {
        Raceway::Inner => (2.0 * c / (dm - d * c), params.inner_groove_curvature_ratio),
        Raceway::Outer => (-2.0 * c / (dm + d * c), params.outer_groove_curvature_ratio),
    };
    let inv_rx = 2.0 / d + race_x;
    let inv_ry = 2.0 / d - 1.0 / (f * d);
    (1.0 / inv_rx, 1.0 / inv_ry)
}

/// Hertz contact of a ball on the given raceway at the free contact angle (see module doc).
pub fn raceway_contact(params: &BallBearingParams, raceway: Raceway) -> Result<HertzContact, BearingError> {
    params.validate()?;
    let (rx, ry) = raceway_radii_m(params, raceway, params.contact_angle_deg.to_radians());
    let e = effective_modulus_pa(
        params.ball_youngs_modulus_pa,
        params.ball_poisson_ratio,
        params.race_youngs_modulus_pa,
        params.race_poisson_ratio,
    );
    hertz_point_contact(rx, ry, e)
}

// ---------------------------------------------------------------------------------------------
// Public result types
// ---------------------------------------------------------------------------------------------

/// Inner-race displacement relative to the fixed outer race, about the point on the axis in
/// the plane of the inner groove curvature centres. Positive `z_m` loads the bearing.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InnerRaceDisplacement {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub theta_x_rad: f64,
    pub theta_y_rad: f64,
}

impl InnerRaceDisplacement {
    fn to_vec(self) -> Vec5 {
        Vec5::new(self.x_m, self.y_m, self.z_m, self.theta_x_rad, self.theta_y_rad)
    }
    fn from_vec(v: &Vec5) -> Self {
        Self { x_m: v[0], y_m: v[1], z_m: v[2], theta_x_rad: v[3], theta_y_rad: v[4] }
    }
}

/// Load on the inner race (external, or exerted by the balls), same axes as the displacement.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InnerRaceLoad {
    pub fx_n: f64,
    pub fy_n: f64,
    pub fz_n: f64,
    pub mx_n_m: f64,
    pub my_n_m: f64,
}

impl InnerRaceLoad {
    fn to_vec(self) -> Vec5 {
        Vec5::new(self.fx_n, self.fy_n, self.fz_n, self.mx_n_m, self.my_n_m)
    }
    fn from_vec(v: &Vec5) -> Self {
        Self { fx_n: v[0], fy_n: v[1], fz_n: v[2], mx_n_m: v[3], my_n_m: v[4] }
    }
}

/// State of one ball.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BallState {
    /// Azimuth of the ball from the x axis (rad).
    pub azimuth_rad: f64,
    /// Inner contact load Q_i (N).
    pub inner_load_n: f64,
    /// Outer contact load Q_e (N).
    pub outer_load_n: f64,
    /// Inner contact angle alpha_i (deg).
    pub inner_contact_angle_deg: f64,
    /// Outer contact angle alpha_e (deg).
    pub outer_contact_angle_deg: f64,
    /// Hertz approach at the inner contact (m), <= 0 when open.
    pub inner_deflection_m: f64,
    /// Hertz approach at the outer contact (m), <= 0 when open.
    pub outer_deflection_m: f64,
    /// Centrifugal force F_c (N).
    pub centrifugal_force_n: f64,
    /// Orbit (cage) speed of the ball (rad/s), outer-raceway control.
    pub orbit_speed_rad_s: f64,
    /// Ball centre from the outer groove curvature centre, axial and radial (m).
    pub centre_axial_m: f64,
    pub centre_radial_m: f64,
}

/// One ball solved for given groove-centre displacements, with the implicit derivative.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BallSolution {
    pub state: BallState,
    /// Force of this ball on the inner race, (axial, radial outward) (N).
    pub race_force_n: [f64; 2],
    /// d(race force)/d(axial, radial groove-centre displacement), row = force component (N/m).
    pub race_force_jacobian_n_per_m: [[f64; 2]; 2],
    /// Newton iterations used.
    pub iterations: usize,
}

/// A single bearing at an equilibrium (or imposed displacement).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BearingSolution {
    /// Inner-race speed (rad/s).
    pub speed_rad_s: f64,
    pub displacement: InnerRaceDisplacement,
    /// Total force of the balls on the inner race; at equilibrium it balances the external load.
    pub ball_force_on_inner_race: InnerRaceLoad,
    pub balls: Vec<BallState>,
    /// K_X of Eq. (6) = -d(ball force on inner race)/d(displacement), order
    /// (x, y, z, theta_x, theta_y): N/m, N/rad, N m/m, N m/rad blocks.
    pub stiffness_matrix_si: [[f64; 5]; 5],
    /// Inner-race Newton iterations (0 for an imposed displacement).
    pub iterations: usize,
}

// ---------------------------------------------------------------------------------------------
// Single bearing
// ---------------------------------------------------------------------------------------------

const BALL_MAX_ITER: usize = 80;
const RACE_MAX_ITER: usize = 100;

/// One angular-contact bearing prepared from validated parameters.
#[derive(Debug, Clone)]
pub struct BallBearing {
    params: BallBearingParams,
    /// Inner and outer Hertz constants (N/m^1.5).
    k_inner: f64,
    k_outer: f64,
    /// (f_i - 0.5) D and (f_o - 0.5) D: groove-centre to ball-centre distance at touch (m).
    r_inner: f64,
    r_outer: f64,
    /// Unloaded groove-centre separation A = (f_i + f_o - 1) D (m).
    a_free: f64,
    alpha0: f64,
    /// Radius of the locus of inner groove curvature centres (m), lever arm of the moments.
    r_groove_inner: f64,
    /// 0.5 m d_m: F_c = this * w_c^2 (kg m).
    centrifugal_coeff: f64,
    /// D / d_m.
    gamma: f64,
    cos_psi: Vec<f64>,
    sin_psi: Vec<f64>,
}

/// Everything the ball Newton needs at one iterate.
struct BallEval {
    g: Vector2<f64>,
    g_y: Matrix2<f64>,
    g_u: Matrix2<f64>,
    j_inner: Matrix2<f64>,
    q_inner: f64,
    q_outer: f64,
    delta_inner: f64,
    delta_outer: f64,
    alpha_inner: f64,
    alpha_outer: f64,
    fc: f64,
    orbit: f64,
    v: Vector2<f64>,
}

/// Hertz force f(w) = K (|w| - r0)^1.5 w/|w| and its Jacobian (zero when open).
fn contact_force(w: &Vector2<f64>, r0: f64, k: f64) -> (f64, f64, Matrix2<f64>) {
    let n = w.norm();
    let delta = n - r0;
    if delta <= 0.0 || n == 0.0 {
        return (0.0, delta, Matrix2::zeros());
    }
    let s = delta.sqrt();
    let q = k * delta * s;
    let dq = 1.5 * k * s;
    let u = w / n;
    let uu = u * u.transpose();
    let j = uu * dq + (Matrix2::identity() - uu) * (q / n);
    (q, delta, j)
}

impl BallBearing {
    pub fn new(params: &BallBearingParams) -> Result<Self, BearingError> {
        params.validate()?;
        let d = params.ball_diameter_m;
        let ki = raceway_contact(params, Raceway::Inner)?.stiffness_n_per_m1_5;
        let ko = raceway_contact(params, Raceway::Outer)?.stiffness_n_per_m1_5;
        let alpha0 = params.contact_angle_deg.to_radians();
        let fi = params.inner_groove_curvature_ratio;
        let fo = params.outer_groove_curvature_ratio;
        let mass = params.ball_density_kg_per_m3 * PI * d.powi(3) / 6.0;
        let z = params.balls_per_row;
        let psi: Vec<f64> = (0..z).map(|j| 2.0 * PI * j as f64 / z as f64).collect();
        Ok(Self {
            params: *params,
            k_inner: ki,
            k_outer: ko,
            r_inner: (fi - 0.5) * d,
            r_outer: (fo - 0.5) * d,
            a_free: (fi + fo - 1.0) * d,
            alpha0,
            r_groove_inner: 0.5 * params.pitch_diameter_m + (fi - 0.5) * d * alpha0.cos(),
            centrifugal_coeff: 0.5 * mass * params.pitch_diameter_m,
            gamma: d / params.pitch_diameter_m,
            cos_psi: psi.iter().map(|p| p.cos()).collect(),
            sin_psi: psi.iter().map(|p| p.sin()).collect(),
        })
    }

    pub fn params(&self) -> &BallBearingParams {
        &self.params
    }

    /// Inner and outer Hertz constants K_i, K_o (N/m^1.5).
    pub fn contact_stiffness_n_per_m1_5(&self) -> (f64, f64) {
        (self.k_inner, self.k_outer)
    }

    /// Lever arm of ball axial forces about the inner-race reference point (m).
    pub fn inner_groove_centre_radius_m(&self) -> f64 {
        self.r_groove_inner
    }

    /// Orbit-speed ratio w_c/w_i (outer-raceway control) and its partials in a_i, a_o.
    fn orbit_ratio(&self, ai: f64, ao: f64) -> (f64, f64, f64) {
        let num = 1.0 - self.gamma * ai.cos();
        let den = 1.0 + (ai - ao).cos();
        let s = (ai - ao).sin();
        let h = num / den;
        let h_ai = (self.gamma * ai.sin() * den + num * s) / (den * den);
        let h_ao = -num * s / (den * den);
        (h, h_ai, h_ao)
    }

    /// Groove-centre separation vector (axial, radial) for local displacements.
    fn groove_separation(&self, ua: f64, ur: f64) -> Vector2<f64> {
        Vector2::new(self.a_free * self.alpha0.sin() + ua, self.a_free * self.alpha0.cos() + ur)
    }

    /// Residual of Eq. (5) and its derivatives at ball centre `y` (from the outer groove
    /// centre); `None` if a contact is open (the two-contact branch needs both closed).
    /// `lambda` scales F_c (1 for the real problem; below 1 only on the continuation path).
    fn ball_eval(&self, y: &Vector2<f64>, sep: &Vector2<f64>, w: f64, lambda: f64) -> Option<BallEval> {
        let v = sep - y;
        let (qi, di, ji) = contact_force(&v, self.r_inner, self.k_inner);
        let (qo, d_o, jo) = contact_force(y, self.r_outer, self.k_outer);
        if di <= 0.0 || d_o <= 0.0 {
            return None;
        }
        let ai = v[0].atan2(v[1]);
        let ao = y[0].atan2(y[1]);
        let (h, h_ai, h_ao) = self.orbit_ratio(ai, ao);
        let w2 = w * w;
        let fc = lambda * self.centrifugal_coeff * w2 * h * h;
        // dF_c/dv and dF_c/dy through the contact angles (atan2 derivatives).
        let vn2 = v.norm_squared();
        let yn2 = y.norm_squared();
        let dfc = lambda * 2.0 * self.centrifugal_coeff * w2 * h;
        let c_v = Vector2::new(v[1], -v[0]) * (dfc * h_ai / vn2);
        let c_y = Vector2::new(y[1], -y[0]) * (dfc * h_ao / yn2);
        let g = v * (qi / v.norm()) - y * (qo / y.norm()) + Vector2::new(0.0, fc);
        let mut g_y = -ji - jo;
        let mut g_u = ji;
        // F_c acts radially: only the radial row picks up its derivatives.
        for c in 0..2 {
            g_y[(1, c)] += c_y[c] - c_v[c];
            g_u[(1, c)] += c_v[c];
        }
        Some(BallEval {
            g,
            g_y,
            g_u,
            j_inner: ji,
            q_inner: qi,
            q_outer: qo,
            delta_inner: di,
            delta_outer: d_o,
            alpha_inner: ai,
            alpha_outer: ao,
            fc,
            orbit: w * h,
            v,
        })
    }

    /// Solves Eq. (5) for one ball whose inner groove centre is displaced by `axial_m`
    /// (along the bearing's loading direction) and `radial_m` (outward) from the free
    /// position, at inner-race speed `speed_rad_s`.
    pub fn solve_ball(
        &self,
        axial_m: f64,
        radial_m: f64,
        speed_rad_s: f64,
    ) -> Result<BallSolution, BearingError> {
        if !(axial_m.is_finite() && radial_m.is_finite() && speed_rad_s.is_finite()) {
            return Err(BearingError::InvalidInput {
                what: "solve_ball",
                reason: "displacements and speed must be finite",
            });
        }
        self.ball(axial_m, radial_m, speed_rad_s, None)
            .map(|(s, _)| s)
            .map_err(|f| f.into_error(0.0, speed_rad_s))
    }

    /// Per-ball solve. Returns the solution and the ball-centre position for warm starts.
    fn ball(
        &self,
        ua: f64,
        ur: f64,
        w: f64,
        warm: Option<Vector2<f64>>,
    ) -> Result<(BallSolution, Vector2<f64>), SolveFail> {
        let sep = self.groove_separation(ua, ur);
        let sep_n = sep.norm();
        let ri = self.r_inner;
        let ro = self.r_outer;
        let (h0, _, _) = self.orbit_ratio(self.alpha0, self.alpha0);
        let fc_nominal = self.centrifugal_coeff * w * w * h0 * h0;

        // Ball thrown onto the bottom of the outer groove (a_o = 0) by F_c alone. F_c is taken
        // with the same angle-dependent orbit speed as in the two-contact branch, so that the
        // two branches meet continuously where the inner contact opens (a short fixed point:
        // F_c depends on a_i only through the cage speed).
        let mut fc_star = fc_nominal;
        let mut y_star = Vector2::new(0.0, ro);
        for _ in 0..50 {
            y_star = Vector2::new(0.0, ro + (fc_star / self.k_outer).powf(2.0 / 3.0));
            let v = sep - y_star;
            let (h, _, _) = self.orbit_ratio(v[0].atan2(v[1]), 0.0);
            let next = self.centrifugal_coeff * w * w * h * h;
            let done = (next - fc_star).abs() <= 1e-15 * next;
            fc_star = next;
            if done {
                break;
            }
        }
        // Branches with no inner contact: the race force and its derivative are zero.
        let open = |y: Vector2<f64>, fc: f64, qo: f64, d_o: f64| {
            let v = sep - y;
            let (h, _, _) = self.orbit_ratio(v[0].atan2(v[1]), y[0].atan2(y[1]));
            let sol = BallSolution {
                state: BallState {
                    azimuth_rad: 0.0,
                    inner_load_n: 0.0,
                    outer_load_n: qo,
                    inner_contact_angle_deg: v[0].atan2(v[1]).to_degrees(),
                    outer_contact_angle_deg: y[0].atan2(y[1]).to_degrees(),
                    inner_deflection_m: v.norm() - ri,
                    outer_deflection_m: d_o,
                    centrifugal_force_n: fc,
                    orbit_speed_rad_s: w * h,
                    centre_axial_m: y[0],
                    centre_radial_m: y[1],
                },
                race_force_n: [0.0, 0.0],
                race_force_jacobian_n_per_m: [[0.0; 2]; 2],
                iterations: 0,
            };
            (sol, y)
        };
        if w == 0.0 {
            // At rest a ball with room to float carries nothing (its position is arbitrary;
            // report it on the groove-centre line touching the outer race).
            if sep_n <= ri + ro {
                return Ok(open(sep * (ro / sep_n.max(f64::MIN_POSITIVE)), 0.0, 0.0, 0.0));
            }
        } else if (sep - y_star).norm() <= ri {
            // The inner race does not reach the thrown-out ball: it skids on the outer race
            // (the reported cage speed then only follows the rolling formula nominally).
            let d_o = y_star[1] - ro;
            return Ok(open(y_star, fc_star, fc_star, d_o));
        }

        // Two-contact branch: pick the best valid starting point.
        let mut candidates: [Option<Vector2<f64>>; 3] = [warm, None, None];
        let overlap = sep_n - ri - ro;
        if overlap > 0.0 {
            // Split the overlap as Q_i = Q_o would (no F_c), on the groove-centre line.
            let ratio = (self.k_outer / self.k_inner).powf(2.0 / 3.0);
            let d_o = overlap / (1.0 + ratio);
            candidates[1] = Some(sep * ((ro + d_o) / sep_n));
        }
        if w != 0.0 {
            candidates[2] = Some(y_star);
        }
        let mut best: Option<(Vector2<f64>, BallEval)> = None;
        for y in candidates.into_iter().flatten() {
            if let Some(ev) = self.ball_eval(&y, &sep, w, 1.0) {
                let better = match &best {
                    None => true,
                    Some((_, b)) => ev.g.norm() < b.g.norm(),
                };
                if better {
                    best = Some((y, ev));
                }
            }
        }
        let direct = match best {
            Some((y, ev)) => self.ball_newton(y, ev, &sep, w, 1.0),
            None => Err(SolveFail { iterations: 0, residual: f64::NAN }),
        };
        let (y, ev, iterations) = match direct {
            Ok(r) => r,
            // Near the free geometry at speed F_c dwarfs the stiffness of barely closed
            // contacts and Newton can wander; fall back to continuation in F_c from the
            // rest solution (collinear, exact), which needs a closed rest overlap.
            Err(fail) if overlap > 0.0 && w != 0.0 => {
                let ratio = (self.k_outer / self.k_inner).powf(2.0 / 3.0);
                let mut y = sep * ((ro + overlap / (1.0 + ratio)) / sep_n);
                let mut lambda: f64 = 0.0;
                let mut dl = 0.25;
                let mut total = 0;
                let mut result = None;
                while dl > 1e-6 && total < 20 * BALL_MAX_ITER {
                    let next = (lambda + dl).min(1.0);
                    let attempt = self
                        .ball_eval(&y, &sep, w, next)
                        .ok_or(fail)
                        .and_then(|ev| self.ball_newton(y, ev, &sep, w, next));
                    match attempt {
                        Ok((y_new, ev_new, it)) => {
                            total += it;
                            y = y_new;
                            lambda = next;
                            if lambda >= 1.0 {
                                result = Some((y_new, ev_new, total));
                                break;
                            }
                            dl *= 2.0;
                        }
                        Err(f) => {
                            total += f.iterations;
                            dl *= 0.5;
                        }
                    }
                }
                result.ok_or(SolveFail { iterations: total, residual: fail.residual })?
            }
            Err(fail) => return Err(fail),
        };

        // Implicit differentiation: dy/du = -g_y^-1 g_u, dq/du = -J_i (I - dy/du).
        let Some(inv) = ev.g_y.try_inverse() else {
            return Err(SolveFail { iterations, residual: ev.g.norm() });
        };
        let dy_du = -(inv * ev.g_u);
        let dq_du = -(ev.j_inner * (Matrix2::identity() - dy_du));
        let q = -(ev.v * (ev.q_inner / ev.v.norm()));
        let sol = BallSolution {
            state: BallState {
                azimuth_rad: 0.0,
                inner_load_n: ev.q_inner,
                outer_load_n: ev.q_outer,
                inner_contact_angle_deg: ev.alpha_inner.to_degrees(),
                outer_contact_angle_deg: ev.alpha_outer.to_degrees(),
                inner_deflection_m: ev.delta_inner,
                outer_deflection_m: ev.delta_outer,
                centrifugal_force_n: ev.fc,
                orbit_speed_rad_s: ev.orbit,
                centre_axial_m: y[0],
                centre_radial_m: y[1],
            },
            race_force_n: [q[0], q[1]],
            race_force_jacobian_n_per_m: [[dq_du[(0, 0)], dq_du[(0, 1)]], [dq_du[(1, 0)], dq_du[(1, 1)]]],
            iterations,
        };
        Ok((sol, y))
    }

    /// Damped Newton on Eq. (5) for one ball from `y` (whose evaluation is `ev`).
    fn ball_newton(
        &self,
        mut y: Vector2<f64>,
        mut ev: BallEval,
        sep: &Vector2<f64>,
        w: f64,
        lambda: f64,
    ) -> Result<(Vector2<f64>, BallEval, usize), SolveFail> {
        let mut iterations = 0;
        while iterations < BALL_MAX_ITER {
            let scale = ev.q_inner.max(ev.q_outer).max(ev.fc).max(1e-12);
            let norm = ev.g.norm();
            if norm <= 1e-13 * scale {
                return Ok((y, ev, iterations));
            }
            let fail = SolveFail { iterations, residual: norm };
            let Some(inv) = ev.g_y.try_inverse() else {
                return Err(fail);
            };
            let step = -(inv * ev.g);
            iterations += 1;
            // Backtrack to keep both contacts closed and the imbalance falling.
            let mut t = 1.0;
            let mut accepted = None;
            for _ in 0..60 {
                let y_new = y + step * t;
                // (No let-chain: the module must also build under edition 2021.)
                let trial = self.ball_eval(&y_new, sep, w, lambda);
                if let Some(ev_new) = trial.filter(|e| e.g.norm() < (1.0 - 1e-4 * t) * norm) {
                    accepted = Some((y_new, ev_new));
                    break;
                }
                t *= 0.5;
            }
            let Some((y_new, ev_new)) = accepted else {
                // No decrease possible: fine if we are at round-off level already.
                return if norm <= 1e-9 * scale { Ok((y, ev, iterations)) } else { Err(fail) };
            };
            let tiny = (step * t).norm() <= 1e-15 * y.norm();
            y = y_new;
            ev = ev_new;
            if tiny {
                return Ok((y, ev, iterations));
            }
        }
        Err(SolveFail { iterations, residual: ev.g.norm() })
    }

    /// Local ball displacements u_j = T_j X: (axial, radial).
    fn ball_transform(&self, j: usize) -> SMatrix<f64, 2, 5> {
        let (c, s) = (self.cos_psi[j], self.sin_psi[j]);
        let r = self.r_groove_inner;
        SMatrix::<f64, 2, 5>::new(0.0, 0.0, 1.0, r * s, -r * c, c, s, 0.0, 0.0, 0.0)
    }

    /// Ball force on the inner race (sum T' q) and its Jacobian (sum T' dq/du T) at X.
    fn race_force(
        &self,
        x: &Vec5,
        w: f64,
        warm: &mut [Option<Vector2<f64>>],
        mut balls: Option<&mut Vec<BallState>>,
    ) -> Result<(Vec5, Mat5, f64), SolveFail> {
        let mut f = Vec5::zeros();
        let mut jac = Mat5::zeros();
        let mut load_sum = 0.0;
        if let Some(b) = balls.as_deref_mut() {
            b.clear();
        }
        // `warm` holds one slot per ball (all callers size it so).
        for (j, slot) in warm.iter_mut().enumerate() {
            let t = self.ball_transform(j);
            let u = t * x;
            let (sol, y) = self.ball(u[0], u[1], w, *slot)?;
            *slot = Some(y);
            let q = Vector2::new(sol.race_force_n[0], sol.race_force_n[1]);
            let d = sol.race_force_jacobian_n_per_m;
            let dq = Matrix2::new(d[0][0], d[0][1], d[1][0], d[1][1]);
            f += t.transpose() * q;
            jac += t.transpose() * dq * t;
            load_sum += sol.state.inner_load_n;
            if let Some(b) = balls.as_deref_mut() {
                let mut st = sol.state;
                st.azimuth_rad = 2.0 * PI * j as f64 / self.cos_psi.len() as f64;
                b.push(st);
            }
        }
        Ok((f, jac, load_sum))
    }

    fn solution_at(
        &self,
        x: &Vec5,
        w: f64,
        warm: &mut [Option<Vector2<f64>>],
        iterations: usize,
    ) -> Result<BearingSolution, SolveFail> {
        let mut balls = Vec::with_capacity(self.cos_psi.len());
        let (f, jac, _) = self.race_force(x, w, warm, Some(&mut balls))?;
        let mut k = [[0.0; 5]; 5];
        for (r, row) in k.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = -jac[(r, c)];
            }
        }
        Ok(BearingSolution {
            speed_rad_s: w,
            displacement: InnerRaceDisplacement::from_vec(x),
            ball_force_on_inner_race: InnerRaceLoad::from_vec(&f),
            balls,
            stiffness_matrix_si: k,
            iterations,
        })
    }

    /// Ball forces, ball states and stiffness at an imposed inner-race displacement.
    pub fn evaluate(
        &self,
        displacement: InnerRaceDisplacement,
        speed_rad_s: f64,
    ) -> Result<BearingSolution, BearingError> {
        let x = displacement.to_vec();
        if !(x.iter().all(|v| v.is_finite()) && speed_rad_s.is_finite()) {
            return Err(BearingError::InvalidInput {
                what: "evaluate",
                reason: "displacement and speed must be finite",
            });
        }
        let mut warm = vec![None; self.cos_psi.len()];
        self.solution_at(&x, speed_rad_s, &mut warm, 0).map_err(|f| f.into_error(0.0, speed_rad_s))
    }

    /// Axial deflection of this bearing under pure axial load at rest with the contact angle
    /// frozen at alpha_0 (Q = F/(Z sin a0), delta_n = (Q/K_n)^(2/3), z = delta_n / sin a0):
    /// only a starting point for Newton.
    fn axial_guess(&self, fz: f64) -> f64 {
        let kn = self.series_stiffness();
        let s = self.alpha0.sin().max(0.05);
        let q = fz.abs() / (self.cos_psi.len() as f64 * s);
        (q / kn).powf(2.0 / 3.0) / s
    }

    /// Ball-to-both-races series constant K_n (N/m^1.5).
    fn series_stiffness(&self) -> f64 {
        (self.k_inner.powf(-2.0 / 3.0) + self.k_outer.powf(-2.0 / 3.0)).powf(-1.5)
    }

    /// Solves Eq. (4) for the inner-race displacement under `load` at `speed_rad_s`.
    /// A single angular-contact bearing needs a positive axial load `fz_n`.
    pub fn solve(
        &self,
        load: InnerRaceLoad,
        speed_rad_s: f64,
        initial: Option<InnerRaceDisplacement>,
    ) -> Result<BearingSolution, BearingError> {
        let fext = load.to_vec();
        if !(fext.iter().all(|v| v.is_finite()) && speed_rad_s.is_finite()) {
            return Err(BearingError::InvalidInput {
                what: "solve",
                reason: "load and speed must be finite",
            });
        }
        if load.fz_n <= 0.0 {
            return Err(BearingError::InvalidInput {
                what: "load.fz_n",
                reason: "a single angular-contact bearing needs a positive axial load",
            });
        }
        let x0 = match initial {
            Some(d) => d.to_vec(),
            None => Vec5::new(0.0, 0.0, self.axial_guess(load.fz_n), 0.0, 0.0),
        };
        let mut warm = vec![None; self.cos_psi.len()];
        self.newton(&fext, x0, speed_rad_s, &mut warm).map_err(|f| f.into_error(load.fz_n, speed_rad_s))
    }

    /// Newton–Raphson on R(X) = F + sum T' Q = 0 with the analytic Jacobian.
    fn newton(
        &self,
        fext: &Vec5,
        x0: Vec5,
        w: f64,
        warm: &mut [Option<Vector2<f64>>],
    ) -> Result<BearingSolution, SolveFail> {
        let r = self.r_groove_inner;
        // Moments are compared as forces at the groove radius.
        let scaled = |v: &Vec5| Vec5::new(v[0], v[1], v[2], v[3] / r, v[4] / r);
        let ext_scale = scaled(fext).norm();
        let mut x = x0;
        let (mut f, mut jac, mut load_sum) = self.race_force(&x, w, warm, None)?;
        let mut iterations = 0;
        loop {
            let res = scaled(&(fext + f));
            let tol = 1e-11 * ext_scale.max(load_sum / self.cos_psi.len() as f64).max(1e-9);
            let res_max = res.amax();
            if res_max <= tol {
                return self.solution_at(&x, w, warm, iterations);
            }
            if iterations >= RACE_MAX_ITER {
                return Err(SolveFail { iterations, residual: res_max });
            }
            let fail = SolveFail { iterations, residual: res_max };
            let Some(step) = jac.lu().solve(&(-(fext + f))) else {
                return Err(fail);
            };
            iterations += 1;
            // Cap the step at the free groove separation: a larger one means an unloaded
            // start and would throw the race through the balls.
            let trans = Vector2::new(step[0], step[1]).norm().max(step[2].abs());
            let rot = Vector2::new(step[3], step[4]).norm() * r;
            let mut t = (self.a_free / trans.max(rot).max(1e-300)).min(1.0);
            let norm0 = res.norm();
            let mut accepted = false;
            for _ in 0..40 {
                let x_new = x + step * t;
                if let Ok((f_new, j_new, l_new)) = self.race_force(&x_new, w, warm, None) {
                    let n_new = scaled(&(fext + f_new)).norm();
                    // A point with every inner contact open has no stiffness to go on from
                    // (and a loaded race is never in equilibrium there): shorten the step.
                    let alive = l_new > 0.0 || ext_scale == 0.0;
                    if alive && (n_new < (1.0 - 1e-4 * t) * norm0 || n_new <= tol) {
                        x = x_new;
                        f = f_new;
                        jac = j_new;
                        load_sum = l_new;
                        accepted = true;
                        break;
                    }
                }
                t *= 0.5;
            }
            if !accepted {
                return Err(fail);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// DB duplex pair
// ---------------------------------------------------------------------------------------------

/// How the preload of the pair behaves with speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PreloadMode {
    /// Each bearing carries the preload F_a at every speed (zero external load): the preload
    /// deflection is re-solved at each speed. This is how the paper states the case (a preload
    /// force per speed, Table 4) and is the default.
    #[default]
    ConstantForce,
    /// The preload deflection is set at rest (matched pair clamped) and kept at speed, so the
    /// axial force in each bearing changes with speed.
    FixedPosition,
}

/// The pair stiffness that the rotor-drop model needs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PairStiffness {
    /// K_xx of the pair = sum of both bearings (N/m).
    pub radial_n_per_m: f64,
    /// K_zz of the pair = sum of both bearings (N/m).
    pub axial_n_per_m: f64,
    /// Inner contact angle in the preloaded state (deg).
    pub contact_angle_inner_deg: f64,
    /// Outer contact angle in the preloaded state (deg).
    pub contact_angle_outer_deg: f64,
}

/// The preloaded pair at one speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairSolution {
    pub preload_n: f64,
    pub speed_rad_s: f64,
    pub mode: PreloadMode,
    /// Axial inner-race displacement of each bearing relative to its outer race (m).
    pub preload_deflection_m: f64,
    /// Axial force each bearing carries in this state (N); = preload_n for ConstantForce.
    pub axial_force_per_bearing_n: f64,
    /// Bearing 1 (at -width/2, loaded by +z shaft motion) in its own frame.
    pub bearing_1: BearingSolution,
    /// Bearing 2 (at +width/2, mirrored) in its own frame.
    pub bearing_2: BearingSolution,
    pub stiffness: PairStiffness,
    /// Pair stiffness about the point midway between the rows, shaft frame (SI, as
    /// [`BearingSolution::stiffness_matrix_si`]).
    pub stiffness_matrix_si: [[f64; 5]; 5],
}

/// The pair under an external axial load (outer races fixed in the housing, inner races on
/// a rigid shaft).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairAxialPoint {
    pub external_axial_n: f64,
    /// Shaft axial displacement from the preloaded position (m).
    pub shaft_axial_m: f64,
    /// Axial force carried by bearing 1 and bearing 2 (N, >= 0).
    pub bearing_1_axial_n: f64,
    pub bearing_2_axial_n: f64,
    /// d(external load)/d(shaft displacement) (N/m).
    pub axial_stiffness_n_per_m: f64,
}

/// Two identical bearings mounted back to back (DB), mirrored axially.
#[derive(Debug, Clone)]
pub struct DuplexPair {
    bearing: BallBearing,
}

/// Shaft-frame displacement -> bearing-frame displacement: shift to the row at axial
/// position `c` (rigid shaft) then mirror z (and the rotations, a pseudovector) for row 2.
fn row_transform(c: f64, mirrored: bool) -> Mat5 {
    let mut s = Mat5::identity();
    s[(0, 4)] = c;
    s[(1, 3)] = -c;
    if mirrored {
        let m = Mat5::from_diagonal(&Vec5::new(1.0, 1.0, -1.0, -1.0, -1.0));
        m * s
    } else {
        s
    }
}

fn check_preload(preload_n: f64, speed_rad_s: f64) -> Result<(), BearingError> {
    if !(preload_n.is_finite() && preload_n > 0.0) {
        return Err(BearingError::InvalidInput { what: "preload_n", reason: "must be finite and > 0" });
    }
    if !speed_rad_s.is_finite() {
        return Err(BearingError::InvalidInput { what: "speed_rad_s", reason: "must be finite" });
    }
    Ok(())
}

impl DuplexPair {
    pub fn new(params: &BallBearingParams) -> Result<Self, BearingError> {
        Ok(Self { bearing: BallBearing::new(params)? })
    }

    pub fn bearing(&self) -> &BallBearing {
        &self.bearing
    }

    /// Axial deflection of one bearing carrying `preload_n` alone at `speed_rad_s`.
    fn deflection_for(
        &self,
        preload_n: f64,
        speed_rad_s: f64,
        guess: Option<f64>,
    ) -> Result<f64, BearingError> {
        let load = InnerRaceLoad { fz_n: preload_n, ..Default::default() };
        let initial = guess.map(|z| InnerRaceDisplacement { z_m: z, ..Default::default() });
        Ok(self.bearing.solve(load, speed_rad_s, initial)?.displacement.z_m)
    }

    /// Preload deflection of each bearing for the given mode (m).
    pub fn preload_deflection_m(
        &self,
        preload_n: f64,
        speed_rad_s: f64,
        mode: PreloadMode,
    ) -> Result<f64, BearingError> {
        check_preload(preload_n, speed_rad_s)?;
        match mode {
            PreloadMode::ConstantForce => self.deflection_for(preload_n, speed_rad_s, None),
            PreloadMode::FixedPosition => self.deflection_for(preload_n, 0.0, None),
        }
    }

    /// Both rows at shaft displacement `x` from the preloaded position.
    fn rows(
        &self,
        delta0: f64,
        x: &Vec5,
        w: f64,
        warm: &mut [Vec<Option<Vector2<f64>>>; 2],
    ) -> Result<(Vec5, Mat5, [BearingSolution; 2]), SolveFail> {
        let half = 0.5 * self.bearing.params.width_m;
        let mut f = Vec5::zeros();
        let mut k = Mat5::zeros();
        let mut sols = Vec::with_capacity(2);
        for (row, (c, mirrored)) in [(-half, false), (half, true)].into_iter().enumerate() {
            let t = row_transform(c, mirrored);
            let xb = Vec5::new(0.0, 0.0, delta0, 0.0, 0.0) + t * x;
            let sol = self.bearing.solution_at(&xb, w, &mut warm[row], 0)?;
            let fb = sol.ball_force_on_inner_race.to_vec();
            let kb = Mat5::from_fn(|r, c| sol.stiffness_matrix_si[r][c]);
            f += t.transpose() * fb;
            k += t.transpose() * kb * t;
            sols.push(sol);
        }
        let b2 = sols.pop().ok_or(SolveFail { iterations: 0, residual: f64::NAN })?;
        let b1 = sols.pop().ok_or(SolveFail { iterations: 0, residual: f64::NAN })?;
        Ok((f, k, [b1, b2]))
    }

    fn state_with_deflection(
        &self,
        preload_n: f64,
        speed_rad_s: f64,
        mode: PreloadMode,
        delta0: f64,
    ) -> Result<PairSolution, BearingError> {
        let n = self.bearing.params.balls_per_row;
        let mut warm = [vec![None; n], vec![None; n]];
        let (_, k, [b1, b2]) = self
            .rows(delta0, &Vec5::zeros(), speed_rad_s, &mut warm)
            .map_err(|f| f.into_error(preload_n, speed_rad_s))?;
        let balls = b1.balls.iter().chain(b2.balls.iter());
        let count = (2 * n) as f64;
        let (sum_i, sum_o) = balls
            .fold((0.0, 0.0), |(a, b), s| (a + s.inner_contact_angle_deg, b + s.outer_contact_angle_deg));
        let mut km = [[0.0; 5]; 5];
        for (r, row) in km.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = k[(r, c)];
            }
        }
        Ok(PairSolution {
            preload_n,
            speed_rad_s,
            mode,
            preload_deflection_m: delta0,
            axial_force_per_bearing_n: -b1.ball_force_on_inner_race.fz_n,
            stiffness: PairStiffness {
                radial_n_per_m: km[0][0],
                axial_n_per_m: km[2][2],
                contact_angle_inner_deg: sum_i / count,
                contact_angle_outer_deg: sum_o / count,
            },
            stiffness_matrix_si: km,
            bearing_1: b1,
            bearing_2: b2,
        })
    }

    /// The preloaded pair (zero external load) at `speed_rad_s`.
    pub fn solve_preloaded(
        &self,
        preload_n: f64,
        speed_rad_s: f64,
        mode: PreloadMode,
    ) -> Result<PairSolution, BearingError> {
        let delta0 = self.preload_deflection_m(preload_n, speed_rad_s, mode)?;
        self.state_with_deflection(preload_n, speed_rad_s, mode, delta0)
    }

    /// Pair at shaft axial displacement `shaft_axial_m` (positive loads bearing 1).
    pub fn axial_point_at(
        &self,
        preload_n: f64,
        speed_rad_s: f64,
        mode: PreloadMode,
        shaft_axial_m: f64,
    ) -> Result<PairAxialPoint, BearingError> {
        if !shaft_axial_m.is_finite() {
            return Err(BearingError::InvalidInput { what: "shaft_axial_m", reason: "must be finite" });
        }
        let delta0 = self.preload_deflection_m(preload_n, speed_rad_s, mode)?;
        self.axial_point(delta0, preload_n, speed_rad_s, shaft_axial_m)
    }

    fn axial_point(
        &self,
        delta0: f64,
        preload_n: f64,
        w: f64,
        z: f64,
    ) -> Result<PairAxialPoint, BearingError> {
        let n = self.bearing.params.balls_per_row;
        let mut warm = [vec![None; n], vec![None; n]];
        let x = Vec5::new(0.0, 0.0, z, 0.0, 0.0);
        let (f, k, [b1, b2]) = self.rows(delta0, &x, w, &mut warm).map_err(|e| e.into_error(preload_n, w))?;
        Ok(PairAxialPoint {
            external_axial_n: -f[2],
            shaft_axial_m: z,
            bearing_1_axial_n: -b1.ball_force_on_inner_race.fz_n,
            bearing_2_axial_n: -b2.ball_force_on_inner_race.fz_n,
            axial_stiffness_n_per_m: k[(2, 2)],
        })
    }

    /// Pair under an external axial load on the shaft: Newton on the shaft displacement.
    pub fn solve_axial_load(
        &self,
        preload_n: f64,
        speed_rad_s: f64,
        mode: PreloadMode,
        external_axial_n: f64,
    ) -> Result<PairAxialPoint, BearingError> {
        if !external_axial_n.is_finite() {
            return Err(BearingError::InvalidInput { what: "external_axial_n", reason: "must be finite" });
        }
        let delta0 = self.preload_deflection_m(preload_n, speed_rad_s, mode)?;
        let scale = preload_n.max(external_axial_n.abs());
        let mut p = self.axial_point(delta0, preload_n, speed_rad_s, 0.0)?;
        for it in 0..RACE_MAX_ITER {
            let res = external_axial_n - p.external_axial_n;
            if res.abs() <= 1e-11 * scale {
                return Ok(p);
            }
            // Also catches a NaN stiffness.
            if p.axial_stiffness_n_per_m.is_nan() || p.axial_stiffness_n_per_m <= 0.0 {
                return Err(BearingError::NotConverged {
                    preload_n,
                    speed_rad_s,
                    iterations: it,
                    residual: res.abs(),
                });
            }
            let step = res / p.axial_stiffness_n_per_m;
            let mut t = 1.0;
            let mut next = None;
            for _ in 0..40 {
                let q = self.axial_point(delta0, preload_n, speed_rad_s, p.shaft_axial_m + t * step)?;
                if (external_axial_n - q.external_axial_n).abs() < (1.0 - 1e-4 * t) * res.abs() {
                    next = Some(q);
                    break;
                }
                t *= 0.5;
            }
            match next {
                Some(q) => p = q,
                None => {
                    return Err(BearingError::NotConverged {
                        preload_n,
                        speed_rad_s,
                        iterations: it,
                        residual: res.abs(),
                    });
                }
            }
        }
        Err(BearingError::NotConverged {
            preload_n,
            speed_rad_s,
            iterations: RACE_MAX_ITER,
            residual: (external_axial_n - p.external_axial_n).abs(),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Speed table
// ---------------------------------------------------------------------------------------------

/// Number of tabulated channels: radial, axial, inner angle, outer angle.
const CHANNELS: usize = 4;

/// Pair stiffness and contact angles tabulated against |inner-race speed|, with monotone
/// piecewise-cubic Hermite (Fritsch–Carlson) interpolation stored as per-interval cubics.
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessTable {
    pub preload_n: f64,
    pub mode: PreloadMode,
    // Invariant (built only by `build_with_mode`): >= 2 strictly increasing speeds,
    // one value row per speed and one cubic per interval, so lookups cannot index out.
    speeds_rad_s: Vec<f64>,
    values: Vec<[f64; CHANNELS]>,
    /// Per interval and channel, c0 + c1 t + c2 t^2 + c3 t^3 with t in [0, 1].
    cubics: Vec<[[f64; 4]; CHANNELS]>,
    /// 1 / spacing when the grid is uniform: the interval is then found without a search.
    uniform_inv_step: Option<f64>,
}

impl StiffnessTable {
    /// 0..=45,000 rev/min in 41 points (1125 rev/min apart), in rad/s.
    pub fn default_speed_grid_rad_s() -> Vec<f64> {
        (0..41).map(|i| rpm_to_rad_s(1125.0 * i as f64)).collect()
    }

    /// Table for the constant-force preload (see [`PreloadMode`]).
    pub fn build(
        params: &BallBearingParams,
        preload_n: f64,
        speeds_rad_s: &[f64],
    ) -> Result<Self, BearingError> {
        Self::build_with_mode(params, preload_n, speeds_rad_s, PreloadMode::ConstantForce)
    }

    /// Table on the default grid, constant-force preload.
    pub fn build_default(params: &BallBearingParams, preload_n: f64) -> Result<Self, BearingError> {
        Self::build(params, preload_n, &Self::default_speed_grid_rad_s())
    }

    pub fn build_with_mode(
        params: &BallBearingParams,
        preload_n: f64,
        speeds_rad_s: &[f64],
        mode: PreloadMode,
    ) -> Result<Self, BearingError> {
        if speeds_rad_s.len() < 2 {
            return Err(BearingError::InvalidInput {
                what: "speeds_rad_s",
                reason: "needs at least 2 points",
            });
        }
        if !speeds_rad_s.iter().all(|s| s.is_finite() && *s >= 0.0) {
            return Err(BearingError::InvalidInput {
                what: "speeds_rad_s",
                reason: "speeds must be finite and >= 0 (the table uses |speed|)",
            });
        }
        if !speeds_rad_s.windows(2).all(|w| w[1] > w[0]) {
            return Err(BearingError::InvalidInput {
                what: "speeds_rad_s",
                reason: "speeds must be strictly increasing",
            });
        }
        check_preload(preload_n, 0.0)?;
        let pair = DuplexPair::new(params)?;
        let mut values = Vec::with_capacity(speeds_rad_s.len());
        let mut guess = None;
        let delta_rest = match mode {
            PreloadMode::FixedPosition => Some(pair.deflection_for(preload_n, 0.0, None)?),
            PreloadMode::ConstantForce => None,
        };
        for &w in speeds_rad_s {
            // Warm start from the previous speed: the deflection changes little per step.
            let delta0 = match delta_rest {
                Some(d) => d,
                None => pair.deflection_for(preload_n, w, guess)?,
            };
            guess = Some(delta0);
            let s = pair.state_with_deflection(preload_n, w, mode, delta0)?.stiffness;
            values.push([
                s.radial_n_per_m,
                s.axial_n_per_m,
                s.contact_angle_inner_deg,
                s.contact_angle_outer_deg,
            ]);
        }
        let slopes = pchip_slopes(speeds_rad_s, &values);
        let cubics = (0..speeds_rad_s.len() - 1)
            .map(|i| {
                let h = speeds_rad_s[i + 1] - speeds_rad_s[i];
                let mut c = [[0.0; 4]; CHANNELS];
                for (ch, cc) in c.iter_mut().enumerate() {
                    let (y0, y1) = (values[i][ch], values[i + 1][ch]);
                    let (m0, m1) = (h * slopes[i][ch], h * slopes[i + 1][ch]);
                    *cc = [y0, m0, 3.0 * (y1 - y0) - 2.0 * m0 - m1, 2.0 * (y0 - y1) + m0 + m1];
                }
                c
            })
            .collect();
        let span = speeds_rad_s[speeds_rad_s.len() - 1] - speeds_rad_s[0];
        let step = span / (speeds_rad_s.len() - 1) as f64;
        let uniform = speeds_rad_s
            .iter()
            .enumerate()
            .all(|(i, &s)| (s - (speeds_rad_s[0] + step * i as f64)).abs() <= 1e-9 * span);
        Ok(Self {
            preload_n,
            mode,
            speeds_rad_s: speeds_rad_s.to_vec(),
            values,
            cubics,
            uniform_inv_step: uniform.then_some(1.0 / step),
        })
    }

    pub fn speeds_rad_s(&self) -> &[f64] {
        &self.speeds_rad_s
    }

    /// Tabulated value at grid point `i` (None past the end).
    pub fn at_grid_point(&self, i: usize) -> Option<PairStiffness> {
        self.values.get(i).map(to_stiffness)
    }

    /// Interpolated stiffness at |speed|, clamped to the grid ends (NaN reads as the first
    /// point). No allocation: an index computation (uniform grid) or a binary search, then
    /// one cubic per channel.
    #[inline]
    // `!(s > first)` is deliberate: it sends NaN to the first point.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn lookup(&self, speed_rad_s: f64) -> PairStiffness {
        let s = speed_rad_s.abs();
        let n = self.speeds_rad_s.len();
        let first = self.speeds_rad_s[0];
        if !(s > first) {
            return to_stiffness(&self.values[0]);
        }
        if s >= self.speeds_rad_s[n - 1] {
            return to_stiffness(&self.values[n - 1]);
        }
        let (i, t) = match self.uniform_inv_step {
            Some(inv) => {
                let u = (s - first) * inv;
                let i = (u as usize).min(n - 2);
                (i, u - i as f64)
            }
            None => {
                // Last grid speed <= s: the interval holding s.
                let i = self.speeds_rad_s.partition_point(|&x| x <= s) - 1;
                let x0 = self.speeds_rad_s[i];
                (i, (s - x0) / (self.speeds_rad_s[i + 1] - x0))
            }
        };
        let c = &self.cubics[i];
        let mut out = [0.0; CHANNELS];
        for (o, k) in out.iter_mut().zip(c.iter()) {
            *o = k[0] + t * (k[1] + t * (k[2] + t * k[3]));
        }
        to_stiffness(&out)
    }
}

impl StiffnessTable {
    /// The radial and axial stiffness of [`StiffnessTable::lookup`] (the same bits) and their
    /// derivatives with respect to the (signed) speed [N/m per rad/s], from the same interval's
    /// cubic: the two channels of four that every right-hand side needs (computing all four and
    /// dividing by the width was 3.7% of a drop).
    #[inline]
    pub fn radial_axial_with_speed_derivative(&self, speed_rad_s: f64) -> ([f64; 2], [f64; 2]) {
        let s = speed_rad_s.abs();
        let n = self.speeds_rad_s.len();
        let first = self.speeds_rad_s[0];
        if !(s > first) || s >= self.speeds_rad_s[n - 1] {
            let k = self.lookup(speed_rad_s);
            return ([k.radial_n_per_m, k.axial_n_per_m], [0.0; 2]);
        }
        let (i, t, inv_width) = match self.uniform_inv_step {
            Some(inv) => {
                let u = (s - first) * inv;
                let i = (u as usize).min(n - 2);
                (i, u - i as f64, inv)
            }
            None => {
                let i = self.speeds_rad_s.partition_point(|&x| x <= s) - 1;
                let x0 = self.speeds_rad_s[i];
                let w = self.speeds_rad_s[i + 1] - x0;
                (i, (s - x0) / w, 1.0 / w)
            }
        };
        let c = &self.cubics[i];
        let value = |k: &[f64; 4]| k[0] + t * (k[1] + t * (k[2] + t * k[3]));
        let slope = speed_rad_s.signum() * inv_width;
        let d = |k: &[f64; 4]| slope * (k[1] + t * (2.0 * k[2] + 3.0 * t * k[3]));
        ([value(&c[0]), value(&c[1])], [d(&c[0]), d(&c[1])])
    }
}

fn to_stiffness(v: &[f64; CHANNELS]) -> PairStiffness {
    PairStiffness {
        radial_n_per_m: v[0],
        axial_n_per_m: v[1],
        contact_angle_inner_deg: v[2],
        contact_angle_outer_deg: v[3],
    }
}

/// Fritsch–Carlson slopes (harmonic mean inside, shape-preserving three-point ends), so the
/// interpolant never overshoots the tabulated values.
fn pchip_slopes(x: &[f64], y: &[[f64; CHANNELS]]) -> Vec<[f64; CHANNELS]> {
    let n = x.len();
    let mut d = vec![[0.0; CHANNELS]; n];
    let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    for c in 0..CHANNELS {
        let del: Vec<f64> = (0..n - 1).map(|k| (y[k + 1][c] - y[k][c]) / h[k]).collect();
        if n == 2 {
            d[0][c] = del[0];
            d[1][c] = del[0];
            continue;
        }
        for k in 1..n - 1 {
            if del[k - 1] * del[k] > 0.0 {
                let w1 = 2.0 * h[k] + h[k - 1];
                let w2 = h[k] + 2.0 * h[k - 1];
                d[k][c] = (w1 + w2) / (w1 / del[k - 1] + w2 / del[k]);
            }
        }
        let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
            let s = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
            if s * d0 <= 0.0 {
                0.0
            } else if d0 * d1 <= 0.0 && s.abs() > 3.0 * d0.abs() {
                3.0 * d0
            } else {
                s
            }
        };
        d[0][c] = end(h[0], h[1], del[0], del[1]);
        d[n - 1][c] = end(h[n - 2], h[n - 3], del[n - 2], del[n - 3]);
    }
    d
}
