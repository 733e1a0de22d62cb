//! The back-to-back (DB) duplex pair: two identical bearings mirrored axially on a rigid shaft,
//! preloaded at a constant force or a fixed deflection, its stiffness about the midpoint between
//! the rows, and its response to an external axial load.

use super::race::RACE_MAX_ITER;
use super::{
    BallBearing, BallBearingParams, BearingError, BearingSolution, InnerRaceDisplacement, InnerRaceLoad,
    Mat5, SolveFail, Vec5,
};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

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

pub(super) fn check_preload(preload_n: f64, speed_rad_s: f64) -> Result<(), BearingError> {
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
    pub(super) fn deflection_for(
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

    pub(super) fn state_with_deflection(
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
