//! The hybrid system's state: the continuous state vector's layout (its sizes, and the indices of
//! the coordinates, power quadratures, temperatures and event functions) and the discrete modes.

use crate::model::contact::Friction;
use crate::model::thermal;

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
