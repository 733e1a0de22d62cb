//! One-dimensional lumped thermal network of ONE catcher bearing (a DB duplex pair) with its
//! squeeze-film damper and housing, after the paper's Sec. 2.3 (Eqs. 13-22, Table 1, Figs. 6-7);
//! the simulator instantiates one network per catcher bearing (top and bottom).
//!
//! The parameters ([`ThermalParams`], `params`), the network of nine nodes in a chain with its
//! heat capacities, resistances and heat inputs ([`ThermalNetwork`], `network`), and the thermal
//! growths, the induced ball load and the oil's viscosity (`growth`). Where each resistance and
//! heat source sits and why, the corrections to the paper and the other modelling decisions are
//! in `docs/thermal.md`.
//!
//! What it leaves to others: the heat sources themselves (rub power Eq. 15, drag torque
//! Eqs. 13/14/22 times speed, damper loss Eq. 12 are computed by the dynamics, bearing and SFD
//! modules and passed in as [`HeatInputs`]), deciding whether rotor and race touch, the time
//! integration, and feeding the growths back into the bearing model.

mod growth;
mod network;
mod params;

pub use growth::{
    ball_expansion_m, inner_race_bore_expansion_m, inner_race_expansion_m, oil_viscosity_pa_s,
    outer_race_expansion_m, relative_expansion_m, thermally_induced_load_n,
};
pub use network::{
    HeatInputs, Resistances, ThermalNetwork, BALL, FILM, HOUSING, INNER_LUBRICANT, INNER_RACE, JOURNAL,
    NODES, NODE_NAMES, OUTER_LUBRICANT, OUTER_RACE, SHAFT,
};
pub use params::{
    Geometry, JournalLumping, RingExpansionModel, RingLumping, ThermalError, ThermalParams,
    ISO_VG32_VISCOSITY_BETA_PER_C,
};
