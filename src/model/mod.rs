//! Pure physics: parameters, contact and friction laws, damper, bearing stiffness, losses and
//! the assembled flywheel system. No I/O, no clocks, no logging in the right-hand side.

pub mod amb;
pub mod ball_bearing;
pub mod bearing;
pub mod contact;
pub mod damper;
pub mod flywheel;
pub mod losses;
pub mod params;
pub mod sfd_fe;
pub mod sfd_table;
pub mod thermal;

/// Length of the plane vector (x, y). `f64::hypot` guards against overflow and underflow that
/// metre- and newton-sized quantities never approach, at 3–4× the cost of this on the hot path.
#[inline]
pub fn planar_norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// x^a for x ≥ 0 and a > 0, as 2^(a·log₂x): about a third cheaper than `f64::powf` (glibc's
/// `pow` carries a double-word logarithm to stay within an ulp). The cost is accuracy the
/// physics never sees: the rounding of log₂x is scaled by |a·log₂x| (< 70 for the contact
/// penetrations and loads here), so the result is within ≈ 1e-14 relative (unit test), against
/// the 1e-6 the integrator asks. Used on the hot path: the Hertz law and Palmgren's drag terms.
#[inline]
pub fn pow_positive(x: f64, a: f64) -> f64 {
    (a * x.log2()).exp2()
}

/// Stations of the sine/cosine table of [`spin_sin_cos`] over one turn.
const SIN_COS_STATIONS: usize = 256;

static SIN_COS_TABLE: std::sync::LazyLock<[[f64; 2]; SIN_COS_STATIONS]> = std::sync::LazyLock::new(|| {
    let mut t = [[0.0; 2]; SIN_COS_STATIONS];
    for (k, e) in t.iter_mut().enumerate() {
        let (s, c) = (std::f64::consts::TAU * k as f64 / SIN_COS_STATIONS as f64).sin_cos();
        *e = [s, c];
    }
    t
});

/// (sin x, cos x) for the rotor's spin angle, which grows to thousands of radians in a drop:
/// the nearest of 256 table stations k·2π/256, then the angle-addition formulas with the
/// remainder |d| ≤ π/256 by its Taylor series (sin to d⁷, cos to d⁶; the next terms are below
/// 1e-20). The reduction subtracts k·2π/256 in three parts (Cody–Waite) of which the first two
/// have 20 significant bits, so that k times each is exact up to 2³³ stations (14 hours at
/// 40,000 rev/min; beyond, the library's `sin_cos`). Within 1e-15 of `f64::sin_cos` (unit test)
/// at a fraction of its cost: it runs in every right-hand side.
#[inline]
pub fn spin_sin_cos(x: f64) -> (f64, f64) {
    // 2π/256 = HI + MID + LO (from 60 digits of π).
    const HI: f64 = 0.024543672800064087;
    const MID: f64 = 1.980609454221849e-08;
    const LO: f64 = 1.1630542938260349e-14;
    let k = (x * (SIN_COS_STATIONS as f64 / std::f64::consts::TAU)).round();
    if !(k.abs() < (1u64 << 33) as f64) {
        return x.sin_cos();
    }
    let d = ((x - k * HI) - k * MID) - k * LO;
    let d2 = d * d;
    let sd = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0))));
    let cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0)));
    let [sk, ck] = SIN_COS_TABLE[(k as i64).rem_euclid(SIN_COS_STATIONS as i64) as usize];
    (sk * cd + ck * sd, ck * cd - sk * sd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spin_sin_cos_agrees_with_the_library() {
        let mut worst = 0.0f64;
        // From rest to seven hours at 40,000 rev/min (1e8 rad), both signs.
        let mut x = 1e-9;
        while x < 1e8 {
            for xx in [x, -x] {
                let (s, c) = spin_sin_cos(xx);
                let (s0, c0) = xx.sin_cos();
                worst = worst.max((s - s0).abs()).max((c - c0).abs());
            }
            x *= 1.000_37;
        }
        assert!(worst < 1e-15, "worst absolute error {worst:e}");
        assert_eq!(spin_sin_cos(0.0), (0.0, 1.0));
        let (s, c) = spin_sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert_eq!(spin_sin_cos(1e30), 1e30f64.sin_cos());
    }

    #[test]
    fn pow_positive_agrees_with_powf() {
        let mut worst = 0.0f64;
        for &a in &[10.0 / 9.0, 2.0 / 3.0, 0.33, 1.5, 0.25] {
            // From sub-nanometre penetrations to mega-newton loads.
            let mut x: f64 = 1e-12;
            while x < 1e7 {
                let want = x.powf(a);
                let got = pow_positive(x, a);
                worst = worst.max(((got - want) / want).abs());
                x *= 1.0137;
            }
            assert_eq!(pow_positive(0.0, a), 0.0);
        }
        assert!(worst < 1e-14, "worst relative error {worst:e}");
        assert!(worst > 0.0, "should differ from powf somewhere, or the test tests nothing");
    }
}
