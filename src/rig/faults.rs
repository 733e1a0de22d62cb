//! Faults a test engineer injects into the rig: now or at a simulated time, each acknowledged
//! with an id, listable, cleared one by one or all at once.
//!
//! Spec syntax (command line `--fault`, and later the network), `KIND:ARGS[@TIME_S]`:
//! - `mb:<top|bottom|axial|all>:<power_loss|trip|stuck=VOLTS>` — magnetic-bearing failure: supply
//!   lost (currents decay through the coils), amplifier trip (currents to zero at once), or an
//!   amplifier output stuck at a voltage;
//! - `side_load:<top|bottom>:<x|y>:<NEWTONS>` — a force command on one axis of one bearing, applied
//!   through the actuator and its current limits;
//! - `sensor:<channel>:<stuck[=V]|offset=V|gain=F|noise=RMS|dropout|open>` with channel a sensor
//!   name such as `probe.top_x`, `coil.top_x_pos`, `thermocouple.bottom_outer_race`, `speed`;
//! - `unbalance:<motor|flywheel>:<ECCENTRICITY_M>:<PHASE_DEG>` — e.g. a mass loss;
//! - `controller_loss` — the in-process controller stops answering (the watchdog then acts);
//! - `excite:<top_x|top_y|bottom_x|bottom_y|axial>:<FREQ_HZ>:<AMPLITUDE_M>` — the sine of
//!   ISO 14839-3's sensitivity test, added to the probe signal the controller reads on that axis:
//!   e_k = A sin(2π f t_k) at each sample's rig time t_k (phase referenced to rig time 0), A a
//!   displacement-equivalent amplitude (the probe's sensitivity makes it volts), 0 < A ≤ 100 µm.
//!   A test signal, not a failure: the rotor still counts as healthy while only excitations are
//!   active. Excitations on one axis add (a multi-sine), at most
//!   [`MAX_EXCITATIONS_PER_AXIS`]; the rig refuses one at or above its Nyquist frequency.
//!
//! Examples: `mb:all:power_loss@0.2`, `side_load:top:x:444.82`, `sensor:probe.top_x:offset=0.5@0.1`,
//! `excite:top_x:250:5e-6`.
//!
//! A spec that parses can still be refused by the rig that is to run it ([`FaultManager::admit`]):
//! only the rig knows its tick rate and what its table already holds.

use serde::{Deserialize, Serialize};

use crate::rig::sensors::{Channel, ProbeId, SensorFault};

/// Most excitations one axis carries at once (scheduled or active): the rig sums them from a fixed
/// array, so a tick never allocates.
pub const MAX_EXCITATIONS_PER_AXIS: usize = 4;

/// Largest excitation amplitude [m]: 100 µm, well inside the 254 µm catcher clearance, so an
/// excitation stays a test signal and cannot itself drop the rotor.
pub const MAX_EXCITATION_AMPLITUDE_M: f64 = 1e-4;

/// Which magnetic bearing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MbSelect {
    Top,
    Bottom,
    Axial,
    All,
}

/// A radial magnetic bearing: where a side load can act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RadialBearing {
    Top,
    Bottom,
}

impl RadialBearing {
    pub fn select(self) -> MbSelect {
        match self {
            RadialBearing::Top => MbSelect::Top,
            RadialBearing::Bottom => MbSelect::Bottom,
        }
    }
}

/// A radial bearing's axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RadialAxis {
    X,
    Y,
}

impl RadialAxis {
    /// 0 for x, 1 for y: the axis' place in a radial bearing's pair.
    pub fn index(self) -> usize {
        match self {
            RadialAxis::X => 0,
            RadialAxis::Y => 1,
        }
    }
}

/// How it fails.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MbFailure {
    PowerLoss,
    Trip,
    Stuck { voltage_v: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Body {
    Motor,
    Flywheel,
}

/// One fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum Fault {
    MagneticBearing {
        which: MbSelect,
        failure: MbFailure,
    },
    /// A steady force commanded through a radial bearing's coils (the types admit no axial one).
    SideLoad {
        bearing: RadialBearing,
        axis: RadialAxis,
        force_n: f64,
    },
    Sensor {
        channel: Channel,
        fault: SensorFault,
    },
    Unbalance {
        body: Body,
        eccentricity_m: f64,
        phase_deg: f64,
    },
    ControllerLoss,
    /// ISO 14839-3's test sine, added to the controller's probe input on `axis` (the probe's own
    /// axis, in [`crate::model::flywheel::amb_axis`] order): `sensitivity · amplitude_m ·
    /// sin(2π frequency_hz t_k)` volts at each sample's rig time t_k, after the sensor model.
    Excitation {
        axis: ProbeId,
        frequency_hz: f64,
        amplitude_m: f64,
    },
}

impl Fault {
    /// A test signal rather than a failure: the rig still counts the rotor as healthy while it is
    /// active.
    pub fn is_test_signal(&self) -> bool {
        matches!(self, Fault::Excitation { .. })
    }
}

/// Why a fault spec was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("fault `{spec}`: {reason}")]
pub struct FaultSpecError {
    pub spec: String,
    pub reason: String,
}

fn num(spec: &str, what: &str, text: &str) -> Result<f64, FaultSpecError> {
    let v: f64 = text.trim().parse().map_err(|_| FaultSpecError {
        spec: spec.into(),
        reason: format!("{what} `{text}` is not a number"),
    })?;
    if !v.is_finite() {
        return Err(FaultSpecError { spec: spec.into(), reason: format!("{what} must be finite") });
    }
    Ok(v)
}

/// Parses a fault spec; returns the fault and its activation time (None: now).
pub fn parse_fault(spec: &str) -> Result<(Fault, Option<f64>), FaultSpecError> {
    let err = |r: &str| FaultSpecError { spec: spec.into(), reason: r.into() };
    let (body, at) = match spec.rsplit_once('@') {
        Some((b, t)) => {
            let t = num(spec, "time", t)?;
            if t < 0.0 {
                return Err(err("the time must be >= 0"));
            }
            (b, Some(t))
        }
        None => (spec, None),
    };
    let parts: Vec<&str> = body.split(':').map(str::trim).collect();
    let bearing = |s: &str| match s {
        "top" => Ok(MbSelect::Top),
        "bottom" => Ok(MbSelect::Bottom),
        "axial" => Ok(MbSelect::Axial),
        "all" => Ok(MbSelect::All),
        _ => Err(err(&format!("unknown bearing `{s}` (top, bottom, axial, all)"))),
    };
    let fault = match parts.as_slice() {
        ["mb", which, how] => {
            let failure = match *how {
                "power_loss" => MbFailure::PowerLoss,
                "trip" => MbFailure::Trip,
                h if h.starts_with("stuck=") => {
                    MbFailure::Stuck { voltage_v: num(spec, "voltage", &h[6..])? }
                }
                h => return Err(err(&format!("unknown failure `{h}` (power_loss, trip, stuck=VOLTS)"))),
            };
            Fault::MagneticBearing { which: bearing(which)?, failure }
        }
        ["side_load", which, axis, force] => {
            let b = match bearing(which)? {
                MbSelect::Top => RadialBearing::Top,
                MbSelect::Bottom => RadialBearing::Bottom,
                _ => return Err(err("a side load acts on the top or bottom radial bearing")),
            };
            let axis = match *axis {
                "x" => RadialAxis::X,
                "y" => RadialAxis::Y,
                a => return Err(err(&format!("unknown axis `{a}` (x, y)"))),
            };
            Fault::SideLoad { bearing: b, axis, force_n: num(spec, "force", force)? }
        }
        ["sensor", channel, what] => {
            let ch = Channel::ALL
                .iter()
                .copied()
                .find(|c| c.name() == *channel)
                .ok_or_else(|| err(&format!("unknown sensor channel `{channel}`")))?;
            let (kind, val) = match what.split_once('=') {
                Some((k, v)) => (k, Some(num(spec, "value", v)?)),
                None => (*what, None),
            };
            let fault = match (kind, val) {
                ("stuck", v) => SensorFault::Stuck { value: v },
                ("offset", Some(v)) => SensorFault::Offset { value: v },
                ("gain", Some(v)) => SensorFault::Gain { factor: v },
                ("noise", Some(v)) if v >= 0.0 => SensorFault::ExtraNoise { rms: v },
                ("dropout", None) => SensorFault::Dropout,
                ("open", None) => SensorFault::Open,
                _ => {
                    return Err(err(&format!(
                    "unknown sensor fault `{what}` (stuck[=V], offset=V, gain=F, noise=RMS, dropout, open)"
                )))
                }
            };
            Fault::Sensor { channel: ch, fault }
        }
        ["unbalance", body, e, phase] => {
            let body = match *body {
                "motor" => Body::Motor,
                "flywheel" => Body::Flywheel,
                b => return Err(err(&format!("unknown body `{b}` (motor, flywheel)"))),
            };
            let e = num(spec, "eccentricity", e)?;
            if !(0.0..=1e-3).contains(&e) {
                return Err(err("eccentricity must be in [0, 1 mm]"));
            }
            Fault::Unbalance { body, eccentricity_m: e, phase_deg: num(spec, "phase", phase)? }
        }
        ["controller_loss"] => Fault::ControllerLoss,
        ["excite", axis, f, a] => {
            let axis = ProbeId::ALL.into_iter().find(|p| p.axis_name() == *axis).ok_or_else(|| {
                err(&format!("unknown axis `{axis}` (top_x, top_y, bottom_x, bottom_y, axial)"))
            })?;
            let frequency_hz = num(spec, "frequency", f)?;
            if frequency_hz <= 0.0 {
                return Err(err("the frequency must be finite and > 0 [Hz]"));
            }
            let amplitude_m = num(spec, "amplitude", a)?;
            if !(amplitude_m > 0.0 && amplitude_m <= MAX_EXCITATION_AMPLITUDE_M) {
                return Err(err(
                    "the amplitude must be finite, > 0 and at most 1e-4 m (100 µm): an excitation \
                     is a test signal, not a fault that could drop the rotor",
                ));
            }
            Fault::Excitation { axis, frequency_hz, amplitude_m }
        }
        _ => {
            return Err(err("expected mb:…, side_load:…, sensor:…, unbalance:…, controller_loss or excite:…"))
        }
    };
    Ok((fault, at))
}

/// Why a rig refused a fault that parsed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultRefused {
    #[error(
        "excitation at {frequency_hz} Hz: at or above the Nyquist frequency {nyquist_hz} Hz of the \
         rig's {tick_rate_hz} Hz tick (a sine sampled there aliases to a lower frequency)"
    )]
    AboveNyquist { frequency_hz: f64, nyquist_hz: f64, tick_rate_hz: f64 },
    #[error(
        "excitation on {axis}: the axis already carries {max} excitations (scheduled or active), \
         the most it sums; clear one first"
    )]
    TooManyExcitations { axis: &'static str, max: usize },
}

/// Whether a rig ticking at `tick_rate_hz` takes every one of `faults`, in order, into an empty
/// table: the check of a list before a rig is built or reset with it.
pub fn admit_all<'a>(
    faults: impl IntoIterator<Item = &'a Fault>,
    tick_rate_hz: f64,
) -> Result<(), FaultRefused> {
    let mut table = FaultManager::default();
    for f in faults {
        table.admit(f, tick_rate_hz)?;
        table.inject(*f, None, 0.0);
    }
    Ok(())
}

/// Where a fault is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultState {
    Scheduled,
    Active,
    Cleared,
}

/// A fault the rig knows about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultEntry {
    pub id: u32,
    pub fault: Fault,
    /// Activation time [s] (simulated).
    pub at_s: f64,
    pub state: FaultState,
}

/// The fault table: ids, schedule, activation and clearing.
#[derive(Debug, Default)]
pub struct FaultManager {
    entries: Vec<FaultEntry>,
    next_id: u32,
}

impl FaultManager {
    /// Whether a rig ticking at `tick_rate_hz` takes `fault` into this table: an excitation must
    /// lie below the Nyquist frequency and find room on its axis. [`Self::inject`] trusts the
    /// caller to have asked (the rig's `inject` does).
    pub fn admit(&self, fault: &Fault, tick_rate_hz: f64) -> Result<(), FaultRefused> {
        let Fault::Excitation { axis, frequency_hz, .. } = *fault else { return Ok(()) };
        let nyquist_hz = tick_rate_hz / 2.0;
        if frequency_hz >= nyquist_hz {
            return Err(FaultRefused::AboveNyquist { frequency_hz, nyquist_hz, tick_rate_hz });
        }
        let on_axis = self
            .entries
            .iter()
            .filter(|e| e.state != FaultState::Cleared)
            .filter(|e| matches!(e.fault, Fault::Excitation { axis: a, .. } if a == axis))
            .count();
        if on_axis >= MAX_EXCITATIONS_PER_AXIS {
            return Err(FaultRefused::TooManyExcitations {
                axis: axis.axis_name(),
                max: MAX_EXCITATIONS_PER_AXIS,
            });
        }
        Ok(())
    }

    /// Registers a fault to start at `at_s` (or at `now_s`); returns its id (the acknowledgement).
    pub fn inject(&mut self, fault: Fault, at_s: Option<f64>, now_s: f64) -> u32 {
        self.next_id += 1;
        let at = at_s.unwrap_or(now_s).max(now_s);
        self.entries.push(FaultEntry { id: self.next_id, fault, at_s: at, state: FaultState::Scheduled });
        self.next_id
    }

    /// Scheduled faults due at `t_s` become active; returns them.
    pub fn activate_due(&mut self, t_s: f64, out: &mut Vec<FaultEntry>) {
        for e in &mut self.entries {
            if e.state == FaultState::Scheduled && e.at_s <= t_s + 1e-12 {
                e.state = FaultState::Active;
                out.push(*e);
            }
        }
    }

    /// Clears one fault; returns it if it was scheduled or active.
    pub fn clear(&mut self, id: u32) -> Option<FaultEntry> {
        let e = self.entries.iter_mut().find(|e| e.id == id && e.state != FaultState::Cleared)?;
        let was = *e;
        e.state = FaultState::Cleared;
        Some(was)
    }

    /// Clears every fault; returns those that were active or scheduled.
    pub fn clear_all(&mut self, out: &mut Vec<FaultEntry>) {
        for e in &mut self.entries {
            if e.state != FaultState::Cleared {
                out.push(*e);
                e.state = FaultState::Cleared;
            }
        }
    }

    pub fn list(&self) -> &[FaultEntry] {
        &self.entries
    }

    pub fn active(&self) -> impl Iterator<Item = &FaultEntry> {
        self.entries.iter().filter(|e| e.state == FaultState::Active)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse_fault("mb:all:power_loss@0.2").unwrap(),
            (Fault::MagneticBearing { which: MbSelect::All, failure: MbFailure::PowerLoss }, Some(0.2))
        );
        assert_eq!(
            parse_fault("side_load:top:x:444.82").unwrap().0,
            Fault::SideLoad { bearing: RadialBearing::Top, axis: RadialAxis::X, force_n: 444.82 }
        );
        assert_eq!(
            parse_fault("excite:top_x:250:5e-6").unwrap(),
            (Fault::Excitation { axis: ProbeId::TopX, frequency_hz: 250.0, amplitude_m: 5e-6 }, None)
        );
        assert_eq!(
            parse_fault("excite:axial:12.5:1e-4@0.3").unwrap(),
            (Fault::Excitation { axis: ProbeId::Axial, frequency_hz: 12.5, amplitude_m: 1e-4 }, Some(0.3))
        );
        assert!(matches!(
            parse_fault("sensor:probe.top_x:offset=0.5").unwrap().0,
            Fault::Sensor { fault: SensorFault::Offset { value }, .. } if value == 0.5
        ));
        for (bad, why) in [
            ("mb:middle:trip", "unknown bearing"),
            ("mb:top:explode", "unknown failure"),
            ("sensor:probe.nowhere:dropout", "unknown sensor channel"),
            ("side_load:axial:x:10", "top or bottom"),
            ("mb:all:trip@-1", ">= 0"),
            ("mb:all:trip@soon", "not a number"),
            ("unbalance:rotor:1e-6:0", "unknown body"),
            ("wobble", "expected"),
            ("excite:top_z:250:5e-6", "unknown axis `top_z` (top_x, top_y, bottom_x, bottom_y, axial)"),
            ("excite:top_x:0:5e-6", "frequency must be finite and > 0"),
            ("excite:top_x:-3:5e-6", "frequency must be finite and > 0"),
            ("excite:top_x:inf:5e-6", "frequency must be finite"),
            ("excite:top_x:fast:5e-6", "frequency `fast` is not a number"),
            ("excite:top_x:250:0", "at most 1e-4 m (100 µm)"),
            ("excite:top_x:250:-1e-6", "amplitude must be finite, > 0"),
            ("excite:top_x:250:2e-4", "not a fault that could drop the rotor"),
            ("excite:top_x:250:NaN", "amplitude must be finite"),
            ("excite:top_x:250", "expected"),
        ] {
            let e = parse_fault(bad).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn an_excitation_travels_as_json_with_its_axis_by_name() {
        let (f, _) = parse_fault("excite:bottom_y:250:5e-6").unwrap();
        let json = serde_json::to_value(f).unwrap();
        assert_eq!(
            json,
            serde_json::json!({
                "type": "excitation", "axis": "bottom_y", "frequency_hz": 250.0, "amplitude_m": 5e-6
            })
        );
        assert_eq!(serde_json::from_value::<Fault>(json).unwrap(), f);
        assert!(f.is_test_signal() && !Fault::ControllerLoss.is_test_signal());
    }

    #[test]
    fn the_table_admits_excitations_below_nyquist_and_only_so_many_an_axis() {
        let excite = |axis, f| Fault::Excitation { axis, frequency_hz: f, amplitude_m: 1e-6 };
        let mut m = FaultManager::default();
        let e = m.admit(&excite(ProbeId::TopX, 5000.0), 10_000.0).unwrap_err();
        assert_eq!(
            e,
            FaultRefused::AboveNyquist { frequency_hz: 5000.0, nyquist_hz: 5000.0, tick_rate_hz: 10_000.0 }
        );
        assert!(e.to_string().contains("Nyquist frequency 5000 Hz"), "{e}");
        assert!(m.admit(&excite(ProbeId::TopX, 4999.0), 10_000.0).is_ok());
        assert!(m.admit(&Fault::ControllerLoss, 10_000.0).is_ok(), "only excitations are checked");
        let mut ids = Vec::new();
        for k in 0..MAX_EXCITATIONS_PER_AXIS {
            let f = excite(ProbeId::TopX, 100.0 * (k + 1) as f64);
            m.admit(&f, 10_000.0).unwrap();
            ids.push(m.inject(f, None, 0.0));
        }
        let e = m.admit(&excite(ProbeId::TopX, 7.0), 10_000.0).unwrap_err();
        assert!(e.to_string().contains("top_x: the axis already carries 4 excitations"), "{e}");
        assert!(m.admit(&excite(ProbeId::TopY, 7.0), 10_000.0).is_ok(), "each axis has its own");
        m.clear(ids[0]);
        assert!(m.admit(&excite(ProbeId::TopX, 7.0), 10_000.0).is_ok(), "a cleared one frees room");
        let five = [excite(ProbeId::Axial, 1.0); MAX_EXCITATIONS_PER_AXIS + 1];
        assert!(admit_all(&five[..MAX_EXCITATIONS_PER_AXIS], 10_000.0).is_ok());
        assert!(admit_all(&five, 10_000.0).is_err());
    }

    #[test]
    fn faults_are_acknowledged_scheduled_listed_and_cleared() {
        let mut m = FaultManager::default();
        let a = m.inject(Fault::ControllerLoss, Some(0.5), 0.0);
        let b = m.inject(Fault::ControllerLoss, None, 0.1);
        assert_ne!(a, b);
        let mut out = Vec::new();
        m.activate_due(0.1, &mut out);
        assert_eq!(out.iter().map(|e| e.id).collect::<Vec<_>>(), [b]);
        out.clear();
        m.activate_due(0.5, &mut out);
        assert_eq!(out.iter().map(|e| e.id).collect::<Vec<_>>(), [a]);
        assert_eq!(m.active().count(), 2);
        assert!(m.clear(a).is_some());
        assert!(m.clear(a).is_none(), "clearing twice is refused");
        out.clear();
        m.clear_all(&mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(m.active().count(), 0);
        assert_eq!(m.list().len(), 2);
    }
}
