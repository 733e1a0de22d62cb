//! The network's parameters: geometry, materials, convection and how heat and heat mass are
//! shared among the nodes, with their range checks, and the radii they give.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use thiserror::Error;

/// Viscosity-temperature coefficient of an ISO VG 32 mineral oil (VI ~ 100): 32 cSt at 40 C and
/// ~5.4 cSt at 100 C give `ln(32/5.4)/60 = 0.0297 /C` (ISO 3448 grade, typical turbine-oil
/// data sheets). Between 20 and 40 C the local slope is steeper (~0.045 /C), so this secant
/// under-predicts thinning near the 27 C start.
pub const ISO_VG32_VISCOSITY_BETA_PER_C: f64 = 0.03;

/// Everything that can go wrong; nothing here panics on bad input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ThermalError {
    /// A parameter is out of range; `field` is the serde name of the offending field.
    #[error("invalid thermal parameter `{field}` = {value}: {reason}")]
    InvalidParameter { field: &'static str, value: f64, reason: &'static str },
    /// A call argument is unusable (non-finite temperature or heat input).
    #[error("invalid input `{what}` = {value}")]
    InvalidInput { what: &'static str, value: f64 },
    /// The steady-state iteration did not converge.
    #[error("steady state not converged after {iterations} iterations (last change {change_k} K)")]
    NotConverged { iterations: usize, change_k: f64 },
}

/// Which thick-ring solution Eqs. 18-19 use (see `docs/thermal.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RingExpansionModel {
    /// Traction-free faces, free ends (plane stress / generalized plane strain): `u = xi r T_bar`.
    FreeEnds,
    /// Plane strain with zero axial strain: `u = (1 + nu) xi r T_bar`, the equations as printed.
    AxiallyRestrained,
}

/// How a solid ring spanning two nodes gives its heat mass to them (see `docs/thermal.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RingLumping {
    /// Split onto both face nodes by the linear shape functions (default). Against a fine
    /// radial conduction solution of the inner ring heated at its bore by 2 kW for 0.5 s
    /// (exact: bore +121 K, raceway +73 K) it gives +111 / +66 K.
    FaceShapeFunctions,
    /// Whole inner ring on `T_i`, whole outer ring on `T_e`; the film nodes keep only grease. The
    /// paper's assumption (a), "lumped heat mass elements", and the bundled config's choice; for
    /// the same check it gives a nearly uniform ring (+88 / +87 K).
    WholeBody,
}

/// How the damper journal (the thick sleeve from the outer race OD `r_o` to `r_j`) gives its heat
/// mass to the network (see `docs/thermal.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JournalLumping {
    /// The whole journal on its own node `T_j`, behind `R_j` (default). Its 7.5-mm steel wall
    /// (r_o = 17.5 mm to r_j = 25 mm) has a diffusion time `(r_j - r_o)^2 / alpha` of ~4 s; in a
    /// 0.5-s drop heat reaches ~2.6 mm into it, so only part of its mass can follow `r_o`.
    WholeBody,

    /// Split onto `T_e` and `T_j` by the linear shape functions, like the thin rings; it puts
    /// 47 % of the journal 0.027 K/W from `T_Le`.
    FaceShapeFunctions,
}

/// Inputs of one catcher-bearing thermal network, SI units (unit in every name). The fields marked
/// `serde(skip)` are the geometry the network shares with the bearing and the damper: in the rig
/// config they come from `[bearing.geometry]` and `[sfd]` (one value, one place), filled in by
/// [`crate::model::params::thermal_params`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalParams {
    // --- bearing geometry ---
    /// Bore diameter (m); 0.017 (Table 2). `r_s` is half of it (the rotor is taken at the bore
    /// radius; the 0.254-mm rub clearance is negligible thermally).
    #[serde(skip)]
    pub bore_diameter_m: f64,
    /// Outside diameter (m); 0.035 (Table 2). `r_o` is half of it.
    #[serde(skip)]
    pub outside_diameter_m: f64,
    /// Width of one row (m); 0.010 (Table 2). `w_i = w_e = rows * this`.
    #[serde(skip)]
    pub width_per_row_m: f64,
    /// Rows lumped into each node (-); 2 (Table 2, DB duplex pair).
    #[serde(skip)]
    pub rows: u32,
    /// Balls per row (-); 16 (Table 2).
    #[serde(skip)]
    pub balls_per_row: u32,
    /// Ball diameter (m); 3.969e-3 (5/32 in, the project's choice for this 17x35x10 bearing).
    #[serde(skip)]
    pub ball_diameter_m: f64,
    /// Pitch diameter (m); 0.026 (project choice, the mean of bore and OD). Raceway radii:
    /// `r_i = d_m/2 - r_b`, `r_e = d_m/2 + r_b` (groove bottoms).
    #[serde(skip)]
    pub pitch_diameter_m: f64,
    /// `L_s` (m), inner-race (pair) centre to the rotor end; 0.020: half the pair width (10 mm)
    /// plus a 10-mm stub beyond the outboard face (nut / sensor target). Not in the paper.
    pub rotor_end_length_m: f64,
    // --- damper and housing geometry ---
    /// Damper journal radius `r_j` (m); 0.025 (Table 2, read as `sfd.journal_radius_m` explains).
    #[serde(skip)]
    pub journal_radius_m: f64,
    /// Damper journal axial length `L_j` (m); 0.025 (Table 2).
    #[serde(skip)]
    pub journal_length_m: f64,
    /// Damper radial clearance `c_sf` (m); 0.127e-3 (Table 2). Housing bore `r_hi = r_j + c_sf`.
    #[serde(skip)]
    pub damper_clearance_m: f64,
    /// Housing outer radius `r_h` (m); 0.045: a 20-mm wall around the 50-mm damper bore (not in
    /// the paper; only the damper-housing ring is lumped, not the machine frame).
    pub housing_outer_radius_m: f64,
    /// Housing axial length `L_h` (m); 0.035: the 25-mm journal plus 5-mm o-ring lands each
    /// side (not in the paper).
    pub housing_length_m: f64,
    // --- conductivities ---
    /// Race conductivity `k_i = k_e` (W/m K); 46 (AISI 52100 at ~40 C).
    pub race_conductivity_w_per_m_k: f64,
    /// Ball conductivity `k_b` (W/m K); 30 (hot-pressed Si3N4, 25-35 in vendor data).
    pub ball_conductivity_w_per_m_k: f64,
    /// Bearing lubricant conductivity `k_l` (W/m K); 0.15 (mineral-oil grease).
    pub lubricant_conductivity_w_per_m_k: f64,
    /// Rotor conductivity `k_s` (W/m K); 45 (alloy steel such as AISI 4340, 44.5).
    pub rotor_conductivity_w_per_m_k: f64,
    /// Journal sleeve conductivity `k_j` (W/m K); 45 (alloy steel).
    pub journal_conductivity_w_per_m_k: f64,
    /// Damper oil conductivity `k_sf` (W/m K); 0.13 (ISO VG 32 mineral oil at 40 C).
    pub damper_oil_conductivity_w_per_m_k: f64,
    /// Housing conductivity `k_h` (W/m K); 50 (carbon steel AISI 1018/1045; steel rather than
    /// aluminium so journal and housing expand alike and the 0.127-mm film stays put).
    pub housing_conductivity_w_per_m_k: f64,
    // --- densities ---
    /// Race density (kg/m^3); 7800 (Table 2).
    pub race_density_kg_per_m3: f64,
    /// Ball density (kg/m^3); 3200 (Table 2, ceramic).
    #[serde(skip)]
    pub ball_density_kg_per_m3: f64,
    /// Rotor density (kg/m^3); 7850 (steel).
    pub rotor_density_kg_per_m3: f64,
    /// Journal density (kg/m^3); 7850 (steel).
    pub journal_density_kg_per_m3: f64,
    /// Housing density (kg/m^3); 7850 (steel).
    pub housing_density_kg_per_m3: f64,
    /// Grease density (kg/m^3); 900 (lithium/mineral grease).
    pub lubricant_density_kg_per_m3: f64,
    /// Damper oil density (kg/m^3); 870 (ISO VG 32 at 40 C).
    pub damper_oil_density_kg_per_m3: f64,
    // --- specific heats ---
    /// Race specific heat (J/kg K); 475 (AISI 52100).
    pub race_specific_heat_j_per_kg_k: f64,
    /// Ball specific heat (J/kg K); 700 (Si3N4, 680-800 at 20-100 C).
    pub ball_specific_heat_j_per_kg_k: f64,
    /// Rotor specific heat (J/kg K); 475 (alloy steel).
    pub rotor_specific_heat_j_per_kg_k: f64,
    /// Journal specific heat (J/kg K); 475 (alloy steel).
    pub journal_specific_heat_j_per_kg_k: f64,
    /// Housing specific heat (J/kg K); 486 (carbon steel).
    pub housing_specific_heat_j_per_kg_k: f64,
    /// Grease specific heat (J/kg K); 1900 (mineral base oil, 1800-2000).
    pub lubricant_specific_heat_j_per_kg_k: f64,
    /// Damper oil specific heat (J/kg K); 1900 (mineral oil at 40 C).
    pub damper_oil_specific_heat_j_per_kg_k: f64,
    /// Fraction of the free space between the rings (less the balls) filled with grease (-);
    /// 0.30 (usual initial fill of 25-35 % for high-speed greased bearings).
    pub grease_fill_fraction: f64,
    /// Heat-mass lumping of the inner and outer race rings; `face_shape_functions` here, the
    /// bundled config's `whole_body` (config/rig.toml `[thermal]` says why).
    pub ring_lumping: RingLumping,
    /// Heat-mass lumping of the damper journal; `whole_body` (on `T_j`).
    pub journal_lumping: JournalLumping,
    // --- convection ---
    /// `h` at a 1-K rise (W/m^2 K): `h = this * |dT / 1 K|^exponent`; 23 (paper, after Harris).
    pub convection_coefficient_w_per_m2_k: f64,
    /// Exponent of the free-convection law (-); 0.25 (laminar free convection). 0 gives a fixed
    /// `h`. Must lie in [0, 0.5] (the steady solver's contraction relies on it; 1/3 is turbulent).
    pub convection_exponent: f64,
    // --- heat-source placement ---
    /// Share of the rub power entering the rotor node (-); 0.5 (paper assumption b), the rest
    /// enters the inner race.
    pub rub_heat_rotor_fraction: f64,
    /// Share of the drag power entering the inner film node (-); 0.5 (even split between the
    /// inner and outer contacts), the rest enters the outer film node. Applies to what the ball
    /// does not take (`drag_heat_ball_fraction`).
    pub drag_heat_inner_fraction: f64,
    /// Share of the drag power entering the ball node directly (-); 0.39: the contact heat is
    /// generated at the ball/raceway interface and, at the contacts' high Peclet number (~400),
    /// divides between the two bodies by their effusivities `sqrt(k rho c)` (Blok's partition):
    /// Si3N4 8.2e3 against AISI 52100 13.1e3 W s^0.5/m^2 K gives 8.2 / 21.3 = 0.39 to the ball.
    pub drag_heat_ball_fraction: f64,
    // --- thermal growth ---
    /// Race (and journal) expansion coefficient `xi_i = xi_e` (1/K); 12.5e-6 (AISI 52100).
    pub race_expansion_per_k: f64,
    /// Ball expansion coefficient `xi_b` (1/K); 3.2e-6 (Si3N4).
    pub ball_expansion_per_k: f64,
    /// Race Poisson's ratio `nu` (-); 0.3 (Table 2); used only by `AxiallyRestrained`.
    #[serde(skip)]
    pub race_poisson_ratio: f64,
    /// Thick-ring solution for Eqs. 18-19; `free_ends` (see `docs/thermal.md`).
    pub ring_expansion_model: RingExpansionModel,
    /// Damper-oil viscosity coefficient `beta` (1/C) for `mu = mu_i exp(-beta dT)`; 0.03
    /// ([`ISO_VG32_VISCOSITY_BETA_PER_C`]).
    pub damper_oil_viscosity_beta_per_c: f64,
}

impl ThermalParams {
    /// Table 2 plus the documented choices for everything the paper omits.
    pub fn paper_default() -> Self {
        Self {
            bore_diameter_m: 0.017,
            outside_diameter_m: 0.035,
            width_per_row_m: 0.010,
            rows: 2,
            balls_per_row: 16,
            ball_diameter_m: 3.969e-3,
            pitch_diameter_m: 0.026,
            rotor_end_length_m: 0.020,
            journal_radius_m: 0.025,
            journal_length_m: 0.025,
            damper_clearance_m: 0.127e-3,
            housing_outer_radius_m: 0.045,
            housing_length_m: 0.035,
            race_conductivity_w_per_m_k: 46.0,
            ball_conductivity_w_per_m_k: 30.0,
            lubricant_conductivity_w_per_m_k: 0.15,
            rotor_conductivity_w_per_m_k: 45.0,
            journal_conductivity_w_per_m_k: 45.0,
            damper_oil_conductivity_w_per_m_k: 0.13,
            housing_conductivity_w_per_m_k: 50.0,
            race_density_kg_per_m3: 7800.0,
            ball_density_kg_per_m3: 3200.0,
            rotor_density_kg_per_m3: 7850.0,
            journal_density_kg_per_m3: 7850.0,
            housing_density_kg_per_m3: 7850.0,
            lubricant_density_kg_per_m3: 900.0,
            damper_oil_density_kg_per_m3: 870.0,
            race_specific_heat_j_per_kg_k: 475.0,
            ball_specific_heat_j_per_kg_k: 700.0,
            rotor_specific_heat_j_per_kg_k: 475.0,
            journal_specific_heat_j_per_kg_k: 475.0,
            housing_specific_heat_j_per_kg_k: 486.0,
            lubricant_specific_heat_j_per_kg_k: 1900.0,
            damper_oil_specific_heat_j_per_kg_k: 1900.0,
            grease_fill_fraction: 0.30,
            ring_lumping: RingLumping::FaceShapeFunctions,
            journal_lumping: JournalLumping::WholeBody,
            convection_coefficient_w_per_m2_k: 23.0,
            convection_exponent: 0.25,
            rub_heat_rotor_fraction: 0.5,
            drag_heat_inner_fraction: 0.5,
            drag_heat_ball_fraction: 0.39,
            race_expansion_per_k: 12.5e-6,
            ball_expansion_per_k: 3.2e-6,
            race_poisson_ratio: 0.3,
            ring_expansion_model: RingExpansionModel::FreeEnds,
            damper_oil_viscosity_beta_per_c: ISO_VG32_VISCOSITY_BETA_PER_C,
        }
    }

    /// Radii and lumped widths derived from the parameters (no validation).
    pub fn geometry(&self) -> Geometry {
        let r_b = 0.5 * self.ball_diameter_m;
        let r_m = 0.5 * self.pitch_diameter_m;
        Geometry {
            r_s_m: 0.5 * self.bore_diameter_m,
            r_i_m: r_m - r_b,
            r_pitch_m: r_m,
            r_e_m: r_m + r_b,
            r_o_m: 0.5 * self.outside_diameter_m,
            r_j_m: self.journal_radius_m,
            r_hi_m: self.journal_radius_m + self.damper_clearance_m,
            r_h_m: self.housing_outer_radius_m,
            r_b_m: r_b,
            width_m: f64::from(self.rows) * self.width_per_row_m,
            balls: f64::from(self.rows) * f64::from(self.balls_per_row),
        }
    }

    /// Checks ranges and geometric consistency; the error names the offending field.
    pub fn validate(&self) -> Result<(), ThermalError> {
        fn bad(field: &'static str, value: f64, reason: &'static str) -> ThermalError {
            ThermalError::InvalidParameter { field, value, reason }
        }
        let positive: [(&'static str, f64); 35] = [
            ("bore_diameter_m", self.bore_diameter_m),
            ("outside_diameter_m", self.outside_diameter_m),
            ("width_per_row_m", self.width_per_row_m),
            ("ball_diameter_m", self.ball_diameter_m),
            ("pitch_diameter_m", self.pitch_diameter_m),
            ("rotor_end_length_m", self.rotor_end_length_m),
            ("journal_radius_m", self.journal_radius_m),
            ("journal_length_m", self.journal_length_m),
            ("damper_clearance_m", self.damper_clearance_m),
            ("housing_outer_radius_m", self.housing_outer_radius_m),
            ("housing_length_m", self.housing_length_m),
            ("race_conductivity_w_per_m_k", self.race_conductivity_w_per_m_k),
            ("ball_conductivity_w_per_m_k", self.ball_conductivity_w_per_m_k),
            ("lubricant_conductivity_w_per_m_k", self.lubricant_conductivity_w_per_m_k),
            ("rotor_conductivity_w_per_m_k", self.rotor_conductivity_w_per_m_k),
            ("journal_conductivity_w_per_m_k", self.journal_conductivity_w_per_m_k),
            ("damper_oil_conductivity_w_per_m_k", self.damper_oil_conductivity_w_per_m_k),
            ("housing_conductivity_w_per_m_k", self.housing_conductivity_w_per_m_k),
            ("race_density_kg_per_m3", self.race_density_kg_per_m3),
            ("ball_density_kg_per_m3", self.ball_density_kg_per_m3),
            ("rotor_density_kg_per_m3", self.rotor_density_kg_per_m3),
            ("journal_density_kg_per_m3", self.journal_density_kg_per_m3),
            ("housing_density_kg_per_m3", self.housing_density_kg_per_m3),
            ("lubricant_density_kg_per_m3", self.lubricant_density_kg_per_m3),
            ("damper_oil_density_kg_per_m3", self.damper_oil_density_kg_per_m3),
            ("race_specific_heat_j_per_kg_k", self.race_specific_heat_j_per_kg_k),
            ("ball_specific_heat_j_per_kg_k", self.ball_specific_heat_j_per_kg_k),
            ("rotor_specific_heat_j_per_kg_k", self.rotor_specific_heat_j_per_kg_k),
            ("journal_specific_heat_j_per_kg_k", self.journal_specific_heat_j_per_kg_k),
            ("housing_specific_heat_j_per_kg_k", self.housing_specific_heat_j_per_kg_k),
            ("lubricant_specific_heat_j_per_kg_k", self.lubricant_specific_heat_j_per_kg_k),
            ("damper_oil_specific_heat_j_per_kg_k", self.damper_oil_specific_heat_j_per_kg_k),
            ("convection_coefficient_w_per_m2_k", self.convection_coefficient_w_per_m2_k),
            ("race_expansion_per_k", self.race_expansion_per_k),
            ("ball_expansion_per_k", self.ball_expansion_per_k),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(field, value, "must be finite and > 0"));
            }
        }
        let fractions: [(&'static str, f64); 4] = [
            ("grease_fill_fraction", self.grease_fill_fraction),
            ("rub_heat_rotor_fraction", self.rub_heat_rotor_fraction),
            ("drag_heat_inner_fraction", self.drag_heat_inner_fraction),
            ("drag_heat_ball_fraction", self.drag_heat_ball_fraction),
        ];
        for (field, value) in fractions {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err(bad(field, value, "must lie in [0, 1]"));
            }
        }
        let n = self.convection_exponent;
        if !(n.is_finite() && (0.0..=0.5).contains(&n)) {
            return Err(bad("convection_exponent", n, "must lie in [0, 0.5]"));
        }
        let nu = self.race_poisson_ratio;
        if !(nu.is_finite() && (0.0..0.5).contains(&nu)) {
            return Err(bad("race_poisson_ratio", nu, "must lie in [0, 0.5)"));
        }
        let beta = self.damper_oil_viscosity_beta_per_c;
        if !(beta.is_finite() && beta >= 0.0) {
            return Err(bad("damper_oil_viscosity_beta_per_c", beta, "must be finite and >= 0"));
        }
        if self.rows == 0 {
            return Err(bad("rows", 0.0, "must be >= 1"));
        }
        if self.balls_per_row == 0 {
            return Err(bad("balls_per_row", 0.0, "must be >= 1"));
        }
        let g = self.geometry();
        if g.r_i_m <= g.r_s_m {
            return Err(bad(
                "pitch_diameter_m",
                self.pitch_diameter_m,
                "inner raceway d_m/2 - r_b must exceed the bore radius",
            ));
        }
        if g.r_e_m >= g.r_o_m {
            return Err(bad(
                "pitch_diameter_m",
                self.pitch_diameter_m,
                "outer raceway d_m/2 + r_b must be below the outside radius",
            ));
        }
        // Balls must fit on the pitch circle side by side.
        if f64::from(self.balls_per_row) * self.ball_diameter_m >= PI * self.pitch_diameter_m {
            return Err(bad(
                "balls_per_row",
                f64::from(self.balls_per_row),
                "balls do not fit on the pitch circle",
            ));
        }
        // The grease layers of R_Li / R_Le need area left beside the balls.
        if 2.0 * PI * g.r_i_m * g.width_m <= g.balls * PI * g.r_b_m * g.r_b_m {
            return Err(bad(
                "width_per_row_m",
                self.width_per_row_m,
                "no raceway area left beside the balls for R_Li",
            ));
        }
        if g.r_j_m <= g.r_o_m {
            return Err(bad(
                "journal_radius_m",
                self.journal_radius_m,
                "must exceed the bearing outside radius",
            ));
        }
        if g.r_h_m <= g.r_hi_m {
            return Err(bad(
                "housing_outer_radius_m",
                self.housing_outer_radius_m,
                "must exceed journal radius + clearance",
            ));
        }
        Ok(())
    }
}

/// Radii of Fig. 6 and the lumped width and ball count of the pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Rotor radius = race bore radius `r_s` (m).
    pub r_s_m: f64,
    /// Inner raceway (groove bottom) radius `r_i` (m).
    pub r_i_m: f64,
    /// Pitch radius (m).
    pub r_pitch_m: f64,
    /// Outer raceway (groove bottom) radius `r_e` (m).
    pub r_e_m: f64,
    /// Outer race outside radius `r_o` (m).
    pub r_o_m: f64,
    /// Journal radius `r_j` (m).
    pub r_j_m: f64,
    /// Housing bore `r_hi = r_j + c_sf` (m).
    pub r_hi_m: f64,
    /// Housing outer radius `r_h` (m).
    pub r_h_m: f64,
    /// Ball radius `r_b` (m).
    pub r_b_m: f64,
    /// Lumped race width of all rows `w_i = w_e` (m).
    pub width_m: f64,
    /// Ball count of all rows `n` (-).
    pub balls: f64,
}
