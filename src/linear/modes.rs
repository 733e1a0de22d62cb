//! Eigenvalues of a linear model, each with its whirl: forward (in the spin's sense, +X toward
//! +Y about +Z), backward, standing (a planar mode, as the degenerate pairs at rest), axial, or a
//! real (non-oscillating) root such as the open-loop plant's negative-stiffness divergence.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use super::plant::{Mechanics, NQ, TX, TY, X, Y, Z};

/// How a mode moves the bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Whirl {
    Forward,
    Backward,
    Standing,
    Axial,
    Real,
}

impl Whirl {
    pub fn name(self) -> &'static str {
        match self {
            Whirl::Forward => "forward",
            Whirl::Backward => "backward",
            Whirl::Standing => "standing",
            Whirl::Axial => "axial",
            Whirl::Real => "real",
        }
    }
}

/// One eigenvalue λ = σ + iω (continuous time, s⁻¹), ω ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mode {
    pub real_per_s: f64,
    pub imag_rad_s: f64,
    pub frequency_hz: f64,
    /// −σ / |λ|.
    pub damping_ratio: f64,
    pub whirl: Whirl,
    /// The body that moves most in the mode (mass- and inertia-weighted): rotor, motor or
    /// flywheel; empty for a real root.
    pub body: &'static str,
}

/// Eigenvector of `a` for the eigenvalue `lambda` by inverse iteration.
fn eigenvector(a: &DMatrix<f64>, lambda: Complex<f64>) -> DVector<Complex<f64>> {
    let n = a.nrows();
    let scale = 1.0 + lambda.norm();
    let shift = lambda + Complex::new(1e-10 * scale, 1e-10 * scale);
    let mut m: DMatrix<Complex<f64>> = a.map(|v| Complex::new(v, 0.0));
    for i in 0..n {
        m[(i, i)] -= shift;
    }
    let lu = m.lu();
    let mut v = DVector::from_fn(n, |i, _| Complex::new(1.0, 0.1 * i as f64));
    for _ in 0..3 {
        match lu.solve(&v) {
            Some(w) => {
                let norm = w.norm();
                if !(norm.is_finite() && norm > 0.0) {
                    break;
                }
                v = w / Complex::new(norm, 0.0);
            }
            None => break,
        }
    }
    v
}

/// The whirl of a mode from its eigenvector's coordinates q (the first [`NQ`] entries), weighted
/// by each body's mass and transverse inertia, and the body that moves most.
fn whirl_of(q: &[Complex<f64>], mech: &Mechanics) -> (Whirl, &'static str) {
    let (mut planar, mut axial, mut sense) = (0.0, 0.0, 0.0);
    let mut share = [0.0; 3];
    for (b, base) in [0, 5, 10].into_iter().enumerate() {
        let m = mech.mass[(base + X, base + X)];
        let it = mech.mass[(base + TX, base + TX)];
        let (x, y, z) = (q[base + X], q[base + Y], q[base + Z]);
        let (tx, ty) = (q[base + TX], q[base + TY]);
        let p = m * (x.norm_sqr() + y.norm_sqr()) + it * (tx.norm_sqr() + ty.norm_sqr());
        planar += p;
        axial += m * z.norm_sqr();
        share[b] = p + m * z.norm_sqr();
        // A tilt moves a point at offset l by (l θy, −l θx): (θy, −θx) whirls like (x, y).
        sense += m * (x.conj() * y).im + it * (ty.conj() * (-tx)).im;
    }
    let most = (0..3).max_by(|&a, &b| share[a].total_cmp(&share[b])).unwrap_or(0);
    let whirl = if axial > planar {
        Whirl::Axial
    } else if sense < -0.1 * planar {
        Whirl::Forward
    } else if sense > 0.1 * planar {
        Whirl::Backward
    } else {
        Whirl::Standing
    };
    (whirl, ["rotor", "motor", "flywheel"][most])
}

fn mode(s: Complex<f64>, (whirl, body): (Whirl, &'static str)) -> Mode {
    let mag = s.norm();
    Mode {
        real_per_s: s.re,
        imag_rad_s: s.im,
        frequency_hz: s.im / std::f64::consts::TAU,
        damping_ratio: if mag > 0.0 { -s.re / mag } else { 0.0 },
        whirl,
        body,
    }
}

/// Below this |ω| [rad/s] a root counts as real.
const REAL_RAD_S: f64 = 1e-6;

/// The modes of `a` (continuous time), whose first [`NQ`] states are the coordinates `mech`
/// describes; one of each conjugate pair, sorted by frequency then real part.
pub fn continuous_modes(a: &DMatrix<f64>, mech: &Mechanics) -> Vec<Mode> {
    let eig = a.clone().complex_eigenvalues();
    let mut out: Vec<Mode> = eig
        .iter()
        .filter(|l| l.im >= -REAL_RAD_S)
        .map(|&l| {
            if l.im.abs() <= REAL_RAD_S * (1.0 + l.norm()) {
                mode(Complex::new(l.re, 0.0), (Whirl::Real, ""))
            } else {
                let v = eigenvector(a, l);
                mode(l, whirl_of(&v.as_slice()[..NQ], mech))
            }
        })
        .collect();
    sort(&mut out);
    out
}

/// The modes of a discrete-time `a` at period `dt_s`, as continuous roots s = ln(z) / T (so up to
/// the Nyquist frequency).
pub fn discrete_modes(a: &DMatrix<f64>, dt_s: f64, mech: &Mechanics) -> Vec<Mode> {
    let eig = a.clone().complex_eigenvalues();
    let mut out: Vec<Mode> = eig
        .iter()
        .filter(|z| z.im >= -1e-12 && z.norm() > 1e-12)
        .map(|&z| {
            let s = z.ln() / dt_s;
            if z.im.abs() <= 1e-12 * (1.0 + z.norm()) {
                // A negative real z is a root at Nyquist, whose orbit alternates each tick.
                mode(Complex::new(s.re, if z.re < 0.0 { s.im } else { 0.0 }), (Whirl::Real, ""))
            } else {
                let v = eigenvector(a, z);
                mode(s, whirl_of(&v.as_slice()[..NQ], mech))
            }
        })
        .collect();
    sort(&mut out);
    out
}

/// The spectral radius of a discrete-time `a`: below 1, the loop is stable.
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    a.clone().complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

fn sort(modes: &mut [Mode]) {
    modes.sort_by(|a, b| a.imag_rad_s.total_cmp(&b.imag_rad_s).then(a.real_per_s.total_cmp(&b.real_per_s)));
}
