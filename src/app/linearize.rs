//! `flywheel-hil linearize`: the levitated plant as a linear model (`plant.json`) and its modes
//! over speed (`campbell.png`).

use std::path::Path;

use anyhow::{bail, Context, Result};
use nalgebra::DMatrix;
use serde::Serialize;

use super::RigSource;
use crate::config;
use crate::linear::{self, modes, plant, LinearPlant, Mode};
use crate::output::{plot_campbell, write_json};

/// What `linearize` was asked for.
#[derive(Debug, Clone)]
pub struct LinearizeArgs {
    /// Speed to linearise at [rev/min]; the rig's set speed when absent.
    pub speed_rev_per_min: Option<f64>,
    /// The contract's delay for the discrete model; the rig's when absent.
    pub delay_ticks: Option<u32>,
    /// Top speed of the Campbell diagram [rev/min].
    pub campbell_max_rev_per_min: f64,
    /// Top frequency of the Campbell diagram [Hz].
    pub campbell_max_hz: f64,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

#[derive(Serialize)]
struct Model<'a> {
    states: &'a [String],
    inputs: &'a [String],
    outputs: &'a [String],
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    d: Vec<Vec<f64>>,
}

impl<'a> Model<'a> {
    fn of(states: &'a [String], plant: &'a LinearPlant, m: [&DMatrix<f64>; 4]) -> Self {
        let [a, b, c, d] = m.map(rows);
        Self { states, inputs: &plant.inputs, outputs: &plant.outputs, a, b, c, d }
    }
}

#[derive(Serialize)]
struct AxisPoint {
    axis: &'static str,
    plane_z_m: f64,
    control_current_a: f64,
    current_gain_n_per_a: f64,
    negative_stiffness_n_per_m: f64,
    current_loop_bandwidth_hz: f64,
    probe_sensitivity_v_per_m: f64,
}

#[derive(Serialize)]
struct PlantDocument<'a> {
    speed_rev_per_min: f64,
    tick_rate_hz: f64,
    frame: &'static str,
    units: &'static str,
    operating_point: Vec<AxisPoint>,
    continuous: Model<'a>,
    discrete: DiscreteDoc<'a>,
    eigenvalues: &'a [Mode],
    reference_controller: ClosedDoc<'a>,
}

#[derive(Serialize)]
struct DiscreteDoc<'a> {
    dt_s: f64,
    delay_ticks: u32,
    timing: &'static str,
    #[serde(flatten)]
    model: Model<'a>,
}

#[derive(Serialize)]
struct ClosedDoc<'a> {
    spectral_radius: f64,
    stable: bool,
    modes: &'a [Mode],
}

const UNITS: &str = "SI: coordinates in m and rad, rates in m/s and rad/s, control currents in A, \
probe outputs in V (deviations from the operating point; a probe's offset is in describe).";
const TIMING: &str = "x[k+1] = A x[k] + B u[k], y[k] = C x[k]: y[k] is sample k (t = kT) and u[k] \
the answer to it, which drives tick k + d (the interval [(k+d-1)T, (k+d)T]); the d - 1 answers \
not yet applied are the states `*.command_N_ticks_ago`.";

/// Linearises the rig `src` configures and writes `plant.json` and `campbell.png` into `out`.
pub fn linearize_job(src: &RigSource, args: &LinearizeArgs, out: &Path) -> Result<()> {
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let speed = args.speed_rev_per_min.unwrap_or(cfg.motor.set_speed_rev_per_min);
    let delay = args.delay_ticks.unwrap_or(cfg.command_delay_ticks);
    if !(1..=crate::rig::MAX_DELAY_TICKS).contains(&delay) {
        bail!("--delay-ticks {delay}: must be in 1..={}", crate::rig::MAX_DELAY_TICKS);
    }
    if !(args.campbell_max_rev_per_min.is_finite() && args.campbell_max_rev_per_min > 0.0) {
        bail!("--campbell-max-rpm {}: must be a positive speed", args.campbell_max_rev_per_min);
    }
    let (lp, dp, closed) = linear::reference_loop(&params, &cfg, speed, delay)?;
    let open = modes::continuous_modes(&lp.a, &lp.mech);
    let closed_modes = modes::discrete_modes(&closed.a, closed.dt_s, &lp.mech);
    let rho = modes::spectral_radius(&closed.a);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let op = &lp.op;
    let doc = PlantDocument {
        speed_rev_per_min: speed,
        tick_rate_hz: cfg.tick_rate_hz,
        frame: crate::transport::service::COORDINATES,
        units: UNITS,
        operating_point: (0..plant::NA)
            .map(|k| AxisPoint {
                axis: plant::AXES[k],
                plane_z_m: op.plane_z_m[k],
                control_current_a: op.control_current_a[k],
                current_gain_n_per_a: op.current_gain_n_per_a[k],
                negative_stiffness_n_per_m: op.negative_stiffness_n_per_m[k],
                current_loop_bandwidth_hz: op.current_loop_rad_s[k] / std::f64::consts::TAU,
                probe_sensitivity_v_per_m: op.probe_v_per_m[k],
            })
            .collect(),
        continuous: Model::of(&lp.states, &lp, [&lp.a, &lp.b, &lp.c, &lp.d]),
        discrete: DiscreteDoc {
            dt_s: dp.dt_s,
            delay_ticks: dp.delay_ticks,
            timing: TIMING,
            model: Model::of(&dp.states, &lp, [&dp.a, &dp.b, &dp.c, &dp.d]),
        },
        eigenvalues: &open,
        reference_controller: ClosedDoc { spectral_radius: rho, stable: rho < 1.0, modes: &closed_modes },
    };
    let plant_json = out.join("plant.json");
    write_json(&plant_json, &doc)?;

    let n = 48;
    let speeds: Vec<f64> = (0..=n).map(|i| args.campbell_max_rev_per_min * i as f64 / n as f64).collect();
    let columns = linear::campbell(&params, &cfg, &speeds, delay)?;
    let campbell_png = out.join("campbell.png");
    plot_campbell(&campbell_png, &columns, args.campbell_max_hz, delay)?;

    out!("linearize: {speed} rev/min, {} states ({} with the delay d = {delay})", lp.a.nrows(), dp.a.nrows());
    let unstable: Vec<&Mode> = open.iter().filter(|m| m.real_per_s > 0.0).collect();
    // A listed oscillating root stands for its conjugate pair.
    let roots: usize = unstable.iter().map(|m| if m.imag_rad_s > 0.0 { 2 } else { 1 }).sum();
    out!("  open loop: {roots} unstable roots (the magnets' negative stiffness):");
    for m in unstable {
        out!("    {:+9.2} 1/s at {:7.2} Hz ({})", m.real_per_s, m.frequency_hz, m.whirl.name());
    }
    out!("  open loop, oscillating modes:");
    for m in open.iter().filter(|m| m.frequency_hz > 0.1 && m.real_per_s <= 0.0) {
        out!("    {:8.1} Hz  ζ {:.4}  {:<8} {}", m.frequency_hz, m.damping_ratio, m.whirl.name(), m.body);
    }
    let least = closed_modes
        .iter()
        .filter(|m| m.frequency_hz > 0.0)
        .min_by(|a, b| a.damping_ratio.total_cmp(&b.damping_ratio));
    out!(
        "  closed by the reference controller: spectral radius {rho:.7} ({}){}",
        if rho < 1.0 { "stable" } else { "UNSTABLE" },
        least.map_or(String::new(), |m| format!(
            ", least damped mode {:.2} Hz ζ {:.2e} {}",
            m.frequency_hz,
            m.damping_ratio,
            m.whirl.name()
        ))
    );
    out!("  {}\n  {}", plant_json.display(), campbell_png.display());
    Ok(())
}
