//! Active-magnetic-bearing (AMB) actuator physics: the force of a differential
//! electromagnet pair with a flux-saturation cap, its linearisation (current and
//! position stiffness), the gap-dependent coil inductance, and the coil driven by
//! a unidirectional current-mode amplifier with its failure modes.
//!
//! Everything here is a pure function of plain structs, and the per-step
//! functions neither allocate nor fail: bad inputs are clamped, never turned
//! into NaN/inf.
//!
//! Left to others: the position controller (which computes the control current),
//! rotor dynamics and catcher-bearing contact, sensors, the fault scheduler that
//! picks an [`AmplifierMode`], eddy currents and hysteresis, the motional
//! back-EMF `i·dL/dt` of a moving rotor, and cross-coupling between the axes.
//!
//! Model choices, all the textbook ones (Schweitzer & Maslen, *Magnetic
//! Bearings*, ch. 2–3): iron has infinite permeability below
//! `saturation_flux_density_t`, so each electromagnet is one magnetic loop
//! through two equal air gaps in series, `B = μ0·N·i / (2·g)`; above the knee
//! the flux density is capped at B_sat (a hard cap keeps the linearisation
//! at the operating point exact and the force continuous). A radial pole
//! pair's force is reduced by `cos α`; the gap along the pole axis is taken
//! as `g0 ∓ x`, the usual simplification.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use thiserror::Error;

/// Vacuum permeability \[H/m\]. The classical 4π·1e-7; the 2019 SI value differs
/// by 5.5e-10 relative, far below every other uncertainty here.
pub const MU0_H_PER_M: f64 = 4.0e-7 * PI;

/// Smallest air gap the force and inductance laws ever see, as a fraction of
/// the nominal gap. The catcher bearing stops the rotor long before contact;
/// this is only a guard so a rotor state past the pole face (x ≥ g0) still
/// yields finite numbers. 2 % of 0.508 mm ≈ 10 µm.
pub const MIN_GAP_FRACTION: f64 = 0.02;

/// Smallest inductance used in the coil update \[H\]: only matters for a
/// leakage-free coil at an infinite gap, where `L → 0` would divide by zero.
const MIN_INDUCTANCE_H: f64 = 1.0e-9;

/// One bearing axis: a pair of opposing electromagnets (the + and − magnet),
/// each with its own unidirectional amplifier.
///
/// Defaults are given for the radial axis (two identical bearings, top and
/// bottom, both using [`AmbParams::radial`]) and the axial thrust bearing.
/// Sizing targets: radial ≥ 1.5 × 444.82 N (paper Case IV side load, taken
/// by a *single* bearing to be safe), axial ≥ 2 × 311 N rotor weight (31.75 kg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmbAxisParams {
    /// Nominal air gap per pole at the centred rotor \[m\]. Default radial and
    /// axial 0.508e-3 (0.020 in, paper Table 3; the paper gives only the
    /// radial value, the axial bearing is assumed to use the same gap).
    pub nominal_gap_m: f64,
    /// Area of ONE pole face \[m²\] (each electromagnet has two poles in its
    /// magnetic loop). Default radial 1.2e-3 (20 mm pole width × 60 mm stack,
    /// fits 8 poles on a ~100 mm journal), axial 1.5e-3 (an annulus of ~40 mm
    /// mean radius and 6 mm width on the thrust disk). Chosen so the force at
    /// max current and ~1 T clears the load targets with margin.
    pub pole_face_area_m2: f64,
    /// Turns of one electromagnet's winding (both poles of its loop in
    /// series) \[-\]. Default 100 for both: with 8 A gives 800 A-turns,
    /// i.e. B ≈ 0.99 T at nominal gap, just below the 1.2 T knee.
    pub turns_per_coil: u32,
    /// Angle between a pole's axis and the bearing axis \[rad\]. Default radial
    /// π/8 = 22.5° (8-pole heteropolar: the two poles of a horseshoe sit at
    /// ±22.5° from the axis), axial 0. The force is reduced by cos α.
    pub pole_angle_rad: f64,
    /// Bias current in both coils of the pair \[A\]. Default 4.0 for both: half
    /// of max current, the usual choice that gives symmetric control range
    /// (i_c up to ±i_b) and B_bias ≈ 0.49 T ≈ B_sat/2 for the best force slew.
    pub bias_current_a: f64,
    /// Largest current one amplifier can drive into its coil \[A\]. Default 8.0
    /// for both: 1.3 mm² (AWG 16) copper at ~6 A/mm² peak, continuous duty
    /// only at bias.
    pub max_coil_current_a: f64,
    /// Coil resistance including leads, at operating temperature \[Ω\]. Default
    /// 0.4 for both: 100 turns × ~0.2 m mean turn = 20 m of 1.3 mm² copper
    /// (0.26 Ω at 20 °C, ~0.33 Ω at 80 °C) plus leads and connectors.
    pub coil_resistance_ohm: f64,
    /// Gap-independent part of the coil inductance (slot leakage, fringing,
    /// end turns) \[H\], added to μ0·N²·A/(2g). Default 1.0e-3 for both,
    /// ~5–7 % of the gap inductance, typical for a compact pole.
    pub leakage_inductance_h: f64,
    /// Amplifier DC-bus voltage; the output is limited to ±this \[V\]. Default
    /// 150 for both: a common PWM AMB amplifier rating; gives ~9.5 kA/s slew
    /// on the ~16 mH radial coil (full-swing power bandwidth ~380 Hz).
    pub supply_voltage_v: f64,
    /// Small-signal closed-loop current bandwidth of the amplifier at nominal
    /// gap \[Hz\] (first-order: reaches 63 % of a small step in 1/(2π f)).
    /// Default radial 2000, axial 1500 (larger coil, slower axial dynamics);
    /// both well under a 20 kHz PWM rate and well above the ~50 Hz unstable
    /// pole of the bearing and the 667 Hz spin frequency.
    pub current_loop_bandwidth_hz: f64,
    /// Iron flux density at which the force law caps B \[T\]. Default 1.2 for
    /// both: the practical knee of laminated silicon iron.
    pub saturation_flux_density_t: f64,
}

impl AmbAxisParams {
    /// Default radial bearing axis (used for both radial bearings and both
    /// radial axes of each).
    pub fn radial_default() -> Self {
        Self {
            nominal_gap_m: 0.508e-3,
            pole_face_area_m2: 1.2e-3,
            turns_per_coil: 100,
            pole_angle_rad: PI / 8.0,
            bias_current_a: 4.0,
            max_coil_current_a: 8.0,
            coil_resistance_ohm: 0.4,
            leakage_inductance_h: 1.0e-3,
            supply_voltage_v: 150.0,
            current_loop_bandwidth_hz: 2000.0,
            saturation_flux_density_t: 1.2,
        }
    }

    /// Default axial (thrust) bearing axis.
    pub fn axial_default() -> Self {
        Self {
            pole_face_area_m2: 1.5e-3,
            pole_angle_rad: 0.0,
            current_loop_bandwidth_hz: 1500.0,
            ..Self::radial_default()
        }
    }

    /// Checks every field; the error names the first offending field.
    pub fn validate(&self) -> Result<(), AmbParamError> {
        let bad = |field: &str, value: f64, reason: &'static str| {
            Err(AmbParamError { field: field.to_string(), value, reason })
        };
        let positive: [(&str, f64); 8] = [
            ("nominal_gap_m", self.nominal_gap_m),
            ("pole_face_area_m2", self.pole_face_area_m2),
            ("bias_current_a", self.bias_current_a),
            ("max_coil_current_a", self.max_coil_current_a),
            ("coil_resistance_ohm", self.coil_resistance_ohm),
            ("supply_voltage_v", self.supply_voltage_v),
            ("current_loop_bandwidth_hz", self.current_loop_bandwidth_hz),
            ("saturation_flux_density_t", self.saturation_flux_density_t),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(field, value, "must be finite and > 0");
            }
        }
        if self.turns_per_coil == 0 {
            return bad("turns_per_coil", 0.0, "must be > 0");
        }
        if !(self.leakage_inductance_h.is_finite() && self.leakage_inductance_h >= 0.0) {
            return bad("leakage_inductance_h", self.leakage_inductance_h, "must be finite and >= 0");
        }
        // cos α must stay positive or the pair pulls the wrong way.
        if !(self.pole_angle_rad.is_finite() && (0.0..PI / 2.0).contains(&self.pole_angle_rad)) {
            return bad("pole_angle_rad", self.pole_angle_rad, "must be in [0, π/2)");
        }
        if self.bias_current_a >= self.max_coil_current_a {
            return bad("bias_current_a", self.bias_current_a, "must be < max_coil_current_a");
        }
        // A saturated bias point makes the linearisation meaningless.
        if flux_density_unsaturated_t(self, self.bias_current_a, self.nominal_gap_m)
            >= self.saturation_flux_density_t
        {
            return bad(
                "bias_current_a",
                self.bias_current_a,
                "bias flux density at nominal gap reaches saturation_flux_density_t",
            );
        }
        // The amplifier must be able to hold max current against the coil
        // resistance, or the current loop can never settle there.
        if self.coil_resistance_ohm * self.max_coil_current_a >= self.supply_voltage_v {
            return bad(
                "supply_voltage_v",
                self.supply_voltage_v,
                "must exceed coil_resistance_ohm × max_coil_current_a",
            );
        }
        // The loop gain Kp = 2π f L0 − R must be positive: a bandwidth below
        // the coil's own R/(2πL) corner is not something a current loop does.
        if current_loop_gain_v_per_a(self) <= 0.0 {
            return bad(
                "current_loop_bandwidth_hz",
                self.current_loop_bandwidth_hz,
                "must exceed the coil's natural corner R/(2π L(g0))",
            );
        }
        Ok(())
    }
}

/// The rig's bearings: two identical radial bearings (top and bottom, each
/// with two orthogonal axes) and one axial thrust bearing. Missing tables take
/// their defaults; unknown keys are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmbParams {
    /// Every radial axis of both radial bearings. Default [`AmbAxisParams::radial_default`].
    #[serde(default = "AmbAxisParams::radial_default")]
    pub radial: AmbAxisParams,
    /// The axial thrust bearing. Default [`AmbAxisParams::axial_default`].
    #[serde(default = "AmbAxisParams::axial_default")]
    pub axial: AmbAxisParams,
}

impl AmbParams {
    /// Defaults sized for this rig (see [`AmbAxisParams`]).
    pub fn defaults() -> Self {
        Self { radial: AmbAxisParams::radial_default(), axial: AmbAxisParams::axial_default() }
    }

    /// Validates both axes; the error's field is prefixed `radial.` or `axial.`.
    pub fn validate(&self) -> Result<(), AmbParamError> {
        self.radial.validate().map_err(|e| e.prefixed("radial"))?;
        self.axial.validate().map_err(|e| e.prefixed("axial"))
    }
}

impl Default for AmbParams {
    fn default() -> Self {
        Self::defaults()
    }
}

/// A parameter failed validation.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid AMB parameter `{field}` = {value}: {reason}")]
pub struct AmbParamError {
    /// Offending field, e.g. `radial.bias_current_a`.
    pub field: String,
    /// Its value (turns converted to f64).
    pub value: f64,
    /// Which rule it broke.
    pub reason: &'static str,
}

impl AmbParamError {
    fn prefixed(mut self, axis: &str) -> Self {
        self.field = format!("{axis}.{}", self.field);
        self
    }
}

/// Linearised pair force at the centred rotor with zero control current:
/// `F ≈ k_i·i_c + k_x·x`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Linearised {
    /// ∂F/∂i_c \[N/A\], `4 k i_b / g0²`.
    pub current_stiffness_n_per_a: f64,
    /// ∂F/∂x \[N/m\], `4 k i_b² / g0³`; positive = destabilising (negative
    /// mechanical stiffness), which the position controller must overcome.
    pub position_stiffness_n_per_m: f64,
}

/// Smallest gap the laws use \[m\]: [`MIN_GAP_FRACTION`] of the nominal gap.
pub fn min_gap_m(p: &AmbAxisParams) -> f64 {
    MIN_GAP_FRACTION * p.nominal_gap_m
}

/// Force constant `k = μ0 N² A cos α / 4` \[N·m²/A²\]: one electromagnet pulls
/// with `k (i/g)²` while unsaturated.
pub fn force_constant_n_m2_per_a2(p: &AmbAxisParams) -> f64 {
    let n = f64::from(p.turns_per_coil);
    MU0_H_PER_M * n * n * p.pole_face_area_m2 * p.pole_angle_rad.cos() / 4.0
}

fn flux_density_unsaturated_t(p: &AmbAxisParams, current_a: f64, gap_m: f64) -> f64 {
    MU0_H_PER_M * f64::from(p.turns_per_coil) * current_a.abs() / (2.0 * gap_m)
}

/// Guards a gap: at least [`min_gap_m`]; NaN is treated as the minimum too
/// (the pessimistic choice for force). `f64::max` already maps NaN to the
/// other operand.
fn guarded_gap_m(p: &AmbAxisParams, gap_m: f64) -> f64 {
    gap_m.max(min_gap_m(p))
}

/// Air-gap flux density of one electromagnet \[T\], `μ0 N |i| / (2 g)` capped at
/// `saturation_flux_density_t`; the gap is guarded by [`min_gap_m`].
pub fn gap_flux_density_t(p: &AmbAxisParams, current_a: f64, gap_m: f64) -> f64 {
    flux_density_unsaturated_t(p, current_a, guarded_gap_m(p, gap_m)).min(p.saturation_flux_density_t)
}

/// Attraction of one electromagnet (two poles) toward the rotor \[N\], ≥ 0:
/// `2 · B² A / (2 μ0) · cos α` with B from [`gap_flux_density_t`]; equal to
/// `k (i/g)²` below saturation.
pub fn magnet_force_n(p: &AmbAxisParams, current_a: f64, gap_m: f64) -> f64 {
    let b = gap_flux_density_t(p, current_a, gap_m);
    b * b * p.pole_face_area_m2 * p.pole_angle_rad.cos() / MU0_H_PER_M
}

/// The most one saturated electromagnet can pull \[N\], `B_sat² A cos α / μ0`.
pub fn saturation_force_n(p: &AmbAxisParams) -> f64 {
    let b = p.saturation_flux_density_t;
    b * b * p.pole_face_area_m2 * p.pole_angle_rad.cos() / MU0_H_PER_M
}

/// Net force of a differential pair on the rotor \[N\], positive toward the +
/// magnet: `k (i+²/(g0−x)² − i−²/(g0+x)²)` with each magnet's flux capped at
/// B_sat and each gap at least [`min_gap_m`]. `x_m` is the rotor displacement
/// toward the + magnet. Finite for any finite currents and any x (including
/// x ≥ g0 and ±inf). Current sign does not matter (attraction goes as i²).
pub fn pair_force_n(p: &AmbAxisParams, i_plus_a: f64, i_minus_a: f64, x_m: f64) -> f64 {
    PairLaw::new(p).force_n(i_plus_a, i_minus_a, x_m)
}

/// [`pair_force_n`] with the axis's constants worked out once: the rig evaluates five pairs in
/// every right-hand-side evaluation, and the pole angle's cosine would be ten `cos` calls of
/// them. The same operations in the same order as
/// [`magnet_force_n`], so the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairLaw {
    nominal_gap_m: f64,
    min_gap_m: f64,
    /// μ0 N.
    mu0_turns: f64,
    saturation_flux_density_t: f64,
    pole_face_area_m2: f64,
    cos_pole: f64,
}

impl PairLaw {
    pub fn new(p: &AmbAxisParams) -> Self {
        Self {
            nominal_gap_m: p.nominal_gap_m,
            min_gap_m: min_gap_m(p),
            mu0_turns: MU0_H_PER_M * f64::from(p.turns_per_coil),
            saturation_flux_density_t: p.saturation_flux_density_t,
            pole_face_area_m2: p.pole_face_area_m2,
            cos_pole: p.pole_angle_rad.cos(),
        }
    }

    fn magnet_n(&self, current_a: f64, gap_m: f64) -> f64 {
        let g = gap_m.max(self.min_gap_m);
        let b = (self.mu0_turns * current_a.abs() / (2.0 * g)).min(self.saturation_flux_density_t);
        b * b * self.pole_face_area_m2 * self.cos_pole / MU0_H_PER_M
    }

    /// See [`pair_force_n`].
    pub fn force_n(&self, i_plus_a: f64, i_minus_a: f64, x_m: f64) -> f64 {
        self.magnet_n(i_plus_a, self.nominal_gap_m - x_m) - self.magnet_n(i_minus_a, self.nominal_gap_m + x_m)
    }

    /// One magnet's (∂F/∂i, ∂F/∂g) at a current and gap: zero where the flux is capped at
    /// saturation or the gap at its minimum (the law is flat there).
    fn magnet_slopes(&self, current_a: f64, gap_m: f64) -> (f64, f64) {
        let i = current_a.abs();
        let b = self.mu0_turns * i / (2.0 * gap_m);
        if gap_m < self.min_gap_m || b >= self.saturation_flux_density_t {
            return (0.0, 0.0);
        }
        let scale = 2.0 * b * self.pole_face_area_m2 * self.cos_pole / MU0_H_PER_M;
        let db_di = self.mu0_turns / (2.0 * gap_m) * current_a.signum();
        let db_dg = -b / gap_m;
        (scale * db_di, scale * db_dg)
    }

    /// The exact slopes of [`PairLaw::force_n`] at a point, for a linear model about it.
    pub fn slopes(&self, i_plus_a: f64, i_minus_a: f64, x_m: f64) -> PairSlopes {
        let (dp_di, dp_dg) = self.magnet_slopes(i_plus_a, self.nominal_gap_m - x_m);
        let (dm_di, dm_dg) = self.magnet_slopes(i_minus_a, self.nominal_gap_m + x_m);
        PairSlopes { d_i_plus: dp_di, d_i_minus: -dm_di, d_x: -dp_dg - dm_dg }
    }
}

/// The slopes of a pair's force at a point: ∂F/∂i₊, ∂F/∂i₋ [N/A] and ∂F/∂x [N/m] (positive:
/// destabilising).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSlopes {
    pub d_i_plus: f64,
    pub d_i_minus: f64,
    pub d_x: f64,
}

impl PairSlopes {
    /// ∂F/∂i_c for a differential control current (i₊ = i_b + i_c, i₋ = i_b − i_c) [N/A].
    pub fn control_gain_n_per_a(&self) -> f64 {
        self.d_i_plus - self.d_i_minus
    }
}

/// Current and position stiffness at x = 0, i_c = 0 (see [`Linearised`]).
/// Exact derivatives of [`pair_force_n`] there because validation keeps the
/// bias flux below saturation.
pub fn linearised(p: &AmbAxisParams) -> Linearised {
    let k = force_constant_n_m2_per_a2(p);
    let g0 = p.nominal_gap_m;
    let ib = p.bias_current_a;
    Linearised {
        current_stiffness_n_per_a: 4.0 * k * ib / (g0 * g0),
        position_stiffness_n_per_m: 4.0 * k * ib * ib / (g0 * g0 * g0),
    }
}

/// Force of the pair with the + coil at max current and the − coil off, rotor
/// centred \[N\]: the most the axis can push (what max control current buys).
pub fn load_capacity_n(p: &AmbAxisParams) -> f64 {
    pair_force_n(p, p.max_coil_current_a, 0.0, 0.0)
}

/// Coil currents of a pair, `(i_b + i_c, i_b − i_c)`, each clamped to
/// `[0, max_current_a]` because each amplifier is unidirectional. A NaN input
/// gives 0 A (the safe current), never NaN.
pub fn axis_currents(bias_a: f64, control_a: f64, max_current_a: f64) -> (f64, f64) {
    (
        clamp_or_zero(bias_a + control_a, 0.0, max_current_a),
        clamp_or_zero(bias_a - control_a, 0.0, max_current_a),
    )
}

/// Clamp that maps NaN to 0 (the safe current/voltage) instead of passing it on.
fn clamp_or_zero(v: f64, lo: f64, hi: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v.max(lo).min(hi)
    }
}

/// Inductance of one electromagnet's coil at air gap `gap_m` \[H\]:
/// `μ0 N² A / (2 g) + leakage`, gap guarded by [`min_gap_m`]. Saturation of
/// the iron (which would lower the incremental inductance) is not modelled.
pub fn coil_inductance_h(p: &AmbAxisParams, gap_m: f64) -> f64 {
    let n = f64::from(p.turns_per_coil);
    MU0_H_PER_M * n * n * p.pole_face_area_m2 / (2.0 * guarded_gap_m(p, gap_m)) + p.leakage_inductance_h
}

/// Proportional gain of the current loop \[V/A\], `Kp = 2π f_bw L(g0) − R`.
///
/// The amplifier is a PI loop whose integral term cancels the coil's R/L
/// pole; without windup that equals `V = Kp (i_ref − i) + R i_ref`, which is
/// what is modelled (stateless, and immune to windup during voltage
/// saturation). The closed loop is then exactly first order,
/// `L di/dt = (Kp + R)(i_ref − i)`, with bandwidth f_bw at the nominal gap;
/// at other gaps the bandwidth moves with L(g) as in the real hardware.
pub fn current_loop_gain_v_per_a(p: &AmbAxisParams) -> f64 {
    2.0 * PI * p.current_loop_bandwidth_hz * coil_inductance_h(p, p.nominal_gap_m) - p.coil_resistance_ohm
}

/// The coil current, the only state of a coil + amplifier.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CoilState {
    /// Current in the coil \[A\], within \[0, max_coil_current_a\].
    pub current_a: f64,
}

/// What the amplifier driving one coil is doing.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum AmplifierMode {
    /// Healthy: the current loop tracks the reference (clamped to
    /// \[0, max\]), output limited to ±supply.
    #[default]
    Normal,
    /// Protection trip: output bridge disabled and the coil energy dumped
    /// (into the bus / a brake resistor) far faster than any step; the
    /// current is forced to zero at once.
    Tripped,
    /// Supply lost: the bridge freewheels the coil (0 V across it), so the
    /// current decays with the coil's own time constant L(g)/R.
    PowerLoss,
    /// Output stage stuck at a fixed voltage, clamped to ±supply (the bridge
    /// cannot exceed its bus); the reference is ignored. Current rises or
    /// falls with time constant L/R toward V/R, stopping at 0 (the
    /// unidirectional bridge's diodes block) and at max current (the
    /// hardware over-current limit; tripping on it is the fault layer's job).
    Stuck {
        /// Stuck output voltage \[V\].
        voltage_v: f64,
    },
}

/// Voltage the amplifier puts across the coil right now \[V\] (for telemetry
/// and power bookkeeping). `Tripped` reports 0 V, as the bridge is off.
pub fn amplifier_voltage_v(p: &AmbAxisParams, current_a: f64, reference_a: f64, mode: AmplifierMode) -> f64 {
    let vs = p.supply_voltage_v;
    match mode {
        AmplifierMode::Normal => {
            let i_ref = clamp_or_zero(reference_a, 0.0, p.max_coil_current_a);
            let kp = current_loop_gain_v_per_a(p);
            clamp_or_zero(kp * (i_ref - current_a) + p.coil_resistance_ohm * i_ref, -vs, vs)
        }
        AmplifierMode::Tripped | AmplifierMode::PowerLoss => 0.0,
        AmplifierMode::Stuck { voltage_v } => clamp_or_zero(voltage_v, -vs, vs),
    }
}

/// `i(t)` of `di/dt = rate (i_inf − i)` from `i0`, exact. `exp_m1` keeps small
/// increments accurate when `i_inf` is far away (e.g. V/R = 375 A).
fn first_order(i0: f64, i_inf: f64, rate_per_s: f64, t_s: f64) -> f64 {
    i0 - (i_inf - i0) * (-rate_per_s * t_s).exp_m1()
}

/// Advances one coil's current by `dt_s` with its amplifier in `mode`, for a
/// reference and a gap (this coil's own air gap, e.g. `g0 − x` for the +
/// magnet) held constant over the step.
///
/// The update is the exact solution of the piecewise-linear ODE
/// `L(g) di/dt = V − R i`: in `Normal` it is at most a voltage-saturated
/// exponential segment up to the saturation boundary, then the linear loop's
/// exponential (which never re-saturates, because it approaches the
/// reference monotonically). So any dt is stable and non-overshooting, and
/// one 1 ms step gives the same answer as a thousand 1 µs steps. A
/// non-positive or NaN `dt_s` leaves the state unchanged; the current always
/// ends within \[0, max_coil_current_a\].
pub fn step_coil(
    p: &AmbAxisParams,
    state: &mut CoilState,
    reference_a: f64,
    gap_m: f64,
    dt_s: f64,
    mode: AmplifierMode,
) {
    let i_max = p.max_coil_current_a;
    let i0 = clamp_or_zero(state.current_a, 0.0, i_max);
    if dt_s.is_nan() || dt_s <= 0.0 {
        state.current_a = i0;
        return;
    }
    let r = p.coil_resistance_ohm;
    let l = coil_inductance_h(p, gap_m).max(MIN_INDUCTANCE_H);
    let rate_rl = r / l;
    let i = match mode {
        AmplifierMode::Tripped => 0.0,
        AmplifierMode::PowerLoss => i0 * (-rate_rl * dt_s).exp(),
        AmplifierMode::Stuck { voltage_v } => {
            let v = clamp_or_zero(voltage_v, -p.supply_voltage_v, p.supply_voltage_v);
            // Monotone trajectory, so clamping the end point is exact: once it
            // hits 0 or max it would stay there.
            first_order(i0, v / r, rate_rl, dt_s)
        }
        AmplifierMode::Normal => step_normal(p, i0, clamp_or_zero(reference_a, 0.0, i_max), l, dt_s),
    };
    state.current_a = clamp_or_zero(i, 0.0, i_max);
}

/// Exact `Normal`-mode update; see [`step_coil`].
fn step_normal(p: &AmbAxisParams, i0: f64, i_ref: f64, l_h: f64, dt_s: f64) -> f64 {
    let r = p.coil_resistance_ohm;
    let vs = p.supply_voltage_v;
    let kp = current_loop_gain_v_per_a(p);
    // Commanded voltage u(i) = (Kp + R) i_ref − Kp i falls with i; it exceeds
    // +Vs below i_hi and −Vs above i_lo. Validation (R i_max < Vs) puts
    // i_hi < i_ref < Vs/R and i_lo > 0 > −Vs/R, so the logs below are of
    // ratios > 1 and never divide by zero.
    let i_hi = ((kp + r) * i_ref - vs) / kp;
    let i_lo = ((kp + r) * i_ref + vs) / kp;
    let mut i = i0;
    let mut t = dt_s;
    if i < i_hi || i > i_lo {
        let (v, i_edge) = if i < i_hi { (vs, i_hi) } else { (-vs, i_lo) };
        let i_inf = v / r;
        let rate = r / l_h;
        let t_edge = ((i - i_inf) / (i_edge - i_inf)).ln() / rate;
        if t_edge >= t {
            return first_order(i, i_inf, rate, t);
        }
        i = i_edge;
        t -= t_edge;
    }
    first_order(i, i_ref, (kp + r) / l_h, t)
}
