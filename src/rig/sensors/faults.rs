//! Sensor faults: the injectable faults of a channel, and the per-channel state that applies one
//! to the channel's output (its own noise stream, the held value of a stuck output).

use super::channel::{stream_rng, Channel};
use super::SensorError;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// A channel fault. Values are in the channel's output unit (V, °C or rev/min).
/// Serialised internally tagged: `{"kind": "Offset", "value": 0.2}`, `{"kind": "Dropout"}`.
/// Unknown keys are rejected in the variants with fields; serde's internally tagged unit variants
/// (`Dropout`, `Open`) ignore extra keys, a serde limitation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", deny_unknown_fields)]
pub enum SensorFault {
    /// Output frozen at `value` (still quantised by the channel's ADC or resolution), or, when
    /// `value` is absent, at the last valid output before the fault (the first faulted output if
    /// the channel never produced one).
    Stuck {
        #[serde(default)]
        value: Option<f64>,
    },
    /// `value` added to the output before saturation and quantisation.
    Offset { value: f64 },
    /// Sensitivity multiplied by `factor` (the part proportional to the measurand; a probe's
    /// fixed zero offset is not scaled, as with a wrong target material or a damaged cable).
    Gain { factor: f64 },
    /// Extra white noise of RMS `rms` on top of the nominal noise, from the fault stream.
    ExtraNoise { rms: f64 },
    /// Reading absent: `valid: false`, NaN fields. On the speed channel it also silences the
    /// key-phasor.
    Dropout,
    /// Thermocouples only: open circuit, reads `range_max_c` (upscale burnout) with `valid: true`,
    /// exactly what the DAQ would log.
    Open,
}

impl SensorFault {
    /// The variant's name, as serialised.
    pub fn kind(&self) -> &'static str {
        match self {
            SensorFault::Stuck { .. } => "Stuck",
            SensorFault::Offset { .. } => "Offset",
            SensorFault::Gain { .. } => "Gain",
            SensorFault::ExtraNoise { .. } => "ExtraNoise",
            SensorFault::Dropout => "Dropout",
            SensorFault::Open => "Open",
        }
    }

    fn check(&self, channel: Channel) -> Result<(), SensorError> {
        let ch = channel.name();
        let bad = |reason| Err(SensorError::InvalidFault { channel: ch, reason });
        match *self {
            SensorFault::Stuck { value: Some(v) } if !v.is_finite() => bad("Stuck value must be finite"),
            SensorFault::Offset { value } if !value.is_finite() => bad("Offset value must be finite"),
            SensorFault::Gain { factor } if !factor.is_finite() => bad("Gain factor must be finite"),
            SensorFault::ExtraNoise { rms } if !(rms.is_finite() && rms >= 0.0) => {
                bad("ExtraNoise rms must be finite and >= 0")
            }
            SensorFault::Open if !matches!(channel, Channel::Thermocouple(_)) => {
                Err(SensorError::FaultNotApplicable { channel: ch, fault: "Open" })
            }
            _ => Ok(()),
        }
    }
}

/// Per-channel fault state; `T` is the channel's output (volts and code, or a float).
#[derive(Debug, Clone)]
pub(super) struct FaultState<T: Copy> {
    pub(super) fault: Option<SensorFault>,
    // Value a `Stuck { value: None }` holds; captured when the fault is set.
    hold: Option<T>,
    // Last valid output, whatever produced it.
    last: Option<T>,
    rng: ChaCha8Rng,
}

impl<T: Copy> FaultState<T> {
    pub(super) fn new(seed: u64, channel: Channel) -> Self {
        Self { fault: None, hold: None, last: None, rng: stream_rng(seed, channel.fault_stream_id()) }
    }

    pub(super) fn set(&mut self, channel: Channel, fault: SensorFault) -> Result<(), SensorError> {
        fault.check(channel)?;
        self.fault = Some(fault);
        self.hold = self.last;
        Ok(())
    }

    pub(super) fn clear(&mut self) {
        self.fault = None;
        self.hold = None;
    }

    /// `(gain, additive)` acting on the analog value before saturation and quantisation.
    pub(super) fn analog_terms(&mut self) -> (f64, f64) {
        match self.fault {
            Some(SensorFault::Gain { factor }) => (factor, 0.0),
            Some(SensorFault::Offset { value }) => (1.0, value),
            Some(SensorFault::ExtraNoise { rms }) => {
                let n: f64 = self.rng.sample(StandardNormal);
                (1.0, rms * n)
            }
            _ => (1.0, 0.0),
        }
    }

    /// Pick the output given the normal (possibly fault-scaled) one.
    pub(super) fn finish(
        &mut self,
        normal: Option<T>,
        stuck_at: impl Fn(f64) -> T,
        open: Option<T>,
    ) -> Option<T> {
        let out = match self.fault {
            Some(SensorFault::Stuck { value: Some(v) }) => Some(stuck_at(v)),
            Some(SensorFault::Stuck { value: None }) => {
                if self.hold.is_none() {
                    self.hold = normal;
                }
                self.hold
            }
            Some(SensorFault::Dropout) => None,
            Some(SensorFault::Open) => open.or(normal),
            _ => normal,
        };
        if out.is_some() {
            self.last = out;
        }
        out
    }
}
