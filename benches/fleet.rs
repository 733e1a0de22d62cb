//! Soak campaigns across a local fleet: `flywheel-hil fleet --rigs N` (a zenoh router in its
//! process, N `serve --client` rig processes), driven by this process (the runner: the reference
//! controller and detector per rig, the dispatcher and the scorer).
//!
//! `cargo bench --bench fleet` (`-- --rigs 1,2` the fleet sizes, `--episodes E` per size, default
//! 400, of the bundled `config/campaign.toml`). Per size: episodes and simulated seconds per wall
//! second, the scaling efficiency against one rig, the CPU time of the router, the rigs and the
//! runner per episode and the router's share of it, the messages crossing the router (two per
//! tick per rig in lockstep: the fast sample out, the command back — derived from the ticks run,
//! not counted), and a projection to 16 cores and to 8 hosts from those costs, stated as one.
//! The machine's floor is measured before and after. Reports, never asserts.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::soak::campaign::Campaign;
use flywheel_hil::soak::{self, DetectorChoice, RigPlace, SoakOptions};
use flywheel_hil::transport::node;

/// CPU time (user + system) of process `pid` so far [s].
fn cpu_s(pid: u32) -> f64 {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return 0.0 };
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let t = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of stat, 12 and 13 after the name.
    (t(11) + t(12)) / hz
}

/// The processes whose parent is `pid`.
fn children(pid: u32) -> Vec<u32> {
    let Ok(dir) = std::fs::read_dir("/proc") else { return Vec::new() };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&p| {
            std::fs::read_to_string(format!("/proc/{p}/stat")).ok().is_some_and(|s| {
                let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
                rest.split_whitespace().nth(1).and_then(|v| v.parse::<u32>().ok()) == Some(pid)
            })
        })
        .collect()
}

struct Measured {
    rigs: usize,
    episodes: u64,
    wall_s: f64,
    sim_s: f64,
    ticks: f64,
    router_cpu_s: f64,
    rigs_cpu_s: f64,
    runner_cpu_s: f64,
}

fn measure(rigs: usize, episodes: u32) -> Measured {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let logs = std::path::PathBuf::from("target/fleet-bench");
    let mut fleet = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args([
            "fleet",
            "--rigs",
            &rigs.to_string(),
            "--listen",
            &ep,
            "--prefix",
            "bench",
            "--duration",
            "7200",
        ])
        .arg("--logs")
        .arg(&logs)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    common::wait_listening(port, "the fleet's router");
    let mut c = node::loopback_config(&[], &[ep]).unwrap();
    c.insert_json5("mode", "\"client\"").unwrap();
    let s = node::open(c).unwrap();
    let mut camp = Campaign::load(None).unwrap();
    camp.episodes = episodes;
    let schedule = camp.schedule();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let ids: Vec<String> = (1..=rigs).map(|i| format!("bench-{i}")).collect();
    // A first campaign of one episode per rig waits for every rig and warms the links up.
    let opts = |rig: RigPlace| SoakOptions {
        mode: LoopMode::Lockstep,
        rig,
        detector: DetectorChoice::Reference,
        detector_wait: Duration::from_secs(20),
        expect: Vec::new(),
        until: None,
        lease: Default::default(),
        progress: Box::new(|_| {}),
    };
    soak::run(
        &p,
        &cfg,
        &schedule[..rigs],
        camp.seed,
        [s.clone(), s.clone()],
        opts(RigPlace::Remote(ids.clone())),
    )
    .unwrap();
    let kids = children(fleet.id());
    assert_eq!(kids.len(), rigs, "the fleet's rig processes");
    let cpu = || (cpu_s(fleet.id()), kids.iter().map(|&k| cpu_s(k)).sum::<f64>(), cpu_s(std::process::id()));
    let before = cpu();
    let t = Instant::now();
    let r = soak::run(&p, &cfg, &schedule, camp.seed, [s.clone(), s], opts(RigPlace::Remote(ids))).unwrap();
    let wall_s = t.elapsed().as_secs_f64();
    let after = cpu();
    let _ = fleet.kill();
    let _ = fleet.wait();
    Measured {
        rigs,
        episodes: r.episodes,
        wall_s,
        sim_s: r.simulated_time_s,
        ticks: r.simulated_time_s * cfg.tick_rate_hz,
        router_cpu_s: after.0 - before.0,
        rigs_cpu_s: after.1 - before.1,
        runner_cpu_s: after.2 - before.2,
    }
}

fn main() {
    let sizes: String = common::arg("--rigs", "1,2".to_string());
    let episodes: u32 = common::arg("--episodes", 400);
    let sizes: Vec<usize> =
        sizes.split(',').filter_map(|s| s.trim().parse().ok()).filter(|&n| n > 0).collect();
    let floor_start = common::machine_floor_ns_per_op();
    let mut all = Vec::new();
    for &n in &sizes {
        let m = measure(n, episodes);
        let cpu = m.router_cpu_s + m.rigs_cpu_s + m.runner_cpu_s;
        println!(
            "{} rig(s): {} episodes in {:.1} s: {:.2} episodes/s, {:.3} simulated s per wall s; \
             CPU per episode {:.1} ms (router {:.1}, rigs {:.1}, runner {:.1}); router share {:.1}%; \
             through the router ≈ {:.0} messages/s (2 per tick per rig)",
            m.rigs,
            m.episodes,
            m.wall_s,
            m.episodes as f64 / m.wall_s,
            m.sim_s / m.wall_s,
            cpu / m.episodes as f64 * 1e3,
            m.router_cpu_s / m.episodes as f64 * 1e3,
            m.rigs_cpu_s / m.episodes as f64 * 1e3,
            m.runner_cpu_s / m.episodes as f64 * 1e3,
            m.router_cpu_s / cpu * 100.0,
            2.0 * m.ticks / m.wall_s
        );
        all.push(m);
    }
    let floor_end = common::machine_floor_ns_per_op();
    println!("machine floor: {floor_start:.2} ns per step before, {floor_end:.2} after");
    let Some(one) = all.iter().find(|m| m.rigs == 1) else { return };
    let rate1 = one.episodes as f64 / one.wall_s;
    for m in &all {
        let rate = m.episodes as f64 / m.wall_s;
        println!(
            "{} rig(s): scaling efficiency {:.2} (episodes/s ÷ ({} × one rig's))",
            m.rigs,
            rate / (m.rigs as f64 * rate1),
            m.rigs
        );
    }
    // The projection: the largest fleet's CPU per episode, split where it runs.
    let m = all.last().expect("one size at least");
    let per = |cpu: f64| cpu / m.episodes as f64;
    let (router, rigs, runner) = (per(m.router_cpu_s), per(m.rigs_cpu_s), per(m.runner_cpu_s));
    let msgs_per_episode = 2.0 * m.ticks / m.episodes as f64;
    println!(
        "projection (from the {}-rig run's CPU per episode, assuming the costs add and nothing else \
         saturates): 16 cores, everything on one host: {:.1} episodes/s; 8 hosts of 16 cores, rigs \
         spread over 7, router and runner on the eighth: the rigs allow {:.1}/s, the router+runner host \
         {:.1}/s, so about {:.1}/s, with ≈ {:.0} messages/s through the router",
        m.rigs,
        16.0 / (router + rigs + runner),
        7.0 * 16.0 / rigs,
        16.0 / (router + runner),
        (7.0 * 16.0 / rigs).min(16.0 / (router + runner)),
        (7.0 * 16.0 / rigs).min(16.0 / (router + runner)) * msgs_per_episode
    );
}
