//! The one codec between the wire contract and the rig's types. Decoding never trusts the bytes:
//! a message that does not decode, has the wrong shape, or carries non-finite or out-of-range
//! values is an error that names what is wrong (the rig counts it and goes on).

use prost::Message;

use super::pb;
use crate::model::flywheel::amb_axis;
use crate::rig::controller::{Command, CommandError, Observation};
use crate::rig::RigEvent;

/// Why an incoming message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    #[error("{what}: does not decode ({reason})")]
    Decode { what: &'static str, reason: String },
    #[error("{what}: field `{field}` has {got} values, expected {expected}")]
    Shape { what: &'static str, field: &'static str, got: usize, expected: usize },
    #[error("{what}: field `{field}`[{index}] = {value} is not finite")]
    NonFinite { what: &'static str, field: &'static str, index: usize, value: f64 },
    #[error("{what}: field `{field}`[{index}] = {value} is outside ±{limit}")]
    OutOfRange { what: &'static str, field: &'static str, index: usize, value: f64, limit: f64 },
    #[error("{what}: {reason}")]
    Invalid { what: &'static str, reason: &'static str },
}

/// Encodes any contract message into a new buffer.
pub fn encode<M: Message>(m: &M) -> Vec<u8> {
    m.encode_to_vec()
}

/// Decodes any contract message, naming it in the error. Only the wire format is checked here;
/// the typed decoders below ([`decode_command_from`], [`decode_fast_sample`]) also check shapes
/// and ranges.
pub fn decode<M: Message + Default>(bytes: &[u8]) -> Result<M, CodecError> {
    M::decode(bytes).map_err(|e| CodecError::Decode { what: message_name::<M>(), reason: e.to_string() })
}

/// Every contract message in and out of the wire: `m.to_wire()` and `pb::X::from_wire(bytes)`,
/// so nothing outside this module needs prost's own encode and decode.
pub trait Wire: Message + Default + Sized {
    fn to_wire(&self) -> Vec<u8> {
        encode(self)
    }
    fn from_wire(bytes: &[u8]) -> Result<Self, CodecError> {
        decode(bytes)
    }
}

impl<M: Message + Default> Wire for M {}

/// The contract's name of a message type (`pb::FaultReply` → `FaultReply`).
fn message_name<M>() -> &'static str {
    let full = std::any::type_name::<M>();
    full.rsplit("::").next().unwrap_or(full)
}

/// Encodes any contract message into `buf` (cleared first; reuse it to avoid allocating).
pub fn encode_into<M: Message>(m: &M, buf: &mut Vec<u8>) {
    buf.clear();
    // Encoding into a Vec grows it as needed and cannot fail.
    let _ = m.encode(buf);
}

/// An event as the `event` key carries it: its kind, and the event itself as JSON (its kind under
/// `event`, its fields beside it). The one place an event becomes a message.
pub fn event(header: Option<pb::Header>, e: &RigEvent) -> pb::RigEvent {
    pb::RigEvent { header, kind: e.kind().into(), detail_json: serde_json::to_string(e).unwrap_or_default() }
}

/// The event an `event` message carries, or why it is not one this build knows.
pub fn decode_event(m: &pb::RigEvent) -> Result<RigEvent, CodecError> {
    serde_json::from_str(&m.detail_json)
        .map_err(|e| CodecError::Decode { what: "RigEvent.detail_json", reason: e.to_string() })
}

/// The fast-path sample of one tick.
pub fn fast_sample(
    rig_id: &str,
    wall_time_unix_ns: i64,
    obs: &Observation,
    keyphasor: bool,
) -> pb::FastSample {
    pb::FastSample {
        header: Some(pb::Header {
            rig_id: rig_id.to_string(),
            tick: obs.tick,
            sim_time_s: obs.time_s,
            wall_time_unix_ns,
            epoch: 0,
        }),
        probe_v: obs.probe_v.to_vec(),
        coil_current_a: obs.coil_current_a.iter().flatten().copied().collect(),
        speed_rev_per_min: obs.speed_rev_per_min,
        keyphasor,
    }
}

/// The ground truth of one instant, in the contract's units and orders.
pub fn ground_truth(
    header: Option<pb::Header>,
    g: &crate::rig::GroundTruth,
    active_fault_ids: Vec<u32>,
) -> pb::GroundTruth {
    let s = &g.sample;
    pb::GroundTruth {
        header,
        probe_true_um: g.probe_true_um.to_vec(),
        speed_rev_per_min: vec![
            s.rotor_speed_rev_per_min,
            s.race_speed_top_rev_per_min,
            s.race_speed_bottom_rev_per_min,
        ],
        contact_force_n: vec![s.normal_force_top_n, s.normal_force_bottom_n, s.axial_force_n],
        contact: vec![g.radial_contact[0], g.radial_contact[1], g.axial_contact],
        whirl_rev_per_min: s.whirl_bottom_rev_per_min,
        node_temperature_c: s.temperatures_c.iter().flatten().copied().collect(),
        coil_current_a: g.coil_current_a.iter().flatten().copied().collect(),
        active_fault_ids,
        catcher_orbit_um: vec![s.x_top_um, s.y_top_um, s.x_bottom_um, s.y_bottom_um],
        whirl_top_rev_per_min: s.whirl_top_rev_per_min,
    }
}

/// Decodes a fast-path sample back into the controller's observation (what a controller over
/// the network receives), checking its shape.
pub fn decode_fast_sample(bytes: &[u8]) -> Result<(pb::Header, Observation), CodecError> {
    const WHAT: &str = "FastSample";
    let m: pb::FastSample = decode(bytes)?;
    let header = m.header.ok_or(CodecError::Invalid { what: WHAT, reason: "missing header" })?;
    shape(WHAT, "probe_v", m.probe_v.len(), amb_axis::COUNT)?;
    shape(WHAT, "coil_current_a", m.coil_current_a.len(), 2 * amb_axis::COUNT)?;
    let obs = Observation {
        tick: header.tick,
        time_s: header.sim_time_s,
        probe_v: std::array::from_fn(|k| m.probe_v[k]),
        coil_current_a: std::array::from_fn(|k| [m.coil_current_a[2 * k], m.coil_current_a[2 * k + 1]]),
        speed_rev_per_min: m.speed_rev_per_min,
        keyphasor: m.keyphasor,
    };
    Ok((header, obs))
}

/// Encodes a controller's command answering `answers_tick`.
pub fn command(controller_id: &str, answers_tick: u64, c: &Command) -> pb::Command {
    pb::Command {
        controller_id: controller_id.to_string(),
        answers_tick,
        control_current_a: c.control_current_a.to_vec(),
        epoch: 0,
    }
}

/// Decodes and checks a command: five finite control currents within ±`limit_a`. Returns the
/// tick it answers and the command.
pub fn decode_command(bytes: &[u8], limit_a: f64) -> Result<(u64, Command), CodecError> {
    decode_command_with_epoch(bytes, limit_a).map(|(t, _, c)| (t, c))
}

/// [`decode_command`], also returning the epoch the command answers.
pub fn decode_command_with_epoch(bytes: &[u8], limit_a: f64) -> Result<(u64, u64, Command), CodecError> {
    decode_command_from(bytes, limit_a).map(|d| (d.tick, d.epoch, d.command))
}

/// A checked command with who sent it.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedCommand {
    pub controller_id: String,
    /// The sample it answers (0: the sample the rig arms on).
    pub tick: u64,
    pub epoch: u64,
    pub command: Command,
}

/// [`decode_command`], with the sender's id and the epoch.
pub fn decode_command_from(bytes: &[u8], limit_a: f64) -> Result<DecodedCommand, CodecError> {
    const WHAT: &str = "Command";
    let m: pb::Command = decode(bytes)?;
    shape(WHAT, "control_current_a", m.control_current_a.len(), amb_axis::COUNT)?;
    let command = Command { control_current_a: std::array::from_fn(|k| m.control_current_a[k]) };
    command.check(limit_a).map_err(|e| match e {
        CommandError::NonFinite { axis, value } => {
            CodecError::NonFinite { what: WHAT, field: "control_current_a", index: axis, value }
        }
        CommandError::OutOfRange { axis, value, limit } => {
            CodecError::OutOfRange { what: WHAT, field: "control_current_a", index: axis, value, limit }
        }
    })?;
    Ok(DecodedCommand { command, tick: m.answers_tick, epoch: m.epoch, controller_id: m.controller_id })
}

fn shape(what: &'static str, field: &'static str, got: usize, expected: usize) -> Result<(), CodecError> {
    if got == expected {
        Ok(())
    } else {
        Err(CodecError::Shape { what, field, got, expected })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_event_kind_travels_as_its_tag_and_decodes_back_to_itself() {
        use crate::rig::faults::parse_fault;
        use crate::rig::WatchdogPolicy;
        let (fault, _) = parse_fault("sensor:probe.top_x:offset=0.5").unwrap();
        let (excite, _) = parse_fault("excite:axial:40:2e-6").unwrap();
        let id = String::from("ctl");
        let events = [
            RigEvent::FaultInjected { time_s: 0.1, id: 1, at_s: 0.2, fault },
            RigEvent::FaultActivated { time_s: 0.2, id: 1, fault },
            RigEvent::FaultActivated { time_s: 0.2, id: 2, fault: excite },
            RigEvent::FaultCleared { time_s: 0.3, id: 1 },
            RigEvent::FirstContact { time_s: 0.25 },
            RigEvent::Watchdog { time_s: 0.4, silent_s: 0.002, policy: WatchdogPolicy::HoldLast },
            RigEvent::CommandRejected { time_s: 0.5, reason: "axis 0".into() },
            RigEvent::MotorTripped { time_s: 0.6 },
            RigEvent::Armed { time_s: 0.0, tick: 0 },
            RigEvent::RunInvalid { time_s: 0.7, reason: "late".into() },
            RigEvent::PhysicsError { time_s: 0.8, tick: 8000, reason: "step".into() },
            RigEvent::ControllerLost { controller_id: id.clone(), tick: 9, epoch: 1, policy: "wait".into() },
            RigEvent::ControllerBack {
                controller_id: id.clone(),
                tick: 19,
                epoch: 1,
                lost_at_tick: 9,
                absent_s: 0.5,
            },
            RigEvent::ControllerTakeover { from: id.clone(), to: "b".into(), tick: 3, epoch: 0 },
            RigEvent::ForeignController {
                controller_id: "x".into(),
                driving_controller_id: id,
                tick: 4,
                epoch: 0,
            },
            RigEvent::Paused { tick: 5000, epoch: 2 },
            RigEvent::LinkLost { tick: 7 },
            RigEvent::LinkRestored { tick: 70, lost_at_tick: 7, outage_s: 1.5, neighbours: 1 },
        ];
        for e in events {
            let m = event(None, &e);
            let json: serde_json::Value = serde_json::from_str(&m.detail_json).unwrap();
            assert_eq!(json["event"], m.kind.as_str(), "{e:?}");
            assert_eq!(m.kind, e.kind());
            assert_eq!(decode_event(&m).unwrap(), e);
        }
        let odd = pb::RigEvent {
            kind: "future_kind".into(),
            detail_json: "{\"event\":\"future_kind\"}".into(),
            ..Default::default()
        };
        assert!(matches!(decode_event(&odd), Err(CodecError::Decode { .. })));
    }

    fn obs() -> Observation {
        Observation {
            tick: 42,
            time_s: 0.0042,
            probe_v: [0.1, -0.2, 0.3, f64::NAN, 0.05],
            coil_current_a: [[4.1, 3.9], [4.0, 4.0], [4.2, 3.8], [4.0, 4.0], [3.0, 5.0]],
            speed_rev_per_min: 40_000.0,
            keyphasor: true,
        }
    }

    #[test]
    fn fast_sample_round_trips_bit_for_bit() {
        let o = obs();
        let mut buf = Vec::new();
        encode_into(&fast_sample("rig-1", 123, &o, true), &mut buf);
        let (h, back) = decode_fast_sample(&buf).unwrap();
        assert_eq!((h.rig_id.as_str(), h.tick, h.wall_time_unix_ns), ("rig-1", 42, 123));
        assert_eq!(back.time_s, o.time_s);
        for k in 0..5 {
            assert_eq!(back.probe_v[k].to_bits(), o.probe_v[k].to_bits());
        }
        assert_eq!(back.coil_current_a, o.coil_current_a);
    }

    #[test]
    fn commands_round_trip_and_bad_ones_are_named() {
        let c = Command { control_current_a: [0.1, -0.2, 0.0, 0.3, -1.07] };
        let mut buf = Vec::new();
        encode_into(&command("ctl", 7, &c), &mut buf);
        assert_eq!(decode_command(&buf, 4.0).unwrap(), (7, c));

        let mut bad = command("ctl", 7, &c);
        bad.control_current_a[2] = f64::NAN;
        encode_into(&bad, &mut buf);
        assert!(matches!(decode_command(&buf, 4.0), Err(CodecError::NonFinite { index: 2, .. })));
        bad.control_current_a[2] = 1e9;
        encode_into(&bad, &mut buf);
        assert!(matches!(decode_command(&buf, 4.0), Err(CodecError::OutOfRange { index: 2, .. })));
        bad.control_current_a.pop();
        encode_into(&bad, &mut buf);
        assert!(matches!(decode_command(&buf, 4.0), Err(CodecError::Shape { got: 4, .. })));
        // Sample 0 is the one the rig arms on: a command may answer it; the sender's id comes back.
        let mut m = command("ctl", 0, &c);
        m.epoch = 3;
        encode_into(&m, &mut buf);
        let d = decode_command_from(&buf, 4.0).unwrap();
        assert_eq!((d.controller_id.as_str(), d.tick, d.epoch, d.command), ("ctl", 0, 3, c));
        // Garbage bytes, and a message of the wrong type, are refused with a reason.
        assert!(matches!(decode_command(&[0xff, 0xff, 0xff], 4.0), Err(CodecError::Decode { .. })));
        encode_into(&fast_sample("rig-1", 0, &obs(), false), &mut buf);
        assert!(decode_command(&buf, 4.0).is_err(), "a FastSample is not a Command");
    }

    #[test]
    fn the_descriptor_set_describes_the_contract() {
        let fds = utf8_lossy(super::super::FILE_DESCRIPTOR_SET);
        for m in ["FastSample", "Command", "GroundTruth", "RigStatus", "FaultRequest", "RigDescription"] {
            assert!(fds.contains(m), "descriptor set lacks {m}");
        }
    }

    /// The message names in a serialised FileDescriptorSet (they are plain UTF-8 in the bytes).
    fn utf8_lossy(bytes: &[u8]) -> String {
        String::from_utf8_lossy(bytes).into_owned()
    }
}
