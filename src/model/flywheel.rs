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

use crate::model::ball_bearing::BearingError;
use crate::model::bearing::BearingStiffness;
use crate::model::contact::{hertz_energy_j, hunt_crossley_force_n, Friction};
use crate::model::damper::{FeFilms, FilmModel, ShortBearingSfd};
use crate::model::losses;
use crate::model::params::DamperModelKind;
use crate::model::params::{HubParams, RigParams};
use crate::model::planar_norm;
use crate::model::sfd_fe::{FeSfd, FeSfdOptions, Mesh, SfdError};
use crate::model::sfd_table::{FilmTable, TableError};
use crate::model::thermal::{self, HeatInputs, ThermalError, ThermalNetwork, ThermalParams};

/// Number of generalised coordinates.
pub const NQ: usize = 28;
/// Number of power quadratures appended to the state.
pub const NACC: usize = 13;
/// Thermal nodes of one catcher bearing's network.
pub const NT: usize = thermal::NODES;
/// State length: coordinates, rates, quadratures, then the two thermal networks' temperatures.
pub const N: usize = 2 * NQ + NACC + 2 * NT;
/// Index of the first node temperature [°C] of catcher j's network (node order of
/// [`thermal::NODE_NAMES`]).
pub const TEMP: [usize; 2] = [2 * NQ + NACC, 2 * NQ + NACC + NT];
/// Number of event functions.
pub const NE: usize = 10;
/// Coordinates of the stiff block the Rosenbrock-W integrator treats implicitly: the inner- and
/// outer-race x, y of both catcher bearings, the bottom races' z, and the rotor's x, y, z, θx, θy.
/// The races' modes (a 24 g inner race between the bearing and the Hertz contact, the outer race
/// on the housing stop) are the system's 15–41 kHz; without them the fastest mode is ≈ 5 kHz
/// (finite-difference eigenvalues of the whole system at states through case I-3). The rotor is
/// in the block because the contacts couple it to the races as stiffly as the races to it
/// (∂a_race/∂x_rotor ≈ k_c/m_race ≈ 4e10 s⁻²): left explicit, it carries the stiff modes' error.
pub const NB: usize = 15;

/// Indices of the generalised coordinates (rates are at `NQ + index`).
pub mod ix {
    pub const XR: usize = 0;
    pub const YR: usize = 1;
    pub const ZR: usize = 2;
    pub const TXR: usize = 3;
    pub const TYR: usize = 4;
    pub const PHR: usize = 5;
    pub const XM: usize = 6;
    pub const ZM: usize = 8;
    pub const XF: usize = 11;
    pub const ZF: usize = 13;
    /// Start of the motor's block (x, y, z, θx, θy).
    pub const MOTOR: usize = 6;
    /// Start of the flywheel's block (x, y, z, θx, θy).
    pub const FLYWHEEL: usize = 11;
    /// Inner race x of catcher j: `INNER[j]`, y at +1.
    pub const INNER: [usize; 2] = [16, 21];
    /// Outer race x of catcher j, y at +1.
    pub const OUTER: [usize; 2] = [18, 23];
    /// Inner-race spin angle of catcher j.
    pub const SPIN: [usize; 2] = [20, 25];
    /// Bottom inner-race z.
    pub const ZI2: usize = 26;
    /// Bottom outer-race z.
    pub const ZO2: usize = 27;
}

/// Indices of the power quadratures in the state vector (each the time integral of a power or
/// force, starting at zero).
pub mod acc {
    use super::NQ;
    /// Rub heat of catcher j's radial rotor/inner-race contact (Eq. 15) [J].
    pub const RUB: [usize; 2] = [2 * NQ, 2 * NQ + 1];
    /// Drag-torque heat of catcher j [J].
    pub const DRAG: [usize; 2] = [2 * NQ + 2, 2 * NQ + 3];
    /// Impulse of the radial normal force at catcher j [N s].
    pub const IMPULSE: [usize; 2] = [2 * NQ + 4, 2 * NQ + 5];
    /// Energy dissipated by both squeeze films [J].
    pub const FILM: usize = 2 * NQ + 6;
    /// Energy dissipated by the contacts' Hunt–Crossley damping [J].
    pub const CONTACT_DAMPING: usize = 2 * NQ + 7;
    /// Energy dissipated by hub, bearing, o-ring and support damping [J].
    pub const STRUCTURAL_DAMPING: usize = 2 * NQ + 8;
    /// Work done on the system by unbalance forcing, external loads and the non-conservative
    /// (skew) part of the hubs' cross-coupled stiffness [J].
    pub const EXTERNAL_WORK: usize = 2 * NQ + 9;
    /// Impulse of the bottom catcher bearing's axial contact force [N s].
    pub const AXIAL_IMPULSE: usize = 2 * NQ + 10;
    /// Heat convected to ambient by both thermal networks [J].
    pub const CONVECTED: usize = 2 * NQ + 11;
    /// Friction heat of the bottom catcher bearing's axial face (rotor shoulder on the inner
    /// race), which Eq. 15 leaves out and the thermal network takes in [J].
    pub const AXIAL_RUB: usize = 2 * NQ + 12;
}

/// The event functions, by index.
pub mod ev {
    pub const RADIAL_CONTACT: [usize; 2] = [0, 1];
    pub const AXIAL_CONTACT: usize = 2;
    pub const RADIAL_FRICTION: [usize; 2] = [3, 4];
    pub const AXIAL_FRICTION: usize = 5;
    pub const FILM_CUTOFF: [usize; 2] = [6, 7];
    pub const HOUSING: [usize; 2] = [8, 9];
}

/// The ball/raceway relative expansion (m) of Eqs. 18–21 for node temperature rises `rise_k` over
/// the initial temperature: outer raceway growth (journal and outer race as one ring), inner
/// raceway growth, ball growth, combined along the contact line of cosine `cos_contact_angle`.
pub fn relative_expansion_of_rises_m(tp: &ThermalParams, rise_k: &[f64; NT], cos_contact_angle: f64) -> f64 {
    let eps_i =
        thermal::inner_race_expansion_m(tp, rise_k[thermal::INNER_RACE], rise_k[thermal::INNER_LUBRICANT]);
    let eps_e =
        thermal::outer_race_expansion_m(tp, rise_k[thermal::OUTER_LUBRICANT], rise_k[thermal::JOURNAL]);
    let eps_b = thermal::ball_expansion_m(tp, rise_k[thermal::BALL]);
    thermal::relative_expansion_m(eps_b, eps_i, eps_e, cos_contact_angle)
}

/// Rotor/inner-race kinematics of one catcher bearing (see `FlywheelModel::radial_kinematics`).
pub(crate) struct RadialKinematics {
    z: f64,
    pr: [f64; 2],
    pv: [f64; 2],
    b: [f64; 2],
    bv: [f64; 2],
    dv: [f64; 2],
    delta: f64,
    n: [f64; 2],
    t: [f64; 2],
    /// Penetration (m, > 0 in contact).
    pub(crate) s: f64,
    /// Tangential slip velocity of the journal on the bore (m/s).
    pub(crate) v_rel: f64,
}

/// The discrete state of the hybrid system.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Modes {
    pub radial_contact: [bool; 2],
    pub radial_friction: [Friction; 2],
    pub axial_contact: bool,
    pub axial_friction: Friction,
    /// Film force active (eccentricity ratio below the cut-off).
    pub film_on: [bool; 2],
    /// Damper journal touching the housing.
    pub housing_contact: [bool; 2],
}

impl Modes {
    /// Released from levitation: nothing touches, both films active.
    pub fn free() -> Self {
        Modes { film_on: [true, true], ..Default::default() }
    }
}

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

/// Mechanical energy of a state, by kind [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    pub kinetic_j: f64,
    pub gravity_j: f64,
    pub elastic_j: f64,
}

impl Energy {
    pub fn total_j(&self) -> f64 {
        self.kinetic_j + self.gravity_j + self.elastic_j
    }
}

/// The physics of the drop: parameters, sub-models and the cache of the last evaluation.
pub struct FlywheelModel {
    pub p: RigParams,
    pub bearing: BearingStiffness,
    pub film: FilmModel,
    pub thermal: ThermalNetwork,
    thermal_params: ThermalParams,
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

/// Indices of the three frictional contacts in the stick solve.
pub(crate) const FRICTION_TOP: usize = 0;
pub(crate) const FRICTION_BOTTOM: usize = 1;
pub(crate) const FRICTION_AXIAL: usize = 2;

impl FlywheelModel {
    /// Builds the model; fails if the bearing-stiffness table cannot be solved or the damper
    /// mesh cannot be built.
    pub fn new(p: RigParams) -> Result<Self, ModelError> {
        let bearing = BearingStiffness::from_params(&p.bearing)?;
        let bearing_speed_dependent = matches!(bearing, BearingStiffness::Table(_));
        let thermal_params = p.thermal_params();
        let thermal = ThermalNetwork::new(&thermal_params)?;
        // Eq. 21 needs one contact's stiffness: ε is the approach at each of the ball's two
        // contacts, so k = 2^1.5 K_n with K_n the series stiffness of both (thermal.rs).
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
                    ..FeSfdOptions::default()
                };
                let one = || FeSfd::with_options(geom, opts);
                let mut films = FeFilms::new(
                    [one()?, one()?],
                    sf.fe_update_interval_s,
                    sf.fe_update_displacement_fraction * sf.clearance_m,
                    sf.fe_rest_velocity_m_s,
                );
                if sf.model == DamperModelKind::FiniteElementTable {
                    // Up to the cutoff, where the film is switched off (an event).
                    films.table = Some(FilmTable::shared(geom, opts, sf.fe_table, sf.cutoff_eccentricity)?);
                }
                FilmModel::FiniteElement(Box::new(films))
            }
        };
        let z_cb = [-p.rotor.top_catcher_offset_m, p.rotor.bottom_catcher_offset_m];
        let z_mb = [-p.rotor.top_mb_offset_m, p.rotor.bottom_mb_offset_m];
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
            relative_expansion_of_rises_m(&thermal_params, &unit, contact_angle_rad.cos())
        });
        let race_moi_kg_m2 = p.catcher.race_polar_moi_kg_m2();
        Ok(Self {
            p,
            bearing,
            film,
            thermal,
            thermal_params,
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

    /// Node temperatures of catcher j's thermal network [°C], in [`thermal::NODE_NAMES`] order.
    #[inline]
    pub fn temperatures(y: &[f64; N], j: usize) -> [f64; NT] {
        let mut t = [0.0; NT];
        t.copy_from_slice(&y[TEMP[j]..TEMP[j] + NT]);
        t
    }

    /// Damper-oil viscosity of catcher j at its film temperature, μ_i exp(−β ΔT) [Pa s].
    #[inline]
    pub fn film_viscosity_pa_s(&self, y: &[f64; N], j: usize) -> f64 {
        let dt = y[TEMP[j] + thermal::FILM] - self.p.scenario.initial_temperature_c;
        thermal::oil_viscosity_pa_s(
            self.p.sfd.viscosity_pa_s,
            self.thermal_params.damper_oil_viscosity_beta_per_c,
            dt,
        )
    }

    /// Thermally induced ball load (Eqs. 18–21) from node temperatures [N]. The relative
    /// expansion is linear in the node rises (Eqs. 18–20 and the text after Eq. 21), so it is the
    /// dot product of the rises with `induced_expansion_per_k`, the expansion each node's unit
    /// rise gives (from [`relative_expansion_of_rises_m`], at construction).
    fn induced_load_n(&self, temps: &[f64; NT]) -> f64 {
        let t0 = self.p.scenario.initial_temperature_c;
        let mut eps = 0.0;
        for k in 0..NT {
            eps += self.induced_expansion_per_k[k] * (temps[k] - t0);
        }
        thermal::thermally_induced_load_n(self.induced_load_stiffness, eps)
    }

    /// Axial offsets of the catcher-bearing planes (top, bottom), +z down [m].
    pub fn catcher_planes_m(&self) -> [f64; 2] {
        self.z_cb
    }

    /// Axial offsets of the magnetic-bearing planes (top, bottom), +z down [m].
    pub fn mb_planes_m(&self) -> [f64; 2] {
        self.z_mb
    }

    /// Rotor-centre position and velocity at axial offset z [m, m/s].
    #[inline]
    pub fn rotor_point(y: &[f64; N], z: f64) -> ([f64; 2], [f64; 2]) {
        let v = NQ;
        (
            [y[ix::XR] + z * y[ix::TYR], y[ix::YR] - z * y[ix::TXR]],
            [y[v + ix::XR] + z * y[v + ix::TYR], y[v + ix::YR] - z * y[v + ix::TXR]],
        )
    }

    /// The rotor/inner-race geometry of catcher `j` at state `y`. [`FlywheelModel::eval`] and the
    /// state-only event values (`HybridSystem::state_event_value` in `crate::sim::system`) both use it, so an event's
    /// value is the same number whichever computed it.
    #[inline(always)]
    pub(crate) fn radial_kinematics(&self, y: &[f64; N], j: usize) -> RadialKinematics {
        let v = NQ;
        let cb = &self.p.catcher;
        let z = self.z_cb[j];
        let (pr, pv) = Self::rotor_point(y, z);
        let ii = ix::INNER[j];
        let b = [y[ii], y[ii + 1]];
        let bv = [y[v + ii], y[v + ii + 1]];
        let d = [pr[0] - b[0], pr[1] - b[1]];
        let dv = [pv[0] - bv[0], pv[1] - bv[1]];
        let delta = planar_norm(d[0], d[1]);
        let n = if delta > 0.0 {
            let inv = 1.0 / delta;
            [d[0] * inv, d[1] * inv]
        } else {
            [1.0, 0.0]
        };
        let t = [-n[1], n[0]];
        let v_rel = t[0] * dv[0] + t[1] * dv[1] + self.p.rotor.journal_radius_m * y[v + ix::PHR]
            - cb.bore_radius_m * y[v + ix::SPIN[j]];
        RadialKinematics { z, pr, pv, b, bv, dv, delta, n, t, s: delta - cb.radial_clearance_m, v_rel }
    }

    /// Penetration of the rotor shoulder into the bottom inner race's face (m, > 0 in contact).
    #[inline]
    pub(crate) fn axial_penetration_m(&self, y: &[f64; N]) -> f64 {
        y[ix::ZR] - y[ix::ZI2] - self.p.catcher.axial_clearance_m
    }

    /// Slip velocity of the axial contact at its friction radius (m/s).
    #[inline]
    pub(crate) fn axial_relative_velocity_m_s(&self, y: &[f64; N]) -> f64 {
        self.p.contact.axial_friction_radius_m * (y[NQ + ix::PHR] - y[NQ + ix::SPIN[1]])
    }

    /// Distance of catcher `j`'s outer race from the damper's centre (m).
    #[inline]
    pub(crate) fn outer_race_eccentricity_m(y: &[f64; N], j: usize) -> f64 {
        let io = ix::OUTER[j];
        planar_norm(y[io], y[io + 1])
    }

    /// Adds the acceleration increments of a friction force `f` at contact `k` to `a`
    /// (indexed like the coordinates). Radial: `−f t` on the rotor at the catcher plane and
    /// `+f t` on the inner race, torques `−R_r f` and `+R_b f`. Axial: torques `∓ R_a f`.
    #[inline]
    fn add_friction(&self, k: usize, f: f64, a: &mut [f64]) {
        let r = &self.p.rotor;
        let cb = &self.p.catcher;
        let i_sys = r.system_polar_moi_kg_m2;
        let i_b = self.race_moi_kg_m2;
        if k == FRICTION_AXIAL {
            let ra = self.p.contact.axial_friction_radius_m;
            a[ix::PHR] -= f * ra / i_sys;
            a[ix::SPIN[1]] += f * ra / i_b;
            return;
        }
        let g = &self.geom[k];
        let (fx, fy) = (-f * g.t[0], -f * g.t[1]);
        a[ix::XR] += fx / r.mass_kg;
        a[ix::YR] += fy / r.mass_kg;
        // Moments of a force (fx, fy) applied at axial offset z: M_x = −z f_y, M_y = z f_x.
        a[ix::TXR] += -g.z * fy / r.transverse_moi_kg_m2;
        a[ix::TYR] += g.z * fx / r.transverse_moi_kg_m2;
        a[ix::PHR] -= r.journal_radius_m * f / i_sys;
        let ii = ix::INNER[k];
        a[ii] += f * g.t[0] / cb.inner_race_mass_kg;
        a[ii + 1] += f * g.t[1] / cb.inner_race_mass_kg;
        a[ix::SPIN[k]] += cb.bore_radius_m * f / i_b;
    }

    /// The part of contact k's relative tangential acceleration that is linear in the
    /// accelerations `a`.
    #[inline]
    fn rel_accel_linear(&self, k: usize, a: &[f64]) -> f64 {
        let r = &self.p.rotor;
        if k == FRICTION_AXIAL {
            return self.p.contact.axial_friction_radius_m * (a[ix::PHR] - a[ix::SPIN[1]]);
        }
        let g = &self.geom[k];
        let ii = ix::INNER[k];
        let ax = a[ix::XR] + g.z * a[ix::TYR] - a[ii];
        let ay = a[ix::YR] - g.z * a[ix::TXR] - a[ii + 1];
        g.t[0] * ax + g.t[1] * ay + r.journal_radius_m * a[ix::PHR]
            - self.p.catcher.bore_radius_m * a[ix::SPIN[k]]
    }

    /// The velocity-dependent part of contact k's relative tangential acceleration:
    /// d/dt (t·Δv) = ṫ·Δv + t·Δa with ṫ = −α̇ n and α̇ = (t·Δv)/δ.
    #[inline]
    fn rel_accel_velocity_term(&self, k: usize) -> f64 {
        if k == FRICTION_AXIAL {
            return 0.0;
        }
        let g = &self.geom[k];
        if g.delta <= 0.0 {
            return 0.0;
        }
        let tv = g.t[0] * g.dv[0] + g.t[1] * g.dv[1];
        let nv = g.n[0] * g.dv[0] + g.n[1] * g.dv[1];
        -tv * nv / g.delta
    }

    fn hub(
        h: &HubParams,
        d: [f64; 2],
        dd: [f64; 2],
        rot: [f64; 2],
        drot: [f64; 2],
    ) -> ([f64; 2], [f64; 2], f64, f64) {
        // Force and moment on the body, the damping power, and the skew-stiffness power.
        let f = [
            -(h.kt_xx_n_per_m * d[0] + h.kt_xy_n_per_m * d[1]) - h.ct_x_n_s_per_m * dd[0],
            -(h.kt_yx_n_per_m * d[0] + h.kt_yy_n_per_m * d[1]) - h.ct_y_n_s_per_m * dd[1],
        ];
        let m = [
            -(h.kr_xx_n_m_per_rad * rot[0] + h.kr_xy_n_m_per_rad * rot[1]) - h.cr_x_n_m_s_per_rad * drot[0],
            -(h.kr_yx_n_m_per_rad * rot[0] + h.kr_yy_n_m_per_rad * rot[1]) - h.cr_y_n_m_s_per_rad * drot[1],
        ];
        let damping = h.ct_x_n_s_per_m * dd[0] * dd[0]
            + h.ct_y_n_s_per_m * dd[1] * dd[1]
            + h.cr_x_n_m_s_per_rad * drot[0] * drot[0]
            + h.cr_y_n_m_s_per_rad * drot[1] * drot[1];
        // The skew part of K, s = (K_xy − K_yx)/2, applies −[0 s; −s 0] d and does work.
        let st = 0.5 * (h.kt_xy_n_per_m - h.kt_yx_n_per_m);
        let sr = 0.5 * (h.kr_xy_n_m_per_rad - h.kr_yx_n_m_per_rad);
        let skew =
            (-st * d[1]) * dd[0] + (st * d[0]) * dd[1] + (-sr * rot[1]) * drot[0] + (sr * rot[0]) * drot[1];
        (f, m, damping, skew)
    }

    /// Evaluates the right-hand side; fills `self.diag`.
    pub fn eval(&mut self, t: f64, y: &[f64; N], modes: &Modes, dy: &mut [f64; N]) {
        let v = NQ;
        let rp = &self.p.rotor;
        let cb = &self.p.catcher;
        let ct = &self.p.contact;
        let g_acc = self.p.scenario.gravity_m_s2;
        let spin = y[v + ix::PHR];
        let (sin_phi, cos_phi) = crate::model::spin_sin_cos(y[ix::PHR]);

        // Forces and moments on the rotor, summed as we go.
        let mut fr = [0.0_f64; 3];
        let mut mr = [0.0_f64; 2];
        let mut structural = 0.0;
        let mut external = 0.0;
        let mut contact_damping = 0.0;

        dy[..NQ].copy_from_slice(&y[v..v + NQ]);
        for i in 0..NQ {
            dy[v + i] = 0.0;
        }

        // Hubs: motor and flywheel.
        for (bi, (base, body)) in
            [(ix::MOTOR, &self.p.motor), (ix::FLYWHEEL, &self.p.flywheel)].into_iter().enumerate()
        {
            let dz = body.axial_offset_m;
            let d = [y[base] - y[ix::XR] - dz * y[ix::TYR], y[base + 1] - y[ix::YR] + dz * y[ix::TXR]];
            let dd = [
                y[v + base] - y[v + ix::XR] - dz * y[v + ix::TYR],
                y[v + base + 1] - y[v + ix::YR] + dz * y[v + ix::TXR],
            ];
            let rot = [y[base + 3] - y[ix::TXR], y[base + 4] - y[ix::TYR]];
            let drot = [y[v + base + 3] - y[v + ix::TXR], y[v + base + 4] - y[v + ix::TYR]];
            let (f, m, damp, skew) = Self::hub(&body.hub, d, dd, rot, drot);
            let h = &body.hub;
            let dza = y[base + 2] - y[ix::ZR];
            let dzv = y[v + base + 2] - y[v + ix::ZR];
            let fz = -h.axial_stiffness_n_per_m * dza - h.axial_damping_n_s_per_m * dzv;
            structural += damp + h.axial_damping_n_s_per_m * dzv * dzv;
            external += skew;
            // Unbalance: the mass centre runs e ahead of the geometric centre at the spin angle
            // plus the body's phase.
            let [cp, sp] = self.unbalance_phase[bi];
            let fu = body.mass_kg * body.unbalance_eccentricity_m * spin * spin;
            let fux = fu * (cos_phi * cp - sin_phi * sp);
            let fuy = fu * (sin_phi * cp + cos_phi * sp);
            external += fux * y[v + base] + fuy * y[v + base + 1];

            let m_b = body.mass_kg;
            dy[v + base] = (f[0] + fux) / m_b;
            dy[v + base + 1] = (f[1] + fuy) / m_b;
            dy[v + base + 2] = fz / m_b + g_acc;
            let (it, ip) = (body.transverse_moi_kg_m2, body.polar_moi_kg_m2);
            dy[v + base + 3] = (m[0] - ip * spin * y[v + base + 4]) / it;
            dy[v + base + 4] = (m[1] + ip * spin * y[v + base + 3]) / it;

            // Reactions on the rotor, the translational one applied at axial offset dz.
            fr[0] -= f[0];
            fr[1] -= f[1];
            fr[2] -= fz;
            mr[0] += -dz * (-f[1]);
            mr[1] += dz * (-f[0]);
            mr[0] -= m[0];
            mr[1] -= m[1];
        }

        // Magnetic-bearing (external) loads at their planes.
        for j in 0..2 {
            let f = self.loads.mb_force_n[j];
            let z = self.z_mb[j];
            fr[0] += f[0];
            fr[1] += f[1];
            mr[0] += -z * f[1];
            mr[1] += z * f[0];
            let (_, pv) = Self::rotor_point(y, z);
            external += f[0] * pv[0] + f[1] * pv[1];
        }
        fr[2] += self.loads.axial_force_n;
        external += self.loads.axial_force_n * y[v + ix::ZR];
        if let Some(a) = &self.amb {
            for j in 0..2 {
                let z = self.z_mb[j];
                let (pp, pv) = Self::rotor_point(y, z);
                let mut f = [0.0; 2];
                for k in 0..2 {
                    let c = a.coil_current_a[2 * j + k];
                    f[k] = a.laws[0].force_n(c[0], c[1], pp[k]);
                }
                fr[0] += f[0];
                fr[1] += f[1];
                mr[0] += -z * f[1];
                mr[1] += z * f[0];
                external += f[0] * pv[0] + f[1] * pv[1];
            }
            let c = a.coil_current_a[amb_axis::AXIAL];
            let fz = a.laws[1].force_n(c[0], c[1], y[ix::ZR]);
            fr[2] += fz;
            external += fz * y[v + ix::ZR];
        }
        external += self.loads.spin_torque_n_m * spin;
        // Side load F_sl: on the rotor's x axis through its mass centre (Appendix A).
        let f_sl = self.p.scenario.side_load_n;
        fr[0] += f_sl;
        external += f_sl * y[v + ix::XR];

        // Axial contact at the bottom catcher bearing (rotor shoulder on the inner-race face).
        let s_a = self.axial_penetration_m(y);
        let sd_a = y[v + ix::ZR] - y[v + ix::ZI2];
        let (f_cz, f_cz_elastic) = if modes.axial_contact {
            hunt_crossley_force_n(
                ct.axial_stiffness_n_per_m_pow,
                ct.exponent,
                ct.hunt_crossley_alpha_s_per_m,
                s_a,
                sd_a,
            )
        } else {
            (0.0, 0.0)
        };
        contact_damping += (f_cz - f_cz_elastic) * sd_a;
        fr[2] -= f_cz;

        // Catcher bearings.
        let mut rub = [0.0_f64; 2];
        let mut drag = [0.0_f64; 2];
        let mut film_power = 0.0;
        // Bearing stiffness and its speed derivative per catcher, looked up once per evaluation.
        let mut k_race = [([0.0; 2], [0.0; 2]); 2];
        for j in 0..2 {
            let RadialKinematics { z, pr, pv, b, bv, dv, delta, n, t: tt, s, v_rel } =
                self.radial_kinematics(y, j);
            let ii = ix::INNER[j];
            let io = ix::OUTER[j];
            self.geom[j] = RadialGeom { z, n, t: tt, delta, dv };
            let sd = n[0] * dv[0] + n[1] * dv[1];
            let w_b = y[v + ix::SPIN[j]];
            let (f_n, f_n_elastic) = if modes.radial_contact[j] {
                hunt_crossley_force_n(
                    ct.radial_stiffness_n_per_m_pow,
                    ct.exponent,
                    ct.hunt_crossley_alpha_s_per_m,
                    s,
                    sd,
                )
            } else {
                (0.0, 0.0)
            };
            contact_damping += (f_n - f_n_elastic) * sd;
            // Normal force: −F_n n on the rotor at plane z, +F_n n on the inner race.
            let (fx, fy) = (-f_n * n[0], -f_n * n[1]);
            fr[0] += fx;
            fr[1] += fy;
            mr[0] += -z * fy;
            mr[1] += z * fx;

            // Bearing between the races.
            let (k, dk) = self.bearing.at_with_speed_derivative(w_b);
            k_race[j] = (k, dk);
            let k_r = k[0];
            let o = [y[io], y[io + 1]];
            let ov = [y[v + io], y[v + io + 1]];
            let dio = [b[0] - o[0], b[1] - o[1]];
            let dvio = [bv[0] - ov[0], bv[1] - ov[1]];
            let c_b = cb.bearing_damping_n_s_per_m;
            let fb = [k_r * dio[0] + c_b * dvio[0], k_r * dio[1] + c_b * dvio[1]];
            structural += c_b * (dvio[0] * dvio[0] + dvio[1] * dvio[1]);
            let bearing_load = k_r * planar_norm(dio[0], dio[1]);

            // Outer race support: o-ring, squeeze film, housing.
            let sf = &self.p.sfd;
            let e = Self::outer_race_eccentricity_m(y, j);
            let mut fs = [
                -sf.oring_stiffness_n_per_m * o[0] - sf.oring_damping_n_s_per_m * ov[0],
                -sf.oring_stiffness_n_per_m * o[1] - sf.oring_damping_n_s_per_m * ov[1],
            ];
            structural += sf.oring_damping_n_s_per_m * (ov[0] * ov[0] + ov[1] * ov[1]);
            let mut film = [0.0; 2];
            let mut fpow = 0.0;
            if modes.film_on[j] {
                let ff = match &self.film {
                    FilmModel::Short(d) => d.force(o[0], o[1], ov[0], ov[1], self.film_viscosity_pa_s(y, j)),
                    FilmModel::FiniteElement(f) => f.force(j, o, ov),
                };
                film = [ff.fx_n, ff.fy_n];
                fpow = ff.power_w;
            }
            fs[0] += film[0];
            fs[1] += film[1];
            if modes.housing_contact[j] && e > 0.0 {
                let pen = e - sf.clearance_m;
                let fh = sf.housing_contact_stiffness_n_per_m * pen.max(0.0);
                fs[0] -= fh * o[0] / e;
                fs[1] -= fh * o[1] / e;
            }
            film_power += fpow;

            // Drag torque: Palmgren's load and viscous terms summed over the pair's two rows.
            // Eq. 13's F_ex is the *external* load on the bearing, not its internal preload: the
            // rotor's radial contact force F_n (a side load reaches the bearing through it),
            // shared by the two rows, and at the bottom the shoulder's thrust F_cz, carried by
            // the row it loads (the other row's external thrust is nil in a DB pair).
            let thrust = if j == 1 { f_cz } else { 0.0 };
            let lp = &self.p.losses;
            let dm = self.p.bearing.geometry.pitch_diameter_m;
            let cot = self.cot_contact_angle;
            // Eq. 22: the thermally induced load adds to each row's external load.
            let induced = self.induced_load_n(&Self::temperatures(y, j));
            let row = |fa: f64| {
                let feq = losses::angular_contact_equivalent_load_n(fa, 0.5 * f_n, cot);
                losses::load_drag_torque_n_m(lp, dm, feq + induced)
            };
            // Without thrust both rows carry the same load: one evaluation (this runs every step).
            let t_load = if thrust == 0.0 { 2.0 * row(0.0) } else { row(thrust) + row(0.0) };
            let t_visc = 2.0 * losses::viscous_drag_torque_n_m(lp, dm, w_b);
            let t_d = (t_load + t_visc) * losses::smooth_sign(w_b, lp.regularisation_speed_rad_s);
            drag[j] = t_d * w_b;

            // Accelerations of the races (friction comes later as increments).
            let mi = cb.inner_race_mass_kg;
            let mo = cb.outer_race_mass_kg;
            dy[v + ii] = (f_n * n[0] - fb[0]) / mi;
            dy[v + ii + 1] = (f_n * n[1] - fb[1]) / mi;
            dy[v + io] = (fb[0] + fs[0]) / mo;
            dy[v + io + 1] = (fb[1] + fs[1]) / mo;
            dy[v + ix::SPIN[j]] = -t_d / self.race_moi_kg_m2;

            self.diag.catcher[j] = CatcherState {
                penetration_m: s,
                penetration_rate_m_s: sd,
                normal_force_n: f_n,
                friction_force_n: 0.0,
                normal: n,
                relative_velocity_m_s: v_rel,
                rub_power_w: 0.0,
                drag_torque_n_m: t_d,
                drag_power_w: drag[j],
                race_speed_rad_s: w_b,
                bearing_radial_load_n: bearing_load,
                induced_load_n: induced,
                support_force_n: fs,
                film_force_n: film,
                film_power_w: fpow,
                eccentricity_ratio: e / sf.clearance_m,
                rotor_position_m: pr,
                rotor_velocity_m_s: pv,
            };
        }

        // Axial bearing and support of the bottom catcher (the top one carries no thrust).
        let k_a = k_race[1].0[1];
        let dzio = y[ix::ZI2] - y[ix::ZO2];
        let dvzio = y[v + ix::ZI2] - y[v + ix::ZO2];
        let f_ba = k_a * dzio + cb.bearing_axial_damping_n_s_per_m * dvzio;
        let f_sa = -cb.axial_support_stiffness_n_per_m * y[ix::ZO2]
            - cb.axial_support_damping_n_s_per_m * y[v + ix::ZO2];
        structural += cb.bearing_axial_damping_n_s_per_m * dvzio * dvzio
            + cb.axial_support_damping_n_s_per_m * y[v + ix::ZO2] * y[v + ix::ZO2];
        dy[v + ix::ZI2] = (f_cz - f_ba) / cb.inner_race_mass_kg;
        dy[v + ix::ZO2] = (f_ba + f_sa) / cb.outer_race_mass_kg;

        // Rotor accelerations (without friction), with the rotor's own gyroscopic moments.
        dy[v + ix::XR] = fr[0] / rp.mass_kg;
        dy[v + ix::YR] = fr[1] / rp.mass_kg;
        dy[v + ix::ZR] = fr[2] / rp.mass_kg + g_acc;
        let (it, ip) = (rp.transverse_moi_kg_m2, rp.polar_moi_kg_m2);
        dy[v + ix::TXR] = (mr[0] - ip * spin * y[v + ix::TYR]) / it;
        dy[v + ix::TYR] = (mr[1] + ip * spin * y[v + ix::TXR]) / it;
        // The spin: the motor's torque here, the contacts' friction below as increments.
        dy[v + ix::PHR] = self.loads.spin_torque_n_m / rp.system_polar_moi_kg_m2;

        // Friction: slip forces first, then the rolling forces that keep the rolling contacts'
        // relative tangential accelerations at zero.
        let in_contact = [modes.radial_contact[0], modes.radial_contact[1], modes.axial_contact];
        let friction = [modes.radial_friction[0], modes.radial_friction[1], modes.axial_friction];
        let normal = [self.diag.catcher[0].normal_force_n, self.diag.catcher[1].normal_force_n, f_cz];
        let mut ft = [0.0_f64; 3];
        let mut stick = [false; 3];
        for k in 0..3 {
            if !in_contact[k] {
                continue;
            }
            match friction[k] {
                Friction::Slip(dir) => {
                    ft[k] = ct.mu_dynamic * normal[k] * dir as f64;
                    let acc = &mut dy[v..v + NQ];
                    self.add_friction(k, ft[k], acc);
                }
                Friction::Stick => stick[k] = true,
            }
        }
        let ns = stick.iter().filter(|s| **s).count();
        if ns > 0 {
            let mut idx = [0usize; 3];
            let mut m = 0;
            for k in 0..3 {
                if stick[k] {
                    idx[m] = k;
                    m += 1;
                }
            }
            let mut w = [[0.0_f64; 3]; 3];
            let mut rhs = [0.0_f64; 3];
            let mut unit = [0.0_f64; NQ];
            for (cj, &j) in idx[..ns].iter().enumerate() {
                unit.fill(0.0);
                self.add_friction(j, 1.0, &mut unit);
                for (ck, &k) in idx[..ns].iter().enumerate() {
                    w[ck][cj] = self.rel_accel_linear(k, &unit);
                }
            }
            for (ck, &k) in idx[..ns].iter().enumerate() {
                rhs[ck] = -(self.rel_accel_velocity_term(k) + self.rel_accel_linear(k, &dy[v..v + NQ]));
            }
            let sol = solve_small(&mut w, &mut rhs, ns);
            for (c, &k) in idx[..ns].iter().enumerate() {
                ft[k] = sol[c];
                let acc = &mut dy[v..v + NQ];
                self.add_friction(k, ft[k], acc);
            }
        }

        // Rub power F_t V_rel (Eq. 15) and bookkeeping.
        for j in 0..2 {
            self.diag.catcher[j].friction_force_n = ft[j];
            rub[j] = ft[j] * self.diag.catcher[j].relative_velocity_m_s;
        }
        let v_rel_a = self.axial_relative_velocity_m_s(y);
        let rub_a = ft[FRICTION_AXIAL] * v_rel_a;
        self.diag.catcher[0].rub_power_w = rub[0];
        self.diag.catcher[1].rub_power_w = rub[1];

        dy[acc::RUB[0]] = rub[0];
        dy[acc::RUB[1]] = rub[1];
        dy[acc::AXIAL_RUB] = rub_a;
        dy[acc::DRAG[0]] = drag[0];
        dy[acc::DRAG[1]] = drag[1];
        dy[acc::IMPULSE[0]] = self.diag.catcher[0].normal_force_n;
        dy[acc::IMPULSE[1]] = self.diag.catcher[1].normal_force_n;
        dy[acc::FILM] = film_power;
        dy[acc::CONTACT_DAMPING] = contact_damping;
        dy[acc::STRUCTURAL_DAMPING] = structural;
        // A speed-dependent bearing stiffness changes the elastic energy ½ k(ω_b) δ² at the rate
        // ½ (dk/dω) ω̇_b δ² with no force doing that work: book it as external work.
        if self.bearing_speed_dependent {
            for j in 0..2 {
                let (ii, io) = (ix::INNER[j], ix::OUTER[j]);
                let dk = k_race[j].1;
                let d2 = (y[ii] - y[io]).powi(2) + (y[ii + 1] - y[io + 1]).powi(2);
                let mut e = 0.5 * dk[0] * d2;
                if j == 1 {
                    e += 0.5 * dk[1] * (y[ix::ZI2] - y[ix::ZO2]).powi(2);
                }
                external += e * dy[v + ix::SPIN[j]];
            }
        }
        dy[acc::EXTERNAL_WORK] = external;
        dy[acc::AXIAL_IMPULSE] = f_cz;

        // Thermal networks: rub heat (radial, and the axial face at the bottom), drag and film
        // dissipation in; free convection out.
        let ambient = self.p.scenario.ambient_temperature_c;
        let mut convected = 0.0;
        for j in 0..2 {
            let temps = Self::temperatures(y, j);
            // The bottom race's face friction heats the same two nodes as its bore's rub.
            let face = if j == 1 { rub_a } else { 0.0 };
            let inputs = HeatInputs {
                rub_power_w: self.diag.catcher[j].rub_power_w + face,
                drag_power_w: drag[j],
                damper_power_w: self.diag.catcher[j].film_power_w,
            };
            let touching = modes.radial_contact[j] || (j == 1 && modes.axial_contact);
            let mut dt = [0.0; NT];
            convected += self.thermal.derivatives(&temps, ambient, &inputs, touching, &mut dt);
            dy[TEMP[j]..TEMP[j] + NT].copy_from_slice(&dt);
        }
        dy[acc::CONVECTED] = convected;

        // The catcher states were written in place; the rest of the by-products now.
        self.diag.time_s = t;
        self.diag.rotor_speed_rad_s = spin;
        self.diag.axial = AxialState {
            penetration_m: s_a,
            penetration_rate_m_s: sd_a,
            force_n: f_cz,
            friction_force_n: ft[FRICTION_AXIAL],
            relative_velocity_m_s: v_rel_a,
            rub_power_w: rub_a,
        };
    }

    /// Mechanical energy of state `y`: kinetic (all bodies and spins), gravitational and elastic
    /// (hub symmetric stiffness, bearings, o-rings, supports, contacts, housing).
    pub fn energy(&self, y: &[f64; N]) -> Energy {
        let v = NQ;
        let p = &self.p;
        let sq = |a: f64| a * a;
        let mut ke = 0.5 * p.rotor.mass_kg * (sq(y[v]) + sq(y[v + 1]) + sq(y[v + 2]))
            + 0.5 * p.rotor.transverse_moi_kg_m2 * (sq(y[v + ix::TXR]) + sq(y[v + ix::TYR]))
            + 0.5 * p.rotor.system_polar_moi_kg_m2 * sq(y[v + ix::PHR]);
        let g = p.scenario.gravity_m_s2;
        let mut pe = -p.rotor.mass_kg * g * y[ix::ZR];
        let mut el = 0.0;
        for (base, body) in [(ix::MOTOR, &p.motor), (ix::FLYWHEEL, &p.flywheel)] {
            ke += 0.5 * body.mass_kg * (sq(y[v + base]) + sq(y[v + base + 1]) + sq(y[v + base + 2]))
                + 0.5 * body.transverse_moi_kg_m2 * (sq(y[v + base + 3]) + sq(y[v + base + 4]));
            pe -= body.mass_kg * g * y[base + 2];
            let dz = body.axial_offset_m;
            let h = &body.hub;
            let d = [y[base] - y[ix::XR] - dz * y[ix::TYR], y[base + 1] - y[ix::YR] + dz * y[ix::TXR]];
            let r = [y[base + 3] - y[ix::TXR], y[base + 4] - y[ix::TYR]];
            let kxy = 0.5 * (h.kt_xy_n_per_m + h.kt_yx_n_per_m);
            let rxy = 0.5 * (h.kr_xy_n_m_per_rad + h.kr_yx_n_m_per_rad);
            el += 0.5 * (h.kt_xx_n_per_m * sq(d[0]) + 2.0 * kxy * d[0] * d[1] + h.kt_yy_n_per_m * sq(d[1]));
            el += 0.5
                * (h.kr_xx_n_m_per_rad * sq(r[0]) + 2.0 * rxy * r[0] * r[1] + h.kr_yy_n_m_per_rad * sq(r[1]));
            el += 0.5 * h.axial_stiffness_n_per_m * sq(y[base + 2] - y[ix::ZR]);
        }
        let cb = &p.catcher;
        let ct = &p.contact;
        for j in 0..2 {
            let ii = ix::INNER[j];
            let io = ix::OUTER[j];
            ke += 0.5 * cb.inner_race_mass_kg * (sq(y[v + ii]) + sq(y[v + ii + 1]))
                + 0.5 * cb.outer_race_mass_kg * (sq(y[v + io]) + sq(y[v + io + 1]))
                + 0.5 * self.race_moi_kg_m2 * sq(y[v + ix::SPIN[j]]);
            let k = self.bearing.at(y[v + ix::SPIN[j]]);
            el += 0.5 * k.radial_n_per_m * (sq(y[ii] - y[io]) + sq(y[ii + 1] - y[io + 1]));
            el += 0.5 * p.sfd.oring_stiffness_n_per_m * (sq(y[io]) + sq(y[io + 1]));
            let e = y[io].hypot(y[io + 1]);
            if e > p.sfd.clearance_m {
                el += 0.5 * p.sfd.housing_contact_stiffness_n_per_m * sq(e - p.sfd.clearance_m);
            }
            let (pr, _) = Self::rotor_point(y, self.z_cb[j]);
            let s = (pr[0] - y[ii]).hypot(pr[1] - y[ii + 1]) - cb.radial_clearance_m;
            el += hertz_energy_j(ct.radial_stiffness_n_per_m_pow, ct.exponent, s);
        }
        ke += 0.5 * cb.inner_race_mass_kg * sq(y[v + ix::ZI2])
            + 0.5 * cb.outer_race_mass_kg * sq(y[v + ix::ZO2]);
        let k_a = self.bearing.at(y[v + ix::SPIN[1]]).axial_n_per_m;
        el += 0.5 * k_a * sq(y[ix::ZI2] - y[ix::ZO2])
            + 0.5 * cb.axial_support_stiffness_n_per_m * sq(y[ix::ZO2]);
        let s_a = y[ix::ZR] - y[ix::ZI2] - cb.axial_clearance_m;
        el += hertz_energy_j(ct.axial_stiffness_n_per_m_pow, ct.exponent, s_a);
        Energy { kinetic_j: ke, gravity_j: pe, elastic_j: el }
    }

    /// Decides the friction state of contact k at a point where it starts touching or where its
    /// relative velocity just crossed zero: rolling if the rolling force fits within μs F_n,
    /// otherwise slip in the direction the rolling force would have opposed.
    pub(crate) fn settle_friction(
        &mut self,
        t: f64,
        y: &[f64; N],
        modes: &mut Modes,
        k: usize,
        try_stick: bool,
    ) {
        let set = |m: &mut Modes, f: Friction| match k {
            FRICTION_TOP | FRICTION_BOTTOM => m.radial_friction[k] = f,
            _ => m.axial_friction = f,
        };
        let v_rel = match k {
            FRICTION_AXIAL => self.diag.axial.relative_velocity_m_s,
            _ => self.diag.catcher[k].relative_velocity_m_s,
        };
        if !try_stick {
            set(modes, Friction::slip_for(v_rel));
            return;
        }
        set(modes, Friction::Stick);
        let mut dy = [0.0; N];
        self.eval(t, y, modes, &mut dy);
        let (f_t, f_n) = match k {
            FRICTION_AXIAL => (self.diag.axial.friction_force_n, self.diag.axial.force_n),
            _ => (self.diag.catcher[k].friction_force_n, self.diag.catcher[k].normal_force_n),
        };
        if f_t.abs() > self.p.contact.mu_static * f_n {
            set(modes, Friction::slip_for(f_t));
        }
    }
}

/// Solves the n×n (n ≤ 3) system in place by Gaussian elimination with partial pivoting.
fn solve_small(a: &mut [[f64; 3]; 3], b: &mut [f64; 3], n: usize) -> [f64; 3] {
    for c in 0..n {
        let mut piv = c;
        for r in c + 1..n {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 3];
    for c in (0..n).rev() {
        let mut s = b[c];
        for k in c + 1..n {
            s -= a[c][k] * x[k];
        }
        x[c] = s / a[c][c];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-kelvin coefficients reproduce Eqs. 18–21 evaluated on the rises themselves, for
    /// rises of either sign and very different sizes per node (the load's 1.5 power included).
    #[test]
    fn induced_load_from_coefficients_matches_the_expansion_formulas() {
        let p = crate::config::load(None, &[]).unwrap();
        let t0 = p.scenario.initial_temperature_c;
        let m = FlywheelModel::new(p).unwrap();
        let cos = m.p.bearing.geometry.contact_angle_deg.to_radians().cos();
        let mut loaded = 0;
        for case in 0..40u32 {
            let rise: [f64; NT] = std::array::from_fn(|k| {
                let x = ((case * 7 + k as u32 * 13) % 23) as f64 - 6.0;
                x * (1.0 + k as f64) * 0.7
            });
            let temps: [f64; NT] = std::array::from_fn(|k| t0 + rise[k]);
            let eps = relative_expansion_of_rises_m(&m.thermal_params, &rise, cos);
            let want = thermal::thermally_induced_load_n(m.induced_load_stiffness, eps);
            let got = m.induced_load_n(&temps);
            assert!((got - want).abs() <= 1e-12 * want.abs() + 1e-9, "case {case}: {got} vs {want}");
            loaded += (want > 1.0) as u32;
        }
        assert!(loaded > 5, "the cases must include loaded bearings: {loaded}");
    }
}
