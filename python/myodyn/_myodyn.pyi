"""Type stubs of the compiled extension (python/src/lib.rs)."""
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

__version__: str

class MyodynError(Exception):
    """An input myodyn refuses, or a computation that failed; the message names the input."""

Table = Tuple[np.ndarray, List[str], np.ndarray, Dict[str, Any]]

def envelope(
    x: np.ndarray, rate: float, band: Optional[Tuple[float, float]] = ..., order: int = ...,
    offset: str = ..., notch_hz: Optional[float] = ..., notch_harmonics: int = ...,
    notch_width_hz: float = ..., rms_s: Optional[float] = ..., lowpass_hz: Optional[float] = ...,
    lowpass_order: int = ..., allow_gaps: bool = ...,
) -> np.ndarray: ...
def step(
    step: str, x: np.ndarray, rate: float, band: Optional[Tuple[float, float]] = ..., order: int = ...,
    notch_hz: Optional[float] = ..., notch_harmonics: int = ..., notch_width_hz: float = ...,
    window_s: Optional[float] = ..., cutoff_hz: Optional[float] = ...,
) -> np.ndarray: ...
def read(path: str, time_column: Optional[str] = ..., allow_gaps: bool = ...) -> Table: ...
def write(
    path: str, time: List[float], labels: List[str], data: np.ndarray, in_degrees: bool = ...,
    name: Optional[str] = ...,
) -> None: ...
def run(
    path: Optional[str] = ..., json: Optional[str] = ..., base_dir: Optional[str] = ...,
    calibrate: bool = ..., write: bool = ...,
) -> Dict[str, Any]: ...
def check(path: Optional[str] = ..., json: Optional[str] = ..., base_dir: Optional[str] = ...) -> str: ...
def simulate(path: str, output: str) -> str: ...

class Subject:
    @staticmethod
    def from_toml(path: str) -> "Subject": ...
    @staticmethod
    def from_osim(
        path: str, muscles: Optional[List[str]] = ..., dofs: Optional[List[str]] = ...,
        channels: Optional[List[Tuple[str, str]]] = ...,
    ) -> "Subject": ...
    @staticmethod
    def from_ceinms(
        path: str, excitations: Optional[str] = ..., muscles: Optional[List[str]] = ...,
        emg_rate_hz: float = ..., delay_s: float = ...,
    ) -> "Subject": ...
    @property
    def name(self) -> str: ...
    @property
    def dofs(self) -> List[str]: ...
    @property
    def notes(self) -> List[str]: ...
    def muscles(self) -> List[Dict[str, Any]]: ...
    def to_toml(self) -> str: ...
