//! `flywheel-hil sensitivity`: the ISO 14839-3 sensitivity test of the controller under test,
//! against a rig serving anywhere (whatever controller drives it) or against its own in-process
//! rig with the reference controller; with the linear model's prediction for the reference
//! controller beside the measurement.

use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use serde::Serialize;

use super::net::ZenohArgs;
use super::RigSource;
use crate::commission::{self, by_axis, Action, AxisResult, Sweep, SweepPlan, AXES};
use crate::config;
use crate::linear;
use crate::model::flywheel::amb_axis;
use crate::output::{plot_sensitivity, write_json, SensitivityCurve};
use crate::rig::{RigConfig, RigEvent};
use crate::rig_params::RigParams;
use crate::transport::codec::{self, Wire};
use crate::transport::{keys::RigKeys, node, pb};

/// What the sweep covers.
#[derive(Debug, Clone)]
pub struct SensitivityArgs {
    pub axes: Vec<usize>,
    pub from_hz: f64,
    pub to_hz: f64,
    pub points: usize,
    pub amplitude_m: f64,
    pub blocks: u32,
    /// Predict S for the reference controller's law on the rig (always for the in-process rig).
    pub predict_reference: bool,
}

/// Parses `top_x,axial` or `all` into axis indices.
pub fn parse_axes(text: &str) -> Result<Vec<usize>> {
    if text.trim() == "all" {
        return Ok((0..amb_axis::COUNT).collect());
    }
    text.split(',')
        .map(|a| {
            AXES.iter().position(|n| *n == a.trim()).with_context(|| {
                format!("--axes: unknown axis `{a}` (top_x, top_y, bottom_x, bottom_y, axial or all)")
            })
        })
        .collect()
}

fn plan(
    args: &SensitivityArgs,
    probe_v_per_m: [f64; amb_axis::COUNT],
    lead_s: f64,
    speed_rev_per_min: f64,
) -> SweepPlan {
    SweepPlan {
        axes: args.axes.clone(),
        frequencies_hz: SweepPlan::log_frequencies(args.from_hz, args.to_hz, args.points),
        amplitude_m: args.amplitude_m,
        probe_v_per_m,
        blocks: args.blocks,
        block_periods: 4.0,
        min_block_s: 0.02,
        settle_periods: 10.0,
        min_settle_s: 0.05,
        lead_s,
        synchronous_hz: Some(speed_rev_per_min / 60.0),
    }
}

/// The document `sensitivity.json` holds.
#[derive(Debug, Serialize)]
pub struct SensitivityDocument {
    pub rig: String,
    pub controller: String,
    pub speed_rev_per_min: f64,
    pub amplitude_m: f64,
    pub axes: Vec<AxisDocument>,
    /// Largest radial excursion at the catcher planes (top, bottom) from the rig's start, when
    /// known (the in-process rig) [µm]. The rotor stayed levitated: a touchdown during the sweep
    /// ends the test with an error instead of a document.
    pub levitated_max_orbit_um: Option<[f64; 2]>,
}

#[derive(Debug, Serialize)]
pub struct AxisDocument {
    #[serde(flatten)]
    pub measured: AxisResult,
    /// The linear model's S for the reference controller at the measured frequencies.
    pub predicted: Option<Vec<Predicted>>,
    /// Its peak over the band, on a fine grid [dB] and where [Hz], and its zone.
    pub predicted_peak_db: Option<f64>,
    pub predicted_peak_hz: Option<f64>,
    pub predicted_zone: Option<char>,
    /// Largest |measured − predicted| over the measured points [dB].
    pub largest_difference_db: Option<f64>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Predicted {
    pub frequency_hz: f64,
    pub magnitude_db: f64,
    pub phase_deg: f64,
}

/// The prediction for one axis: at the measured points, and its peak on a fine grid.
fn predict(
    closed: &linear::ClosedLoop,
    axis: usize,
    measured: &[commission::Measured],
    band: (f64, f64),
) -> AxisPrediction {
    let at = |f: f64| {
        let s = closed.sensitivity(f)[(axis, axis)];
        Predicted { frequency_hz: f, magnitude_db: 20.0 * s.norm().log10(), phase_deg: s.arg().to_degrees() }
    };
    let points: Vec<Predicted> = measured.iter().map(|m| at(m.frequency_hz)).collect();
    let fine: Vec<Predicted> = SweepPlan::log_frequencies(band.0, band.1, 400).into_iter().map(at).collect();
    let peak =
        fine.iter().copied().max_by(|a, b| a.magnitude_db.total_cmp(&b.magnitude_db)).expect("400 points");
    let worst = measured
        .iter()
        .zip(&points)
        .map(|(m, p)| (m.magnitude_db - p.magnitude_db).abs())
        .fold(0.0, f64::max);
    AxisPrediction { points, fine, peak, worst }
}

struct AxisPrediction {
    points: Vec<Predicted>,
    fine: Vec<Predicted>,
    peak: Predicted,
    worst: f64,
}

/// Writes the document and the picture, prints the verdict per axis.
#[allow(clippy::too_many_arguments)]
fn finish(
    out: &Path,
    rig: &str,
    controller: &str,
    speed: f64,
    args: &SensitivityArgs,
    sweep: &Sweep,
    closed: Option<&linear::ClosedLoop>,
    orbit_m: Option<[f64; 2]>,
) -> Result<SensitivityDocument> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let band = (args.from_hz, args.to_hz);
    let mut axes = Vec::new();
    let mut curves = Vec::new();
    for a in by_axis(&sweep.results) {
        let k = AXES.iter().position(|n| *n == a.axis).expect("the sweep names its axes");
        let p = closed.map(|c| predict(c, k, &a.points, band));
        curves.push(SensitivityCurve {
            axis: a.axis,
            measured: a.points.iter().map(|m| (m.frequency_hz, m.magnitude_db)).collect(),
            predicted: p
                .as_ref()
                .map(|p| p.fine.iter().map(|x| (x.frequency_hz, x.magnitude_db)).collect())
                .unwrap_or_default(),
        });
        let line = format!(
            "  {:<9} peak {:6.2} dB (|S| {:.2}) at {:7.1} Hz: zone {}",
            a.axis,
            a.peak_db,
            10f64.powf(a.peak_db / 20.0),
            a.peak_hz,
            a.zone
        );
        match &p {
            Some(p) => out!(
                "{line}; linear model {:6.2} dB at {:7.1} Hz (zone {}), largest difference {:.2} dB",
                p.peak.magnitude_db,
                p.peak.frequency_hz,
                commission::zone(p.peak.magnitude_db),
                p.worst
            ),
            None => out!("{line}"),
        }
        axes.push(AxisDocument {
            predicted_peak_db: p.as_ref().map(|p| p.peak.magnitude_db),
            predicted_peak_hz: p.as_ref().map(|p| p.peak.frequency_hz),
            predicted_zone: p.as_ref().map(|p| commission::zone(p.peak.magnitude_db)),
            largest_difference_db: p.as_ref().map(|p| p.worst),
            predicted: p.map(|p| p.points),
            measured: a,
        });
    }
    let doc = SensitivityDocument {
        rig: rig.into(),
        controller: controller.into(),
        speed_rev_per_min: speed,
        amplitude_m: args.amplitude_m,
        axes,
        levitated_max_orbit_um: orbit_m.map(|o| o.map(|x| x * 1e6)),
    };
    write_json(&out.join("sensitivity.json"), &doc)?;
    let title = format!("ISO 14839-3 sensitivity: {controller} on {rig} at {speed:.0} rev/min");
    plot_sensitivity(&out.join("sensitivity.png"), &title, &curves)?;
    out!("  {}\n  {}", out.join("sensitivity.json").display(), out.join("sensitivity.png").display());
    Ok(doc)
}

fn reference_prediction(params: &RigParams, cfg: &RigConfig) -> Result<linear::ClosedLoop> {
    let speed = cfg.motor.set_speed_rev_per_min;
    Ok(linear::reference_loop(params, cfg, speed, cfg.command_delay_ticks)?.2)
}

/// The test against the in-process rig with the reference controller, in lockstep.
pub fn sensitivity_in_process(
    src: &RigSource,
    args: &SensitivityArgs,
    out: &Path,
) -> Result<SensitivityDocument> {
    use crate::rig::controller::ReferenceController;
    use crate::rig::faults::parse_fault;
    use crate::rig::{clock::MockClock, run_loop, LoopMode, Rig};
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let speed = cfg.motor.set_speed_rev_per_min;
    let plan = plan(args, std::array::from_fn(|k| cfg.sensors.probe(k).sensitivity_v_per_m), 0.0, speed);
    plan.check(cfg.tick_rate_hz).map_err(anyhow::Error::msg)?;
    let closed = reference_prediction(&params, &cfg)?;
    let offsets: [f64; amb_axis::COUNT] = std::array::from_fn(|k| cfg.sensors.probe(k).offset_v);
    // Two ticks between points: the clear and the next injection.
    let per_point = 2.0 / cfg.tick_rate_hz;
    let n_points = (plan.axes.len() * plan.frequencies_hz.len()) as f64;
    let ticks = ((plan.duration_s() + n_points * per_point) * cfg.tick_rate_hz).ceil() as u64 + 10;
    let mut rig = Rig::new(params, cfg.clone())?;
    let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    let mut sweep = Sweep::new(plan);
    let mut events: Vec<RigEvent> = Vec::new();
    let mut error: Option<String> = None;
    let started = Instant::now();
    out!(
        "sensitivity: the reference controller on the in-process rig at {speed:.0} rev/min, {} points, {:.1} s simulated",
        sweep.progress().1,
        ticks as f64 / cfg.tick_rate_hz
    );
    run_loop(&mut rig, &mut ctl, &MockClock::new(), LoopMode::Lockstep, ticks, |rig| {
        let obs = rig.observation();
        let w: [f64; amb_axis::COUNT] = std::array::from_fn(|k| obs.probe_v[k] - offsets[k]);
        match sweep.on_sample(obs.time_s, &w) {
            Some(Action::Inject(spec)) => match parse_fault(&spec) {
                Ok((fault, at)) => match rig.inject(fault, at, &mut events) {
                    Ok(id) => sweep.acknowledge(id),
                    Err(e) => error = Some(e.to_string()),
                },
                Err(e) => error = Some(e.to_string()),
            },
            Some(Action::Clear(id)) => {
                rig.clear_fault(id, &mut events);
            }
            None => {}
        }
    })?;
    if let Some(e) = error {
        bail!("the sweep's excitation was refused: {e}");
    }
    if !sweep.done() {
        bail!(
            "the sweep did not finish in its {ticks} ticks ({} of {} points)",
            sweep.progress().0,
            sweep.progress().1
        );
    }
    out!("  {} ticks in {:.1} s wall", rig.ticks(), started.elapsed().as_secs_f64());
    if let Some(t) = rig.first_contact_s() {
        bail!("the rotor touched down at {t:.4} s during the sweep");
    }
    finish(
        out,
        "in-process",
        "reference",
        speed,
        args,
        &sweep,
        Some(&closed),
        Some(rig.levitated_max_orbit_m()),
    )
}

/// The test against `rig_id` serving on the network, driven by whatever controller it has.
pub fn sensitivity_remote(
    z: &ZenohArgs,
    rig_id: &str,
    args: &SensitivityArgs,
    timeout_s: f64,
    out: &Path,
) -> Result<SensitivityDocument> {
    use pb::fault_request::{Action as Fa, Inject};
    let keys = RigKeys::new(rig_id)?;
    let session = z.open()?;
    let ask_timeout = Duration::from_secs(10);
    let bytes = node::ask(&session, &keys.describe(), None, ask_timeout)
        .with_context(|| format!("asking rig `{rig_id}` for its description"))?;
    let d = pb::RigDescription::from_wire(bytes.as_slice()).context("the rig's description")?;
    let probe = |k: usize| d.signals.iter().find(|s| s.name == format!("probe.{}", AXES[k]));
    let mut sens = [0.0; amb_axis::COUNT];
    let mut offsets = [0.0; amb_axis::COUNT];
    for k in 0..amb_axis::COUNT {
        let s = probe(k).with_context(|| format!("the rig describes no probe.{}", AXES[k]))?;
        (sens[k], offsets[k]) = (s.sensitivity, s.offset);
    }
    // The rig's own configuration, from its description: what the prediction is made for.
    let (params, cfg) = config::parse_rig(&d.config_toml, &format!("rig `{rig_id}`'s description"), &[])?;
    let speed = cfg.motor.set_speed_rev_per_min;
    // Room for a request to reach the rig before its excitation is due, in simulated time.
    let plan = plan(args, sens, 0.05, speed);
    plan.check(d.tick_rate_hz).map_err(anyhow::Error::msg)?;
    let closed = if args.predict_reference { Some(reference_prediction(&params, &cfg)?) } else { None };

    let (tx, rx) = mpsc::channel();
    use zenoh::Wait as _;
    let _sub = session
        .declare_subscriber(keys.fast_sample())
        .callback(move |s| {
            if let Ok((h, obs)) = codec::decode_fast_sample(&s.payload().to_bytes()) {
                let _ = tx.send((h.epoch, obs));
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {}: {e}", keys.fast_sample()))?;
    // The rotor must stay levitated: a first contact the rig reports ends the test.
    let touched = std::sync::Arc::new(std::sync::Mutex::new(None::<f64>));
    let seen = touched.clone();
    let _events = session
        .declare_subscriber(keys.event())
        .callback(move |s| {
            let Ok(m) = pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()) else { return };
            if let Ok(RigEvent::FirstContact { time_s }) = codec::decode_event(&m) {
                if let Ok(mut t) = seen.lock() {
                    t.get_or_insert(time_s);
                }
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {}: {e}", keys.event()))?;
    let contact = || touched.lock().map(|t| *t).unwrap_or(None);
    let mut sweep = Sweep::new(plan);
    out!(
        "sensitivity: rig `{rig_id}` (controller `{}`) at {speed:.0} rev/min, {} points, {:.1} s simulated",
        d.controller_id,
        sweep.progress().1,
        sweep.plan().duration_s()
    );
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_s);
    let mut epoch: Option<u64> = None;
    let fault = |action: Fa| -> Result<pb::FaultReply> {
        let req = pb::FaultRequest { action: Some(action) };
        let bytes = node::ask(&session, &keys.fault(), Some(req.to_wire()), ask_timeout)?;
        let reply = pb::FaultReply::from_wire(bytes.as_slice()).context("the rig's fault reply")?;
        if !reply.error.is_empty() {
            bail!("the rig refused: {}", reply.error);
        }
        Ok(reply)
    };
    while !sweep.done() {
        if let Some(t) = contact() {
            bail!(
                "the rotor touched down at {t:.4} s during the sweep ({} of {} points measured)",
                sweep.progress().0,
                sweep.progress().1
            );
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            bail!(
                "the sweep did not finish within --timeout {timeout_s} s ({} of {} points): is the rig running and its controller answering?",
                sweep.progress().0,
                sweep.progress().1
            );
        }
        let Ok((e, obs)) = rx.recv_timeout(left.min(Duration::from_secs(1))) else { continue };
        if *epoch.get_or_insert(e) != e {
            bail!("rig `{rig_id}` was reset during the sweep (epoch {} to {e})", epoch.unwrap_or_default());
        }
        let w: [f64; amb_axis::COUNT] = std::array::from_fn(|k| obs.probe_v[k] - offsets[k]);
        match sweep.on_sample(obs.time_s, &w) {
            Some(Action::Inject(spec)) => {
                let (body, at) = spec.rsplit_once('@').expect("the sweep's specs carry their start");
                let at_s: f64 = at.parse().expect("the sweep writes a number");
                let reply = fault(Fa::Inject(Inject { spec: body.into(), at_s: Some(at_s) }))?;
                sweep.acknowledge(reply.acknowledged_id);
            }
            Some(Action::Clear(id)) => {
                fault(Fa::Clear(id))?;
            }
            None => {}
        }
    }
    let doc = finish(out, rig_id, &d.controller_id, speed, args, &sweep, closed.as_ref(), None)?;
    Ok(doc)
}
