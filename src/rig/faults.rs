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
//! - `controller_loss` — the in-process controller stops answering (the watchdog then acts).
//!
//! Examples: `mb:all:power_loss@0.2`, `side_load:top:x:444.82`, `sensor:probe.top_x:offset=0.5@0.1`.

use serde::{Deserialize, Serialize};

use crate::rig::sensors::{Channel, SensorFault};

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
        _ => return Err(err("expected mb:…, side_load:…, sensor:…, unbalance:… or controller_loss")),
    };
    Ok((fault, at))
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
        ] {
            let e = parse_fault(bad).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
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
