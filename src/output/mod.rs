//! The files a run writes: JSON documents (`pis.json`, `rig.json`, summaries), the CSV time
//! series ([`write_csv`]), the sweep's Markdown table ([`pi_table_markdown`]) and PNG plots
//! ([`plot_drop`] and the figures of the other jobs, [`plot_heat_maps`]). Text in plots uses the
//! DejaVu Sans font embedded by the `dejavu` crate, so no system fonts are needed.

use std::path::Path;

use serde::Serialize;

use crate::sim::pis::{Extras, PerformanceIndices};

mod frame;
mod heat_map;
mod linear_plots;
mod plot;
mod table;
mod time_series;

pub use frame::{plot_frame, FramePlanes};
pub use heat_map::{plot_heat_maps, HeatMap};
pub use linear_plots::{plot_campbell, plot_sensitivity, SensitivityCurve, ZONE_LIMITS_DB};
pub use plot::{
    plot_bearing_stiffness, plot_drop, plot_orbits, plot_panels, plot_series, plot_sfd_orbit, register_fonts,
    OrbitCurve, Panel, Series,
};
pub use table::{pi_table_markdown, PI_ROWS};
pub use time_series::{write_csv, CsvRow};

/// Why a result could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("writing {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("writing {path}: {source}")]
    Csv { path: String, source: csv::Error },
    #[error("serialising a result: {0}")]
    Json(#[from] serde_json::Error),
    #[error("plotting: {0}")]
    Plot(String),
    #[error("nothing to write: {0}")]
    Empty(&'static str),
}

pub type Result<T, E = OutputError> = std::result::Result<T, E>;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.display().to_string(), source }
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> OutputError + '_ {
    move |source| OutputError::Csv { path: path.display().to_string(), source }
}

/// One row of `flywheel-hil bearing`.
#[derive(Debug, Clone, Serialize)]
pub struct BearingRow {
    pub preload_n: f64,
    pub speed_rev_per_min: f64,
    pub radial_stiffness_n_per_m: f64,
    pub axial_stiffness_n_per_m: f64,
    pub contact_angle_inner_deg: f64,
    pub contact_angle_outer_deg: f64,
}

/// The `pis.json` document.
#[derive(Debug, Clone, Serialize)]
pub struct PisDocument<'a> {
    pub case: &'a str,
    pub pis: &'a PerformanceIndices,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    pub extras: &'a Extras,
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").map_err(io(path))
}
