//! How a service runs: the loop's mode, pace and limits, and the real-time host settings of
//! its thread.

use std::time::Duration;

use serde::Serialize;

use crate::rig::clock::SLACK_NS;
use crate::rig::{faults, LoopMode};

/// Real-time host settings for the loop thread. Each degrades to a warning where the machine
/// does not permit it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RtOptions {
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
    /// Run the loop thread `SCHED_FIFO` at this priority (1–99).
    pub fifo_priority: Option<i32>,
    /// Lock the process's memory (`mlockall`) so the loop never page-faults.
    pub lock_memory: bool,
}

/// How the service runs.
#[derive(Debug, Clone)]
pub struct ServiceOptions {
    pub rig_id: String,
    pub mode: LoopMode,
    /// Ticks to run; `None` runs until [`ServiceHandle::stop`].
    pub ticks: Option<u64>,
    /// The controller the rig arms with and drives from; commands from any other id are refused
    /// and counted.
    pub controller_id: String,
    /// Lockstep and paced: how long a tick waits for its due answer before running without it.
    pub lockstep_timeout: Duration,
    /// How long arming waits for the controller's first answer (a controller takes a moment to
    /// find the rig); `Duration::MAX`: without limit.
    pub arm_timeout: Duration,
    /// Paced: simulated seconds per wall second.
    pub speed: f64,
    /// The last part of every wait that the loop spends polling (yielding) instead of in an OS
    /// wait, whose wake-up can be late by about this much on a loaded machine. Polling keeps the
    /// tick on time but takes a core from the controller on a small machine.
    pub poll_slack: Duration,
    /// A status message every this many ticks.
    pub status_every_ticks: u64,
    pub rt: RtOptions,
    /// Faults registered before the first tick (now or at their time).
    pub faults: Vec<(faults::Fault, Option<f64>)>,
    /// When the run will end [s] (the drop PIs' final-whirl window ends there).
    pub run_end_s: Option<f64>,
    /// Keep every decimated ground truth for the caller (the demo's plots).
    pub keep_truth: bool,
    /// What a lockstep or paced loop does when the driving controller's liveliness token goes.
    pub on_controller_lost: OnControllerLost,
    /// The fast path over UDP instead of zenoh (samples go on zenoh too, for the recorder and
    /// the viewers; commands come only over UDP).
    pub udp: Option<super::UdpLinkOptions>,
}

/// What a lockstep or paced loop does when the driving controller's liveliness token goes (it
/// crashed, was killed, or the network between lost it). In real time the physics cannot wait:
/// there the watchdog always decides.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum OnControllerLost {
    /// Stop running ticks and arm again on the sample the loop waited for, once the controller
    /// (the same id, restarted or reconnected) answers it; give up after the arm timeout.
    /// Simulated time stands still meanwhile, as while paused.
    #[default]
    Wait,
    /// Go on as for any missing answer: each tick waits out the command timeout, then runs on
    /// the held command, and the watchdog policy acts on the silence.
    Watchdog,
}

impl ServiceOptions {
    pub fn new(rig_id: &str, mode: LoopMode, tick_rate_hz: f64) -> Self {
        Self {
            rig_id: rig_id.to_string(),
            mode,
            ticks: None,
            controller_id: "reference".into(),
            lockstep_timeout: Duration::from_secs(2),
            arm_timeout: Duration::from_secs(30),
            speed: 1.0,
            poll_slack: Duration::from_nanos(SLACK_NS),
            // 10 status messages a second.
            status_every_ticks: (tick_rate_hz / 10.0).round().max(1.0) as u64,
            rt: RtOptions::default(),
            faults: Vec::new(),
            run_end_s: None,
            keep_truth: false,
            on_controller_lost: OnControllerLost::Wait,
            udp: None,
        }
    }
}

/// Applies the real-time options to the calling thread; returns what could not be applied.
pub fn apply_rt(rt: &RtOptions) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(cpu) = rt.cpu {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays inside it for
        // cpu < CPU_SETSIZE, which is checked.
        let ok = cpu < libc::CPU_SETSIZE as usize
            && unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
            };
        if !ok {
            warnings
                .push(format!("--cpu {cpu}: could not pin the loop ({})", std::io::Error::last_os_error()));
        }
    }
    if let Some(prio) = rt.fifo_priority {
        let param = libc::sched_param { sched_priority: prio };
        // SAFETY: pthread_self is always valid; param is a valid sched_param.
        let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc != 0 {
            warnings.push(format!(
                "--fifo-priority {prio}: SCHED_FIFO not permitted ({})",
                std::io::Error::from_raw_os_error(rc)
            ));
        }
    }
    if rt.lock_memory {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!("--lock-memory: mlockall failed ({})", std::io::Error::last_os_error()));
        }
    }
    for w in &warnings {
        tracing::warn!("{w}");
    }
    warnings
}
