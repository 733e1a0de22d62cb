//! `flywheel-hil sfd`: the finite-element squeeze-film damper's force on a circular whirl orbit.

use std::path::Path;

use anyhow::{bail, Context, Result};

use super::RigSource;
use crate::output;
use crate::rig_params::RigParams;

/// The film force for one journal position on a circular whirl orbit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SfdPoint {
    pub radial_force_n: f64,
    pub tangential_force_n: f64,
    pub power_loss_w: f64,
    pub cavitated_fraction: f64,
}

/// Parses `32x10`.
pub fn parse_mesh(text: &str) -> Result<crate::model::sfd_fe::Mesh> {
    let (a, b) =
        text.split_once('x').with_context(|| format!("--mesh {text}: expected CIRCxAXIAL, e.g. 32x10"))?;
    let n_circ: usize = a.trim().parse().with_context(|| format!("--mesh {text}: `{a}` is not a count"))?;
    let n_axial: usize = b.trim().parse().with_context(|| format!("--mesh {text}: `{b}` is not a count"))?;
    Ok(crate::model::sfd_fe::Mesh { n_circ, n_axial })
}

/// Film force on a circular whirl orbit of eccentricity ratio `eps` about (offset, 0), at orbit
/// angle `angle_rad`: radial along the eccentricity (damper centre → journal centre, positive
/// outward), tangential along the whirl (positive with it).
pub fn sfd_point(
    params: &RigParams,
    mesh: crate::model::sfd_fe::Mesh,
    viscosity_pa_s: f64,
    eps: f64,
    whirl_rad_s: f64,
    offset_m: f64,
    angle_rad: f64,
) -> Result<SfdPoint> {
    use crate::model::sfd_fe::FeSfd;
    let sf = &params.sfd;
    let mut fe = FeSfd::new(sf.geometry(), mesh, 0.0)?;
    let r = eps * sf.clearance_m;
    let (s, c) = angle_rad.sin_cos();
    let (x, y) = (offset_m + r * c, r * s);
    let (vx, vy) = (-r * whirl_rad_s * s, r * whirl_rad_s * c);
    if x.hypot(y) >= sf.clearance_m {
        bail!(
            "journal at {:.1} µm from the centre is outside the {:.1} µm clearance",
            x.hypot(y) * 1e6,
            sf.clearance_m * 1e6
        );
    }
    let f = fe.force_fresh(x, y, vx, vy, viscosity_pa_s);
    // Resolve along the journal's eccentricity from the damper centre and the whirl direction.
    let e = x.hypot(y).max(1e-300);
    let (ex, ey) = if x.hypot(y) > 0.0 { (x / e, y / e) } else { (c, s) };
    let sign = whirl_rad_s.signum();
    Ok(SfdPoint {
        radial_force_n: f.fx_n * ex + f.fy_n * ey,
        tangential_force_n: sign * (f.fy_n * ex - f.fx_n * ey),
        power_loss_w: f.power_loss_w,
        cavitated_fraction: f.cavitated_fraction,
    })
}

/// `flywheel-hil sfd`.
#[allow(clippy::too_many_arguments)]
pub fn sfd_job(
    src: &RigSource,
    viscosity_cp: f64,
    eps: f64,
    whirl_hz: f64,
    mesh: &str,
    offset_x_mm: f64,
    json: bool,
    plot: Option<&Path>,
) -> Result<()> {
    let params = src.load()?;
    if !(viscosity_cp.is_finite() && viscosity_cp > 0.0) {
        bail!("--viscosity-cp {viscosity_cp}: must be > 0");
    }
    if !(eps.is_finite() && (0.0..1.0).contains(&eps)) {
        bail!("--eccentricity {eps}: must be in [0, 1)");
    }
    if !whirl_hz.is_finite() || whirl_hz == 0.0 {
        bail!("--whirl-hz {whirl_hz}: must be a non-zero number");
    }
    if !offset_x_mm.is_finite() {
        bail!("--offset-x-mm {offset_x_mm}: must be a number");
    }
    let mesh = parse_mesh(mesh)?;
    let mu = viscosity_cp * 1e-3;
    let w = whirl_hz * std::f64::consts::TAU;
    let offset = offset_x_mm * 1e-3;
    let p = sfd_point(&params, mesh, mu, eps, w, offset, 0.0)?;
    if json {
        out!("{}", serde_json::to_string_pretty(&p)?);
    } else {
        out!(
            "radial {:.3} N, tangential {:.3} N, power loss {:.3} W, cavitated {:.1}%",
            p.radial_force_n,
            p.tangential_force_n,
            p.power_loss_w,
            100.0 * p.cavitated_fraction
        );
    }
    if let Some(path) = plot {
        let meshes = [(32, 10), (64, 20), (128, 40)];
        let mut curves = Vec::new();
        for (nc, na) in meshes {
            let m = crate::model::sfd_fe::Mesh { n_circ: nc, n_axial: na };
            let mut pts = Vec::new();
            for k in 0..12 {
                let a = (30.0 * k as f64).to_radians();
                let q = sfd_point(&params, m, mu, eps, w, offset, a)?;
                pts.push((30.0 * k as f64, q.radial_force_n, q.tangential_force_n));
            }
            curves.push((format!("{nc}x{na}"), pts));
        }
        output::plot_sfd_orbit(path, &curves)?;
    }
    Ok(())
}
