//! The UDP fast link in one process: a controller answering over UDP datagrams drives a
//! lockstep run to the same bits as one over zenoh, and hostile datagrams (random bytes, bit
//! flips, another rig's, forged ticks, stale epochs, another controller id, another source
//! address) change no bit of it and are counted by reason. Loopback only, every wait bounded.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::controller::{Command as Cmd, ReferenceController};
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::keys::RigKeys;
use flywheel_hil::transport::service::{self, ServiceOptions, ServiceOutput, UdpLinkOptions};
use flywheel_hil::transport::udp_node::{self, UdpControllerGuard};
use flywheel_hil::transport::udp_wire::{self, CommandDatagram, COMMAND_BYTES};
use flywheel_hil::transport::{node, pb};
use zenoh::Wait;

const TICKS: u64 = 3000;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn sessions() -> (zenoh::Session, zenoh::Session) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    (rig, peer)
}

fn options(
    id: &str,
    udp: Option<UdpLinkOptions>,
) -> (flywheel_hil::rig_params::RigParams, flywheel_hil::rig::RigConfig, ServiceOptions) {
    options_in(id, udp, LoopMode::Lockstep)
}

fn options_in(
    id: &str,
    udp: Option<UdpLinkOptions>,
    mode: LoopMode,
) -> (flywheel_hil::rig_params::RigParams, flywheel_hil::rig::RigConfig, ServiceOptions) {
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new(id, mode, cfg.tick_rate_hz);
    o.ticks = Some(TICKS);
    o.lockstep_timeout = Duration::from_secs(2);
    o.arm_timeout = Duration::from_secs(10);
    o.udp = udp;
    (p, cfg, o)
}

/// The reference controller answering over UDP on `socket`.
fn udp_controller(socket: UdpSocket, rig: SocketAddr, rig_id: &str) -> UdpControllerGuard {
    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    let ctl = ReferenceController::new(cfg.controller, cfg.tick_rate_hz);
    udp_node::serve_udp_controller_on(socket, rig, rig_id, "reference", ctl, udp_node::Wait::Block).unwrap()
}

fn udp_pair() -> (UdpSocket, UdpLinkOptions) {
    let ctl = UdpSocket::bind("127.0.0.1:0").unwrap();
    let bind = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    (
        ctl.try_clone().unwrap(),
        UdpLinkOptions { bind, controller: ctl.local_addr().unwrap(), allow_remote: false },
    )
}

fn zenoh_run() -> ServiceOutput {
    let (rig, peer) = sessions();
    let (p, cfg, o) = options("z-rig", None);
    let _c = node::serve_controller(
        &peer,
        "z-rig",
        "reference",
        ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz),
    )
    .unwrap();
    service::start(p, cfg, &rig, o).unwrap().join().unwrap()
}

#[test]
fn a_controller_over_udp_drives_a_lockstep_run_to_the_bits_of_one_over_zenoh() {
    let over_zenoh = zenoh_run();
    let (rig, _peer) = sessions();
    let (socket, udp) = udp_pair();
    let (p, cfg, o) = options("u-rig", Some(udp));
    let h = service::start(p, cfg, &rig, o).unwrap();
    let ctl = udp_controller(socket, udp.bind, "u-rig");
    let out = h.join().unwrap();
    let answered = ctl.answered();
    assert_eq!(out.report.run.status.ticks, TICKS);
    assert_eq!(out.report.run.status.late_commands, 0);
    assert!(answered >= TICKS - 3, "{answered}");
    assert_eq!(out.rig.state_digest(), over_zenoh.rig.state_digest(), "the link changes no bit");
    assert!(out.report.first_contact_s.is_none());
}

#[test]
fn the_udp_link_refuses_an_address_off_this_host_without_the_flag() {
    let remote: SocketAddr = "10.1.2.3:7600".parse().unwrap();
    let u =
        UdpLinkOptions { bind: remote, controller: "127.0.0.1:7601".parse().unwrap(), allow_remote: false };
    let e = u.check().unwrap_err();
    assert!(e.contains("10.1.2.3:7600") && e.contains("--udp-allow-remote"), "{e}");
    assert!(UdpLinkOptions { allow_remote: true, ..u }.check().is_ok());
}

#[test]
fn hostile_datagrams_change_no_bit_of_a_lockstep_run_and_are_counted_by_reason() {
    let undisturbed = zenoh_run().rig.state_digest();
    let out = flood_a_paused_run(LoopMode::Lockstep);
    assert_eq!(out.rig.state_digest(), undisturbed, "the flood changed the trajectory");
    assert!(out.report.first_contact_s.is_none(), "the rotor never noticed");
}

/// The real-time loop reads the socket itself (no receiving thread): the same flood, sent while
/// it is paused, is judged between ticks and counted the same. What the rotor does in real time
/// depends on this machine's stalls, so only the counts are held.
#[test]
fn the_real_time_loop_polling_its_socket_counts_hostile_datagrams_by_reason() {
    flood_a_paused_run(LoopMode::Realtime);
}

/// A run of `mode` over UDP, paused at tick 500 or later, flooded with hostile datagrams of every
/// kind while paused (each chunk counted before the next goes), resumed to its end; every
/// datagram counted once by its reason and none reaching the rig.
fn flood_a_paused_run(mode: LoopMode) -> ServiceOutput {
    use rand::{Rng, SeedableRng};
    let (rig, peer) = sessions();
    let (socket, udp) = udp_pair();
    let flood_from_controller = socket.try_clone().unwrap();
    let (p, cfg, o) = options_in("h-rig", Some(udp), mode);
    let keys = RigKeys::new("h-rig").unwrap();
    let status =
        peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let h = service::start(p, cfg, &rig, o).unwrap();
    let _ctl = udp_controller(socket, udp.bind, "h-rig");
    let ask = |a: pb::rig_control::Action| -> pb::ControlReply {
        let b = node::ask(
            &peer,
            &keys.control(),
            Some(pb::RigControl { action: Some(a), ..Default::default() }.to_wire()),
            Duration::from_secs(10),
        )
        .unwrap();
        pb::ControlReply::from_wire(b.as_slice()).unwrap()
    };
    let status_until = |what: &str, pred: &dyn Fn(&pb::RigStatus) -> bool| -> pb::RigStatus {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            if let Ok(Some(s)) = status.recv_timeout(Duration::from_millis(200)) {
                let m = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()).unwrap();
                if pred(&m) {
                    return m;
                }
            }
        }
        panic!("status never showed {what} within 30 s");
    };
    status_until("a running loop", &|m| m.header.as_ref().is_some_and(|h| h.tick >= 500));
    let paused = ask(pb::rig_control::Action::Pause(true));
    assert!(paused.error.is_empty() && paused.tick >= 500 && paused.tick < TICKS, "{paused:?}");

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x0dd);
    let good = |rig: &str, controller: &str, epoch: u64, tick: u64| {
        let mut b = [0u8; COMMAND_BYTES];
        let d = CommandDatagram {
            rig_hash: udp_wire::id_hash(rig),
            controller_hash: udp_wire::id_hash(controller),
            epoch,
            answers_tick: tick,
            command: Cmd { control_current_a: [0.1, 0.0, 0.0, 0.0, -1.0] },
            flags: 0,
        };
        udp_wire::encode_command(&d, &mut b);
        b.to_vec()
    };
    // (datagram, from the stranger's address, its reason): R rejected, F foreign, S stale,
    // U unpublished.
    let mut flood: Vec<(Vec<u8>, bool, char)> = Vec::new();
    for _ in 0..1000 {
        let len = rng.gen_range(0..200);
        flood.push(((0..len).map(|_| rng.gen()).collect(), false, 'R'));
    }
    let valid = good("h-rig", "reference", 0, paused.tick);
    for _ in 0..1000 {
        // Every single-bit error breaks the CRC.
        let mut b = valid.clone();
        let bit = rng.gen_range(0..8 * b.len());
        b[bit / 8] ^= 1 << (bit % 8);
        flood.push((b, false, 'R'));
    }
    let mut absurd = [0u8; COMMAND_BYTES];
    let d = CommandDatagram {
        rig_hash: udp_wire::id_hash("h-rig"),
        controller_hash: udp_wire::id_hash("reference"),
        epoch: 0,
        answers_tick: paused.tick,
        command: Cmd { control_current_a: [f64::NAN, 1e300, 0.0, 0.0, 0.0] },
        flags: 0,
    };
    udp_wire::encode_command(&d, &mut absurd);
    for _ in 0..100 {
        flood.push((good("another-rig", "reference", 0, paused.tick), false, 'R'));
        flood.push((absurd.to_vec(), false, 'R'));
        flood.push((good("h-rig", "intruder", 0, paused.tick), false, 'F'));
        flood.push((good("h-rig", "reference", 7, paused.tick), false, 'S'));
        flood.push((good("h-rig", "reference", 0, u64::MAX / 2), false, 'U'));
    }
    // The right ids from another address.
    for _ in 0..1000 {
        flood.push((valid.clone(), true, 'F'));
    }
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let count = |c: char, upto: usize| flood[..upto].iter().filter(|f| f.2 == c).count() as u64;
    // In chunks, each counted before the next goes: a burst larger than the socket's receive
    // buffer would be dropped by the kernel before the rig sees it (UDP's own way).
    for start in (0..flood.len()).step_by(64) {
        let end = (start + 64).min(flood.len());
        for (b, from_stranger, _) in &flood[start..end] {
            let socket = if *from_stranger { &stranger } else { &flood_from_controller };
            socket.send_to(b, udp.bind).unwrap();
        }
        let (r, f, st) = (count('R', end), count('F', end), count('S', end));
        status_until("the chunk counted", &|m| {
            m.rejected_messages >= r && m.foreign_commands >= f && m.stale_commands >= st
        });
    }
    let (rejected, foreign, stale, unpublished) =
        (count('R', flood.len()), count('F', flood.len()), count('S', flood.len()), count('U', flood.len()));
    let resumed = ask(pb::rig_control::Action::Resume(true));
    assert_eq!(resumed.tick, paused.tick, "nothing ran while paused");
    let out = h.join().unwrap();
    let r = &out.report;
    assert_eq!(r.run.status.ticks, TICKS);
    assert_eq!(r.rejected_messages, rejected, "malformed, each counted once");
    assert_eq!(r.foreign_commands, foreign, "other controllers' and other addresses'");
    assert_eq!(r.run.status.stale_commands, stale);
    assert_eq!(r.run.status.unpublished_commands, unpublished);
    assert_eq!(r.rejected_commands, 0, "none reached the rig");
    out
}
