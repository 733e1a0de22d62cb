//! The Butcher tableaux of the one-step methods: ARK4(3)6L[2]SA (explicit and implicit tables
//! sharing b and b̂), Dormand–Prince 5(4) with its dense-output coefficients, and ROS34PW2.

// ARK4(3)6L[2]SA (Kennedy & Carpenter, "Additive Runge–Kutta schemes for convection–diffusion–
// reaction equations", Appl. Numer. Math. 44, 2003; the values as SUNDIALS ARKODE lists them,
// ARK436L2SA_ERK_6_3_4 and ARK436L2SA_DIRK_6_3_4). Order conditions checked in the tests.
pub(super) const ARK_GAMMA: f64 = 0.25;
pub(super) const ARK_C: [f64; 6] = [0.0, 0.5, 83.0 / 250.0, 31.0 / 50.0, 17.0 / 20.0, 1.0];
pub(super) const ARK_AE: [[f64; 6]; 6] = [
    [0.0; 6],
    [0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [13861.0 / 62500.0, 6889.0 / 62500.0, 0.0, 0.0, 0.0, 0.0],
    [
        -116923316275.0 / 2393684061468.0,
        -2731218467317.0 / 15368042101831.0,
        9408046702089.0 / 11113171139209.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        -451086348788.0 / 2902428689909.0,
        -2682348792572.0 / 7519795681897.0,
        12662868775082.0 / 11960479115383.0,
        3355817975965.0 / 11060851509271.0,
        0.0,
        0.0,
    ],
    [
        647845179188.0 / 3216320057751.0,
        73281519250.0 / 8382639484533.0,
        552539513391.0 / 3454668386233.0,
        3354512671639.0 / 8306763924573.0,
        4040.0 / 17871.0,
        0.0,
    ],
];
pub(super) const ARK_AI: [[f64; 6]; 6] = [
    [0.0; 6],
    [0.25, 0.25, 0.0, 0.0, 0.0, 0.0],
    [8611.0 / 62500.0, -1743.0 / 31250.0, 0.25, 0.0, 0.0, 0.0],
    [5012029.0 / 34652500.0, -654441.0 / 2922500.0, 174375.0 / 388108.0, 0.25, 0.0, 0.0],
    [
        15267082809.0 / 155376265600.0,
        -71443401.0 / 120774400.0,
        730878875.0 / 902184768.0,
        2285395.0 / 8070912.0,
        0.25,
        0.0,
    ],
    [82889.0 / 524892.0, 0.0, 15625.0 / 83664.0, 69875.0 / 102672.0, -2260.0 / 8211.0, 0.25],
];
pub(super) const ARK_B: [f64; 6] =
    [82889.0 / 524892.0, 0.0, 15625.0 / 83664.0, 69875.0 / 102672.0, -2260.0 / 8211.0, 0.25];
pub(super) const ARK_BHAT: [f64; 6] = [
    4586570599.0 / 29645900160.0,
    0.0,
    178811875.0 / 945068544.0,
    814220225.0 / 1159782912.0,
    -3700637.0 / 11593932.0,
    61727.0 / 225920.0,
];

// Dormand–Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*,
// Table 5.2) and Hairer's dense-output coefficients (DOPRI5's CONTD5).
pub(super) const C2: f64 = 1.0 / 5.0;
pub(super) const C3: f64 = 3.0 / 10.0;
pub(super) const C4: f64 = 4.0 / 5.0;
pub(super) const C5: f64 = 8.0 / 9.0;
pub(super) const A21: f64 = 1.0 / 5.0;
pub(super) const A31: f64 = 3.0 / 40.0;
pub(super) const A32: f64 = 9.0 / 40.0;
pub(super) const A41: f64 = 44.0 / 45.0;
pub(super) const A42: f64 = -56.0 / 15.0;
pub(super) const A43: f64 = 32.0 / 9.0;
pub(super) const A51: f64 = 19372.0 / 6561.0;
pub(super) const A52: f64 = -25360.0 / 2187.0;
pub(super) const A53: f64 = 64448.0 / 6561.0;
pub(super) const A54: f64 = -212.0 / 729.0;
pub(super) const A61: f64 = 9017.0 / 3168.0;
pub(super) const A62: f64 = -355.0 / 33.0;
pub(super) const A63: f64 = 46732.0 / 5247.0;
pub(super) const A64: f64 = 49.0 / 176.0;
pub(super) const A65: f64 = -5103.0 / 18656.0;
pub(super) const A71: f64 = 35.0 / 384.0;
pub(super) const A73: f64 = 500.0 / 1113.0;
pub(super) const A74: f64 = 125.0 / 192.0;
pub(super) const A75: f64 = -2187.0 / 6784.0;
pub(super) const A76: f64 = 11.0 / 84.0;
pub(super) const E1: f64 = 71.0 / 57600.0;
pub(super) const E3: f64 = -71.0 / 16695.0;
pub(super) const E4: f64 = 71.0 / 1920.0;
pub(super) const E5: f64 = -17253.0 / 339200.0;
pub(super) const E6: f64 = 22.0 / 525.0;
pub(super) const E7: f64 = -1.0 / 40.0;
pub(super) const D1: f64 = -12715105075.0 / 11282082432.0;
pub(super) const D3: f64 = 87487479700.0 / 32700410799.0;
pub(super) const D4: f64 = -10690763975.0 / 1880347072.0;
pub(super) const D5: f64 = 701980252875.0 / 199316789632.0;
pub(super) const D6: f64 = -1453857185.0 / 822651844.0;
pub(super) const D7: f64 = 69997945.0 / 29380423.0;

// ROS34PW2 (Rang & Angermann 2005), in Hairer–Wanner's form: stage i solves
// (I − γ h A) K_i = h f(t + c_i h, y + Σ_j α_ij K_j) + h A Σ_j γ_ij K_j, and y₁ = y + Σ b_i K_i.
// The coefficients carry the digits as published.
#[allow(clippy::excessive_precision)]
pub(super) const RW_GAMMA: f64 = 4.3586652150845900e-01;
#[allow(clippy::excessive_precision)]
pub(super) const RW_ALPHA: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [8.7173304301691801e-01, 0.0, 0.0],
    [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0],
    [0.0, 0.0, 1.0],
];
#[allow(clippy::excessive_precision)]
pub(super) const RW_GAMMA_OFF: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [-8.7173304301691801e-01, 0.0, 0.0],
    [-9.0338057013044082e-01, 5.4180672388095326e-02, 0.0],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01],
];
#[allow(clippy::excessive_precision)]
pub(super) const RW_B: [f64; 4] =
    [2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, 4.3586652150845900e-01];
#[allow(clippy::excessive_precision)]
pub(super) const RW_BHAT: [f64; 4] =
    [3.7810903145819369e-01, -9.6042292212423178e-02, 5.0000000000000000e-01, 2.1793326075422950e-01];

#[cfg(test)]
mod tests {
    use super::*;

    /// ARK4(3)6L[2]SA as tabulated: each table's rows sum to c, the pair (and each table, with
    /// the couplings) meets the order conditions to 4, the embedding to 3.
    #[test]
    fn ark_tables_satisfy_the_order_conditions() {
        let (ae, ai, b, d, c) = (ARK_AE, ARK_AI, ARK_B, ARK_BHAT, ARK_C);
        let eps = 1e-10;
        for i in 0..6 {
            assert!((ae[i].iter().sum::<f64>() - c[i]).abs() < eps, "explicit row {i}");
            assert!((ai[i].iter().sum::<f64>() - c[i]).abs() < eps, "implicit row {i}");
        }
        let dot = |w: &[f64; 6], v: &[f64; 6]| (0..6).map(|i| w[i] * v[i]).sum::<f64>();
        let mul = |a: &[[f64; 6]; 6], v: &[f64; 6]| -> [f64; 6] { std::array::from_fn(|i| dot(&a[i], v)) };
        let c2: [f64; 6] = std::array::from_fn(|i| c[i] * c[i]);
        let c3: [f64; 6] = std::array::from_fn(|i| c2[i] * c[i]);
        for (w, order) in [(&b, 4), (&d, 3)] {
            assert!((w.iter().sum::<f64>() - 1.0).abs() < eps);
            assert!((dot(w, &c) - 0.5).abs() < eps);
            if order < 3 {
                continue;
            }
            assert!((dot(w, &c2) - 1.0 / 3.0).abs() < eps);
            for x in [&ae, &ai] {
                assert!((dot(w, &mul(x, &c)) - 1.0 / 6.0).abs() < eps);
            }
            if order < 4 {
                continue;
            }
            assert!((dot(w, &c3) - 0.25).abs() < eps);
            for x in [&ae, &ai] {
                let xc = mul(x, &c);
                let cxc: [f64; 6] = std::array::from_fn(|i| c[i] * xc[i]);
                assert!((dot(w, &cxc) - 0.125).abs() < eps);
                assert!((dot(w, &mul(x, &c2)) - 1.0 / 12.0).abs() < eps);
                for y in [&ae, &ai] {
                    assert!((dot(w, &mul(x, &mul(y, &c))) - 1.0 / 24.0).abs() < eps);
                }
            }
        }
        // The embedding is a different (order-3) method, not the main one again.
        assert!((dot(&d, &c3) - 0.25).abs() > 1e-6);
    }
}
