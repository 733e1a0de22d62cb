//! The chaos campaign shared by `cargo bench --bench chaos` and its short version in the suite
//! (`tests/chaos_campaign.rs`): a soak campaign on a fleet of rigs behind a zenoh router while, on a
//! seeded schedule, a rig is SIGKILLed and started again, the router is killed and started again,
//! and the campaign's own process is killed and resumed (`soak --resume`); then its scores against
//! a calm campaign's of the same seed on one rig. Loopback only, multicast scouting off (the
//! command line's default), every wait bounded.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

/// The `flywheel-hil` the campaign's processes run: `FLYWHEEL_HIL_BIN` when set (a copy of a
/// build, so that a long run is not changed under it by the next build), else the one Cargo built.
fn bin() -> PathBuf {
    std::env::var_os("FLYWHEEL_HIL_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_flywheel-hil")))
}

/// Fields of `soak.json` that belong to the run, not to the scores (`docs/fleet.md`).
const RUN_FIELDS: [&str; 6] =
    ["wall_time_s", "rss_start_mb", "rss_end_mb", "rigs", "lost_rigs", "joined_rigs"];

fn spawn(args: &[String], log: &Path) -> Child {
    let out = std::fs::File::create(log).expect("log file");
    let err = out.try_clone().expect("log file");
    Command::new(bin())
        .args(args)
        .stdout(Stdio::from(out))
        .stderr(Stdio::from(err))
        // Its own process group, so a SIGKILL reaches its children too (the router's).
        .process_group(0)
        .spawn()
        .unwrap_or_else(|e| panic!("starting {args:?}: {e}"))
}

fn kill(child: &mut Child) {
    let pgid = child.id() as i32;
    // SAFETY: kill(2) with a process group id we created; no memory is involved.
    unsafe {
        libc::kill(-pgid, libc::SIGKILL);
    }
    let _ = child.wait();
}

struct Fleet {
    endpoint: String,
    port: u16,
    dir: PathBuf,
    router: Child,
    rigs: Vec<Child>,
    starts: usize,
}

impl Fleet {
    fn rig_id(i: usize) -> String {
        format!("chaos-{}", i + 1)
    }

    fn start_router(dir: &Path, endpoint: &str, n: u32) -> Child {
        let args = ["fleet", "--rigs", "0", "--listen", endpoint, "--logs"].map(String::from);
        let mut args = args.to_vec();
        args.push(dir.join("logs").display().to_string());
        spawn(&args, &dir.join(format!("router-{n}.log")))
    }

    fn start_rig(&mut self, i: usize) -> Child {
        self.starts += 1;
        let args = [
            "serve",
            "--client",
            "--connect",
            &self.endpoint,
            "--mode",
            "lockstep",
            "--rig-id",
            &Self::rig_id(i),
            "--wait-for-work",
        ]
        .map(String::from);
        spawn(&args, &self.dir.join(format!("{}-{}.log", Self::rig_id(i), self.starts)))
    }
}

fn soak_args(
    fleet: &Fleet,
    rigs: usize,
    resume: Option<&Path>,
    episodes: u32,
    seed: u64,
    out: &Path,
) -> Vec<String> {
    let ids: Vec<String> = (0..rigs).map(Fleet::rig_id).collect();
    let mut a: Vec<String> = vec!["soak".into(), "--rigs".into(), ids.join(","), "--client".into()];
    a.extend(["--connect".into(), fleet.endpoint.clone()]);
    match resume {
        Some(dir) => a.extend(["--resume".into(), dir.display().to_string()]),
        None => a.extend([
            "--episodes".into(),
            episodes.to_string(),
            "--seed".into(),
            seed.to_string(),
            "--out".into(),
            out.display().to_string(),
        ]),
    }
    a
}

fn scores(dir: &Path) -> (serde_json::Value, serde_json::Value) {
    let read = |f: &str| -> serde_json::Value {
        let p = dir.join(f);
        let s = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    let mut soak = read("soak.json");
    if let Some(m) = soak.as_object_mut() {
        for f in RUN_FIELDS {
            m.remove(f);
        }
    }
    (soak, read("episodes.json"))
}

/// What to run.
pub struct Options {
    /// Wall minutes of chaos; the campaign then runs to its end undisturbed.
    pub minutes: f64,
    pub episodes: u32,
    pub rigs: usize,
    /// The campaign's seed and the disruptions' schedule's.
    pub seed: u64,
    /// Mean wall time between two disruptions [s].
    pub every_s: f64,
    /// Print each disruption as it happens.
    pub verbose: bool,
    /// Instead of the timed schedule: one disruption of each kind in turn (a rig, the router, the
    /// campaign) when the journal holds each of these many scored episodes (the suite's version:
    /// no wall-clock dependence).
    pub at_episodes: Option<Vec<usize>>,
}

/// What happened.
#[derive(Debug)]
pub struct Report {
    pub rig_kills: u32,
    pub router_restarts: u32,
    pub campaign_kills: u32,
    /// Resumes after the campaign stopped on its own, every rig lost.
    pub campaign_restarts: u32,
    /// Episodes the chaos campaign's report scored.
    pub episodes_scored: u64,
    /// `soak.json` (less its run fields) and `episodes.json` equal to the calm campaign's.
    pub identical: bool,
    /// The run fields' differences, for the message.
    pub differences: Vec<String>,
    pub wall_s: f64,
    pub calm_wall_s: f64,
}

/// Runs the calm campaign, then the chaos one, in a fresh directory under the temporary one
/// (kept when the scores differ, for a look).
pub fn run(o: &Options) -> Report {
    let (episodes, rigs, seed) = (o.episodes, o.rigs, o.seed);
    let say = |m: String| {
        if o.verbose {
            println!("{m}");
        }
    };
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let run = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("flywheel-chaos-{}-{run}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    say(format!(
        "chaos campaign: {episodes} episodes on {rigs} rigs, seed {seed}, {} min of chaos, a disruption every ~{} s; {}",
        o.minutes,
        o.every_s,
        dir.display()
    ));

    // The calm campaign: one rig in the soak's own process.
    let calm = dir.join("calm");
    let t0 = Instant::now();
    let st = Command::new(bin())
        .args(["soak", "--episodes", &episodes.to_string(), "--seed", &seed.to_string(), "--out"])
        .arg(&calm)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .expect("the calm campaign runs");
    assert!(st.success(), "the calm campaign failed: {st}");
    let calm_wall_s = t0.elapsed().as_secs_f64();
    say(format!("calm campaign: {calm_wall_s:.1} s"));

    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = Fleet::start_router(&dir, &endpoint, 0);
    wait_listening(port, "the router");
    let mut fleet = Fleet { endpoint, port, dir: dir.clone(), router, rigs: Vec::new(), starts: 0 };
    for i in 0..rigs {
        let c = fleet.start_rig(i);
        fleet.rigs.push(c);
    }
    let out = dir.join("chaos");
    let t1 = Instant::now();
    let mut campaign = spawn(&soak_args(&fleet, rigs, None, episodes, seed, &out), &dir.join("soak-0.log"));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut r = Report {
        rig_kills: 0,
        router_restarts: 0,
        campaign_kills: 0,
        campaign_restarts: 0,
        episodes_scored: 0,
        identical: false,
        differences: Vec::new(),
        wall_s: 0.0,
        calm_wall_s,
    };
    let chaos_until = Instant::now() + Duration::from_secs_f64(o.minutes * 60.0);
    // Bounded: a campaign that never ends fails the run instead of hanging it.
    let give_up = chaos_until + Duration::from_secs_f64(600.0 + 20.0 * calm_wall_s);
    let gap =
        |rng: &mut rand_chacha::ChaCha8Rng| Duration::from_secs_f64(rng.gen_range(0.5..1.5) * o.every_s);
    let mut next = Instant::now() + gap(&mut rng);
    let ended = loop {
        std::thread::sleep(Duration::from_millis(100));
        if let Some(status) = campaign.try_wait().expect("waiting for the campaign") {
            if status.success() {
                break true;
            }
            // Its rigs all went at once (the router's restart, say): it wrote what it scored
            // and stopped; the journal lets it go on.
            r.campaign_restarts += 1;
            let log = dir.join(format!("soak-{}.log", r.campaign_restarts + r.campaign_kills));
            campaign = spawn(&soak_args(&fleet, rigs, Some(&out), episodes, seed, &out), &log);
            continue;
        }
        let now = Instant::now();
        if now >= give_up {
            kill(&mut campaign);
            break false;
        }
        let kind = match &o.at_episodes {
            Some(at) => {
                let done = r.rig_kills + r.router_restarts + r.campaign_kills;
                match at.get(done as usize) {
                    // A rig, the router, the campaign (the kinds of the timed schedule's draw).
                    Some(&k) if scored(&out) >= k => [0, 2, 3][done as usize % 3],
                    _ => continue,
                }
            }
            None => {
                if now >= chaos_until || now < next {
                    continue;
                }
                next = now + gap(&mut rng);
                rng.gen_range(0..4)
            }
        };
        let at = t1.elapsed().as_secs_f64();
        match kind {
            0 | 1 => {
                let i = rng.gen_range(0..rigs);
                kill(&mut fleet.rigs[i]);
                r.rig_kills += 1;
                std::thread::sleep(Duration::from_millis(500));
                fleet.rigs[i] = fleet.start_rig(i);
                say(format!("  {at:>7.1} s: rig {} killed and started again", Fleet::rig_id(i)));
            }
            2 => {
                kill(&mut fleet.router);
                r.router_restarts += 1;
                std::thread::sleep(Duration::from_millis(500));
                fleet.router = Fleet::start_router(&dir, &fleet.endpoint, r.router_restarts);
                wait_listening(fleet.port, "the router");
                say(format!("  {at:>7.1} s: router killed and started again"));
            }
            _ => {
                kill(&mut campaign);
                r.campaign_kills += 1;
                let log = dir.join(format!("soak-{}.log", r.campaign_restarts + r.campaign_kills));
                campaign = spawn(&soak_args(&fleet, rigs, Some(&out), episodes, seed, &out), &log);
                say(format!("  {at:>7.1} s: campaign killed and resumed"));
            }
        }
    };
    r.wall_s = t1.elapsed().as_secs_f64();
    for c in &mut fleet.rigs {
        kill(c);
    }
    kill(&mut fleet.router);
    if !ended {
        r.differences.push(format!("the campaign did not end (logs in {})", dir.display()));
        return r;
    }
    let (calm_soak, calm_eps) = scores(&calm);
    let (chaos_soak, chaos_eps) = scores(&out);
    r.episodes_scored = chaos_soak.get("episodes").and_then(serde_json::Value::as_u64).unwrap_or(0);
    for (k, v) in calm_soak.as_object().into_iter().flatten() {
        if chaos_soak.get(k) != Some(v) {
            r.differences.push(format!("soak.json `{k}`"));
        }
    }
    for k in chaos_soak.as_object().into_iter().flatten().map(|(k, _)| k) {
        if calm_soak.get(k).is_none() {
            r.differences.push(format!("soak.json `{k}` (the calm run has none)"));
        }
    }
    if calm_eps != chaos_eps {
        r.differences.push("episodes.json".into());
    }
    r.identical = r.differences.is_empty();
    if r.identical {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        r.differences.push(format!("(both campaigns in {})", dir.display()));
    }
    r
}

/// Episodes the journal in `dir` holds scored (0 while it has none).
fn scored(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("journal.jsonl"))
        .map(|s| s.lines().filter(|l| l.starts_with("{\"kind\":\"episode\"")).count())
        .unwrap_or(0)
}

/// Waits until something listens on loopback `port`, up to 60 s; `what` names it in the failure.
fn wait_listening(port: u16, what: &str) {
    let up = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(up.elapsed().as_secs() < 60, "{what} never listened on 127.0.0.1:{port}");
        std::thread::sleep(Duration::from_millis(100));
    }
}
