//! The `myodyn` command: a thin layer over the pipeline and the stage crates.

use clap::{Args, Parser, Subcommand, ValueEnum};
use myodyn::emg_stage;
use myodyn::pipeline;
use myodyn::Error;
use myodyn_emg::{ChainSettings, EnvelopeSettings, GapPolicy, NotchSettings, Offset};
use myodyn_io::config::{Config, EmgInput};
use myodyn_io::{read_table, write_table, ReadOptions};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "myodyn",
    version,
    about = "EMG-driven musculoskeletal modelling: from lab recordings to muscle forces",
    long_about = "myodyn conditions EMG, drives Hill-type muscles with it, calibrates subject-specific \
models against inverse dynamics and reports the agreement. A run is described by one TOML \
configuration file (see docs/configuration.md); paths in it are relative to the file."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a configuration: conditions the EMG of every trial and writes the run folder.
    Run {
        /// The run's TOML configuration file.
        config: PathBuf,
    },
    /// Calibrate a subject against inverse dynamics: per-muscle strength gains (exact bounded
    /// least squares) and the nonlinear parameters of [calibration] (differential evolution);
    /// writes calibrated_subject.toml and calibration.json, then runs calibration and
    /// validation trials with the calibrated model.
    Calibrate {
        /// The run's TOML configuration file.
        config: PathBuf,
    },
    /// Validate a configuration and its data without running: files exist and parse, named
    /// columns exist, rates and time windows are compatible. Prints a summary.
    Check {
        /// The run's TOML configuration file.
        config: PathBuf,
    },
    /// Condition EMG from one file: offset → band-pass → notch → rectify → envelope, then ÷ MVC
    /// with --mvc (without it the envelopes stay in the file's units, e.g. volts).
    Emg(EmgArgs),
    /// Write the normalised curves of a muscle family as CSV with columns curve,x,y:
    /// active_force_length and passive_force_length (x = l̃ over [0.4, 1.8]), force_velocity
    /// (x = ṽ over [−1, 1], full activation, optimal length) and tendon_force_length
    /// (x = tendon length / slack length over [1.0, 1.06]; not for vilimek, which has none).
    Curves {
        /// vilimek, thelen2003, degroote2016, millard2012 or points (default parameters).
        #[arg(long)]
        family: String,
        /// Points per curve.
        #[arg(long, default_value_t = 141)]
        points: usize,
        /// Output CSV file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The numerical-instability study of Hill-type muscles (the seed review's Figures 3–5):
    /// two muscles pulling on a mass over a grid of total lengths × activations — every
    /// equilibrium and its effective stiffness, the unstable fraction per curve family — then
    /// the perturbed two-muscle simulation and a chain of 100 elements in series. Writes
    /// stability.json, unstable_fractions.csv, CSV of the simulations, SVG figures and
    /// stability.html into the folder.
    Stability {
        /// Folder to write the study into.
        #[arg(short, long)]
        output: PathBuf,
        /// Curve families (default parameters), comma-separated; the first is simulated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "millard2012,degroote2016,thelen2003,vilimek"
        )]
        families: Vec<String>,
        /// Shortest total length of the two muscles (L⁰).
        #[arg(long, default_value_t = 1.8)]
        total_length_min: f64,
        /// Longest total length (L⁰; the seed's text says 2.7, its Figure 4 2.8).
        #[arg(long, default_value_t = 2.8)]
        total_length_max: f64,
        /// Total lengths, evenly spaced.
        #[arg(long, default_value_t = 101)]
        total_lengths: usize,
        /// Activation levels of each muscle, evenly spaced over [0, 1].
        #[arg(long, default_value_t = 101)]
        activations: usize,
        /// Scan step of the equilibrium search (L⁰).
        #[arg(long, default_value_t = 1e-3)]
        scan_step: f64,
    },
    /// Synthesise a dataset with known truth from a configuration's [simulation] table: raw EMG
    /// at the EMG rate, an MVC trial, kinematics and the inverse-dynamics moments of the true
    /// model (deterministic for a seed); the truth is written to DIR/truth/.
    Simulate {
        /// A configuration with [subject] and [simulation].
        config: PathBuf,
        /// Folder to write the dataset into.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Import muscle parameters from an OpenSim model into a myodyn subject file.
    /// Every OpenSim 4.6 muscle class maps to the family with the same curves (Millard's to
    /// millard2012); what is not reproduced is printed per muscle and kept as its note.
    ImportOsim {
        /// The OpenSim model (.osim).
        model: PathBuf,
        /// Only these muscles, comma-separated (default: every supported muscle).
        #[arg(long, value_delimiter = ',')]
        muscles: Vec<String>,
        /// CSV with columns emg_channel,muscle: which EMG channels drive which muscles (a
        /// channel cell "a;b" drives the muscle by their mean; default: each muscle by a
        /// channel of its own name).
        #[arg(long)]
        emg_map: Option<PathBuf>,
        /// The degrees of freedom, comma-separated (default: every coordinate that is neither a
        /// translation nor driven by a coupler constraint).
        #[arg(long, value_delimiter = ',')]
        dofs: Vec<String>,
        /// The subject file to write (.toml).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Make a myodyn subject file from a CEINMS / CEINMS-RT subject file, with CEINMS's model
    /// choices (point curves, stiff tendon, recursive activation with exponential shape).
    ImportCeinms {
        /// The CEINMS subject file (.xml).
        subject: PathBuf,
        /// A CEINMS excitation-generator file (muscle ← weighted EMG channels); default: the
        /// subject's own <Channels> (CEINMS-RT).
        #[arg(long)]
        excitations: Option<PathBuf>,
        /// Only these muscles, comma-separated (default: the muscles of the subject's <DoFs>).
        #[arg(long, value_delimiter = ',')]
        muscles: Vec<String>,
        /// EMG sampling rate (Hz) at which CEINMS ran its per-sample activation filter C1, C2.
        #[arg(long, default_value_t = 100.0)]
        emg_rate: f64,
        /// Electromechanical delay (s): CEINMS keeps it in its calibration setup (EMD).
        #[arg(long, default_value_t = 0.0)]
        delay: f64,
        /// The subject file to write (.toml).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Markdown tables comparing several runs: the moments' agreement per trial, degree of
    /// freedom and run (with and without flagged cycles), and each muscle's activation and force
    /// against the first run's. A multi-combination folder counts as its combinations.
    Compare {
        /// LABEL=RUN_FOLDER, e.g. "myodyn calibrated=runs/gait_lowerlimb".
        #[arg(required = true)]
        runs: Vec<String>,
        /// Write the table to this file instead of printing it.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Run a study: every subject of a manifest under every variant, in parallel, resumable
    /// (runs whose folder holds the same configuration and inputs are skipped), then gather
    /// study.csv, study.json and study.html (docs/study.md).
    Study {
        /// The study manifest (.toml).
        manifest: PathBuf,
        /// Run only shard I of N (0-based, e.g. 3/100 for SLURM_ARRAY_TASK_ID=3 of an array of
        /// 100); gather afterwards with --gather.
        #[arg(long)]
        shard: Option<String>,
        /// Redo every run, up to date or not.
        #[arg(long)]
        force: bool,
        /// Only gather the run folders into the study's outputs (after sharded runs).
        #[arg(long)]
        gather: bool,
        /// Runs at a time (default: the machine's cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Fit a subject's polynomial muscle paths to a coordinate sweep of its OpenSim model
    /// (scripts/opensim_sweep.py writes one): each muscle's length as a polynomial in the
    /// coordinates it crosses, moment arms = −∂l/∂q; the held-out fit errors are printed and
    /// written beside the subject as <output>.fit.csv.
    FitPaths {
        /// The sweep folder (coordinates.sto, muscle_tendon_lengths.sto, moment_arms_<c>.sto).
        sweep: PathBuf,
        /// The subject file whose muscles get the paths.
        #[arg(long)]
        subject: PathBuf,
        /// The subject file to write (.toml).
        #[arg(short, long)]
        output: PathBuf,
        /// Highest total degree tried; the degree with the smallest held-out error is kept.
        #[arg(long, default_value_t = 8)]
        max_degree: u32,
    },
    /// Rebuild report.html (and metrics.csv) of a folder written by `myodyn run` (any mode,
    /// one or several static-optimisation combinations) or `myodyn calibrate`.
    Report {
        /// A run folder written by `myodyn run`.
        run_dir: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum OffsetArg {
    Mean,
    None,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum NormaliseArg {
    /// Each channel ÷ its MVC reference (needs --mvc).
    Mvc,
    /// Each channel ÷ its own peak over INPUT and the --mvc files.
    SessionPeak,
    /// Nothing: the envelopes stay in the input's units.
    None,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("envelope").args(["rms_ms", "lowpass"])))]
struct EmgArgs {
    /// Raw EMG: C3D, OpenSim .sto/.mot or CSV (a `time` column; Delsys EMGworks and Trigno Discover and Vicon Nexus exports as they are).
    input: PathBuf,
    /// Output table, .sto or .csv by extension: time plus one column per channel.
    #[arg(short, long, required_unless_present = "qa")]
    output: Option<PathBuf>,
    /// Channels to process, comma-separated (default: every channel of INPUT).
    #[arg(long, value_delimiter = ',')]
    channels: Vec<String>,
    /// Offset removal before filtering.
    #[arg(long, value_enum, default_value_t = OffsetArg::Mean)]
    offset: OffsetArg,
    /// Band-pass corners in Hz, LOW,HIGH (default 20,500; the high corner is lowered to
    /// 0.95 × Nyquist, with a note, when the rate does not allow 500 Hz).
    #[arg(long, value_delimiter = ',')]
    band: Option<Vec<f64>>,
    /// No band-pass at all.
    #[arg(long, conflicts_with = "band")]
    no_band: bool,
    /// Butterworth prototype order N, as scipy.signal.butter(N, ...): the band-pass has order
    /// 2N, doubled again by zero-phase filtering.
    #[arg(long, default_value_t = myodyn_emg::defaults::ORDER)]
    order: usize,
    /// Mains frequency to notch out (Hz), e.g. 50 or 60.
    #[arg(long)]
    notch: Option<f64>,
    /// Number of mains harmonics to notch (1 = the fundamental only).
    #[arg(long, default_value_t = myodyn_emg::defaults::NOTCH_HARMONICS)]
    notch_harmonics: usize,
    /// Centred RMS envelope over this window in ms (default: 75 ms, the seed protocol).
    #[arg(long)]
    rms_ms: Option<f64>,
    /// Linear envelope: zero-phase Butterworth low-pass at this cutoff (Hz).
    #[arg(long)]
    lowpass: Option<f64>,
    /// Order N of the envelope low-pass.
    #[arg(long, default_value_t = myodyn_emg::defaults::ORDER)]
    lowpass_order: usize,
    /// MVC trial(s) processed the same way; each channel is divided by its largest peak.
    /// Repeat the option for several MVC files. Without it (and without --normalise
    /// session-peak) nothing is normalised: the envelopes stay in the input's units.
    #[arg(long)]
    mvc: Vec<PathBuf>,
    /// MVC reference: the peak of the envelope's moving average over this window (s); 0 takes
    /// the peak sample.
    #[arg(long, default_value_t = 0.0)]
    mvc_window: f64,
    /// Normalisation: mvc, session-peak or none [default: mvc with --mvc, none without]. The
    /// unit goes into an .sto output's header line.
    #[arg(long, value_enum)]
    normalise: Option<NormaliseArg>,
    /// Time column of a CSV input if it is not the first column named `time`.
    #[arg(long)]
    time_column: Option<String>,
    /// Interpolate across NaN or empty samples instead of stopping with an error.
    #[arg(long)]
    allow_gaps: bool,
    /// Print the signal quality of every channel (clipping, flat, mains noise, mean and median
    /// frequency, baseline noise).
    #[arg(long)]
    qa: bool,
    /// Bridge raw artefact samples (beyond 10⁴ robust scales of the channel, or 10¹⁰⁰) linearly
    /// from the good samples around them, in INPUT and the MVC files, and say how many; without
    /// it an artefact is an error.
    #[arg(long)]
    repair_artefacts: bool,
}

/// A configuration file, read and checked.
fn load(path: &std::path::Path) -> Result<Config, Error> {
    Ok(Config::load(path)?)
}

/// glibc's malloc gives each thread an arena of its own, and memory freed in one arena is not
/// reused for another thread's blocks: a trial's columns, envelopes and filter buffers are made
/// and freed on different threads, and one run in five of `myodyn emg` on a 60 s × 16 channel
/// trial peaked 20 % higher (50 MB instead of 41). One arena for all threads (the blocks are
/// few and large, so they seldom wait on its lock) keeps the peak at what is alive.
fn settle_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes malloc's settings; called before any thread is started.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}

fn main() -> ExitCode {
    settle_allocator();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { config } => load(&config).and_then(|c| pipeline::run(&c)),
        Command::Check { config } => load(&config).and_then(|c| pipeline::check(&c)),
        Command::Calibrate { config } => load(&config).and_then(|c| pipeline::calibrate(&c)),
        Command::Emg(args) => emg_command(args),
        Command::Stability {
            output,
            families,
            total_length_min,
            total_length_max,
            total_lengths,
            activations,
            scan_step,
        } => {
            let settings = myodyn::stability::StudySettings {
                families,
                grid: myodyn_stability::pair::GridSettings {
                    total_length_min,
                    total_length_max,
                    total_lengths,
                    activations,
                    scan_step,
                },
                ..Default::default()
            };
            myodyn::stability::study(&settings)
                .and_then(|outcome| myodyn::stability::write_study(&output, &outcome))
        }
        Command::Simulate { config, output } => {
            load(&config).and_then(|c| myodyn::simulate::simulate(&c, &output))
        }
        Command::ImportOsim {
            model,
            muscles,
            emg_map,
            dofs,
            output,
        } => import_osim(&model, muscles, emg_map.as_deref(), dofs, &output),
        Command::ImportCeinms {
            subject,
            excitations,
            muscles,
            emg_rate,
            delay,
            output,
        } => import_ceinms(
            &subject,
            excitations.as_deref(),
            muscles,
            emg_rate,
            delay,
            &output,
        ),
        Command::Curves {
            family,
            points,
            output,
        } => myodyn::curves::write_curves(&family, points, &output),
        Command::Report { run_dir } => myodyn::report::write_report(&run_dir),
        Command::Study {
            manifest,
            shard,
            force,
            gather,
            jobs,
        } => study(&manifest, shard.as_deref(), force, gather, jobs),
        Command::FitPaths {
            sweep,
            subject,
            output,
            max_degree,
        } => myodyn::paths::fit_paths(&sweep, &subject, max_degree)
            .and_then(|fitted| myodyn::paths::write_fitted_paths(&fitted, &output)),
        Command::Compare { runs, output } => compare(&runs, output.as_deref()),
    };
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn emg_command(args: EmgArgs) -> Result<String, Error> {
    let options = ReadOptions {
        time_column: args.time_column.clone(),
        allow_gaps: args.allow_gaps,
    };
    let mut table = read_table(&args.input, &options)?;
    let channels = emg_stage::channels_of(&table, &args.channels)?;
    let mut notes = String::new();
    for note in &table.notes {
        notes.push_str(&format!("note: {}: {note}\n", args.input.display()));
    }
    let repair = |table: &mut myodyn_io::Table, path: &std::path::Path, notes: &mut String| {
        if !args.repair_artefacts {
            return Ok::<(), Error>(());
        }
        let present: Vec<String> = channels
            .iter()
            .filter(|c| table.index_of(c).is_ok())
            .cloned()
            .collect();
        for (c, n) in myodyn::trial::repair_artefacts(table, &present)? {
            notes.push_str(&format!(
                "note: {}: {n} artefact sample(s) of channel '{c}' bridged linearly\n",
                path.display()
            ));
        }
        Ok(())
    };
    repair(&mut table, &args.input, &mut notes)?;
    myodyn::trial::plausible_emg(&table, &channels, EmgInput::Raw, &args.input)?;
    let rate = table.uniform_rate(emg_stage::RATE_TOLERANCE)?;
    let band_hz = if args.no_band {
        None
    } else {
        match &args.band {
            Some(b) if b.len() == 2 && b[0] > 0.0 && b[0] < b[1] => Some((b[0], b[1])),
            Some(b) => {
                return Err(Error::new(format!(
                    "--band {b:?}: expected LOW,HIGH in Hz with 0 < LOW < HIGH, e.g. --band 20,500"
                )))
            }
            None => {
                let (low, high) = myodyn_emg::defaults::BAND_HZ;
                let high = if high < rate / 2.0 {
                    high
                } else {
                    let lowered = (0.95 * rate / 2.0 * 10.0).floor() / 10.0;
                    notes.push_str(&format!(
                        "note: {high} Hz is not below the Nyquist frequency of this {rate} Hz file; band-pass {low}–{lowered} Hz used instead (choose with --band)\n"
                    ));
                    lowered
                };
                Some((low, high))
            }
        }
    };
    let envelope = match (args.rms_ms, args.lowpass) {
        (_, Some(cutoff_hz)) => EnvelopeSettings::Lowpass {
            cutoff_hz,
            order: args.lowpass_order,
        },
        (Some(ms), None) => EnvelopeSettings::Rms {
            window_s: ms / 1000.0,
        },
        (None, None) => EnvelopeSettings::Rms {
            window_s: myodyn_emg::defaults::RMS_WINDOW_S,
        },
    };
    let settings = ChainSettings {
        offset: match args.offset {
            OffsetArg::Mean => Offset::Mean,
            OffsetArg::None => Offset::None,
        },
        band_hz,
        order: args.order,
        notch: args.notch.map(|frequency_hz| NotchSettings {
            frequency_hz,
            harmonics: args.notch_harmonics,
            width_hz: myodyn_emg::defaults::NOTCH_WIDTH_HZ,
        }),
        rectify: true,
        envelope,
        gaps: if args.allow_gaps {
            GapPolicy::Interpolate
        } else {
            GapPolicy::Error
        },
    };
    let mut out = String::new();
    if args.qa {
        out.push_str(&format!("{} ({} Hz)\n", args.input.display(), rate));
        out.push_str(&emg_stage::format_quality(&emg_stage::quality_of(
            &table, &channels,
        )?));
    }
    let Some(output) = args.output else {
        eprint!("{notes}");
        return Ok(out);
    };
    // The raw table's units are all that is needed of it after conditioning.
    let raw_units: Vec<Option<String>> = channels
        .iter()
        .map(|c| table.index_of(c).ok().and_then(|k| table.units[k].clone()))
        .collect();
    let (mut envelopes, _) =
        emg_stage::condition_owned(table, &channels, &settings, EmgInput::Raw)?;
    let normalise = args.normalise.unwrap_or(if args.mvc.is_empty() {
        NormaliseArg::None
    } else {
        NormaliseArg::Mvc
    });
    match (normalise, args.mvc.is_empty()) {
        (NormaliseArg::Mvc, true) => {
            return Err(Error::new(
                "--normalise mvc needs the MVC trial(s): --mvc FILE (or --normalise session-peak)",
            ))
        }
        (NormaliseArg::None, false) => {
            return Err(Error::new(
                "--mvc given with --normalise none: the MVC files would not be used",
            ))
        }
        _ => {}
    }
    // The input's unit, where the file says it (C3D analogs), for the output's header.
    let input_unit = {
        let units: Vec<String> = raw_units.iter().flatten().cloned().collect();
        match units.first() {
            Some(u) if units.len() == channels.len() && units.iter().all(|x| x == u) => u.clone(),
            _ => "the input's units".to_string(),
        }
    };
    let unit = match normalise {
        NormaliseArg::Mvc => "× MVC".to_string(),
        NormaliseArg::SessionPeak => "× session peak".to_string(),
        NormaliseArg::None => input_unit,
    };
    if normalise == NormaliseArg::SessionPeak {
        let mut mvc = Vec::new();
        for path in &args.mvc {
            let mut table = read_table(path, &options)?;
            repair(&mut table, path, &mut notes)?;
            mvc.push(table);
        }
        let mvc: Vec<&myodyn_io::Table> = mvc.iter().collect();
        let peaks =
            emg_stage::session_peaks(&[&envelopes], &mvc, &channels, &settings, EmgInput::Raw)?;
        if let Some((c, p)) = channels
            .iter()
            .zip(&peaks)
            .find(|(_, p)| !(p.is_finite() && **p > 0.0))
        {
            return Err(Error::in_file(
                &args.input,
                format!("channel '{c}' peaks at {p} over the session: a flat channel cannot be normalised"),
            ));
        }
        emg_stage::normalise_table(&mut envelopes, &peaks)?;
    }
    if normalise == NormaliseArg::Mvc {
        let mut mvc = args
            .mvc
            .iter()
            .map(|p| read_table(p, &options))
            .collect::<Result<Vec<_>, _>>()?;
        for (path, table) in args.mvc.iter().zip(mvc.iter_mut()) {
            repair(table, path, &mut notes)?;
        }
        let peaks = emg_stage::mvc_peaks(
            &args.input,
            &mvc,
            &channels,
            &settings,
            EmgInput::Raw,
            args.mvc_window,
        )?;
        let exceedances = emg_stage::normalise_table(&mut envelopes, &peaks)?;
        emg_stage::refuse_beyond_reference(
            &args.input,
            "",
            &channels,
            &exceedances,
            &emg_stage::mvc_reference(&args.mvc),
        )?;
        for (c, e) in channels.iter().zip(&exceedances) {
            if e.samples_above_one > 0 {
                notes.push_str(&format!(
                    "note: channel '{c}' exceeds its MVC peak on {} samples (peak {:.3} × MVC); values were kept, not clipped\n",
                    e.samples_above_one, e.peak
                ));
            }
        }
    }
    envelopes.name = format!("myodyn emg envelopes ({unit})");
    write_table(&output, &envelopes)?;
    eprint!("{notes}");
    out.push_str(&format!(
        "wrote {}: {} channel(s), {} samples at {rate} Hz\n",
        output.display(),
        channels.len(),
        envelopes.n_rows()
    ));
    Ok(out)
}

fn study(
    manifest: &std::path::Path,
    shard: Option<&str>,
    force: bool,
    gather: bool,
    jobs: Option<usize>,
) -> Result<String, Error> {
    let plan = myodyn::study::plan_study(manifest)?;
    if gather {
        return myodyn::study::write_gathered(&plan, &myodyn::study::gather(&plan));
    }
    let shard = match shard {
        None => None,
        Some(text) => {
            let parsed = text.split_once('/').and_then(|(i, n)| {
                Some((
                    i.trim().parse::<usize>().ok()?,
                    n.trim().parse::<usize>().ok()?,
                ))
            });
            match parsed {
                Some((i, n)) if n > 0 && i < n => Some((i, n)),
                _ => {
                    return Err(Error::new(format!(
                        "--shard {text}: expected I/N with 0 ≤ I < N, e.g. 3/100"
                    )))
                }
            }
        }
    };
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("study {bar:30} {pos}/{len} runs, ETA {eta}")
            .expect("valid template"),
    );
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let outcome = myodyn::study::run_study(&plan, shard, force, jobs, &progress)?;
    bar.finish_and_clear();
    let mut out = format!(
        "study '{}': {} runs in {}, {} done, {} up to date (skipped), {} failed\n",
        plan.name,
        outcome.in_shard,
        shard
            .map(|(i, n)| format!("shard {i}/{n}"))
            .unwrap_or_else(|| "the study".into()),
        outcome.done,
        outcome.skipped,
        outcome.failed.len()
    );
    for (id, e) in &outcome.failed {
        out.push_str(&format!("failed: {id}: {e}\n"));
    }
    if shard.is_none() {
        out.push_str(&myodyn::study::write_gathered(
            &plan,
            &myodyn::study::gather(&plan),
        )?);
    } else {
        out.push_str("gather the shards with --gather once every shard has run\n");
    }
    Ok(out)
}

fn compare(runs: &[String], output: Option<&std::path::Path>) -> Result<String, Error> {
    let runs = runs
        .iter()
        .map(|r| match r.split_once('=') {
            Some((label, dir)) if !label.is_empty() && !dir.is_empty() => {
                Ok((label.to_string(), PathBuf::from(dir)))
            }
            _ => Err(Error::new(format!("'{r}': expected LABEL=RUN_FOLDER"))),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let table = myodyn::report::compare(&runs)?;
    match output {
        Some(path) => {
            myodyn_io::write_atomic(path, table.as_bytes())?;
            Ok(format!("wrote {}\n", path.display()))
        }
        None => Ok(table),
    }
}

fn import_ceinms(
    subject: &std::path::Path,
    excitations: Option<&std::path::Path>,
    muscles: Vec<String>,
    emg_rate_hz: f64,
    delay_s: f64,
    output: &std::path::Path,
) -> Result<String, Error> {
    let text = std::fs::read_to_string(subject).map_err(|e| Error::io(subject, &e))?;
    let excitations = match excitations {
        None => None,
        Some(path) => Some((
            std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?,
            path.display().to_string(),
        )),
    };
    if !(emg_rate_hz.is_finite() && emg_rate_hz > 0.0) {
        return Err(Error::new(format!(
            "--emg-rate {emg_rate_hz}: expected a positive rate in Hz"
        )));
    }
    if !(delay_s.is_finite() && delay_s >= 0.0) {
        return Err(Error::new(format!(
            "--delay {delay_s}: expected a delay ≥ 0 s"
        )));
    }
    let options = myodyn_model::ceinms::CeinmsImportOptions {
        muscles,
        excitations,
        emg_rate_hz,
        delay_s,
    };
    let text = myodyn_model::ceinms::import_ceinms(&text, &subject.display().to_string(), &options)
        .map_err(|source| Error::Model { path: None, source })?;
    // The written file must read back as a valid subject.
    let parsed = myodyn_model::Subject::parse(&text, &output.display().to_string())
        .map_err(|source| Error::Model { path: None, source })?;
    myodyn_io::write_atomic(output, text.as_bytes())?;
    Ok(format!(
        "wrote {} ({} muscles, dofs {})\n",
        output.display(),
        parsed.muscles.len(),
        parsed.dofs.join(", ")
    ))
}

fn import_osim(
    model: &std::path::Path,
    muscles: Vec<String>,
    emg_map: Option<&std::path::Path>,
    dofs: Vec<String>,
    output: &std::path::Path,
) -> Result<String, Error> {
    let imported = myodyn::import::import_osim(model, muscles, emg_map, dofs, output)?;
    myodyn_io::write_atomic(output, imported.text.as_bytes())?;
    let mut summary = format!(
        "wrote {}: {} muscles, dofs {}\n",
        output.display(),
        imported.subject.muscles.len(),
        imported.subject.dofs.join(", ")
    );
    for note in &imported.notes {
        summary.push_str(&format!("note: {note}\n"));
    }
    Ok(summary)
}
