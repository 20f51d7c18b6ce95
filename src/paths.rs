//! `myodyn fit-paths`: a subject's polynomial muscle paths fitted to a coordinate sweep of its
//! OpenSim model (`scripts/opensim_sweep.py`), so that OpenSim is needed once per model and
//! trials then need only their kinematics. The fitting is `myodyn_model::path_fit`; this module
//! reads the sweep, fits every muscle of the subject that the sweep has (in parallel) and
//! writes the subject with its paths.

use crate::error::{Error, Result};
use crate::trial::{bounded, MAX_ANGLE_RAD, MAX_LENGTH_M, MAX_MOMENT_ARM_M};
use myodyn_io::{read_table, write_atomic, ReadOptions, Table};
use myodyn_model::path_fit::{fit_path, PathFit};
use myodyn_model::stiffness::CROSSES_JOINT_M;
use myodyn_model::subject::subject_to_toml;
use rayon::prelude::*;
use std::path::Path;

/// What a fit made: the subject file's text and, per fitted muscle, its fit.
#[derive(Debug, Clone)]
pub struct FittedPaths {
    /// The subject with its paths, as a subject file.
    pub subject_text: String,
    /// (muscle, fit) in subject order.
    pub fits: Vec<(String, PathFit)>,
    /// Muscles of the subject the sweep does not have or whose length no swept coordinate
    /// changes: left as they were, with the reason.
    pub left_as_they_were: Vec<(String, String)>,
}

/// Read a sweep folder: the coordinates (rad) and, per swept coordinate, the moment-arm table,
/// with the lengths; every table on the same samples.
fn read_sweep(dir: &Path) -> Result<(Table, Table, Vec<Table>)> {
    let read = |name: &str| -> Result<Table> {
        let path = dir.join(name);
        if !path.exists() {
            return Err(Error::in_file(
                &path,
                "file does not exist: a sweep folder holds coordinates.sto, muscle_tendon_lengths.sto and moment_arms_<coordinate>.sto, as `python scripts/opensim_sweep.py MODEL -o DIR --coordinates …` writes them",
            ));
        }
        Ok(read_table(&path, &ReadOptions::default())?)
    };
    let mut coordinates = read("coordinates.sto")?;
    // Sweeps in degrees are converted (every swept coordinate is an angle).
    coordinates.degrees_to_radians(|_| true);
    let lengths = read("muscle_tendon_lengths.sto")?;
    let arms = coordinates
        .labels()
        .iter()
        .map(|c| read(&format!("moment_arms_{c}.sto")))
        .collect::<Result<Vec<_>>>()?;
    for (label, values) in coordinates.labels().iter().zip(coordinates.columns()) {
        let (low, high) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        if high - low <= 1e-6 || (high - low).is_nan() {
            return Err(Error::in_file(
                coordinates.source.as_deref().unwrap_or(dir),
                format!(
                    "coordinate '{label}' does not vary over the sweep ({low} rad in every sample): there is nothing to fit a path against — sweep it, or leave it out of --coordinates"
                ),
            ));
        }
    }
    // A sweep's numbers within what a body has, like a trial's (a corrupted file's 4e214 m
    // moment arm would make the fit overflow).
    bounded(
        &coordinates,
        coordinates.labels().iter(),
        MAX_ANGLE_RAD,
        "a joint angle",
        "rad",
    )?;
    bounded(
        &lengths,
        lengths.labels().iter(),
        MAX_LENGTH_M,
        "a muscle-tendon length",
        "m",
    )?;
    for table in &arms {
        bounded(
            table,
            table.labels().iter(),
            MAX_MOMENT_ARM_M,
            "a moment arm",
            "m",
        )?;
    }
    for table in std::iter::once(&lengths).chain(&arms) {
        if table.n_rows() != coordinates.n_rows() {
            return Err(Error::in_file(
                table.source.as_deref().unwrap_or(dir),
                format!(
                    "{} samples, but coordinates.sto has {}: every table of a sweep has one row per sample",
                    table.n_rows(),
                    coordinates.n_rows()
                ),
            ));
        }
    }
    Ok((coordinates, lengths, arms))
}

/// Fit the paths of `subject_file`'s muscles to the sweep in `sweep_dir`, each in the swept
/// coordinates whose moment arm exceeds 0.1 mm somewhere, of total degree ≤ `max_degree`.
pub fn fit_paths(sweep_dir: &Path, subject_file: &Path, max_degree: u32) -> Result<FittedPaths> {
    if !(1..=10).contains(&max_degree) {
        return Err(Error::new(format!(
            "--max-degree {max_degree}: expected 1 to 10"
        )));
    }
    let text = std::fs::read_to_string(subject_file).map_err(|e| Error::io(subject_file, &e))?;
    let mut subject = myodyn_model::Subject::parse(&text, &subject_file.display().to_string())
        .map_err(|source| Error::Model { path: None, source })?;
    let (coordinates, lengths, arms) = read_sweep(sweep_dir)?;
    let mut left_as_they_were = Vec::new();
    let mut jobs = Vec::new();
    for (i, m) in subject.muscles.iter().enumerate() {
        let name = m.name().to_string();
        let Ok(length) = lengths.column(&name) else {
            left_as_they_were.push((name, "not in the sweep".to_string()));
            continue;
        };
        let mut crossed = Vec::new();
        for (j, table) in arms.iter().enumerate() {
            let arm = table.column(&name)?;
            if arm.iter().any(|r| r.abs() > CROSSES_JOINT_M) {
                crossed.push((j, arm));
            }
        }
        if crossed.is_empty() {
            left_as_they_were.push((
                name,
                "crosses none of the swept coordinates (no moment arm above 0.1 mm)".to_string(),
            ));
            continue;
        }
        jobs.push((i, name, length, crossed));
    }
    let fits = jobs
        .par_iter()
        .map(|(i, name, length, crossed)| {
            let names: Vec<String> = crossed
                .iter()
                .map(|(j, _)| coordinates.labels()[*j].clone())
                .collect();
            let q: Vec<&[f64]> = crossed
                .iter()
                .map(|(j, _)| coordinates.columns()[*j].as_slice())
                .collect();
            let r: Vec<&[f64]> = crossed.iter().map(|(_, a)| *a).collect();
            fit_path(
                &names,
                &q,
                length,
                &r,
                max_degree,
                &format!("muscle '{name}'"),
            )
            .map(|fit| (*i, name.clone(), fit))
            .map_err(|source| Error::Model {
                path: Some(sweep_dir.to_path_buf()),
                source,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut comments = std::collections::BTreeMap::new();
    for (i, name, fit) in &fits {
        subject.muscles[*i].path = Some(fit.path.clone());
        comments.insert(
            name.clone(),
            vec![format!(
                "path fitted by myodyn fit-paths (degree {}, {} terms): held-out length error RMS {:.4} mm, max {:.4} mm; moment arm RMS {:.4} mm, max {:.4} mm",
                fit.degree,
                fit.path.terms.len(),
                1e3 * fit.length_rms_m,
                1e3 * fit.length_max_m,
                1e3 * fit.moment_arm_rms_m,
                1e3 * fit.moment_arm_max_m
            )],
        );
    }
    let header = vec![
        format!(
            "{} with polynomial paths fitted by `myodyn fit-paths {}` to {} samples (held out: every fifth)",
            subject_file.display(),
            sweep_dir.display(),
            coordinates.n_rows()
        ),
        format!("swept coordinates (rad): {}", coordinates.labels().join(", ")),
    ];
    let subject_text = subject_to_toml(&subject, &header, &comments);
    Ok(FittedPaths {
        subject_text,
        fits: fits.into_iter().map(|(_, n, f)| (n, f)).collect(),
        left_as_they_were,
    })
}

/// The fit errors as CSV (one row per muscle, mm).
pub fn fit_csv(fitted: &FittedPaths) -> String {
    let mut out = String::from("muscle,coordinates,degree,terms,held_out_samples,length_rms_mm,length_max_mm,moment_arm_rms_mm,moment_arm_max_mm\n");
    for (name, f) in &fitted.fits {
        out.push_str(&format!(
            "{name},{},{},{},{},{},{},{},{}\n",
            f.path.coordinates.join(";"),
            f.degree,
            f.path.terms.len(),
            f.held_out,
            1e3 * f.length_rms_m,
            1e3 * f.length_max_m,
            1e3 * f.moment_arm_rms_m,
            1e3 * f.moment_arm_max_m
        ));
    }
    out
}

/// Write the subject (after checking that it reads back) and `<output>.fit.csv`; returns the
/// summary: one line per muscle and the worst errors.
pub fn write_fitted_paths(fitted: &FittedPaths, output: &Path) -> Result<String> {
    myodyn_model::Subject::parse(&fitted.subject_text, &output.display().to_string())
        .map_err(|source| Error::Model { path: None, source })?;
    let csv_path = output.with_extension("fit.csv");
    write_atomic(output, fitted.subject_text.as_bytes())?;
    write_atomic(&csv_path, fit_csv(fitted).as_bytes())?;
    let mut out = format!(
        "{:<16} {:<48} {:>6} {:>6} {:>10} {:>10} {:>10} {:>10}\n",
        "muscle", "coordinates", "degree", "terms", "l RMS mm", "l max mm", "r RMS mm", "r max mm"
    );
    for (name, f) in &fitted.fits {
        out.push_str(&format!(
            "{:<16} {:<48} {:>6} {:>6} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
            name,
            f.path.coordinates.join(", "),
            f.degree,
            f.path.terms.len(),
            1e3 * f.length_rms_m,
            1e3 * f.length_max_m,
            1e3 * f.moment_arm_rms_m,
            1e3 * f.moment_arm_max_m
        ));
    }
    let worst = |pick: fn(&PathFit) -> f64| {
        fitted
            .fits
            .iter()
            .map(|(n, f)| (n.as_str(), pick(f)))
            .fold(("", 0.0), |b, x| if x.1 > b.1 { x } else { b })
    };
    let (lw, l) = worst(|f| f.length_rms_m);
    let (rw, r) = worst(|f| f.moment_arm_rms_m);
    out.push_str(&format!(
        "\nworst held-out RMS: length {:.4} mm ({lw}), moment arm {:.4} mm ({rw})\n",
        1e3 * l,
        1e3 * r
    ));
    let above: Vec<&str> = fitted
        .fits
        .iter()
        .filter(|(_, f)| {
            f.length_rms_m > myodyn_model::path_fit::LENGTH_TOLERANCE_M
                || f.moment_arm_rms_m > myodyn_model::path_fit::MOMENT_ARM_TOLERANCE_M
        })
        .map(|(n, _)| n.as_str())
        .collect();
    if !above.is_empty() {
        out.push_str(&format!(
            "warning: {} fit(s) above 0.1 mm length or 1 mm moment-arm RMS: {} — sweep more samples or every coordinate the muscles' lengths depend on (e.g. the subtalar angle), or raise --max-degree\n",
            above.len(),
            above.join(", ")
        ));
    }
    for (name, why) in &fitted.left_as_they_were {
        out.push_str(&format!("left as it was: {name}: {why}\n"));
    }
    out.push_str(&format!(
        "wrote {} and {}\n",
        output.display(),
        csv_path.display()
    ));
    Ok(out)
}
