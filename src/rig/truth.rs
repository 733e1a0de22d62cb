//! The ground truth a user scores fault detection against, and the state digest that tells two
//! trajectories apart.

use serde::Serialize;

use crate::model::flywheel::amb_axis;
use crate::sim::drop::Sample;

/// The full truth of one instant, for users scoring their fault detection.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GroundTruth {
    pub tick: u64,
    #[serde(flatten)]
    pub sample: Sample,
    /// True rotor displacement at the probes [µm], axis order of the probes.
    pub probe_true_um: [f64; amb_axis::COUNT],
    pub control_current_a: [f64; amb_axis::COUNT],
    pub coil_current_a: [[f64; 2]; amb_axis::COUNT],
    pub radial_contact: [bool; 2],
    pub axial_contact: bool,
    pub active_faults: u32,
    pub watchdog_fired: bool,
    pub motor_tripped: bool,
}

/// FNV-1a over the bits of a state vector.
pub fn state_digest(y: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in y {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}
