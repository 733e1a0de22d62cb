//! The stiffness spectrum of the assembled system along a drop: finite-difference Jacobians at
//! chosen instants and the fastest eigenvalues of the whole system and of sub-blocks (the races
//! only, everything but the races, the thermal network and quadratures). This is the measurement
//! behind `docs/integrator.md`.
//!
//! `stiffness-spectrum --case I-3 --at 0.05 --at 0.2 [--set KEY=VALUE]...`

use anyhow::{Context, Result};
use clap::Parser;
use flywheel_hil::config;
use flywheel_hil::model::flywheel::{FlywheelModel, Modes, N, NQ};
use flywheel_hil::sim::drop::DropSim;
use nalgebra::DMatrix;

#[derive(Parser)]
#[command(about = "Fastest eigenvalues of the drop's Jacobian, whole and by sub-block")]
struct Args {
    /// Table 4 case.
    #[arg(long, default_value = "I-3")]
    case: String,
    /// Simulated instants [s] to linearise at (repeatable).
    #[arg(long, default_values_t = [0.05, 0.1, 0.2, 0.3, 0.45])]
    at: Vec<f64>,
    /// Config override, e.g. --set contact.mu_dynamic=0.25 (repeatable).
    #[arg(long = "set")]
    set: Vec<String>,
    /// Eigenvalues listed per block.
    #[arg(long, default_value_t = 4)]
    top: usize,
}

/// The Jacobian of the state derivative restricted to the rows and columns `idx`.
fn jacobian(model: &mut FlywheelModel, t: f64, y: &[f64; N], m: &Modes, idx: &[usize]) -> DMatrix<f64> {
    let mut f0 = [0.0; N];
    model.eval(t, y, m, &mut f0);
    let mut j = DMatrix::zeros(idx.len(), idx.len());
    let mut f1 = [0.0; N];
    for (c, &k) in idx.iter().enumerate() {
        let mut yp = *y;
        yp[k] += 1e-7 * y[k].abs().max(if k < NQ { 1e-6 } else { 1e-3 });
        let d = yp[k] - y[k];
        model.eval(t, &yp, m, &mut f1);
        for (r, &i) in idx.iter().enumerate() {
            j[(r, c)] = (f1[i] - f0[i]) / d;
        }
    }
    j
}

fn main() -> Result<()> {
    let a = Args::parse();
    let base = config::load(None, &a.set)?;
    let p = config::with_case(&base, &a.case, &[])?;
    let races: Vec<usize> = (16..NQ).collect();
    let blocks: [(&str, Vec<usize>); 4] = [
        ("whole system", (0..N).collect()),
        ("races only", races.iter().flat_map(|&q| [q, NQ + q]).collect()),
        ("all but the races", (0..2 * NQ).filter(|i| !races.contains(&(i % NQ))).collect()),
        ("thermal + quadratures", (2 * NQ..N).collect()),
    ];
    for &t in &a.at {
        let mut sim = DropSim::new(p.drop_params()).context("building the drop")?;
        sim.advance_to(t).with_context(|| format!("integrating to {t} s"))?;
        let (t, y, modes) = (sim.integrator.t, sim.integrator.y, sim.integrator.modes);
        println!("t = {t:.3} s, contacts {:?}, axial {}", modes.radial_contact, modes.axial_contact);
        let mut model = FlywheelModel::new(p.model_params())?;
        for (name, idx) in &blocks {
            let ev = jacobian(&mut model, t, &y, &modes, idx).complex_eigenvalues();
            let mut v: Vec<_> =
                ev.iter().filter(|c| c.im >= 0.0).map(|c| (c.norm(), c.re / c.norm())).collect();
            v.sort_by(|x, y| y.0.total_cmp(&x.0));
            let list: Vec<String> = v
                .iter()
                .take(a.top)
                .map(|(n, cos)| {
                    let hz = n / std::f64::consts::TAU;
                    let f = if hz >= 1e3 { format!("{:.1} kHz", hz / 1e3) } else { format!("{hz:.2} Hz") };
                    format!("{f} (ζ {:.3})", -cos)
                })
                .collect();
            println!("  {name:22} {}", list.join(", "));
        }
    }
    Ok(())
}
