//! `study.html`: one self-contained page over a study's runs — distributions across subjects
//! per variant, parameters across subjects, paired differences between variants, the worst
//! runs linked to their own reports, and the runs that failed.

use crate::study::{Gathered, StudyPlan, StudyRow};
use myodyn_report::html::{escape, page_head};
use std::fmt::Write as _;

/// A strip plot: one column per group, one dot per value (subjects), the median as a bar.
fn strip_plot(title: &str, groups: &[(String, Vec<(String, f64)>)]) -> String {
    let values: Vec<f64> = groups
        .iter()
        .flat_map(|(_, v)| v.iter().map(|x| x.1))
        .filter(|v| v.is_finite())
        .collect();
    if values.is_empty() {
        return String::new();
    }
    let (mut lo, mut hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    if hi - lo < 1e-12 {
        lo -= 0.5;
        hi += 0.5;
    }
    let pad = 0.06 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let column = 90.0;
    let (left, top, height) = (56.0, 24.0, 200.0);
    let width = left + column * groups.len() as f64 + 16.0;
    let py = |v: f64| top + (hi - v) / (hi - lo) * height;
    let mut out = format!(
        r#"<svg class="plot" xmlns="http://www.w3.org/2000/svg" width="{width}" height="{h}" role="img" aria-label="{t}"><text x="{left}" y="15" class="title">{t}</text>"#,
        h = top + height + 40.0,
        t = escape(title)
    );
    for k in 0..=4 {
        let v = lo + (hi - lo) * k as f64 / 4.0;
        let _ = write!(
            out,
            r##"<line x1="{left}" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" class="tick" text-anchor="end">{v:.3}</text>"##,
            width - 16.0,
            left - 4.0,
            py(v) + 3.0,
            y = py(v)
        );
    }
    for (g, (name, points)) in groups.iter().enumerate() {
        let x0 = left + column * g as f64 + column / 2.0;
        let mut sorted: Vec<f64> = points
            .iter()
            .map(|p| p.1)
            .filter(|v| v.is_finite())
            .collect();
        sorted.sort_by(f64::total_cmp);
        for (k, (subject, v)) in points.iter().enumerate() {
            if !v.is_finite() {
                continue;
            }
            // A deterministic jitter, so that equal values stay visible.
            let dx = ((k * 37) % 21) as f64 - 10.0;
            let _ = write!(
                out,
                r##"<circle cx="{:.1}" cy="{:.1}" r="3" fill="#1f77b4" fill-opacity="0.6"><title>{} {v:.4}</title></circle>"##,
                x0 + dx,
                py(*v),
                escape(subject)
            );
        }
        if let Some(m) = sorted.get(sorted.len() / 2) {
            let _ = write!(
                out,
                r##"<line x1="{:.1}" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="#d62728" stroke-width="2"/>"##,
                x0 - 18.0,
                x0 + 18.0,
                y = py(*m)
            );
        }
        let _ = write!(
            out,
            r#"<text x="{x0:.1}" y="{:.1}" class="tick" text-anchor="middle">{}</text>"#,
            top + height + 16.0,
            escape(name)
        );
    }
    out.push_str("</svg>");
    out
}

/// A strip plot's groups: one per variant, its (subject, value) points from `points`.
fn per_variant(
    plan: &StudyPlan,
    points: impl Fn(&str) -> Vec<(String, f64)>,
) -> Vec<(String, Vec<(String, f64)>)> {
    plan.variants
        .iter()
        .map(|v| (v.clone(), points(v)))
        .collect()
}

fn key(r: &StudyRow) -> (String, String, String) {
    (r.role.clone(), r.trial.clone(), r.dof.clone())
}

/// The page.
pub fn render(plan: &StudyPlan, gathered: &Gathered) -> String {
    let mut out = page_head(
        &format!("myodyn study: {}", plan.name),
        &format!(
            "{} runs ({} subjects × {} variants: {}); {} in the results.",
            plan.runs.len(),
            plan.runs.len() / plan.variants.len().max(1),
            plan.variants.len(),
            plan.variants.join("; "),
            plan.runs.len() - gathered.missing.len(),
        ),
        &[],
    );
    if !gathered.missing.is_empty() {
        out.push_str("<h2>Failed or missing runs</h2><table id=\"failed\"><thead><tr><th class=\"text\">run</th><th class=\"text\">error</th></tr></thead><tbody>");
        for (id, e) in &gathered.missing {
            let _ = write!(
                out,
                "<tr class=\"attention\"><td class=\"text\">{}</td><td class=\"text\">{}</td></tr>",
                escape(id),
                escape(e)
            );
        }
        out.push_str("</tbody></table>");
    }
    // Distributions across subjects: per (role, trial, dof), R² per variant.
    let mut keys: Vec<(String, String, String)> = gathered.rows.iter().map(key).collect();
    keys.sort();
    keys.dedup();
    out.push_str("<h2>R² across subjects</h2><p class=\"note\">One dot per subject, the median as a red bar; per trial and degree of freedom (its role in the calibration first).</p><div class=\"plots\">");
    for k in &keys {
        let groups = per_variant(plan, |v| {
            gathered
                .rows
                .iter()
                .filter(|r| r.variant == v && key(r) == *k)
                .map(|r| (r.subject.clone(), r.r_squared.unwrap_or(f64::NAN)))
                .collect()
        });
        let role = if k.0.is_empty() {
            String::new()
        } else {
            format!(" ({})", k.0)
        };
        out.push_str(&strip_plot(&format!("{} {}{role}", k.1, k.2), &groups));
    }
    out.push_str("</div>");
    if plan.variants.len() > 1 {
        out.push_str("<h2>Paired differences between variants</h2><p class=\"note\">Per subject, R² of the variant minus R² of the first variant on the same trial and dof; mean ± SD over subjects and how many subjects improve.</p><table id=\"paired\"><thead><tr><th class=\"text\">trial · dof</th><th class=\"text\">variant</th><th>mean ΔR²</th><th>SD</th><th>subjects improved</th></tr></thead><tbody>");
        let first = &plan.variants[0];
        for k in &keys {
            for v in &plan.variants[1..] {
                let differences: Vec<f64> = gathered
                    .rows
                    .iter()
                    .filter(|r| &r.variant == v && key(r) == *k)
                    .filter_map(|r| {
                        let base = gathered.rows.iter().find(|b| {
                            &b.variant == first && key(b) == *k && b.subject == r.subject
                        })?;
                        Some(r.r_squared? - base.r_squared?)
                    })
                    .collect();
                if differences.is_empty() {
                    continue;
                }
                let n = differences.len() as f64;
                let mean = differences.iter().sum::<f64>() / n;
                let sd = (differences.iter().map(|d| (d - mean).powi(2)).sum::<f64>()
                    / (n - 1.0).max(1.0))
                .sqrt();
                let _ = write!(
                    out,
                    "<tr><td class=\"text\">{} · {}</td><td class=\"text\">{}</td><td>{mean:+.4}</td><td>{sd:.4}</td><td>{} of {}</td></tr>",
                    escape(&k.1),
                    escape(&k.2),
                    escape(v),
                    differences.iter().filter(|d| **d > 0.0).count(),
                    differences.len()
                );
            }
        }
        out.push_str("</tbody></table>");
    }
    if !gathered.parameters.is_empty() {
        let mut names: Vec<String> = gathered
            .parameters
            .iter()
            .map(|p| p.parameter.clone())
            .collect();
        names.sort();
        names.dedup();
        out.push_str("<h2>Calibrated parameters across subjects</h2><div class=\"plots\">");
        for name in &names {
            let groups = per_variant(plan, |v| {
                gathered
                    .parameters
                    .iter()
                    .filter(|p| p.variant == v && &p.parameter == name)
                    .map(|p| (p.subject.clone(), p.calibrated))
                    .collect()
            });
            out.push_str(&strip_plot(name, &groups));
        }
        out.push_str("</div>");
    }
    let mut worst: Vec<&StudyRow> = gathered
        .rows
        .iter()
        .filter(|r| r.r_squared.is_some())
        .collect();
    worst.sort_by(|a, b| {
        a.r_squared
            .unwrap_or(0.0)
            .total_cmp(&b.r_squared.unwrap_or(0.0))
    });
    out.push_str("<h2>The worst runs</h2><table id=\"worst\"><thead><tr><th class=\"text\">subject</th><th class=\"text\">variant</th><th class=\"text\">trial</th><th class=\"text\">dof</th><th>R²</th><th>RMSE (N·m)</th></tr></thead><tbody>");
    for r in worst.iter().take(10) {
        let _ = write!(
            out,
            "<tr><td class=\"text\"><a href=\"runs/{s}/{v}/report.html\">{s}</a></td><td class=\"text\">{v}</td><td class=\"text\">{}</td><td class=\"text\">{}</td><td>{:.4}</td><td>{:.3}</td></tr>",
            escape(&r.trial),
            escape(&r.dof),
            r.r_squared.unwrap_or(f64::NAN),
            r.rmse_nm.unwrap_or(f64::NAN),
            s = escape(&r.subject),
            v = escape(&r.variant)
        );
    }
    out.push_str("</tbody></table><p class=\"note\">Written by myodyn study from the run folders; study.csv, study_parameters.csv and study.json hold the numbers.</p></body></html>\n");
    out
}
