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
                let now_ns = crate::rig::clock::Clock::now_ns(&self.clock);
                // What drives the rig is refused to all but the lease's campaign; the lease
                // itself is judged by the book.
                let guarded = !matches!(
                    req.action,
                    Some(Action::Query(_) | Action::Lease(_) | Action::ReleaseLease(_))
                );
                let refusal = if guarded { self.lease.admits(&req.campaign_id, now_ns).err() } else { None };
                match req.action {
                    _ if refusal.is_some() => reply.error = refusal.unwrap_or_default(),
                    Some(Action::Lease(l)) => {
                        if let Err(e) = self.lease.claim(&req.campaign_id, &l.holder, l.duration_s, now_ns) {
                            reply.error = e;
                        }
                    }
                    Some(Action::ReleaseLease(true)) => {
                        if let Err(e) = self.lease.release(&req.campaign_id, now_ns) {
                            reply.error = e;
                        }
                    }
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
                if let Some((holder, left_s)) = self.lease.current(now_ns) {
                    (reply.lease_holder, reply.lease_expires_in_s) = (holder.to_string(), left_s);
                }
                self.send(Out::Reply(q, reply.to_wire()));
            }
        }
        Ok(())
    }
}

/// Longest lease a campaign may ask for [s]: a campaign that dies holds the rig this long at most.
pub const MAX_LEASE_S: f64 = 3600.0;
/// Longest campaign id and holder a lease may carry [chars].
const MAX_CAMPAIGN_ID_CHARS: usize = 128;
const MAX_HOLDER_CHARS: usize = 256;

/// A campaign's claim on the rig (see `Lease` in the contract).
#[derive(Debug, Clone, PartialEq)]
struct Lease {
    campaign_id: String,
    holder: String,
    /// On the rig's clock [ns].
    expires_ns: u64,
}

/// Who holds the rig, judged on the rig's own clock (`now_ns`, monotonic): a lease past its
/// expiry is no lease. Touched only when a control request is served, never per tick.
#[derive(Debug, Default)]
pub(super) struct LeaseBook {
    lease: Option<Lease>,
}

/// Why `text` cannot serve as a lease's `what`, if it cannot: empty, too long, or holding
/// control characters.
fn check_text(what: &str, text: &str, max: usize) -> Result<(), String> {
    if text.is_empty() {
        return Err(format!("{what} must not be empty"));
    }
    let n = text.chars().count();
    if n > max {
        return Err(format!("{what} has {n} characters, at most {max} are taken"));
    }
    if text.chars().any(char::is_control) {
        return Err(format!("{what} must hold printable characters only"));
    }
    Ok(())
}

impl LeaseBook {
    /// The lease in force at `now_ns`, if one is.
    fn in_force(&self, now_ns: u64) -> Option<&Lease> {
        self.lease.as_ref().filter(|l| now_ns < l.expires_ns)
    }

    /// Who holds the rig at `now_ns`, and for how long still [s].
    pub(super) fn current(&self, now_ns: u64) -> Option<(&str, f64)> {
        self.in_force(now_ns).map(|l| (l.holder.as_str(), (l.expires_ns - now_ns) as f64 / 1e9))
    }

    /// The refusal a request from campaign `campaign_id` meets while another holds the lease.
    fn held_by(l: &Lease, now_ns: u64) -> String {
        let left = (l.expires_ns - now_ns) as f64 / 1e9;
        let at = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64() + left);
        format!(
            "the rig is leased to `{}`, another campaign: its lease expires in {left:.1} s (at Unix \
             time {at:.0} s) unless renewed",
            l.holder
        )
    }

    /// Whether a request that drives the rig, from campaign `campaign_id` (empty: none), is
    /// taken: always when no lease is in force, else only from the lease's campaign.
    pub(super) fn admits(&self, campaign_id: &str, now_ns: u64) -> Result<(), String> {
        match self.in_force(now_ns) {
            Some(l) if l.campaign_id != campaign_id => Err(Self::held_by(l, now_ns)),
            _ => Ok(()),
        }
    }

    /// Claims or renews the lease for `campaign_id` for `duration_s` from `now_ns`.
    pub(super) fn claim(
        &mut self,
        campaign_id: &str,
        holder: &str,
        duration_s: f64,
        now_ns: u64,
    ) -> Result<(), String> {
        check_text("lease: campaign_id", campaign_id, MAX_CAMPAIGN_ID_CHARS)?;
        check_text("lease.holder", holder, MAX_HOLDER_CHARS)?;
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_LEASE_S) {
            return Err(format!(
                "lease.duration_s = {duration_s}: must be more than 0 and at most {MAX_LEASE_S} s"
            ));
        }
        self.admits(campaign_id, now_ns)?;
        let expires_ns = now_ns.saturating_add((duration_s * 1e9) as u64);
        self.lease = Some(Lease { campaign_id: campaign_id.into(), holder: holder.into(), expires_ns });
        Ok(())
    }

    /// Gives up the lease `campaign_id` holds; nothing to give up is no error.
    pub(super) fn release(&mut self, campaign_id: &str, now_ns: u64) -> Result<(), String> {
        check_text("release_lease: campaign_id", campaign_id, MAX_CAMPAIGN_ID_CHARS)?;
        self.admits(campaign_id, now_ns)?;
        self.lease = None;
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

#[cfg(test)]
mod tests {
    use super::LeaseBook;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_lease_refuses_other_campaigns_until_it_expires_on_the_rigs_clock_or_is_released() {
        let mut b = LeaseBook::default();
        assert!(b.admits("", 0).is_ok(), "no lease: anyone drives");
        b.claim("c-1", "soak on a (pid 1)", 30.0, 10 * S).unwrap();
        assert_eq!(b.current(10 * S), Some(("soak on a (pid 1)", 30.0)));
        assert!(b.admits("c-1", 20 * S).is_ok());
        for other in ["", "c-2"] {
            let e = b.admits(other, 20 * S).unwrap_err();
            assert!(e.contains("leased to `soak on a (pid 1)`") && e.contains("expires in 20.0 s"), "{e}");
        }
        let e = b.claim("c-2", "soak on b (pid 2)", 30.0, 20 * S).unwrap_err();
        assert!(e.contains("soak on a (pid 1)"), "{e}");
        assert!(b.release("c-2", 20 * S).is_err(), "only the holder releases");
        // Renewed from 30 s on, it holds to 60 s; at 60 s it is gone.
        b.claim("c-1", "soak on a (pid 1)", 30.0, 30 * S).unwrap();
        assert!(b.admits("c-2", 59 * S).is_err());
        assert!(b.admits("c-2", 60 * S).is_ok() && b.current(60 * S).is_none(), "expired");
        b.claim("c-2", "soak on b (pid 2)", 5.0, 60 * S).unwrap();
        b.release("c-2", 61 * S).unwrap();
        assert!(b.current(61 * S).is_none() && b.admits("c-1", 61 * S).is_ok());
        b.release("c-1", 61 * S).unwrap();
    }

    #[test]
    fn a_malformed_lease_is_refused_naming_what_is_wrong() {
        let mut b = LeaseBook::default();
        let cases: [(&str, &str, f64, &str); 8] = [
            ("", "h", 1.0, "campaign_id must not be empty"),
            (&"x".repeat(129), "h", 1.0, "at most 128"),
            ("c", "", 1.0, "holder must not be empty"),
            ("c", "a\nb", 1.0, "printable"),
            ("c", "h", f64::NAN, "duration_s = NaN"),
            ("c", "h", 0.0, "more than 0"),
            ("c", "h", -1.0, "more than 0"),
            ("c", "h", 1e9, "at most 3600"),
        ];
        for (id, holder, d, said) in cases {
            let e = b.claim(id, holder, d, 0).unwrap_err();
            assert!(e.contains(said), "({id:.10}, {holder}, {d}): {e}");
        }
        assert!(b.current(0).is_none(), "nothing claimed");
        assert!(b.claim("c", "h", f64::INFINITY, 0).is_err());
        b.claim("c", "h", 3600.0, u64::MAX - 1).unwrap();
    }
}
