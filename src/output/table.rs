//! The sweep's Markdown table of performance indices.

use crate::sim::pis::PerformanceIndices;

/// The PI rows of the paper's tables: JSON key and row label.
pub const PI_ROWS: [(&str, &str); 14] = [
    ("peak_normal_force_n", "(1) Peak normal force (N)"),
    ("peak_impulse_n_s", "(2) Peak impulse (N s)"),
    ("min_mb_air_gap_mm", "(3) Min. air gap at MBs (mm)"),
    ("final_whirl_rev_per_min", "(4) Final whirl rate (rev/min)"),
    ("max_drag_power_w", "(5) Max. power loss, drag (W)"),
    ("max_rub_power_w", "(6) Max. power loss, rub (W)"),
    ("max_total_power_w", "(7) Max. total power loss (W)"),
    ("drag_heat_j", "(8) Max. heat energy, drag (J)"),
    ("rub_heat_j", "(9) Max. heat energy, rub (J)"),
    ("total_heat_j", "(10) Max. total heat energy (J)"),
    ("dt_inner_race_c", "(11) Thermal growth ΔT_i (°C)"),
    ("dt_inner_lubricant_c", "(12) Thermal growth ΔT_Li (°C)"),
    ("dt_ball_c", "(13) Thermal growth ΔT_b (°C)"),
    ("dt_outer_lubricant_c", "(14) Thermal growth ΔT_Le (°C)"),
];

/// A Markdown table in the paper's layout: PI rows, case columns.
pub fn pi_table_markdown(cases: &[(String, PerformanceIndices)]) -> String {
    let mut out = String::from("| PI |");
    for (name, _) in cases {
        out.push_str(&format!(" {name} |"));
    }
    out.push_str("\n|---|");
    for _ in cases {
        out.push_str("---:|");
    }
    out.push('\n');
    for (key, label) in PI_ROWS {
        out.push_str(&format!("| {label} |"));
        for (_, pis) in cases {
            let v = serde_json::to_value(pis).ok().and_then(|j| j.get(key).and_then(|x| x.as_f64()));
            match v {
                Some(x) => out.push_str(&format!(" {} |", format_pi(x))),
                None => out.push_str(" – |"),
            }
        }
        out.push('\n');
    }
    out
}

fn format_pi(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.1}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.4}")
    }
}
