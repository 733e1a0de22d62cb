//! Fault and control requests as the loop serves them between ticks, and the rig's
//! self-description.

use std::sync::atomic::{AtomicU64, Ordering};

use super::port::ZenohPort;
use super::shared;
use super::shared::{expected, new_rig, Out, Request};
use crate::model::amb;
use crate::model::flywheel::amb_axis;
use crate::rig::faults::FaultState;
use crate::rig::runner::LoopControl;
use crate::rig::sensors::Channel;
use crate::rig::{faults, EventSink, Rig, RigConfig, RigEvent};
use crate::rig_params::RigParams;
use crate::transport::codec::Wire;
use crate::transport::node::NodeError;
use crate::transport::pb;

impl ZenohPort {
    /// Drives from `id` from now on, and says so.
    fn take_over(&mut self, rig: &Rig, id: String) {
        *self.shared.driving_id.write().unwrap_or_else(|e| e.into_inner()) = id.clone();
        // The new controller's presence, from the tokens seen so far.
        let up = self.shared.controllers.lock().is_ok_and(|p| p.up.contains(&id));
        self.shared
            .driving_presence
            .store(if up { shared::PRESENT } else { shared::NEVER_SEEN }, Ordering::Release);
        self.absent_since = None;
        let from = std::mem::replace(&mut self.opts.controller_id, id.clone());
        self.expected = expected(&id, &self.command_key);
        tracing::info!("controller takeover: `{from}` → `{id}` at tick {}", rig.ticks());
        let (tick, epoch) = (rig.ticks(), self.epoch);
        self.emit(RigEvent::ControllerTakeover { from, to: id, tick, epoch });
    }

    /// Replaces the rig with a fresh one built from `cfg`: a new epoch, nothing carried over.
    pub(super) fn reset(
        &mut self,
        rig: &mut Rig,
        ctl: &mut LoopControl,
        cfg: &RigConfig,
    ) -> Result<(), NodeError> {
        // The old rig's last events go out in its own epoch.
        self.publish_events(rig, rig.ticks());
        *rig = new_rig(&self.params, cfg, &self.opts, &mut self.events)?;
        ctl.new_epoch();
        self.epoch = ctl.epoch();
        self.shared.published.store(0, Ordering::Release);
        self.shared.epoch.store(self.epoch, Ordering::Release);
        // Answers of the old epoch still queued are stale.
        while self.answers.try_recv().is_ok() {
            self.shared.answer_depth.fetch_sub(1, Ordering::Relaxed);
            self.shared.stale.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    }

    /// The configuration a `ResetTo` asks for, or why it cannot be had.
    pub(super) fn reset_config(&self, r: &pb::ResetTo) -> Result<RigConfig, String> {
        let mut cfg = self.cfg.clone();
        match r.start.as_deref() {
            None => {}
            Some("levitated") => cfg.start = crate::rig::StartState::Levitated,
            Some("resting") => cfg.start = crate::rig::StartState::Resting,
            Some(other) => return Err(format!("reset_to.start = `{other}`: expected levitated or resting")),
        }
        if let Some(v) = r.speed_rev_per_min {
            if !(v.is_finite() && (0.0..=MAX_SET_SPEED_RPM).contains(&v)) {
                return Err(format!(
                    "reset_to.speed_rev_per_min = {v}: must be within 0..={MAX_SET_SPEED_RPM}"
                ));
            }
            cfg.motor.set_speed_rev_per_min = v;
        }
        if let Some(s) = r.seed {
            cfg.seed = s;
        }
        cfg.validate().map_err(|e| e.to_string())?;
        Ok(cfg)
    }

    pub(super) fn handle(
        &mut self,
        rig: &mut Rig,
        ctl: &mut LoopControl,
        r: Request,
    ) -> Result<(), NodeError> {
        match r {
            Request::Fault(req, q) => {
                self.fault_requests += 1;
                let reply = fault_request(rig, req, &self.rejected_req, &mut self.events);
                self.send(Out::Reply(q, reply.to_wire()));
            }
            Request::Control(req, q) => {
                self.control_requests += 1;
                let mut reply = pb::ControlReply::default();
                use pb::rig_control::Action;
                match req.action {
                    Some(Action::Reset(true)) => {
                        let cfg = self.cfg.clone();
                        if let Err(e) = self.reset(rig, ctl, &cfg) {
                            reply.error = format!("reset: {e}");
                        }
                    }
                    Some(Action::ResetTo(r)) => {
                        let faults: Result<Vec<_>, _> =
                            r.fault_specs.iter().map(|s| faults::parse_fault(s)).collect();
                        // Checked before the reset, with the faults every new rig starts with, so
                        // a refused one leaves the rig as it was.
                        let faults = faults.map_err(|e| e.to_string()).and_then(|f| {
                            let all = self.opts.faults.iter().chain(&f).map(|(f, _)| f);
                            faults::admit_all(all, self.cfg.tick_rate_hz).map_err(|e| e.to_string())?;
                            Ok(f)
                        });
                        match (self.reset_config(&r), faults) {
                            (Ok(cfg), Ok(faults)) => match self.reset(rig, ctl, &cfg) {
                                Ok(()) => {
                                    for (f, at) in faults {
                                        // Admitted above: the new rig's table holds only the
                                        // start faults.
                                        if let Err(e) = rig.inject(f, at, &mut self.events) {
                                            reply.error = format!("reset_to.fault_specs: {e}");
                                        }
                                    }
                                    ctl.paused = false;
                                    self.pause_at = (r.run_ticks > 0).then_some(r.run_ticks);
                                }
                                Err(e) => reply.error = format!("reset: {e}"),
                            },
                            (Err(e), _) => reply.error = e,
                            (_, Err(e)) => reply.error = format!("reset_to.fault_specs: {e}"),
                        }
                    }
                    Some(Action::Pause(true)) => ctl.paused = true,
                    Some(Action::Resume(true)) => ctl.paused = false,
                    Some(Action::SetSpeedRevPerMin(v)) => {
                        if v.is_finite() && (0.0..=MAX_SET_SPEED_RPM).contains(&v) {
                            rig.set_motor_speed(v);
                        } else {
                            reply.error = format!(
                                "set_speed_rev_per_min = {v}: must be within 0..={MAX_SET_SPEED_RPM} rev/min"
                            );
                        }
                    }
                    Some(Action::Query(_)) => {}
                    Some(Action::TakeOver(id)) => match crate::transport::keys::check_id(&id) {
                        Ok(()) => self.take_over(rig, id),
                        Err(e) => reply.error = format!("take_over: {e}"),
                    },
                    _ => reply.error = "a control action must be `true` (reset, pause, resume)".into(),
                }
                if !reply.error.is_empty() {
                    self.rejected_req.fetch_add(1, Ordering::Relaxed);
                }
                reply.paused = ctl.paused;
                reply.set_speed_rev_per_min = rig.set_speed_rev_per_min();
                reply.tick = rig.ticks();
                reply.state_digest = rig.state_digest();
                reply.epoch = self.epoch;
                reply.controller_id = self.opts.controller_id.clone();
                self.send(Out::Reply(q, reply.to_wire()));
            }
        }
        Ok(())
    }
}

/// Acts on a fault request; the reply carries the acknowledgement and the fault table.
pub(super) fn fault_request(
    rig: &mut Rig,
    req: pb::FaultRequest,
    rejected: &AtomicU64,
    events: &mut dyn EventSink,
) -> pb::FaultReply {
    use pb::fault_request::Action;
    let mut reply = pb::FaultReply::default();
    match req.action {
        Some(Action::Inject(i)) => match faults::parse_fault(&i.spec) {
            Ok((fault, spec_at)) => match i.at_s.or(spec_at) {
                Some(t) if !t.is_finite() || t < 0.0 => {
                    reply.error = format!("at_s = {t}: must be a finite time ≥ 0 [s]")
                }
                at => match rig.inject(fault, at, events) {
                    Ok(id) => reply.acknowledged_id = id,
                    Err(e) => reply.error = format!("fault `{}`: {e}", i.spec),
                },
            },
            Err(e) => reply.error = e.to_string(),
        },
        Some(Action::Clear(id)) => {
            if !rig.clear_fault(id, events) {
                reply.error = format!("no active or scheduled fault with id {id}");
            }
        }
        Some(Action::ClearAll(_)) => rig.clear_all_faults(events),
        Some(Action::List(_)) | None => {}
    }
    if !reply.error.is_empty() {
        rejected.fetch_add(1, Ordering::Relaxed);
    }
    reply.faults = rig
        .faults
        .list()
        .iter()
        .map(|e| pb::FaultEntry {
            id: e.id,
            fault_json: serde_json::to_string(&e.fault).unwrap_or_default(),
            at_s: e.at_s,
            state: match e.state {
                FaultState::Scheduled => "scheduled",
                FaultState::Active => "active",
                FaultState::Cleared => "cleared",
            }
            .into(),
        })
        .collect();
    reply
}

/// Highest spin-motor set speed a control request may ask for [rev/min]: 50% above the rig's
/// 40,000 rev/min design speed, beyond which a real rig's overspeed trip would act.
pub const MAX_SET_SPEED_RPM: f64 = 60_000.0;

/// The rig's self-description.
/// The frame of every position, force and sign of the description.
pub const COORDINATES: &str = "X, Y horizontal, Z vertical and positive downward (gravity along +Z), \
right-handed, spin positive about +Z; origin at the rotor's mass centre with the rotor centred. \
Radial axes are read at the magnetic-bearing planes, the axial axis is the rotor's Z. A positive \
control current on an axis raises the current of the coil on that axis's positive side (bias + \
control) and lowers the other's (bias − control): it pushes the rotor toward +X, +Y or +Z. A \
probe reads offset + sensitivity × displacement, positive for a displacement toward the axis's \
positive side.";

/// The rig's self-description: the contract's descriptor set, the signals, the plant a controller
/// designs against (per axis, linearised at the bias), the timing contract and the frame.
pub fn describe(
    rig_id: &str,
    controller_id: &str,
    params: &RigParams,
    cfg: &RigConfig,
) -> pb::RigDescription {
    let config_toml = match (toml::to_string(params), toml::to_string(cfg)) {
        (Ok(p), Ok(r)) => format!("{p}\n[rig]\n{}", r.replace("\n[", "\n[rig.")),
        (Err(e), _) | (_, Err(e)) => format!("# the configuration could not be serialised: {e}"),
    };
    let mb_planes = params.rotor.mb_planes_m();
    let s = &cfg.sensors;
    let signals = Channel::ALL
        .iter()
        .map(|&c| {
            let (unit, sensitivity, offset, plane_z_m, description) = match c {
                Channel::Probe(p) => {
                    let k = p.index();
                    let pp = s.probe(k);
                    let plane = if k == amb_axis::AXIAL { 0.0 } else { mb_planes[k / 2] };
                    let what = "proximity probe output; V per m of rotor displacement";
                    ("V", pp.sensitivity_v_per_m, pp.offset_v, plane, what)
                }
                Channel::Coil(_) => {
                    ("A", 1.0, 0.0, f64::NAN, "coil current as measured (the monitor's V per A divided out)")
                }
                Channel::Thermocouple(_) => ("degC", 0.0, 0.0, f64::NAN, "thermocouple reading"),
                Channel::Speed => ("rev/min", 0.0, 0.0, f64::NAN, "rotor speed"),
            };
            pb::Signal {
                name: c.name().into(),
                unit: unit.into(),
                sensitivity,
                description: description.into(),
                offset,
                plane_z_m,
            }
        })
        .collect();
    let names = amb_axis::NAMES;
    let axes = names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let a = if k == amb_axis::AXIAL { &cfg.amb.axial } else { &cfg.amb.radial };
            let lin = amb::linearised(a);
            pb::ControlAxis {
                name: (*name).into(),
                direction: ["+X", "+Y", "+X", "+Y", "+Z"][k].into(),
                plane_z_m: if k == amb_axis::AXIAL { 0.0 } else { mb_planes[k / 2] },
                current_gain_n_per_a: lin.current_stiffness_n_per_a,
                negative_stiffness_n_per_m: lin.position_stiffness_n_per_m,
                bias_current_a: a.bias_current_a,
                max_coil_current_a: a.max_coil_current_a,
                max_control_current_a: cfg.command_limit_a(),
                current_loop_bandwidth_hz: a.current_loop_bandwidth_hz,
                nominal_gap_m: a.nominal_gap_m,
                probe: format!("probe.{name}"),
            }
        })
        .collect();
    let mass = params.rotor.mass_kg + params.flywheel.mass_kg + params.motor.mass_kg;
    pb::RigDescription {
        rig_id: rig_id.into(),
        tick_rate_hz: cfg.tick_rate_hz,
        config_toml,
        signals,
        file_descriptor_set: crate::transport::FILE_DESCRIPTOR_SET.to_vec(),
        // One catcher geometry serves both bearings (Table 3).
        catcher_clearance_um: vec![params.catcher.radial_clearance_m * 1e6; 2],
        axes,
        command_delay_ticks: cfg.command_delay_ticks,
        controller_id: controller_id.into(),
        coordinates: COORDINATES.into(),
        catcher_plane_z_m: params.rotor.catcher_planes_m().to_vec(),
        levitated_mass_kg: mass,
        weight_n: mass * params.scenario.gravity_m_s2,
    }
}
