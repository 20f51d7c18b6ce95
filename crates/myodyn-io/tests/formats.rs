//! myodyn-io on the shipped real files, against ezc3d for C3D, and on bad input: every error
//! must name the file and the place.

use myodyn_io::{read_table, write_sto, ReadOptions, Table};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("data")
        .join(rel)
}

fn read(rel: &str) -> Table {
    read_table(&data(rel), &ReadOptions::default()).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_formats");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn read_text(name: &str, text: &str) -> Result<Table, myodyn_io::Error> {
    let path = scratch(name);
    std::fs::write(&path, text).unwrap();
    read_table(&path, &ReadOptions::default())
}

#[test]
fn arm26_kinematics_in_degrees() {
    let t = read("arm26/arm26_InverseKinematics.mot");
    assert_eq!((t.n_rows(), t.n_columns()), (121, 2));
    assert!(t.in_degrees);
    assert_eq!(t.labels(), &["r_shoulder_elev", "r_elbow_flex"]);
    assert_eq!(t.time()[0], 0.0);
    assert_eq!(t.time()[120], 1.0);
    assert_eq!(t.column("r_elbow_flex").unwrap()[1], 0.01417949);
    let mut radians = t.clone();
    radians.degrees_to_radians(|_| true);
    assert!(
        (radians.column("r_elbow_flex").unwrap()[1] - 0.01417949f64.to_radians()).abs() < 1e-15
    );
    assert!(!radians.in_degrees);
}

#[test]
fn arm26_inverse_dynamics() {
    let t = read("arm26/arm26_InverseDynamics_filtered.sto");
    assert_eq!((t.n_rows(), t.n_columns()), (121, 2));
    assert!(!t.in_degrees);
    assert_eq!(t.time()[0], -0.0000002);
    assert_eq!(t.time()[120], 0.9999994);
    assert_eq!(t.column("r_elbow_flex_moment").unwrap()[1], 0.096113);
    assert!((t.uniform_rate(1e-3).unwrap() - 120.0).abs() < 1e-3);
}

#[test]
fn lower_limb_envelopes_with_nonstandard_header() {
    let t = read("gait_lowerlimb/walk36/emgFilt.sto");
    assert_eq!((t.n_rows(), t.n_columns()), (6097, 9));
    assert_eq!(t.labels()[0], "soleus_r");
    assert_eq!(t.labels()[8], "vas_med_r");
    assert_eq!(t.time()[6096], 60.96);
    assert_eq!(t.column("soleus_r").unwrap()[0], 0.070021);
    assert_eq!(t.column("vas_med_r").unwrap()[1], 0.006499);
}

#[test]
fn lower_limb_inverse_dynamics() {
    let t = read("gait_lowerlimb/walk36/id.sto");
    assert_eq!((t.n_rows(), t.n_columns()), (6097, 23));
    assert_eq!(t.time()[0], 0.0);
    assert_eq!(t.time()[6096], 60.96);
    assert!(t.column("ankle_angle_r_moment").is_ok());
    assert!((t.uniform_rate(1e-6).unwrap() - 100.0).abs() < 1e-6);
}

#[test]
fn c3d_analogs_match_ezc3d() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("tests/fixtures/c3d_ezc3d.json");
    let fixture: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for file in fixture["files"].as_array().unwrap() {
        let name = file["file"].as_str().unwrap();
        let t = read(&format!("c3d/{name}"));
        let samples = file["samples"].as_u64().unwrap() as usize;
        let rate = file["rate_hz"].as_f64().unwrap();
        assert_eq!(t.n_rows(), samples, "{name}");
        assert!(
            (t.uniform_rate(1e-9).unwrap() - rate).abs() < 1e-6,
            "{name}"
        );
        let labels = file["labels"].as_array().unwrap();
        assert_eq!(t.n_columns(), labels.len(), "{name}");
        let units = file["units"].as_array().unwrap();
        let indices: Vec<usize> = file["sample_indices"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        for (ch, expected) in file["values"].as_array().unwrap().iter().enumerate() {
            let label = labels[ch].as_str().unwrap();
            let ours = &t.columns()[ch];
            if !label.is_empty() {
                assert_eq!(t.labels()[ch], label);
            }
            for (k, &i) in indices.iter().enumerate() {
                let reference = expected[k].as_f64().unwrap();
                assert!(
                    (ours[i] - reference).abs() <= 1e-12 * reference.abs().max(1e-6),
                    "{name} {label} sample {i}: {} vs ezc3d {reference}",
                    ours[i]
                );
            }
            let unit = units.get(ch).and_then(|u| u.as_str()).unwrap_or("");
            if !unit.is_empty() {
                assert_eq!(t.units[ch].as_deref(), Some(unit), "{name} {label} unit");
            }
        }
    }
    // The degree sign of mega.c3d is a Latin-1 byte: it must come out as '°'.
    let mega = read("c3d/mega.c3d");
    assert_eq!(mega.units[2].as_deref(), Some("°"));
    assert_eq!(mega.units[0].as_deref(), Some("uV"));
}

#[test]
fn sto_round_trips_exactly_with_opensim_header() {
    let t = read("gait_lowerlimb/walk36/id.sto");
    let out = scratch("roundtrip.sto");
    write_sto(&out, &t).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let header: Vec<&str> = text.lines().take(7).collect();
    assert_eq!(header[1], "version=1");
    assert_eq!(header[2], "nRows=6097");
    assert_eq!(header[3], "nColumns=24");
    assert_eq!(header[4], "inDegrees=no");
    assert_eq!(header[5], "endheader");
    assert!(header[6].starts_with("time\tpelvis_tilt_moment\t"));
    let back = read_table(&out, &ReadOptions::default()).unwrap();
    assert_eq!(back.time(), t.time());
    assert_eq!(back.columns(), t.columns());
    assert_eq!(back.labels(), t.labels());
    // CSV too.
    let csv = scratch("roundtrip.csv");
    myodyn_io::write_table(&csv, &t).unwrap();
    let back = read_table(&csv, &ReadOptions::default()).unwrap();
    assert_eq!(back.columns(), t.columns());
}

#[test]
fn writers_refuse_nan_and_leave_the_old_file() {
    let out = scratch("keep.sto");
    let good = Table::new(vec![0.0, 1.0], vec!["a".into()], vec![vec![1.0, 2.0]]).unwrap();
    write_sto(&out, &good).unwrap();
    let before = std::fs::read_to_string(&out).unwrap();
    let bad = Table::new(vec![0.0, 1.0], vec!["a".into()], vec![vec![1.0, f64::NAN]]).unwrap();
    let err = write_sto(&out, &bad).unwrap_err().to_string();
    assert!(
        err.contains("keep.sto") && err.contains("column 'a'"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), before);
}

/// A table written in batches (two formatted at once) is the text of the whole table, and a
/// refused value is the earliest one whichever batch holds it.
#[test]
fn streamed_tables_are_the_whole_text_and_refuse_the_earliest_value() {
    let rows = 9000;
    let time: Vec<f64> = (0..rows).map(|k| k as f64 / 2000.0).collect();
    let column = |phase: f64| -> Vec<f64> {
        (0..rows)
            .map(|k| (k as f64 * 0.37 + phase).sin() * 1e-4)
            .collect()
    };
    let table = Table::new(
        time.clone(),
        vec!["a".into(), "b".into()],
        vec![column(0.0), column(1.0)],
    )
    .unwrap();
    let out = scratch("streamed.sto");
    write_sto(&out, &table).unwrap();
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        myodyn_io::format_sto(&table).unwrap()
    );
    // Rows 1001 and 3001 (the two batches formatted together) and 7001 (a later batch): the
    // first is named.
    let mut b = column(1.0);
    b[1000] = f64::NAN;
    b[3000] = f64::NAN;
    b[7000] = f64::INFINITY;
    let bad = Table::new(time, vec!["a".into(), "b".into()], vec![column(0.0), b]).unwrap();
    let err = write_sto(&out, &bad).unwrap_err().to_string();
    assert!(
        err.contains("row 1001") && err.contains("column 'b'"),
        "{err}"
    );
}

fn assert_error(result: Result<Table, myodyn_io::Error>, file: &str, needles: &[&str]) {
    let text = result.expect_err("expected an error").to_string();
    assert!(text.contains(file), "'{text}' does not name {file}");
    for n in needles {
        assert!(text.contains(n), "'{text}' does not say '{n}'");
    }
}

const HEADER: &str = "x\nversion=1\ninDegrees=no\nendheader\n";

#[test]
fn bad_storage_files_are_named_with_the_place() {
    assert_error(read_text("empty.sto", ""), "empty.sto", &["empty"]);
    assert_error(
        read_text("norows.sto", &format!("{HEADER}time\ta\n")),
        "norows.sto",
        &["no data rows"],
    );
    assert_error(
        read_text(
            "ragged.sto",
            &format!("{HEADER}time\ta\tb\n0\t1\t2\n0.1\t1\n"),
        ),
        "ragged.sto",
        &["line 7", "2 values", "3 column labels"],
    );
    assert_error(
        read_text(
            "text.sto",
            &format!("{HEADER}time\ta\tb\n0\t1\t2\n0.1\t1\tabc\n"),
        ),
        "text.sto",
        &["line 7", "column 'b'", "'abc' is not a number"],
    );
    assert_error(
        read_text("nan.sto", &format!("{HEADER}time\ta\n0\tNaN\n")),
        "nan.sto",
        &["line 6", "column 'a'", "allow_gaps"],
    );
    assert_error(
        read_text("inf.sto", &format!("{HEADER}time\ta\n0\tinf\n")),
        "inf.sto",
        &["line 6", "infinite"],
    );
    assert_error(
        read_text("dup.sto", &format!("{HEADER}time\ta\ta\n0\t1\t2\n")),
        "dup.sto",
        &["duplicate column label 'a'"],
    );
    assert_error(
        read_text(
            "back.sto",
            &format!("{HEADER}time\ta\n0\t1\n0.2\t1\n0.1\t1\n"),
        ),
        "back.sto",
        &["line 8", "goes back"],
    );
    assert_error(
        read_text("repeat.sto", &format!("{HEADER}time\ta\n0\t1\n0\t1\n")),
        "repeat.sto",
        &["line 7", "repeats"],
    );
    assert_error(
        read_text("noend.sto", "x\nversion=1\ntime\ta\n0\t1\n"),
        "noend.sto",
        &["endheader"],
    );
    assert_error(
        read_text("short.sto", "x\nnRows=3\nendheader\ntime\ta\n0\t1\n"),
        "short.sto",
        &["nRows=3", "1 data rows"],
    );
    // Gaps allowed: NaN kept for the gap policy downstream.
    let path = scratch("gap.sto");
    std::fs::write(&path, format!("{HEADER}time\ta\n0\tNaN\n0.1\t2\n")).unwrap();
    let t = read_table(
        &path,
        &ReadOptions {
            allow_gaps: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(t.column("a").unwrap()[0].is_nan());
}

#[test]
fn bad_csv_and_c3d_files_are_named() {
    assert_error(read_text("empty.csv", "\n"), "empty.csv", &["empty"]);
    assert_error(
        read_text("ragged.csv", "time,a\n0,1\n0.1\n"),
        "ragged.csv",
        &["line 3", "1 values"],
    );
    assert_error(
        read_text("word.csv", "time,a\n0,x\n"),
        "word.csv",
        &["line 2", "column 'a'"],
    );
    assert_error(
        read_text("notime.csv", "t,a\n0,1\n"),
        "notime.csv",
        &["no column named 'time'", "t, a"],
    );
    let ok = read_text("Time.csv", "Frame,TIME,a\n1,0,5\n2,0.5,6\n").unwrap();
    assert_eq!(ok.labels(), &["Frame", "a"]);
    assert_eq!(ok.time(), &[0.0, 0.5]);
    let named = scratch("named.csv");
    std::fs::write(&named, "t_s,a\n0,1\n1,2\n").unwrap();
    let t = read_table(
        &named,
        &ReadOptions {
            time_column: Some("t_s".into()),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(t.column("a").unwrap(), &[1.0, 2.0]);

    assert_error(
        read_text("fake.c3d", "this is not a c3d file at all"),
        "fake.c3d",
        &["not a C3D file"],
    );
    let bytes = std::fs::read(data("c3d/mega.c3d")).unwrap();
    let truncated = scratch("truncated.c3d");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    assert_error(
        read_table(&truncated, &ReadOptions::default()),
        "truncated.c3d",
        &["truncated"],
    );
    assert_error(
        read_table(&data("does/not/exist.sto"), &ReadOptions::default()),
        "exist.sto",
        &["does not exist"],
    );
    assert_error(
        read_text("table.xlsx", "x"),
        "table.xlsx",
        &["unknown file type"],
    );
    assert_error(
        read_text("emg_export", "time,a\n0,1\n"),
        "emg_export",
        &["no extension", ".csv, .sto, .mot or .c3d"],
    );
    // A mistyped path is reported as missing, whatever its extension.
    assert_error(
        read_table(&data("does/not/exist"), &ReadOptions::default()),
        "exist",
        &["does not exist"],
    );
    assert_error(
        read_table(&data("does/not/exist.xlsx"), &ReadOptions::default()),
        "exist.xlsx",
        &["does not exist"],
    );
}

/// A file read again in the same process is not parsed again — unless it changed: a rewritten
/// file (another length, another modification time) is read anew, and the options are part of
/// what is kept (a second read with other options parses again).
#[test]
fn a_file_read_twice_gives_its_current_content() {
    let _scope = myodyn_io::read_scope();
    let path = scratch("reread.csv");
    std::fs::write(&path, "time,a\n0,1\n0.01,2\n").unwrap();
    let first = read_table(&path, &ReadOptions::default()).unwrap();
    assert_eq!(first.column("a").unwrap(), &[1.0, 2.0]);
    let again = read_table(&path, &ReadOptions::default()).unwrap();
    assert_eq!(first, again);
    std::fs::write(&path, "time,a\n0,1\n0.01,2\n0.02,30\n").unwrap();
    let changed = read_table(&path, &ReadOptions::default()).unwrap();
    assert_eq!(changed.column("a").unwrap(), &[1.0, 2.0, 30.0]);
    // A gap is an error by default, NaN with allow_gaps: the two reads are kept apart.
    std::fs::write(&path, "time,a\n0,1\n0.01,\n").unwrap();
    assert!(read_table(&path, &ReadOptions::default()).is_err());
    let gaps = ReadOptions {
        allow_gaps: true,
        ..ReadOptions::default()
    };
    assert!(read_table(&path, &gaps).unwrap().column("a").unwrap()[1].is_nan());
    assert!(read_table(&path, &ReadOptions::default()).is_err());
}

/// No byte of a C3D file's header and parameter section, set to any of a few values (including
/// the exponent bytes that make a float rate infinite or 1e30 and the counts that go negative),
/// panics or aborts the reader: it reads a table or names the file in an error.
#[test]
fn no_byte_of_a_c3d_header_or_parameters_panics_the_reader() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/c3d/gait_emg.c3d");
    let original = std::fs::read(&path).unwrap();
    let parameter_blocks = original[512 + 2] as usize;
    let end = 512 * (1 + parameter_blocks);
    let mut mutants = 0;
    // Every byte paired with the next as a float's top bytes (0x80, 0x7f: +inf), every third
    // also as about 1e38 (0x00, 0x7f) and about 1e-30 (0x00, 0x0d), every eighth set alone.
    let mut cases: Vec<Vec<(usize, u8)>> = Vec::new();
    for offset in 0..end - 1 {
        cases.push(vec![(offset, 0x80), (offset + 1, 0x7f)]);
        if offset % 3 == 0 {
            for (low, high) in [(0x00u8, 0x7fu8), (0x00, 0x0d)] {
                cases.push(vec![(offset, low), (offset + 1, high)]);
            }
        }
        if offset % 8 == 0 {
            for value in [0x00u8, 0x80, 0xff] {
                cases.push(vec![(offset, value)]);
            }
        }
    }
    for case in cases {
        let mut bytes = original.clone();
        for &(offset, value) in &case {
            bytes[offset] = value;
        }
        if bytes == original {
            continue;
        }
        let outcome = std::panic::catch_unwind(|| myodyn_io::parse_c3d_analogs(&path, &bytes));
        let result = outcome.unwrap_or_else(|_| panic!("{case:?} panicked"));
        match result {
            Ok(table) => {
                assert!(table.n_rows() > 0, "{case:?}: an empty table");
                assert!(
                    table.time().iter().all(|t| t.is_finite()),
                    "{case:?}: a non-finite time"
                );
            }
            Err(e) => assert!(
                e.to_string().contains("gait_emg.c3d"),
                "{case:?}: {e} names no file"
            ),
        }
        mutants += 1;
    }
    assert!(mutants > 30_000);
}

/// A file separated by another delimiter than its extension's says so (a .csv separated by
/// semicolons is read: `a_semicolon_csv_with_decimal_commas_is_read`).
#[test]
fn a_file_with_the_wrong_delimiter_says_which_it_has() {
    for (name, text, delimiter) in [
        (
            "semicolons.sto",
            "x\nendheader\ntime;a;b\n0;1;2\n0.01;1;2\n",
            "';'",
        ),
        (
            "commas.sto",
            "x\nendheader\ntime,a,b\n0,1,2\n0.01,1,2\n",
            "','",
        ),
    ] {
        let err = read_text(name, text).unwrap_err().to_string();
        assert!(
            err.contains(name) && err.contains(delimiter) && err.contains("separated"),
            "{err}"
        );
    }
}

/// A gap in the clock is named by the file's line (header lines and comments included), and
/// still by the line in a selection or a slice of the table.
#[test]
fn an_irregular_clock_names_the_files_line() {
    let mut text = format!("{HEADER}time\ta\n");
    for i in 0..3000 {
        if (2200..2300).contains(&i) {
            continue; // 0.1 s of rows missing
        }
        text.push_str(&format!("{}\t{}\n", i as f64 * 0.001, i));
    }
    let table = read_text("gap.sto", &text).unwrap();
    let err = table.uniform_rate(0.01).unwrap_err().to_string();
    // Header 4 lines + labels = line 5; row i (0-based, before the gap) is line 6 + i; the row
    // after the gap is the 2201st data row, line 2206.
    assert!(
        err.contains("gap.sto") && err.contains("line 2206"),
        "{err}"
    );
    assert!(
        err.contains("t = 2.199 s") && err.contains("t = 2.3 s"),
        "{err}"
    );
    let sliced = table.slice_time(1.0, 2.9).unwrap();
    let err = sliced
        .select(&["a".into()])
        .unwrap()
        .uniform_rate(0.01)
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 2206"), "{err}");
}

/// Tables are written a batch of rows at a time, still whole or not at all: a NaN deep in the
/// table (past the first batch) is refused naming its column and row, the file that was there
/// stays as it was, and no temporary file is left; a good table reads back bit for bit.
#[test]
fn a_large_table_is_streamed_whole_or_not_at_all() {
    let dir = std::env::temp_dir().join(format!("myodyn_stream_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rows = 10_000;
    let time: Vec<f64> = (0..rows).map(|i| i as f64 * 0.001).collect();
    let column: Vec<f64> = (0..rows).map(|i| (i as f64 * 0.37).sin() / 3.0).collect();
    for name in ["t.sto", "t.csv"] {
        let path = dir.join(name);
        let good =
            myodyn_io::Table::new(time.clone(), vec!["a".into()], vec![column.clone()]).unwrap();
        myodyn_io::write_table(&path, &good).unwrap();
        let back = myodyn_io::read_table(&path, &Default::default()).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.columns()[0]), bits(&column), "{name}");
        let before = std::fs::read(&path).unwrap();
        let mut bad_column = column.clone();
        bad_column[7_777] = f64::NAN;
        let bad = myodyn_io::Table::new(time.clone(), vec!["a".into()], vec![bad_column]).unwrap();
        let e = myodyn_io::write_table(&path, &bad).unwrap_err().to_string();
        assert!(
            e.contains(name) && e.contains("column 'a'") && e.contains("row 7778"),
            "{e}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), before, "{name} changed");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Which files' angles are degrees, as OpenSim 4.6's Storage decides
/// (tests/fixtures/storage_in_degrees.json, by make_storage_degrees_fixture.py): the inDegrees
/// line where there is one; without it radians, but a motion file of the old format (no
/// version= line) is degrees — the opensim-core Static Optimization test's SIMM-era IK file
/// among them. One difference, on purpose: an old-format .mot that says inDegrees=no is read
/// in radians as it says (OpenSim reads it in degrees regardless).
#[test]
fn angles_are_degrees_where_opensim_reads_degrees() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/storage_in_degrees.json");
    let fixture: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for case in fixture["cases"].as_array().unwrap() {
        let name = format!(
            "{}.{}",
            case["name"].as_str().unwrap(),
            case["extension"].as_str().unwrap()
        );
        let table = read_text(&name, case["text"].as_str().unwrap()).unwrap();
        let mut expected = case["in_degrees"].as_bool().unwrap();
        if name == "no_version_indegrees_no.mot" {
            assert!(
                expected,
                "OpenSim's reading of {name} changed: revisit this exception"
            );
            expected = false;
        }
        assert_eq!(table.in_degrees, expected, "{name}");
        let noted = table
            .notes
            .iter()
            .any(|n| n.contains("old-format motion file"));
        assert_eq!(
            noted,
            name == "no_version_no_indegrees.mot",
            "{name}: {:?}",
            table.notes
        );
    }
    for file in fixture["files"].as_array().unwrap() {
        let rel = file["path"]
            .as_str()
            .unwrap()
            .strip_prefix("data/")
            .unwrap();
        let table = read(rel);
        assert_eq!(
            table.in_degrees,
            file["in_degrees"].as_bool().unwrap(),
            "{rel}"
        );
        // Its elbow goes from 0 to about 90: degrees indeed.
        let elbow = table.column("r_elbow_flex").unwrap();
        assert!(elbow.iter().cloned().fold(0.0, f64::max) > 80.0);
    }
}

/// A fixture's array of numbers.
fn numbers(values: &Value) -> Vec<f64> {
    values
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// A Delsys export fixture read: its path, its table (whose labels and values are checked
/// against the fixture's JSON: every kept channel, every value as Python reads the cell) and
/// the JSON.
fn delsys_export(name: &str) -> (PathBuf, Table, Value) {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures");
    let path = fixtures.join(format!("{name}_export.csv"));
    let expected: Value = serde_json::from_str(
        &std::fs::read_to_string(fixtures.join(format!("{name}_export.json"))).unwrap(),
    )
    .unwrap();
    let table = read_table(&path, &ReadOptions::default()).unwrap();
    let channels = expected["channels"].as_object().unwrap();
    assert_eq!(
        table.labels(),
        channels.keys().cloned().collect::<Vec<_>>().as_slice()
    );
    for (label, values) in channels {
        assert_eq!(table.column(label).unwrap(), numbers(values), "{label}");
    }
    (path, table, expected)
}

/// The error of reading these lines joined by CRLF, as a file `name`.
fn error_of_lines(name: &str, lines: &[&str]) -> String {
    let path = scratch(name);
    std::fs::write(&path, lines.join("\r\n")).unwrap();
    read_table(&path, &ReadOptions::default())
        .unwrap_err()
        .to_string()
}

/// A Delsys EMGworks CSV export (tests/fixtures/make_emgworks_fixture.py, in the layout
/// EMGworks writes: `Label:` lines, a header pairing X[s] with each channel, the slower
/// channels' cells empty past their end, Latin-1, CRLF): the two EMG channels at 1259.259 Hz
/// are read on one clock with their unit, every value as Python reads the printed cell; the
/// five accelerometer and gyroscope channels at 148 Hz are left out and named in a note. A
/// clock cell that is not the sample it should be, and a file cut short, name the line.
#[test]
fn a_delsys_emgworks_export_reads_its_emg_channels() {
    let (path, table, expected) = delsys_export("emgworks");
    assert_eq!(table.units, vec![Some("V".to_string()); 2]);
    let err = table.column("EMG 10").unwrap_err().to_string();
    assert!(
        err.contains(
            "emgworks_export.csv: no column 'EMG 10' (did you mean 'Mini sensor 10: EMG 10'?)"
        ),
        "{err}"
    );
    let rate = expected["rate_hz"].as_f64().unwrap();
    assert_eq!(
        table.n_rows(),
        expected["points"].as_u64().unwrap() as usize
    );
    assert!((table.uniform_rate(1e-9).unwrap() - rate).abs() < 1e-6 * rate);
    let note = table.notes.join(" ");
    for name in expected["left_out"].as_array().unwrap() {
        assert!(note.contains(name.as_str().unwrap()), "{note}");
    }
    assert!(note.contains("GYRO.X 11 (148.1481 Hz)"), "{note}");
    // A row missing from the middle: the next clock cell is not the sample it should be.
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|_| String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned());
    let lines: Vec<&str> = text.split("\r\n").collect();
    let mut missing = lines.clone();
    assert!(!missing.remove(500).is_empty());
    let err = error_of_lines("emgworks_missing_row.csv", &missing);
    assert!(
        err.contains("line 501") && err.contains("rows missing"),
        "{err}"
    );
    // Cut short: fewer rows than the Label lines' number of points.
    let err = error_of_lines("emgworks_cut.csv", &lines[..800]);
    assert!(err.contains("says 1000 points"), "{err}");
}

/// A Vicon Nexus CSV export of a cropped region of data/c3d/gait_emg.c3d
/// (tests/fixtures/make_nexus_fixture.py, from ezc3d's values, in Nexus's layout: a Devices
/// section of three devices per force plate and one EMG device, a Trajectories section after
/// it, CRLF). Its Devices are read with the C3D's clock ((Frame − 1) / 60 + Sub Frame / 1080),
/// each value ezc3d's, the two plates' `Fx` named by their device; the same samples as the
/// C3D reader's. A row missing, a file cut within a frame and an export without Devices name
/// what is wrong.
#[test]
fn a_vicon_nexus_export_reads_its_devices_on_the_c3d_clock() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures");
    let path = fixtures.join("nexus_export.csv");
    let expected: Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures.join("nexus_export.json")).unwrap())
            .unwrap();
    let table = read_table(&path, &ReadOptions::default()).unwrap();
    let times = numbers(&expected["time_s"]);
    assert_eq!(table.n_rows(), times.len());
    for (mine, theirs) in table.time().iter().zip(&times) {
        assert!((mine - theirs).abs() < 1e-12, "{mine} against {theirs}");
    }
    assert_eq!(table.labels().len(), 20);
    assert_eq!(
        table.labels()[0],
        "Imported AMTI OR6 Series Force Plate #1 - Force - Fx"
    );
    assert_eq!(table.labels()[12], "RVAS");
    for (name, values) in expected["values"].as_object().unwrap() {
        assert_eq!(table.column(name).unwrap(), numbers(values), "{name}");
    }
    assert_eq!(table.units[0].as_deref(), Some("N"));
    assert_eq!(table.units[19].as_deref(), Some("V"));
    // A later stage's lookup names the file and offers the name a prefix hides.
    let err = table.column("Voltage.RTIB").unwrap_err().to_string();
    assert!(
        err.contains("nexus_export.csv: no column 'Voltage.RTIB'"),
        "{err}"
    );
    let err = table.column("Fz").unwrap_err().to_string();
    assert!(!err.contains("did you mean"), "{err}");
    let note = table.notes.join(" ");
    assert!(
        note.contains("18 sub frames per frame at 60 Hz")
            && note.contains("left out: Trajectories"),
        "{note}"
    );
    // The same samples as the C3D reader gives the capture.
    let c3d = read_table(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/c3d/gait_emg.c3d"),
        &ReadOptions::default(),
    )
    .unwrap();
    let first = (expected["first_frame"].as_u64().unwrap() as usize - 1) * 18;
    let rows = first..first + table.n_rows();
    assert_eq!(table.time(), &c3d.time()[rows.clone()]);
    for name in [
        "RVAS", "RLAT", "RGAS", "RTIB", "LVAS", "LLAT", "LGAS", "LTIB",
    ] {
        assert_eq!(
            table.column(name).unwrap(),
            &c3d.column(name).unwrap()[rows.clone()],
            "{name}"
        );
    }

    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.split("\r\n").collect();
    // A row missing from the middle.
    let mut missing = lines.clone();
    assert!(missing.remove(300).starts_with("47,"));
    let err = error_of_lines("nexus_missing_row.csv", &missing);
    assert!(
        err.contains("line 301") && err.contains("rows missing"),
        "{err}"
    );
    // Cut within a frame.
    let err = error_of_lines("nexus_cut.csv", &lines[..400]);
    assert!(
        err.contains("line 400") && err.contains("cut short"),
        "{err}"
    );
    // An export of the markers only.
    let trajectories = lines.iter().position(|l| *l == "Trajectories").unwrap();
    let err = error_of_lines("nexus_markers.csv", &lines[trajectories..]);
    assert!(
        err.contains("without a Devices section") && err.contains("Trajectories"),
        "{err}"
    );
}

/// A time column labelled with its unit, as spreadsheets and acquisition software export it:
/// `Time (s)` and `time_s` are found as the time column; `Time (ms)` is divided by 1000 with
/// a note (a 2 kHz recording in ms would otherwise read as 2 Hz); a label that only starts
/// with "time" is not taken.
#[test]
fn a_time_column_labelled_with_its_unit_is_read_in_seconds() {
    let rows = |scale: f64| -> String {
        (0..5)
            .map(|k| format!("{},{}\n", k as f64 * 0.5 * scale, k))
            .collect()
    };
    for (label, scale) in [("Time (s)", 1.0), ("time_s", 1.0), ("TIME [sec]", 1.0)] {
        let path = scratch(&format!(
            "unit_{}.csv",
            label.replace([' ', '(', ')', '[', ']'], "")
        ));
        std::fs::write(&path, format!("{label},EMG1\n{}", rows(scale))).unwrap();
        let table = read_table(&path, &ReadOptions::default()).unwrap();
        assert_eq!(table.time(), &[0.0, 0.5, 1.0, 1.5, 2.0], "{label}");
        assert!(table.notes.is_empty(), "{label}");
    }
    for label in ["Time (ms)", "time_ms"] {
        let path = scratch(&format!("unit_{}.csv", label.replace([' ', '(', ')'], "")));
        std::fs::write(&path, format!("{label},EMG1\n{}", rows(1000.0))).unwrap();
        let table = read_table(&path, &ReadOptions::default()).unwrap();
        assert_eq!(table.time(), &[0.0, 0.5, 1.0, 1.5, 2.0], "{label}");
        assert!(table.notes.join(" ").contains("milliseconds"), "{label}");
        assert_eq!(table.column("EMG1").unwrap(), &[0.0, 1.0, 2.0, 3.0, 4.0]);
    }
    // Also when named: the unit still counts.
    let path = scratch("unit_named.csv");
    std::fs::write(
        &path,
        format!(
            "Frame,Time (ms),EMG1\n{}",
            (0..3)
                .map(|k| format!("{k},{},{k}\n", k * 2))
                .collect::<String>()
        ),
    )
    .unwrap();
    let options = ReadOptions {
        time_column: Some("Time (ms)".into()),
        ..ReadOptions::default()
    };
    let table = read_table(&path, &options).unwrap();
    assert_eq!(table.time(), &[0.0, 0.002, 0.004]);
    let path = scratch("unit_timestamp.csv");
    std::fs::write(&path, format!("timestamp,EMG1\n{}", rows(1.0))).unwrap();
    let err = read_table(&path, &ReadOptions::default()).unwrap_err();
    assert!(err.to_string().contains("no column named 'time'"), "{err}");
}

/// A CSV as a spreadsheet writes it where the decimal mark is a comma: cells separated by
/// semicolons, `0,125` and `-1,5E-03`, CRLF. Each value is `str::parse` of the same number
/// with a point; the note says how the file was read. A cell with a point and a comma is
/// refused, naming its line and column.
#[test]
fn a_semicolon_csv_with_decimal_commas_is_read() {
    let values = ["0,125", "-1,5E-03", "2", "1e-4", "-0,0000301"];
    let text: String = std::iter::once("Time (s);EMG 1;EMG 2\r\n".to_string())
        .chain(values.iter().enumerate().map(|(k, v)| {
            format!(
                "{};{v};{}\r\n",
                (k as f64 * 0.5).to_string().replace('.', ","),
                k
            )
        }))
        .collect();
    let path = scratch("semicolons.csv");
    std::fs::write(&path, &text).unwrap();
    let table = read_table(&path, &ReadOptions::default()).unwrap();
    let expected: Vec<f64> = values
        .iter()
        .map(|v| v.replace(',', ".").parse().unwrap())
        .collect();
    assert_eq!(table.column("EMG 1").unwrap(), expected.as_slice());
    assert_eq!(table.time(), &[0.0, 0.5, 1.0, 1.5, 2.0]);
    assert!(
        table.notes.join(" ").contains("semicolons"),
        "{:?}",
        table.notes
    );
    let broken = scratch("semicolons_mixed.csv");
    std::fs::write(&broken, text.replace("-1,5E-03", "1.000,5")).unwrap();
    let err = read_table(&broken, &ReadOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("line 3") && err.to_string().contains("EMG 1"),
        "{err}"
    );
}

/// A Delsys Trigno Discover 2.x CSV export (tests/fixtures/make_discover_fixture.py, in the
/// layout Discover writes: key lines, sensor names and modes, `… Time Series (s)` / `… (mV)`
/// pairs, rates and periods, a markers table at the right, ", " separators, CRLF): the two
/// sensors' `EMG 1` at 1259.2593 Hz are read on one clock, named by their sensor (both are
/// `EMG 1`), every value and time as Python reads the printed cell; the accelerometers at
/// 148 Hz are left out in a note. A row missing and a file cut short name what is wrong.
#[test]
fn a_delsys_trigno_discover_export_reads_its_emg_channels() {
    let (path, table, expected) = delsys_export("discover");
    for (mine, printed) in table.time().iter().zip(numbers(&expected["times"])) {
        assert!((mine - printed).abs() <= 5e-8, "{mine} against {printed}");
    }
    assert_eq!(table.units, vec![Some("mV".to_string()); 2]);
    assert_eq!(
        table.n_rows(),
        expected["points"].as_u64().unwrap() as usize
    );
    let note = table.notes.join(" ");
    assert!(
        note.contains("Avanti Sensor 3 (89563): ACC X (148.1481 Hz)"),
        "{note}"
    );
    let err = table.column("EMG 1").unwrap_err().to_string();
    assert!(
        err.contains("discover_export.csv: no column 'EMG 1'"),
        "{err}"
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.split("\r\n").collect();
    let mut missing = lines.clone();
    assert!(!missing.remove(500).is_empty());
    let err = error_of_lines("discover_missing_row.csv", &missing);
    assert!(
        err.contains("line 501") && err.contains("rows missing"),
        "{err}"
    );
    let err = error_of_lines("discover_cut.csv", &lines[..800]);
    assert!(err.contains("truncated"), "{err}");
}
