//! The table every stage exchanges: a time column (s) plus named columns of f64.

use crate::error::{Error, Result};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq)]
/// A time column and named columns of equal length.
pub struct Table {
    /// A name for the table (the first header line of an OpenSim file, or the file stem).
    pub name: String,
    /// Label of the time column as found in the file ("time" when there was none).
    pub time_label: String,
    time: Vec<f64>,
    labels: Vec<String>,
    columns: Vec<Vec<f64>>,
    /// `inDegrees=yes` in an OpenSim header: rotational columns are in degrees.
    pub in_degrees: bool,
    /// Physical unit per column, where the file says (C3D analogs).
    pub units: Vec<Option<String>>,
    /// The file the table came from, for error messages of later stages.
    pub source: Option<PathBuf>,
    /// Things a reader tolerated but a user should know (e.g. a wrong nColumns in a header).
    pub notes: Vec<String>,
    /// The file line of every row, for a text file, so that a later error can name the line.
    pub data_lines: FileLines,
}

/// The file line of each row of a table read from a text file (shared, not copied, by the
/// tables selected from it). It takes no part in comparing tables: two tables with the same
/// data are equal wherever they came from.
#[derive(Debug, Clone, Default)]
pub struct FileLines(pub Option<std::sync::Arc<Vec<usize>>>);

impl PartialEq for FileLines {
    fn eq(&self, _: &FileLines) -> bool {
        true
    }
}

impl Table {
    /// Build a table, checking that every column has one value per time, labels are unique
    /// and time strictly increases.
    pub fn new(time: Vec<f64>, labels: Vec<String>, columns: Vec<Vec<f64>>) -> Result<Table> {
        if labels.len() != columns.len() {
            return Err(Error::new(format!(
                "{} labels for {} columns",
                labels.len(),
                columns.len()
            )));
        }
        for (label, column) in labels.iter().zip(&columns) {
            if column.len() != time.len() {
                return Err(Error::new(format!(
                    "column '{label}' has {} values but the time column has {}",
                    column.len(),
                    time.len()
                )));
            }
        }
        check_unique_labels(&labels)?;
        check_time(&time)?;
        let units = vec![None; labels.len()];
        Ok(Table {
            name: String::new(),
            time_label: "time".to_string(),
            time,
            labels,
            columns,
            in_degrees: false,
            units,
            source: None,
            notes: Vec::new(),
            data_lines: FileLines::default(),
        })
    }

    /// Where row `row` (0-based) is: "line N" of its file when the table was read from a text
    /// file, else "data row N" (1-based).
    pub fn row_location(&self, row: usize) -> String {
        match self.data_lines.0.as_ref().and_then(|l| l.get(row)) {
            Some(line) => format!("line {line}"),
            None => format!("data row {}", row + 1),
        }
    }

    /// The time column (s).
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// The column labels, in order.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The columns, in the order of the labels.
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.columns
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.time.len()
    }

    /// Number of columns besides time.
    pub fn n_columns(&self) -> usize {
        self.labels.len()
    }

    fn described(&self, err: Error) -> Error {
        match &self.source {
            Some(path) => err.with_path(path),
            None => err,
        }
    }

    /// Index of a column by its label — or, for a coordinate, by the path OpenSim 4's states
    /// and Moco tables label it with (`knee_angle_r` finds `/jointset/knee_r/knee_angle_r/value`
    /// where no column is called `knee_angle_r`); the error lists the labels that do exist.
    pub fn index_of(&self, label: &str) -> Result<usize> {
        if let Some(index) = self.labels.iter().position(|l| l == label) {
            return Ok(index);
        }
        let mut paths = self
            .labels
            .iter()
            .enumerate()
            .filter(|(_, l)| coordinate_of_path(l) == Some(label));
        match (paths.next(), paths.next()) {
            (Some((index, _)), None) => Ok(index),
            _ => {
                // The same name but for case or surrounding spaces: a mistyped channel. Or the
                // name an acquisition system prefixes (Nexus's C3D `Voltage.RTA`, EMGworks'
                // `Sensor 1: EMG 1`, a device's `… - Fx`), where one label ends with it.
                let wanted = label.trim();
                // (And the other way round: `Voltage.RTA` asked of a file that says `RTA`.)
                let ends_with = |long: &str, short: &str| {
                    [".", ":", " - ", " "].iter().any(|separator| {
                        long.len() > short.len() + separator.len()
                            && long.is_char_boundary(long.len() - short.len())
                            && long[long.len() - short.len()..].eq_ignore_ascii_case(short)
                            && long[..long.len() - short.len()].ends_with(separator)
                    })
                };
                let prefixed: Vec<&String> = if wanted.is_empty() {
                    Vec::new()
                } else {
                    self.labels
                        .iter()
                        .filter(|l| {
                            let l = l.trim();
                            !l.is_empty() && (ends_with(l, wanted) || ends_with(wanted, l))
                        })
                        .collect()
                };
                let near = self
                    .labels
                    .iter()
                    .find(|l| l.trim().eq_ignore_ascii_case(wanted))
                    .or(match prefixed.as_slice() {
                        [one] => Some(*one),
                        _ => None,
                    })
                    .map(|l| format!(" (did you mean '{l}'?)"))
                    .unwrap_or_default();
                Err(self.described(Error::new(format!(
                    "no column '{label}'{near}; the columns are: {}",
                    self.labels.join(", ")
                ))))
            }
        }
    }

    /// The values of a column by its label.
    pub fn column(&self, label: &str) -> Result<&[f64]> {
        Ok(&self.columns[self.index_of(label)?])
    }

    /// A column by label, to change in place.
    pub fn column_mut(&mut self, label: &str) -> Result<&mut Vec<f64>> {
        let index = self.index_of(label)?;
        Ok(&mut self.columns[index])
    }

    /// Append a column; its label must be new and it must have one value per row.
    pub fn push_column(&mut self, label: impl Into<String>, values: Vec<f64>) -> Result<()> {
        let label = label.into();
        if self.labels.contains(&label) {
            return Err(self.described(Error::new(format!("duplicate column label '{label}'"))));
        }
        if values.len() != self.time.len() {
            return Err(self.described(Error::new(format!(
                "column '{label}' has {} values but the table has {} rows",
                values.len(),
                self.time.len()
            ))));
        }
        self.labels.push(label);
        self.columns.push(values);
        self.units.push(None);
        Ok(())
    }

    /// The sampling rate (Hz) if the time steps are uniform within `relative_tolerance` of
    /// the mean step; otherwise an error naming the first irregular row (1-based data row).
    pub fn uniform_rate(&self, relative_tolerance: f64) -> Result<f64> {
        if self.time.len() < 2 {
            return Err(self.described(Error::new(format!(
                "a sampling rate needs at least 2 rows, the table has {}",
                self.time.len()
            ))));
        }
        let n = self.time.len();
        let mean_step = (self.time[n - 1] - self.time[0]) / (n - 1) as f64;
        // Against the median step: one gap inflates the mean, and every row would differ
        // from it but the gap's.
        let mut steps: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        let middle = steps.len() / 2;
        let typical_step = *steps.select_nth_unstable_by(middle, f64::total_cmp).1;
        for i in 1..n {
            let step = self.time[i] - self.time[i - 1];
            if (step - typical_step).abs() > relative_tolerance * typical_step {
                return Err(self.described(
                    Error::new(format!(
                        "time step {} s from t = {} s to t = {} s differs from the typical (median) step {} s by more than {:.3} %: the sampling is not uniform (rows missing, or a jittered clock)",
                        short(step),
                        short(self.time[i - 1]),
                        short(self.time[i]),
                        short(typical_step),
                        relative_tolerance * 100.0
                    ))
                    .with_location(self.row_location(i)),
                ));
            }
        }
        Ok(1.0 / mean_step)
    }

    /// The rows with `start <= time <= stop` (an error if none).
    pub fn slice_time(&self, start: f64, stop: f64) -> Result<Table> {
        let first = self.time.partition_point(|&t| t < start);
        let end = self.time.partition_point(|&t| t <= stop);
        if first >= end {
            return Err(self.described(Error::new(format!(
                "no rows in the time window [{start}, {stop}] s; the table covers [{}, {}] s",
                self.time.first().copied().unwrap_or(f64::NAN),
                self.time.last().copied().unwrap_or(f64::NAN)
            ))));
        }
        let mut sliced = self.clone();
        sliced.time = self.time[first..end].to_vec();
        sliced.data_lines = FileLines(
            self.data_lines
                .0
                .as_ref()
                .and_then(|l| l.get(first..end))
                .map(|l| std::sync::Arc::new(l.to_vec())),
        );
        sliced.columns = self
            .columns
            .iter()
            .map(|c| c[first..end].to_vec())
            .collect();
        Ok(sliced)
    }

    /// Linear interpolation of every column onto `times`, which must lie inside the table's
    /// time range (no extrapolation: a time outside is an error naming it).
    pub fn interpolate_onto(&self, times: &[f64]) -> Result<Table> {
        check_time(times)?;
        let (t0, t1) = match (self.time.first(), self.time.last()) {
            (Some(&a), Some(&b)) => (a, b),
            _ => return Err(self.described(Error::new("cannot interpolate an empty table"))),
        };
        // A tolerance of a millionth of a step absorbs clocks printed with rounded digits.
        let slack = if self.time.len() > 1 {
            1e-6 * (t1 - t0) / (self.time.len() - 1) as f64
        } else {
            0.0
        };
        if let Some(&bad) = times.iter().find(|&&t| t < t0 - slack || t > t1 + slack) {
            return Err(self.described(Error::new(format!(
                "cannot interpolate at t = {bad} s: the table covers only [{t0}, {t1}] s"
            ))));
        }
        let weights: Vec<(usize, f64)> = times
            .iter()
            .map(|&t| interpolation_weight(&self.time, t))
            .collect();
        let columns = self
            .columns
            .iter()
            .map(|column| {
                weights
                    .iter()
                    .map(|&(i, w)| {
                        if w == 0.0 {
                            column[i]
                        } else {
                            column[i] + w * (column[i + 1] - column[i])
                        }
                    })
                    .collect()
            })
            .collect();
        let mut out = self.clone();
        out.time = times.to_vec();
        out.columns = columns;
        // Interpolated rows are no line of the file.
        out.data_lines = FileLines::default();
        Ok(out)
    }

    /// Convert the columns for which `is_rotational(label)` holds from degrees to radians and
    /// clear `in_degrees`. Translations (e.g. `pelvis_tx`) must be excluded by the caller.
    pub fn degrees_to_radians(&mut self, is_rotational: impl Fn(&str) -> bool) {
        if !self.in_degrees {
            return;
        }
        for (label, column) in self.labels.iter().zip(self.columns.iter_mut()) {
            if is_rotational(label) {
                column.iter_mut().for_each(|v| *v = v.to_radians());
            }
        }
        self.in_degrees = false;
    }

    /// The table taken apart: its time, labels and columns (the rest dropped).
    pub fn into_parts(self) -> (Vec<f64>, Vec<String>, Vec<Vec<f64>>) {
        (self.time, self.labels, self.columns)
    }

    /// Keep only the named columns, in the order given.
    pub fn select(&self, labels: &[String]) -> Result<Table> {
        let indices = labels
            .iter()
            .map(|l| self.index_of(l))
            .collect::<Result<Vec<_>>>()?;
        // Field by field: cloning the whole table first would copy every column it drops.
        Ok(Table {
            name: self.name.clone(),
            time_label: self.time_label.clone(),
            time: self.time.clone(),
            labels: labels.to_vec(),
            columns: indices.iter().map(|&i| self.columns[i].clone()).collect(),
            in_degrees: self.in_degrees,
            units: indices.iter().map(|&i| self.units[i].clone()).collect(),
            source: self.source.clone(),
            notes: self.notes.clone(),
            data_lines: self.data_lines.clone(),
        })
    }
}

/// The coordinate that a column label of OpenSim 4's states and Moco tables names by its path
/// (`knee_angle_r` of `/jointset/walker_knee_r/knee_angle_r/value`); None for other labels
/// (a coordinate's `/speed`, a muscle's state).
pub fn coordinate_of_path(label: &str) -> Option<&str> {
    let inner = label.strip_prefix("/jointset/")?.strip_suffix("/value")?;
    let (joint, coordinate) = inner.split_once('/')?;
    (!joint.is_empty() && !coordinate.is_empty() && !coordinate.contains('/')).then_some(coordinate)
}

/// A time for a message: nine decimals at most (a printed clock's own digits, not the binary
/// rounding of its sum).
fn short(seconds: f64) -> String {
    // A corrupted clock's 1e308 in scientific notation, not three hundred digits.
    if seconds.abs() >= 1e9 {
        return format!("{seconds:e}");
    }
    let text = format!("{seconds:.9}");
    let text = text.trim_end_matches('0');
    text.strip_suffix('.').unwrap_or(text).to_string()
}

/// Index `i` and weight `w` such that the value at `t` is `y[i] + w (y[i+1] - y[i])`.
fn interpolation_weight(time: &[f64], t: f64) -> (usize, f64) {
    let n = time.len();
    if n == 1 || t <= time[0] {
        return (0, 0.0);
    }
    if t >= time[n - 1] {
        return (n - 1, 0.0);
    }
    let upper = time.partition_point(|&x| x <= t);
    let i = upper - 1;
    if time[i] == t {
        return (i, 0.0);
    }
    (i, (t - time[i]) / (time[i + 1] - time[i]))
}

fn check_unique_labels(labels: &[String]) -> Result<()> {
    for (i, label) in labels.iter().enumerate() {
        if let Some(j) = labels[..i].iter().position(|l| l == label) {
            return Err(Error::new(format!(
                "duplicate column label '{label}' (columns {} and {})",
                j + 2,
                i + 2
            )));
        }
    }
    Ok(())
}

fn check_time(time: &[f64]) -> Result<()> {
    for (i, &t) in time.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::new(format!("time value {t} is not a finite number"))
                .with_location(format!("data row {}", i + 1)));
        }
        if i > 0 && t <= time[i - 1] {
            let what = if t == time[i - 1] {
                "repeats"
            } else {
                "goes back from"
            };
            return Err(Error::new(format!(
                "time {t} s {what} the previous row's {} s: time must increase strictly",
                time[i - 1]
            ))
            .with_location(format!("data row {}", i + 1)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Table {
        Table::new(
            vec![0.0, 0.1, 0.2, 0.3],
            vec!["a".into(), "b".into()],
            vec![vec![0.0, 1.0, 2.0, 3.0], vec![5.0, 5.0, 6.0, 8.0]],
        )
        .unwrap()
    }

    #[test]
    fn lookup_lists_existing_labels() {
        let err = table().column("c").unwrap_err();
        assert!(err.message.contains("no column 'c'"));
        assert!(err.message.contains("a, b"));
        assert!(!err.message.contains("did you mean"));
        let err = table().column("A ").unwrap_err();
        assert!(
            err.message.contains("no column 'A ' (did you mean 'a'?)"),
            "{err}"
        );
        let prefixed = Table::new(
            vec![0.0],
            vec![
                "Voltage.RTA".into(),
                "Voltage.LTA".into(),
                "Sensor 2: EMG 2".into(),
            ],
            vec![vec![0.0], vec![0.0], vec![0.0]],
        )
        .unwrap();
        let err = prefixed.column("rta").unwrap_err();
        assert!(
            err.message.contains("(did you mean 'Voltage.RTA'?)"),
            "{err}"
        );
        let err = prefixed.column("EMG 2").unwrap_err();
        assert!(
            err.message.contains("(did you mean 'Sensor 2: EMG 2'?)"),
            "{err}"
        );
        // Not after a separator, or two labels end with it: no guess.
        let err = prefixed.column("TA").unwrap_err();
        assert!(!err.message.contains("did you mean"), "{err}");
        let two = Table::new(
            vec![0.0],
            vec!["Plate 1 - Fx".into(), "Plate 2 - Fx".into()],
            vec![vec![0.0], vec![0.0]],
        )
        .unwrap();
        let err = two.column("Fx").unwrap_err();
        assert!(!err.message.contains("did you mean"), "{err}");
    }

    #[test]
    fn coordinates_are_found_by_their_opensim_paths() {
        let t = Table::new(
            vec![0.0, 0.01],
            vec![
                "/jointset/walker_knee_r/knee_angle_r/value".into(),
                "/jointset/walker_knee_r/knee_angle_r/speed".into(),
                "/jointset/ankle_r/ankle_angle_r/value".into(),
                "ankle_angle_r".into(),
                "/forceset/soleus_r/activation".into(),
            ],
            vec![
                vec![0.1, 0.2],
                vec![1.0, 2.0],
                vec![3.0, 4.0],
                vec![5.0, 6.0],
                vec![0.0; 2],
            ],
        )
        .unwrap();
        assert_eq!(t.column("knee_angle_r").unwrap(), &[0.1, 0.2]);
        // A column of the very name comes first.
        assert_eq!(t.column("ankle_angle_r").unwrap(), &[5.0, 6.0]);
        // Speeds and muscle states are not coordinates' values.
        assert!(t.column("soleus_r").is_err());
        let selected = t.select(&["knee_angle_r".into()]).unwrap();
        assert_eq!(selected.labels(), &["knee_angle_r".to_string()]);
        assert_eq!(
            coordinate_of_path("/jointset/hip_r/hip_flexion_r/value"),
            Some("hip_flexion_r")
        );
        for other in [
            "/jointset//x/value",
            "/jointset/j/a/b/value",
            "/jointset/j/x/speed",
            "x",
        ] {
            assert_eq!(coordinate_of_path(other), None, "{other}");
        }
        // Two paths to one name (no model has them) are not guessed between.
        let twice = Table::new(
            vec![0.0],
            vec!["/jointset/a/x/value".into(), "/jointset/b/x/value".into()],
            vec![vec![1.0], vec![2.0]],
        )
        .unwrap();
        assert!(twice.column("x").is_err());
    }

    #[test]
    fn rate_and_irregular_row() {
        assert!((table().uniform_rate(1e-6).unwrap() - 10.0).abs() < 1e-9);
        let t = Table::new(vec![0.0, 0.1, 0.25, 0.3], vec![], vec![]).unwrap();
        let err = t.uniform_rate(0.01).unwrap_err();
        assert_eq!(err.location.as_deref(), Some("data row 3"));
        // One second of rows missing from a 1 kHz recording: the gap is blamed, not row 2
        // (as against the mean step, which the gap inflates).
        let time: Vec<f64> = (0..3000)
            .filter(|i| !(1200..2200).contains(i))
            .map(|i| i as f64 / 1000.0)
            .collect();
        let err = Table::new(time, vec![], vec![])
            .unwrap()
            .uniform_rate(1e-3)
            .unwrap_err();
        assert_eq!(err.location.as_deref(), Some("data row 1201"), "{err}");
    }

    #[test]
    fn interpolation_is_exact_at_samples_and_linear_between() {
        let t = table();
        let same = t.interpolate_onto(t.time()).unwrap();
        assert_eq!(same.columns(), t.columns());
        let mid = t.interpolate_onto(&[0.05, 0.25]).unwrap();
        assert!((mid.column("a").unwrap()[0] - 0.5).abs() < 1e-12);
        assert!((mid.column("b").unwrap()[1] - 7.0).abs() < 1e-12);
        assert!(t.interpolate_onto(&[0.31]).is_err());
    }

    #[test]
    fn slicing_and_time_checks() {
        let s = table().slice_time(0.1, 0.2).unwrap();
        assert_eq!(s.time(), &[0.1, 0.2]);
        assert!(table().slice_time(1.0, 2.0).is_err());
        let err = Table::new(vec![0.0, 0.1, 0.1], vec![], vec![]).unwrap_err();
        assert!(err.message.contains("repeats"));
        let err = Table::new(
            vec![0.0],
            vec!["x".into(), "x".into()],
            vec![vec![1.0], vec![2.0]],
        )
        .unwrap_err();
        assert!(err.message.contains("duplicate column label 'x'"));
    }
}
