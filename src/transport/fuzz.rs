//! Hostile traffic for a rig's inputs, and what the rig must make of each message.
//!
//! A seeded, structure-aware generator ([`Hostile`]) writes messages for every input of a rig —
//! the `command` key it subscribes to and its `fault`, `control` and `describe` queryables:
//! contract messages with arbitrary field values (NaN, ±inf, ±1e300, wrong lengths, long and
//! non-ASCII strings, every `oneof` arm with wrong and near-valid values), then, for most, one
//! damage: unknown fields appended, a truncation, bit flips, raw bytes, or a message of another
//! type. [`judge`] says, from the contract's rules alone, what the rig must do with a message:
//! refuse it and count it under a reason, or answer it without any effect on the physics.
//!
//! The generator never sends what the rig would rightly act on (a valid command from the driving
//! controller, a parseable fault, a reset): such a draw is counted as withheld and drawn again.
//! What is sent can therefore change no bit of a lockstep run, and the rig's counts must equal
//! the sum of the verdicts exactly (`tests/zenoh_service.rs`, `benches/fuzz.rs`).
//!
//! Built with the `fuzz` feature only: the tests and benches turn it on, the binaries leave it out.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::codec::{self, Wire};
use super::pb;
use crate::rig::controller::Observation;
use crate::rig::faults::parse_fault;
use crate::transport::keys::check_id;
use crate::transport::service::MAX_SET_SPEED_RPM;

/// An input of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Target {
    /// The `command` key (a subscriber).
    Command,
    /// The `fault` queryable.
    Fault,
    /// The `control` queryable.
    Control,
    /// The `describe` queryable.
    Describe,
}

impl Target {
    pub const ALL: [Target; 4] = [Target::Command, Target::Fault, Target::Control, Target::Describe];

    pub fn name(self) -> &'static str {
        match self {
            Target::Command => "command",
            Target::Fault => "fault",
            Target::Control => "control",
            Target::Describe => "describe",
        }
    }
}

/// What the rig must make of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Verdict {
    /// Does not decode, or decodes to nothing the rig can act on: refused, counted as a rejected
    /// message (queries get an error reply).
    Malformed,
    /// A command from another controller id: refused, counted as foreign.
    Foreign,
    /// A command from another epoch: refused, counted as stale.
    Stale,
    /// A command answering a sample never published: refused, counted.
    Unpublished,
    /// A request the loop takes and refuses with a reason (an error reply, a rejected message).
    Refused,
    /// A request answered without effect on the physics (a list, a query, the description).
    Answered,
    /// The rig would act on it: never sent.
    Effective,
}

/// What the judge needs to know of the rig: the id it drives from, its epoch, the newest sample
/// it has published, the coils' current limit and the ids of the faults it holds.
#[derive(Debug, Clone)]
pub struct RigView {
    pub controller_id: String,
    pub epoch: u64,
    pub published: u64,
    pub limit_a: f64,
    pub fault_ids: Vec<u32>,
}

/// The verdict on `bytes` sent to `target` of a rig in the state `rig`, by the contract's rules
/// (`docs/controller-guide.md`): decode, then sender, epoch, tick and values for a command; the
/// action and its arguments for a request.
pub fn judge(target: Target, bytes: &[u8], rig: &RigView) -> Verdict {
    match target {
        Target::Command => match codec::decode_command_from(bytes, rig.limit_a) {
            Err(_) => Verdict::Malformed,
            Ok(d) if d.controller_id != rig.controller_id => Verdict::Foreign,
            Ok(d) if d.epoch != rig.epoch => Verdict::Stale,
            Ok(d) if d.tick > rig.published => Verdict::Unpublished,
            Ok(_) => Verdict::Effective,
        },
        Target::Fault => {
            use pb::fault_request::Action;
            match pb::FaultRequest::from_wire(bytes).ok().and_then(|r| r.action) {
                None => Verdict::Malformed,
                Some(Action::List(_)) => Verdict::Answered,
                Some(Action::ClearAll(_)) => Verdict::Effective,
                Some(Action::Clear(id)) if rig.fault_ids.contains(&id) => Verdict::Effective,
                Some(Action::Clear(_)) => Verdict::Refused,
                Some(Action::Inject(i)) => match parse_fault(&i.spec) {
                    Err(_) => Verdict::Refused,
                    Ok((_, spec_at)) => match i.at_s.or(spec_at) {
                        Some(t) if !t.is_finite() || t < 0.0 => Verdict::Refused,
                        _ => Verdict::Effective,
                    },
                },
            }
        }
        Target::Control => {
            use pb::rig_control::Action;
            let speed_ok = |v: f64| v.is_finite() && (0.0..=MAX_SET_SPEED_RPM).contains(&v);
            let req = pb::RigControl::from_wire(bytes).ok();
            // A lease's texts: non-empty, printable, not too long (the rig's checks).
            let text_ok = |t: &str, max: usize| {
                !t.is_empty() && t.chars().count() <= max && !t.chars().any(char::is_control)
            };
            let campaign_ok = req.as_ref().is_some_and(|r| text_ok(&r.campaign_id, 128));
            match req.and_then(|r| r.action) {
                None => Verdict::Malformed,
                Some(Action::Query(_)) => Verdict::Answered,
                // Claiming the rig changes who may drive it, not the physics.
                Some(Action::Lease(l))
                    if campaign_ok
                        && text_ok(&l.holder, 256)
                        && l.duration_s.is_finite()
                        && l.duration_s > 0.0
                        && l.duration_s <= 3600.0 =>
                {
                    Verdict::Answered
                }
                Some(Action::Lease(_)) => Verdict::Refused,
                Some(Action::ReleaseLease(true)) if campaign_ok => Verdict::Answered,
                Some(Action::ReleaseLease(_)) => Verdict::Refused,
                // Only `true` acts; `false` is refused with a reason.
                Some(Action::Reset(false) | Action::Pause(false) | Action::Resume(false)) => Verdict::Refused,
                Some(Action::Reset(true) | Action::Pause(true) | Action::Resume(true)) => Verdict::Effective,
                Some(Action::SetSpeedRevPerMin(v)) if !speed_ok(v) => Verdict::Refused,
                Some(Action::SetSpeedRevPerMin(_)) => Verdict::Effective,
                Some(Action::TakeOver(id)) if check_id(&id).is_err() => Verdict::Refused,
                Some(Action::TakeOver(_)) => Verdict::Effective,
                Some(Action::ResetTo(r)) => {
                    let bad_start = r.start.as_deref().is_some_and(|s| s != "levitated" && s != "resting");
                    let bad_speed = r.speed_rev_per_min.is_some_and(|v| !speed_ok(v));
                    let bad_fault = r.fault_specs.iter().any(|s| parse_fault(s).is_err());
                    if bad_start || bad_speed || bad_fault {
                        Verdict::Refused
                    } else {
                        Verdict::Effective
                    }
                }
            }
        }
        // The description ignores what a query carries.
        Target::Describe => Verdict::Answered,
    }
}

/// Values that break arithmetic.
const ABSURD: [f64; 10] =
    [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 0.0, -0.0, 1e-300, 7.9, -9.0];

/// Fault specs close to valid ones, and wrong ones.
const NEAR_SPECS: [&str; 14] = [
    "mb:all:power_loss",
    "mb:top:stuck=NaN",
    "mb:sideways:trip",
    "side_load:top:x:1e300",
    "side_load:top:z:10",
    "sensor:probe_top_x:gain=inf",
    "sensor:nothing:dropout",
    "unbalance:motor:1e-6:abc",
    "controller_loss",
    "mb:all:power_loss@-1",
    "mb:all:power_loss@NaN",
    "",
    "::::",
    "mb:all:power_loss@1@2",
];

/// The seeded generator.
pub struct Hostile {
    rng: ChaCha8Rng,
    /// Draws the rig would have acted on, drawn again (by target).
    pub withheld: [u64; 4],
}

impl Hostile {
    pub fn new(seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed), withheld: [0; 4] }
    }

    /// The next message for `target` and the rig's due verdict on it, never [`Verdict::Effective`].
    pub fn next(&mut self, target: Target, rig: &RigView) -> (Vec<u8>, Verdict) {
        loop {
            let mut bytes = self.message(target, rig);
            self.damage(&mut bytes);
            match judge(target, &bytes, rig) {
                Verdict::Effective => self.withheld[target as usize] += 1,
                v => return (bytes, v),
            }
        }
    }

    fn text(&mut self) -> String {
        let r = &mut self.rng;
        match r.gen_range(0..6) {
            0 => String::new(),
            1 => "x".repeat(r.gen_range(60..400)),
            2 => "контроллер/*/$?#".into(),
            3 => (0..r.gen_range(1..24)).map(|_| r.gen_range(' '..='~')).collect(),
            4 => (0..r.gen_range(1..12)).map(|_| r.gen::<char>()).collect(),
            _ => format!("intruder-{}", r.gen_range(0..40)),
        }
    }

    fn float(&mut self, typical: f64) -> f64 {
        if self.rng.gen_bool(0.5) {
            ABSURD[self.rng.gen_range(0..ABSURD.len())]
        } else {
            self.rng.gen_range(-typical..typical)
        }
    }

    fn tick(&mut self, rig: &RigView) -> u64 {
        match self.rng.gen_range(0..5) {
            0 => 0,
            1 => rig.published,
            2 => rig.published.saturating_add(self.rng.gen_range(1..1000)),
            3 => u64::MAX,
            _ => self.rng.gen(),
        }
    }

    fn spec(&mut self) -> String {
        if self.rng.gen_bool(0.7) {
            let mut s = NEAR_SPECS[self.rng.gen_range(0..NEAR_SPECS.len())].to_string().into_bytes();
            // A character or two replaced.
            for _ in 0..self.rng.gen_range(0..3) {
                if !s.is_empty() {
                    let i = self.rng.gen_range(0..s.len());
                    s[i] = self.rng.gen_range(b' '..=b'~');
                }
            }
            String::from_utf8_lossy(&s).into_owned()
        } else {
            self.text()
        }
    }

    /// A message of `target`'s type with arbitrary field values.
    fn message(&mut self, target: Target, rig: &RigView) -> Vec<u8> {
        match target {
            Target::Command => {
                let id = match self.rng.gen_range(0..4) {
                    0 => rig.controller_id.clone(),
                    _ => self.text(),
                };
                // Most are well-formed, so that the sender, epoch and tick rules are reached.
                let currents = if self.rng.gen_bool(0.7) {
                    (0..5).map(|_| self.rng.gen_range(-rig.limit_a..=rig.limit_a)).collect()
                } else {
                    let limit = rig.limit_a * 1.5;
                    (0..self.rng.gen_range(0..10)).map(|_| self.float(limit)).collect()
                };
                let epoch = if self.rng.gen_bool(0.5) { rig.epoch } else { self.rng.gen() };
                pb::Command {
                    controller_id: id,
                    answers_tick: self.tick(rig),
                    control_current_a: currents,
                    epoch,
                }
                .to_wire()
            }
            Target::Fault => {
                use pb::fault_request::{Action, Inject};
                let action = match self.rng.gen_range(0..6) {
                    0 | 1 => {
                        let at_s = self.rng.gen_bool(0.5).then(|| self.float(10.0));
                        Some(Action::Inject(Inject { spec: self.spec(), at_s }))
                    }
                    2 => Some(Action::Clear(self.rng.gen())),
                    3 => Some(Action::ClearAll(self.rng.gen())),
                    4 => Some(Action::List(self.rng.gen())),
                    _ => None,
                };
                pb::FaultRequest { action }.to_wire()
            }
            Target::Control => {
                use pb::rig_control::Action;
                let action = match self.rng.gen_range(0..9) {
                    0 => Some(Action::Reset(self.rng.gen())),
                    1 => Some(Action::Pause(self.rng.gen())),
                    2 => Some(Action::Resume(self.rng.gen())),
                    3 => Some(Action::SetSpeedRevPerMin(self.float(1e5))),
                    4 => Some(Action::Query(self.rng.gen())),
                    5 => Some(Action::TakeOver(self.text())),
                    6 => Some(Action::ResetTo(pb::ResetTo {
                        start: self.rng.gen_bool(0.5).then(|| self.text()),
                        speed_rev_per_min: self.rng.gen_bool(0.5).then(|| self.float(1e5)),
                        seed: self.rng.gen_bool(0.5).then(|| self.rng.gen()),
                        run_ticks: self.rng.gen(),
                        fault_specs: (0..self.rng.gen_range(0..3)).map(|_| self.spec()).collect(),
                    })),
                    _ => None,
                };
                pb::RigControl { action, ..Default::default() }.to_wire()
            }
            Target::Describe => (0..self.rng.gen_range(0..32)).map(|_| self.rng.gen()).collect(),
        }
    }

    /// One damage, or none: unknown fields, a truncation, bit flips, raw bytes, another type.
    fn damage(&mut self, b: &mut Vec<u8>) {
        let r = &mut self.rng;
        match r.gen_range(0..20) {
            // Unknown fields: a field number the contract does not use, of every wire type.
            0..=3 => {
                for _ in 0..r.gen_range(1..4) {
                    let field: u64 = r.gen_range(16..(1 << 29));
                    let wire = [0u64, 1, 2, 5][r.gen_range(0..4)];
                    varint(b, (field << 3) | wire);
                    match wire {
                        0 => varint(b, r.gen()),
                        1 => b.extend_from_slice(&r.gen::<u64>().to_le_bytes()),
                        2 => {
                            let n = r.gen_range(0..40);
                            varint(b, n as u64);
                            b.extend((0..n).map(|_| r.gen::<u8>()));
                        }
                        _ => b.extend_from_slice(&r.gen::<u32>().to_le_bytes()),
                    }
                }
            }
            4..=6 if !b.is_empty() => b.truncate(r.gen_range(0..b.len())),
            7..=10 if !b.is_empty() => {
                for _ in 0..r.gen_range(1..9) {
                    let bit = r.gen_range(0..8 * b.len());
                    b[bit / 8] ^= 1 << (bit % 8);
                }
            }
            11 | 12 => *b = (0..r.gen_range(0..256)).map(|_| r.gen()).collect(),
            13 => {
                *b = match r.gen_range(0..3) {
                    0 => codec::fast_sample("x", 0, &Observation::default(), false).to_wire(),
                    1 => pb::RigStatus { mode: "lockstep".into(), ..Default::default() }.to_wire(),
                    _ => pb::FaultReply { error: "x".into(), ..Default::default() }.to_wire(),
                }
            }
            // Intact.
            _ => {}
        }
    }
}

fn varint(b: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        b.push((v as u8) | 0x80);
        v >>= 7;
    }
    b.push(v as u8);
}

/// Verdicts counted by target.
#[derive(Debug, Default, Clone)]
pub struct Tally {
    pub counts: std::collections::BTreeMap<(Target, Verdict), u64>,
}

impl Tally {
    pub fn add(&mut self, t: Target, v: Verdict) {
        *self.counts.entry((t, v)).or_default() += 1;
    }
    pub fn get(&self, t: Target, v: Verdict) -> u64 {
        self.counts.get(&(t, v)).copied().unwrap_or(0)
    }
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
    /// The rig's `rejected_messages`: malformed commands and requests, and requests refused.
    pub fn rejected_messages(&self) -> u64 {
        let m = |t| self.get(t, Verdict::Malformed) + self.get(t, Verdict::Refused);
        m(Target::Command) + m(Target::Fault) + m(Target::Control)
    }
    /// Requests the loop took (`fault_requests`, `control_requests`): refused or answered.
    pub fn requests(&self, t: Target) -> u64 {
        self.get(t, Verdict::Refused) + self.get(t, Verdict::Answered)
    }
}

/// What a flood sent and what came back.
#[derive(Debug, Default, Clone)]
pub struct FloodReport {
    /// The verdicts of what was sent.
    pub sent: Tally,
    /// Queries answered as their verdict says (an error reply for a refusal, none for an answer).
    pub replies_as_judged: u64,
    /// Queries whose reply said otherwise than the verdict, or did not decode.
    pub replies_otherwise: u64,
    /// Queries that got no reply within their timeout.
    pub unanswered: u64,
    pub wall_s: f64,
}

/// Queries in flight at once during a flood.
const IN_FLIGHT: usize = 32;

/// Sends `per_target` hostile messages to each of the rig's inputs (`targets`), interleaved:
/// commands published (congestion blocks: every one arrives), queries sent with up to 32 in
/// flight, and every reply checked against its verdict. The rig should not be running ticks
/// (paused), so that the verdicts, which depend on the sample it has published, hold.
pub fn flood(
    session: &zenoh::Session,
    keys: &super::keys::RigKeys,
    rig: &RigView,
    targets: &[Target],
    per_target: u64,
    seed: u64,
) -> Result<FloodReport, zenoh::Error> {
    use zenoh::Wait;
    type Pending = (Target, Verdict, zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>);
    let start = std::time::Instant::now();
    let mut h = Hostile::new(seed);
    let mut report = FloodReport::default();
    let command = session
        .declare_publisher(keys.command())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()?;
    let mut pending: std::collections::VecDeque<Pending> = std::collections::VecDeque::new();
    let settle = |p: Pending, report: &mut FloodReport| {
        let (t, v, replies) = p;
        let Ok(reply) = replies.recv() else {
            report.unanswered += 1;
            return;
        };
        let bytes = match reply.result() {
            Ok(s) => s.payload().to_bytes().into_owned(),
            Err(_) => {
                report.replies_otherwise += 1;
                return;
            }
        };
        let refused = matches!(v, Verdict::Malformed | Verdict::Refused);
        let as_judged = match t {
            Target::Fault => pb::FaultReply::from_wire(&bytes).is_ok_and(|r| r.error.is_empty() != refused),
            Target::Control => {
                pb::ControlReply::from_wire(&bytes).is_ok_and(|r| r.error.is_empty() != refused)
            }
            Target::Describe => pb::RigDescription::from_wire(&bytes).is_ok_and(|d| !d.rig_id.is_empty()),
            Target::Command => false,
        };
        if as_judged {
            report.replies_as_judged += 1;
        } else {
            report.replies_otherwise += 1;
        }
    };
    for _ in 0..per_target {
        for &t in targets {
            let (bytes, v) = h.next(t, rig);
            report.sent.add(t, v);
            let key = match t {
                Target::Command => {
                    command.put(bytes).wait()?;
                    continue;
                }
                Target::Fault => keys.fault(),
                Target::Control => keys.control(),
                Target::Describe => keys.describe(),
            };
            if pending.len() >= IN_FLIGHT {
                let p = pending.pop_front().expect("in flight");
                settle(p, &mut report);
            }
            let replies =
                session.get(key).payload(bytes).timeout(std::time::Duration::from_secs(10)).wait()?;
            pending.push_back((t, v, replies));
        }
    }
    while let Some(p) = pending.pop_front() {
        settle(p, &mut report);
    }
    report.wall_s = start.elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> RigView {
        RigView {
            controller_id: "reference".into(),
            epoch: 0,
            published: 100,
            limit_a: 8.0,
            fault_ids: vec![1],
        }
    }

    #[test]
    fn the_judge_follows_the_contract() {
        let r = rig();
        let good = crate::rig::controller::Command { control_current_a: [0.1, 0.0, 0.0, 0.0, -1.0] };
        let cmd = |id: &str, tick, epoch| {
            let mut m = codec::command(id, tick, &good);
            m.epoch = epoch;
            judge(Target::Command, &m.to_wire(), &r)
        };
        assert_eq!(cmd("reference", 100, 0), Verdict::Effective);
        assert_eq!(cmd("reference", 101, 0), Verdict::Unpublished);
        assert_eq!(cmd("reference", 5, 1), Verdict::Stale);
        assert_eq!(cmd("other", 5, 0), Verdict::Foreign);
        assert_eq!(judge(Target::Command, &[0xff, 0xff], &r), Verdict::Malformed);
        let fault = |a| judge(Target::Fault, &pb::FaultRequest { action: Some(a) }.to_wire(), &r);
        use pb::fault_request::{Action as F, Inject};
        assert_eq!(fault(F::List(true)), Verdict::Answered);
        assert_eq!(fault(F::Clear(1)), Verdict::Effective);
        assert_eq!(fault(F::Clear(2)), Verdict::Refused);
        let inject = |spec: &str, at_s| fault(F::Inject(Inject { spec: spec.into(), at_s }));
        assert_eq!(inject("mb:all:power_loss", None), Verdict::Effective);
        assert_eq!(inject("mb:all:power_loss", Some(f64::NAN)), Verdict::Refused);
        assert_eq!(inject("mb:sideways:trip", None), Verdict::Refused);
        let control = |a| {
            judge(Target::Control, &pb::RigControl { action: Some(a), ..Default::default() }.to_wire(), &r)
        };
        use pb::rig_control::Action as C;
        assert_eq!(control(C::Query(true)), Verdict::Answered);
        assert_eq!(control(C::Pause(false)), Verdict::Refused);
        assert_eq!(control(C::SetSpeedRevPerMin(1e6)), Verdict::Refused);
        assert_eq!(control(C::SetSpeedRevPerMin(30_000.0)), Verdict::Effective);
        assert_eq!(control(C::TakeOver("a/b".into())), Verdict::Refused);
        assert_eq!(
            judge(Target::Control, &pb::RigControl { action: None, ..Default::default() }.to_wire(), &r),
            Verdict::Malformed
        );
    }

    #[test]
    fn the_generator_is_seeded_never_sends_what_acts_and_reaches_every_verdict() {
        let r = rig();
        let draw = |seed| {
            let mut h = Hostile::new(seed);
            let mut tally = Tally::default();
            let mut bytes = Vec::new();
            for i in 0..20_000 {
                let t = Target::ALL[i % 4];
                let (b, v) = h.next(t, &r);
                assert_eq!(judge(t, &b, &r), v);
                tally.add(t, v);
                bytes.push(b);
            }
            (tally, bytes, h.withheld)
        };
        let (tally, a, withheld) = draw(7);
        assert_eq!(a, draw(7).1, "the same seed, the same messages");
        assert_eq!(tally.get(Target::Command, Verdict::Effective), 0);
        for v in [Verdict::Malformed, Verdict::Foreign, Verdict::Stale, Verdict::Unpublished] {
            assert!(tally.get(Target::Command, v) > 100, "{v:?}: {tally:?}");
        }
        for t in [Target::Fault, Target::Control] {
            for v in [Verdict::Malformed, Verdict::Refused, Verdict::Answered] {
                assert!(tally.get(t, v) > 100, "{t:?} {v:?}: {tally:?}");
            }
            assert!(withheld[t as usize] > 0, "some draws would have acted and were withheld");
        }
    }
}
