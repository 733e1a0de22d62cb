//! The bank of all the rig's sensor channels, built from one seed and addressed by [`Channel`] or
//! by the per-kind ids.

use super::{
    Channel, CoilId, CurrentReading, CurrentSensor, KeyphasorPulse, Probe, ProbeId, ProbeReading,
    SensorError, SensorFault, SensorParams, SpeedReading, SpeedSensor, Thermocouple, ThermocoupleId,
    ThermocoupleReading,
};

/// All sensor channels of the rig, addressed by [`Channel`] (or the per-kind ids).
#[derive(Debug, Clone)]
pub struct SensorBank {
    params: SensorParams,
    seed: u64,
    probes: [Probe; 5],
    coils: [CurrentSensor; 10],
    thermocouples: [Thermocouple; 3],
    speed: SpeedSensor,
}

impl SensorBank {
    /// Validate `params` and build every channel, each with its own streams derived from `seed`
    /// and the channel's identity.
    pub fn new(params: SensorParams, seed: u64) -> Result<Self, SensorError> {
        params.validate()?;
        Ok(Self {
            params,
            seed,
            probes: std::array::from_fn(|i| {
                let id = ProbeId::ALL[i];
                let p = if id == ProbeId::Axial { params.axial_probe } else { params.radial_probe };
                Probe::new_unchecked(p, seed, id)
            }),
            coils: std::array::from_fn(|i| {
                CurrentSensor::new_unchecked(params.coil_current, seed, CoilId::ALL[i])
            }),
            thermocouples: std::array::from_fn(|i| {
                Thermocouple::new_unchecked(params.thermocouple, seed, ThermocoupleId::ALL[i])
            }),
            speed: SpeedSensor::new_unchecked(params.speed, seed),
        })
    }

    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn probe(&self, id: ProbeId) -> &Probe {
        &self.probes[id.index()]
    }

    pub fn coil(&self, id: CoilId) -> &CurrentSensor {
        &self.coils[id.index()]
    }

    pub fn thermocouple(&self, id: ThermocoupleId) -> &Thermocouple {
        &self.thermocouples[id.index()]
    }

    pub fn speed_sensor(&self) -> &SpeedSensor {
        &self.speed
    }

    /// One probe for a true displacement at the probe \[m\].
    pub fn sample_probe(&mut self, id: ProbeId, displacement_m: f64) -> ProbeReading {
        self.probes[id.index()].sample(displacement_m)
    }

    /// All probes, in [`ProbeId::ALL`] order.
    pub fn sample_probes(&mut self, displacements_m: &[f64; 5]) -> [ProbeReading; 5] {
        std::array::from_fn(|i| self.probes[i].sample(displacements_m[i]))
    }

    /// One coil-current sensor for a true current \[A\].
    pub fn sample_coil_current(&mut self, id: CoilId, current_a: f64) -> CurrentReading {
        self.coils[id.index()].sample(current_a)
    }

    /// All coil currents, in [`CoilId::ALL`] order.
    pub fn sample_coil_currents(&mut self, currents_a: &[f64; 10]) -> [CurrentReading; 10] {
        std::array::from_fn(|i| self.coils[i].sample(currents_a[i]))
    }

    /// Advance one thermocouple's junction (see [`Thermocouple::update`]).
    pub fn update_thermocouple(&mut self, id: ThermocoupleId, true_temp_c: f64, dt_s: f64) {
        self.thermocouples[id.index()].update(true_temp_c, dt_s);
    }

    /// Advance every junction, true temperatures in [`ThermocoupleId::ALL`] order.
    pub fn update_thermocouples(&mut self, true_temps_c: &[f64; 3], dt_s: f64) {
        for (tc, &t) in self.thermocouples.iter_mut().zip(true_temps_c) {
            tc.update(t, dt_s);
        }
    }

    /// Whether a thermocouple's next grid sample is due at `t_s`.
    pub fn thermocouple_due(&self, id: ThermocoupleId, t_s: f64) -> bool {
        self.thermocouples[id.index()].due(t_s)
    }

    /// Take a thermocouple's next grid sample (call when due).
    pub fn sample_thermocouple(&mut self, id: ThermocoupleId) -> ThermocoupleReading {
        self.thermocouples[id.index()].sample()
    }

    /// One reading from each thermocouple that is due at `t_s`, None for the others. A caller
    /// stepping more than a sample period at a time gets the missed grid points on later calls.
    pub fn sample_due_thermocouples(&mut self, t_s: f64) -> [Option<ThermocoupleReading>; 3] {
        std::array::from_fn(|i| {
            let tc = &mut self.thermocouples[i];
            tc.due(t_s).then(|| tc.sample())
        })
    }

    /// The speed reading for a true speed \[rev/min\].
    pub fn sample_speed(&mut self, speed_rpm: f64) -> SpeedReading {
        self.speed.sample(speed_rpm)
    }

    /// Key-phasor edge in `(phi_prev_rad, phi_now_rad]` (see [`SpeedSensor::keyphasor`]).
    pub fn keyphasor(
        &self,
        phi_prev_rad: f64,
        phi_now_rad: f64,
        t_prev_s: f64,
        t_now_s: f64,
    ) -> Option<KeyphasorPulse> {
        self.speed.keyphasor(phi_prev_rad, phi_now_rad, t_prev_s, t_now_s)
    }

    /// Inject a fault on a channel, replacing any other there.
    pub fn set_fault(&mut self, channel: Channel, fault: SensorFault) -> Result<(), SensorError> {
        match channel {
            Channel::Probe(id) => self.probes[id.index()].set_fault(fault),
            Channel::Coil(id) => self.coils[id.index()].set_fault(fault),
            Channel::Thermocouple(id) => self.thermocouples[id.index()].set_fault(fault),
            Channel::Speed => self.speed.set_fault(fault),
        }
    }

    pub fn clear_fault(&mut self, channel: Channel) {
        match channel {
            Channel::Probe(id) => self.probes[id.index()].clear_fault(),
            Channel::Coil(id) => self.coils[id.index()].clear_fault(),
            Channel::Thermocouple(id) => self.thermocouples[id.index()].clear_fault(),
            Channel::Speed => self.speed.clear_fault(),
        }
    }

    pub fn clear_all(&mut self) {
        for ch in Channel::ALL {
            self.clear_fault(ch);
        }
    }

    pub fn fault(&self, channel: Channel) -> Option<SensorFault> {
        match channel {
            Channel::Probe(id) => self.probes[id.index()].fault(),
            Channel::Coil(id) => self.coils[id.index()].fault(),
            Channel::Thermocouple(id) => self.thermocouples[id.index()].fault(),
            Channel::Speed => self.speed.fault(),
        }
    }
}
