//! Rotor/catcher contact laws: the Hunt–Crossley normal force of Eq. 2 and the friction states
//! of Eq. 3 with the rolling (no-slip) condition.
//!
//! Eq. 2 as extracted reads `K_c s^n (1.5 α s + 1)`. Hunt and Crossley's law, which the paper
//! cites as the "modified Hertzian" contact, multiplies the elastic force by `1 + 1.5 α ṡ`:
//! α in s/m (0.08–0.2 for steel) only makes sense against a penetration *rate*. We implement
//! `F_n = K_c s^n (1 + 1.5 α ṡ)` and clamp it at zero: a contact pushes, it never pulls, even
//! when the separation rate is large enough to make the bracket negative.
//!
//! Which friction state applies (slip in either direction, or rolling) is a discrete mode of the
//! hybrid system: [`crate::model::flywheel`] holds it and the integrator switches it at located
//! events, never inside a right-hand-side evaluation.

/// Hunt–Crossley normal force [N] for penetration `s_m` and penetration rate `s_dot_m_s`, and
/// its elastic part (the force at zero rate). Penetrations ≤ 0 give zero force.
#[inline]
pub fn hunt_crossley_force_n(
    stiffness_n_per_m_pow: f64,
    exponent: f64,
    alpha_s_per_m: f64,
    s_m: f64,
    s_dot_m_s: f64,
) -> (f64, f64) {
    if s_m <= 0.0 {
        return (0.0, 0.0);
    }
    let elastic = stiffness_n_per_m_pow * crate::model::pow_positive(s_m, exponent);
    ((elastic * (1.0 + 1.5 * alpha_s_per_m * s_dot_m_s)).max(0.0), elastic)
}

/// Penetration [m] at which a static load `force_n` is carried by the elastic law.
pub fn static_penetration_m(stiffness_n_per_m_pow: f64, exponent: f64, force_n: f64) -> f64 {
    (force_n / stiffness_n_per_m_pow).powf(1.0 / exponent)
}

/// Elastic energy stored in the contact at penetration `s_m` [J]: ∫ K s^n ds.
#[inline]
pub fn hertz_energy_j(stiffness_n_per_m_pow: f64, exponent: f64, s_m: f64) -> f64 {
    if s_m <= 0.0 {
        0.0
    } else {
        stiffness_n_per_m_pow * s_m.powf(exponent + 1.0) / (exponent + 1.0)
    }
}

/// Palmgren's steel line-contact stiffness for a contact of length `length_m`, in SI units
/// for the exponent 10/9: from δ[mm] = 3.84e-5 Q[N]^0.9 / l[mm]^0.8 (Harris & Kotzalas,
/// *Rolling Bearing Analysis*, Eq. for line contact), Q = K δ^(10/9).
pub fn palmgren_line_contact_stiffness(length_m: f64) -> f64 {
    let l_mm = length_m * 1e3;
    let k_mm = (l_mm.powf(0.8) / 3.84e-5).powf(1.0 / 0.9); // N / mm^(10/9)
    k_mm * 1e3_f64.powf(10.0 / 9.0)
}

/// Friction state of one contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Friction {
    /// Sliding with the relative velocity positive (+1) or negative (−1): the friction force is
    /// `μd F_n` opposing it (Eq. 3).
    Slip(i8),
    /// Rolling: the tangential force is whatever keeps the relative tangential acceleration at
    /// zero, while it stays within `μs F_n`.
    #[default]
    Stick,
}

impl Friction {
    /// The slip state for a relative velocity, ignoring its size.
    pub fn slip_for(v_rel: f64) -> Self {
        if v_rel >= 0.0 {
            Friction::Slip(1)
        } else {
            Friction::Slip(-1)
        }
    }
}
