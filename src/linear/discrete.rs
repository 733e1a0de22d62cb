//! The plant as the controller sees it: the rig's tick map, exact for the linear plant.
//!
//! Over a tick the rig holds the command, steps each coil's current loop exactly (a first-order
//! response, a = e^(−ω_c T)), and drives the rotor with the mean of the coil current at the
//! tick's two ends, held over the tick while the negative stiffness acts on the moving rotor. So
//! with ξ the mechanical state (q, q̇) and i_c the coils' control currents at a tick's start:
//!
//! ξ⁺ = Φ ξ + Γ m,   i_c⁺ = a i_c + (1 − a) u,   m = ½ (i_c + i_c⁺)
//!
//! with Φ = e^(A_m T) and Γ = ∫₀ᵀ e^(A_m s) ds B_m (zero-order hold). Sample k is read at the end
//! of tick k (t = kT), and the answer to sample k drives tick k + d, the interval
//! [(k + d − 1) T, (k + d) T]: d − 1 whole ticks of delay on top of the sample-and-hold, held
//! here as a shift register of the commands not yet applied.

use nalgebra::DMatrix;

use super::plant::{LinearPlant, NA, NQ};

/// A discrete-time state-space model x⁺ = A x + B u, y = C x + D u at period `dt_s`.
#[derive(Debug, Clone)]
pub struct DiscretePlant {
    pub dt_s: f64,
    /// The timing contract's d: the answer to sample k drives tick k + d.
    pub delay_ticks: u32,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub states: Vec<String>,
}

/// `e^(A T)` and `∫₀ᵀ e^(A s) ds B` from one exponential of the augmented matrix [[A, B], [0, 0]].
pub fn zero_order_hold(a: &DMatrix<f64>, b: &DMatrix<f64>, dt_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let e = aug.exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned())
}

impl DiscretePlant {
    /// The tick map of `plant` at `tick_rate_hz` with the contract's delay `delay_ticks` (≥ 1).
    pub fn new(plant: &LinearPlant, tick_rate_hz: f64, delay_ticks: u32) -> Self {
        let dt = 1.0 / tick_rate_hz;
        let d = delay_ticks.max(1) as usize;
        let nm = 2 * NQ;
        let am = plant.a.view((0, 0), (nm, nm)).into_owned();
        let bm = plant.a.view((0, nm), (nm, NA)).into_owned();
        let (phi, gamma) = zero_order_hold(&am, &bm, dt);
        let coil: Vec<f64> = plant.op.current_loop_rad_s.iter().map(|w| (-w * dt).exp()).collect();
        let n_shift = NA * (d - 1);
        let n = nm + NA + n_shift;
        let mut a = DMatrix::zeros(n, n);
        let mut bu = DMatrix::zeros(n, NA);
        // The command applied this tick: the oldest in the register, or the input itself at d = 1.
        let applied = |a: &mut DMatrix<f64>, bu: &mut DMatrix<f64>, row: usize, k: usize, w: f64| {
            if n_shift == 0 {
                bu[(row, k)] += w;
            } else {
                a[(row, nm + NA + NA * (d - 2) + k)] += w;
            }
        };
        a.view_mut((0, 0), (nm, nm)).copy_from(&phi);
        for k in 0..NA {
            let ak = coil[k];
            // m = ½ (1 + a) i_c + ½ (1 − a) u.
            for r in 0..nm {
                a[(r, nm + k)] += gamma[(r, k)] * 0.5 * (1.0 + ak);
                applied(&mut a, &mut bu, r, k, gamma[(r, k)] * 0.5 * (1.0 - ak));
            }
            a[(nm + k, nm + k)] = ak;
            applied(&mut a, &mut bu, nm + k, k, 1.0 - ak);
        }
        // The register: slot 0 takes the new answer, each slot passes to the next.
        if n_shift > 0 {
            for k in 0..NA {
                bu[(nm + NA + k, k)] = 1.0;
            }
            for s in 1..d - 1 {
                for k in 0..NA {
                    a[(nm + NA + NA * s + k, nm + NA + NA * (s - 1) + k)] = 1.0;
                }
            }
        }
        let mut c = DMatrix::zeros(NA, n);
        c.view_mut((0, 0), (NA, nm + NA)).copy_from(&plant.c);
        let mut states = plant.states.clone();
        for s in 1..d {
            for name in super::plant::AXES {
                states.push(format!("{name}.command_{s}_ticks_ago"));
            }
        }
        Self { dt_s: dt, delay_ticks: d as u32, a, b: bu, c, d: DMatrix::zeros(NA, NA), states }
    }
}
