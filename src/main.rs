//! `flywheel-hil`: the command line.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use flywheel_hil::app::controller::ControllerArgs;
use flywheel_hil::app::foxglove::ViewArgs;
use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::app::serve::RtArgs;
use flywheel_hil::app::{self, RigSource};
use flywheel_hil::rig::LoopMode;

#[derive(Parser)]
#[command(name = "flywheel-hil", version, about = "AMB flywheel rig emulator and rotor-drop simulator")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

fn parse_mode(s: &str) -> Result<LoopMode, String> {
    match s {
        "realtime" => Ok(LoopMode::Realtime),
        "paced" => Ok(LoopMode::Paced),
        "lockstep" => Ok(LoopMode::Lockstep),
        "free" => Ok(LoopMode::Free),
        other => Err(format!("`{other}`: expected realtime, paced, lockstep or free")),
    }
}

#[derive(clap::Args, Clone)]
struct ConfigArgs {
    /// Rig config file (TOML); the bundled config/rig.toml when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one config value, e.g. --set contact.mu_dynamic=0.25 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ConfigArgs {
    fn source(&self) -> RigSource {
        RigSource { config: self.config.clone(), set: self.set.clone() }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Write the wire contract's FileDescriptorSet (the bytes `describe` carries) to a file, e.g.
    /// the Python package's `clients/python/flywheel_hil/contract.fds`.
    Contract {
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw the rig's frame: the rotor along Z with the planes of the magnetic bearings, their
    /// probes and the catcher bearings, the axes, and which way a positive control current pushes.
    Frame {
        /// The PNG to write, e.g. docs/frame.png.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// The levitated plant as a linear model (plant.json: A, B, C, D with named states, the
    /// rig's tick map with its delay, eigenvalues, the reference controller's closed loop) and
    /// its modes over speed (campbell.png).
    Linearize {
        /// Speed [rev/min]; the rig's set speed when absent.
        #[arg(long, allow_hyphen_values = true)]
        speed: Option<f64>,
        /// The timing contract's delay d for the discrete model; the rig's when absent.
        #[arg(long)]
        delay_ticks: Option<u32>,
        /// Top speed of the Campbell diagram [rev/min].
        #[arg(long, default_value_t = 48_000.0)]
        campbell_max_rpm: f64,
        /// Top frequency of the Campbell diagram [Hz].
        #[arg(long, default_value_t = 3_000.0)]
        campbell_max_hz: f64,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// ISO 14839-3 sensitivity test: a sine added to each axis's probe signal at the controller's
    /// input (the rig's `excite` fault), swept over frequency; writes sensitivity.json and
    /// sensitivity.png and prints each axis's peak and zone. Against a rig serving on the network
    /// (--rig-id with --connect), whatever its controller; without --rig-id, against the
    /// in-process rig with the reference controller, beside the linear model's prediction.
    Sensitivity {
        /// The rig to test on the network; the in-process rig when absent.
        #[arg(long)]
        rig_id: Option<String>,
        /// Axes, comma separated, or `all`.
        #[arg(long, default_value = "all")]
        axes: String,
        /// Lowest frequency [Hz].
        #[arg(long, default_value_t = 20.0)]
        from: f64,
        /// Highest frequency [Hz].
        #[arg(long, default_value_t = 2000.0)]
        to: f64,
        /// Frequencies per axis, spaced logarithmically.
        #[arg(long, default_value_t = 24)]
        points: usize,
        /// Excitation amplitude, as a displacement at the probe [µm].
        #[arg(long, default_value_t = 5.0)]
        amplitude_um: f64,
        /// Record blocks per frequency (for the coherence).
        #[arg(long, default_value_t = 4)]
        blocks: u32,
        /// On a network rig: also predict S for the reference controller's law on the rig's
        /// configuration (for a controller under test that runs that law).
        #[arg(long)]
        predict_reference: bool,
        /// Wall-clock bound on a network sweep [s].
        #[arg(long, default_value_t = 900.0)]
        timeout: f64,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        zenoh: ZenohArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Simulate one rotor drop (a Table 4 case) and write PIs, time series and plots.
    Drop {
        /// Table 4 case, e.g. I-3.
        #[arg(long, default_value = "I-3")]
        case: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Simulated duration [s] (default: the scenario's 0.5 s).
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Stiffness of the catcher bearings' preloaded DB pair (quasi-static Hertzian model).
    Bearing {
        /// Axial preloads [N], comma separated.
        #[arg(long, default_value = "88.96,222.41,355.86")]
        preload: String,
        /// Inner-race speeds [rev/min], comma separated.
        #[arg(long, default_value = "0,10000,20000,30000,40000")]
        speed: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Draw stiffness against speed per preload (like the paper's Fig. 9) to this PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Film force of the finite-element squeeze-film damper on a circular whirl orbit.
    Sfd {
        /// Oil viscosity [cP].
        #[arg(long, default_value_t = 30.5)]
        viscosity_cp: f64,
        /// Orbit radius as a fraction of the damper clearance.
        #[arg(long, default_value_t = 0.5)]
        eccentricity: f64,
        /// Whirl frequency [Hz] (negative: clockwise).
        #[arg(long, default_value_t = 100.0, allow_hyphen_values = true)]
        whirl_hz: f64,
        /// Mesh, circumferential x axial divisions.
        #[arg(long, default_value = "32x10")]
        mesh: String,
        /// Orbit centre offset along X [mm].
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        offset_x_mm: f64,
        #[arg(long)]
        json: bool,
        /// Forces against journal position 0°–330° for meshes 32x10, 64x20, 128x40 (Fig. 5).
        #[arg(long)]
        plot: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Run the virtual rig with the reference controller in-process (free mode, no network).
    Rig {
        /// Simulated duration [s].
        #[arg(long)]
        duration: f64,
        /// Shorthand for a power-loss failure of all magnetic bearings at this time [s].
        #[arg(long)]
        fail_at: Option<f64>,
        /// A fault, KIND:ARGS[@TIME_S] (see `rig::faults`), e.g. mb:top:trip@0.2,
        /// side_load:top:x:444.82, sensor:probe.top_x:offset=0.5@0.1, excite:top_x:250:5e-6
        /// (repeatable).
        #[arg(long = "fault", value_name = "SPEC")]
        faults: Vec<String>,
        /// Tick rate [Hz] (default: rig.tick_rate_hz, 10 kHz).
        #[arg(long)]
        rate_hz: Option<f64>,
        /// Noise seed (default: rig.seed).
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Record the rig (paced at real time, 10 kHz) and the reference controller (its own
    /// process) on zenoh, fail the magnetic bearings, run on through the drop, and write the
    /// recording, the indices, the rig's statistics and the plots. The main job.
    Demo {
        /// paced (lockstep never ahead of the wall clock: nothing is ever late) | realtime (the
        /// wall clock leads; late commands are held and judged by the overload policy).
        #[arg(long, value_parser = parse_mode, default_value = "paced")]
        mode: LoopMode,
        /// Paced: simulated seconds per wall second.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Simulated duration [s].
        #[arg(long, default_value_t = 1.0)]
        duration: f64,
        /// Power-loss failure of all magnetic bearings at this simulated time [s].
        #[arg(long, default_value_t = 0.3)]
        fail_at: f64,
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// The fast path's link between the rig and the controller: `zenoh`, or `udp` (the
        /// datagrams of proto/flywheel/v1/udp.h at `[rig.udp]`'s loopback addresses).
        #[arg(long, value_parser = ["zenoh", "udp"], default_value = "zenoh")]
        link: String,
        /// UDP: the controller polls its socket instead of waiting in the OS.
        #[arg(long)]
        controller_poll: bool,
        #[command(flatten)]
        view: ViewArgs,
        #[command(flatten)]
        zenoh: ZenohArgs,
        #[command(flatten)]
        rt: RtArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Serve the virtual rig on zenoh: every stream of the contract, fault injection and rig
    /// control as queries, the description queryable. Prints the run's statistics at the end.
    Serve {
        #[arg(long, default_value = "rig-1")]
        rig_id: String,
        /// realtime | paced | lockstep | free (default: rig.mode of the config, paced).
        #[arg(long, value_parser = parse_mode)]
        mode: Option<LoopMode>,
        /// The controller the rig arms with and drives from (others are refused and counted).
        #[arg(long, default_value = "reference")]
        controller_id: String,
        /// Paced: simulated seconds per wall second.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Simulated duration [s]; runs until stopped without it.
        #[arg(long)]
        duration: Option<f64>,
        /// Lockstep and paced: how long a tick waits for its due command before running without
        /// it [s].
        #[arg(long, default_value_t = 2.0)]
        command_timeout: f64,
        /// How long the rig waits for the controller's first answer (and, after the controller's
        /// liveliness token went, for its return) before it gives up [s].
        #[arg(long, default_value_t = 30.0)]
        arm_timeout: f64,
        /// Wait for a controller without limit, alive with no tick running, however long none comes: the
        /// arm timeout is not applied, at the start or after a controller left (a rig a campaign
        /// uses, as `fleet` starts them, waits for the next campaign).
        #[arg(long)]
        wait_for_work: bool,
        /// Lockstep and paced: when the controller's liveliness token goes, wait for it to come
        /// back and arm again (`wait`), or run on through the command timeout and the watchdog
        /// (`watchdog`).
        #[arg(long, value_enum, default_value = "wait")]
        on_controller_lost: app::serve::OnControllerLost,
        /// Shorthand for a power-loss failure of all magnetic bearings at this time [s].
        #[arg(long)]
        fail_at: Option<f64>,
        /// A fault, KIND:ARGS[@TIME_S], registered before the first tick (repeatable).
        #[arg(long = "fault", value_name = "SPEC")]
        faults: Vec<String>,
        /// Write the final state's bits (hex, one line) here, for reproducibility checks.
        #[arg(long)]
        state_out: Option<PathBuf>,
        /// Write the run's `rig.json` (the report) and `events.json` into this folder, and print
        /// the demo's verdict line when a bearing failed.
        #[arg(long)]
        out: Option<PathBuf>,
        /// The fast path's link: `zenoh`, or `udp` (fixed-layout datagrams of
        /// proto/flywheel/v1/udp.h, at the addresses of `[rig.udp]`; everything else stays on
        /// zenoh).
        #[arg(long, value_parser = ["zenoh", "udp"], default_value = "zenoh")]
        link: String,
        /// Let the UDP link use addresses off this host (it has no authentication).
        #[arg(long)]
        udp_allow_remote: bool,
        #[command(flatten)]
        view: ViewArgs,
        #[command(flatten)]
        zenoh: ZenohArgs,
        #[command(flatten)]
        rt: RtArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Soak-test a fault detector: a campaign of episodes with injected faults on the rig
    /// service, scored against the ground truth (soak.json, episodes.json, soak.md, latency.png;
    /// journal.jsonl as it goes, which --resume finishes after a kill).
    Soak {
        /// Campaign file (TOML); the bundled config/campaign.toml when absent (on --resume: the
        /// journal's campaign).
        #[arg(long)]
        campaign: Option<PathBuf>,
        /// Override the campaign's number of episodes.
        #[arg(long)]
        episodes: Option<u32>,
        /// Override the campaign's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// lockstep | paced | realtime (free is refused: it never waits for the controller);
        /// lockstep when absent (on --resume: the journal's).
        #[arg(long, value_parser = parse_mode)]
        mode: Option<LoopMode>,
        /// reference | none | external (any detector publishing on the alarm key); reference when
        /// absent (on --resume: the journal's).
        #[arg(long)]
        detector: Option<String>,
        /// An external detector's id to wait for at each episode's end (repeatable); others are
        /// scored from when they first appear.
        #[arg(long = "detector-id")]
        detector_ids: Vec<String>,
        /// Run the episodes on rigs already serving under these ids (comma separated), each free
        /// rig taking the next episode, instead of on a rig of this process.
        #[arg(long, value_delimiter = ',', conflicts_with = "fleet")]
        rigs: Vec<String>,
        /// Run the episodes on every rig alive under the prefix (see `fleet`).
        #[arg(long)]
        fleet: bool,
        /// Stop after this many minutes of wall time (the episodes running then finish); the
        /// report covers the episodes run.
        #[arg(long, value_name = "MINUTES")]
        for_minutes: Option<f64>,
        #[arg(long, default_value = "out/soak")]
        out: PathBuf,
        /// Finish the campaign journaled in DIR (its process killed, say): run only the episodes
        /// its journal.jsonl has not scored and write the reports an uninterrupted campaign
        /// writes. Options given must agree with the journal's (seed, episodes, campaign,
        /// detector, mode, rig config); the rest come from it.
        #[arg(long, value_name = "DIR", conflicts_with = "out")]
        resume: Option<PathBuf>,
        /// How long the campaign's lease on each rig lasts [s] (renewed six times as often,
        /// released at its end): other campaigns are refused the rig meanwhile, and a campaign
        /// killed holds its rigs this long.
        #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
        lease: f64,
        #[command(flatten)]
        zenoh: ZenohArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// A local fleet for soak campaigns: a zenoh router and N rig services (`serve --client
    /// --mode lockstep`), each in its own process, until stopped (`soak --fleet` runs on them).
    Fleet {
        /// Number of rigs.
        #[arg(long, default_value_t = 2)]
        rigs: usize,
        /// The router's endpoint.
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: String,
        /// Rig ids are PREFIX-1 … PREFIX-N.
        #[arg(long, default_value = "fleet")]
        prefix: String,
        /// Each rig's log goes to DIR/<id>.log.
        #[arg(long, default_value = "out/fleet")]
        logs: PathBuf,
        /// Stop after this many seconds; runs until killed without it.
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// The reference controller as a zenoh participant (what `reference-controller` runs).
    Controller {
        #[command(flatten)]
        args: ControllerArgs,
    },
    /// Run several cases in parallel; write summary.json and a Markdown PI table.
    Sweep {
        /// all | I | II | III | IV | a comma list such as I-1,I-3
        #[arg(long, default_value = "all")]
        cases: String,
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: one per core).
        #[arg(long)]
        jobs: Option<usize>,
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Drop over a grid of friction and damper viscosity: where the rotor goes into the
    /// high-speed backward whirl (whirl-map.json and whirl-map.png)
    WhirlMap {
        /// Dynamic friction μd as start:stop:count (μs = μd + --static-excess)
        #[arg(long, default_value = "0.05:0.5:10")]
        mu: String,
        /// Damper-oil viscosity at 40 °C in cP as start:stop:count
        #[arg(long, default_value = "5:100:10")]
        viscosity_cp: String,
        /// The Table 4 case whose preload and side load every cell keeps
        #[arg(long, default_value = "I-3")]
        case: String,
        /// μs − μd (Table 4's pairs are 0.2 apart)
        #[arg(long, default_value_t = 0.2)]
        static_excess: f64,
        #[arg(long, default_value = "out/whirl-map")]
        out: PathBuf,
        /// Worker threads (default: one per core)
        #[arg(long)]
        jobs: Option<usize>,
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
}

fn main() -> std::process::ExitCode {
    flywheel_hil::app::exit(run())
}

fn run() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Drop { case, out, duration, cfg } => {
            app::drop::drop_job(&cfg.source(), &case, &out, duration)
        }
        Command::Bearing { preload, speed, json, plot, cfg } => {
            app::bearing::bearing_job(&cfg.source(), &preload, &speed, json, plot.as_deref())
        }
        Command::Sfd { viscosity_cp, eccentricity, whirl_hz, mesh, offset_x_mm, json, plot, cfg } => {
            app::sfd::sfd_job(
                &cfg.source(),
                viscosity_cp,
                eccentricity,
                whirl_hz,
                &mesh,
                offset_x_mm,
                json,
                plot.as_deref(),
            )
        }
        Command::Rig { duration, fail_at, faults, rate_hz, seed, out, cfg } => {
            app::rig::rig_job(&cfg.source(), duration, fail_at, &faults, rate_hz, seed, &out)
        }
        Command::Demo {
            mode,
            speed,
            duration,
            fail_at,
            out,
            link,
            controller_poll,
            view,
            zenoh,
            rt,
            cfg,
        } => {
            let d = app::demo::DemoArgs {
                mode,
                speed,
                duration_s: duration,
                fail_at_s: fail_at,
                out: &out,
                udp: link == "udp",
                controller_poll,
            };
            app::demo::demo_job(&cfg.source(), &zenoh, d, &rt, &view)
        }
        Command::Serve {
            rig_id,
            mode,
            controller_id,
            speed,
            duration,
            command_timeout,
            arm_timeout,
            wait_for_work,
            on_controller_lost,
            fail_at,
            faults,
            state_out,
            out,
            link,
            udp_allow_remote,
            view,
            zenoh,
            rt,
            cfg,
        } => {
            let a = app::serve::ServeArgs {
                udp: link == "udp",
                udp_allow_remote,
                rig_id: &rig_id,
                mode,
                controller_id: &controller_id,
                speed,
                duration_s: duration,
                command_timeout_s: command_timeout,
                arm_timeout_s: arm_timeout,
                wait_for_work,
                on_controller_lost,
                fail_at_s: fail_at,
                faults: &faults,
                state_out: state_out.as_deref(),
                out: out.as_deref(),
                rt: &rt,
                view: &view,
            };
            app::serve::serve_job(&cfg.source(), &zenoh, a)
        }
        Command::Controller { args } => args.run(),
        Command::Frame { out, cfg } => app::frame::frame_job(&cfg.source(), &out),
        Command::Sensitivity {
            rig_id,
            axes,
            from,
            to,
            points,
            amplitude_um,
            blocks,
            predict_reference,
            timeout,
            out,
            zenoh,
            cfg,
        } => (|| {
            let a = app::sensitivity::SensitivityArgs {
                axes: app::sensitivity::parse_axes(&axes)?,
                from_hz: from,
                to_hz: to,
                points,
                amplitude_m: amplitude_um * 1e-6,
                blocks,
                predict_reference,
            };
            match rig_id {
                Some(id) => app::sensitivity::sensitivity_remote(&zenoh, &id, &a, timeout, &out),
                None => app::sensitivity::sensitivity_in_process(&cfg.source(), &a, &out),
            }
            .map(|_| ())
        })(),
        Command::Linearize { speed, delay_ticks, campbell_max_rpm, campbell_max_hz, out, cfg } => {
            let a = app::linearize::LinearizeArgs {
                speed_rev_per_min: speed,
                delay_ticks,
                campbell_max_rev_per_min: campbell_max_rpm,
                campbell_max_hz,
            };
            app::linearize::linearize_job(&cfg.source(), &a, &out)
        }
        Command::Contract { out } => std::fs::write(&out, flywheel_hil::transport::FILE_DESCRIPTOR_SET)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", out.display())),
        Command::Fleet { rigs, listen, prefix, logs, duration, cfg } => {
            let a = app::fleet::FleetArgs {
                rigs,
                listen: &listen,
                prefix: &prefix,
                logs: &logs,
                duration_s: duration,
            };
            app::fleet::fleet_job(&cfg.source(), a)
        }
        Command::Soak {
            campaign,
            episodes,
            seed,
            mode,
            detector,
            detector_ids,
            rigs,
            fleet,
            for_minutes,
            out,
            resume,
            lease,
            zenoh,
            cfg,
        } => {
            let resuming = resume.is_some();
            let out = resume.unwrap_or(out);
            let place = match (fleet, rigs.is_empty()) {
                (true, _) => app::soak::Rigs::Fleet,
                (false, false) => app::soak::Rigs::Named(rigs),
                (false, true) => app::soak::Rigs::Here,
            };
            let a = app::soak::SoakArgs {
                rigs: place,
                for_minutes,
                campaign: campaign.as_deref(),
                episodes,
                seed,
                mode,
                detector: detector.as_deref(),
                expect: &detector_ids,
                out: &out,
                progress: true,
                resume: resuming,
                stop_after: None,
                lease_s: Some(lease),
            };
            let r = app::soak::soak_job(&cfg.source(), &zenoh, a)?;
            println!(
                "soak: {} episodes, {} false alarms; {}",
                r.episodes,
                r.false_alarms,
                out.join("soak.json").display()
            );
            Ok(())
        }
        Command::Sweep { cases, out, jobs, duration, cfg } => {
            app::drop::sweep_job(&cfg.source(), &cases, &out, jobs, duration)
        }
        Command::WhirlMap { mu, viscosity_cp, case, static_excess, out, jobs, duration, cfg } => {
            use app::whirl_map::{whirl_map_job, Axis, WhirlMapArgs};
            let a = WhirlMapArgs {
                mu: Axis::parse("--mu", &mu)?,
                viscosity_cp: Axis::parse("--viscosity-cp", &viscosity_cp)?,
                base_case: &case,
                static_excess,
                duration_s: duration,
                jobs,
                out: &out,
            };
            whirl_map_job(&cfg.source(), &a).map(|_| ())
        }
    }
}
