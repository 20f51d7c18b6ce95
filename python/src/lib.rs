//! # myodyn's Python bindings (`myodyn._myodyn`)
//!
//! The thin layer between the library and Python: numpy arrays in, numpy arrays and plain
//! Python values out; `python/myodyn/__init__.py` turns them into pandas DataFrames. Every call
//! that computes releases the GIL; every myodyn error becomes a `myodyn.MyodynError` with the
//! library's own message (the file, line, column or key it names).

// pyo3 0.22's create_exception! checks a cfg of its own.
#![allow(unexpected_cfgs)]
// pyo3 0.22's #[pyfunction] expands to a conversion clippy flags as useless.
#![allow(clippy::useless_conversion)]

use myodyn::plan::{Plan, Purpose};
use myodyn_emg::chain::{
    ChainSettings, EmgChain, EnvelopeSettings, GapPolicy, NotchSettings, Offset,
};
use myodyn_io::config::Config;
use numpy::ndarray::{Array2, ArrayD, IxDyn, ShapeBuilder};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

create_exception!(
    _myodyn,
    MyodynError,
    pyo3::exceptions::PyException,
    "An input myodyn refuses, or a computation that failed; the message names the input."
);

fn error(e: impl std::fmt::Display) -> PyErr {
    MyodynError::new_err(e.to_string())
}

/// Rows (channels) of a 1-D or 2-D float array, and whether it was 1-D.
fn channels_of(x: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<(Vec<Vec<f64>>, bool)> {
    let view = x.as_array();
    match view.ndim() {
        1 => Ok((vec![view.iter().copied().collect()], true)),
        2 => Ok((
            view.outer_iter()
                .map(|row| row.iter().copied().collect())
                .collect(),
            false,
        )),
        n => Err(error(format!(
            "expected a 1-D signal or a 2-D array of channels × samples, got {n} dimensions"
        ))),
    }
}

fn shaped<'py>(
    py: Python<'py>,
    rows: Vec<Vec<f64>>,
    one_dimensional: bool,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let samples = rows.first().map_or(0, Vec::len);
    let shape = if one_dimensional {
        vec![samples]
    } else {
        vec![rows.len(), samples]
    };
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    let array = ArrayD::from_shape_vec(IxDyn(&shape), flat).map_err(error)?;
    Ok(array.into_pyarray_bound(py))
}

/// Run a chain over every channel of `x` without the GIL.
fn run_chain<'py>(
    py: Python<'py>,
    x: PyReadonlyArrayDyn<'py, f64>,
    rate: f64,
    settings: ChainSettings,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (rows, one) = channels_of(&x)?;
    let out = py.allow_threads(move || {
        let chain = EmgChain::new(&settings, rate)?;
        let named: Vec<(String, &[f64])> = rows
            .iter()
            .enumerate()
            .map(|(k, r)| (format!("channel {k}"), r.as_slice()))
            .collect();
        let refs: Vec<(&str, &[f64])> = named.iter().map(|(n, r)| (n.as_str(), *r)).collect();
        chain.process_channels(&refs)
    });
    shaped(py, out.map_err(error)?, one)
}

fn offset_of(name: &str) -> PyResult<Offset> {
    match name {
        "mean" => Ok(Offset::Mean),
        "none" => Ok(Offset::None),
        other => Err(error(format!(
            "offset = '{other}': expected 'mean' or 'none'"
        ))),
    }
}

/// The whole conditioning chain: offset → band-pass → notch → rectify → envelope.
#[pyfunction]
#[pyo3(signature = (x, rate, band=Some(myodyn_emg::chain::defaults::BAND_HZ), order=myodyn_emg::chain::defaults::ORDER, offset="mean", notch_hz=None, notch_harmonics=1, notch_width_hz=2.0, rms_s=Some(myodyn_emg::chain::defaults::RMS_WINDOW_S), lowpass_hz=None, lowpass_order=2, allow_gaps=false))]
#[allow(clippy::too_many_arguments)]
fn envelope<'py>(
    py: Python<'py>,
    x: PyReadonlyArrayDyn<'py, f64>,
    rate: f64,
    band: Option<(f64, f64)>,
    order: usize,
    offset: &str,
    notch_hz: Option<f64>,
    notch_harmonics: usize,
    notch_width_hz: f64,
    rms_s: Option<f64>,
    lowpass_hz: Option<f64>,
    lowpass_order: usize,
    allow_gaps: bool,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let envelope = match (lowpass_hz, rms_s) {
        (Some(cutoff_hz), _) => EnvelopeSettings::Lowpass {
            cutoff_hz,
            order: lowpass_order,
        },
        (None, Some(window_s)) => EnvelopeSettings::Rms { window_s },
        (None, None) => EnvelopeSettings::None,
    };
    let settings = ChainSettings {
        offset: offset_of(offset)?,
        band_hz: band,
        order,
        notch: notch_hz.map(|frequency_hz| NotchSettings {
            frequency_hz,
            harmonics: notch_harmonics,
            width_hz: notch_width_hz,
        }),
        rectify: true,
        envelope,
        gaps: if allow_gaps {
            GapPolicy::Interpolate
        } else {
            GapPolicy::Error
        },
    };
    run_chain(py, x, rate, settings)
}

/// One step of the chain on its own: "bandpass", "notch", "rectify", "rms", "lowpass".
#[pyfunction]
#[pyo3(signature = (step, x, rate, band=None, order=2, notch_hz=None, notch_harmonics=1, notch_width_hz=2.0, window_s=None, cutoff_hz=None))]
#[allow(clippy::too_many_arguments)]
fn step<'py>(
    py: Python<'py>,
    step: &str,
    x: PyReadonlyArrayDyn<'py, f64>,
    rate: f64,
    band: Option<(f64, f64)>,
    order: usize,
    notch_hz: Option<f64>,
    notch_harmonics: usize,
    notch_width_hz: f64,
    window_s: Option<f64>,
    cutoff_hz: Option<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mut settings = ChainSettings {
        offset: Offset::None,
        band_hz: None,
        order,
        notch: None,
        rectify: false,
        envelope: EnvelopeSettings::None,
        gaps: GapPolicy::Error,
    };
    let missing = |what: &str| error(format!("step '{step}' needs {what}"));
    match step {
        "bandpass" => settings.band_hz = Some(band.ok_or_else(|| missing("band=(low, high)"))?),
        "notch" => {
            settings.notch = Some(NotchSettings {
                frequency_hz: notch_hz.ok_or_else(|| missing("notch_hz"))?,
                harmonics: notch_harmonics,
                width_hz: notch_width_hz,
            })
        }
        "rectify" => settings.rectify = true,
        "rms" => {
            settings.envelope = EnvelopeSettings::Rms {
                window_s: window_s.ok_or_else(|| missing("window_s"))?,
            }
        }
        "lowpass" => {
            settings.envelope = EnvelopeSettings::Lowpass {
                cutoff_hz: cutoff_hz.ok_or_else(|| missing("cutoff_hz"))?,
                order,
            }
        }
        other => {
            return Err(error(format!(
                "unknown step '{other}': expected bandpass, notch, rectify, rms or lowpass"
            )))
        }
    }
    run_chain(py, x, rate, settings)
}

/// A table as (time, labels, data[samples × columns], metadata). The data are stored a column
/// after another (Fortran order): each column is one copy, and that is the layout pandas keeps
/// a frame's floats in, so `pandas.DataFrame` takes them without another.
fn table_to_python(py: Python<'_>, table: &myodyn_io::Table) -> PyResult<PyObject> {
    let rows = table.n_rows();
    let columns = table.columns();
    let flat = columns.concat();
    let data = Array2::from_shape_vec((rows, columns.len()).f(), flat).map_err(error)?;
    let meta = PyDict::new_bound(py);
    meta.set_item("name", &table.name)?;
    meta.set_item("time_label", &table.time_label)?;
    meta.set_item("in_degrees", table.in_degrees)?;
    meta.set_item(
        "source",
        table.source.as_ref().map(|p| p.display().to_string()),
    )?;
    meta.set_item("units", table.units.clone())?;
    meta.set_item("notes", table.notes.clone())?;
    Ok((
        table.time().to_vec().into_pyarray_bound(py),
        PyList::new_bound(py, table.labels()),
        data.into_pyarray_bound(py),
        meta,
    )
        .into_py(py))
}

/// Read a .sto/.mot, CSV or C3D (analog channels) file.
#[pyfunction]
#[pyo3(signature = (path, time_column=None, allow_gaps=false))]
fn read(
    py: Python<'_>,
    path: PathBuf,
    time_column: Option<String>,
    allow_gaps: bool,
) -> PyResult<PyObject> {
    let options = myodyn_io::ReadOptions {
        time_column,
        allow_gaps,
    };
    let table = py
        .allow_threads(|| myodyn_io::read_table(&path, &options))
        .map_err(error)?;
    table_to_python(py, &table)
}

/// Write a table (time, labels, data[samples × columns]) as .sto or .csv by the extension.
#[pyfunction]
#[pyo3(signature = (path, time, labels, data, in_degrees=false, name=None))]
fn write(
    path: PathBuf,
    time: Vec<f64>,
    labels: Vec<String>,
    data: PyReadonlyArray2<'_, f64>,
    in_degrees: bool,
    name: Option<String>,
) -> PyResult<()> {
    let view = data.as_array();
    if view.shape()[0] != time.len() || view.shape()[1] != labels.len() {
        return Err(error(format!(
            "{}: data of shape {:?} for {} times and {} labels",
            path.display(),
            data.shape(),
            time.len(),
            labels.len()
        )));
    }
    let columns: Vec<Vec<f64>> = (0..labels.len())
        .map(|c| view.column(c).iter().copied().collect())
        .collect();
    let mut table =
        myodyn_io::Table::new(time, labels, columns).map_err(|e| error(e.with_path(&path)))?;
    table.in_degrees = in_degrees;
    table.name = name.unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    myodyn_io::write_table(&path, &table).map_err(error)
}

/// A file's text, or an error naming it.
fn read_text(path: &std::path::Path) -> PyResult<String> {
    std::fs::read_to_string(path).map_err(|e| error(format!("{}: {e}", path.display())))
}

/// A subject: degrees of freedom and muscles, from a subject file or an OpenSim model.
#[pyclass(name = "Subject", module = "myodyn")]
struct PySubject {
    inner: myodyn_model::Subject,
    text: String,
    notes: Vec<String>,
}

#[pymethods]
impl PySubject {
    /// Read a myodyn subject file (TOML, docs/subject.md).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<PySubject> {
        let text = read_text(&path)?;
        let inner =
            myodyn_model::Subject::parse(&text, &path.display().to_string()).map_err(error)?;
        Ok(PySubject {
            inner,
            text,
            notes: Vec::new(),
        })
    }

    /// Import an OpenSim model's muscles (every OpenSim 4.6 muscle class), as `myodyn
    /// import-osim`; `channels` maps EMG channel → muscle (default: a channel of each muscle's
    /// name).
    #[staticmethod]
    #[pyo3(signature = (path, muscles=None, dofs=None, channels=None))]
    fn from_osim(
        path: PathBuf,
        muscles: Option<Vec<String>>,
        dofs: Option<Vec<String>>,
        channels: Option<Vec<(String, String)>>,
    ) -> PyResult<PySubject> {
        let text = read_text(&path)?;
        let source = path.display().to_string();
        let imported = myodyn_model::osim::import_subject(
            &text,
            &source,
            &myodyn_model::osim::ImportOptions {
                muscles: muscles.unwrap_or_default(),
                channel_map: channels.unwrap_or_default(),
                dofs: dofs.unwrap_or_default(),
            },
        )
        .map_err(error)?;
        let inner = myodyn_model::Subject::parse(&imported.text, &source).map_err(error)?;
        Ok(PySubject {
            inner,
            text: imported.text,
            notes: imported.notes,
        })
    }

    /// Import a CEINMS subject (XML) with CEINMS's model choices, as `myodyn import-ceinms`:
    /// `excitations` an excitation-generator file, `emg_rate_hz` the rate CEINMS ran its
    /// activation filter at, `delay_s` its electromechanical delay.
    #[staticmethod]
    #[pyo3(signature = (path, excitations=None, muscles=None, emg_rate_hz=100.0, delay_s=0.0))]
    fn from_ceinms(
        path: PathBuf,
        excitations: Option<PathBuf>,
        muscles: Option<Vec<String>>,
        emg_rate_hz: f64,
        delay_s: f64,
    ) -> PyResult<PySubject> {
        let text = read_text(&path)?;
        let excitations = match &excitations {
            Some(p) => Some((read_text(p)?, p.display().to_string())),
            None => None,
        };
        if !(emg_rate_hz.is_finite() && emg_rate_hz > 0.0) {
            return Err(error(format!(
                "emg_rate_hz = {emg_rate_hz}: expected a positive rate in Hz"
            )));
        }
        if !(delay_s.is_finite() && delay_s >= 0.0) {
            return Err(error(format!(
                "delay_s = {delay_s}: expected a delay ≥ 0 s"
            )));
        }
        let source = path.display().to_string();
        let text = myodyn_model::ceinms::import_ceinms(
            &text,
            &source,
            &myodyn_model::ceinms::CeinmsImportOptions {
                muscles: muscles.unwrap_or_default(),
                excitations,
                emg_rate_hz,
                delay_s,
            },
        )
        .map_err(error)?;
        let inner = myodyn_model::Subject::parse(&text, &source).map_err(error)?;
        Ok(PySubject {
            inner,
            text,
            notes: Vec::new(),
        })
    }

    /// Its name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Its degrees of freedom.
    #[getter]
    fn dofs(&self) -> Vec<String> {
        self.inner.dofs.clone()
    }

    /// What an import could not reproduce of the OpenSim model, one line per muscle.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }

    /// The muscles' parameters, one dict per muscle.
    fn muscles(&self, py: Python<'_>) -> PyResult<PyObject> {
        let list = PyList::empty_bound(py);
        for m in &self.inner.muscles {
            let p = &m.unit.parameters;
            let d = PyDict::new_bound(py);
            d.set_item("name", m.name())?;
            d.set_item("family", p.curves.family_name())?;
            d.set_item("max_isometric_force", p.max_isometric_force)?;
            d.set_item("optimal_fiber_length", p.optimal_fiber_length)?;
            d.set_item("tendon_slack_length", p.tendon_slack_length)?;
            d.set_item("pennation_angle_at_optimal", p.pennation_angle_at_optimal)?;
            d.set_item("max_contraction_velocity", p.max_contraction_velocity)?;
            d.set_item("strength_gain", p.strength_gain)?;
            d.set_item("tendon", format!("{:?}", p.tendon).to_lowercase())?;
            d.set_item("channels", m.channels.clone())?;
            d.set_item("delay_s", m.activation.delay_s)?;
            list.append(d)?;
        }
        Ok(list.into_py(py))
    }

    /// The subject file's text (what `from_osim` imported, or the file read).
    fn to_toml(&self) -> String {
        self.text.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Subject('{}', {} muscles, dofs {:?})",
            self.inner.name,
            self.inner.muscles.len(),
            self.inner.dofs
        )
    }
}

/// A configuration from a file path, or from the JSON text of a dict whose relative paths are
/// relative to `base_dir`.
fn config_of(
    path: Option<PathBuf>,
    json: Option<String>,
    base_dir: Option<PathBuf>,
) -> PyResult<Config> {
    match (path, json) {
        (Some(path), None) => Config::load(&path).map_err(error),
        (None, Some(json)) => {
            let value: toml::Value = serde_json::from_str(&json)
                .map_err(|e| error(format!("the configuration dict: {e}")))?;
            let text = toml::to_string(&value)
                .map_err(|e| error(format!("the configuration dict: {e}")))?;
            let base = match base_dir {
                Some(b) => b,
                None => std::env::current_dir().map_err(error)?,
            };
            Config::parse(&text, &base.join("<configuration dict>.toml")).map_err(error)
        }
        _ => Err(error("give a configuration file or a dict")),
    }
}

/// An outcome as {summary, tables: {folder: {stem: table}}, documents: {file: JSON text},
/// files: {file: text}}.
fn outcome_to_python(py: Python<'_>, outcome: &myodyn::output::Outcome) -> PyResult<PyObject> {
    let out = PyDict::new_bound(py);
    out.set_item("summary", &outcome.summary)?;
    let tables = PyDict::new_bound(py);
    for (folder, stem, table) in &outcome.tables {
        let key = folder.display().to_string();
        let per_folder = match tables.get_item(&key)? {
            Some(d) => d.downcast_into::<PyDict>()?,
            None => {
                let d = PyDict::new_bound(py);
                tables.set_item(&key, &d)?;
                d
            }
        };
        per_folder.set_item(*stem, table_to_python(py, table)?)?;
    }
    out.set_item("tables", tables)?;
    let documents = PyDict::new_bound(py);
    for (file, document) in &outcome.documents {
        documents.set_item(file.display().to_string(), document.to_string())?;
    }
    out.set_item("documents", documents)?;
    let files = PyDict::new_bound(py);
    for (file, text) in &outcome.files {
        files.set_item(file.display().to_string(), text)?;
    }
    out.set_item("files", files)?;
    Ok(out.into_py(py))
}

/// `myodyn run` (and `myodyn calibrate` with `calibrate=True`) without the command line: the
/// outcome in memory, the run folder written only with `write=True`.
#[pyfunction]
#[pyo3(signature = (path=None, json=None, base_dir=None, calibrate=false, write=false))]
fn run(
    py: Python<'_>,
    path: Option<PathBuf>,
    json: Option<String>,
    base_dir: Option<PathBuf>,
    calibrate: bool,
    write: bool,
) -> PyResult<PyObject> {
    let config = config_of(path, json, base_dir)?;
    let outcome = py
        .allow_threads(
            move || -> myodyn::Result<(myodyn::output::Outcome, Option<String>)> {
                let purpose = if calibrate {
                    Purpose::Calibrate
                } else {
                    Purpose::Run
                };
                let plan = Plan::build(config, purpose)?;
                let outcome = if calibrate {
                    myodyn::modes::calibrate::calibrate(&plan)?
                } else {
                    myodyn::pipeline::compute(&plan)?
                };
                if write {
                    let command = if calibrate { "calibrate" } else { "run" };
                    let summary = myodyn::pipeline::write(&plan, outcome.clone(), command)?;
                    return Ok((outcome, Some(summary)));
                }
                Ok((outcome, None))
            },
        )
        .map_err(error)?;
    let result = outcome_to_python(py, &outcome.0)?;
    if let Some(summary) = outcome.1 {
        result.bind(py).set_item("written", summary)?;
    }
    Ok(result)
}

/// `myodyn simulate`: a synthetic dataset with known truth from a configuration's
/// `[simulation]`, written to `output`.
#[pyfunction]
fn simulate(py: Python<'_>, path: PathBuf, output: PathBuf) -> PyResult<String> {
    let config = Config::load(&path).map_err(error)?;
    py.allow_threads(|| myodyn::simulate::simulate(&config, &output))
        .map_err(error)
}

/// `myodyn check`: the plan's summary, or the error `run` would give.
#[pyfunction]
#[pyo3(signature = (path=None, json=None, base_dir=None))]
fn check(
    py: Python<'_>,
    path: Option<PathBuf>,
    json: Option<String>,
    base_dir: Option<PathBuf>,
) -> PyResult<String> {
    let config = config_of(path, json, base_dir)?;
    py.allow_threads(|| myodyn::pipeline::check(&config))
        .map_err(error)
}

#[pymodule]
fn _myodyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MyodynError", m.py().get_type_bound::<MyodynError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(envelope, m)?)?;
    m.add_function(wrap_pyfunction!(step, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(write, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_class::<PySubject>()?;
    Ok(())
}
