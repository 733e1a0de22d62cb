//! The precomputed speed table of the preloaded pair's radial and axial stiffness and contact
//! angles, interpolated by monotone piecewise cubics (Fritsch–Carlson) with an allocation-free lookup.

use super::duplex::{check_preload, DuplexPair, PairStiffness, PreloadMode};
use super::{rpm_to_rad_s, BallBearingParams, BearingError};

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
    /// cubic: only the two channels of four that every right-hand side needs.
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
