//! The assembled flywheel-on-catcher-bearings system: 28 degrees of freedom, its right-hand side,
//! its contact modes and its event functions.
//!
//! Frame: X, Y horizontal, Z vertical and **downward** (the axial model of Appendix A writes
//! `+M g`), right-handed; spin is positive about +Z. A body point at axial offset z from a mass
//! centre moves by (z θy, −z θx) for tilts θx, θy: that is the `x − d θy`, `y + d θx` of
//! Appendix A. With z downward the top catcher bearing sits at z = −l1 and the bottom one at
//! z = +l2, which reproduces the signs of the `l1`, `l2` terms of the rotor's tilt equations.
//!
//! Degrees of freedom (see [`ix`]): rotor x, y, z, θx, θy and spin angle (6); motor and flywheel
//! x, y, z, θx, θy (5 each): the paper's 16. Top catcher bearing: inner race x, y, outer race
//! x, y, inner-race spin (5); bottom: the same plus inner- and outer-race z (7). The state vector
//! holds the 28 coordinates, their 28 rates, and quadratures of the powers that the performance
//! indices and the energy balance need (see [`acc`]).
//!
//! Corrections to the extracted Appendix A, derived from a free-body diagram per body (the full
//! list with reasons is in `docs/equations.md`): subscript typos (`K_fyy`, `C_fyy`, `K_fyyx` for
//! the flywheel's `K_ftyy`, `C_fty`, `K_ftyx`; `K_mlyy`/`C_mly`/`K_mlyx` for `K_mtyy`/`C_mty`/
//! `K_mtyx`; `K_mrx`, `K_mry`, `K_fxx`, `C_fxx`, `K_fxy` etc. in the rotor tilt equations for the
//! rotational hub terms); the gyroscopic, unbalance and contact terms use the rotor's spin
//! *state* (angle and rate), not a constant ω_z t, because the rotor slows during the drop.
//!
//! The rotor/race friction of each contact is applied as an acceleration increment computed by
//! one function ([`FlywheelModel::add_friction`]); the rolling (stick) force solves the
//! no-slip constraint with the same increments, so slip and stick are consistent by
//! construction. The mass matrix is diagonal, which makes the relative tangential accelerations
//! affine in the friction forces: a ≤3×3 linear solve gives the rolling forces of all
//! simultaneously rolling contacts.

mod energy;
mod friction;
mod kinematics;
mod rhs;
mod state;
mod temperature;

pub use energy::Energy;
pub(crate) use friction::{FRICTION_AXIAL, FRICTION_BOTTOM, FRICTION_TOP};
pub use state::{acc, ev, ix, Modes, N, NACC, NB, NE, NQ, NT, TEMP};
pub use temperature::relative_expansion_of_rises_m;

use crate::model::ball_bearing::BearingError;
use crate::model::bearing::BearingStiffness;
use crate::model::damper::{FeFilms, FilmModel, ShortBearingSfd};
use crate::model::params::DamperModelKind;
use crate::model::params::ModelParams;
use crate::model::sfd_fe::{FeSfd, FeSfdOptions, Mesh, SfdError};
use crate::model::sfd_table::{FilmTables, TableError};
use crate::model::thermal::{ThermalError, ThermalNetwork};

/// Forces applied to the rotor from outside the catcher-bearing system, piecewise constant
/// between rig ticks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalLoads {
    /// Radial force at the top and bottom magnetic-bearing planes [N], (x, y).
    pub mb_force_n: [[f64; 2]; 2],
    /// Axial force on the rotor, +z downward [N].
    pub axial_force_n: f64,
    /// Spin-motor torque on the rotor about +z [N m].
    pub spin_torque_n_m: f64,
}

/// The magnetic-bearing axes, in the order of [`AmbActuators::coil_current_a`].
pub mod amb_axis {
    pub const TOP_X: usize = 0;
    pub const TOP_Y: usize = 1;
    pub const BOTTOM_X: usize = 2;
    pub const BOTTOM_Y: usize = 3;
    /// The thrust bearing; + is +z (downward).
    pub const AXIAL: usize = 4;
    pub const COUNT: usize = 5;
    /// The axes' names, in this order: the rig's configuration, `describe`, the fault specs and
    /// the linear model all name them so.
    pub const NAMES: [&str; COUNT] = ["top_x", "top_y", "bottom_x", "bottom_y", "axial"];
}

/// The magnetic bearings as actuators on the rotor: each axis a differential pair whose force
/// follows the nonlinear law in coil current and air gap at the rotor's *current* position (the
/// negative stiffness acts within a tick), with the coil currents held over a tick.
#[derive(Debug, Clone)]
pub struct AmbActuators {
    /// The force laws of the radial and the axial pairs.
    laws: [crate::model::amb::PairLaw; 2],
    /// Coil currents [A] per axis: the coil pulling toward +axis, then the one pulling toward −axis.
    pub coil_current_a: [[f64; 2]; amb_axis::COUNT],
}

impl AmbActuators {
    pub fn new(params: &crate::model::amb::AmbParams, coil_current_a: [[f64; 2]; amb_axis::COUNT]) -> Self {
        use crate::model::amb::PairLaw;
        Self { laws: [PairLaw::new(&params.radial), PairLaw::new(&params.axial)], coil_current_a }
    }
}

/// What one catcher bearing is doing at the evaluated point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CatcherState {
    /// Radial penetration s = |rotor − inner race| − clearance [m] (negative: a gap).
    pub penetration_m: f64,
    pub penetration_rate_m_s: f64,
    /// Radial normal contact force F_n [N].
    pub normal_force_n: f64,
    /// Tangential (friction) force F_t [N], positive opposing a positive relative velocity.
    pub friction_force_n: f64,
    /// Unit contact normal from the race centre toward the rotor centre, (cos α, sin α) with α
    /// the contact angle of Eq. 1.
    pub normal: [f64; 2],
    /// Tangential relative velocity of rotor surface over race bore at the contact [m/s].
    pub relative_velocity_m_s: f64,
    /// Rub power F_t · V_rel of Eq. 15, the radial contact (the bottom bearing's axial face is
    /// [`AxialState::rub_power_w`]) [W].
    pub rub_power_w: f64,
    /// Drag torque of the pair on the inner races [N m].
    pub drag_torque_n_m: f64,
    /// Drag power T_d ω_b [W].
    pub drag_power_w: f64,
    /// Inner-race spin speed [rad/s].
    pub race_speed_rad_s: f64,
    /// Radial load carried by the bearing between the races [N].
    pub bearing_radial_load_n: f64,
    /// Thermally induced ball load of Eqs. 18–21, added to Palmgren's load (Eq. 22) [N].
    pub induced_load_n: f64,
    /// Total support force on the outer race: film + o-ring + housing [N], (x, y).
    pub support_force_n: [f64; 2],
    /// Squeeze-film force alone [N], (x, y).
    pub film_force_n: [f64; 2],
    pub film_power_w: f64,
    /// Damper journal eccentricity ratio e / c_sf.
    pub eccentricity_ratio: f64,
    /// Rotor-centre position at this bearing's plane relative to the housing centre [m].
    pub rotor_position_m: [f64; 2],
    pub rotor_velocity_m_s: [f64; 2],
}

/// The bottom bearing's axial shoulder contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxialState {
    pub penetration_m: f64,
    pub penetration_rate_m_s: f64,
    /// Axial contact force F_cz [N].
    pub force_n: f64,
    /// Friction force at the effective radius [N] (torque T_za = force × radius).
    pub friction_force_n: f64,
    /// Relative surface speed at the effective radius, R_a (ω_r − ω_b) [m/s].
    pub relative_velocity_m_s: f64,
    /// Face friction power, friction force × relative velocity [W].
    pub rub_power_w: f64,
}

/// Everything the last right-hand-side evaluation computed that a caller may want.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    pub time_s: f64,
    pub catcher: [CatcherState; 2],
    pub axial: AxialState,
    /// Rotor spin speed [rad/s].
    pub rotor_speed_rad_s: f64,
}

/// Geometry of one radial contact at the evaluated point.
#[derive(Debug, Clone, Copy, Default)]
struct RadialGeom {
    z: f64,
    n: [f64; 2],
    t: [f64; 2],
    delta: f64,
    dv: [f64; 2],
}

/// The physics of the drop: parameters, sub-models and the cache of the last evaluation.
pub struct FlywheelModel {
    pub p: ModelParams,
    pub bearing: BearingStiffness,
    pub film: FilmModel,
    pub thermal: ThermalNetwork,
    /// Stiffness of one ball/race contact for the thermally induced load (Eq. 21) [N/m^1.5].
    induced_load_stiffness: f64,
    pub loads: ExternalLoads,
    /// Magnetic bearings, when a rig drives them (None in an offline drop).
    pub amb: Option<AmbActuators>,
    /// Axial offsets of the catcher planes, top (−l1) and bottom (+l2) [m].
    z_cb: [f64; 2],
    /// Axial offsets of the magnetic-bearing planes [m].
    z_mb: [f64; 2],
    /// cot of the nominal bearing contact angle (Palmgren's equivalent load).
    cot_contact_angle: f64,
    /// Relative ball/raceway expansion per kelvin of each node's rise (m/K), Eqs. 18–21.
    induced_expansion_per_k: [f64; NT],
    bearing_speed_dependent: bool,
    /// Spin inertia I_b of each inner-race assembly (`catcher.race_spin_inertia`) [kg m²].
    race_moi_kg_m2: f64,
    /// The configured (eccentricity, phase) of the motor's and flywheel's unbalance.
    base_unbalance: [(f64, f64); 2],
    /// (cos, sin) of the motor's and the flywheel's unbalance phase.
    unbalance_phase: [[f64; 2]; 2],
    pub(crate) diag: Diagnostics,
    geom: [RadialGeom; 2],
}

/// Why the model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("catcher-bearing stiffness: {0}")]
    Bearing(#[from] BearingError),
    #[error("squeeze-film damper: {0}")]
    Damper(#[from] SfdError),
    #[error("squeeze-film damper table: {0}")]
    FilmTable(#[from] TableError),
    #[error("thermal network: {0}")]
    Thermal(#[from] ThermalError),
}

impl FlywheelModel {
    /// Builds the model; fails if the bearing-stiffness table cannot be solved or the damper
    /// mesh cannot be built. A tabulated film (`finite_element_table`) builds its own table.
    pub fn new(p: ModelParams) -> Result<Self, ModelError> {
        Self::with_film_tables(p, &FilmTables::new())
    }

    /// [`FlywheelModel::new`], taking a tabulated film's table from `tables` (built there on
    /// first request): what builds models one after another shares one table.
    pub fn with_film_tables(p: ModelParams, tables: &FilmTables) -> Result<Self, ModelError> {
        let bearing = BearingStiffness::from_params(&p.bearing)?;
        let bearing_speed_dependent = matches!(bearing, BearingStiffness::Table(_));
        let thermal = ThermalNetwork::new(&p.thermal)?;
        // Eq. 21 needs one contact's stiffness: ε is the approach at each of the ball's two
        // contacts, so k = 2^1.5 K_n with K_n the series stiffness of both
        // (`thermal::thermally_induced_load_n`).
        let (k_i, k_o) =
            crate::model::ball_bearing::BallBearing::new(&p.bearing.geometry)?.contact_stiffness_n_per_m1_5();
        let k_n = (k_i.powf(-2.0 / 3.0) + k_o.powf(-2.0 / 3.0)).powf(-1.5);
        let induced_load_stiffness = 2f64.powf(1.5) * k_n;
        let sf = &p.sfd;
        let film = match sf.model {
            DamperModelKind::ShortBearing => FilmModel::Short(ShortBearingSfd {
                radius_m: sf.journal_radius_m,
                length_m: sf.length_m,
                clearance_m: sf.clearance_m,
            }),
            DamperModelKind::FiniteElement | DamperModelKind::FiniteElementTable => {
                let geom = sf.geometry();
                let mesh =
                    Mesh { n_circ: sf.fe_mesh_circumferential as usize, n_axial: sf.fe_mesh_axial as usize };
                let opts = FeSfdOptions {
                    mesh,
                    refactor_fraction: sf.fe_refactor_fraction,
                    refactor_criterion: sf.fe_refactor_criterion,
                    cavitation_rule: sf.fe_cavitation_rule,
                    ..FeSfdOptions::default()
                };
                let one = || FeSfd::with_options(geom, opts);
                let mut films = FeFilms::new(
                    [one()?, one()?],
                    sf.fe_update_interval_s,
                    sf.fe_update_displacement_fraction * sf.clearance_m,
                    sf.fe_update_velocity_fraction,
                    sf.fe_rest_velocity_m_s,
                );
                if sf.model == DamperModelKind::FiniteElementTable {
                    // Up to the cutoff, where the film is switched off (an event).
                    films.table = Some(tables.get(geom, opts, sf.fe_table, sf.cutoff_eccentricity)?);
                }
                FilmModel::FiniteElement(Box::new(films))
            }
        };
        let (z_cb, z_mb) = (p.rotor.catcher_planes_m(), p.rotor.mb_planes_m());
        let contact_angle_rad = p.bearing.geometry.contact_angle_deg.to_radians();
        let cot_contact_angle = 1.0 / contact_angle_rad.tan();
        let phase = |deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            [c, s]
        };
        let unbalance_phase = [phase(p.motor.unbalance_phase_deg), phase(p.flywheel.unbalance_phase_deg)];
        let base_unbalance = [
            (p.motor.unbalance_eccentricity_m, p.motor.unbalance_phase_deg),
            (p.flywheel.unbalance_eccentricity_m, p.flywheel.unbalance_phase_deg),
        ];
        let induced_expansion_per_k = std::array::from_fn(|k| {
            let mut unit = [0.0; NT];
            unit[k] = 1.0;
            relative_expansion_of_rises_m(&p.thermal, &unit, contact_angle_rad.cos())
        });
        let race_moi_kg_m2 = p.catcher.race_polar_moi_kg_m2();
        Ok(Self {
            p,
            bearing,
            film,
            thermal,
            induced_load_stiffness,
            loads: ExternalLoads::default(),
            amb: None,
            z_cb,
            z_mb,
            cot_contact_angle,
            induced_expansion_per_k,
            bearing_speed_dependent,
            race_moi_kg_m2,
            unbalance_phase,
            base_unbalance,
            diag: Diagnostics::default(),
            geom: [RadialGeom::default(); 2],
        })
    }

    /// Diagnostics of the last right-hand-side evaluation.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// Changes the motor's (`flywheel = false`) or the flywheel's unbalance: a mass loss, say.
    pub fn set_unbalance(&mut self, flywheel: bool, eccentricity_m: f64, phase_deg: f64) {
        let (s, c) = phase_deg.to_radians().sin_cos();
        let i = usize::from(flywheel);
        self.unbalance_phase[i] = [c, s];
        let body = if flywheel { &mut self.p.flywheel } else { &mut self.p.motor };
        body.unbalance_eccentricity_m = eccentricity_m;
        body.unbalance_phase_deg = phase_deg;
    }

    /// Puts a body's unbalance back to its configured value.
    pub fn restore_unbalance(&mut self, flywheel: bool) {
        let (e, ph) = self.base_unbalance[usize::from(flywheel)];
        self.set_unbalance(flywheel, e, ph);
    }

    /// Axial offsets of the catcher-bearing planes (top, bottom), +z down [m].
    pub fn catcher_planes_m(&self) -> [f64; 2] {
        self.z_cb
    }

    /// Axial offsets of the magnetic-bearing planes (top, bottom), +z down [m].
    pub fn mb_planes_m(&self) -> [f64; 2] {
        self.z_mb
    }
}
