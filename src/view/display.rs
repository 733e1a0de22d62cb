//! Display helpers: turning a rig's streams into what a person looks at, the same way for the live
//! Foxglove bridge and for a recording.
//!
//! The rig publishes raw signals; a control engineer watching a drop wants the orbit at each
//! catcher bearing against its clearance circle, the whirl, the contact force and the events as a
//! log. [`Display`] takes every message of a rig as it arrives (key tail and bytes) and hands out
//! the messages of the display topics: the raw streams, decimated to the display rate where they
//! are fast, plus the [`OrbitView`](pb::OrbitView) of each catcher plane and the events as
//! `foxglove.Log`. Decimation is by simulated time, so the rate holds whatever the rig's speed
//! (real time, lockstep or free) and a recording shows what the live view showed.

use std::collections::VecDeque;

use crate::rig::RigEvent;
use crate::transport::codec::{self, Wire};
use foxglove::messages::{log::Level, Log, Timestamp};

use crate::transport::pb;

/// Every display topic starts with this.
pub const TOPIC_ROOT: &str = "/flywheel";
/// The orbit views of the top and bottom catcher planes.
pub const ORBIT_TOPICS: [&str; 2] = ["/flywheel/display/orbit_top", "/flywheel/display/orbit_bottom"];
/// The rig's events as `foxglove.Log`.
pub const EVENT_LOG_TOPIC: &str = "/flywheel/display/events";
/// Points of the clearance circle in an [`OrbitView`](pb::OrbitView) (every 5°, closed).
pub const CIRCLE_POINTS: usize = 73;

/// The rig streams a display carries: key tail, message type, and whether it is fast enough to
/// need decimating (one message per tick, or the ground truth at up to the tick rate).
pub const STREAMS: [(&str, &str, bool); 7] = [
    ("sample/fast", "flywheel.v1.FastSample", true),
    ("command", "flywheel.v1.Command", true),
    ("truth", "flywheel.v1.GroundTruth", true),
    ("sample/thermocouple", "flywheel.v1.ThermocoupleSample", false),
    ("status", "flywheel.v1.RigStatus", false),
    ("event", "flywheel.v1.RigEvent", false),
    ("alarm", "flywheel.v1.Alarm", false),
];

/// The display topic of a rig stream: `/flywheel/<key tail>`. No rig id in it, so one layout
/// serves every rig; the rig id travels in the channel's metadata.
pub fn stream_topic(key_tail: &str) -> String {
    format!("{TOPIC_ROOT}/{key_tail}")
}

/// Every topic a display publishes, with its schema name: the layout may name only these.
pub fn all_topics() -> Vec<(String, &'static str)> {
    let mut t: Vec<(String, &'static str)> =
        STREAMS.iter().map(|&(k, ty, _)| (stream_topic(k), ty)).collect();
    t.extend(ORBIT_TOPICS.iter().map(|&o| (o.to_string(), "flywheel.v1.OrbitView")));
    t.push((EVENT_LOG_TOPIC.to_string(), "foxglove.Log"));
    t
}

/// Lets through at most one message per period of simulated time: the first message in each
/// cell of the grid k·period. A new epoch (a reset) or time going backwards starts afresh.
#[derive(Debug, Clone)]
pub struct Decimator {
    period_s: f64,
    cell: Option<(u64, i64)>,
}

impl Decimator {
    pub fn new(rate_hz: f64) -> Self {
        Self { period_s: 1.0 / rate_hz, cell: None }
    }

    /// Whether the message with this header is shown.
    pub fn admit(&mut self, epoch: u64, sim_time_s: f64) -> bool {
        // The small bias keeps a tick that lands exactly on a cell boundary in that cell despite
        // rounding (t = k/f computed as k·dt).
        let cell = ((sim_time_s + 1e-9) / self.period_s).floor() as i64;
        let admit = match self.cell {
            Some((e, c)) if e == epoch => cell > c,
            _ => true,
        };
        if admit {
            self.cell = Some((epoch, cell));
        }
        admit
    }
}

/// A message for a display topic.
#[derive(Debug, Clone, PartialEq)]
pub enum Output<'a> {
    /// A rig stream, passed on unchanged (`index` into [`STREAMS`]).
    Stream { index: usize, bytes: &'a [u8] },
    /// The orbit view of catcher plane `plane` (0 top, 1 bottom).
    Orbit { plane: usize, view: &'a pb::OrbitView },
    /// A rig event as a log line.
    Event(&'a Log),
}

/// Why a message could not be displayed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DisplayError {
    #[error("key `{0}` carries no stream a display shows")]
    UnknownKey(String),
    #[error("a message on `{key}` does not decode as {ty}: {reason}")]
    Decode { key: String, ty: &'static str, reason: String },
    #[error("a ground-truth sample has {0} catcher-orbit values, not 4")]
    OrbitShape(usize),
}

/// The display state of one rig.
pub struct Display {
    decimators: Vec<Decimator>,
    orbit_decimator: Decimator,
    /// Radial clearance of the top and bottom catcher bearings [µm]; orbit views wait for it.
    clearance_um: Option<[f64; 2]>,
    tick_period_s: Option<f64>,
    trail_len: usize,
    trails: [VecDeque<(f64, f64)>; 2],
    views: [pb::OrbitView; 2],
    /// The clearance circle's points on the unit circle, closed (first = last).
    unit_circle: [(f64, f64); CIRCLE_POINTS],
    log: Log,
    /// Messages that could not be displayed (counted, never shown).
    pub rejected: u64,
}

impl Display {
    /// `display_rate_hz` caps the fast streams and the orbit views; `trail_samples` is how many
    /// ground-truth samples of orbit each view carries.
    pub fn new(display_rate_hz: f64, trail_samples: usize) -> Self {
        let view = |plane: &str| pb::OrbitView {
            plane: plane.into(),
            circle_points: CIRCLE_POINTS as u32,
            plot_x_um: Vec::with_capacity(CIRCLE_POINTS + trail_samples),
            circle_y_um: Vec::with_capacity(CIRCLE_POINTS + trail_samples),
            orbit_y_um: Vec::with_capacity(CIRCLE_POINTS + trail_samples),
            ..Default::default()
        };
        Self {
            decimators: STREAMS.iter().map(|_| Decimator::new(display_rate_hz)).collect(),
            orbit_decimator: Decimator::new(display_rate_hz),
            clearance_um: None,
            tick_period_s: None,
            trail_len: trail_samples.max(1),
            trails: std::array::from_fn(|_| VecDeque::with_capacity(trail_samples.max(1))),
            views: [view("top"), view("bottom")],
            unit_circle: std::array::from_fn(|k| {
                let a = std::f64::consts::TAU * k as f64 / (CIRCLE_POINTS - 1) as f64;
                (a.cos(), a.sin())
            }),
            log: Log::default(),
            rejected: 0,
        }
    }

    /// Takes what the display needs from the rig's description: the catcher clearances (orbit
    /// views start once they are known) and the tick period (for the commands' times).
    pub fn describe(&mut self, d: &pb::RigDescription) -> Result<(), String> {
        let c = &d.catcher_clearance_um;
        if c.len() != 2 || !c.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(format!(
                "the rig's description gives catcher clearances {c:?} µm, not two positive values"
            ));
        }
        if !(d.tick_rate_hz.is_finite() && d.tick_rate_hz > 0.0) {
            return Err(format!("the rig's description gives tick rate {} Hz", d.tick_rate_hz));
        }
        self.clearance_um = Some([c[0], c[1]]);
        self.tick_period_s = Some(1.0 / d.tick_rate_hz);
        Ok(())
    }

    pub fn clearance_um(&self) -> Option<[f64; 2]> {
        self.clearance_um
    }

    /// Takes one message of the rig (`key_tail` is its key after `flywheel/v1/<rig>/`) and calls
    /// `out` with each display message it makes, in order.
    pub fn push(
        &mut self,
        key_tail: &str,
        bytes: &[u8],
        mut out: impl FnMut(Output<'_>),
    ) -> Result<(), DisplayError> {
        let r = self.push_inner(key_tail, bytes, &mut out);
        if r.is_err() {
            self.rejected += 1;
        }
        r
    }

    fn push_inner(
        &mut self,
        key_tail: &str,
        bytes: &[u8],
        out: &mut impl FnMut(Output<'_>),
    ) -> Result<(), DisplayError> {
        let index = STREAMS
            .iter()
            .position(|&(k, _, _)| k == key_tail)
            .ok_or_else(|| DisplayError::UnknownKey(key_tail.to_string()))?;
        let (_, ty, fast) = STREAMS[index];
        let bad = |reason: String| DisplayError::Decode { key: key_tail.to_string(), ty, reason };
        // The ground truth is decoded once, for the orbit views and its own header.
        let truth_header = match key_tail {
            "truth" => {
                let g = pb::GroundTruth::from_wire(bytes).map_err(|e| bad(e.to_string()))?;
                self.push_truth(&g, out)?;
                Some(g.header.ok_or_else(|| bad("missing header".into()))?)
            }
            "event" => {
                let e = pb::RigEvent::from_wire(bytes).map_err(|e| bad(e.to_string()))?;
                self.event_log(&e);
                None
            }
            _ => None,
        };
        let show = if fast {
            // A fast message whose time is not known yet (a command before the description) waits.
            let h = match truth_header {
                Some(h) => Some(h),
                None => header_of(key_tail, bytes, self.tick_period_s).map_err(bad)?,
            };
            h.is_some_and(|h| self.decimators[index].admit(h.epoch, h.sim_time_s))
        } else {
            true
        };
        if show {
            out(Output::Stream { index, bytes });
        }
        if key_tail == "event" {
            out(Output::Event(&self.log));
        }
        Ok(())
    }

    fn push_truth(
        &mut self,
        g: &pb::GroundTruth,
        out: &mut impl FnMut(Output<'_>),
    ) -> Result<(), DisplayError> {
        let orbit = &g.catcher_orbit_um;
        if orbit.len() != 4 {
            return Err(DisplayError::OrbitShape(orbit.len()));
        }
        let h = g.header.clone().unwrap_or_default();
        for (plane, trail) in self.trails.iter_mut().enumerate() {
            if trail.len() == self.trail_len {
                trail.pop_front();
            }
            trail.push_back((orbit[2 * plane], orbit[2 * plane + 1]));
        }
        let Some(clearance) = self.clearance_um else { return Ok(()) };
        if !self.orbit_decimator.admit(h.epoch, h.sim_time_s) {
            return Ok(());
        }
        for plane in 0..2 {
            let v = &mut self.views[plane];
            let (x, y) = (orbit[2 * plane], orbit[2 * plane + 1]);
            let c = clearance[plane];
            v.header = Some(h.clone());
            v.x_um = x;
            v.y_um = y;
            v.radius_um = x.hypot(y);
            v.clearance_um = c;
            v.eccentricity_ratio = v.radius_um / c;
            v.contact = g.contact.get(plane).copied().unwrap_or(false);
            v.contact_force_n = g.contact_force_n.get(plane).copied().unwrap_or(0.0);
            v.whirl_rev_per_min = if plane == 0 { g.whirl_top_rev_per_min } else { g.whirl_rev_per_min };
            v.plot_x_um.clear();
            v.circle_y_um.clear();
            v.orbit_y_um.clear();
            for &(cx, cy) in &self.unit_circle {
                v.plot_x_um.push(c * cx);
                v.circle_y_um.push(c * cy);
                v.orbit_y_um.push(f64::NAN);
            }
            for &(tx, ty) in &self.trails[plane] {
                v.plot_x_um.push(tx);
                v.circle_y_um.push(f64::NAN);
                v.orbit_y_um.push(ty);
            }
            out(Output::Orbit { plane, view: &self.views[plane] });
        }
        Ok(())
    }

    fn event_log(&mut self, e: &pb::RigEvent) {
        let h = e.header.clone().unwrap_or_default();
        let level = match codec::decode_event(e) {
            Ok(RigEvent::Watchdog { .. } | RigEvent::FirstContact { .. }) => Level::Error,
            Ok(
                RigEvent::FaultActivated { .. }
                | RigEvent::MotorTripped { .. }
                | RigEvent::CommandRejected { .. },
            ) => Level::Warning,
            _ => Level::Info,
        };
        let wall = u64::try_from(h.wall_time_unix_ns).unwrap_or(0);
        self.log = Log {
            timestamp: Some(Timestamp::new((wall / 1_000_000_000) as u32, (wall % 1_000_000_000) as u32)),
            level: level as i32,
            message: format!("t = {:.4} s (tick {}): {} {}", h.sim_time_s, h.tick, e.kind, e.detail_json),
            name: format!("rig {}", h.rig_id),
            file: String::new(),
            line: 0,
        };
    }
}

/// The header of a fast-stream message. A command carries the tick it answers, not a header: its
/// simulated time is that tick times `tick_period_s`, so it is None until the rig's description
/// has given the tick period.
pub fn header_of(
    key_tail: &str,
    bytes: &[u8],
    tick_period_s: Option<f64>,
) -> Result<Option<pb::Header>, String> {
    Ok(match key_tail {
        "sample/fast" => Some(
            pb::FastSample::from_wire(bytes).map_err(|e| e.to_string())?.header.ok_or("missing header")?,
        ),
        "truth" => Some(
            pb::GroundTruth::from_wire(bytes).map_err(|e| e.to_string())?.header.ok_or("missing header")?,
        ),
        "command" => {
            let c = pb::Command::from_wire(bytes).map_err(|e| e.to_string())?;
            tick_period_s.map(|dt| pb::Header {
                tick: c.answers_tick,
                epoch: c.epoch,
                sim_time_s: c.answers_tick as f64 * dt,
                ..Default::default()
            })
        }
        _ => None,
    })
}
