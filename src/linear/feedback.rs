//! The loop closed by a decentralised controller on the rig's tick map, and its sensitivity
//! function as ISO 14839-3 measures it: an excitation e added to the probe signal at the
//! controller's input, the controller reading w = y + e, and S = w / e per axis, the diagonal of
//! the loop's sensitivity matrix (I − P K)⁻¹ with the other axes closed.

use nalgebra::{Complex, DMatrix};

use super::discrete::DiscretePlant;
use super::plant::NA;
use crate::rig::controller::AxisLaw;

/// The closed loop x⁺ = A x + B e, w = C x + D e: the plant's states first, then each axis's
/// controller states.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    pub dt_s: f64,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

impl ClosedLoop {
    /// The plant closed by `laws` (one per axis): u = K(w), w = y + e.
    pub fn new(plant: &DiscretePlant, laws: &[AxisLaw; NA]) -> Self {
        let np = plant.a.nrows();
        let offsets: Vec<usize> = laws
            .iter()
            .scan(0, |acc, l| {
                let o = *acc;
                *acc += l.states;
                Some(o)
            })
            .collect();
        let nc: usize = laws.iter().map(|l| l.states).sum();
        let (mut ac, mut bc, mut cc, mut dc) =
            (DMatrix::zeros(nc, nc), DMatrix::zeros(nc, NA), DMatrix::zeros(NA, nc), DMatrix::zeros(NA, NA));
        for (k, l) in laws.iter().enumerate() {
            let o = offsets[k];
            for i in 0..l.states {
                for j in 0..l.states {
                    ac[(o + i, o + j)] = l.a[i][j];
                }
                bc[(o + i, k)] = l.b[i];
                cc[(k, o + i)] = l.c[i];
            }
            dc[(k, k)] = l.d;
        }
        let (ap, bp, cp) = (&plant.a, &plant.b, &plant.c);
        let n = np + nc;
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, 0), (np, np)).copy_from(&(ap + bp * &dc * cp));
        a.view_mut((0, np), (np, nc)).copy_from(&(bp * &cc));
        a.view_mut((np, 0), (nc, np)).copy_from(&(&bc * cp));
        a.view_mut((np, np), (nc, nc)).copy_from(&ac);
        let mut b = DMatrix::zeros(n, NA);
        b.view_mut((0, 0), (np, NA)).copy_from(&(bp * &dc));
        b.view_mut((np, 0), (nc, NA)).copy_from(&bc);
        let mut c = DMatrix::zeros(NA, n);
        c.view_mut((0, 0), (NA, np)).copy_from(cp);
        Self { dt_s: plant.dt_s, a, b, c, d: DMatrix::identity(NA, NA) }
    }

    /// The sensitivity matrix S(e^(iωT)) at `frequency_hz`, from e to w.
    pub fn sensitivity(&self, frequency_hz: f64) -> DMatrix<Complex<f64>> {
        let n = self.a.nrows();
        let z = Complex::from_polar(1.0, std::f64::consts::TAU * frequency_hz * self.dt_s);
        let mut m: DMatrix<Complex<f64>> = self.a.map(|v| Complex::new(-v, 0.0));
        for i in 0..n {
            m[(i, i)] += z;
        }
        let bz = self.b.map(|v| Complex::new(v, 0.0));
        let x =
            m.lu().solve(&bz).unwrap_or_else(|| DMatrix::from_element(n, NA, Complex::new(f64::NAN, 0.0)));
        self.c.map(|v| Complex::new(v, 0.0)) * x + self.d.map(|v| Complex::new(v, 0.0))
    }
}
