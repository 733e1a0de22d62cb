//! The CSV time series: one row per sample, one column per scalar field.

use std::path::Path;

use serde::Serialize;

use super::{csv_err, io, Result};
use crate::sim::drop::Sample;

/// A row of a CSV time series: its serialised fields, then one column per thermal node.
pub trait CsvRow: Serialize {
    fn temperatures_c(&self) -> &[[f64; crate::model::flywheel::NT]; 2];
}

impl CsvRow for Sample {
    fn temperatures_c(&self) -> &[[f64; crate::model::flywheel::NT]; 2] {
        &self.temperatures_c
    }
}

impl CsvRow for crate::rig::GroundTruth {
    fn temperatures_c(&self) -> &[[f64; crate::model::flywheel::NT]; 2] {
        &self.sample.temperatures_c
    }
}

/// Flattens a serialised row into (column, text) pairs; arrays become `name_0`, `name_1`, ….
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}_{k}") };
                flatten(&name, x, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}_{i}"), x, out);
            }
        }
        serde_json::Value::Number(n) => out.push((prefix.into(), n.to_string())),
        serde_json::Value::Bool(b) => out.push((prefix.into(), b.to_string())),
        serde_json::Value::Null => out.push((prefix.into(), String::new())),
        serde_json::Value::String(s) => out.push((prefix.into(), s.clone())),
    }
}

/// The time series: the rows' named fields, then one column per thermal node
/// (`temp_top_T_s_c`, …, `temp_bottom_T_h_c`).
pub fn write_csv<R: CsvRow>(path: &Path, rows: &[R]) -> Result<()> {
    use crate::model::thermal::NODE_NAMES;
    let mut w = csv::Writer::from_path(path).map_err(csv_err(path))?;
    let mut cells = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        cells.clear();
        flatten("", &serde_json::to_value(r)?, &mut cells);
        for (side, temps) in ["top", "bottom"].iter().zip(r.temperatures_c()) {
            for (n, t) in NODE_NAMES.iter().zip(temps) {
                cells.push((format!("temp_{side}_{n}_c"), t.to_string()));
            }
        }
        if i == 0 {
            w.write_record(cells.iter().map(|c| c.0.as_str())).map_err(csv_err(path))?;
        }
        w.write_record(cells.iter().map(|c| c.1.as_str())).map_err(csv_err(path))?;
    }
    w.flush().map_err(io(path))?;
    Ok(())
}
