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

mod ball;
mod duplex;
mod hertz;
mod race;
mod table;

pub use duplex::{DuplexPair, PairAxialPoint, PairSolution, PairStiffness, PreloadMode};
pub use hertz::{
    effective_modulus_pa, hertz_point_contact, raceway_contact, raceway_radii_m, HertzContact, Raceway,
};
pub use table::StiffnessTable;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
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
}
