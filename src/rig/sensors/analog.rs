//! The voltage-output channels: the analog chain they share (offset, sensitivity, noise, rails,
//! ADC), and the eddy-current probe and coil-current sensor built on it.

use super::channel::{stream_rng, Channel, CoilId, ProbeId};
use super::faults::{FaultState, SensorFault};
use super::params::{AdcParams, CurrentSensorParams, ProbeParams};
use super::{absent_probe, CurrentReading, ProbeReading, SensorError};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

struct Chain {
    offset_v: f64,
    sensitivity: f64,
    noise_rms_v: f64,
    rail_min_v: f64,
    rail_max_v: f64,
    adc: AdcParams,
}

impl Chain {
    fn sample(
        &self,
        measurand: f64,
        rng: &mut ChaCha8Rng,
        faults: &mut FaultState<(f64, u32)>,
    ) -> Option<(f64, u32)> {
        // Drawn every sample, whatever the fault or input, so the nominal stream stays aligned.
        let n: f64 = rng.sample(StandardNormal);
        let (gain, add) = faults.analog_terms();
        let normal = measurand.is_finite().then(|| {
            let v = self.offset_v + gain * self.sensitivity * measurand + add + self.noise_rms_v * n;
            self.adc.quantise(v.clamp(self.rail_min_v, self.rail_max_v))
        });
        let adc = self.adc;
        faults.finish(normal, |v| adc.quantise(v), None)
    }
}

// ---------------------------------------------------------------------------------------------
// Sensors
// ---------------------------------------------------------------------------------------------

/// One eddy-current probe channel.
#[derive(Debug, Clone)]
pub struct Probe {
    params: ProbeParams,
    id: ProbeId,
    rng: ChaCha8Rng,
    faults: FaultState<(f64, u32)>,
}

impl Probe {
    /// A probe whose streams are fixed by `seed` and `id` alone.
    pub fn new(params: ProbeParams, seed: u64, id: ProbeId) -> Result<Self, SensorError> {
        params.validate(id.name())?;
        Ok(Self::new_unchecked(params, seed, id))
    }

    pub(super) fn new_unchecked(params: ProbeParams, seed: u64, id: ProbeId) -> Self {
        let ch = Channel::Probe(id);
        Self { params, id, rng: stream_rng(seed, ch.noise_stream_id()), faults: FaultState::new(seed, ch) }
    }

    pub fn params(&self) -> &ProbeParams {
        &self.params
    }

    pub fn id(&self) -> ProbeId {
        self.id
    }

    /// Sample the probe for a true displacement at the probe \[m\].
    pub fn sample(&mut self, displacement_m: f64) -> ProbeReading {
        let p = &self.params;
        let chain = Chain {
            offset_v: p.offset_v,
            sensitivity: p.sensitivity_v_per_m,
            noise_rms_v: p.noise_rms_v,
            rail_min_v: p.saturation_min_v,
            rail_max_v: p.saturation_max_v,
            adc: p.adc,
        };
        match chain.sample(displacement_m, &mut self.rng, &mut self.faults) {
            Some((volts, code)) => ProbeReading {
                volts,
                code,
                measured_displacement_m: (volts - p.offset_v) / p.sensitivity_v_per_m,
                valid: true,
            },
            None => absent_probe(),
        }
    }

    /// Inject a fault (replacing any other); `Open` is rejected.
    pub fn set_fault(&mut self, fault: SensorFault) -> Result<(), SensorError> {
        self.faults.set(Channel::Probe(self.id), fault)
    }

    pub fn clear_fault(&mut self) {
        self.faults.clear();
    }

    pub fn fault(&self) -> Option<SensorFault> {
        self.faults.fault
    }
}

/// One coil-current sensor channel.
#[derive(Debug, Clone)]
pub struct CurrentSensor {
    params: CurrentSensorParams,
    id: CoilId,
    rng: ChaCha8Rng,
    faults: FaultState<(f64, u32)>,
}

impl CurrentSensor {
    /// A sensor whose streams are fixed by `seed` and `id` alone.
    pub fn new(params: CurrentSensorParams, seed: u64, id: CoilId) -> Result<Self, SensorError> {
        params.validate(id.name())?;
        Ok(Self::new_unchecked(params, seed, id))
    }

    pub(super) fn new_unchecked(params: CurrentSensorParams, seed: u64, id: CoilId) -> Self {
        let ch = Channel::Coil(id);
        Self { params, id, rng: stream_rng(seed, ch.noise_stream_id()), faults: FaultState::new(seed, ch) }
    }

    pub fn params(&self) -> &CurrentSensorParams {
        &self.params
    }

    pub fn id(&self) -> CoilId {
        self.id
    }

    /// Sample the sensor for a true coil current \[A\].
    pub fn sample(&mut self, current_a: f64) -> CurrentReading {
        let p = &self.params;
        // No separate rails: the monitor output's swing exceeds the ADC range, so the ADC clips first.
        let chain = Chain {
            offset_v: p.offset_v,
            sensitivity: p.sensitivity_v_per_a,
            noise_rms_v: p.noise_rms_v,
            rail_min_v: f64::NEG_INFINITY,
            rail_max_v: f64::INFINITY,
            adc: p.adc,
        };
        match chain.sample(current_a, &mut self.rng, &mut self.faults) {
            Some((volts, code)) => CurrentReading {
                volts,
                code,
                measured_current_a: (volts - p.offset_v) / p.sensitivity_v_per_a,
                valid: true,
            },
            None => CurrentReading { volts: f64::NAN, code: 0, measured_current_a: f64::NAN, valid: false },
        }
    }

    /// Inject a fault (replacing any other); `Open` is rejected.
    pub fn set_fault(&mut self, fault: SensorFault) -> Result<(), SensorError> {
        self.faults.set(Channel::Coil(self.id), fault)
    }

    pub fn clear_fault(&mut self) {
        self.faults.clear();
    }

    pub fn fault(&self) -> Option<SensorFault> {
        self.faults.fault
    }
}
