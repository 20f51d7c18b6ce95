//! `check` builds the plan that `run` and `calibrate` build: each configuration that `run` or
//! `calibrate` rejects, `check` rejects with the same message, naming the file and the key.

mod common;
use common::*;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    scratch_in("plan", name)
}

/// `check` and `command` both fail on `config`, and both messages contain every needle.
fn rejected_by_check_and(command: &str, config: &Path, needles: &[&str]) {
    for cmd in ["check", command] {
        let (ok, _, err) = myodyn(&[cmd, config.to_str().unwrap()]);
        assert!(!ok, "myodyn {cmd} accepted {}", config.display());
        for n in needles {
            assert!(
                err.contains(n),
                "myodyn {cmd}: '{err}' does not contain '{n}'"
            );
        }
        assert!(!err.contains("panicked"), "myodyn {cmd} panicked: {err}");
    }
}

#[test]
fn every_shipped_example_that_has_its_data_passes_check() {
    for example in [
        "arm26_elbow.toml",
        "arm26_elbow_so.toml",
        "gait_c3d_emg.toml",
        "gait_lowerlimb.toml",
        "gait_lowerlimb_so.toml",
        "gait_lowerlimb_assisted.toml",
        "mega_knee_emg.toml",
        "moco_walk.toml",
    ] {
        let config = root().join("configs").join(example);
        let (ok, out, err) = myodyn(&["check", config.to_str().unwrap()]);
        assert!(ok, "{example}: {err}");
        assert!(
            out.contains("configuration and data are consistent"),
            "{out}"
        );
    }
}

#[test]
fn an_unknown_static_optimisation_model_is_refused_by_check() {
    let dir = scratch("so_model");
    let config = config_copy("arm26_elbow_so.toml", &dir, |t| {
        t.replace("model = \"opensim\"", "model = \"fmaxfl\"")
    });
    rejected_by_check_and(
        "run",
        &config,
        &[
            "arm26_elbow_so.toml",
            "key static_optimization.model",
            "'fmaxfl'",
            "fmax_fl",
        ],
    );
}

#[test]
fn a_misspelt_calibration_parameter_is_refused_by_check() {
    let dir = scratch("parameter_name");
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replace("name = \"delay_s\"", "name = \"delay\"")
    });
    for command in ["run", "calibrate"] {
        rejected_by_check_and(
            command,
            &config,
            &[
                "key calibration.parameter[1] (delay)",
                "unknown parameter 'delay'",
            ],
        );
    }
}

#[test]
fn reversed_or_infinite_bounds_are_refused_by_check() {
    let dir = scratch("bounds");
    let reversed = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replace("bounds = [0.0, 0.15]", "bounds = [0.15, 0.0]")
    });
    rejected_by_check_and(
        "calibrate",
        &reversed,
        &["key calibration.parameter[1] (delay_s)", "lower < upper"],
    );
    let dir = scratch("gain_bounds");
    let gains = config_copy("gait_lowerlimb.toml", &dir, |t| {
        let bounds = "strength_gain_bounds = [0.1, 5.0]";
        assert!(t.contains(bounds), "the shipped gain bounds changed");
        t.replace(bounds, "strength_gain_bounds = [5.0, 0.1]")
    });
    rejected_by_check_and(
        "calibrate",
        &gains,
        &["key calibration.strength_gain_bounds", "0 < lower < upper"],
    );
    let dir = scratch("infinite_bounds");
    let infinite = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replace("bounds = [0.0, 0.15]", "bounds = [0.0, inf]")
    });
    rejected_by_check_and(
        "calibrate",
        &infinite,
        &["key calibration.parameter[1] (delay_s)", "finite"],
    );
}

#[test]
fn an_infinite_rms_window_is_refused_before_anything_runs() {
    let dir = scratch("rms_inf");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("rms_window_s = 0.075", "rms_window_s = inf")
    });
    rejected_by_check_and("run", &config, &["key emg.rms_window_s", "finite"]);
    let nan = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("rms_window_s = 0.075", "rms_window_s = nan")
    });
    rejected_by_check_and("run", &nan, &["key emg.rms_window_s"]);
}

#[test]
fn a_huge_filter_order_is_refused_before_anything_is_allocated() {
    let dir = scratch("order");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("order = 2", "order = 4294967296")
    });
    rejected_by_check_and("run", &config, &["key emg.order", "1–20"]);
}

#[test]
fn mvc_normalisation_without_an_mvc_file_is_refused_by_check() {
    let dir = scratch("no_mvc");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("normalisation = \"session_peak\"", "")
    });
    rejected_by_check_and("run", &config, &["gait_c3d_emg.toml", "lists no mvc files"]);
}

#[test]
fn an_mvc_at_another_rate_than_its_trial_is_refused() {
    let dir = scratch("mvc_rate");
    // An MVC file with the trial's channels at half its 1080 Hz.
    let channels = [
        "RVAS", "RLAT", "RGAS", "RTIB", "LVAS", "LLAT", "LGAS", "LTIB",
    ];
    let mut csv = format!("time,{}\n", channels.join(","));
    for i in 0..1620 {
        let t = i as f64 / 540.0;
        let cells: Vec<String> = (0..channels.len())
            .map(|k| format!("{}", 1e-4 * ((i * (k + 3)) as f64 * 0.7).sin()))
            .collect();
        csv.push_str(&format!("{t},{}\n", cells.join(",")));
    }
    let mvc = dir.join("mvc_540hz.csv");
    std::fs::write(&mvc, csv).unwrap();
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace(
            "normalisation = \"session_peak\"",
            "normalisation = \"mvc\"",
        )
        .replace(
            "emg = \"",
            &format!("mvc = [\"{}\"]\nemg = \"", mvc.display()),
        )
    });
    rejected_by_check_and("run", &config, &["mvc_540hz.csv", "540 Hz", "1080 Hz"]);
}

#[test]
fn every_channel_of_a_c3d_with_flat_analogs_is_refused_with_the_channel_named() {
    let dir = scratch("all_channels");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        let start = t.find("channels = [").unwrap();
        let end = start + t[start..].find('\n').unwrap();
        format!("{}channels = []{}", &t[..start], &t[end..])
    });
    rejected_by_check_and("run", &config, &["key emg.normalisation", "flat channel"]);
}

#[test]
fn a_rest_window_outside_the_emg_is_refused_by_check() {
    let dir = scratch("rest");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace(
            "rms_window_s = 0.075\n",
            "rms_window_s = 0.075\nbaseline = \"rest\"\nbaseline_rest_s = [5.0, 6.0]\n",
        )
    });
    rejected_by_check_and("run", &config, &["key emg.baseline_rest_s", "gait_emg.c3d"]);
}

#[test]
fn reserved_tables_are_errors_naming_the_key() {
    let dir = scratch("reserved");
    let activation = config_copy("gait_c3d_emg.toml", &dir, |t| {
        format!("{t}\n[activation]\nmodel = \"first_order\"\n")
    });
    rejected_by_check_and(
        "run",
        &activation,
        &["key activation.model", "subject file"],
    );
    let muscle = config_copy("gait_c3d_emg.toml", &dir, |t| {
        format!("{t}\n[muscle]\nfamily = \"thelen2003\"\n")
    });
    rejected_by_check_and("run", &muscle, &["key muscle.family", "subject file"]);
}

#[test]
fn a_configuration_without_output_names_the_table_not_line_one() {
    let dir = scratch("no_output");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        let at = t.find("[output]").expect("the example has [output]");
        t[..at].to_string()
    });
    rejected_by_check_and("run", &config, &["no [output] table", "dir = "]);
    // [output] without its dir still names the missing key.
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        let at = t.find("[output]").expect("the example has [output]");
        format!("{}[output]\nformat = \"csv\"\n", &t[..at])
    });
    rejected_by_check_and("run", &config, &["missing field `dir`"]);
}

#[test]
fn the_plan_is_a_library_value_that_runs_without_reading_again() {
    use myodyn::plan::{Plan, Purpose};
    let config =
        myodyn_io::config::Config::load(&root().join("configs/arm26_elbow_so.toml")).unwrap();
    let plan = Plan::build(config, Purpose::Run).unwrap();
    let subject = plan.subject().unwrap();
    assert_eq!(subject.muscles.len(), 6);
    let inputs = plan.inputs(0);
    assert_eq!(inputs.dofs, ["r_elbow_flex", "r_shoulder_elev"]);
    assert_eq!(inputs.lengths.len(), 6);
    let so = plan.static_optimization.as_ref().unwrap();
    assert_eq!(so.models, [myodyn::plan::ForceModel::Opensim]);
    assert_eq!(so.minimum_activation, 0.01);
}

#[test]
fn a_bad_validation_trial_stops_calibrate_before_anything_is_written() {
    let dir = scratch("validation_trial");
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replace("walk45/id.sto\"", "walk45/no_such_id.sto\"")
    });
    rejected_by_check_and("calibrate", &config, &["no_such_id.sto", "does not exist"]);
    let out = dir.join("runs").join("gait_lowerlimb");
    assert!(
        !out.join("calibration.json").exists() && !out.join("calibrated_subject.toml").exists(),
        "calibrate wrote its results before failing"
    );
}

#[test]
fn choices_are_enums_whose_errors_list_the_choices() {
    let dir = scratch("choices");
    let crossing = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replace("crossing = \"falling\"", "crossing = \"down\"")
    });
    rejected_by_check_and(
        "run",
        &crossing,
        &["gait_lowerlimb.toml", "`falling`", "`rising`"],
    );
    let scope = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replace(
            "name = \"delay_s\"\n",
            "name = \"delay_s\"\nscope = \"everywhere\"\n",
        )
    });
    rejected_by_check_and(
        "calibrate",
        &scope,
        &["`global`", "`per_muscle`", "`group`"],
    );
}

/// The library flow of examples/calibrate_elbow.rs, checked: simulate, build the plan,
/// calibrate, read typed estimates — every gain within 5 % of the truth or flagged.
#[test]
fn the_library_calibrates_the_elbow_and_returns_typed_estimates() {
    use myodyn::plan::{Plan, Purpose};
    let dir = scratch("library");
    let path = simulated_elbow(&dir, "vilimek_elbow.toml");
    let config = myodyn_io::config::Config::load(&path).unwrap();
    let truth = config
        .simulation
        .as_ref()
        .unwrap()
        .true_strength_gain
        .clone();
    let plan = Plan::build(config, Purpose::Calibrate).unwrap();
    let setup = myodyn::calibrate::setup(&plan).unwrap();
    let calibration = myodyn_calibrate::calibrate(
        &setup.subject,
        &setup.variables,
        &setup.trials,
        &setup.settings,
        |_, _| {},
    )
    .unwrap();
    assert_eq!(calibration.parameters.len(), 7);
    for (muscle, estimate) in setup.subject.muscles.iter().zip(&calibration.parameters) {
        assert_eq!(
            estimate.parameter,
            format!("strength_gain {}", muscle.name())
        );
        let truth = truth[muscle.name()];
        let close = (estimate.calibrated - truth).abs() <= 0.05 * truth;
        assert!(
            close || !estimate.flags.is_empty(),
            "{}: {} against the truth {truth}, unflagged",
            estimate.parameter,
            estimate.calibrated
        );
    }
    // The same calibration as `myodyn calibrate` would apply: the calibrated subject carries
    // the calibrated gains.
    for (muscle, estimate) in calibration
        .subject
        .muscles
        .iter()
        .zip(&calibration.parameters)
    {
        assert_eq!(muscle.unit.parameters.strength_gain, estimate.calibrated);
    }
    assert!(
        !calibration.warnings.is_empty(),
        "shared channels are warned about"
    );
}

/// An inverse-dynamics clock a few tenths of a microsecond off the geometry's keeps every frame:
/// the one just outside the window is its edge frame, not a frame to drop. arm26's own files show
/// it (OpenSim's inverse dynamics from −2e-7 s, the geometry from 0), and so does an ID clock
/// moved to −7e-7 s.
#[test]
fn an_id_clock_a_hair_off_the_geometry_keeps_every_frame() {
    let dir = scratch_in("plan", "id_clock");
    let id_path = root().join("data/arm26/arm26_InverseDynamics_filtered.sto");
    let id = myodyn_io::read_table(&id_path, &Default::default()).unwrap();
    let shifted_time: Vec<f64> = id.time().iter().map(|t| t - 5e-7).collect();
    let shifted =
        myodyn_io::Table::new(shifted_time, id.labels().to_vec(), id.columns().to_vec()).unwrap();
    let shifted_path = dir.join("id_shifted.sto");
    myodyn_io::write_sto(&shifted_path, &shifted).unwrap();
    let rows = |edit: &dyn Fn(String) -> String, name: &str| {
        let config = config_copy("arm26_elbow_so.toml", &dir, |t| {
            edit(t).replace("runs/arm26_elbow_so", &format!("runs/{name}"))
        });
        let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
        assert!(ok, "{err}");
        myodyn_io::read_table(
            &dir.join("runs")
                .join(name)
                .join("elbow_flexion/activations.sto"),
            &Default::default(),
        )
        .unwrap()
        .n_rows()
    };
    let original = rows(&|t| t, "original");
    let shifted_rows = rows(
        &|t| {
            t.replace(
                &format!("{}", id_path.display()),
                &format!("{}", shifted_path.display()),
            )
        },
        "shifted",
    );
    assert_eq!(original, id.n_rows(), "arm26: no frame dropped");
    assert_eq!(shifted_rows, id.n_rows(), "shifted: no frame dropped");
}

/// `[[calibration.group]]`: a group's name stands for its muscles, `scope = "per_group"` gives
/// one value per group, and a group that cannot be one is refused by `check`.
#[test]
fn named_muscle_groups_calibrate_one_value_each() {
    let groups = "[[calibration.group]]\nname = \"triceps_surae\"\nmuscles = [\"soleus_r\", \"med_gas_r\", \"lat_gas_r\"]\n\n[[calibration.group]]\nname = \"vasti\"\nmuscles = [\"vas_med_r\", \"vas_int_r\", \"vas_lat_r\"]\n\n";
    let global = "[[calibration.parameter]]\nname = \"tendon_slack_length_scale\"\nscope = \"per_muscle\"\nbounds = [0.9, 1.1]\n";
    let with = |parameter: &str, dir: &str| {
        let dir = scratch(dir);
        config_copy("gait_lowerlimb.toml", &dir, |t| {
            assert!(t.contains(global));
            t.replace(global, &format!("{groups}{parameter}"))
        })
    };
    let per_group = with(
        "[[calibration.parameter]]\nname = \"tendon_slack_length_scale\"\nscope = \"per_group\"\nbounds = [0.85, 1.15]\n",
        "groups_per_group",
    );
    let (ok, out, err) = myodyn(&["check", per_group.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("tendon_slack_length_scale [triceps_surae] in [0.85, 1.15]")
            && out.contains("tendon_slack_length_scale [vasti] in [0.85, 1.15]"),
        "{out}"
    );
    // A group named among muscles: one value for all of them.
    let named = with(
        "[[calibration.parameter]]\nname = \"tendon_slack_length_scale\"\nscope = \"group\"\nmuscles = [\"triceps_surae\", \"tib_ant_r\"]\nbounds = [0.85, 1.15]\n",
        "groups_named",
    );
    let (ok, out, err) = myodyn(&["check", named.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("tendon_slack_length_scale [tib_ant_r, soleus_r, med_gas_r, lat_gas_r]"),
        "{out}"
    );
    for (parameter, group_edit, needles) in [
        (
            "[[calibration.parameter]]\nname = \"delay_s\"\nscope = \"per_group\"\ngroups = [\"hamstrings\"]\nbounds = [0.0, 0.1]\n",
            None,
            vec!["no [[calibration.group]] named 'hamstrings'", "triceps_surae, vasti"],
        ),
        (
            "[[calibration.parameter]]\nname = \"delay_s\"\ngroups = [\"vasti\"]\nbounds = [0.0, 0.1]\n",
            None,
            vec!["belongs to scope = \"per_group\""],
        ),
        (
            global,
            Some(("name = \"vasti\"", "name = \"soleus_r\"")),
            vec!["key calibration.group[2] (soleus_r)", "a muscle's name"],
        ),
        (
            global,
            Some(("\"vas_lat_r\"]", "\"vas_lateralis\"]")),
            vec!["key calibration.group[2] (vasti)", "no muscle 'vas_lateralis'"],
        ),
    ] {
        let dir = scratch("groups_refused");
        let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
            let mut g = groups.to_string();
            if let Some((from, to)) = group_edit {
                g = g.replace(from, to);
            }
            t.replace(global, &format!("{g}{parameter}"))
        });
        rejected_by_check_and("calibrate", &config, &needles);
    }
}

/// A muscle's gain tied twice, and a cross-validation of fewer than two folds, are refused by
/// `check` as by `calibrate`, naming the key.
#[test]
fn a_gain_tied_twice_or_a_single_fold_is_refused_by_check() {
    let global = "[[calibration.parameter]]\nname = \"tendon_slack_length_scale\"\nscope = \"per_muscle\"\nbounds = [0.9, 1.1]\n";
    for (edit, needles) in [
        (
            "[[calibration.parameter]]\nname = \"strength_gain\"\nscope = \"group\"\nmuscles = [\"soleus_r\", \"med_gas_r\"]\nbounds = [0.3, 3.0]\n[[calibration.parameter]]\nname = \"strength_gain\"\nscope = \"group\"\nmuscles = [\"med_gas_r\", \"lat_gas_r\"]\nbounds = [0.3, 3.0]\n",
            vec![
                "key calibration.parameter[4] (strength_gain)",
                "muscle 'med_gas_r' already takes the gain strength_gain [soleus_r, med_gas_r]",
            ],
        ),
        (
            "[[calibration.parameter]]\nname = \"strength_gain\"\nscope = \"per_muscle\"\nmuscles = [\"soleus_r\"]\nbounds = [0.0, 3.0]\n",
            vec!["key calibration.parameter[3] (strength_gain)", "cannot take strength_gain = 0"],
        ),
    ] {
        let dir = scratch("tied_twice");
        let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
            assert!(t.contains(global));
            t.replace(global, edit)
        });
        rejected_by_check_and("calibrate", &config, &needles);
    }
    let dir = scratch("one_fold");
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
        assert!(
            t.contains("generations = 3\n"),
            "the edit below would change nothing"
        );
        t.replace(
            "generations = 3\n",
            "generations = 3\ncross_validation_folds = 1\n",
        )
    });
    rejected_by_check_and(
        "calibrate",
        &config,
        &[
            "calibration.cross_validation_folds",
            "expected 2 to 20 folds",
        ],
    );
}

/// `normalisation = "none"` takes envelopes as excitations from 0 to 1. The arm26 example's
/// excitations in µV (× 10^8 of their 0–1 values, as an unnormalised envelope in another unit
/// would be) are refused by check, run and calibrate, naming file and column; in volts
/// (× 0.001: never 1 %) they pass check with a warning.
#[test]
fn envelopes_taken_as_normalised_but_not_are_refused_or_said() {
    let dir = scratch("unnormalised");
    let scaled = |factor: f64, name: &str| {
        scaled_copy("data/arm26/arm26_CMC_controls.sto", factor, &dir.join(name))
    };
    let with_emg = |emg: &Path| {
        config_copy("arm26_elbow.toml", &dir, |t| {
            t.replace(
                &format!("{}/data/arm26/arm26_CMC_controls.sto", root().display()),
                emg.to_str().unwrap(),
            )
        })
    };
    let config = with_emg(&scaled(1e8, "controls_uv.sto"));
    for command in ["run", "calibrate"] {
        rejected_by_check_and(
            command,
            &config,
            &["controls_uv.sto", "column '", "not normalised"],
        );
    }
    let config = with_emg(&scaled(1e-3, "controls_v.sto"));
    let (ok, out, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("never reaches 0.01"), "{out}");
}

/// A copy of a repository .sto at `to` with every data cell but time multiplied by `factor`.
fn scaled_copy(from: &str, factor: f64, to: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join(from)).unwrap();
    let mut past_header = false;
    let lines: Vec<String> = text
        .lines()
        .map(|line| {
            if past_header && !line.starts_with("time") {
                let cells: Vec<String> = line
                    .split('\t')
                    .enumerate()
                    .map(|(k, c)| match (k, c.trim().parse::<f64>()) {
                        (1.., Ok(v)) => format!("{}", v * factor),
                        _ => c.to_string(),
                    })
                    .collect();
                return cells.join("\t");
            }
            past_header |= line.trim() == "endheader";
            line.to_string()
        })
        .collect();
    std::fs::write(to, lines.join("\n")).unwrap();
    to.to_path_buf()
}

/// Inverse dynamics in N·mm (arm26's × 1000): 22 and 55 times what the subject's muscles can
/// produce about the elbow and shoulder. Refused by check, run and calibrate (EMG-driven) and
/// by static optimisation, naming file and column.
#[test]
fn inverse_dynamics_no_muscle_could_balance_are_refused() {
    let dir = scratch("moments_nmm");
    let nmm = scaled_copy(
        "data/arm26/arm26_InverseDynamics_filtered.sto",
        1000.0,
        &dir.join("id_nmm.sto"),
    );
    for (example, commands) in [
        ("arm26_elbow.toml", &["run", "calibrate"][..]),
        ("arm26_elbow_so.toml", &["run"][..]),
    ] {
        let config = config_copy(example, &dir, |t| {
            t.replace(
                &format!(
                    "{}/data/arm26/arm26_InverseDynamics_filtered.sto",
                    root().display()
                ),
                nmm.to_str().unwrap(),
            )
        });
        for command in commands {
            rejected_by_check_and(
                command,
                &config,
                &["id_nmm.sto", "column 'r_elbow_flex_moment'", "N·mm"],
            );
        }
    }
}

/// Moment arms of the opposite sign (OpenSim's r = −∂l/∂q negated, as another tool's
/// convention or a mislabelled export gives them) contradict the muscle-tendon lengths over the
/// trial: arm26's elbow and walk36's knee, each negated, are refused naming the file and a
/// muscle's column; OpenSim's own tables fit the lengths with a coefficient of 1.000 (arm26)
/// and pass (every shipped example passes check).
#[test]
fn moment_arms_of_the_opposite_sign_are_refused() {
    let dir = scratch("moment_arm_sign");
    for (example, file) in [
        (
            "arm26_elbow.toml",
            "data/arm26/moment_arms_r_elbow_flex.sto",
        ),
        (
            "gait_lowerlimb.toml",
            "data/gait_lowerlimb/walk36/moment_arms_knee_angle_r.sto",
        ),
    ] {
        let negated = scaled_copy(file, -1.0, &dir.join("negated_arms.sto"));
        let config = config_copy(example, &dir, |t| {
            t.replace(
                &format!("{}/{file}", root().display()),
                negated.to_str().unwrap(),
            )
        });
        rejected_by_check_and(
            "run",
            &config,
            &["negated_arms.sto", "column '", "opposite sign"],
        );
    }
}

/// An MVC recorded in another unit (the trial's own channels in kV: × 0.001) leaves the
/// normalised EMG at a thousand times its MVC: refused by check, run and `myodyn emg --mvc`,
/// naming the channel and the MVC file. The same MVC at full scale passes.
#[test]
fn an_mvc_in_another_unit_is_refused() {
    let dir = scratch("mvc_unit");
    let trial =
        myodyn_io::read_table(&root().join("data/c3d/gait_emg.c3d"), &Default::default()).unwrap();
    let channels = [
        "RVAS", "RLAT", "RGAS", "RTIB", "LVAS", "LLAT", "LGAS", "LTIB",
    ];
    let names: Vec<String> = channels.iter().map(|c| c.to_string()).collect();
    let mut mvc = trial.select(&names).unwrap();
    let with_mvc = |file: &Path| {
        config_copy("gait_c3d_emg.toml", &dir, |t| {
            t.replace(
                "normalisation = \"session_peak\"",
                "normalisation = \"mvc\"",
            )
            .replace(
                "emg = \"",
                &format!("mvc = [\"{}\"]\nemg = \"", file.display()),
            )
        })
    };
    let same = dir.join("mvc_volts.csv");
    myodyn_io::write_table(&same, &mvc).unwrap();
    let (ok, _, err) = myodyn(&["check", with_mvc(&same).to_str().unwrap()]);
    assert!(ok, "{err}");
    for c in channels {
        mvc.column_mut(c)
            .unwrap()
            .iter_mut()
            .for_each(|v| *v *= 1e-3);
    }
    let kilovolts = dir.join("mvc_kilovolts.csv");
    myodyn_io::write_table(&kilovolts, &mvc).unwrap();
    rejected_by_check_and(
        "run",
        &with_mvc(&kilovolts),
        &[
            "gait_emg.c3d",
            "column 'RVAS'",
            "mvc_kilovolts.csv",
            "another unit",
        ],
    );
    // `myodyn emg --mvc` refuses it too, and writes nothing.
    let output = dir.join("envelopes.sto");
    let (ok, _, err) = myodyn(&[
        "emg",
        root().join("data/c3d/gait_emg.c3d").to_str().unwrap(),
        "--channels",
        "RVAS,RTIB",
        "--mvc",
        kilovolts.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("1000.0 times its MVC peak"), "{err}");
    assert!(!output.exists());
}

/// A speeds file that is not the derivative of the lengths: arm26's in cm/s (× 100) and
/// walk36's negated are refused by check and run, naming the file and a muscle's column.
/// OpenSim's MuscleAnalysis speeds fit the lengths' derivative with 1.0001 (arm26) and
/// 0.997–1.03 (walk36, walk45, run81) and pass.
#[test]
fn speeds_that_are_not_the_lengths_derivative_are_refused() {
    let dir = scratch("speeds");
    for (example, file, factor) in [
        (
            "arm26_elbow.toml",
            "data/arm26/muscle_tendon_velocities.sto",
            100.0,
        ),
        (
            "gait_lowerlimb.toml",
            "data/gait_lowerlimb/walk36/muscle_tendon_velocities.sto",
            -1.0,
        ),
    ] {
        let wrong = scaled_copy(file, factor, &dir.join("wrong_speeds.sto"));
        // (The gait example differentiates smoothed lengths instead: here it reads the file.)
        let config = config_copy(example, &dir, |t| {
            t.replace(
                &format!("{}/{file}", root().display()),
                wrong.to_str().unwrap(),
            )
            .replace("velocity_lowpass_hz = 6.0", "")
        });
        rejected_by_check_and(
            "run",
            &config,
            &["wrong_speeds.sto", "column '", "not the lengthening speed"],
        );
    }
}
