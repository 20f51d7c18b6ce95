//! `myodyn simulate`: a synthetic dataset with known truth, the ground truth calibration is
//! tested against. From a configuration with a `[simulation]` table and a subject whose muscles
//! have polynomial paths: raw EMG (band-limited noise whose amplitude follows a known
//! excitation, plus offset, mains hum and electrode noise), an MVC trial, kinematics, and the
//! inverse-dynamics moments that the true model produces. Deterministic for a given seed.

use crate::error::{Error, Result};
use crate::trial::load_subject;
use myodyn_emg::{butter, sosfilt, FilterKind};
use myodyn_io::config::{Config, SimulationSection};
use myodyn_io::{write_atomic, write_table, Table};
use myodyn_model::Subject;
use myodyn_muscle::MuscleTendonUnit;
use std::f64::consts::PI;
use std::path::Path;

/// xorshift64* with Box–Muller: a small, fixed generator so files never change with a crate
/// version.
struct Noise(u64);

impl Noise {
    fn new(seed: u64) -> Noise {
        Noise(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1)
    }
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11;
        (bits as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gaussian(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
}

fn cycle_of(sim: &SimulationSection, trial: usize) -> f64 {
    sim.cycle_s * (1.0 + 0.15 * trial as f64)
}

/// Joint angle (rad) and its speed at time t of trial `trial` (0-based).
fn movement(sim: &SimulationSection, trial: usize, t: f64) -> (f64, f64) {
    let (low, high) = (
        sim.min_angle_deg.to_radians(),
        sim.max_angle_deg.to_radians(),
    );
    let w = 2.0 * PI / cycle_of(sim, trial);
    (
        low + (high - low) * (1.0 - (w * t).cos()) / 2.0,
        (high - low) * w * (w * t).sin() / 2.0,
    )
}

fn excitation(sim: &SimulationSection, trial: usize, channel: &str, t: f64) -> f64 {
    let p = sim.excitation[channel];
    let cycles = t / cycle_of(sim, trial) - p.phase;
    let burst = (2.0 * PI * cycles).sin().max(0.0);
    p.baseline + (p.peak - p.baseline) * burst_factor(sim, trial, channel, cycles) * burst * burst
}

/// The factor on burst `cycles.floor()` of `channel` in `trial`: uniform in
/// [1 − burst_variation, 1 + burst_variation], its own draw from the seed (1 without variation).
fn burst_factor(sim: &SimulationSection, trial: usize, channel: &str, cycles: f64) -> f64 {
    if sim.burst_variation == 0.0 {
        return 1.0;
    }
    let channel_index = sim
        .excitation
        .keys()
        .position(|c| c == channel)
        .unwrap_or(0) as u64;
    let burst = cycles.floor() as i64 as u64;
    let mut draw = Noise::new(
        sim.seed ^ ((trial as u64 + 1) << 48) ^ (channel_index << 40) ^ burst.wrapping_mul(0x9E37),
    );
    // The first draws of xorshift from nearby seeds are correlated: skip a few.
    for _ in 0..4 {
        draw.uniform();
    }
    1.0 + sim.burst_variation * (2.0 * draw.uniform() - 1.0)
}

/// Raw EMG of one channel whose RMS follows `amplitude(t)` (V).
fn raw_emg(sim: &SimulationSection, amplitude: &[f64], seed: u64) -> Result<Vec<f64>> {
    let mut noise = Noise::new(seed);
    let white: Vec<f64> = (0..amplitude.len()).map(|_| noise.gaussian()).collect();
    let band = butter(
        4,
        FilterKind::Bandpass(20.0, 450.0_f64.min(0.45 * sim.emg_rate_hz)),
        sim.emg_rate_hz,
    )
    .map_err(|e| Error::new(format!("[simulation] emg_rate_hz: {e}")))?;
    let carrier = sosfilt(&band, &white);
    let rms = (carrier.iter().map(|v| v * v).sum::<f64>() / carrier.len() as f64).sqrt();
    Ok(carrier
        .iter()
        .zip(amplitude)
        .enumerate()
        .map(|(i, (c, a))| {
            let t = i as f64 / sim.emg_rate_hz;
            let hum = sim
                .mains_hz
                .map(|f| sim.mains_amplitude_v * (2.0 * PI * f * t).sin())
                .unwrap_or(0.0);
            sim.offset_v + a * c / rms + hum + sim.noise_v * noise.gaussian()
        })
        .collect())
}

fn channels(sim: &SimulationSection) -> Vec<String> {
    sim.excitation.keys().cloned().collect()
}

fn check(sim: &SimulationSection, subject: &Subject, config: &Config) -> Result<()> {
    let bad = |m: String| Err(Error::in_file(&config.source, m).with_location("[simulation]"));
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if sim.trials == 0
        || !positive(sim.duration_s)
        || !positive(sim.cycle_s)
        || !positive(sim.emg_amplitude_v)
    {
        return bad("trials, duration_s, cycle_s and emg_amplitude_v must be positive".into());
    }
    if !(0.0..1.0).contains(&sim.burst_variation) {
        return bad(format!(
            "burst_variation must lie in [0, 1) (a relative variation of each burst), not {}",
            sim.burst_variation
        ));
    }
    for (channel, p) in &sim.excitation {
        if p.baseline + (p.peak - p.baseline) * (1.0 + sim.burst_variation) > 1.0 {
            return bad(format!(
                "[simulation.excitation] {channel}: its largest burst, baseline + (peak − baseline)·(1 + burst_variation), passes excitation 1"
            ));
        }
    }
    if subject.dofs != [sim.coordinate.clone()] {
        return bad(format!(
            "the subject's dofs must be [\"{}\"], the simulated coordinate",
            sim.coordinate
        ));
    }
    for m in &subject.muscles {
        match &m.path {
            Some(p) if p.coordinates == [sim.coordinate.clone()] => {}
            _ => {
                return bad(format!(
                    "muscle '{}' needs a polynomial path in {} alone",
                    m.name(),
                    sim.coordinate
                ))
            }
        }
        for c in &m.channels {
            if !sim.excitation.contains_key(c) {
                return bad(format!(
                    "muscle '{}' uses channel '{c}', which has no [simulation.excitation] pattern",
                    m.name()
                ));
            }
        }
    }
    for name in sim.true_strength_gain.keys() {
        if !subject.muscles.iter().any(|m| m.name() == name) {
            return bad(format!(
                "true_strength_gain names '{name}', which is not a muscle of the subject"
            ));
        }
    }
    Ok(())
}

/// Generate the dataset into `dir`; returns the summary printed.
pub fn simulate(config: &Config, dir: &Path) -> Result<String> {
    let sim = config.simulation.as_ref().ok_or_else(|| {
        Error::in_file(
            &config.source,
            "myodyn simulate needs a [simulation] table (docs/configuration.md)",
        )
    })?;
    let subject = load_subject(config)?;
    check(sim, &subject, config)?;
    let channel_names = channels(sim);
    let n_emg = (sim.duration_s * sim.emg_rate_hz).round() as usize + 1;
    let n_kin = (sim.duration_s * sim.kinematics_rate_hz).round() as usize + 1;
    let emg_time: Vec<f64> = (0..n_emg).map(|i| i as f64 / sim.emg_rate_hz).collect();
    let kin_time: Vec<f64> = (0..n_kin)
        .map(|i| i as f64 / sim.kinematics_rate_hz)
        .collect();
    let truth_units: Vec<MuscleTendonUnit> = subject
        .muscles
        .iter()
        .map(|m| {
            let mut p = m.unit.parameters.clone();
            p.strength_gain = sim.true_strength_gain.get(m.name()).copied().unwrap_or(1.0);
            MuscleTendonUnit::new(p).map_err(|source| Error::Muscle {
                context: format!("muscle '{}'", m.name()),
                source,
            })
        })
        .collect::<Result<_>>()?;
    let mut files: Vec<(std::path::PathBuf, Table)> = Vec::new();
    let mut summary = format!(
        "myodyn simulate: {} trial(s) of {} s into {}\n",
        sim.trials,
        sim.duration_s,
        dir.display()
    );
    for trial in 0..sim.trials {
        let name = format!("trial_{}", trial + 1);
        let true_channel: Vec<Vec<f64>> = channel_names
            .iter()
            .map(|c| {
                emg_time
                    .iter()
                    .map(|&t| excitation(sim, trial, c, t))
                    .collect()
            })
            .collect();
        let mut raw = Table::new(emg_time.clone(), Vec::new(), Vec::new())?;
        for (k, (c, e)) in channel_names.iter().zip(&true_channel).enumerate() {
            let amplitude: Vec<f64> = e.iter().map(|x| sim.emg_amplitude_v * x).collect();
            raw.push_column(
                c.clone(),
                raw_emg(
                    sim,
                    &amplitude,
                    sim.seed ^ ((trial as u64 + 1) << 32) ^ k as u64,
                )?,
            )?;
        }
        raw.name = format!("simulated raw EMG (V), {name}");
        let mut true_excitation = Table::new(
            emg_time.clone(),
            channel_names.clone(),
            true_channel.clone(),
        )?;
        true_excitation.name = format!("true channel excitations, {name}");
        // The true model: excitation → activation at the EMG rate → kinematics clock → forces.
        let mut moment = vec![0.0; n_kin];
        let mut activations = Table::new(kin_time.clone(), Vec::new(), Vec::new())?;
        for (m, unit) in subject.muscles.iter().zip(&truth_units) {
            let e: Vec<f64> = (0..n_emg)
                .map(|i| {
                    m.channels
                        .iter()
                        .zip(&m.weights)
                        .map(|(c, w)| {
                            w * true_channel
                                [channel_names.iter().position(|n| n == c).expect("checked")][i]
                        })
                        .sum::<f64>()
                })
                .collect();
            let a = m
                .activation
                .simulate(&e, sim.emg_rate_hz)
                .map_err(|source| Error::Activation {
                    muscle: m.name().to_string(),
                    source,
                })?;
            let a_table = Table::new(emg_time.clone(), vec!["a".into()], vec![a])?;
            let a_kin = a_table.interpolate_onto(&kin_time)?.columns()[0].clone();
            let path = m.path.as_ref().expect("checked");
            for (f, &t) in kin_time.iter().enumerate() {
                let (q, q_dot) = movement(sim, trial, t);
                let arm = path.moment_arm(&[q], 0);
                let force = unit.tendon_force(a_kin[f], path.length(&[q]), -arm * q_dot);
                moment[f] += arm * force;
            }
            activations.push_column(m.name().to_string(), a_kin)?;
        }
        let angle: Vec<f64> = kin_time
            .iter()
            .map(|&t| movement(sim, trial, t).0.to_degrees())
            .collect();
        let mut kinematics =
            Table::new(kin_time.clone(), vec![sim.coordinate.clone()], vec![angle])?;
        kinematics.in_degrees = true;
        kinematics.name = format!("simulated kinematics, {name}");
        let mut id = Table::new(
            kin_time.clone(),
            vec![format!("{}_moment", sim.coordinate)],
            vec![moment],
        )?;
        id.name = format!("inverse dynamics of the true model (N·m), {name}");
        activations.name = format!("true activations, {name}");
        let peak = id.columns()[0].iter().map(|v| v.abs()).fold(0.0, f64::max);
        summary.push_str(&format!(
            "  {name}: cycle {:.2} s, peak moment {peak:.2} N·m\n",
            cycle_of(sim, trial)
        ));
        files.push((dir.join(&name).join("emg.sto"), raw));
        files.push((dir.join(&name).join("kinematics.mot"), kinematics));
        files.push((dir.join(&name).join("inverse_dynamics.sto"), id));
        files.push((
            dir.join("truth").join(format!("{name}_excitations.sto")),
            true_excitation,
        ));
        files.push((
            dir.join("truth").join(format!("{name}_activations.sto")),
            activations,
        ));
    }
    // MVC: every channel at full excitation.
    let n_mvc = (sim.mvc_duration_s * sim.emg_rate_hz).round() as usize + 1;
    let mvc_time: Vec<f64> = (0..n_mvc).map(|i| i as f64 / sim.emg_rate_hz).collect();
    let mut mvc = Table::new(mvc_time, Vec::new(), Vec::new())?;
    for (k, c) in channel_names.iter().enumerate() {
        mvc.push_column(
            c.clone(),
            raw_emg(
                sim,
                &vec![sim.emg_amplitude_v; n_mvc],
                sim.seed ^ 0xABCD_0000 ^ k as u64,
            )?,
        )?;
    }
    mvc.name = "simulated MVC (all channels at excitation 1)".into();
    files.push((dir.join("mvc.sto"), mvc));
    let truth = serde_json::json!({
        "generated_by": "myodyn simulate",
        "config": config.source,
        "seed": sim.seed,
        "true_strength_gain": subject.muscles.iter().map(|m| (m.name().to_string(), sim.true_strength_gain.get(m.name()).copied().unwrap_or(1.0))).collect::<std::collections::BTreeMap<_, _>>(),
        "channels": channel_names,
        "emg_amplitude_v_at_full_excitation": sim.emg_amplitude_v,
    });
    for (path, table) in &files {
        write_table(path, table)?;
    }
    let text = serde_json::to_string_pretty(&truth).map_err(|e| Error::json("truth.json", e))?;
    write_atomic(&dir.join("truth").join("truth.json"), text.as_bytes())?;
    summary.push_str(&format!(
        "wrote {} files and truth/truth.json\n",
        files.len()
    ));
    Ok(summary)
}
