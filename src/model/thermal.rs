//! One-dimensional lumped thermal network of ONE catcher bearing (a DB duplex pair) with its
//! squeeze-film damper and housing, after the paper's Sec. 2.3 (Eqs. 13-22, Table 1, Figs. 6-7);
//! the simulator instantiates one network per catcher bearing (top and bottom).
//!
//! What it does: node heat capacities from geometry and materials; the Table 1 resistances
//! (precomputed as conductances); the free-convection law `h = 23 |T - T_inf|^0.25` on the
//! rotor end face and the housing; an allocation-free right-hand side `m c_p dT/dt = Q_in -
//! Q_out` (Eq. 17) for the caller's integrator; a steady-state solver; the thermal growths of
//! races and balls and the thermally induced ball load (Eqs. 18-21); the damper-oil viscosity
//! update (Sec. 2.2).
//!
//! What it leaves to others: the heat sources themselves (rub power Eq. 15, drag torque
//! Eqs. 13/14/22 times speed, damper loss Eq. 12 are computed by the dynamics, bearing and SFD
//! modules and passed in as [`HeatInputs`]), deciding whether rotor and race touch, the time
//! integration, and feeding the growths back into the bearing model.
//!
//! # Network (node order = state order; it is a chain, so every solve is tridiagonal)
//!
//! ```text
//!                    T_inf  (ambient, fixed)
//!                      |
//!                     R_sa          rotor-stub conduction + free convection off its end face
//!                      |
//!   H_r/2  --->  [0] T_s            rotor end / shaft
//!                      |
//!                     R_sr          ONLY while rotor and race touch (`rotor_contact`)
//!                      |
//!   H_r/2  --->  [1] T_i            inner race, bore surface r_s
//!                      |
//!                     R_i           inner ring r_s -> r_i
//!                      |
//! (1-f_b)H_ie/2 --> [2] T_Li       inner-raceway lubricant film, r_i
//!                      |
//!                 R_b || R_Li       ball halves || grease layer, raceway -> pitch circle
//!                      |
//!   f_b H_ie --> [3] T_b            balls (f_b = drag_heat_ball_fraction)
//!                      |
//!                 R_b || R_Le       ball halves || grease layer, pitch circle -> raceway
//!                      |
//! (1-f_b)H_ie/2 --> [4] T_Le       outer-raceway lubricant film, r_e
//!                      |
//!                     R_e           outer ring r_e -> r_o
//!                      |
//!                [5] T_e            outer race OD, r_o
//!                      |
//!                     R_j           journal sleeve r_o -> r_j
//!                      |
//!                [6] T_j            journal (whole sleeve's mass), surface r_j
//!                      |
//!                     R_sf1         oil, r_j -> mid-film
//!                      |
//!   H_sf   --->  [7] T_sf           squeeze film
//!                      |
//!                     R_sf2         oil, mid-film -> r_hi = r_j + c_sf
//!                      |
//!                [8] T_h            housing, bore r_hi
//!                      |
//!              R_h = R_hr || R_ha   housing wall + free convection (outer cylinder || end face)
//!                      |
//!                    T_inf
//! ```
//!
//! Where each Table 1 resistance sits, and why:
//! * `R_sa = L_s/(k_s pi r_s^2) + 1/(h pi r_s^2)`: axial conduction along the rotor stub from the
//!   race centre to the rotor end, then free convection from the end face: shaft -> ambient.
//! * `R_sr = 1/(pi k_s w_i)`: radial conduction inside the rotor (shaft conductivity, race width):
//!   shaft -> its surface, which touches the race bore, so shaft <-> `T_i`, present only while
//!   in contact (the paper's "T_i and T_s are connected as long as the rotor has contact").
//! * `R_i = ln(r_i/r_s)/(2 pi k_i w_i)`: the inner ring from bore `r_s` to raceway `r_i`. Eq. 19
//!   weights `dT_i` with `r_s` and `dT_Li` with `r_i` (linear profile between them), so `T_i` is
//!   the bore temperature and `T_Li` the raceway/lubricant-film temperature: `T_i <-> T_Li`.
//! * `R_b = 1/(n k_b pi r_b)` is `r_b / (k_b n pi r_b^2)`: n balls idealised as cylinders of
//!   section `pi r_b^2` and length `r_b` (contact to centre). `R_Li = r_b/(k_l (2 pi r_i w - n pi
//!   r_b^2))` is a lubricant layer of the same thickness `r_b` over the raceway cylinder minus the
//!   ball sections. The two are therefore the two parallel halves of one composite layer from the
//!   raceway to the pitch circle: `T_Li <-(R_b || R_Li)-> T_b`, and likewise `T_b <-(R_b || R_Le)->
//!   T_Le`. (The ball path dominates: about 0.17 K/W against 13 K/W through grease.)
//! * `R_e = ln(r_o/r_e)/(2 pi k_e w_e)`: outer ring raceway `r_e` -> OD `r_o`: `T_Le <-> T_e`.
//! * `R_j = ln(r_j/r_o)/(2 pi k_j w_e)`: journal sleeve `r_o` -> `r_j`: `T_e <-> T_j` (Eq. 18
//!   likewise treats race + journal as one thick ring from `r_e` to `r_j`).
//! * `R_sf1`, `R_sf2`: the two halves of the oil film, journal -> mid-film node `T_sf` -> housing
//!   bore `r_hi = r_j + c_sf` (paper assumption c: heat crosses the damper by conduction only; the
//!   oil's through-flow is not modelled).
//! * `R_h = R_hr || R_ha`: housing radial wall plus convection from its outer cylinder, in
//!   parallel with half-length axial conduction plus convection from one end face.
//!
//! # Corrections to the paper (each deliberate)
//! * Table 1 writes `r_o` (outer-race OD) as the housing's inner radius in `R_hr`, `R_ha`; the
//!   housing surrounds the damper, so its bore is `r_hi = r_j + c_sf` (with `r_o` = 17.5 mm the
//!   housing would overlap the 50-mm journal). Used `r_hi`.
//! * Eqs. 18-19 carry `(1 + nu)/3`. For a thick ring with a temperature `T(r)`, Timoshenko &
//!   Goodier (Theory of Elasticity, 3rd ed., Ch. 13: thin disk and long cylinder) give, with
//!   traction-free faces, `u(a) = a xi T_bar` and `u(b) = b xi T_bar` (both radii grow with the
//!   AREA-mean temperature rise `T_bar`) in plane stress and in generalized plane strain with
//!   free ends; the factor `(1 + nu)` appears only in plane strain with the axial strain held at
//!   zero (checked numerically in the tests by solving the ring's thermoelastic equation). For the linear profile of the paper,
//!   `T_bar = [dT_a (2a + b) + dT_b (2b + a)] / (3 (a + b))`, which is where the `/3` and the
//!   weights come from. A 10-mm-wide race with free faces is not axially restrained, so the
//!   default is [`RingExpansionModel::FreeEnds`] (no `1 + nu`, i.e. 23 % less growth than printed);
//!   [`RingExpansionModel::AxiallyRestrained`] reproduces the printed equations.
//! * Eq. 19 multiplies by `r_s` (the bore), which gives the BORE growth; the ball squeeze needs
//!   the RACEWAY growth `u(r_i)`, so [`inner_race_expansion_m`] uses `r_i` and
//!   [`inner_race_bore_expansion_m`] returns the paper's bore value (useful for the rotor/race
//!   clearance).
//! * Eq. 20's `zeta_b` is the ball's expansion coefficient `xi_b`; Eq. 21's `F_t` is renamed the
//!   induced load (it is not the friction force of Eq. 3); Eq. 22's `E_ex` is `F_ex`.
//! * Eq. 18 ignores `T_e` (the outer race OD node sits inside its linear span); kept as printed.
//!
//! # Other modelling decisions
//! * Each node lumps BOTH rows of the DB pair: the rotor rubs the two inner races along their
//!   joint bore, the rows sit face to face, and Table 1 uses one width `w_i`; so `w = 2 x 10 mm`
//!   and `n = 2 x 16` balls in every formula (the per-row terms of `R_Li` all scale with the row
//!   count, so nothing else changes).
//! * A thin race ring spanning two nodes (inner ring `T_i..T_Li`, outer ring `T_Le..T_e`, each
//!   2.5 mm thick, Fourier number `alpha t / L^2` ~1 over a 0.5-s drop) either is one lumped heat
//!   mass on its race node ([`RingLumping::WholeBody`]: the paper's assumption (a), "lumped heat
//!   mass elements", and the bundled config's choice, which puts I-3's ΔT_Le at 6.6 °C against
//!   the paper's 9.3) or gives its heat mass to its two face nodes by the linear shape functions
//!   ([`RingLumping::FaceShapeFunctions`], this struct's default: `C_a = pi w rho c (b - a)(2a +
//!   b)/3`, `C_b = pi w rho c (b - a)(a + 2b)/3`, so that `sum C dT` is exactly the ring's stored
//!   heat under the linear radial profile Eqs. 18-19 assume, closer to a fine radial solution;
//!   ΔT_Le 3.5 °C).
//! * The journal (`r_o..r_j`, a 32.5-mm steel wall, Fourier number ~0.006 over the drop) is not
//!   thin: heat reaches ~2.5 mm into it in 0.5 s, so a linear profile across it does not hold
//!   during a drop and the shape functions would put 42 % of its 1.35 kg 0.027 K/W (`R_e`) from
//!   `T_Le`. Its mass sits on its own node `T_j` ([`JournalLumping::WholeBody`], the paper's
//!   "lumped heat mass elements": one element, one node), reached through `R_j`. A fine radial
//!   conduction solution of outer ring + journal with 150 W entering at `r_e` for 0.5 s gives
//!   `r_e` +4.5 K, `r_o` +1.4 K; this lumping +4.9 / +2.7 K, the shape functions +3.6 / +0.15 K.
//!   On the time scale of a drop `T_j` stays near ambient either way. The film nodes `T_Li`,
//!   `T_Le` also carry the grease on their side of the pitch circle; `T_b` the balls; `T_sf` the film oil; `T_h` the housing ring; `T_s` the rotor stub
//!   from the inboard face of the pair to the rotor end. The cage is not modelled.
//! * Convection `h = C |dT|^n` with `dT` the NODE's rise over ambient (the conduction in series
//!   with the film is small against `1/(hA)`: ~2 K/W against ~70 K/W at the rotor end). The
//!   path conductance `hA/(1 + hA R_cond)` is finite and continuous, zero at `dT = 0`; the flux
//!   goes as `|dT|^(1+n)`, which is C1, so no regularisation is needed. `n = 0` gives a fixed `h`.
//! * Rub heat: `H_r` split by `rub_heat_rotor_fraction` (0.5, paper assumption b) between `T_s`
//!   and `T_i`. The caller passes `H_r = 0` out of contact (paper); a nonzero value is still
//!   applied as given.
//! * Drag heat `H_ie`: it is generated in the lubricated ball/raceway contacts (Harris, Rolling
//!   Bearing Analysis, Ch. 7; the paper's subscript `i,e` reflects the inner- and outer-contact
//!   sources of Jorgensen & Shin's network). A contact's heat enters BOTH bodies at the
//!   interface; at the contacts' Peclet number (surface speed ~20 m/s, contact half-width
//!   ~0.2 mm, `alpha` ~1e-5 m^2/s: ~400) it divides by the effusivities `sqrt(k rho c)` (Blok's
//!   partition), 0.39 to the Si3N4 ball and 0.61 to the steel race (`drag_heat_ball_fraction`).
//!   The film nodes `T_Li`, `T_Le` are the raceway surfaces (they carry the rings' raceway-side
//!   mass), so the race's share enters them, split by `drag_heat_inner_fraction` (0.5: the even
//!   split commonly used when the per-contact spin/roll losses are not resolved, e.g. Bossmanns &
//!   Tu 1999); the ball's share enters `T_b`. Putting all of it on the film nodes
//!   (`drag_heat_ball_fraction = 0`) would make the ball's own surface heat cross `R_b` first,
//!   as if it came from the race.
//! * Damper loss `H_sf` (Eq. 12) enters the film node `T_sf`.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use thiserror::Error;

/// Number of temperature states of one catcher-bearing network.
pub const NODES: usize = 9;
/// Rotor end / shaft under the bearing, `T_s`.
pub const SHAFT: usize = 0;
/// Inner race (its bore surface, where the rotor rubs), `T_i`.
pub const INNER_RACE: usize = 1;
/// Inner-race/ball lubricant film at the inner raceway `r_i`, `T_Li`.
pub const INNER_LUBRICANT: usize = 2;
/// Balls (pitch circle), `T_b`.
pub const BALL: usize = 3;
/// Outer-race/ball lubricant film at the outer raceway `r_e`, `T_Le`.
pub const OUTER_LUBRICANT: usize = 4;
/// Outer race (its outside surface `r_o`), `T_e`.
pub const OUTER_RACE: usize = 5;
/// Damper journal (its outside surface `r_j`), `T_j`.
pub const JOURNAL: usize = 6;
/// Squeeze film (mid-film), `T_sf`.
pub const FILM: usize = 7;
/// Housing (its bore `r_hi`), `T_h`.
pub const HOUSING: usize = 8;
/// Human-readable node names in state order (the paper's symbols).
pub const NODE_NAMES: [&str; NODES] = ["T_s", "T_i", "T_Li", "T_b", "T_Le", "T_e", "T_j", "T_sf", "T_h"];

/// Viscosity-temperature coefficient of an ISO VG 32 mineral oil (VI ~ 100): 32 cSt at 40 C and
/// ~5.4 cSt at 100 C give `ln(32/5.4)/60 = 0.0297 /C` (ISO 3448 grade, typical turbine-oil
/// data sheets). Between 20 and 40 C the local slope is steeper (~0.045 /C), so this secant
/// under-predicts thinning near the 27 C start.
pub const ISO_VG32_VISCOSITY_BETA_PER_C: f64 = 0.03;

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Which thick-ring solution Eqs. 18-19 use (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RingExpansionModel {
    /// Traction-free faces, free ends (plane stress / generalized plane strain): `u = xi r T_bar`.
    FreeEnds,
    /// Plane strain with zero axial strain: `u = (1 + nu) xi r T_bar`, the equations as printed.
    AxiallyRestrained,
}

/// How a solid ring spanning two nodes gives its heat mass to them (see the module doc).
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
/// mass to the network (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JournalLumping {
    /// The whole journal on its own node `T_j`, behind `R_j` (default). The 32.5-mm steel wall
    /// has a diffusion time `(r_j - r_o)^2 / alpha` of ~90 s; in a 0.5-s drop heat reaches only
    /// ~2.5 mm into it, so little of its mass can sit at `r_o`. Against a fine radial conduction
    /// solution of outer ring + journal heated at `r_e` by 150 W for 0.5 s (exact: `r_e` +4.5 K,
    /// `r_o` +1.4 K) it gives +4.9 / +2.7 K.
    WholeBody,
    /// Split onto `T_e` and `T_j` by the linear shape functions, like the thin rings; it puts
    /// 42 % of the journal 0.027 K/W from `T_Le`. For the same check: +3.6 / +0.15 K.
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
    /// Damper journal radius `r_j` (m); 0.050 (Table 2).
    #[serde(skip)]
    pub journal_radius_m: f64,
    /// Damper journal axial length `L_j` (m); 0.025 (Table 2).
    #[serde(skip)]
    pub journal_length_m: f64,
    /// Damper radial clearance `c_sf` (m); 0.127e-3 (Table 2). Housing bore `r_hi = r_j + c_sf`.
    #[serde(skip)]
    pub damper_clearance_m: f64,
    /// Housing outer radius `r_h` (m); 0.070: a 20-mm wall around the 100-mm damper bore (not in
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
    /// Thick-ring solution for Eqs. 18-19; `free_ends` (see the module doc).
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
            journal_radius_m: 0.050,
            journal_length_m: 0.025,
            damper_clearance_m: 0.127e-3,
            housing_outer_radius_m: 0.070,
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

/// Table 1 resistances (K/W) of one network; the convective ones are split into their
/// conduction part and the convecting area, since `h` depends on temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resistances {
    pub r_li_k_per_w: f64,
    pub r_le_k_per_w: f64,
    pub r_b_k_per_w: f64,
    pub r_i_k_per_w: f64,
    pub r_sr_k_per_w: f64,
    pub r_e_k_per_w: f64,
    pub r_j_k_per_w: f64,
    pub r_sf1_k_per_w: f64,
    pub r_sf2_k_per_w: f64,
    /// `L_s / (k_s pi r_s^2)`, the conduction part of `R_sa`.
    pub r_sa_conduction_k_per_w: f64,
    /// `pi r_s^2`, the rotor end face.
    pub rotor_end_area_m2: f64,
    /// `ln(r_h/r_hi) / (2 pi k_h L_h)`, the conduction part of `R_hr`.
    pub r_hr_conduction_k_per_w: f64,
    /// `2 pi r_h L_h`, the housing's outer cylinder.
    pub housing_radial_area_m2: f64,
    /// `L_h / (2 pi k_h (r_h^2 - r_hi^2))`, the conduction part of `R_ha`.
    pub r_ha_conduction_k_per_w: f64,
    /// `pi (r_h^2 - r_hi^2)`, one housing end face.
    pub housing_axial_area_m2: f64,
}

/// Heat sources of one call, all in W.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeatInputs {
    /// Rotor/inner-race rub power `H_r` (Eq. 15); zero while out of contact.
    pub rub_power_w: f64,
    /// Bearing drag-torque loss `H_ie` (Eqs. 13/14/22 times the race speed in rad/s).
    pub drag_power_w: f64,
    /// Squeeze-film viscous loss `H_sf` (Eq. 12).
    pub damper_power_w: f64,
}

// ---------------------------------------------------------------------------------------------
// Network
// ---------------------------------------------------------------------------------------------

/// A convective path: conduction `r_cond` in series with `1/(h area)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ConvectivePath {
    area_m2: f64,
    r_cond_k_per_w: f64,
}

/// The precomputed network of one catcher bearing.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalNetwork {
    /// `g_link(k)` joins node k and k+1 (W/K); `g_link(0)` (shaft-race) only acts in contact.
    g_link: [f64; NODES - 1],
    inv_capacity: [f64; NODES],
    capacity: [f64; NODES],
    rotor_end: ConvectivePath,
    housing_radial: ConvectivePath,
    housing_axial: ConvectivePath,
    h_coefficient: f64,
    h_exponent: f64,
    rub_rotor_fraction: f64,
    drag_inner_fraction: f64,
    drag_ball_fraction: f64,
    resistances: Resistances,
}

/// Heat capacity of an annulus `a..b` of width `w` split onto its two faces by the linear shape
/// functions (row-sum lumping), so `C_a dT_a + C_b dT_b` is the stored heat of a linear profile.
fn ring_face_capacities(a: f64, b: f64, width: f64, rho_c: f64) -> (f64, f64) {
    let k = PI * width * rho_c * (b - a) / 3.0;
    (k * (2.0 * a + b), k * (a + 2.0 * b))
}

impl ThermalNetwork {
    /// Validates the parameters and precomputes conductances and heat capacities.
    pub fn new(params: &ThermalParams) -> Result<Self, ThermalError> {
        params.validate()?;
        let p = params;
        let g = p.geometry();
        let w = g.width_m;
        let n = g.balls;
        let rb = g.r_b_m;
        let ball_section_m2 = n * PI * rb * rb;

        // Table 1, with r_hi for the housing bore (module doc).
        let r_li = rb / (p.lubricant_conductivity_w_per_m_k * (2.0 * PI * g.r_i_m * w - ball_section_m2));
        let r_le = rb / (p.lubricant_conductivity_w_per_m_k * (2.0 * PI * g.r_e_m * w - ball_section_m2));
        let r_b = 1.0 / (n * p.ball_conductivity_w_per_m_k * PI * rb);
        let r_i = (g.r_i_m / g.r_s_m).ln() / (2.0 * PI * p.race_conductivity_w_per_m_k * w);
        let r_sr = 1.0 / (PI * p.rotor_conductivity_w_per_m_k * w);
        let r_e = (g.r_o_m / g.r_e_m).ln() / (2.0 * PI * p.race_conductivity_w_per_m_k * w);
        let r_j = (g.r_j_m / g.r_o_m).ln() / (2.0 * PI * p.journal_conductivity_w_per_m_k * w);
        let r_mid = g.r_j_m + 0.5 * p.damper_clearance_m;
        let k_sf_2pi_l = 2.0 * PI * p.damper_oil_conductivity_w_per_m_k * p.journal_length_m;
        let r_sf1 = (r_mid / g.r_j_m).ln() / k_sf_2pi_l;
        let r_sf2 = (g.r_hi_m / r_mid).ln() / k_sf_2pi_l;
        let rotor_end_area = PI * g.r_s_m * g.r_s_m;
        let r_sa_cond = p.rotor_end_length_m / (p.rotor_conductivity_w_per_m_k * rotor_end_area);
        let r_hr_cond =
            (g.r_h_m / g.r_hi_m).ln() / (2.0 * PI * p.housing_conductivity_w_per_m_k * p.housing_length_m);
        let housing_radial_area = 2.0 * PI * g.r_h_m * p.housing_length_m;
        let housing_face = PI * (g.r_h_m * g.r_h_m - g.r_hi_m * g.r_hi_m);
        // Half the length conducts to each end face; only one face convects (Table 1).
        let r_ha_cond = 0.5 * p.housing_length_m / (p.housing_conductivity_w_per_m_k * housing_face);

        let resistances = Resistances {
            r_li_k_per_w: r_li,
            r_le_k_per_w: r_le,
            r_b_k_per_w: r_b,
            r_i_k_per_w: r_i,
            r_sr_k_per_w: r_sr,
            r_e_k_per_w: r_e,
            r_j_k_per_w: r_j,
            r_sf1_k_per_w: r_sf1,
            r_sf2_k_per_w: r_sf2,
            r_sa_conduction_k_per_w: r_sa_cond,
            rotor_end_area_m2: rotor_end_area,
            r_hr_conduction_k_per_w: r_hr_cond,
            housing_radial_area_m2: housing_radial_area,
            r_ha_conduction_k_per_w: r_ha_cond,
            housing_axial_area_m2: housing_face,
        };

        let g_link = [
            1.0 / r_sr,
            1.0 / r_i,
            1.0 / r_b + 1.0 / r_li,
            1.0 / r_b + 1.0 / r_le,
            1.0 / r_e,
            1.0 / r_j,
            1.0 / r_sf1,
            1.0 / r_sf2,
        ];

        // Heat capacities [J/K].
        let rc_race = p.race_density_kg_per_m3 * p.race_specific_heat_j_per_kg_k;
        let rc_journal = p.journal_density_kg_per_m3 * p.journal_specific_heat_j_per_kg_k;
        let rc_grease = p.lubricant_density_kg_per_m3 * p.lubricant_specific_heat_j_per_kg_k;
        let (c_inner_bore, c_inner_raceway) = ring_face_capacities(g.r_s_m, g.r_i_m, w, rc_race);
        let (c_outer_raceway, c_outer_od) = ring_face_capacities(g.r_e_m, g.r_o_m, w, rc_race);
        let (c_journal_in, c_journal_out) =
            ring_face_capacities(g.r_o_m, g.r_j_m, p.journal_length_m, rc_journal);
        let half_ball_volumes = n * (2.0 / 3.0) * PI * rb * rb * rb;
        let grease_inner_m3 = p.grease_fill_fraction
            * (PI * (g.r_pitch_m * g.r_pitch_m - g.r_i_m * g.r_i_m) * w - half_ball_volumes);
        let grease_outer_m3 = p.grease_fill_fraction
            * (PI * (g.r_e_m * g.r_e_m - g.r_pitch_m * g.r_pitch_m) * w - half_ball_volumes);
        // Rotor stub from the inboard face of the pair to the rotor end.
        let rotor_m3 = rotor_end_area * (p.rotor_end_length_m + 0.5 * w);
        let film_m3 = PI * (g.r_hi_m * g.r_hi_m - g.r_j_m * g.r_j_m) * p.journal_length_m;
        let housing_m3 = housing_face * p.housing_length_m;

        // (bore side, raceway side) of the inner ring etc., per the chosen lumpings.
        let (c_i, c_li, c_le, c_e_ring) = match p.ring_lumping {
            RingLumping::FaceShapeFunctions => (c_inner_bore, c_inner_raceway, c_outer_raceway, c_outer_od),
            RingLumping::WholeBody => {
                (c_inner_bore + c_inner_raceway, 0.0, 0.0, c_outer_raceway + c_outer_od)
            }
        };
        let (c_e, c_j) = match p.journal_lumping {
            JournalLumping::WholeBody => (c_e_ring, c_journal_in + c_journal_out),
            JournalLumping::FaceShapeFunctions => (c_e_ring + c_journal_in, c_journal_out),
        };
        let mut capacity = [0.0; NODES];
        capacity[SHAFT] = rotor_m3 * p.rotor_density_kg_per_m3 * p.rotor_specific_heat_j_per_kg_k;
        capacity[INNER_RACE] = c_i;
        capacity[INNER_LUBRICANT] = c_li + grease_inner_m3.max(0.0) * rc_grease;
        capacity[BALL] = 2.0 * half_ball_volumes * p.ball_density_kg_per_m3 * p.ball_specific_heat_j_per_kg_k;
        capacity[OUTER_LUBRICANT] = c_le + grease_outer_m3.max(0.0) * rc_grease;
        capacity[OUTER_RACE] = c_e;
        capacity[JOURNAL] = c_j;
        capacity[FILM] = film_m3 * p.damper_oil_density_kg_per_m3 * p.damper_oil_specific_heat_j_per_kg_k;
        capacity[HOUSING] = housing_m3 * p.housing_density_kg_per_m3 * p.housing_specific_heat_j_per_kg_k;
        // Only the film nodes can end up empty (whole-body lumping with no grease).
        for k in [INNER_LUBRICANT, OUTER_LUBRICANT] {
            if !(capacity[k].is_finite() && capacity[k] > 0.0) {
                return Err(ThermalError::InvalidParameter {
                    field: "grease_fill_fraction",
                    value: p.grease_fill_fraction,
                    reason: "film nodes need a heat mass: grease, or face_shape_functions lumping",
                });
            }
        }
        let mut inv_capacity = [0.0; NODES];
        for k in 0..NODES {
            inv_capacity[k] = 1.0 / capacity[k];
        }

        Ok(Self {
            g_link,
            inv_capacity,
            capacity,
            rotor_end: ConvectivePath { area_m2: rotor_end_area, r_cond_k_per_w: r_sa_cond },
            housing_radial: ConvectivePath { area_m2: housing_radial_area, r_cond_k_per_w: r_hr_cond },
            housing_axial: ConvectivePath { area_m2: housing_face, r_cond_k_per_w: r_ha_cond },
            h_coefficient: p.convection_coefficient_w_per_m2_k,
            h_exponent: p.convection_exponent,
            rub_rotor_fraction: p.rub_heat_rotor_fraction,
            drag_inner_fraction: p.drag_heat_inner_fraction,
            drag_ball_fraction: p.drag_heat_ball_fraction,
            resistances,
        })
    }

    /// Lumped `m c_p` of each node (J/K), in state order.
    pub fn heat_capacities_j_per_k(&self) -> [f64; NODES] {
        self.capacity
    }

    /// The Table 1 resistances as computed (for reports and checks).
    pub fn resistances(&self) -> Resistances {
        self.resistances
    }

    /// Free-convection coefficient (W/m^2 K) at a rise `dt_k` over ambient.
    #[inline]
    pub fn convection_h_w_per_m2_k(&self, dt_k: f64) -> f64 {
        let a = dt_k.abs();
        // sqrt(sqrt()) is exact for the paper's 0.25 and several times cheaper than powf.
        let f = if self.h_exponent == 0.25 {
            a.sqrt().sqrt()
        } else if self.h_exponent == 0.0 {
            1.0
        } else {
            a.powf(self.h_exponent)
        };
        self.h_coefficient * f
    }

    /// Conductance (W/K) of a conduction + convection path at a rise `dt_k`; written as
    /// `hA / (1 + hA R)` so that it stays finite (zero) when `h` vanishes at `dt = 0`.
    #[inline]
    fn path_conductance(&self, path: &ConvectivePath, h: f64) -> f64 {
        let ha = h * path.area_m2;
        ha / (1.0 + ha * path.r_cond_k_per_w)
    }

    /// Conductances to ambient of the shaft (`1/R_sa`) and of the housing (`1/R_h`) (W/K).
    #[inline]
    fn ambient_conductances(&self, dt_shaft_k: f64, dt_housing_k: f64) -> (f64, f64) {
        let h_s = self.convection_h_w_per_m2_k(dt_shaft_k);
        let h_h = self.convection_h_w_per_m2_k(dt_housing_k);
        let g_sa = self.path_conductance(&self.rotor_end, h_s);
        let g_h = self.path_conductance(&self.housing_radial, h_h)
            + self.path_conductance(&self.housing_axial, h_h);
        (g_sa, g_h)
    }

    /// Node heat sources (W) for the given inputs.
    #[inline]
    fn sources(&self, inputs: &HeatInputs) -> [f64; NODES] {
        let mut q = [0.0; NODES];
        q[SHAFT] = self.rub_rotor_fraction * inputs.rub_power_w;
        q[INNER_RACE] = (1.0 - self.rub_rotor_fraction) * inputs.rub_power_w;
        let film = (1.0 - self.drag_ball_fraction) * inputs.drag_power_w;
        q[INNER_LUBRICANT] = self.drag_inner_fraction * film;
        q[BALL] = self.drag_ball_fraction * inputs.drag_power_w;
        q[OUTER_LUBRICANT] = (1.0 - self.drag_inner_fraction) * film;
        q[FILM] = inputs.damper_power_w;
        q
    }

    /// `dT/dt` of every node (C/s) (Eq. 17); returns the heat convected to ambient (W), the same
    /// as [`Self::convected_power_w`], from the same two convection evaluations. No allocation.
    #[inline]
    pub fn derivatives(
        &self,
        temps_c: &[f64; NODES],
        ambient_c: f64,
        inputs: &HeatInputs,
        rotor_contact: bool,
        dtemps_c_per_s: &mut [f64; NODES],
    ) -> f64 {
        let mut net = self.sources(inputs);
        let dt_s = temps_c[SHAFT] - ambient_c;
        let dt_h = temps_c[HOUSING] - ambient_c;
        let (g_sa, g_h) = self.ambient_conductances(dt_s, dt_h);
        net[SHAFT] -= g_sa * dt_s;
        net[HOUSING] -= g_h * dt_h;
        // The link flows first, then each node's balance from its two links: the same operations
        // in the same order per node as flowing link by link, without the chain of dependent
        // additions through the nodes that made this a third of the call.
        let first = if rotor_contact { 0 } else { 1 };
        let mut q = [0.0; NODES - 1];
        for k in first..NODES - 1 {
            q[k] = self.g_link[k] * (temps_c[k] - temps_c[k + 1]);
        }
        for k in 0..NODES {
            let mut n = net[k];
            if k > first {
                n += q[k - 1];
            }
            if k >= first && k < NODES - 1 {
                n -= q[k];
            }
            dtemps_c_per_s[k] = n * self.inv_capacity[k];
        }
        g_sa * dt_s + g_h * dt_h
    }

    /// Heat leaving to ambient (W) by convection (rotor end face + housing).
    pub fn convected_power_w(&self, temps_c: &[f64; NODES], ambient_c: f64) -> f64 {
        let dt_s = temps_c[SHAFT] - ambient_c;
        let dt_h = temps_c[HOUSING] - ambient_c;
        let (g_sa, g_h) = self.ambient_conductances(dt_s, dt_h);
        g_sa * dt_s + g_h * dt_h
    }

    /// Steady temperatures (C) under constant inputs, with the non-linear convection.
    ///
    /// Fixed point on the two ambient conductances: with them frozen the network is linear and
    /// tridiagonal (a chain), solved exactly by the Thomas algorithm. The map's slope at the
    /// root lies in [-n, 0] (`h ~ dT^n`), so relaxing by `1/(1+n)` makes it contract by at
    /// most `n/(1+n)` per step. Out of contact the rotor is held only by its end face, so a rub
    /// input with `rotor_contact = false` gives a physically meaningless (very hot) rotor.
    pub fn steady_state(
        &self,
        ambient_c: f64,
        inputs: &HeatInputs,
        rotor_contact: bool,
    ) -> Result<[f64; NODES], ThermalError> {
        if !ambient_c.is_finite() {
            return Err(ThermalError::InvalidInput { what: "ambient_c", value: ambient_c });
        }
        for (what, v) in [
            ("rub_power_w", inputs.rub_power_w),
            ("drag_power_w", inputs.drag_power_w),
            ("damper_power_w", inputs.damper_power_w),
        ] {
            if !v.is_finite() {
                return Err(ThermalError::InvalidInput { what, value: v });
            }
        }
        let q = self.sources(inputs);
        let omega = 1.0 / (1.0 + self.h_exponent);
        // Start from a 10-K rise for h; the floor keeps an unheated isolated rotor from
        // making the system singular (its solution is then exactly ambient anyway).
        const DT_FLOOR_K: f64 = 1e-9;
        let mut rise = [10.0f64; NODES];
        let max_iter = 500;
        let mut change = f64::INFINITY;
        for _ in 0..max_iter {
            let (g_sa, g_h) = self
                .ambient_conductances(rise[SHAFT].abs().max(DT_FLOOR_K), rise[HOUSING].abs().max(DT_FLOOR_K));
            let new = self.solve_linear_rise(&q, g_sa, g_h, rotor_contact);
            change = 0.0;
            let mut scale = 1.0f64;
            for k in 0..NODES {
                let next = rise[k] + omega * (new[k] - rise[k]);
                change = change.max((next - rise[k]).abs());
                scale = scale.max(next.abs());
                rise[k] = next;
            }
            if !change.is_finite() {
                break;
            }
            if change <= 1e-12 * scale {
                let mut t = [0.0; NODES];
                for k in 0..NODES {
                    t[k] = ambient_c + rise[k];
                }
                return Ok(t);
            }
        }
        Err(ThermalError::NotConverged { iterations: max_iter, change_k: change })
    }

    /// Temperature rises of the linear network with frozen ambient conductances (Thomas).
    fn solve_linear_rise(&self, q: &[f64; NODES], g_sa: f64, g_h: f64, rotor_contact: bool) -> [f64; NODES] {
        let mut g = self.g_link;
        if !rotor_contact {
            g[0] = 0.0;
        }
        // Row k: -g[k-1] x[k-1] + (g[k-1] + g[k] + g_amb) x[k] - g[k] x[k+1] = q[k].
        let mut diag = [0.0; NODES];
        for k in 0..NODES {
            let left = if k > 0 { g[k - 1] } else { 0.0 };
            let right = if k < NODES - 1 { g[k] } else { 0.0 };
            diag[k] = left + right;
        }
        diag[SHAFT] += g_sa;
        diag[HOUSING] += g_h;
        let mut c_prime = [0.0; NODES];
        let mut d_prime = [0.0; NODES];
        c_prime[0] = -g[0] / diag[0];
        d_prime[0] = q[0] / diag[0];
        for k in 1..NODES {
            let sub = -g[k - 1];
            let denom = diag[k] - sub * c_prime[k - 1];
            c_prime[k] = if k < NODES - 1 { -g[k] / denom } else { 0.0 };
            d_prime[k] = (q[k] - sub * d_prime[k - 1]) / denom;
        }
        let mut x = [0.0; NODES];
        x[NODES - 1] = d_prime[NODES - 1];
        for k in (0..NODES - 1).rev() {
            x[k] = d_prime[k] - c_prime[k] * x[k + 1];
        }
        x
    }
}

// ---------------------------------------------------------------------------------------------
// Thermal growth and induced load (Eqs. 18-21)
// ---------------------------------------------------------------------------------------------

/// Area-mean rise of an annulus `a..b` whose rise varies linearly from `dt_a` to `dt_b`.
fn linear_ring_mean_rise(a: f64, b: f64, dt_a: f64, dt_b: f64) -> f64 {
    (dt_a * (2.0 * a + b) + dt_b * (2.0 * b + a)) / (3.0 * (a + b))
}

fn ring_factor(params: &ThermalParams) -> f64 {
    match params.ring_expansion_model {
        RingExpansionModel::FreeEnds => 1.0,
        RingExpansionModel::AxiallyRestrained => 1.0 + params.race_poisson_ratio,
    }
}

/// Radial growth (m) of the outer raceway `r_e` (Eq. 18): outer race + journal as one thick ring
/// from `r_e` (rise `dt_le_c`) to `r_j` (rise `dt_j_c`), linear profile between.
pub fn outer_race_expansion_m(params: &ThermalParams, dt_le_c: f64, dt_j_c: f64) -> f64 {
    let g = params.geometry();
    ring_factor(params)
        * params.race_expansion_per_k
        * g.r_e_m
        * linear_ring_mean_rise(g.r_e_m, g.r_j_m, dt_le_c, dt_j_c)
}

/// Radial growth (m) of the inner RACEWAY `r_i` (Eq. 19 with the `r_i` prefactor, module doc):
/// inner ring from `r_s` (rise `dt_i_c`) to `r_i` (rise `dt_li_c`).
pub fn inner_race_expansion_m(params: &ThermalParams, dt_i_c: f64, dt_li_c: f64) -> f64 {
    let g = params.geometry();
    ring_factor(params)
        * params.race_expansion_per_k
        * g.r_i_m
        * linear_ring_mean_rise(g.r_s_m, g.r_i_m, dt_i_c, dt_li_c)
}

/// Radial growth (m) of the inner-race BORE `r_s`: Eq. 19 as printed (its `r_s` prefactor);
/// it widens the rotor/race clearance.
pub fn inner_race_bore_expansion_m(params: &ThermalParams, dt_i_c: f64, dt_li_c: f64) -> f64 {
    let g = params.geometry();
    ring_factor(params)
        * params.race_expansion_per_k
        * g.r_s_m
        * linear_ring_mean_rise(g.r_s_m, g.r_i_m, dt_i_c, dt_li_c)
}

/// Radius growth (m) of a ball, `xi_b r_b dT_b` (Eq. 20, `zeta_b` read as `xi_b`).
pub fn ball_expansion_m(params: &ThermalParams, dt_b_c: f64) -> f64 {
    params.ball_expansion_per_k * 0.5 * params.ball_diameter_m * dt_b_c
}

/// Relative expansion (m) `eps = eps_b + 0.5 (eps_i - eps_e) cos(alpha)` (text after Eq. 21):
/// half the ball/raceway interference along the contact line, i.e. the approach at EACH of the
/// two contacts when they share it equally. Takes cos α, precomputed by callers because this runs
/// in every right-hand-side evaluation.
pub fn relative_expansion_m(ball_m: f64, inner_m: f64, outer_m: f64, cos_contact_angle: f64) -> f64 {
    ball_m + 0.5 * (inner_m - outer_m) * cos_contact_angle
}

/// Thermally induced ball load (N) `F = k eps^1.5` (Eq. 21); zero for `eps <= 0`. `k`
/// (N/m^1.5) must be the stiffness of ONE ball/race contact, consistent with `eps` being the
/// per-contact approach (equivalently `k = 2^1.5 K_n` for the series stiffness `K_n` of the
/// ball's two contacts against the total interference `2 eps`).
pub fn thermally_induced_load_n(contact_stiffness_n_per_m1p5: f64, relative_expansion_m: f64) -> f64 {
    if relative_expansion_m <= 0.0 {
        0.0
    } else {
        contact_stiffness_n_per_m1p5 * relative_expansion_m * relative_expansion_m.sqrt()
    }
}

/// Damper-oil viscosity (Pa s) after a rise `dt_c`: `mu_i exp(-beta dT)` (Sec. 2.2).
pub fn oil_viscosity_pa_s(mu_initial_pa_s: f64, beta_per_c: f64, dt_c: f64) -> f64 {
    mu_initial_pa_s * (-beta_per_c * dt_c).exp()
}
