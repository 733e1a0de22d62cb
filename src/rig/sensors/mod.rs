//! Sensor models: what the rig's data acquisition sees.
//!
//! Turns the true quantities produced by the simulator (rotor displacement at each eddy-current
//! probe, magnetic-bearing coil currents, bearing and housing temperatures, spin speed and angle)
//! into the readings a real DAQ records: sensitivity and offset, seeded Gaussian noise, output
//! saturation, ADC quantisation, first-order thermocouple lag on its own sample grid, a
//! once-per-revolution key-phasor, and injectable per-channel faults.
//!
//! Left to others: the physics that makes the true values, the DAQ clock (the caller decides when a
//! probe, coil or speed channel is sampled; only the thermocouples keep their own grid),
//! anti-alias filtering, and whatever consumes the readings. Nothing in a per-sample function
//! allocates. Every random stream is a ChaCha8 stream fixed by the bank seed and the channel's
//! own identity, so the same seed gives the same signals bit for bit, and one channel's stream
//! never depends on which other channels exist or how often they are sampled.
//!
//! Conventions shared by all channels:
//! - A reading that is absent (a `Dropout` fault, or a non-finite true value) has `valid: false`
//!   and NaN in its floating-point fields (ADC code 0). NaN rather than a held value, so an
//!   unchecked use poisons downstream maths loudly instead of silently using stale data.
//! - At most one fault per channel; `set_fault` replaces the previous one. Fault values are in the
//!   channel's *output* unit: V for probes and coil-current sensors, °C for thermocouples, rev/min
//!   for the speed sensor.
//! - Faults act on the output only. The true value is taken by value and never stored, the
//!   thermocouple's lag state (the junction's physical temperature) is untouched by faults, and
//!   each channel's nominal noise stream advances by exactly one draw per sample whatever the
//!   fault (fault noise has its own stream), so clearing a fault restores the very sequence an
//!   unfaulted channel would have produced.

mod analog;
mod bank;
mod channel;
mod faults;
mod params;
mod speed;
mod thermocouple;

pub use analog::{CurrentSensor, Probe};
pub use bank::SensorBank;
pub use channel::{stream_rng, Channel, CoilId, ProbeId, ThermocoupleId};
pub use faults::SensorFault;
pub use params::{
    AdcParams, CurrentSensorParams, ProbeParams, SensorParams, SpeedSensorParams, ThermocoupleParams,
    MAX_ADC_BITS,
};
pub use speed::{keyphasor_edge, SpeedSensor};
pub use thermocouple::{Thermocouple, SAMPLE_TIME_TOLERANCE_S};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors from parameter validation and fault injection.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SensorError {
    /// A parameter is out of range; `field` is its dotted path, e.g. `radial_probe.adc.bits`.
    #[error("invalid parameter `{field}`: {reason}")]
    InvalidParam { field: String, reason: String },
    /// The fault kind does not exist for this kind of sensor (only thermocouples can be `Open`).
    #[error("fault `{fault}` does not apply to channel `{channel}`")]
    FaultNotApplicable { channel: &'static str, fault: &'static str },
    /// The fault's own value is unusable (non-finite, negative RMS).
    #[error("invalid fault on channel `{channel}`: {reason}")]
    InvalidFault { channel: &'static str, reason: &'static str },
}

// ---------------------------------------------------------------------------------------------
// Readings
// ---------------------------------------------------------------------------------------------

/// One probe sample as the DAQ records it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeReading {
    /// Quantised voltage \[V\] (NaN when not valid).
    pub volts: f64,
    /// ADC code, offset binary (0 when not valid).
    pub code: u32,
    /// The DAQ's conversion `(volts − offset_v) / sensitivity_v_per_m` \[m\] (NaN when not valid).
    pub measured_displacement_m: f64,
    /// False for an absent reading.
    pub valid: bool,
}

/// One coil-current sample as the DAQ records it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurrentReading {
    /// Quantised voltage \[V\] (NaN when not valid).
    pub volts: f64,
    /// ADC code, offset binary (0 when not valid).
    pub code: u32,
    /// The DAQ's conversion `(volts − offset_v) / sensitivity_v_per_a` \[A\] (NaN when not valid).
    pub measured_current_a: f64,
    /// False for an absent reading.
    pub valid: bool,
}

/// One thermocouple sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThermocoupleReading {
    /// Reading \[°C\], a multiple of the resolution or a range limit (NaN when not valid).
    pub temp_c: f64,
    /// The sample-grid time this reading belongs to, `k / sample_rate_hz` \[s\].
    pub time_s: f64,
    /// False for an absent reading (dropout, or no temperature given yet).
    pub valid: bool,
}

/// One speed sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedReading {
    /// Reading \[rev/min\], a multiple of the resolution (NaN when not valid).
    pub speed_rpm: f64,
    /// False for an absent reading.
    pub valid: bool,
}

/// A key-phasor edge found between two samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KeyphasorPulse {
    /// Time of the (first) edge, interpolated linearly in angle between the samples \[s\].
    pub time_s: f64,
    /// Revolution index k of that edge (edge angle `keyphasor_angle_rad + 2πk`).
    pub revolution: i64,
    /// Edges in the interval; more than 1 means the sample step exceeds a revolution (aliasing).
    pub count: u32,
}

fn absent_probe() -> ProbeReading {
    ProbeReading { volts: f64::NAN, code: 0, measured_displacement_m: f64::NAN, valid: false }
}
