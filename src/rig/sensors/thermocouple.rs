//! The thermocouple: a first-order lagged junction temperature, read with noise and quantisation
//! on the thermocouple's own sample grid.

use super::channel::{stream_rng, Channel, ThermocoupleId};
use super::faults::{FaultState, SensorFault};
use super::params::ThermocoupleParams;
use super::{SensorError, ThermocoupleReading};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Slack when comparing a caller's time with the sample grid \[s\]: a time accumulated as a sum of
/// steps lands a few ulp either side of `k / rate`, and must not slip a whole step late.
pub const SAMPLE_TIME_TOLERANCE_S: f64 = 1e-9;

/// One thermocouple: a lagged junction temperature advanced by [`Thermocouple::update`], read on
/// its own grid `t = k / sample_rate_hz` (k = 0, 1, …): call [`Thermocouple::sample`] once each
/// time [`Thermocouple::due`] is true. A caller stepping more than one sample period at a time sees
/// `due` stay true until it has taken one reading per grid point.
#[derive(Debug, Clone)]
pub struct Thermocouple {
    params: ThermocoupleParams,
    id: ThermocoupleId,
    // The junction's own temperature; None until the first update or reset.
    lag_c: Option<f64>,
    next_index: u64,
    rng: ChaCha8Rng,
    faults: FaultState<f64>,
}

impl Thermocouple {
    /// A thermocouple whose streams are fixed by `seed` and `id` alone.
    pub fn new(params: ThermocoupleParams, seed: u64, id: ThermocoupleId) -> Result<Self, SensorError> {
        params.validate(id.name())?;
        Ok(Self::new_unchecked(params, seed, id))
    }

    pub(super) fn new_unchecked(params: ThermocoupleParams, seed: u64, id: ThermocoupleId) -> Self {
        let ch = Channel::Thermocouple(id);
        Self {
            params,
            id,
            lag_c: None,
            next_index: 0,
            rng: stream_rng(seed, ch.noise_stream_id()),
            faults: FaultState::new(seed, ch),
        }
    }

    pub fn params(&self) -> &ThermocoupleParams {
        &self.params
    }

    pub fn id(&self) -> ThermocoupleId {
        self.id
    }

    /// Put the junction in equilibrium at `temp_c`.
    pub fn reset(&mut self, temp_c: f64) {
        self.lag_c = temp_c.is_finite().then_some(temp_c);
    }

    /// Advance the junction by `dt_s` with the true temperature held at `true_temp_c` over the step
    /// (exact first-order solution, `y += (u − y)(1 − e^(−dt/τ))`, so the result does not depend on
    /// how the interval is split). The first call puts the junction in equilibrium at
    /// `true_temp_c` (the sensor has been sitting at that temperature). Non-finite inputs and
    /// `dt_s <= 0` leave the state as it is.
    pub fn update(&mut self, true_temp_c: f64, dt_s: f64) {
        if !true_temp_c.is_finite() {
            return;
        }
        let Some(y) = self.lag_c else {
            self.lag_c = Some(true_temp_c);
            return;
        };
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        // exp_m1 keeps 1 − e^(−dt/τ) accurate for dt ≪ τ; τ = 0 gives −dt/0 = −∞ and a factor of 1.
        let alpha = -(-dt_s / self.params.time_constant_s).exp_m1();
        self.lag_c = Some(y + (true_temp_c - y) * alpha);
    }

    /// The junction temperature \[°C\], before noise, faults and quantisation.
    pub fn lagged_temp_c(&self) -> Option<f64> {
        self.lag_c
    }

    /// Time of the next grid sample \[s\].
    pub fn next_sample_time_s(&self) -> f64 {
        self.next_index as f64 / self.params.sample_rate_hz
    }

    /// Whether the grid sample at or before `t_s` (within [`SAMPLE_TIME_TOLERANCE_S`]) is yet to
    /// be taken.
    pub fn due(&self, t_s: f64) -> bool {
        t_s + SAMPLE_TIME_TOLERANCE_S >= self.next_sample_time_s()
    }

    fn quantise(p: &ThermocoupleParams, temp_c: f64) -> f64 {
        ((temp_c / p.resolution_c).round() * p.resolution_c).clamp(p.range_min_c, p.range_max_c)
    }

    /// Take the next grid sample from the current junction temperature.
    pub fn sample(&mut self) -> ThermocoupleReading {
        let time_s = self.next_sample_time_s();
        self.next_index += 1;
        let n: f64 = self.rng.sample(StandardNormal);
        let (gain, add) = self.faults.analog_terms();
        let p = self.params;
        let normal = self.lag_c.map(|y| Self::quantise(&p, gain * y + add + p.noise_rms_c * n));
        match self.faults.finish(normal, |v| Self::quantise(&p, v), Some(p.range_max_c)) {
            Some(temp_c) => ThermocoupleReading { temp_c, time_s, valid: true },
            None => ThermocoupleReading { temp_c: f64::NAN, time_s, valid: false },
        }
    }

    /// Inject a fault (replacing any other).
    pub fn set_fault(&mut self, fault: SensorFault) -> Result<(), SensorError> {
        self.faults.set(Channel::Thermocouple(self.id), fault)
    }

    pub fn clear_fault(&mut self) {
        self.faults.clear();
    }

    pub fn fault(&self) -> Option<SensorFault> {
        self.faults.fault
    }
}
