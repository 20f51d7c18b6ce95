#!/usr/bin/env python3
"""Time the seed EMG chain in scipy on the signals of crates/myodyn-emg/benches/chain.rs.

offset -> sosfiltfilt(butter(2, [20, 500], 'bandpass', fs=2000, output='sos')) -> abs ->
centred 75 ms RMS (cumulative-sum moving mean, the fastest plain-numpy form). Prints the best
of several repeats in seconds and in samples per second.
"""
import time

import numpy as np
import scipy.signal as sig

RATE, SECONDS, CHANNELS = 2000.0, 60, 16


def signals():
    t = np.arange(int(RATE) * SECONDS) / RATE
    return np.array([
        np.sin(2 * np.pi * 83 * t) * (1 + 0.5 * np.sin(2 * np.pi * 0.5 * t))
        + 0.3 * np.sin(2 * np.pi * 137.3 * t + c) + 0.1 * np.sin(2 * np.pi * 50 * t) + 0.05 * c
        for c in range(CHANNELS)
    ])


def rms(x, half):
    sq = np.concatenate([[0.0], np.cumsum(x * x)])
    n = len(x)
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    return np.sqrt((sq[hi] - sq[lo]) / (hi - lo))


def chain(data):
    sos = sig.butter(2, [20, 500], "bandpass", fs=RATE, output="sos")
    y = data - data.mean(axis=1, keepdims=True)
    y = np.abs(sig.sosfiltfilt(sos, y, axis=1))
    half = int(np.floor(0.075 * RATE / 2 + 0.5))
    return np.array([rms(ch, half) for ch in y])


if __name__ == "__main__":
    data = signals()
    chain(data)
    best = min(_timed for _timed in (
        (lambda: (lambda t0: (chain(data), time.perf_counter() - t0)[1])(time.perf_counter()))() for _ in range(5)))
    samples = data.size
    print(f"scipy_chain_seconds {best:.4f}")
    print(f"scipy_chain_samples_per_second {samples / best:.4e}")
