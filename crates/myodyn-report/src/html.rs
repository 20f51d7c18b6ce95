//! The comparison report: one self-contained HTML file (inline CSS and SVG, no scripts, no
//! network) that a biomechanist opens after a run.

use crate::{show, Agreement};
use rayon::prelude::*;
use std::fmt::Write as _;

/// A named time series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Its legend.
    pub label: String,
    /// Times (s).
    pub time: Vec<f64>,
    /// Values, one per time.
    pub values: Vec<f64>,
}

/// Model against inverse dynamics for one degree of freedom of one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct DofComparison {
    /// The degree of freedom.
    pub dof: String,
    /// Times (s).
    pub time: Vec<f64>,
    /// The model's moment (N·m).
    pub model: Vec<f64>,
    /// The inverse-dynamics moment (N·m).
    pub inverse_dynamics: Vec<f64>,
    /// Their agreement.
    pub agreement: Agreement,
    /// The agreement with the cycles flagged by `[cycles]` left out, when cycles were assessed.
    pub without_flagged_cycles: Option<Agreement>,
}

/// One cycle of a trial segmented by `[cycles]`; `flag` is empty, "outlier", "duration" or
/// "swing_moment".
#[derive(Debug, Clone, PartialEq)]
pub struct CycleRow {
    /// Start (s).
    pub start_s: f64,
    /// End (s).
    pub end_s: f64,
    /// Why it is flagged ("" if not).
    pub flag: String,
}

impl DofComparison {
    /// The time shift (s) of the model against inverse dynamics: the lag within ±0.5 s (and a
    /// quarter of the trial) that maximises their correlation; positive when the model is late.
    /// Cyclic movements have many similar peaks, so the lag of the whole series is what tells
    /// a delay.
    pub fn time_shift(&self) -> f64 {
        let n = self.time.len();
        if n < 4 {
            return 0.0;
        }
        let step = (self.time[n - 1] - self.time[0]) / (n - 1) as f64;
        let max_lag = ((0.5 / step).round() as usize).min(n / 4);
        let correlation = |lag: isize| -> f64 {
            let pairs: Vec<(f64, f64)> = (0..n as isize)
                .filter_map(|i| {
                    let j = i + lag;
                    (j >= 0 && (j as usize) < n)
                        .then(|| (self.inverse_dynamics[i as usize], self.model[j as usize]))
                })
                .collect();
            let m = pairs.len() as f64;
            let (ma, mb) = pairs
                .iter()
                .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / m, b + y / m));
            let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
            for (x, y) in &pairs {
                sab += (x - ma) * (y - mb);
                saa += (x - ma).powi(2);
                sbb += (y - mb).powi(2);
            }
            if saa > 0.0 && sbb > 0.0 {
                sab / (saa * sbb).sqrt()
            } else {
                f64::NEG_INFINITY
            }
        };
        let best = (-(max_lag as isize)..=max_lag as isize)
            .map(|l| (l, correlation(l)))
            .fold(
                (0isize, f64::NEG_INFINITY),
                |b, x| if x.1 > b.1 { x } else { b },
            );
        best.0 as f64 * step
    }
}

/// One EMG channel of the signal-quality table: its label, (column, value) cells, and whether
/// it needs attention.
pub type QualityRow = (String, Vec<(String, String)>, bool);

#[derive(Debug, Clone, PartialEq)]
/// One trial's part of the report.
pub struct TrialSection {
    /// The trial.
    pub name: String,
    /// "calibration", "validation" or none.
    pub role: Option<String>,
    /// Model against inverse dynamics per dof.
    pub dofs: Vec<DofComparison>,
    /// Excitations per muscle.
    pub excitations: Vec<Series>,
    /// Activations per muscle.
    pub activations: Vec<Series>,
    /// Forces per muscle (N).
    pub forces: Vec<Series>,
    /// Static optimisation: reserve moment per dof over time, and how many frames the solver
    /// did not report as exactly solved.
    pub reserves: Vec<Series>,
    /// Static optimisation: frames solved only to reduced tolerances.
    pub frames_not_solved: Option<u64>,
    /// The trial's cycles (`[cycles]`), empty without them.
    pub cycles: Vec<CycleRow>,
    /// Per muscle: (flag, frames) pairs with a non-zero count.
    pub flags: Vec<(String, Vec<(String, u64)>)>,
    /// Signal quality of the raw EMG channels.
    pub quality: Vec<QualityRow>,
    /// The muscles' joint stiffness K per dof over time (N·m/rad); empty for runs before it.
    pub joint_stiffness: Vec<Series>,
    /// Per dof: a line on its stiffness (negative frames, unstable antagonist pairs).
    pub stiffness_notes: Vec<String>,
    /// Where the moment-arm slopes of the stiffness came from.
    pub moment_arm_slopes: Option<String>,
    /// What the run warned about for this trial (also printed on the terminal).
    pub warnings: Vec<String>,
    /// Static optimisation with EMG: each muscle's activation against its EMG's on/off timing.
    pub emg_comparison: Vec<EmgComparisonRow>,
    /// The fraction of its range above its minimum at which a muscle counts as "on".
    pub emg_on_threshold: Option<f64>,
    /// Per dof, every antagonist pair's mean co-contraction index, highest first.
    pub co_contraction_pairs: Vec<PairRow>,
}

/// One muscle's static-optimisation activation against its EMG.
#[derive(Debug, Clone, PartialEq)]
pub struct EmgComparisonRow {
    /// The muscle.
    pub muscle: String,
    /// Share of the frames its EMG is on.
    pub emg_on_fraction: f64,
    /// Share of the frames its activation is on.
    pub activation_on_fraction: f64,
    /// Share of the frames both are on or both off.
    pub on_off_agreement: f64,
    /// Pearson r of activation and EMG excitation.
    pub pearson_r: Option<f64>,
}

/// One antagonist pair's mean co-contraction index about one dof.
#[derive(Debug, Clone, PartialEq)]
pub struct PairRow {
    /// The degree of freedom.
    pub dof: String,
    /// The muscle with the positive moment arm.
    pub agonist: String,
    /// The muscle with the negative moment arm.
    pub antagonist: String,
    /// Mean of 2·min/(sum) of their moments over the frames.
    pub mean_index: f64,
}

#[derive(Debug, Clone, PartialEq)]
/// One calibrated parameter.
pub struct ParameterRow {
    /// Its label.
    pub name: String,
    /// Its initial value.
    pub initial: f64,
    /// Its calibrated value.
    pub calibrated: f64,
    /// Its lower bound.
    pub lower: f64,
    /// Its upper bound.
    pub upper: f64,
    /// It ended on a bound.
    pub at_bound: bool,
    /// Its 95 % confidence half-width.
    pub ci95: f64,
    /// Why the value should not be read as the truth: at bound, not identifiable, poorly
    /// determined.
    pub flags: Vec<String>,
}

/// The parameter's flags as one cell (files written before flags existed: at bound only).
fn flags_text(p: &ParameterRow) -> String {
    if p.flags.is_empty() && p.at_bound {
        "at bound".to_string()
    } else {
        p.flags.join(", ")
    }
}

#[derive(Debug, Clone, PartialEq)]
/// The calibration part of the report.
pub struct CalibrationSection {
    /// The calibration trials.
    pub trials: Vec<String>,
    /// Every estimate.
    pub parameters: Vec<ParameterRow>,
    /// What to know before reading the estimates.
    pub warnings: Vec<String>,
    /// Condition number of JᵀJ.
    pub condition_number: f64,
    /// AIC of the fit.
    pub aic: f64,
    /// BIC of the fit.
    pub bic: f64,
    /// The best objective.
    pub objective: f64,
    /// The moment term of the objective (without the fibre-length penalty and the prior).
    pub moment_term: Option<f64>,
    /// The subject as given.
    pub objective_initial: f64,
    /// Best objective per generation.
    pub history: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
/// A run's report: rendered by [`render`] into one self-contained HTML page.
pub struct Report {
    /// Its title.
    pub title: String,
    /// Its subtitle.
    pub subtitle: String,
    /// One section per trial.
    pub trials: Vec<TrialSection>,
    /// The calibration, if the run was one.
    pub calibration: Option<CalibrationSection>,
    /// What the subject's model departs from (e.g. an OpenSim curve it approximates), per muscle.
    pub model_notes: Vec<String>,
    /// The run's settings, (setting, value).
    pub settings: Vec<(String, String)>,
    /// The run's mode (emg_driven, static_optimization, emg_assisted); the layout follows it.
    pub mode: String,
}

/// A page's start: the document head with the shared style, the title, the subtitle and the
/// Settings table (left out when there are none). Every page of the report crate and the study
/// page begin so.
pub fn page_head(title: &str, subtitle: &str, settings: &[(String, String)]) -> String {
    let mut out = String::new();
    let _ = write!(out, "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/><title>{}</title><style>{STYLE}</style></head><body>", escape(title));
    let _ = write!(
        out,
        "<h1>{}</h1><p class=\"subtitle\">{}</p>",
        escape(title),
        escape(subtitle)
    );
    if !settings.is_empty() {
        out.push_str("<h2>Settings</h2><table class=\"settings\"><tbody>");
        for (k, v) in settings {
            let _ = write!(
                out,
                "<tr><td class=\"text\">{}</td><td class=\"text\">{}</td></tr>",
                escape(k),
                escape(v)
            );
        }
        out.push_str("</tbody></table>");
    }
    out
}

/// Text made safe inside HTML elements and attributes.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const COLORS: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// The colour of series `k` of `n`: the ten-colour palette while it lasts, then hues spread
/// evenly around the wheel at two lightnesses, so that no two series of a plot share one.
fn series_color(k: usize, n: usize) -> String {
    if n <= COLORS.len() {
        return COLORS[k].to_string();
    }
    let hue = 360.0 * k as f64 / n as f64;
    let lightness = [38, 55][k % 2];
    format!("hsl({hue:.0},70%,{lightness}%)")
}

/// Round axis steps: 1, 2 or 5 × 10ⁿ.
fn nice_ticks(low: f64, high: f64, count: usize) -> Vec<f64> {
    let span = (high - low).max(1e-12);
    let raw = span / count as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (low / step).ceil() * step;
    (0..)
        .map(|k| first + k as f64 * step)
        .take_while(|v| *v <= high + 1e-9 * span)
        .collect()
}

/// The labels of one axis's ticks, all in one format: fixed decimals enough for the step (so
/// that 0.005, 0.01, 0.015 read alike), or, where the values are large or tiny, one exponent
/// for the whole axis ("×10³" written as e3 on every tick).
fn tick_labels(ticks: &[f64]) -> Vec<String> {
    let step = ticks
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(f64::INFINITY, f64::min);
    let largest = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(step.is_finite() && step > 0.0) {
        return ticks.iter().map(|v| format!("{v}")).collect();
    }
    if !(1e-3..1e5).contains(&largest) {
        let exponent = largest.log10().floor() as i32;
        let scale = 10f64.powi(exponent);
        let decimals = ((-(step / scale).log10()).ceil().max(0.0) as usize).min(6);
        return ticks
            .iter()
            .map(|v| {
                if *v == 0.0 {
                    "0".into()
                } else {
                    format!("{:.decimals$}e{exponent}", v / scale)
                }
            })
            .collect();
    }
    let decimals = ((-step.log10()).ceil().max(0.0) as usize).min(6);
    ticks
        .iter()
        .map(|v| {
            let text = format!("{v:.decimals$}");
            // "-0" and "-0.00" are 0.
            if text
                .trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                "0".into()
            } else {
                text
            }
        })
        .collect()
}

/// Keep at most `limit` points by taking every k-th (plots only; numbers come from the data).
fn thin(x: &[f64], y: &[f64], limit: usize) -> Vec<(f64, f64)> {
    let step = x.len().div_ceil(limit).max(1);
    x.iter()
        .zip(y)
        .step_by(step)
        .map(|(a, b)| (*a, *b))
        .collect()
}

/// Plot points `x,y x,y …` with one decimal each: [`push_tenths`], without a string per point.
fn points(out: &mut String, xy: impl Iterator<Item = (f64, f64)>) {
    for (k, (x, y)) in xy.enumerate() {
        if k > 0 {
            out.push(' ');
        }
        push_tenths(out, x);
        out.push(',');
        push_tenths(out, y);
    }
}

/// A pixel coordinate to one decimal (the integer of tenths, rounded half away from zero):
/// what `{:.1}` writes but for ties, at integer-formatting speed — the reports' polylines hold
/// tens of thousands of coordinates. Beyond ±10^14 (never a pixel) or NaN: `{:.1}` itself.
fn push_tenths(out: &mut String, value: f64) {
    let tenths = (value * 10.0).round();
    if tenths.is_nan() || tenths.abs() >= 1e15 {
        let _ = write!(out, "{value:.1}");
        return;
    }
    let tenths = tenths as i64;
    if tenths < 0 {
        out.push('-');
    }
    let magnitude = tenths.unsigned_abs();
    let _ = write!(out, "{}.{}", magnitude / 10, magnitude % 10);
}

struct Frame {
    width: f64,
    height: f64,
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.left
            + (x - self.x.0) / (self.x.1 - self.x.0).max(1e-300)
                * (self.width - self.left - self.right)
    }
    fn py(&self, y: f64) -> f64 {
        self.height
            - self.bottom
            - (y - self.y.0) / (self.y.1 - self.y.0).max(1e-300)
                * (self.height - self.top - self.bottom)
    }

    fn axes(&self, out: &mut String, title: &str, x_label: &str, y_label: &str) {
        let _ = write!(
            out,
            r#"<svg class="plot" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" aria-label="{t}">"#,
            w = self.width,
            h = self.height,
            t = escape(title)
        );
        let _ = write!(
            out,
            r#"<text x="{}" y="16" class="title">{}</text>"#,
            self.left,
            escape(title)
        );
        let x_ticks = nice_ticks(self.x.0, self.x.1, 6);
        for (t, label) in x_ticks.iter().zip(tick_labels(&x_ticks)) {
            let x = self.px(*t);
            let _ = write!(
                out,
                r#"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" class="grid"/><text x="{x:.1}" y="{:.1}" class="tick" text-anchor="middle">{}</text>"#,
                self.top,
                self.height - self.bottom,
                self.height - self.bottom + 14.0,
                label
            );
        }
        let y_ticks = nice_ticks(self.y.0, self.y.1, 5);
        for (t, label) in y_ticks.iter().zip(tick_labels(&y_ticks)) {
            let y = self.py(*t);
            let _ = write!(
                out,
                r#"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" class="grid"/><text x="{:.1}" y="{:.1}" class="tick" text-anchor="end">{}</text>"#,
                self.left,
                self.width - self.right,
                self.left - 4.0,
                y + 4.0,
                label
            );
        }
        let _ = write!(
            out,
            r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" class="frame"/>"#,
            self.left,
            self.top,
            self.width - self.left - self.right,
            self.height - self.top - self.bottom
        );
        let _ = write!(
            out,
            r#"<text x="{:.1}" y="{:.1}" class="label" text-anchor="middle">{}</text>"#,
            self.left + (self.width - self.left - self.right) / 2.0,
            self.height - 4.0,
            escape(x_label)
        );
        let _ = write!(
            out,
            r#"<text x="12" y="{:.1}" class="label" text-anchor="middle" transform="rotate(-90 12 {:.1})">{}</text>"#,
            self.top + (self.height - self.top - self.bottom) / 2.0,
            self.top + (self.height - self.top - self.bottom) / 2.0,
            escape(y_label)
        );
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Lines over time with a legend.
pub fn line_plot(title: &str, y_label: &str, series: &[(&str, &[f64], &[f64])]) -> String {
    line_plot_with_spans(title, y_label, series, &[])
}

/// Lines over time with shaded time spans (e.g. flagged cycles) behind them.
pub fn line_plot_with_spans(
    title: &str,
    y_label: &str,
    series: &[(&str, &[f64], &[f64])],
    spans: &[(f64, f64)],
) -> String {
    sized_line_plot(
        title,
        y_label,
        series,
        spans,
        &Panel {
            plot_width: 490.0,
            min_height: 260.0,
            y_range: None,
            span_fill: FLAGGED_FILL,
        },
    )
}

/// The size and scale of a plot panel.
#[derive(Debug, Clone, Copy)]
pub struct Panel {
    /// Width of the plot area (px); the legend goes beside it.
    pub plot_width: f64,
    /// Least height (px).
    pub min_height: f64,
    /// A fixed y range, for panels compared on one scale.
    pub y_range: Option<(f64, f64)>,
    /// The colour of the shaded spans.
    pub span_fill: &'static str,
}

/// Flagged cycles: a light red behind the lines.
const FLAGGED_FILL: &str = "#f4c7c3";
/// EMG "on": a light green.
const EMG_ON_FILL: &str = "#cdebd3";

/// [`line_plot_with_spans`] with the plot area `plot_width` wide (legend beside it), at least
/// `min_height` tall and, when given, a fixed y range: small multiples on one scale.
pub fn sized_line_plot(
    title: &str,
    y_label: &str,
    series: &[(&str, &[f64], &[f64])],
    spans: &[(f64, f64)],
    panel: &Panel,
) -> String {
    let Panel {
        plot_width,
        min_height,
        y_range,
        span_fill,
    } = *panel;
    let x = range(series.iter().flat_map(|s| s.1.iter().copied()));
    let y = y_range.unwrap_or_else(|| range(series.iter().flat_map(|s| s.2.iter().copied())));
    // Every series is named: the legend takes columns of up to 20 entries (150 px each, names
    // cut at 22 characters with the whole name as the entry's tooltip), and the plot grows to
    // hold them.
    const ROWS: usize = 20;
    let columns = series.len().div_ceil(ROWS).max(1);
    let rows = series.len().min(ROWS);
    let frame = Frame {
        width: plot_width + 150.0 * columns as f64,
        height: (26.0 + 12.0 + 16.0 * rows as f64 + 36.0).max(min_height),
        left: 60.0,
        right: 150.0 * columns as f64,
        top: 26.0,
        bottom: 36.0,
        x: (x.0 + (x.1 - x.0) / 22.0, x.1 - (x.1 - x.0) / 22.0),
        y,
    };
    let mut out = String::new();
    frame.axes(&mut out, title, "time (s)", y_label);
    for (a, b) in spans {
        let (x0, x1) = (frame.px(a.max(frame.x.0)), frame.px(b.min(frame.x.1)));
        if x1 > x0 {
            let _ = write!(
                out,
                r##"<rect class="{}" x="{x0:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{span_fill}" fill-opacity="0.6"/>"##,
                if span_fill == FLAGGED_FILL {
                    "flagged-cycle"
                } else {
                    "span"
                },
                frame.top,
                x1 - x0,
                frame.height - frame.top - frame.bottom
            );
        }
    }
    for (k, (label, t, v)) in series.iter().enumerate() {
        let color = series_color(k, series.len());
        let _ = write!(
            out,
            r#"<polyline class="series" fill="none" stroke="{color}" stroke-width="1.4" points=""#
        );
        points(
            &mut out,
            thin(t, v, 1500)
                .into_iter()
                .map(|(a, b)| (frame.px(a), frame.py(b))),
        );
        let _ = write!(out, r#""><title>{}</title></polyline>"#, escape(label));
        let ly = frame.top + 12.0 + 16.0 * (k % ROWS) as f64;
        let lx = frame.width - frame.right + 10.0 + 150.0 * (k / ROWS) as f64;
        let shown: String = if label.chars().count() > 22 {
            label.chars().take(21).chain(std::iter::once('…')).collect()
        } else {
            label.to_string()
        };
        let _ = write!(
            out,
            r#"<g><title>{}</title><line x1="{lx:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{color}" stroke-width="2"/><text x="{:.1}" y="{:.1}" class="legend">{}</text></g>"#,
            escape(label),
            lx + 18.0,
            lx + 22.0,
            ly + 4.0,
            escape(&shown)
        );
    }
    out.push_str("</svg>");
    out
}

/// `values` at `time` sampled at 101 points over [start, end] (linear interpolation); None
/// where the cycle is not covered by the samples.
fn per_cent_of_cycle(time: &[f64], values: &[f64], start: f64, end: f64) -> Option<Vec<f64>> {
    if time.len() < 2 || start < time[0] || end > time[time.len() - 1] || end <= start {
        return None;
    }
    let mut k = 0;
    Some(
        (0..=100)
            .map(|p| {
                let t = start + (end - start) * p as f64 / 100.0;
                while k + 2 < time.len() && time[k + 1] < t {
                    k += 1;
                }
                let (ta, tb) = (time[k], time[k + 1]);
                let w = if tb > ta {
                    ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                values[k] + w * (values[k + 1] - values[k])
            })
            .collect(),
    )
}

/// Mean and standard deviation per % of the cycle over `curves` (each 101 points).
fn mean_and_sd(curves: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let n = curves.len() as f64;
    (0..=100)
        .map(|p| {
            let mean = curves.iter().map(|c| c[p]).sum::<f64>() / n;
            let var =
                curves.iter().map(|c| (c[p] - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
            (mean, var.sqrt())
        })
        .unzip()
}

/// A gait-cycle panel: for each series, the mean over the kept cycles as a line and ± one
/// standard deviation as a band, against % of the cycle.
pub fn cycle_panel(
    title: &str,
    y_label: &str,
    series: &[(&str, &Series)],
    cycles: &[(f64, f64)],
    width: f64,
) -> String {
    let stats: Vec<(&str, Vec<f64>, Vec<f64>)> = series
        .iter()
        .filter_map(|(label, s)| {
            let curves: Vec<Vec<f64>> = cycles
                .iter()
                .filter_map(|(a, b)| per_cent_of_cycle(&s.time, &s.values, *a, *b))
                .collect();
            (!curves.is_empty()).then(|| {
                let (m, sd) = mean_and_sd(&curves);
                (*label, m, sd)
            })
        })
        .collect();
    let y = range(
        stats
            .iter()
            .flat_map(|(_, m, sd)| m.iter().zip(sd).flat_map(|(a, b)| [a - b, a + b])),
    );
    let frame = Frame {
        width,
        height: 190.0,
        left: 50.0,
        right: 10.0,
        top: 26.0,
        bottom: 36.0,
        x: (0.0, 100.0),
        y,
    };
    let mut out = String::new();
    frame.axes(&mut out, title, "% of the cycle", y_label);
    for (k, (label, mean, sd)) in stats.iter().enumerate() {
        let color = series_color(k, stats.len());
        let at = |p: usize, v: f64| (frame.px(p as f64), frame.py(v));
        let (mut band, mut line) = (String::new(), String::new());
        points(
            &mut band,
            (0..=100)
                .map(|p| at(p, mean[p] + sd[p]))
                .chain((0..=100).rev().map(|p| at(p, mean[p] - sd[p]))),
        );
        points(&mut line, (0..=100).map(|p| at(p, mean[p])));
        let _ = write!(
            out,
            r#"<polygon class="sd-band" points="{band}" fill="{color}" fill-opacity="0.18" stroke="none"/><polyline class="series" fill="none" stroke="{color}" stroke-width="1.6" points="{line}"><title>{}</title></polyline><text x="{:.1}" y="{:.1}" class="legend" fill="{color}">{}</text>"#,
            escape(label),
            frame.left + 6.0,
            frame.top + 12.0 + 13.0 * k as f64,
            escape(label)
        );
    }
    out.push_str("</svg>");
    out
}

/// Model against reference with the identity line.
pub fn scatter_plot(title: &str, unit: &str, model: &[f64], reference: &[f64]) -> String {
    let r = range(model.iter().chain(reference).copied());
    let frame = Frame {
        width: 300.0,
        height: 260.0,
        left: 60.0,
        right: 16.0,
        top: 26.0,
        bottom: 36.0,
        x: r,
        y: r,
    };
    let mut out = String::new();
    frame.axes(
        &mut out,
        title,
        &format!("inverse dynamics ({unit})"),
        &format!("model ({unit})"),
    );
    let _ = write!(
        out,
        r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" class="identity"/>"#,
        frame.px(r.0),
        frame.py(r.0),
        frame.px(r.1),
        frame.py(r.1)
    );
    for (x, y) in thin(reference, model, 800) {
        out.push_str(r#"<circle cx=""#);
        push_tenths(&mut out, frame.px(x));
        out.push_str(r#"" cy=""#);
        push_tenths(&mut out, frame.py(y));
        out.push_str(r#"" r="1.6" class="dot"/>"#);
    }
    out.push_str("</svg>");
    out
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;margin:24px auto;max-width:1100px;color:#222;padding:0 16px}h1{font-size:1.6em;margin-bottom:0}h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:2em}h3{margin-bottom:4px}.subtitle{color:#666;margin-top:4px}table{border-collapse:collapse;margin:8px 0 16px}th,td{border:1px solid #ddd;padding:4px 8px;text-align:right;font-size:.9em}th{background:#f4f4f4}td.text,th.text{text-align:left}tr.attention td{background:#fff1e6}.role{font-size:.8em;padding:1px 6px;border-radius:8px;background:#e8eefc;color:#224}.role.calibration{background:#e6f4ea;color:#1e4620}.warning{background:#fff4e5;border-left:4px solid #f0a020;padding:6px 10px;margin:4px 0}.plots{display:flex;flex-wrap:wrap;gap:8px;align-items:flex-start}svg.plot{background:#fff;border:1px solid #eee}svg .grid{stroke:#eee}svg .frame{fill:none;stroke:#999}svg .tick{font-size:10px;fill:#555}svg .label{font-size:11px;fill:#333}svg .title{font-size:12px;font-weight:600;fill:#222}svg .legend{font-size:11px;fill:#333}svg .identity{stroke:#999;stroke-dasharray:4 3}svg .dot{fill:#1f77b4;fill-opacity:.45}p.note{color:#555;font-size:.9em}";

fn role_badge(role: &Option<String>) -> String {
    match role {
        Some(r) => format!(r#" <span class="role {r}">{r}</span>"#, r = escape(r)),
        None => String::new(),
    }
}

/// Above this many muscles a trial's time series are drawn as small multiples.
const SMALL_MULTIPLES_FROM: usize = 8;

/// The muscles' base name without its side suffix (`_l`, `_r`), for pairing the two sides.
fn side_base(label: &str) -> &str {
    label
        .strip_suffix("_r")
        .or_else(|| label.strip_suffix("_l"))
        .unwrap_or(label)
}

/// One small panel per muscle (sides overlaid), all on one y scale.
fn small_multiples(title: &str, unit: &str, series: &[Series]) -> String {
    if series.is_empty() {
        return String::new();
    }
    let mut groups: Vec<(&str, Vec<&Series>)> = Vec::new();
    for s in series {
        let base = side_base(&s.label);
        match groups.iter_mut().find(|(b, _)| *b == base) {
            Some((_, list)) => list.push(s),
            None => groups.push((base, vec![s])),
        }
    }
    let y = range(series.iter().flat_map(|s| s.values.iter().copied()));
    let mut out = format!(
        "<div class=\"plots small-multiples\" data-quantity=\"{}\">",
        escape(title)
    );
    for (base, sides) in &groups {
        let refs: Vec<(&str, &[f64], &[f64])> = sides
            .iter()
            .map(|s| (s.label.as_str(), s.time.as_slice(), s.values.as_slice()))
            .collect();
        out.push_str(&sized_line_plot(
            &format!("{base} {title}"),
            unit,
            &refs,
            &[],
            &Panel {
                plot_width: 220.0,
                min_height: 170.0,
                y_range: Some(y),
                span_fill: FLAGGED_FILL,
            },
        ));
    }
    out.push_str("</div>");
    out
}

/// Static optimisation: per trial and dof, how much the reserve had to carry.
fn reserve_summary(report: &Report) -> String {
    let mut out = String::from("<h2>Reserves</h2><p class=\"note\">The reserve is the moment the muscles could not make (penalised by the reserve weight); a peak of more than a few N·m says the muscles, their strength or their geometry fall short there. Frames not solved exactly: the solver stopped at reduced tolerances.</p><table id=\"reserves\"><thead><tr><th class=\"text\">trial</th><th class=\"text\">dof</th><th>peak |reserve| (N·m)</th><th>RMS reserve (N·m)</th><th>frames |reserve| &gt; 1 N·m</th><th>frames not solved exactly</th></tr></thead><tbody>");
    for t in &report.trials {
        for d in &t.dofs {
            let Some(r) = t
                .reserves
                .iter()
                .find(|s| s.label == format!("{}_reserve", d.dof))
            else {
                continue;
            };
            let n = r.values.len().max(1) as f64;
            let peak = r.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let rms = (r.values.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
            let above = r.values.iter().filter(|v| v.abs() > 1.0).count();
            let _ = write!(
                out,
                "<tr{}><td class=\"text\">{}</td><td class=\"text\">{}</td><td>{peak:.3}</td><td>{rms:.3}</td><td>{above}</td><td>{}</td></tr>",
                if peak > 5.0 { " class=\"attention\"" } else { "" },
                escape(&t.name),
                escape(&d.dof),
                t.frames_not_solved.unwrap_or(0)
            );
        }
    }
    out.push_str("</tbody></table>");
    out
}

/// Static optimisation with EMG: per muscle, the on/off agreement table and a small panel of
/// its activation and EMG excitation with the EMG's "on" spans shaded.
fn emg_comparison_html(t: &TrialSection) -> String {
    if t.emg_comparison.is_empty() {
        return String::new();
    }
    let threshold = t.emg_on_threshold.unwrap_or(f64::NAN);
    let mut out = format!(
        "<h3>Activations against EMG</h3><p class=\"note\">A muscle is on where its EMG excitation (or its activation) is above its minimum in the trial by more than {:.0} % of its range. Agreement = share of the frames where both are on or both off; r = Pearson correlation of activation and EMG. Shaded: EMG on.</p>",
        100.0 * threshold
    );
    out.push_str("<table id=\"emg-comparison\"><thead><tr><th class=\"text\">muscle</th><th>EMG on (%)</th><th>activation on (%)</th><th>on/off agreement (%)</th><th>r</th></tr></thead><tbody>");
    for r in &t.emg_comparison {
        let _ = write!(
            out,
            "<tr{}><td class=\"text\">{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td></tr>",
            if r.on_off_agreement < 0.6 { " class=\"attention\"" } else { "" },
            escape(&r.muscle),
            100.0 * r.emg_on_fraction,
            100.0 * r.activation_on_fraction,
            100.0 * r.on_off_agreement,
            show(r.pearson_r, 2)
        );
    }
    out.push_str("</tbody></table><div class=\"plots\">");
    for r in &t.emg_comparison {
        let (Some(a), Some(e)) = (
            t.activations.iter().find(|s| s.label == r.muscle),
            t.excitations.iter().find(|s| s.label == r.muscle),
        ) else {
            continue;
        };
        let (low, high) = e
            .values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        let level = low + threshold * (high - low);
        let mut spans = Vec::new();
        let mut began = None;
        for (k, v) in e.values.iter().enumerate() {
            match (began, *v > level && high > low) {
                (None, true) => began = Some(e.time[k]),
                (Some(b), false) => {
                    spans.push((b, e.time[k]));
                    began = None;
                }
                _ => {}
            }
        }
        if let (Some(b), Some(last)) = (began, e.time.last()) {
            spans.push((b, *last));
        }
        out.push_str(&sized_line_plot(
            &r.muscle,
            "0–1",
            &[
                ("activation", &a.time, &a.values),
                ("EMG excitation", &e.time, &e.values),
            ],
            &spans,
            &Panel {
                plot_width: 300.0,
                min_height: 200.0,
                y_range: None,
                span_fill: EMG_ON_FILL,
            },
        ));
    }
    out.push_str("</div>");
    out
}

/// The antagonist pairs' co-contraction, per dof the ten highest.
fn co_contraction_html(t: &TrialSection) -> String {
    if t.co_contraction_pairs.is_empty() {
        return String::new();
    }
    let mut out = String::from("<h3>Co-contraction of antagonist pairs</h3><p class=\"note\">Per pair of a muscle with a positive and one with a negative moment arm: the mean over the frames of 2·min(M<sub>a</sub>, |M<sub>b</sub>|)/(M<sub>a</sub> + |M<sub>b</sub>|) of their moments (0: one acts alone, 1: equal and opposite; Falconer &amp; Winter 1985). Per dof the ten highest; metrics.json has every pair.</p><table id=\"co-contraction\"><thead><tr><th class=\"text\">dof</th><th class=\"text\">positive side</th><th class=\"text\">negative side</th><th>mean index</th></tr></thead><tbody>");
    let mut shown: Vec<(&str, usize)> = Vec::new();
    for p in &t.co_contraction_pairs {
        let count = match shown.iter_mut().find(|(d, _)| *d == p.dof) {
            Some((_, n)) => {
                *n += 1;
                *n
            }
            None => {
                shown.push((&p.dof, 1));
                1
            }
        };
        if count > 10 {
            continue;
        }
        let _ = write!(
            out,
            "<tr><td class=\"text\">{}</td><td class=\"text\">{}</td><td class=\"text\">{}</td><td>{:.3}</td></tr>",
            escape(&p.dof),
            escape(&p.agonist),
            escape(&p.antagonist),
            p.mean_index
        );
    }
    out.push_str("</tbody></table>");
    out
}

/// One trial's section. Static optimisation leads with what its solution tells (reserves,
/// activations against EMG, co-contraction) and shows the moments, which muscles and reserves
/// reproduce by construction, after them; the other modes lead with the moments.
fn trial_html(t: &TrialSection, static_optimization: bool) -> String {
    let flagged: Vec<&CycleRow> = t.cycles.iter().filter(|c| !c.flag.is_empty()).collect();
    let spans: Vec<(f64, f64)> = flagged.iter().map(|c| (c.start_s, c.end_s)).collect();
    let model_label = if static_optimization {
        "muscles"
    } else {
        "model"
    };
    let head = {
        let mut out = String::new();
        let _ = write!(
            out,
            "<h2 id=\"trial-{}\">Trial {}{}</h2>",
            escape(&t.name),
            escape(&t.name),
            role_badge(&t.role)
        );
        if !t.warnings.is_empty() {
            for w in &t.warnings {
                let _ = write!(out, "<p class=\"warning\">warning: {}</p>", escape(w));
            }
        }
        if !t.cycles.is_empty() {
            let _ = write!(
                out,
                "<div class=\"cycles\"><p>{} cycles; {} flagged (shaded in the moment plots, left out of the rows “without flagged cycles” and of calibration).</p>",
                t.cycles.len(),
                flagged.len()
            );
            if !flagged.is_empty() {
                out.push_str("<table class=\"flagged-cycles\"><thead><tr><th>start (s)</th><th>end (s)</th><th class=\"text\">reason</th></tr></thead><tbody>");
                for c in &flagged {
                    let reason = match c.flag.as_str() {
                        "outlier" => "far from the trial's median cycle",
                        "duration" => "irregular duration",
                        "swing_moment" => {
                            "ankle moment in swing beyond what the foot's inertia needs"
                        }
                        other => other,
                    };
                    let _ = write!(
                        out,
                        "<tr><td>{:.2}</td><td>{:.2}</td><td class=\"text\">{}</td></tr>",
                        c.start_s,
                        c.end_s,
                        escape(reason)
                    );
                }
                out.push_str("</tbody></table>");
            }
            out.push_str("</div>");
        }
        out
    };
    let moments = {
        let mut out = String::new();
        for d in &t.dofs {
            let _ = write!(
                out,
                "<h3>{}</h3><div class=\"plots\" data-dof-plot=\"{}\">",
                escape(&d.dof),
                escape(&d.dof)
            );
            out.push_str(&line_plot_with_spans(
                &format!("{} moment", d.dof),
                "moment (N·m)",
                &[
                    (model_label, &d.time, &d.model),
                    ("inverse dynamics", &d.time, &d.inverse_dynamics),
                ],
                &spans,
            ));
            if !static_optimization {
                out.push_str(&scatter_plot(
                    &format!("{}: model vs ID", d.dof),
                    "N·m",
                    &d.model,
                    &d.inverse_dynamics,
                ));
            }
            out.push_str("</div>");
        }
        out
    };
    let plot_group = |title: &str, unit: &str, series: &[Series]| -> String {
        if series.is_empty() {
            return String::new();
        }
        let refs: Vec<(&str, &[f64], &[f64])> = series
            .iter()
            .map(|s| (s.label.as_str(), s.time.as_slice(), s.values.as_slice()))
            .collect();
        line_plot(title, unit, &refs)
    };
    // Gait-cycle view: mean ± SD over the kept cycles, per dof and per muscle (one small
    // panel per muscle, its _l and _r sides overlaid).
    let kept: Vec<(f64, f64)> = t
        .cycles
        .iter()
        .filter(|c| c.flag.is_empty())
        .map(|c| (c.start_s, c.end_s))
        .collect();
    let cycle_view = {
        let mut out = String::new();
        if kept.len() >= 2 {
            let _ = write!(
                out,
                "<h3>Per cent of the cycle</h3><p class=\"note\">Mean (line) ± one standard deviation (band) over the {} kept cycles, each resampled to 101 points.</p><div class=\"plots\">",
                kept.len()
            );
            for d in &t.dofs {
                let model = Series {
                    label: "model".into(),
                    time: d.time.clone(),
                    values: d.model.clone(),
                };
                let id = Series {
                    label: "inverse dynamics".into(),
                    time: d.time.clone(),
                    values: d.inverse_dynamics.clone(),
                };
                out.push_str(&cycle_panel(
                    &format!("{} moment", d.dof),
                    "N·m",
                    &[("model", &model), ("inverse dynamics", &id)],
                    &kept,
                    320.0,
                ));
            }
            out.push_str("</div><div class=\"plots\">");
            let mut groups: Vec<(String, Vec<&Series>)> = Vec::new();
            for a in &t.activations {
                let base = a
                    .label
                    .strip_suffix("_r")
                    .or_else(|| a.label.strip_suffix("_l"))
                    .unwrap_or(&a.label)
                    .to_string();
                match groups.iter_mut().find(|(b, _)| *b == base) {
                    Some((_, list)) => list.push(a),
                    None => groups.push((base, vec![a])),
                }
            }
            for (base, sides) in &groups {
                let labelled: Vec<(&str, &Series)> =
                    sides.iter().map(|s| (s.label.as_str(), *s)).collect();
                out.push_str(&cycle_panel(
                    &format!("{base} activation"),
                    "0–1",
                    &labelled,
                    &kept,
                    240.0,
                ));
            }
            out.push_str("</div>");
        }
        out
    };
    let muscles = {
        let mut out = String::new();
        if t.activations.len() > SMALL_MULTIPLES_FROM {
            // Many muscles: one small panel per muscle (its _l and _r sides overlaid), on one
            // scale per quantity, instead of one plot no one can read.
            let _ = write!(
                out,
                "<h3>Muscles</h3><p class=\"note\">{} muscles: one panel per muscle, its left and right sides overlaid, each quantity on one scale.</p>",
                t.activations.len()
            );
            for (title, unit, series) in [
                ("activation", "0–1", &t.activations),
                ("force", "N", &t.forces),
                ("EMG excitation", "0–1", &t.excitations),
            ] {
                out.push_str(&small_multiples(title, unit, series));
            }
        } else {
            out.push_str("<h3>Muscles</h3><div class=\"plots\">");
            out.push_str(&plot_group(
                "activations",
                "activation (0–1)",
                &t.activations,
            ));
            out.push_str(&plot_group("muscle forces", "force (N)", &t.forces));
            out.push_str(&plot_group(
                "EMG excitations (after the excitation map)",
                "excitation (0–1)",
                &t.excitations,
            ));
            out.push_str("</div>");
        }
        out
    };
    let reserves = {
        let mut out = String::new();
        if !t.reserves.is_empty() {
            let peak = t
                .reserves
                .iter()
                .flat_map(|s| s.values.iter())
                .fold(0.0f64, |m, v| m.max(v.abs()));
            let _ = write!(
                out,
                "<h3>Reserves and solver status</h3><p>Largest reserve moment {peak:.4} N·m; frames not reported as exactly solved: {}.</p><div class=\"plots\">",
                t.frames_not_solved.unwrap_or(0)
            );
            out.push_str(&plot_group(
                "reserve moments per frame",
                "reserve (N·m)",
                &t.reserves,
            ));
            out.push_str("</div>");
        }
        out
    };
    let stiffness = {
        let mut out = String::new();
        if !t.joint_stiffness.is_empty() {
            out.push_str("<h3>Joint stiffness</h3><p class=\"note\">K = −∂M/∂q = Σ r²·k<sub>MT</sub> − F·∂r/∂q of the muscles at their activations (docs/models.md). K &lt; 0: the muscles push the joint further when it moves; an antagonist pair is unstable when its two terms add up to a negative stiffness while both carry force.</p>");
            if let Some(source) = &t.moment_arm_slopes {
                let _ = write!(
                    out,
                    "<p class=\"note\">Moment-arm slopes: {}.</p>",
                    escape(source)
                );
            }
            out.push_str("<ul>");
            for note in &t.stiffness_notes {
                let _ = write!(out, "<li>{}</li>", escape(note));
            }
            out.push_str("</ul><div class=\"plots\">");
            out.push_str(&plot_group(
                "joint stiffness of the muscles",
                "K (N·m/rad)",
                &t.joint_stiffness,
            ));
            out.push_str("</div>");
        }
        out
    };
    let quality = {
        let mut out = String::new();
        if !t.quality.is_empty() {
            out.push_str("<h3>EMG signal quality</h3><table class=\"quality\"><thead><tr><th class=\"text\">channel</th>");
            for (label, _) in &t.quality[0].1 {
                let _ = write!(out, "<th>{}</th>", escape(label));
            }
            out.push_str("</tr></thead><tbody>");
            for (channel, cells, attention) in &t.quality {
                let _ = write!(
                    out,
                    "<tr{}><td class=\"text\">{}</td>",
                    if *attention {
                        " class=\"attention\""
                    } else {
                        ""
                    },
                    escape(channel)
                );
                for (_, v) in cells {
                    let _ = write!(out, "<td>{}</td>", escape(v));
                }
                out.push_str("</tr>");
            }
            out.push_str("</tbody></table>");
        }
        out
    };
    let flags = {
        let mut out = String::new();
        if !t.flags.is_empty() {
            out.push_str("<h3>Stability and range flags (frames)</h3><p class=\"note\">negative stiffness: dF/dl<sub>MT</sub> &lt; 0 (the descending-limb dip); out of range: normalised fibre length outside the curves' range; velocity: shortening beyond what the force–velocity curve allows.</p><table class=\"flags\"><thead><tr><th class=\"text\">muscle</th><th class=\"text\">flags</th></tr></thead><tbody>");
            for (muscle, flags) in &t.flags {
                let text: Vec<String> = flags.iter().map(|(f, n)| format!("{f}: {n}")).collect();
                let _ = write!(out, "<tr class=\"attention\"><td class=\"text\">{}</td><td class=\"text\">{}</td></tr>", escape(muscle), escape(&text.join("; ")));
            }
            out.push_str("</tbody></table>");
        }

        out
    };
    let blocks = if static_optimization {
        let moments_note = "<h3>Moments: muscles against inverse dynamics</h3><p class=\"note\">The muscles' moment plus the reserve equals the inverse-dynamics moment by construction; where the two lines part, the reserve above carries the difference.</p>".to_string();
        vec![
            head,
            reserves,
            emg_comparison_html(t),
            co_contraction_html(t),
            muscles,
            cycle_view,
            moments_note,
            moments,
            stiffness,
            quality,
            flags,
        ]
    } else {
        vec![
            head, moments, cycle_view, muscles, reserves, stiffness, quality, flags,
        ]
    };
    blocks.concat()
}

/// The whole report as one HTML document.
pub fn render(report: &Report) -> String {
    let mut out = page_head(&report.title, &report.subtitle, &report.settings);
    if !report.model_notes.is_empty() {
        out.push_str("<h2>Model</h2>");
        for note in &report.model_notes {
            let _ = write!(
                out,
                "<div class=\"warning model-note\">{}</div>",
                escape(note)
            );
        }
    }
    if report.mode == "static_optimization" {
        out.push_str(&reserve_summary(report));
    }
    out.push_str(if report.mode == "static_optimization" { "<h2>Muscles' moments against inverse dynamics</h2><p class=\"note\">Muscles plus reserves make the inverse-dynamics moment by construction: these rows measure the muscles alone (1.000 when no reserve was needed). " } else { "<h2>Agreement with inverse dynamics</h2><p class=\"note\">" });
    out.push_str("RMSE in N·m; nRMSE = RMSE / range of the inverse-dynamics moment; R² = 1 − SS<sub>res</sub>/SS<sub>tot</sub> (the coefficient of determination, negative when the model is worse than the mean); r = Pearson correlation; time shift = the lag (within ±0.5 s) at which the model correlates best with inverse dynamics, positive when the model is late.</p>");
    out.push_str("<table id=\"summary\"><thead><tr><th class=\"text\">trial</th><th class=\"text\">role</th><th class=\"text\">dof</th><th>RMSE (N·m)</th><th>nRMSE (%)</th><th>R²</th><th>r</th><th>peak model (N·m)</th><th>peak ID (N·m)</th><th>time shift (s)</th></tr></thead><tbody>");
    for t in &report.trials {
        for d in &t.dofs {
            let a = &d.agreement;
            let _ = write!(
                out,
                "<tr data-trial=\"{}\" data-dof=\"{}\"><td class=\"text\">{}</td><td class=\"text\">{}</td><td class=\"text\">{}</td><td class=\"rmse\">{:.3}</td><td class=\"nrmse\">{}</td><td class=\"r2\">{}</td><td class=\"r\">{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.3}</td></tr>",
                escape(&t.name),
                escape(&d.dof),
                escape(&t.name),
                escape(t.role.as_deref().unwrap_or("")),
                escape(&d.dof),
                a.rmse,
                show(a.nrmse.map(|v| 100.0 * v), 1),
                show(a.r_squared, 3),
                show(a.pearson_r, 3),
                a.peak_model,
                a.peak_reference,
                d.time_shift()
            );
            if let Some(w) = &d.without_flagged_cycles {
                let _ = write!(
                    out,
                    "<tr class=\"without-flagged\" data-excluded-trial=\"{}\" data-excluded-dof=\"{}\"><td class=\"text\">{} <em>without flagged cycles</em></td><td class=\"text\">{}</td><td class=\"text\">{}</td><td class=\"rmse\">{:.3}</td><td class=\"nrmse\">{}</td><td class=\"r2\">{}</td><td class=\"r\">{}</td><td>{:.2}</td><td>{:.2}</td><td></td></tr>",
                    escape(&t.name),
                    escape(&d.dof),
                    escape(&t.name),
                    escape(t.role.as_deref().unwrap_or("")),
                    escape(&d.dof),
                    w.rmse,
                    show(w.nrmse.map(|v| 100.0 * v), 1),
                    show(w.r_squared, 3),
                    show(w.pearson_r, 3),
                    w.peak_model,
                    w.peak_reference,
                );
            }
        }
    }
    out.push_str("</tbody></table>");
    if let Some(c) = &report.calibration {
        let moments = c
            .moment_term
            .map(|m| format!(", of which the moment term {m:.6}"))
            .unwrap_or_default();
        let _ = write!(out, "<h2>Calibration</h2><p>Calibrated on {}. Objective {:.6}{moments} (the moment term of the subject as given: {:.6}). Condition number {:.3e}; AIC {:.1}; BIC {:.1}.</p>", escape(&c.trials.join(", ")), c.objective, c.objective_initial, c.condition_number, c.aic, c.bic);
        for w in &c.warnings {
            let _ = write!(out, "<div class=\"warning\">{}</div>", escape(w));
        }
        out.push_str("<table id=\"parameters\"><thead><tr><th class=\"text\">parameter</th><th>initial</th><th>calibrated</th><th>lower</th><th>upper</th><th>95 % CI ±</th><th class=\"text\">flags</th></tr></thead><tbody>");
        for p in &c.parameters {
            let _ = write!(out, "<tr{}><td class=\"text\">{}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{:.4}</td><td class=\"text\">{}</td></tr>", if p.at_bound || !p.flags.is_empty() { " class=\"attention\"" } else { "" }, escape(&p.name), p.initial, p.calibrated, p.lower, p.upper, p.ci95, escape(&flags_text(p)));
        }
        out.push_str("</tbody></table>");
        if c.history.len() > 1 {
            let x: Vec<f64> = (1..=c.history.len()).map(|g| g as f64).collect();
            out.push_str("<div class=\"plots\">");
            out.push_str(&line_plot(
                "convergence: best objective per generation (x axis: generation)",
                "objective",
                &[("best objective", &x, &c.history)],
            ));
            out.push_str("</div>");
        }
    }
    let static_optimization = report.mode == "static_optimization";
    // Each trial's section (its plots are most of the page's work) is rendered on its own.
    let sections: Vec<String> = report
        .trials
        .par_iter()
        .map(|t| trial_html(t, static_optimization))
        .collect();
    for section in sections {
        out.push_str(&section);
    }
    out.push_str("<p class=\"note\">Written by myodyn. Numbers in the tables are those of metrics.json and metrics.csv in the same folder.</p></body></html>\n");
    out
}

/// The summary table as CSV.
pub fn metrics_csv(report: &Report) -> String {
    let mut out = String::from("trial,role,dof,samples,rmse_nm,nrmse,r_squared,pearson_r,peak_model_nm,peak_inverse_dynamics_nm,time_shift_s\n");
    let cell = |v: Option<f64>| v.map(|x| format!("{x:?}")).unwrap_or_default();
    for t in &report.trials {
        for d in &t.dofs {
            let a = &d.agreement;
            let _ = writeln!(
                out,
                "{},{},{},{},{:?},{},{},{},{:?},{:?},{:?}",
                t.name,
                t.role.as_deref().unwrap_or(""),
                d.dof,
                a.samples,
                a.rmse,
                cell(a.nrmse),
                cell(a.r_squared),
                cell(a.pearson_r),
                a.peak_model,
                a.peak_reference,
                d.time_shift()
            );
        }
    }
    out
}

#[cfg(test)]
mod tick_tests {
    use super::*;

    #[test]
    fn cycles_resampled_to_per_cent_give_the_mean_and_spread_of_the_strides() {
        // Three 1-s cycles of a sine at 100 Hz with amplitudes 1, 2 and 3.
        let time: Vec<f64> = (0..=300).map(|i| i as f64 / 100.0).collect();
        let values: Vec<f64> = time
            .iter()
            .map(|t| (1.0 + t.floor().min(2.0)) * (2.0 * std::f64::consts::PI * t).sin())
            .collect();
        let curves: Vec<Vec<f64>> = (0..3)
            .map(|k| per_cent_of_cycle(&time, &values, k as f64, k as f64 + 1.0).unwrap())
            .collect();
        let (mean, sd) = mean_and_sd(&curves);
        for p in 0..=100 {
            let s = (2.0 * std::f64::consts::PI * p as f64 / 100.0).sin();
            // The last point of a cycle is the next cycle's first sample.
            if p < 100 {
                assert!((mean[p] - 2.0 * s).abs() < 1e-9, "{p}: {}", mean[p]);
                assert!((sd[p] - s.abs()).abs() < 1e-9, "{p}: {}", sd[p]);
            }
        }
        assert!(per_cent_of_cycle(&time, &values, 2.5, 3.5).is_none());
    }

    #[test]
    fn one_axis_one_format_and_every_series_named_in_its_own_colour() {
        assert_eq!(
            tick_labels(&[-0.01, -0.005, 0.0, 0.005, 0.01]),
            ["-0.010", "-0.005", "0", "0.005", "0.010"]
        );
        assert_eq!(
            tick_labels(&[0.0, 1000.0, 2000.0, 3000.0]),
            ["0", "1000", "2000", "3000"]
        );
        assert_eq!(tick_labels(&[0.0, 2e5, 4e5]), ["0", "2e5", "4e5"]);
        assert_eq!(tick_labels(&[0.0, 0.5, 1.0]), ["0", "0.5", "1.0"]);
        let times = [0.0, 1.0];
        let values: Vec<Vec<f64>> = (0..43).map(|k| vec![k as f64, k as f64 + 1.0]).collect();
        let names: Vec<String> = (0..43).map(|k| format!("muscle_{k}")).collect();
        let series: Vec<(&str, &[f64], &[f64])> = names
            .iter()
            .zip(&values)
            .map(|(n, v)| (n.as_str(), &times[..], v.as_slice()))
            .collect();
        let svg = line_plot("forces", "N", &series);
        for n in &names {
            assert!(
                svg.contains(&format!(">{n}</text>")),
                "{n} has no legend entry"
            );
        }
        let colors: std::collections::HashSet<String> =
            (0..43).map(|k| series_color(k, 43)).collect();
        assert_eq!(colors.len(), 43);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plot_coordinates_are_written_as_one_decimal_formatting_writes_them() {
        let mut state = 7u64;
        for _ in 0..100_000 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 4000.0;
            let tenths = x * 10.0;
            // Ties (and `-0.0`) may be written differently: a tenth of a pixel, never seen.
            if (tenths - tenths.trunc()).abs() - 0.5 == 0.0 || tenths.abs() < 0.5 {
                continue;
            }
            let mut ours = String::new();
            push_tenths(&mut ours, x);
            assert_eq!(ours, format!("{x:.1}"), "{x}");
        }
        let mut out = String::new();
        points(&mut out, [(1.04, -2.06), (f64::NAN, 3.0)].into_iter());
        assert_eq!(out, "1.0,-2.1 NaN,3.0");
    }

    #[test]
    fn time_shift_finds_a_known_delay() {
        let time: Vec<f64> = (0..500).map(|i| i as f64 * 0.01).collect();
        let id: Vec<f64> = time
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * t / 1.3).sin())
            .collect();
        let model: Vec<f64> = time
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * (t - 0.07) / 1.3).sin())
            .collect();
        let d = DofComparison {
            dof: "x".into(),
            agreement: crate::agreement(&model, &id),
            time,
            model,
            inverse_dynamics: id,
            without_flagged_cycles: None,
        };
        assert!((d.time_shift() - 0.07).abs() < 1e-9);
    }
}

/// One static-optimisation combination (criterion × force model) of a multi-combination run.
#[derive(Debug, Clone, PartialEq)]
pub struct CombinationColumn {
    /// Its folder, relative to the page (holds its own report.html).
    pub folder: String,
    /// The criterion.
    pub criterion: String,
    /// The muscle force model.
    pub model: String,
    /// Its trials, in the run's order.
    pub trials: Vec<CombinationTrial>,
}

/// One trial of one combination.
#[derive(Debug, Clone, PartialEq)]
pub struct CombinationTrial {
    /// The trial.
    pub name: String,
    /// Per muscle: (muscle, peak force N, mean force N).
    pub muscles: Vec<(String, f64, f64)>,
    /// Per dof: the muscles' agreement and the reserve, and the muscles opposing the moment.
    pub dofs: Vec<CombinationDof>,
    /// The muscle forces over time (N).
    pub forces: Vec<Series>,
}

/// One dof of one combination's trial.
#[derive(Debug, Clone, PartialEq)]
pub struct CombinationDof {
    /// The degree of freedom.
    pub dof: String,
    /// RMSE of the muscles' moment against inverse dynamics (N·m).
    pub rmse: f64,
    /// Largest |reserve| (N·m).
    pub peak_reserve: f64,
    /// The muscles that oppose the inverse-dynamics moment where it exceeds 1 N·m either way.
    pub opposing: Vec<OpposingForce>,
}

/// Force of a muscle while the inverse-dynamics moment turns the other way than its moment arm.
#[derive(Debug, Clone, PartialEq)]
pub struct OpposingForce {
    /// The muscle.
    pub muscle: String,
    /// "+" when the moment is positive (the muscle's moment arm negative), "−" the other way.
    pub moment_sign: String,
    /// Frames with that moment.
    pub frames: usize,
    /// Largest force over them (N).
    pub peak_n: f64,
    /// Mean force over them (N).
    pub mean_n: f64,
}

/// The page of a multi-combination static-optimisation folder.
#[derive(Debug, Clone, PartialEq)]
pub struct CombinationsPage {
    /// Its title.
    pub title: String,
    /// Its subtitle.
    pub subtitle: String,
    /// The run's settings (those of its first combination).
    pub settings: Vec<(String, String)>,
    /// Every combination, in the run's order (criteria outer, models inner).
    pub combinations: Vec<CombinationColumn>,
}

/// The multi-combination page: the combinations side by side.
pub fn render_combinations(page: &CombinationsPage) -> String {
    let mut out = page_head(&page.title, &page.subtitle, &page.settings);
    let header = |out: &mut String, first: &str| {
        let _ = write!(out, "<thead><tr><th class=\"text\">{first}</th>");
        for c in &page.combinations {
            let short = match c.criterion.as_str() {
                "activation_squared" => "Σa²",
                "stress_cubed" => "Σσ³",
                "min_max_activation" => "max a",
                other => other,
            };
            let _ = write!(
                out,
                "<th title=\"{} · {}\"><a href=\"{}/report.html\">{}<br/>{}</a></th>",
                escape(&c.criterion),
                escape(&c.model),
                escape(&c.folder),
                escape(short),
                escape(&c.model)
            );
        }
        out.push_str("</tr></thead><tbody>");
    };
    out.push_str("<h2>Combinations</h2><p class=\"note\">One column per criterion (Σa²: activation squared, Σσ³: stress cubed, max a: min–max activation) × muscle force model (fmax: F = F<sub>max</sub>·a; fmax_fl: F<sub>max</sub>·f<sub>L</sub>·a; hill: the full Hill model with passive force; opensim: F<sub>max</sub>·f<sub>L</sub>·f<sub>V</sub>·cos φ as OpenSim's); each heading links to that combination's own report. The muscles' RMSE measures them without the reserve.</p><table id=\"combinations\">");
    header(&mut out, "trial · dof");
    let Some(first) = page.combinations.first() else {
        out.push_str("</tbody></table></body></html>\n");
        return out;
    };
    for (k, trial) in first.trials.iter().enumerate() {
        for (j, dof) in trial.dofs.iter().enumerate() {
            for (what, pick) in [("muscles' RMSE (N·m)", 0usize), ("peak |reserve| (N·m)", 1)] {
                let _ = write!(
                    out,
                    "<tr><td class=\"text\">{} · {} · {what}</td>",
                    escape(&trial.name),
                    escape(&dof.dof)
                );
                for c in &page.combinations {
                    let cell = c.trials.get(k).and_then(|t| t.dofs.get(j)).map(|d| {
                        if pick == 0 {
                            d.rmse
                        } else {
                            d.peak_reserve
                        }
                    });
                    let _ = write!(out, "<td>{}</td>", show(cell, 3));
                }
                out.push_str("</tr>");
            }
        }
    }
    out.push_str("</tbody></table>");
    for (k, trial) in first.trials.iter().enumerate() {
        let _ = write!(
            out,
            "<h2>Trial {}</h2><h3>Peak / mean muscle force (N)</h3><table class=\"forces\">",
            escape(&trial.name)
        );
        header(&mut out, "muscle");
        for (i, (muscle, _, _)) in trial.muscles.iter().enumerate() {
            let _ = write!(out, "<tr><td class=\"text\">{}</td>", escape(muscle));
            for c in &page.combinations {
                match c.trials.get(k).and_then(|t| t.muscles.get(i)) {
                    Some((_, peak, mean)) => {
                        let _ = write!(out, "<td>{peak:.1} / {mean:.1}</td>");
                    }
                    None => out.push_str("<td>–</td>"),
                }
            }
            out.push_str("</tr>");
        }
        out.push_str("</tbody></table>");
        for (j, dof) in trial.dofs.iter().enumerate() {
            if dof.opposing.is_empty() {
                continue;
            }
            let _ = write!(
                out,
                "<h3>{}: muscles opposing the moment</h3><p class=\"note\">Force of each muscle while the inverse-dynamics moment about {} exceeds 1 N·m the other way than the muscle pulls (“+”: positive moment, a muscle of negative moment arm, e.g. the elbow's extensors while the moment flexes). Vilimek (2007) finds such antagonist force only with his model (5), the full Hill model, where the stretched extensors' passive force has to be overcome; peaks above 1 N are marked. Cells: peak / mean (N).</p><table class=\"opposing\" data-dof=\"{}\">",
                escape(&dof.dof),
                escape(&dof.dof),
                escape(&dof.dof)
            );
            header(&mut out, "moment · muscle (frames)");
            for (m, o) in dof.opposing.iter().enumerate() {
                let _ = write!(
                    out,
                    "<tr><td class=\"text\">{} · {} ({})</td>",
                    escape(&o.moment_sign),
                    escape(&o.muscle),
                    o.frames
                );
                for c in &page.combinations {
                    match c
                        .trials
                        .get(k)
                        .and_then(|t| t.dofs.get(j))
                        .and_then(|d| d.opposing.get(m))
                    {
                        Some(x) => {
                            let _ = write!(
                                out,
                                "<td{}>{:.1} / {:.1}</td>",
                                if x.peak_n > 1.0 {
                                    " class=\"carries\" style=\"background:#fff1e6\""
                                } else {
                                    ""
                                },
                                x.peak_n,
                                x.mean_n
                            );
                        }
                        None => out.push_str("<td>–</td>"),
                    }
                }
                out.push_str("</tr>");
            }
            out.push_str("</tbody></table>");
        }
        // Force panels on one scale, criteria in rows and models in columns.
        let high = page
            .combinations
            .iter()
            .filter_map(|c| c.trials.get(k))
            .flat_map(|t| t.forces.iter().flat_map(|s| s.values.iter().copied()))
            .fold(0.0f64, f64::max);
        out.push_str(
            "<h3>Muscle forces, side by side (one scale)</h3><div class=\"plots combinations\">",
        );
        for c in &page.combinations {
            let Some(t) = c.trials.get(k) else { continue };
            let refs: Vec<(&str, &[f64], &[f64])> = t
                .forces
                .iter()
                .map(|s| (s.label.as_str(), s.time.as_slice(), s.values.as_slice()))
                .collect();
            out.push_str(&sized_line_plot(
                &format!("{} · {}", c.criterion, c.model),
                "force (N)",
                &refs,
                &[],
                &Panel {
                    plot_width: 200.0,
                    min_height: 220.0,
                    y_range: Some((0.0, 1.05 * high.max(1e-9))),
                    span_fill: FLAGGED_FILL,
                },
            ));
        }
        out.push_str("</div>");
    }
    out.push_str("<p class=\"note\">Written by myodyn from the combinations' metrics.json and tables; each combination's folder has its own report.</p></body></html>\n");
    out
}

/// One trial of a conditioning-only run (mode `emg`).
#[derive(Debug, Clone, PartialEq)]
pub struct EmgTrial {
    /// The trial.
    pub name: String,
    /// Where its EMG came from, its rate and window, in words.
    pub source: String,
    /// What the run warned about.
    pub warnings: Vec<String>,
    /// Per channel: (column, value) cells; the flag says it needs attention.
    pub channels: Vec<QualityRow>,
    /// The envelopes.
    pub envelopes: Vec<Series>,
}

/// The page of a run in mode `emg`: per trial the channel table and the envelopes.
pub fn render_emg(
    title: &str,
    subtitle: &str,
    settings: &[(String, String)],
    trials: &[EmgTrial],
) -> String {
    let mut out = page_head(title, subtitle, settings);
    for t in trials {
        let _ = write!(
            out,
            "<h2 id=\"trial-{}\">Trial {}</h2><p class=\"note\">{}</p>",
            escape(&t.name),
            escape(&t.name),
            escape(&t.source)
        );
        for w in &t.warnings {
            let _ = write!(out, "<p class=\"warning\">warning: {}</p>", escape(w));
        }
        if let Some((_, first, _)) = t.channels.first() {
            out.push_str("<table class=\"channels\"><thead><tr><th class=\"text\">channel</th>");
            for (label, _) in first {
                let _ = write!(out, "<th>{}</th>", escape(label));
            }
            out.push_str("</tr></thead><tbody>");
            for (channel, cells, attention) in &t.channels {
                let _ = write!(
                    out,
                    "<tr{}><td class=\"text\">{}</td>",
                    if *attention {
                        " class=\"attention\""
                    } else {
                        ""
                    },
                    escape(channel)
                );
                for (_, v) in cells {
                    let _ = write!(out, "<td>{}</td>", escape(v));
                }
                out.push_str("</tr>");
            }
            out.push_str("</tbody></table>");
        }
        out.push_str(&small_multiples("envelope", "envelope", &t.envelopes));
    }
    out.push_str("<p class=\"note\">Written by myodyn from emg_summary.json and the envelope tables in the same folder.</p></body></html>\n");
    out
}
