//! The sensors' parameters: the ADC behind the analog channels, each kind of sensor's transfer,
//! noise and limits, and their validation, which names a bad field by its dotted path.

use super::SensorError;
use serde::{Deserialize, Serialize};

fn param_err(prefix: &str, name: &str, reason: impl Into<String>) -> SensorError {
    let field = if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") };
    SensorError::InvalidParam { field, reason: reason.into() }
}

fn finite(prefix: &str, name: &str, v: f64) -> Result<(), SensorError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(param_err(prefix, name, format!("must be finite, got {v}")))
    }
}

fn positive(prefix: &str, name: &str, v: f64) -> Result<(), SensorError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(param_err(prefix, name, format!("must be finite and > 0, got {v}")))
    }
}

fn non_negative(prefix: &str, name: &str, v: f64) -> Result<(), SensorError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(param_err(prefix, name, format!("must be finite and >= 0, got {v}")))
    }
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

// ---------------------------------------------------------------------------------------------
// ADC
// ---------------------------------------------------------------------------------------------

/// Largest ADC resolution accepted: codes up to 2^24 stay exact in an f64 with room to spare,
/// and no DAQ front end resolves more in practice.
pub const MAX_ADC_BITS: u32 = 24;

/// A uniform ADC over `[range_min_v, range_max_v]`, offset-binary codes `0 ..= 2^bits − 1`,
/// rounding to the nearest level (mid-tread, so 0 V of a symmetric range is exactly a code).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdcParams {
    /// Resolution. Default 16: the common simultaneous-sampling DAQ card (e.g. NI PXIe-4492-class
    /// or any ±10 V 16-bit SAR front end).
    pub bits: u32,
    /// Input voltage at code 0 \[V\]. Default −10 V.
    pub range_min_v: f64,
    /// Input voltage one LSB above the top code \[V\]. Default +10 V (so the top code reads
    /// +10 V − 1 LSB, as on a real bipolar converter).
    pub range_max_v: f64,
}

impl AdcParams {
    /// ±10 V, 16 bit: LSB 305.2 µV.
    pub fn defaults() -> Self {
        Self { bits: 16, range_min_v: -10.0, range_max_v: 10.0 }
    }

    /// One code step \[V\].
    pub fn lsb_v(&self) -> f64 {
        (self.range_max_v - self.range_min_v) / (1u64 << self.bits) as f64
    }

    /// Top code, 2^bits − 1.
    pub fn max_code(&self) -> u32 {
        ((1u64 << self.bits) - 1) as u32
    }

    /// Voltage of a code \[V\].
    pub fn code_to_volts(&self, code: u32) -> f64 {
        self.range_min_v + code as f64 * self.lsb_v()
    }

    /// Quantise a finite voltage: `(reconstructed volts, code)`, clipped at both ends of the range.
    pub fn quantise(&self, volts: f64) -> (f64, u32) {
        let level = ((volts - self.range_min_v) / self.lsb_v()).round();
        let code = level.clamp(0.0, self.max_code() as f64) as u32;
        (self.code_to_volts(code), code)
    }

    /// Check the fields; `prefix` names the struct in errors (e.g. `radial_probe.adc`).
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        if self.bits == 0 || self.bits > MAX_ADC_BITS {
            return Err(param_err(prefix, "bits", format!("must be 1..={MAX_ADC_BITS}, got {}", self.bits)));
        }
        finite(prefix, "range_min_v", self.range_min_v)?;
        finite(prefix, "range_max_v", self.range_max_v)?;
        if self.range_max_v <= self.range_min_v {
            return Err(param_err(prefix, "range_max_v", "must be greater than range_min_v"));
        }
        Ok(())
    }
}

impl Default for AdcParams {
    fn default() -> Self {
        Self::defaults()
    }
}

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Eddy-current proximity probe with its driver (Proximitor-style) and the DAQ channel behind it.
///
/// Transfer: `volts = offset_v + sensitivity_v_per_m · x + noise`, clipped at the driver's
/// saturation rails, then quantised by the ADC. `x` is the rotor displacement along the probe's
/// axis in the rig frame \[m\], positive when the gap closes for the default (positive) sensitivity;
/// a probe mounted on the opposite side is modelled with a negative sensitivity.
///
/// Outside `linear_range_m` a real probe's curve bends towards the rails; this model keeps the
/// straight line up to the rails (a deliberate simplification: in normal levitation the rotor stays
/// well inside the range, and a touchdown drives the output to the rails either way).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeParams {
    /// Default 7870 V/m (7.87 V/mm): the API 670 standard 200 mV/mil of 8 mm probe systems.
    pub sensitivity_v_per_m: f64,
    /// Output at the set gap (x = 0) \[V\]. Default 0 V: the driver is zero-shifted to the middle of
    /// the ±10 V ADC. A raw API 670 driver reads about −10 V at its gap centre, but its ±1 mm span
    /// then covers −2…−18 V, half of which a ±10 V ADC cannot see; set −10 V together with a
    /// matching ADC range to emulate that chain (`validate` rejects an ADC that cannot see the
    /// linear span).
    pub offset_v: f64,
    /// Half-width of the linear range around the set gap \[m\]. Default 1 mm: the 2 mm (80 mil)
    /// linear range of an 8 mm probe, centred on its ~1.27 mm (50 mil) set gap.
    pub linear_range_m: f64,
    /// Lower driver output rail \[V\]. Default −9.5 V: outside the ±7.87 V linear span and just inside
    /// the ADC range, so a saturated probe is distinguishable from ADC full scale.
    pub saturation_min_v: f64,
    /// Upper driver output rail \[V\]. Default +9.5 V (as above).
    pub saturation_max_v: f64,
    /// White-noise RMS at the output \[V\]. Default 5 mV (≈0.64 µm), typical driver + cable pickup.
    pub noise_rms_v: f64,
    /// ADC of the DAQ channel. Default ±10 V, 16 bit (LSB 305 µV ≈ 0.039 µm).
    pub adc: AdcParams,
}

impl ProbeParams {
    /// An 8 mm probe system zero-shifted onto a ±10 V 16-bit ADC (see the field docs).
    pub fn defaults() -> Self {
        Self {
            sensitivity_v_per_m: 7.87e3,
            offset_v: 0.0,
            linear_range_m: 1.0e-3,
            saturation_min_v: -9.5,
            saturation_max_v: 9.5,
            noise_rms_v: 5.0e-3,
            adc: AdcParams::defaults(),
        }
    }

    /// Check the fields; `prefix` names the struct in errors (e.g. `radial_probe`).
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        finite(prefix, "sensitivity_v_per_m", self.sensitivity_v_per_m)?;
        if self.sensitivity_v_per_m == 0.0 {
            return Err(param_err(prefix, "sensitivity_v_per_m", "must be non-zero"));
        }
        finite(prefix, "offset_v", self.offset_v)?;
        positive(prefix, "linear_range_m", self.linear_range_m)?;
        finite(prefix, "saturation_min_v", self.saturation_min_v)?;
        finite(prefix, "saturation_max_v", self.saturation_max_v)?;
        non_negative(prefix, "noise_rms_v", self.noise_rms_v)?;
        self.adc.validate(&join(prefix, "adc"))?;
        // The linear span must be representable, or the probe's rated range is a fiction.
        let half_span_v = self.sensitivity_v_per_m.abs() * self.linear_range_m;
        let (lo, hi) = (self.offset_v - half_span_v, self.offset_v + half_span_v);
        if self.saturation_min_v > lo {
            return Err(param_err(
                prefix,
                "saturation_min_v",
                format!("must be <= {lo} V, the low end of the linear span"),
            ));
        }
        if self.saturation_max_v < hi {
            return Err(param_err(
                prefix,
                "saturation_max_v",
                format!("must be >= {hi} V, the high end of the linear span"),
            ));
        }
        if self.adc.range_min_v > lo {
            return Err(param_err(
                &join(prefix, "adc"),
                "range_min_v",
                format!("must be <= {lo} V so the ADC sees the linear span"),
            ));
        }
        if self.adc.range_max_v < hi {
            return Err(param_err(
                &join(prefix, "adc"),
                "range_max_v",
                format!("must be >= {hi} V so the ADC sees the linear span"),
            ));
        }
        Ok(())
    }
}

impl Default for ProbeParams {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Coil-current sensor: the power amplifier's current-monitor output (or a Hall transducer)
/// into a DAQ channel. `volts = offset_v + sensitivity_v_per_a · i + noise`, quantised (and so
/// clipped) by the ADC. The reading also carries the DAQ's conversion back to amperes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentSensorParams {
    /// Default 1 V/A: ±10 V ↔ ±10 A covers a ~3 A bias plus the full control swing of a typical
    /// AMB coil amplifier. Set the ADC range in "amps" and 1 V/A to read amperes directly.
    pub sensitivity_v_per_a: f64,
    /// Output at zero current \[V\]. Default 0 V (a trimmed monitor output).
    pub offset_v: f64,
    /// White-noise RMS at the output \[V\]. Default 2 mV (≈2 mA): Hall transducer plus PWM ripple
    /// left after the monitor's filter.
    pub noise_rms_v: f64,
    /// ADC of the DAQ channel. Default ±10 V, 16 bit (LSB ≈ 0.31 mA).
    pub adc: AdcParams,
}

impl CurrentSensorParams {
    /// 1 V/A monitor on a ±10 V 16-bit ADC (see the field docs).
    pub fn defaults() -> Self {
        Self { sensitivity_v_per_a: 1.0, offset_v: 0.0, noise_rms_v: 2.0e-3, adc: AdcParams::defaults() }
    }

    /// Check the fields; `prefix` names the struct in errors (e.g. `coil_current`).
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        finite(prefix, "sensitivity_v_per_a", self.sensitivity_v_per_a)?;
        if self.sensitivity_v_per_a == 0.0 {
            return Err(param_err(prefix, "sensitivity_v_per_a", "must be non-zero"));
        }
        finite(prefix, "offset_v", self.offset_v)?;
        non_negative(prefix, "noise_rms_v", self.noise_rms_v)?;
        self.adc.validate(&join(prefix, "adc"))
    }
}

impl Default for CurrentSensorParams {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Thermocouple with its conditioning module: first-order lag of the junction, noise, resolution,
/// its own sample rate and reading range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermocoupleParams {
    /// Junction time constant \[s\]. Default 0.5 s: a ~1 mm sheathed, grounded-junction type K
    /// pressed against the race. 0 means no lag.
    pub time_constant_s: f64,
    /// White-noise RMS of the reading \[°C\]. Default 0.05 °C: a DAQ thermocouple module after its
    /// mains-rejection filter; half the resolution, so the reading dithers by one count.
    pub noise_rms_c: f64,
    /// Reading resolution \[°C\]. Default 0.1 °C, the usual display/register resolution.
    pub resolution_c: f64,
    /// Sample rate \[Hz\]. Default 10 Hz: thermocouple modules integrate over mains cycles and
    /// rarely exceed 10–100 S/s; bearing temperatures move in seconds.
    pub sample_rate_hz: f64,
    /// Bottom of the reading range \[°C\]. Default −200 °C (type K instrument range).
    pub range_min_c: f64,
    /// Top of the reading range \[°C\]. Default 1372 °C, the type K upper limit. An `Open`
    /// thermocouple reads exactly this value (upscale burnout, as most modules are configured).
    pub range_max_c: f64,
}

impl ThermocoupleParams {
    /// Sheathed type K on a 10 Hz module (see the field docs).
    pub fn defaults() -> Self {
        Self {
            time_constant_s: 0.5,
            noise_rms_c: 0.05,
            resolution_c: 0.1,
            sample_rate_hz: 10.0,
            range_min_c: -200.0,
            range_max_c: 1372.0,
        }
    }

    /// Check the fields; `prefix` names the struct in errors (e.g. `thermocouple`).
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        non_negative(prefix, "time_constant_s", self.time_constant_s)?;
        non_negative(prefix, "noise_rms_c", self.noise_rms_c)?;
        positive(prefix, "resolution_c", self.resolution_c)?;
        positive(prefix, "sample_rate_hz", self.sample_rate_hz)?;
        finite(prefix, "range_min_c", self.range_min_c)?;
        finite(prefix, "range_max_c", self.range_max_c)?;
        if self.range_max_c <= self.range_min_c {
            return Err(param_err(prefix, "range_max_c", "must be greater than range_min_c"));
        }
        Ok(())
    }
}

impl Default for ThermocoupleParams {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Speed sensor: a rev/min reading and a once-per-revolution key-phasor (a notch under a probe).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedSensorParams {
    /// White-noise RMS of the speed reading \[rev/min\]. Default 0.5 rev/min: edge-timing jitter of a
    /// counter-timer tach is a few 1e-5 of the reading at tens of krev/min.
    pub noise_rms_rpm: f64,
    /// Resolution of the speed reading \[rev/min\]. Default 0.1 rev/min, the tach register's count.
    pub resolution_rpm: f64,
    /// Spin angle at which the key-phasor notch passes its probe \[rad\]; edges occur at
    /// `keyphasor_angle_rad + 2πk`. Default 0.
    pub keyphasor_angle_rad: f64,
}

impl SpeedSensorParams {
    /// See the field docs.
    pub fn defaults() -> Self {
        Self { noise_rms_rpm: 0.5, resolution_rpm: 0.1, keyphasor_angle_rad: 0.0 }
    }

    /// Check the fields; `prefix` names the struct in errors (e.g. `speed`).
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        non_negative(prefix, "noise_rms_rpm", self.noise_rms_rpm)?;
        positive(prefix, "resolution_rpm", self.resolution_rpm)?;
        finite(prefix, "keyphasor_angle_rad", self.keyphasor_angle_rad)
    }
}

impl Default for SpeedSensorParams {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Everything a [`SensorBank`](super::SensorBank) needs. Radial probes share one set of
/// parameters, and so do the ten coil-current sensors and the thermocouples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    /// The four radial probes (top-x, top-y, bottom-x, bottom-y).
    pub radial_probe: ProbeParams,
    /// The axial probe (same 8 mm probe system by default).
    pub axial_probe: ProbeParams,
    /// All coil-current sensors.
    pub coil_current: CurrentSensorParams,
    /// All thermocouples.
    pub thermocouple: ThermocoupleParams,
    /// The speed sensor and key-phasor.
    pub speed: SpeedSensorParams,
}

impl SensorParams {
    /// The probe of bearing axis `k` (order of `amb_axis`): the axial one, or a radial one.
    pub fn probe(&self, k: usize) -> &ProbeParams {
        if k == crate::model::flywheel::amb_axis::AXIAL {
            &self.axial_probe
        } else {
            &self.radial_probe
        }
    }

    /// The defaults of each part (see their docs).
    pub fn defaults() -> Self {
        Self {
            radial_probe: ProbeParams::defaults(),
            axial_probe: ProbeParams::defaults(),
            coil_current: CurrentSensorParams::defaults(),
            thermocouple: ThermocoupleParams::defaults(),
            speed: SpeedSensorParams::defaults(),
        }
    }

    /// Check every field; the error names it by its dotted path.
    pub fn validate(&self) -> Result<(), SensorError> {
        self.radial_probe.validate("radial_probe")?;
        self.axial_probe.validate("axial_probe")?;
        self.coil_current.validate("coil_current")?;
        self.thermocouple.validate("thermocouple")?;
        self.speed.validate("speed")
    }
}

impl Default for SensorParams {
    fn default() -> Self {
        Self::defaults()
    }
}
