//! The UDP fast link's socket: samples out to the controller's address, commands in on the rig's
//! own, each judged as the zenoh link judges its commands (the same counters, the same answer
//! queue) and, on top, by where it came from. The layout is `proto/flywheel/v1/udp.h`
//! ([`crate::transport::udp_wire`]).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::Arc;
use std::time::Duration;

use super::shared::Shared;
use crate::rig::clock::{Clock, RealClock};
use crate::rig::controller::Observation;
use crate::rig::runner::Answer;
use crate::transport::udp_wire::{self, SAMPLE_BYTES};

/// Where the UDP link's two ends are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpLinkOptions {
    /// The rig's socket, where commands come in.
    pub bind: SocketAddr,
    /// The controller's, where samples go; the only source whose commands are taken.
    pub controller: SocketAddr,
    /// Let either address be other than loopback: the link has no authentication.
    pub allow_remote: bool,
}

impl UdpLinkOptions {
    /// Refuses an address off this host unless `allow_remote`, naming it.
    pub fn check(&self) -> Result<(), String> {
        for (what, a) in
            [("the rig's UDP address", self.bind), ("the controller's UDP address", self.controller)]
        {
            if !a.ip().is_loopback() && !self.allow_remote {
                return Err(format!(
                    "{what} {a} is not loopback: the UDP link has no authentication, so anyone who can \
                     reach it can drive the magnets; allow it explicitly (--udp-allow-remote) on a network \
                     you trust"
                ));
            }
        }
        Ok(())
    }
}

/// The loop's end of the link: sends samples and, when the loop polls, reads the commands too.
pub(super) struct UdpOut {
    socket: UdpSocket,
    controller: SocketAddr,
    rig_hash: u64,
    buf: [u8; SAMPLE_BYTES],
    pub(super) send_errors: u64,
    /// Set when the loop reads the socket itself (no receiving thread).
    poll: Option<Poller>,
}

/// What the loop needs to judge datagrams itself, as the receiving thread would.
struct Poller {
    shared: Arc<Shared>,
    answers: SyncSender<Answer>,
    clock: RealClock,
    limit_a: f64,
    buf: [u8; 512],
}

impl UdpOut {
    pub(super) fn send(&mut self, obs: &Observation, epoch: u64, repeat: bool) {
        udp_wire::encode_sample(self.rig_hash, epoch, obs, repeat, &mut self.buf);
        if self.socket.send_to(&self.buf, self.controller).is_err() {
            self.send_errors += 1;
        }
    }

    /// Whether the loop reads the commands itself ([`UdpOut::drain`]).
    pub(super) fn polls(&self) -> bool {
        self.poll.is_some()
    }

    /// Judges the datagrams waiting on the socket, without blocking, stamped as each is read, at
    /// most [`DRAIN_MAX`] a call (a flood must not keep the loop from its deadline: the rest wait
    /// for the next call, or the kernel drops them, UDP's own way); what passes goes to the answer
    /// queue as the receiving thread's would. True if any came.
    pub(super) fn drain(&mut self) -> bool {
        let Some(p) = &mut self.poll else { return false };
        let mut any = false;
        for _ in 0..DRAIN_MAX {
            let Ok((n, from)) = self.socket.recv_from(&mut p.buf) else { break };
            let arrived_ns = p.clock.now_ns();
            judge(
                &p.shared,
                &p.answers,
                &p.buf[..n],
                from,
                self.controller,
                self.rig_hash,
                p.limit_a,
                arrived_ns,
            );
            any = true;
        }
        any
    }
}

/// Datagrams a polling loop judges at most per read of its socket.
const DRAIN_MAX: usize = 64;

/// The receiving thread; ends when `stop` is set (checked every 50 ms).
pub(super) struct UdpIn {
    pub(super) thread: std::thread::JoinHandle<()>,
    pub(super) stop: Arc<AtomicBool>,
}

/// Binds the rig's socket and returns the loop's end with, unless the loop polls (`poll`), the
/// receiving thread. Polling is for the real-time loop, whose wait for the due command is short
/// (`rig.command_wait_s`): it spends that wait reading the socket instead of waking on a thread's
/// hand-over. Lockstep and paced waits may last seconds, which a thread waits out in the OS.
pub(super) fn start(
    opts: &UdpLinkOptions,
    rig_id: &str,
    shared: Arc<Shared>,
    answers: SyncSender<Answer>,
    clock: RealClock,
    limit_a: f64,
    poll: bool,
) -> std::io::Result<(UdpOut, Option<UdpIn>)> {
    let socket = UdpSocket::bind(opts.bind)?;
    let rig_hash = udp_wire::id_hash(rig_id);
    let controller = opts.controller;
    let out =
        |socket, poll| UdpOut { socket, controller, rig_hash, buf: [0; SAMPLE_BYTES], send_errors: 0, poll };
    if poll {
        socket.set_nonblocking(true)?;
        let poller = Poller { shared, answers, clock, limit_a, buf: [0; 512] };
        return Ok((out(socket, Some(poller)), None));
    }
    socket.set_read_timeout(Some(Duration::from_millis(50)))?;
    let rx = socket.try_clone()?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let thread = std::thread::Builder::new().name("rig-udp-in".into()).spawn(move || {
        let mut buf = [0u8; 512];
        while !stop2.load(Ordering::Relaxed) {
            let Ok((n, from)) = rx.recv_from(&mut buf) else { continue };
            let arrived_ns = clock.now_ns();
            judge(&shared, &answers, &buf[..n], from, controller, rig_hash, limit_a, arrived_ns);
        }
    })?;
    Ok((out(socket, None), Some(UdpIn { thread, stop })))
}

/// One datagram: refused and counted, or queued as an answer. Malformed (length, magic,
/// version, kind, CRC, another rig's hash, a command out of limits) counts as rejected; another
/// source address or controller id as foreign; then stale and unpublished as on the zenoh link.
#[allow(clippy::too_many_arguments)]
fn judge(
    shared: &Shared,
    answers: &SyncSender<Answer>,
    bytes: &[u8],
    from: SocketAddr,
    controller: SocketAddr,
    rig_hash: u64,
    limit_a: f64,
    arrived_ns: u64,
) {
    let d = match udp_wire::decode_command(bytes) {
        Ok(d) if d.rig_hash == rig_hash && d.command.check(limit_a).is_ok() => d,
        _ => {
            shared.rejected.fetch_add(1, Ordering::Relaxed);
            return;
        }
    };
    let driving = udp_wire::id_hash(&shared.driving_id.read().unwrap_or_else(|e| e.into_inner()));
    if from != controller || d.controller_hash != driving {
        shared.foreign.fetch_add(1, Ordering::Relaxed);
        return;
    }
    super::inbox::queue_answer(shared, answers, d.epoch, d.answers_tick, d.command, arrived_ns);
}
