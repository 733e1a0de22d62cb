//! The speed channel: a quantised rev/min reading and the once-per-revolution key-phasor edge,
//! located between two samples of the unwrapped spin angle.

use super::channel::{stream_rng, Channel};
use super::faults::{FaultState, SensorFault};
use super::params::SpeedSensorParams;
use super::{KeyphasorPulse, SensorError, SpeedReading};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::f64::consts::TAU;

/// Key-phasor edge between two samples of the unwrapped spin angle: the first angle
/// `keyphasor_angle_rad + 2πk` in `(phi_prev_rad, phi_now_rad]`, its time interpolated linearly in
/// angle (exact at constant speed). The half-open interval counts an edge that lands exactly on a
/// sample once, provided the caller passes the same `phi` as `phi_now` and then as `phi_prev`.
/// Forward rotation only (the rig's drive spins one way): `phi_now_rad <= phi_prev_rad` gives None.
pub fn keyphasor_edge(
    phi_prev_rad: f64,
    phi_now_rad: f64,
    t_prev_s: f64,
    t_now_s: f64,
    keyphasor_angle_rad: f64,
) -> Option<KeyphasorPulse> {
    if !(phi_prev_rad.is_finite() && phi_now_rad.is_finite() && phi_now_rad > phi_prev_rad) {
        return None;
    }
    let a = keyphasor_angle_rad;
    let edge = |k: f64| a + k * TAU;
    // floor() of a rounded quotient can be one off; settle k by comparing the edge angles
    // themselves, the same expression every interval uses, so no edge is counted twice or missed.
    let mut k = ((phi_prev_rad - a) / TAU).floor();
    while edge(k) <= phi_prev_rad {
        k += 1.0;
    }
    while edge(k - 1.0) > phi_prev_rad {
        k -= 1.0;
    }
    let first = edge(k);
    if first > phi_now_rad {
        return None;
    }
    let mut k_last = ((phi_now_rad - a) / TAU).floor();
    while edge(k_last) > phi_now_rad {
        k_last -= 1.0;
    }
    while edge(k_last + 1.0) <= phi_now_rad {
        k_last += 1.0;
    }
    let frac = (first - phi_prev_rad) / (phi_now_rad - phi_prev_rad);
    Some(KeyphasorPulse {
        time_s: t_prev_s + frac * (t_now_s - t_prev_s),
        revolution: k as i64,
        count: (k_last - k + 1.0) as u32,
    })
}

/// The speed channel: a rev/min reading and the once-per-revolution key-phasor.
#[derive(Debug, Clone)]
pub struct SpeedSensor {
    params: SpeedSensorParams,
    rng: ChaCha8Rng,
    faults: FaultState<f64>,
}

impl SpeedSensor {
    /// A speed sensor whose streams are fixed by `seed` alone.
    pub fn new(params: SpeedSensorParams, seed: u64) -> Result<Self, SensorError> {
        params.validate("speed")?;
        Ok(Self::new_unchecked(params, seed))
    }

    pub(super) fn new_unchecked(params: SpeedSensorParams, seed: u64) -> Self {
        let ch = Channel::Speed;
        Self { params, rng: stream_rng(seed, ch.noise_stream_id()), faults: FaultState::new(seed, ch) }
    }

    pub fn params(&self) -> &SpeedSensorParams {
        &self.params
    }

    /// Sample the speed reading for a true speed \[rev/min\].
    pub fn sample(&mut self, speed_rpm: f64) -> SpeedReading {
        let n: f64 = self.rng.sample(StandardNormal);
        let (gain, add) = self.faults.analog_terms();
        let p = self.params;
        let q = |v: f64| (v / p.resolution_rpm).round() * p.resolution_rpm;
        let normal = speed_rpm.is_finite().then(|| q(gain * speed_rpm + add + p.noise_rms_rpm * n));
        match self.faults.finish(normal, q, None) {
            Some(speed_rpm) => SpeedReading { speed_rpm, valid: true },
            None => SpeedReading { speed_rpm: f64::NAN, valid: false },
        }
    }

    /// Key-phasor edge in `(phi_prev_rad, phi_now_rad]` (see [`keyphasor_edge`]). A `Dropout` or
    /// `Stuck` fault silences it (a dead or frozen pulse train has no edges); `Offset`, `Gain` and
    /// `ExtraNoise` act on the speed reading only.
    pub fn keyphasor(
        &self,
        phi_prev_rad: f64,
        phi_now_rad: f64,
        t_prev_s: f64,
        t_now_s: f64,
    ) -> Option<KeyphasorPulse> {
        match self.faults.fault {
            Some(SensorFault::Dropout) | Some(SensorFault::Stuck { .. }) => None,
            _ => {
                keyphasor_edge(phi_prev_rad, phi_now_rad, t_prev_s, t_now_s, self.params.keyphasor_angle_rad)
            }
        }
    }

    /// Inject a fault (replacing any other); `Open` is rejected.
    pub fn set_fault(&mut self, fault: SensorFault) -> Result<(), SensorError> {
        self.faults.set(Channel::Speed, fault)
    }

    pub fn clear_fault(&mut self) {
        self.faults.clear();
    }

    pub fn fault(&self) -> Option<SensorFault> {
        self.faults.fault
    }
}
