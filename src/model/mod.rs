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

#[cfg(test)]
mod tests {
    use super::*;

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
