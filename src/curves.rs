//! `myodyn curves`: the normalised curves of a muscle family as a CSV people can plot.

use crate::error::{Error, Result};
use myodyn_io::write_atomic;
use myodyn_muscle::Curves;
use std::fmt::Write as _;
use std::path::Path;

/// The curves as CSV text with columns `curve,x,y`.
pub fn curves_csv(family: &str, points: usize) -> Result<String> {
    let curves = Curves::by_name(family).ok_or_else(|| {
        Error::new(format!(
            "unknown muscle family '{family}': expected vilimek, thelen2003, degroote2016, millard2012 (OpenSim's defaults) or points (CEINMS's default curves)"
        ))
    })?;
    if points < 2 {
        return Err(Error::new(format!(
            "--points {points}: at least 2 points per curve"
        )));
    }
    let grid = |low: f64, high: f64| {
        (0..points).map(move |i| low + (high - low) * i as f64 / (points - 1) as f64)
    };
    let mut out = String::from("curve,x,y\n");
    let mut row = |name: &str, x: f64, y: f64| {
        let _ = writeln!(out, "{name},{x:?},{y:?}");
    };
    for x in grid(0.4, 1.8) {
        row("active_force_length", x, curves.active_force_length(x));
    }
    for x in grid(0.4, 1.8) {
        row("passive_force_length", x, curves.passive_force_length(x));
    }
    for x in grid(-1.0, 1.0) {
        row("force_velocity", x, curves.force_velocity(x, 1.0));
    }
    if curves.tendon_force_length(1.0).is_some() {
        for x in grid(1.0, 1.06) {
            row(
                "tendon_force_length",
                x,
                curves.tendon_force_length(x).expect("has a tendon curve"),
            );
        }
    }
    Ok(out)
}

/// Write [`curves_csv`] to `output`; returns the line `myodyn curves` prints.
pub fn write_curves(family: &str, points: usize, output: &Path) -> Result<String> {
    let text = curves_csv(family, points)?;
    write_atomic(output, text.as_bytes())?;
    Ok(format!(
        "wrote {} ({family} curves, {points} points each)\n",
        output.display()
    ))
}
