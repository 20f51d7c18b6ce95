"""myodyn in Python: EMG-driven neuromusculoskeletal modelling with numpy and pandas.

The library is the Rust workspace of this repository; this package calls it in-process (no
files are written unless asked) and hands results back as numpy arrays and pandas DataFrames.
Errors are :class:`MyodynError` with the library's own message, which names the file, line,
column or key at fault.

>>> import myodyn
>>> table = myodyn.read("data/arm26/arm26_InverseDynamics_filtered.sto")   # doctest: +SKIP
>>> result = myodyn.run("configs/arm26_elbow.toml")                          # doctest: +SKIP
>>> result.moments["elbow_flexion"].head()                                   # doctest: +SKIP
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np
import pandas as pd

from . import emg
from ._myodyn import MyodynError, Subject, __version__
from . import _myodyn

__all__ = [
    "MyodynError",
    "Subject",
    "RunResult",
    "CalibrationResult",
    "read",
    "write",
    "run",
    "calibrate",
    "check",
    "simulate",
    "emg",
    "__version__",
]

PathLike = Union[str, "os.PathLike[str]"]
Config = Union[PathLike, Mapping[str, Any]]


def _frame(table) -> pd.DataFrame:
    time, labels, data, meta = table
    # The array is new and only the frame will hold it, so pandas takes it as it is (column after
    # column, pandas' own layout) instead of copying it.
    frame = pd.DataFrame(np.asarray(data), columns=list(labels), index=pd.Index(np.asarray(time), name="time"),
                         copy=False)
    frame.attrs.update(meta)
    return frame


def read(path: PathLike, time_column: Optional[str] = None, allow_gaps: bool = False) -> pd.DataFrame:
    """Read an OpenSim .sto/.mot, a CSV or a C3D file's analog channels.

    Returns a DataFrame indexed by time (s) with one column per channel or coordinate; its
    ``attrs`` hold the metadata: ``name``, ``time_label``, ``in_degrees``, ``source``, ``units``
    (per column, where the file gives them, e.g. C3D analogs) and ``notes`` (what the reader
    tolerated). A file myodyn refuses raises :class:`MyodynError` naming the file and line.
    """
    return _frame(_myodyn.read(os.fspath(path), time_column, allow_gaps))


def write(frame: pd.DataFrame, path: PathLike) -> None:
    """Write a DataFrame indexed by time as .sto or .csv (by the extension), whole or not at all.

    ``frame.attrs["in_degrees"]`` and ``frame.attrs["name"]`` go into an OpenSim header.
    """
    _myodyn.write(
        os.fspath(path),
        [float(t) for t in frame.index],
        [str(c) for c in frame.columns],
        np.ascontiguousarray(frame.to_numpy(dtype=float)),
        bool(frame.attrs.get("in_degrees", False)),
        frame.attrs.get("name"),
    )


def _config_arguments(config: Config, base_dir: Optional[PathLike]) -> Dict[str, Any]:
    if isinstance(config, Mapping):
        return {
            "json": json.dumps(config),
            "base_dir": os.fspath(base_dir) if base_dir is not None else None,
        }
    return {"path": os.fspath(config)}


@dataclass
class RunResult:
    """A run's outcome in memory: per trial, its tables as DataFrames; the metrics as a dict."""

    summary: str
    tables: Dict[str, Dict[str, pd.DataFrame]]
    documents: Dict[str, Any]
    files: Dict[str, str] = field(default_factory=dict)
    written: Optional[str] = None

    def _per_trial(self, stem: str) -> Dict[str, pd.DataFrame]:
        return {trial: tables[stem] for trial, tables in self.tables.items() if stem in tables}

    @property
    def metrics(self) -> Dict[str, Any]:
        """metrics.json (or emg_summary.json for mode emg) as a dict."""
        for name in ("metrics.json", "emg_summary.json"):
            if name in self.documents:
                return self.documents[name]
        return {}

    @property
    def trials(self) -> List[str]:
        """The trials, in the order of the configuration."""
        return [t["trial"] for t in self.metrics.get("trials", [])]

    @property
    def moments(self) -> Dict[str, pd.DataFrame]:
        """Per trial: ``<dof>_model`` and ``<dof>_inverse_dynamics`` (N·m) over time."""
        return self._per_trial("moments")

    @property
    def activations(self) -> Dict[str, pd.DataFrame]:
        """Per trial: every muscle's activation (0–1) over time."""
        return self._per_trial("activations")

    @property
    def forces(self) -> Dict[str, pd.DataFrame]:
        """Per trial: every muscle's force (N) over time."""
        return self._per_trial("muscle_forces")

    @property
    def joint_stiffness(self) -> Dict[str, pd.DataFrame]:
        """Per trial: the muscles' joint stiffness per dof (N·m/rad) over time."""
        return self._per_trial("joint_stiffness")

    @property
    def warnings(self) -> List[str]:
        """What the run warned about, over all trials."""
        return [w for t in self.metrics.get("trials", []) for w in t.get("warnings", [])]

    def agreement(self) -> pd.DataFrame:
        """One row per trial and dof: RMSE (N·m), nRMSE, R², Pearson r (as metrics.json)."""
        rows = []
        for t in self.metrics.get("trials", []):
            for d in t.get("dofs", []):
                rows.append(
                    {
                        "trial": t["trial"],
                        "role": t.get("role"),
                        "dof": d["dof"],
                        "rmse_nm": d.get("rmse_nm"),
                        "nrmse": d.get("nrmse"),
                        "r_squared": d.get("r_squared"),
                        "pearson_r": d.get("pearson_r"),
                        "r_squared_without_flagged": (d.get("without_flagged_cycles") or {}).get("r_squared"),
                    }
                )
        return pd.DataFrame(rows)


@dataclass
class CalibrationResult(RunResult):
    """A calibration: the run of its trials with the calibrated subject, and the estimates."""

    @property
    def calibration(self) -> Dict[str, Any]:
        """calibration.json as a dict."""
        return self.documents.get("calibration.json", {})

    @property
    def parameters(self) -> pd.DataFrame:
        """One row per calibrated parameter: initial, calibrated, bounds, standard error, 95 % CI
        half-width, at bound, and the identifiability flags."""
        return pd.DataFrame(self.calibration.get("parameters", []))

    @property
    def gains(self) -> pd.Series:
        """The strength gain of every muscle (the exact bounded least-squares solution)."""
        p = self.parameters
        if p.empty:
            return pd.Series(dtype=float)
        gains = p[p["parameter"].str.startswith("strength_gain")]
        names = gains["parameter"].str.replace("strength_gain ", "", regex=False)
        return pd.Series(gains["calibrated"].to_numpy(), index=names.to_numpy(), name="strength_gain")

    @property
    def warnings(self) -> List[str]:
        """The calibration's identifiability warnings, then the runs' warnings."""
        return list(self.calibration.get("warnings", [])) + super().warnings

    @property
    def calibrated_subject(self) -> Optional[str]:
        """The text of calibrated_subject.toml."""
        return self.files.get("calibrated_subject.toml")


def _result(raw, cls):
    tables = {folder: {stem: _frame(t) for stem, t in per.items()} for folder, per in raw["tables"].items()}
    documents = {name: json.loads(text) for name, text in raw["documents"].items()}
    # calibration.json is written as a file (the report reads it back); a document here.
    for name, text in raw["files"].items():
        if name.endswith(".json"):
            documents.setdefault(name, json.loads(text))
    return cls(raw["summary"], tables, documents, dict(raw["files"]), raw.get("written"))


def run(config: Config, base_dir: Optional[PathLike] = None, write: bool = False) -> RunResult:
    """Run a configuration (a TOML file, or a dict with the same tables) as ``myodyn run``.

    A dict's relative paths are relative to ``base_dir`` (default: the working directory).
    Nothing is written unless ``write=True``, which writes the run folder as the command does.
    The GIL is released while the pipeline runs.
    """
    return _result(_myodyn.run(**_config_arguments(config, base_dir), write=write), RunResult)


def calibrate(config: Config, base_dir: Optional[PathLike] = None, write: bool = False) -> CalibrationResult:
    """Calibrate a configuration as ``myodyn calibrate``: strength gains and the nonlinear
    parameters of ``[calibration]``, then its trials run with the calibrated subject."""
    return _result(
        _myodyn.run(**_config_arguments(config, base_dir), calibrate=True, write=write),
        CalibrationResult,
    )


def check(config: Config, base_dir: Optional[PathLike] = None) -> str:
    """Build the plan ``run`` would build (every input read and checked); its summary."""
    return _myodyn.check(**_config_arguments(config, base_dir))


def simulate(config: PathLike, output: PathLike) -> str:
    """``myodyn simulate``: a synthetic dataset with known truth, written to ``output``."""
    return _myodyn.simulate(os.fspath(config), os.fspath(output))
