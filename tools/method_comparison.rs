//! Table 4 cases integrated with a candidate setting and with a tight reference (Dormand–Prince
//! at `--reference-rtol`, every absolute tolerance times `--atol-scale`): evaluations, steps,
//! wall time and the largest PI difference per case. This is the measurement behind
//! `docs/integrator.md` §2.2 and §5.1.
//!
//! `method-comparison [--case I-3]... [--set integrator.method=dormand_prince5]...`

use anyhow::Result;
use clap::Parser;
use flywheel_hil::config;
use flywheel_hil::rig_params::RigParams;
use flywheel_hil::sim::drop::DropSim;
use std::time::Instant;

#[derive(Parser)]
#[command(about = "Table 4 cases with a candidate integrator setting against a tight reference")]
struct Args {
    /// Table 4 case (repeatable); all of them when absent.
    #[arg(long)]
    case: Vec<String>,
    /// Config override of the candidate, e.g. --set integrator.fixed_step_s=1.25e-5 (repeatable).
    #[arg(long = "set")]
    set: Vec<String>,
    /// Relative tolerance of the Dormand–Prince reference.
    #[arg(long, default_value_t = 1e-8)]
    reference_rtol: f64,
    /// The reference's absolute tolerances are the bundled ones times this.
    #[arg(long, default_value_t = 0.01)]
    atol_scale: f64,
}

struct Run {
    pis: serde_json::Value,
    wall_s: f64,
    steps: u64,
    evaluations: u64,
}

fn run(p: &RigParams) -> Result<Run> {
    let mut sim = DropSim::new(p.drop_params())?;
    let start = Instant::now();
    let r = sim.run_pis()?;
    Ok(Run {
        pis: serde_json::to_value(r.pis)?,
        wall_s: start.elapsed().as_secs_f64(),
        steps: r.stats.accepted_steps,
        evaluations: r.stats.rhs_evaluations,
    })
}

fn main() -> Result<()> {
    let a = Args::parse();
    let candidate = config::load(None, &a.set)?;
    let bundled = config::load(None, &[])?;
    let i = &bundled.integrator;
    let s = a.atol_scale;
    let reference = config::load(
        None,
        &[
            "integrator.method=dormand_prince5".to_string(),
            "integrator.fixed_step_s=0".into(),
            format!("integrator.rtol={}", a.reference_rtol),
            format!("integrator.atol_position_m={}", i.atol_position_m * s),
            format!("integrator.atol_angle_rad={}", i.atol_angle_rad * s),
            format!("integrator.atol_velocity_m_s={}", i.atol_velocity_m_s * s),
            format!("integrator.atol_rate_rad_s={}", i.atol_rate_rad_s * s),
            format!("integrator.atol_energy_j={}", i.atol_energy_j * s),
            format!("integrator.atol_temperature_c={}", i.atol_temperature_c * s),
        ],
    )?;
    let cases: Vec<String> =
        if a.case.is_empty() { candidate.cases.keys().cloned().collect() } else { a.case.clone() };
    println!(
        "candidate: {:?}, fixed step {} s; reference: Dormand–Prince rtol {:e}, atols × {}",
        candidate.integrator.method, candidate.integrator.fixed_step_s, a.reference_rtol, s
    );
    println!(
        "{:8} {:>10} {:>8} {:>8}  {:28} {:>9}",
        "case", "evaluations", "steps", "wall s", "largest PI difference", ""
    );
    let (mut evals, mut wall) = (0u64, 0.0);
    for case in &cases {
        let r = run(&config::with_case(&reference, case, &[])?)?;
        let c = run(&config::with_case(&candidate, case, &a.set)?)?;
        let mut worst = (String::from("-"), 0.0_f64);
        for (k, v) in r.pis.as_object().into_iter().flatten() {
            let (x, y) = (v.as_f64().unwrap_or(f64::NAN), c.pis[k].as_f64().unwrap_or(f64::NAN));
            let d = (y - x) / x.abs().max(1e-12);
            // A NaN difference (a PI missing on one side) counts as the worst.
            if d.is_nan() || d.abs() > worst.1.abs() {
                worst = (k.clone(), d);
            }
        }
        println!(
            "{case:8} {:>10} {:>8} {:>8.3}  {:28} {:>+8.3}%",
            c.evaluations,
            c.steps,
            c.wall_s,
            worst.0,
            100.0 * worst.1
        );
        evals += c.evaluations;
        wall += c.wall_s;
    }
    println!("{:8} {evals:>10} {:>8} {wall:>8.2}", "total", "");
    Ok(())
}
