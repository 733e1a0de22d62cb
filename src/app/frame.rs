//! `flywheel-hil frame`: the picture of the rig's frame, planes and signs, drawn from the
//! description the rig would give.

use std::path::Path;

use anyhow::Result;

use super::RigSource;
use crate::config;
use crate::output::{plot_frame, FramePlanes};
use crate::transport::service::describe;

/// Draws the frame of the rig `src` configures into `out` (PNG).
pub fn frame_job(src: &RigSource, out: &Path) -> Result<()> {
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let d = describe("frame", "reference", &params, &cfg);
    let axis = |name: &str| d.axes.iter().find(|a| a.name == name).expect("every axis is described");
    let planes = FramePlanes {
        magnetic_bearing_z_m: [axis("top_x").plane_z_m, axis("bottom_x").plane_z_m],
        catcher_z_m: [d.catcher_plane_z_m[0], d.catcher_plane_z_m[1]],
        radial_gain_n_per_a: axis("top_x").current_gain_n_per_a,
        axial_gain_n_per_a: axis("axial").current_gain_n_per_a,
        weight_n: d.weight_n,
    };
    plot_frame(out, &planes)?;
    out!("frame: {}", out.display());
    Ok(())
}
