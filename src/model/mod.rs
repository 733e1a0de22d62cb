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
