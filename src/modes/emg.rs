//! Mode `emg`: condition the EMG of every trial and write envelopes and signal quality.

use crate::emg_stage;
use crate::error::Result;
use crate::output::{quality_json, Outcome};
use crate::plan::Plan;
use std::path::PathBuf;

/// Compute a plan of mode `emg`: the envelopes in each trial's window and their summary.
pub fn compute(plan: &Plan) -> Result<Outcome> {
    let config = &plan.config;
    let session = (0..plan.trials.len())
        .map(|k| {
            let mut t = plan.emg(k).clone();
            t.envelopes = t.envelopes.slice_time(t.window.0, t.window.1)?;
            Ok(t)
        })
        .collect::<Result<Vec<_>>>()?;
    // Everything is computed before anything is written: a failing run leaves old outputs.
    let mut summary = format!("myodyn run '{}' (mode emg)\n", config.run_name());
    let mut trials_json = Vec::new();
    for t in &session {
        summary.push_str(&format!(
            "\ntrial {}: {} channels at {} Hz, {} samples in [{:.4}, {:.4}] s, from {}\n",
            t.trial,
            t.envelopes.n_columns(),
            t.sampling_rate,
            t.envelopes.n_rows(),
            t.envelopes.time()[0],
            t.envelopes.time()[t.envelopes.n_rows() - 1],
            t.file.display()
        ));
        let width = t
            .envelopes
            .labels()
            .iter()
            .map(|l| l.len())
            .max()
            .unwrap_or(7)
            .max(7);
        summary.push_str(&format!(
            "  {:width$}  {:>12}  {:>10}  {:>12}\n",
            "channel", "divisor", "peak", "samples > 1"
        ));
        let mut channels_json = Vec::new();
        for (k, label) in t.envelopes.labels().iter().enumerate() {
            let column = t.envelopes.column(label)?;
            let peak = myodyn_emg::chain::peak(column);
            let divisor = t.peaks.as_ref().map(|p| p[k]);
            let above = t
                .exceedances
                .get(k)
                .map(|e| e.samples_above_one)
                .unwrap_or(0);
            summary.push_str(&format!(
                "  {label:width$}  {:>12}  {:>10.4}  {:>12}\n",
                divisor
                    .map(|d| format!("{d:.5e}"))
                    .unwrap_or_else(|| "none".into()),
                peak,
                if divisor.is_some() {
                    above.to_string()
                } else {
                    "-".into()
                }
            ));
            let mut channel = serde_json::json!({
                "channel": label,
                "divisor": divisor,
                "peak_in_window": peak,
                "samples_above_one": divisor.map(|_| above),
            });
            if let Some(q) = t.quality.as_ref().and_then(|q| q.get(k)) {
                channel["quality"] = quality_json(&q.1);
            }
            channels_json.push(channel);
        }
        if let Some(q) = &t.quality {
            summary.push_str("  signal quality of the raw channels (whole file):\n");
            for line in emg_stage::format_quality(q).lines() {
                summary.push_str(&format!("  {line}\n"));
            }
        }
        let warnings = t.warnings();
        for w in &warnings {
            summary.push_str(&format!("  warning: {w}\n"));
        }
        trials_json.push(serde_json::json!({
            "trial": t.trial,
            "emg_file": t.file,
            "sampling_rate_hz": t.sampling_rate,
            "start_s": t.envelopes.time()[0],
            "stop_s": t.envelopes.time()[t.envelopes.n_rows() - 1],
            "channels": channels_json,
            "warnings": warnings,
        }));
    }
    let dir = &config.output.dir;
    summary.push_str(&format!("\nwrote {}\n", dir.display()));
    Ok(Outcome {
        summary,
        tables: session
            .into_iter()
            .map(|t| (PathBuf::from(&t.trial), "emg_envelopes", t.envelopes))
            .collect(),
        documents: vec![(
            PathBuf::from("emg_summary.json"),
            serde_json::json!({
                "run": config.run_name(),
                "mode": "emg",
                "config": config.source,
                "trials": trials_json,
            }),
        )],
        reports: vec![PathBuf::new()],
        ..Outcome::default()
    })
}
