"""EMG conditioning on numpy arrays: the same chain as ``myodyn emg`` and a configuration's
``[emg]`` (docs/emg.md), bit for bit, equal to scipy's ``sosfiltfilt`` chain.

Arrays are 1-D (one channel) or 2-D (channels × samples); the result has the same shape.
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from . import _myodyn

__all__ = ["envelope", "bandpass", "notch", "rectify", "rms", "lowpass"]


def _array(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=float))


def envelope(
    x,
    rate: float,
    band: Optional[Tuple[float, float]] = (20.0, 500.0),
    order: int = 2,
    rms_s: Optional[float] = 0.075,
    lowpass_hz: Optional[float] = None,
    lowpass_order: int = 2,
    offset: str = "mean",
    notch_hz: Optional[float] = None,
    notch_harmonics: int = 1,
    notch_width_hz: float = 2.0,
    allow_gaps: bool = False,
) -> np.ndarray:
    """Offset removal → zero-phase Butterworth band-pass → notch → full-wave rectification →
    envelope: a centred RMS over ``rms_s`` seconds (default the seed protocol's 75 ms), or with
    ``lowpass_hz`` a zero-phase low-pass of ``lowpass_order``; ``band=None`` skips the
    band-pass, ``rms_s=None`` (without ``lowpass_hz``) returns the rectified signal.

    ``order`` is scipy's ``butter(N, ...)``: the band-pass has order 2N, doubled again by the
    forward–backward pass. NaN samples are an error unless ``allow_gaps``.
    """
    return _myodyn.envelope(
        _array(x), float(rate), band, int(order), offset, notch_hz, int(notch_harmonics),
        float(notch_width_hz), rms_s, lowpass_hz, int(lowpass_order), bool(allow_gaps),
    )


def bandpass(x, rate: float, band: Tuple[float, float], order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth band-pass, as ``sosfiltfilt(butter(order, band, "bandpass", fs=rate, output="sos"), x)``."""
    return _myodyn.step("bandpass", _array(x), float(rate), band=band, order=int(order))


def notch(x, rate: float, frequency_hz: float, harmonics: int = 1, width_hz: float = 2.0) -> np.ndarray:
    """Zero-phase band-stops (second-order Butterworth, ``width_hz`` wide) at the mains
    frequency and its first ``harmonics`` multiples."""
    return _myodyn.step(
        "notch", _array(x), float(rate), notch_hz=float(frequency_hz),
        notch_harmonics=int(harmonics), notch_width_hz=float(width_hz),
    )


def rectify(x) -> np.ndarray:
    """Full-wave rectification, |x|."""
    return _myodyn.step("rectify", _array(x), 1.0)


def rms(x, rate: float, window_s: float) -> np.ndarray:
    """Centred moving RMS over 2·round(window_s·rate/2) + 1 samples, the window cut at the ends."""
    return _myodyn.step("rms", _array(x), float(rate), window_s=float(window_s))


def lowpass(x, rate: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass of prototype order ``order``."""
    return _myodyn.step("lowpass", _array(x), float(rate), order=int(order), cutoff_hz=float(cutoff_hz))
