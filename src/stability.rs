//! `myodyn stability`: the seed review's instability study ([`myodyn_stability`]) for several
//! curve families — [`study`] computes it as typed results, [`write_study`] writes the folder
//! (stability.json, unstable_fractions.csv, the simulations as CSV, SVG figures and
//! stability.html), whole or not at all.

use crate::error::{Error, Result};
use myodyn_muscle::Curves;
use myodyn_stability::pair::{grid_study, GridOutcome, GridSettings};
use myodyn_stability::simulate::{
    simulate_chain, simulate_pair, ChainSimulation, ChainTrajectory, PairSimulation, PairTrajectory,
};
use std::fmt::Write as _;
use std::path::Path;

/// What to study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudySettings {
    /// Curve families, each with its default parameters; the first one is simulated.
    pub families: Vec<String>,
    /// The grid of every family.
    pub grid: GridSettings,
    /// The seed's Figure 5.
    pub pair: PairSimulation,
    /// The seed's Figure 3 on the descending limb; the same chain at 0.85 L⁰ is the stable case.
    pub chain: ChainSimulation,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings {
            families: ["millard2012", "degroote2016", "thelen2003", "vilimek"]
                .map(String::from)
                .to_vec(),
            grid: GridSettings::default(),
            pair: PairSimulation::default(),
            chain: ChainSimulation::default(),
        }
    }
}

/// One family's grid.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyGrid {
    /// Its name.
    pub family: String,
    /// What the search found.
    pub outcome: GridOutcome,
    /// Wall time of the search (s).
    pub seconds: f64,
}

/// The whole study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOutcome {
    /// The settings it ran with.
    pub settings: StudySettings,
    /// One grid per family, in the order asked.
    pub grids: Vec<FamilyGrid>,
    /// Figure 5 perturbed towards a longer muscle 1, and towards a shorter one.
    pub pair: [PairTrajectory; 2],
    /// The chain on the descending limb (the settings' initial length) and at 0.85 L⁰.
    pub chains: [ChainTrajectory; 2],
}

/// Run the study: every family's grid, then Figure 5 and the chain with the first family.
pub fn study(settings: &StudySettings) -> Result<StudyOutcome> {
    if let Some(problem) = settings.grid.problem() {
        return Err(Error::new(format!("stability grid: {problem}")));
    }
    if settings.families.is_empty() {
        return Err(Error::new("stability: no curve family given"));
    }
    let mut families = Vec::new();
    for name in &settings.families {
        let curves = Curves::by_name(name).ok_or_else(|| {
            Error::new(format!(
                "unknown muscle family '{name}': expected millard2012, degroote2016, thelen2003, vilimek or points"
            ))
        })?;
        families.push((name.clone(), curves));
    }
    let mut grids = Vec::new();
    for (name, curves) in &families {
        let started = std::time::Instant::now();
        let outcome = grid_study(curves, &settings.grid);
        grids.push(FamilyGrid {
            family: name.clone(),
            outcome,
            seconds: started.elapsed().as_secs_f64(),
        });
    }
    let curves = &families[0].1;
    let pair = |perturbation: f64| {
        simulate_pair(
            curves,
            &PairSimulation {
                perturbation,
                ..settings.pair.clone()
            },
        )
        .map_err(|e| Error::new(format!("stability, two-muscle simulation: {e}")))
    };
    let magnitude = settings.pair.perturbation.abs();
    let pair = [pair(magnitude)?, pair(-magnitude)?];
    let chain = |initial_length: f64| {
        simulate_chain(
            curves,
            &ChainSimulation {
                initial_length,
                ..settings.chain.clone()
            },
        )
        .map_err(|e| Error::new(format!("stability, chain simulation: {e}")))
    };
    let chains = [chain(settings.chain.initial_length)?, chain(0.85)?];
    Ok(StudyOutcome {
        settings: settings.clone(),
        grids,
        pair,
        chains,
    })
}

/// The sub-range of total lengths the seed calls physiological: ±10 % of the rest length 2 L⁰.
pub const PHYSIOLOGICAL_TOTAL_LENGTH: (f64, f64) = (1.8, 2.2);

fn fractions_csv(outcome: &StudyOutcome) -> String {
    let (low, high) = PHYSIOLOGICAL_TOTAL_LENGTH;
    let mut out = String::from(
        "family,points,points_unstable,fraction_unstable,points_1.8_2.2,points_unstable_1.8_2.2,fraction_unstable_1.8_2.2,share_of_unstable_in_1.8_2.2,equilibria,equilibria_unstable\n",
    );
    for g in &outcome.grids {
        let o = &g.outcome;
        let (points, unstable) = o.count_between(low, high);
        let _ = writeln!(
            out,
            "{},{},{},{:.6},{},{},{:.6},{:.6},{},{}",
            g.family,
            o.points,
            o.points_with_unstable,
            o.unstable_fraction(),
            points,
            unstable,
            unstable as f64 / points.max(1) as f64,
            unstable as f64 / o.points_with_unstable.max(1) as f64,
            o.equilibria,
            o.unstable_equilibria
        );
    }
    out
}

/// The time the simulated l₁ first moves more than `fraction` of L⁰ from its start (s).
fn time_to_move(t: &PairTrajectory, fraction: f64) -> Option<f64> {
    let start = t.length_1[0];
    t.times
        .iter()
        .zip(&t.length_1)
        .find(|(_, l)| (**l - start).abs() > fraction)
        .map(|(t, _)| *t)
}

fn equilibrium_json(e: &myodyn_stability::pair::PairEquilibrium) -> serde_json::Value {
    serde_json::json!({
        "length_1": e.length_1,
        "length_2": e.length_2,
        "force": e.force,
        "stiffness": e.stiffness,
        "unstable": e.is_unstable(),
    })
}

fn pair_json(t: &PairTrajectory, direction: &str) -> serde_json::Value {
    let last = t.times.len() - 1;
    serde_json::json!({
        "perturbation": direction,
        "final_length_1": t.length_1[last],
        "final_force_1": t.force_1[last],
        "final_force_2": t.force_2[last],
        "time_to_move_0.01_s": time_to_move(t, 0.01),
    })
}

fn chain_json(t: &ChainTrajectory, initial_length: f64) -> serde_json::Value {
    let last = t.times.len() - 1;
    let lengths = &t.lengths[last];
    let shorter: Vec<f64> = lengths
        .iter()
        .copied()
        .filter(|l| *l < initial_length)
        .collect();
    let longer: Vec<f64> = lengths
        .iter()
        .copied()
        .filter(|l| *l >= initial_length)
        .collect();
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    serde_json::json!({
        "initial_length": initial_length,
        "initial_spread": t.spread(0),
        "final_spread": t.spread(last),
        "final_force": t.force[last],
        "final_elements_shorter": shorter.len(),
        "final_mean_length_shorter": mean(&shorter),
        "final_elements_longer": longer.len(),
        "final_mean_length_longer": mean(&longer),
    })
}

/// stability.json.
pub fn study_json(outcome: &StudyOutcome) -> serde_json::Value {
    let (low, high) = PHYSIOLOGICAL_TOTAL_LENGTH;
    let g = &outcome.settings.grid;
    let p = &outcome.settings.pair;
    let c = &outcome.settings.chain;
    let grids: Vec<serde_json::Value> = outcome
        .grids
        .iter()
        .map(|f| {
            let o = &f.outcome;
            let (points, unstable) = o.count_between(low, high);
            serde_json::json!({
                "family": f.family,
                "points": o.points,
                "points_unstable": o.points_with_unstable,
                "fraction_unstable": o.unstable_fraction(),
                "points_1.8_2.2": points,
                "points_unstable_1.8_2.2": unstable,
                "fraction_unstable_1.8_2.2": unstable as f64 / points.max(1) as f64,
                "share_of_unstable_in_1.8_2.2": unstable as f64 / o.points_with_unstable.max(1) as f64,
                "equilibria": o.equilibria,
                "equilibria_unstable": o.unstable_equilibria,
                "seconds": f.seconds,
            })
        })
        .collect();
    let start = &outcome.pair[0];
    serde_json::json!({
        "grid": {
            "total_length_min": g.total_length_min,
            "total_length_max": g.total_length_max,
            "total_lengths": g.total_lengths,
            "activations": g.activations,
            "scan_step": g.scan_step,
        },
        "families": grids,
        "pair_simulation": {
            "family": outcome.settings.families[0],
            "activation_1": p.activation_1,
            "activation_2": p.activation_2,
            "total_length": p.total_length,
            "optimal_fiber_length_m": p.optimal_fiber_length_m,
            "max_isometric_force_n": p.max_isometric_force_n,
            "max_contraction_velocity": p.max_contraction_velocity,
            "mass_kg": p.mass_kg,
            "perturbation": p.perturbation.abs(),
            "start": equilibrium_json(&start.start),
            "equilibria": start.equilibria.iter().map(equilibrium_json).collect::<Vec<_>>(),
            "runs": [pair_json(&outcome.pair[0], "lengthens muscle 1"), pair_json(&outcome.pair[1], "shortens muscle 1")],
        },
        "chain_simulation": {
            "family": outcome.settings.families[0],
            "elements": c.elements,
            "activation": c.activation,
            "non_uniformity": c.non_uniformity,
            "duration_s": c.duration_s,
            "runs": [chain_json(&outcome.chains[0], c.initial_length), chain_json(&outcome.chains[1], 0.85)],
        },
    })
}

fn pair_csv(outcome: &StudyOutcome) -> String {
    let mut out = String::from("run,time_s,length_1,length_2,force_1,force_2\n");
    let total = outcome.settings.pair.total_length;
    for (name, t) in ["lengthening_1", "shortening_1"].iter().zip(&outcome.pair) {
        for k in 0..t.times.len() {
            let _ = writeln!(
                out,
                "{name},{:?},{:?},{:?},{:?},{:?}",
                t.times[k],
                t.length_1[k],
                total - t.length_1[k],
                t.force_1[k],
                t.force_2[k]
            );
        }
    }
    out
}

fn chain_csv(t: &ChainTrajectory) -> String {
    let elements = t.lengths[0].len();
    let mut out = String::from("time_s,force");
    for e in 0..elements {
        let _ = write!(out, ",element_{}", e + 1);
    }
    out.push('\n');
    for (k, lengths) in t.lengths.iter().enumerate() {
        let _ = write!(out, "{:?},{:?}", t.times[k], t.force[k]);
        for l in lengths {
            let _ = write!(out, ",{l:?}");
        }
        out.push('\n');
    }
    out
}

/// A plain SVG frame: maps data to pixels and draws axes with ticks.
struct Canvas {
    width: f64,
    height: f64,
    margin: f64,
    x: (f64, f64),
    y: (f64, f64),
    body: String,
}

impl Canvas {
    fn new(width: f64, height: f64, x: (f64, f64), y: (f64, f64)) -> Canvas {
        Canvas {
            width,
            height,
            margin: 48.0,
            x,
            y,
            body: String::new(),
        }
    }
    fn px(&self, x: f64) -> f64 {
        self.margin + (x - self.x.0) / (self.x.1 - self.x.0) * (self.width - 1.5 * self.margin)
    }
    fn py(&self, y: f64) -> f64 {
        self.height
            - self.margin
            - (y - self.y.0) / (self.y.1 - self.y.0) * (self.height - 1.6 * self.margin)
    }
    fn axes(&mut self, title: &str, x_label: &str, y_label: &str, ticks: usize) {
        let (x0, x1, y0, y1) = (
            self.px(self.x.0),
            self.px(self.x.1),
            self.py(self.y.0),
            self.py(self.y.1),
        );
        let mut s = format!(
            r##"<rect x="{x0:.1}" y="{y1:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#444"/><text x="{:.1}" y="16" text-anchor="middle" font-size="13">{title}</text><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="11">{x_label}</text><text x="12" y="{:.1}" font-size="11" transform="rotate(-90 12 {:.1})" text-anchor="middle">{y_label}</text>"##,
            x1 - x0,
            y0 - y1,
            self.width / 2.0,
            (x0 + x1) / 2.0,
            self.height - 10.0,
            (y0 + y1) / 2.0,
            (y0 + y1) / 2.0,
        );
        for k in 0..=ticks {
            let f = k as f64 / ticks as f64;
            let (xv, yv) = (
                self.x.0 + f * (self.x.1 - self.x.0),
                self.y.0 + f * (self.y.1 - self.y.0),
            );
            let _ = write!(
                s,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="10">{}</text><text x="{:.1}" y="{:.1}" text-anchor="end" font-size="10">{}</text>"##,
                self.px(xv),
                y0 + 13.0,
                tick(xv),
                x0 - 4.0,
                self.py(yv) + 3.0,
                tick(yv)
            );
        }
        self.body.push_str(&s);
    }
    fn line(&mut self, x: &[f64], y: &[f64], color: &str, width: f64) {
        let points: Vec<String> = x
            .iter()
            .zip(y)
            .map(|(a, b)| format!("{:.1},{:.1}", self.px(*a), self.py(*b)))
            .collect();
        let _ = write!(
            self.body,
            r#"<polyline fill="none" stroke="{color}" stroke-width="{width}" points="{}"/>"#,
            points.join(" ")
        );
    }
    fn finish(self) -> String {
        format!(
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif"><rect width="100%" height="100%" fill="#fff"/>{}</svg>"##,
            self.width, self.height, self.body
        )
    }
    /// A legend entry at row `row` of the bottom-left corner.
    fn legend(&mut self, row: usize, color: &str, text: &str) {
        let y = self.py(self.y.0) - 24.0 + 14.0 * row as f64;
        let x = self.px(self.x.0) + 10.0;
        let _ = write!(
            self.body,
            r#"<line x1="{x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="2"/><text x="{:.1}" y="{y:.1}" font-size="10">{text}</text>"#,
            y - 3.0,
            x + 16.0,
            y - 3.0,
            x + 20.0
        );
    }
}

/// Panels side by side in one SVG.
fn side_by_side(panels: &[String], width: f64, height: f64) -> String {
    let mut out = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{height}" font-family="sans-serif"><rect width="100%" height="100%" fill="#fff"/>"##,
        width * panels.len() as f64
    );
    for (k, p) in panels.iter().enumerate() {
        let _ = write!(
            out,
            r#"<g transform="translate({} 0)">{p}</g>"#,
            width * k as f64
        );
    }
    out.push_str("</svg>");
    out
}

fn tick(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The seed's Figure 4: the unstable points in (a₁, a₂, L) seen obliquely, and their projection
/// on the activation plane (darker where more total lengths are unstable).
fn figure4_svg(grid: &FamilyGrid) -> String {
    let o = &grid.outcome;
    let s = &o.settings;
    let n = s.activations;
    let mut out = String::new();
    // Oblique 3-D view: a₁ to the right, a₂ up and to the right, L up.
    let (w, h) = (460.0, 420.0);
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{h}" font-family="sans-serif">"#,
        2.0 * w
    );
    let _ = write!(
        out,
        r#"<text x="{}" y="18" text-anchor="middle" font-size="13">{}: unstable equilibria, total length {}–{} L⁰ ({} of {} points, {:.2} %)</text>"#,
        w,
        grid.family,
        tick(s.total_length_min),
        tick(s.total_length_max),
        o.points_with_unstable,
        o.points,
        100.0 * o.unstable_fraction()
    );
    let project = |a1: f64, a2: f64, level: f64| {
        let x = 60.0 + 250.0 * a1 + 110.0 * a2;
        let y = 380.0 - 90.0 * a2 - 240.0 * level;
        (x, y)
    };
    let corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
    for level in [0.0, 1.0] {
        let pts: Vec<String> = corners
            .iter()
            .map(|(a, b)| {
                let (x, y) = project(*a, *b, level);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = write!(
            out,
            r##"<polygon points="{}" fill="none" stroke="#999"/>"##,
            pts.join(" ")
        );
    }
    for (a, b) in corners {
        let (x0, y0) = project(a, b, 0.0);
        let (x1, y1) = project(a, b, 1.0);
        let _ = write!(
            out,
            r##"<line x1="{x0:.1}" y1="{y0:.1}" x2="{x1:.1}" y2="{y1:.1}" stroke="#ccc"/>"##
        );
    }
    let step = (s.total_lengths / 25).max(1);
    let cell = 1.0 / (n.max(2) - 1) as f64;
    for i in (0..s.total_lengths).step_by(step) {
        let level = if s.total_lengths > 1 {
            i as f64 / (s.total_lengths - 1) as f64
        } else {
            0.0
        };
        // Runs of unstable cells along a₁ for each a₂, drawn back to front.
        for j2 in (0..n).rev() {
            let mut j1 = 0;
            while j1 < n {
                if !o.is_unstable(i, j1, j2) {
                    j1 += 1;
                    continue;
                }
                let begin = j1;
                while j1 < n && o.is_unstable(i, j1, j2) {
                    j1 += 1;
                }
                let (a, b) = (begin as f64 * cell, j1 as f64 * cell);
                let c = j2 as f64 * cell;
                let quad = [(a, c), (b, c), (b, c + cell), (a, c + cell)];
                let pts: Vec<String> = quad
                    .iter()
                    .map(|(p, q)| {
                        let (x, y) = project(*p, *q, level);
                        format!("{x:.1},{y:.1}")
                    })
                    .collect();
                let _ = write!(
                    out,
                    r##"<polygon points="{}" fill="#555" fill-opacity="0.35"/>"##,
                    pts.join(" ")
                );
            }
        }
    }
    let label = |out: &mut String, (x, y): (f64, f64), text: &str| {
        let _ = write!(
            out,
            r#"<text x="{x:.1}" y="{y:.1}" font-size="11">{text}</text>"#
        );
    };
    label(&mut out, project(0.45, -0.12, 0.0), "a₁");
    label(&mut out, project(1.05, 0.5, 0.0), "a₂");
    label(
        &mut out,
        project(-0.2, 0.0, 0.5),
        &format!(
            "L {}–{}",
            tick(s.total_length_min),
            tick(s.total_length_max)
        ),
    );
    // Projection on the activation plane.
    let (x0, y0, side) = (w + 60.0, 50.0, 320.0);
    let mut counts = vec![0usize; n * n];
    for i in 0..s.total_lengths {
        for j1 in 0..n {
            for j2 in 0..n {
                if o.is_unstable(i, j1, j2) {
                    counts[j1 * n + j2] += 1;
                }
            }
        }
    }
    let most = counts.iter().copied().max().unwrap_or(0).max(1);
    let px = side / n as f64;
    for j1 in 0..n {
        for j2 in 0..n {
            let c = counts[j1 * n + j2];
            if c > 0 {
                let shade = 0.15 + 0.85 * c as f64 / most as f64;
                let _ = write!(
                    out,
                    r##"<rect x="{:.2}" y="{:.2}" width="{px:.2}" height="{px:.2}" fill="#333" fill-opacity="{shade:.2}"/>"##,
                    x0 + j1 as f64 * px,
                    y0 + side - (j2 + 1) as f64 * px
                );
            }
        }
    }
    let _ = write!(
        out,
        r##"<rect x="{x0}" y="{y0}" width="{side}" height="{side}" fill="none" stroke="#444"/><line x1="{x0}" y1="{}" x2="{}" y2="{y0}" stroke="#888" stroke-dasharray="4 3"/><text x="{}" y="{}" text-anchor="middle" font-size="11">activation of muscle 1 (0–1)</text><text x="{}" y="{}" font-size="11" transform="rotate(-90 {} {})" text-anchor="middle">activation of muscle 2 (0–1)</text><text x="{}" y="{}" font-size="10" text-anchor="middle">projection: darker = unstable at more total lengths (at most {most})</text>"##,
        y0 + side,
        x0 + side,
        x0 + side / 2.0,
        y0 + side + 18.0,
        x0 - 10.0,
        y0 + side / 2.0,
        x0 - 10.0,
        y0 + side / 2.0,
        x0 + side / 2.0,
        y0 + side + 34.0,
    );
    out.push_str("</svg>");
    out
}

/// The seed's Figure 5: the two isometric force curves against l₁ with the equilibria, and the
/// simulated lengths and forces over time.
fn figure5_svg(outcome: &StudyOutcome, curves: &Curves) -> [String; 2] {
    let p = &outcome.settings.pair;
    let total = p.total_length;
    let xs: Vec<f64> = (0..=400)
        .map(|k| 0.55 + (total - 1.1) * k as f64 / 400.0)
        .collect();
    let f = |a: f64, l: f64| myodyn_stability::isometric_force_with_slope(curves, a, l).0;
    let f1: Vec<f64> = xs.iter().map(|l| f(p.activation_1, *l)).collect();
    let f2: Vec<f64> = xs.iter().map(|l| f(p.activation_2, total - l)).collect();
    let mut left = Canvas::new(420.0, 340.0, (xs[0], xs[400]), (0.0, 1.2));
    left.axes(
        "isometric forces (F_max) against l₁ (L⁰)",
        "l₁ (L⁰); l₂ = total − l₁",
        "force (F_max)",
        5,
    );
    left.line(&xs, &f1, "#d62728", 1.6);
    left.line(&xs, &f2, "#1f77b4", 1.6);
    for e in &outcome.pair[0].equilibria {
        let (x, y) = (left.px(e.length_1), left.py(e.force));
        let fill = if e.is_unstable() { "#fff" } else { "#000" };
        let _ = write!(
            left.body,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="4.5" fill="{fill}" stroke="#000"/>"##
        );
    }
    let _ = write!(
        left.body,
        r##"<text x="60" y="40" font-size="10" fill="#d62728">muscle 1, a = {}</text><text x="60" y="54" font-size="10" fill="#1f77b4">muscle 2, a = {}</text><text x="60" y="68" font-size="10">○ unstable, ● stable equilibrium</text>"##,
        p.activation_1, p.activation_2
    );
    let duration = *outcome.pair[0].times.last().unwrap_or(&1.0);
    let span = |values: &mut dyn Iterator<Item = f64>| {
        let (low, high) = values.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let pad = 0.08 * (high - low).max(1e-6);
        (low - pad, high + pad)
    };
    let mut force = Canvas::new(
        420.0,
        300.0,
        (0.0, duration),
        span(&mut outcome.pair.iter().flat_map(|t| t.force_1.iter().copied())),
    );
    force.axes(
        &format!("force after a {} L⁰ perturbation", p.perturbation.abs()),
        "time (s)",
        "F₁ = F₂ at rest (F_max)",
        4,
    );
    let mut length = Canvas::new(
        420.0,
        300.0,
        (0.0, duration),
        span(&mut outcome.pair.iter().flat_map(|t| t.length_1.iter().copied())),
    );
    length.axes("length of muscle 1", "time (s)", "l₁ (L⁰)", 4);
    for (t, (color, label)) in outcome.pair.iter().zip([
        ("#d62728", "towards a longer muscle 1"),
        ("#1f77b4", "towards a shorter muscle 1"),
    ]) {
        force.line(&t.times, &t.force_1, color, 1.6);
        length.line(&t.times, &t.length_1, color, 1.6);
        let row = if color == "#d62728" { 0 } else { 1 };
        force.legend(row, color, label);
    }
    [
        left.finish(),
        side_by_side(&[force.finish(), length.finish()], 420.0, 300.0),
    ]
}

/// The seed's Figure 3: every element's length over time, for both chains.
fn figure3_svg(outcome: &StudyOutcome) -> Vec<String> {
    // Both chains share the simulation settings; each gets its own length axis.
    let mut panels = Vec::new();
    for (t, initial) in outcome
        .chains
        .iter()
        .zip([outcome.settings.chain.initial_length, 0.85])
    {
        let all = t.lengths.iter().flatten().copied();
        let (low, high) = all.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let pad = 0.05 * (high - low).max(1e-6);
        let mut c = Canvas::new(
            420.0,
            300.0,
            (0.0, *t.times.last().unwrap_or(&1.0)),
            (low - pad, high + pad),
        );
        c.axes(
            &format!("{} elements from {initial} L⁰", t.lengths[0].len()),
            "time (s)",
            "element length (L⁰)",
            4,
        );
        for e in 0..t.lengths[0].len() {
            let y: Vec<f64> = t.lengths.iter().map(|l| l[e]).collect();
            c.line(&t.times, &y, "#1f77b4", 0.6);
        }
        panels.push(c.finish());
    }
    panels
}

fn html(
    outcome: &StudyOutcome,
    figure4: &[(String, String)],
    figure5: &[String; 2],
    figure3: &[String],
) -> String {
    let figure5 = figure5.join("");
    let figure3 = figure3.join("");
    let (low, high) = PHYSIOLOGICAL_TOTAL_LENGTH;
    let mut rows = String::new();
    for g in &outcome.grids {
        let o = &g.outcome;
        let (points, unstable) = o.count_between(low, high);
        let _ = write!(
            rows,
            "<tr><td>{}</td><td>{}</td><td>{} ({:.2} %)</td><td>{} of {} ({:.2} %)</td><td>{:.1} %</td><td>{:.2} s</td></tr>",
            g.family,
            o.points,
            o.points_with_unstable,
            100.0 * o.unstable_fraction(),
            unstable,
            points,
            100.0 * unstable as f64 / points.max(1) as f64,
            100.0 * unstable as f64 / o.points_with_unstable.max(1) as f64,
            g.seconds
        );
    }
    let p = &outcome.pair[0];
    let runs: Vec<String> = outcome
        .pair
        .iter()
        .zip(["lengthening muscle 1", "shortening muscle 1"])
        .map(|(t, d)| {
            let last = t.times.len() - 1;
            format!(
                "<li>{d}: settles at {:.4} F_max (l₁ = {:.4} L⁰); moves 0.01 L⁰ after {} s</li>",
                t.force_1[last],
                t.length_1[last],
                time_to_move(t, 0.01).map_or("—".into(), |v| format!("{v:.2}"))
            )
        })
        .collect();
    let figures4: String = figure4
        .iter()
        .map(|(f, svg)| format!("<h3>{f}</h3>{svg}"))
        .collect();
    format!(
        r#"<!DOCTYPE html><html><head><meta charset="utf-8"><title>myodyn stability study</title><style>body{{font-family:sans-serif;margin:2em;max-width:1000px}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 8px}}</style></head><body>
<h1>Numerical instability of Hill-type muscles</h1>
<p>Two muscles with the same curves pull on a point mass; total length from {} to {} L⁰ ({} lengths), each activation over {} levels in [0, 1]; every equilibrium found with scan step {} L⁰. A point counts as unstable when one of its equilibria has negative effective stiffness (seed review, Figure 4).</p>
<table><tr><th>family</th><th>points</th><th>points with an unstable equilibrium</th><th>within {low}–{high} L⁰</th><th>share of the unstable points within {low}–{high} L⁰</th><th>time</th></tr>{rows}</table>
{figures4}
<h2>Two muscles and a mass (seed Figure 5, {})</h2>
<p>Activations {} and {}, total {} L⁰: unstable equilibrium at l₁ = {:.4}, l₂ = {:.4} L⁰, force {:.4} F_max, effective stiffness {:.4} F_max/L⁰; perturbed by {} L⁰:</p><ul>{}</ul>
{figure5}
<h2>A chain of elements in series (seed Figure 3)</h2>
{figure3}
</body></html>"#,
        outcome.settings.grid.total_length_min,
        outcome.settings.grid.total_length_max,
        outcome.settings.grid.total_lengths,
        outcome.settings.grid.activations,
        outcome.settings.grid.scan_step,
        outcome.settings.families[0],
        outcome.settings.pair.activation_1,
        outcome.settings.pair.activation_2,
        outcome.settings.pair.total_length,
        p.start.length_1,
        p.start.length_2,
        p.start.force,
        p.start.stiffness,
        outcome.settings.pair.perturbation.abs(),
        runs.join("")
    )
}

/// Write the study into folder `dir` (created; files replaced one by one, each atomically, only
/// after everything has been computed). Returns the summary `myodyn stability` prints.
pub fn write_study(dir: &Path, outcome: &StudyOutcome) -> Result<String> {
    let curves = Curves::by_name(&outcome.settings.families[0]).expect("validated by study");
    let figure4: Vec<(String, String)> = outcome
        .grids
        .iter()
        .map(|g| (g.family.clone(), figure4_svg(g)))
        .collect();
    let figure5 = figure5_svg(outcome, &curves);
    let figure3 = figure3_svg(outcome);
    let json = serde_json::to_string_pretty(&study_json(outcome))
        .map_err(|e| Error::new(format!("stability.json: {e}")))?;
    let mut files: Vec<(String, String)> = vec![
        ("stability.json".into(), json),
        ("unstable_fractions.csv".into(), fractions_csv(outcome)),
        ("pair_simulation.csv".into(), pair_csv(outcome)),
        ("chain_descending.csv".into(), chain_csv(&outcome.chains[0])),
        ("chain_ascending.csv".into(), chain_csv(&outcome.chains[1])),
        ("figure5_equilibria.svg".into(), figure5[0].clone()),
        ("figure5_simulation.svg".into(), figure5[1].clone()),
        ("figure3_chain_descending.svg".into(), figure3[0].clone()),
        ("figure3_chain_ascending.svg".into(), figure3[1].clone()),
    ];
    for (family, svg) in &figure4 {
        files.push((format!("figure4_{family}.svg"), svg.clone()));
    }
    files.push((
        "stability.html".into(),
        html(outcome, &figure4, &figure5, &figure3),
    ));
    for (name, text) in &files {
        myodyn_io::write_atomic(&dir.join(name), text.as_bytes())?;
    }
    let mut summary = format!("wrote {} ({} files)\n", dir.display(), files.len());
    let (low, high) = PHYSIOLOGICAL_TOTAL_LENGTH;
    for g in &outcome.grids {
        let o = &g.outcome;
        let _ = writeln!(
            summary,
            "  {:<13} {:>7} of {} points unstable ({:.2} %), {:.2} % within {low}–{high} L⁰, {:.2} s",
            g.family,
            o.points_with_unstable,
            o.points,
            100.0 * o.unstable_fraction(),
            100.0 * o.unstable_fraction_between(low, high),
            g.seconds
        );
    }
    let p = &outcome.pair[0];
    let last = p.times.len() - 1;
    let _ = writeln!(
        summary,
        "  two muscles: unstable equilibrium {:.4} F_max, stiffness {:.4} F_max/L⁰; settles at {:.4} F_max",
        p.start.force, p.start.stiffness, p.force_1[last]
    );
    Ok(summary)
}
