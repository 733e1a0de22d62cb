//! The rig's frame as a picture: the rotor along Z with the planes of the magnetic bearings, their
//! probes and the catcher bearings, the axes, and which way a positive control current pushes —
//! drawn from the rig's own description, so the picture and `describe` cannot disagree.

use std::path::Path;

use plotters::prelude::*;

use super::plot::{err, register_fonts};
use super::Result;

/// What the picture shows, in metres along Z from the rotor's mass centre (+Z down).
#[derive(Debug, Clone, Copy)]
pub struct FramePlanes {
    /// The magnetic bearings' (and their probes') planes, top and bottom.
    pub magnetic_bearing_z_m: [f64; 2],
    /// The catcher bearings' planes, top and bottom.
    pub catcher_z_m: [f64; 2],
    /// Radial actuator gain at the bias [N/A], axial, and the weight [N].
    pub radial_gain_n_per_a: f64,
    pub axial_gain_n_per_a: f64,
    pub weight_n: f64,
}

/// Draws the frame to a PNG of 1000 × 1060 pixels.
pub fn plot_frame(path: &Path, f: &FramePlanes) -> Result<()> {
    register_fonts();
    let root = BitMapBackend::new(path, (1000, 1060)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let font = |size: i32| ("sans-serif", size).into_font().color(&BLACK);
    let extent = f.catcher_z_m[0].abs().max(f.catcher_z_m[1].abs()) * 1.25;
    let (cx, z0, scale) = (250_i32, 500_i32, 340.0 / extent);
    let zpx = |z: f64| z0 + (z * scale).round() as i32;
    root.draw(&Text::new(
        "The frame, the planes and the signs (drawn from the rig's describe)",
        (20, 20),
        font(22),
    ))
    .map_err(err)?;
    // The rotor: a shaft along Z.
    root.draw(&Rectangle::new([(cx - 14, zpx(-extent)), (cx + 14, zpx(extent))], BLUE.mix(0.25).filled()))
        .map_err(err)?;
    let mm = |z: f64| format!("{:+.0} mm", z * 1e3);
    let planes = [
        (f.magnetic_bearing_z_m[0], "top magnetic bearing; probes top_x, top_y", RED),
        (f.catcher_z_m[0], "top catcher bearing", BLACK),
        (0.0, "rotor mass centre (origin); the axial axis is Z", BLUE),
        (f.magnetic_bearing_z_m[1], "bottom magnetic bearing; probes bottom_x, bottom_y", RED),
        (f.catcher_z_m[1], "bottom catcher bearing, and the axial stop", BLACK),
    ];
    for (z, what, colour) in planes {
        let y = zpx(z);
        root.draw(&PathElement::new(vec![(cx - 120, y), (cx + 120, y)], colour.stroke_width(2)))
            .map_err(err)?;
        root.draw(&Text::new(format!("z = {}  {what}", mm(z)), (cx + 130, y - 8), font(15))).map_err(err)?;
    }
    // The top bearing's coil pair and the sign of a positive control current.
    let y = zpx(f.magnetic_bearing_z_m[0]);
    for (x, label) in [(cx - 90, "− coil: bias − i_c"), (cx + 40, "+ coil: bias + i_c")] {
        root.draw(&Rectangle::new([(x, y - 40), (x + 50, y - 12)], RED.mix(0.6).filled())).map_err(err)?;
        root.draw(&Text::new(label, (x - 20, y - 62), font(13))).map_err(err)?;
    }
    let arrow = |from: (i32, i32), to: (i32, i32), colour: RGBColor| -> Result<()> {
        root.draw(&PathElement::new(vec![from, to], colour.stroke_width(3))).map_err(err)?;
        let (dx, dy) = ((to.0 - from.0).signum(), (to.1 - from.1).signum());
        let head = if dx != 0 {
            vec![(to.0 - 10 * dx, to.1 - 6), to, (to.0 - 10 * dx, to.1 + 6)]
        } else {
            vec![(to.0 - 6, to.1 - 10 * dy), to, (to.0 + 6, to.1 - 10 * dy)]
        };
        root.draw(&PathElement::new(head, colour.stroke_width(3))).map_err(err)
    };
    arrow((cx + 20, y + 22), (cx + 110, y + 22), RED)?;
    root.draw(&Text::new("i_c > 0 pushes the rotor toward +X (+Y alike)", (cx - 60, y + 32), font(14)))
        .map_err(err)?;
    // The axes.
    let (ox, oy) = (60, 900);
    arrow((ox, oy), (ox + 90, oy), BLACK)?;
    arrow((ox, oy), (ox, oy + 90), BLACK)?;
    root.draw(&Text::new("+X", (ox + 96, oy - 8), font(16))).map_err(err)?;
    root.draw(&Text::new("+Z: down, with gravity", (ox - 30, oy + 98), font(16))).map_err(err)?;
    root.draw(&Circle::new((ox, oy), 9, BLACK.stroke_width(2))).map_err(err)?;
    root.draw(&Text::new("+Y into the page; spin positive about +Z", (ox + 130, oy - 8), font(14)))
        .map_err(err)?;
    // The numbers a controller designs with.
    let notes = [
        format!(
            "Probes read offset + sensitivity × displacement, positive toward +X, +Y, +Z. Radial k_i = {:.1} N/A.",
            f.radial_gain_n_per_a
        ),
        format!(
            "Axial: the + coil is on the +Z side; the weight {:.0} N takes i_c = −W / k_i = {:.3} A (k_i = {:.1} N/A).",
            f.weight_n,
            -f.weight_n / f.axial_gain_n_per_a,
            f.axial_gain_n_per_a
        ),
    ];
    for (k, n) in notes.iter().enumerate() {
        root.draw(&Text::new(n.as_str(), (200, 960 + 26 * k as i32), font(14))).map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}
