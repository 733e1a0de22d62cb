//! The reference fault detector, and any detector as a zenoh participant.
//!
//! The reference detector reads only what a real monitoring system sees — the fast sample's
//! probe voltages and coil currents — never the ground truth. It is a baseline, not an oracle:
//! - **mb_failure**: the two coils of a differential pair carry `i+ + i− = 2 i_bias` whenever
//!   neither amplifier clips; a failed amplifier (power loss, trip, stuck) breaks that sum. Five
//!   consecutive samples with the sum off by more than 10% of the bias on an axis raise it,
//!   located by the axes affected (top, bottom, axial, or all). A de-energised coil decays with its
//!   L/R ≈ 37 ms, so the sum crosses that line ≈ 2 ms after a power loss; the coil-current
//!   sensors' 2 mA noise is far below it.
//! - **touchdown**: the radial displacement at a bearing (probe volts over the probe sensitivity)
//!   beyond 75% of the catcher-bearing clearance for three samples.
//! - **sensor_fault** (probes): a NaN (dropout), an output on the driver rails (open circuit), or
//!   a value frozen bit-for-bit for 50 samples (stuck: live probes always carry noise).
//! - **side_load**: the differential (control) current of a radial axis, low-passed at 5 ms,
//!   departs by more than 0.3 A from its 200 ms baseline for 20 samples, after a 50 ms warm-up.
//!
//! Each alarm is raised once per episode (latched); an epoch change (rig reset) clears them.

use std::sync::Mutex;

use crate::transport::codec::Wire;
use zenoh::Wait;

use crate::model::flywheel::amb_axis;
use crate::rig::controller::Observation;
use crate::transport::keys::RigKeys;
use crate::transport::node::NodeError;
use crate::transport::{codec, pb};

/// One alarm a detector raises.
#[derive(Debug, Clone, PartialEq)]
pub struct Raised {
    pub class: &'static str,
    pub location: String,
    pub confidence: f64,
}

/// A fault detector fed one sample at a time.
pub trait Detector {
    /// The alarms this sample raises.
    fn observe(&mut self, obs: &Observation, out: &mut Vec<Raised>);
    /// Forgets everything (the rig was reset).
    fn reset(&mut self);
}

/// Thresholds of the reference detector (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceParams {
    pub bias_current_a: f64,
    pub probe_sensitivity_v_per_m: f64,
    pub catcher_clearance_m: f64,
    pub probe_rail_v: f64,
    pub tick_rate_hz: f64,
}

impl ReferenceParams {
    /// From the rig's published description values (the same a real monitor is configured with).
    pub fn from_config(p: &crate::rig_params::RigParams, cfg: &crate::rig::RigConfig) -> Self {
        Self {
            bias_current_a: cfg.amb.radial.bias_current_a,
            probe_sensitivity_v_per_m: cfg.sensors.radial_probe.sensitivity_v_per_m,
            catcher_clearance_m: p.catcher.radial_clearance_m,
            probe_rail_v: cfg
                .sensors
                .radial_probe
                .saturation_max_v
                .min(-cfg.sensors.radial_probe.saturation_min_v),
            tick_rate_hz: cfg.tick_rate_hz,
        }
    }
}

pub struct ReferenceDetector {
    p: ReferenceParams,
    samples: u64,
    sum_bad: [u32; amb_axis::COUNT],
    touch: [u32; 2],
    frozen: [u32; amb_axis::COUNT],
    last_probe: [f64; amb_axis::COUNT],
    fast: [f64; 4],
    slow: [f64; 4],
    shifted: [u32; 4],
    latched: Vec<(&'static str, String)>,
}

impl ReferenceDetector {
    pub fn new(p: ReferenceParams) -> Self {
        Self {
            p,
            samples: 0,
            sum_bad: [0; amb_axis::COUNT],
            touch: [0; 2],
            frozen: [0; amb_axis::COUNT],
            last_probe: [f64::NAN; amb_axis::COUNT],
            fast: [0.0; 4],
            slow: [0.0; 4],
            shifted: [0; 4],
            latched: Vec::new(),
        }
    }

    fn raise(&mut self, class: &'static str, location: &str, out: &mut Vec<Raised>) {
        if !self.latched.iter().any(|(c, l)| *c == class && l == location) {
            self.latched.push((class, location.to_string()));
            out.push(Raised { class, location: location.to_string(), confidence: 0.0 });
        }
    }
}

const BEARING: [&str; 2] = ["top", "bottom"];
const PROBE: [&str; amb_axis::COUNT] =
    ["probe.top_x", "probe.top_y", "probe.bottom_x", "probe.bottom_y", "probe.axial"];

impl Detector for ReferenceDetector {
    fn observe(&mut self, obs: &Observation, out: &mut Vec<Raised>) {
        self.samples += 1;
        let p = self.p;
        // Amplifier failures: the pair's current sum.
        let mut failed = [false; amb_axis::COUNT];
        for k in 0..amb_axis::COUNT {
            let [ip, im] = obs.coil_current_a[k];
            let off = (ip + im - 2.0 * p.bias_current_a).abs() > p.bias_current_a * 0.1;
            // Once |i_c| reaches i_bias one coil sits at zero and the other near 2 i_bias: the sum
            // departs legitimately then, so a coil above 1.9 i_bias suspends the check.
            let clipping = ip.max(im) > 1.9 * p.bias_current_a;
            self.sum_bad[k] =
                if off && !clipping && ip.is_finite() && im.is_finite() { self.sum_bad[k] + 1 } else { 0 };
            failed[k] = self.sum_bad[k] >= 5;
        }
        if failed.iter().any(|&f| f) {
            let loc = match failed {
                [true, true, true, true, true] => "all",
                [_, _, _, _, true] if !failed[..4].iter().any(|&f| f) => "axial",
                [a, b, false, false, false] if a || b => "top",
                [false, false, c, d, false] if c || d => "bottom",
                _ => "several",
            };
            self.raise("mb_failure", loc, out);
        }
        // Probe faults.
        for k in 0..amb_axis::COUNT {
            let v = obs.probe_v[k];
            let bad = if !v.is_finite() || v.abs() >= p.probe_rail_v {
                true
            } else {
                self.frozen[k] =
                    if v.to_bits() == self.last_probe[k].to_bits() { self.frozen[k] + 1 } else { 0 };
                self.frozen[k] >= 50
            };
            self.last_probe[k] = v;
            if bad {
                self.raise("sensor_fault", PROBE[k], out);
            }
        }
        // Touchdown.
        for (j, name) in BEARING.iter().enumerate() {
            let (vx, vy) = (obs.probe_v[2 * j], obs.probe_v[2 * j + 1]);
            let r = (vx / p.probe_sensitivity_v_per_m).hypot(vy / p.probe_sensitivity_v_per_m);
            self.touch[j] =
                if r.is_finite() && r > 0.75 * p.catcher_clearance_m { self.touch[j] + 1 } else { 0 };
            if self.touch[j] >= 3 {
                self.raise("touchdown", name, out);
            }
        }
        // Side load: the control current's step.
        let dt = 1.0 / p.tick_rate_hz;
        let (af, asl) = (dt / 0.005, dt / 0.2);
        let any_failure = self.latched.iter().any(|(c, _)| *c == "mb_failure" || *c == "touchdown");
        for k in 0..4 {
            let [ip, im] = obs.coil_current_a[k];
            if !(ip.is_finite() && im.is_finite()) {
                continue;
            }
            let ic = 0.5 * (ip - im);
            if self.samples == 1 {
                (self.fast[k], self.slow[k]) = (ic, ic);
            }
            self.fast[k] += af * (ic - self.fast[k]);
            self.slow[k] += asl * (ic - self.slow[k]);
            let warm = self.samples as f64 * dt > 0.05;
            self.shifted[k] =
                if warm && (self.fast[k] - self.slow[k]).abs() > 0.3 { self.shifted[k] + 1 } else { 0 };
            if self.shifted[k] >= 20 && !any_failure {
                self.raise("side_load", BEARING[k / 2], out);
            }
        }
    }

    fn reset(&mut self) {
        *self = Self::new(self.p);
    }
}

/// Heartbeats go out every this many ticks (and on the first sample of an epoch).
pub const HEARTBEAT_TICKS: u64 = 100;

/// Keeps a served detector alive; dropping it stops the detector.
pub struct DetectorGuard {
    _sub: zenoh::pubsub::Subscriber<()>,
    _alive: zenoh::liveliness::LivelinessToken,
}

/// Serves `detector` as the zenoh participant `detector_id` on rig `rig_id`: every fast sample
/// is fed to it once (repeats of a tick are skipped), its alarms are published on the `alarm`
/// key, with a heartbeat every [`HEARTBEAT_TICKS`] ticks.
pub fn serve_detector<D: Detector + Send + 'static>(
    session: &zenoh::Session,
    rig_id: &str,
    detector_id: &str,
    detector: D,
) -> Result<DetectorGuard, NodeError> {
    let z = |e: zenoh::Error| NodeError::Zenoh(e.to_string());
    let keys = RigKeys::new(rig_id)?;
    crate::transport::keys::check_id(detector_id)?;
    let alive = session
        .liveliness()
        .declare_token(format!("{}/alive/detector/{detector_id}", keys.all_samples().trim_end_matches("/**")))
        .wait()
        .map_err(z)?;
    let publisher = session
        .declare_publisher(keys.alarm())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .map_err(z)?;
    let id = detector_id.to_string();
    let rig = rig_id.to_string();
    // (detector, epoch, last tick seen, alarm buffer)
    let st = Mutex::new((detector, u64::MAX, 0u64, Vec::new()));
    let sub = session
        .declare_subscriber(keys.fast_sample())
        .callback(move |sample| {
            let Ok((h, obs)) = codec::decode_fast_sample(&sample.payload().to_bytes()) else { return };
            let Ok(mut g) = st.lock() else { return };
            let (det, epoch, last, buf) = &mut *g;
            if h.epoch != *epoch {
                det.reset();
                (*epoch, *last) = (h.epoch, 0);
            }
            if obs.tick <= *last {
                return;
            }
            *last = obs.tick;
            buf.clear();
            det.observe(&obs, buf);
            let alarm = |state: pb::alarm::State, class: &str, location: &str, confidence: f64| pb::Alarm {
                detector_id: id.clone(),
                tick: obs.tick,
                fault_class: class.into(),
                location: location.into(),
                confidence,
                state: state as i32,
                epoch: h.epoch,
                rig_id: rig.clone(),
            };
            for r in buf.iter() {
                let _ = publisher
                    .put(alarm(pb::alarm::State::Raised, r.class, &r.location, r.confidence).to_wire())
                    .wait();
            }
            if obs.tick == 1 || obs.tick % HEARTBEAT_TICKS == 0 {
                let _ = publisher.put(alarm(pb::alarm::State::Heartbeat, "", "", 0.0).to_wire()).wait();
            }
        })
        .wait()
        .map_err(z)?;
    Ok(DetectorGuard { _sub: sub, _alive: alive })
}
