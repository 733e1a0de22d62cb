//! A controller's end of the UDP fast link, in Rust: what `controller --link udp` runs (the C
//! controller of `tools/c_controller` is the same loop in C). It answers every sample with one
//! command datagram to the rig; a repeated sample gets its first answer again and a new epoch
//! resets the law.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use super::udp_wire::{self, CommandDatagram, COMMAND_BYTES};
use crate::rig::controller::{Command, Controller};

/// How the controller waits for a sample: in the OS (a blocking receive, cheap on a small
/// machine) or polling the socket (a core spent, tens of microseconds less latency).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    Block,
    Poll,
}

/// The running controller; dropping it stops it.
pub struct UdpControllerGuard {
    stop: Arc<AtomicBool>,
    answered: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl UdpControllerGuard {
    /// Samples answered so far.
    pub fn answered(&self) -> u64 {
        self.answered.load(Ordering::Relaxed)
    }
}

impl Drop for UdpControllerGuard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Binds `local` and answers the samples of rig `rig_id` with `ctl`, sending commands as
/// `controller_id` to the rig at `rig`.
pub fn serve_udp_controller<C: Controller + Send + 'static>(
    local: SocketAddr,
    rig: SocketAddr,
    rig_id: &str,
    controller_id: &str,
    ctl: C,
    wait: Wait,
) -> std::io::Result<UdpControllerGuard> {
    serve_udp_controller_on(UdpSocket::bind(local)?, rig, rig_id, controller_id, ctl, wait)
}

/// [`serve_udp_controller`] on a socket already bound (whose clone a test may also send from).
pub fn serve_udp_controller_on<C: Controller + Send + 'static>(
    socket: UdpSocket,
    rig: SocketAddr,
    rig_id: &str,
    controller_id: &str,
    mut ctl: C,
    wait: Wait,
) -> std::io::Result<UdpControllerGuard> {
    match wait {
        Wait::Block => socket.set_read_timeout(Some(Duration::from_millis(50)))?,
        Wait::Poll => socket.set_nonblocking(true)?,
    }
    let rig_hash = udp_wire::id_hash(rig_id);
    let controller_hash = udp_wire::id_hash(controller_id);
    let stop = Arc::new(AtomicBool::new(false));
    let answered = Arc::new(AtomicU64::new(0));
    let (stop2, answered2) = (stop.clone(), answered.clone());
    let thread = std::thread::Builder::new().name("udp-controller".into()).spawn(move || {
        let (mut buf, mut out) = ([0u8; 512], [0u8; COMMAND_BYTES]);
        let mut last: Option<(u64, u64, Command)> = None;
        while !stop2.load(Ordering::Relaxed) {
            let n = match socket.recv(&mut buf) {
                Ok(n) => n,
                Err(_) => {
                    if wait == Wait::Poll {
                        std::hint::spin_loop();
                    }
                    continue;
                }
            };
            let Ok(s) = udp_wire::decode_sample(&buf[..n]) else { continue };
            if s.rig_hash != rig_hash {
                continue;
            }
            let command = match last {
                Some((e, t, c)) if e == s.epoch && t == s.obs.tick => c,
                Some((e, t, _)) if e == s.epoch && s.obs.tick < t => continue,
                Some((e, _, _)) if e != s.epoch => {
                    ctl.reset();
                    ctl.step(&s.obs)
                }
                _ => ctl.step(&s.obs),
            };
            last = Some((s.epoch, s.obs.tick, command));
            let d = CommandDatagram {
                rig_hash,
                controller_hash,
                epoch: s.epoch,
                answers_tick: s.obs.tick,
                command,
                flags: 0,
            };
            udp_wire::encode_command(&d, &mut out);
            if socket.send_to(&out, rig).is_ok() {
                answered2.fetch_add(1, Ordering::Relaxed);
            }
        }
    })?;
    Ok(UdpControllerGuard { stop, answered, thread: Some(thread) })
}
