"""The Python package against independent references: scipy's filters, a simulation's known
truth, the library's own error messages and a DataFrame round trip.

    pip install ./python[test] && pytest python/tests
"""
import json
import math
import os
import pathlib
import shutil

import numpy as np
import pandas as pd
import pytest
import scipy.signal as sig

import myodyn

ROOT = pathlib.Path(__file__).resolve().parents[2]


def scipy_chain(x, fs, band=(20, 500), order=2, notch=None, envelope=("rms", 0.075)):
    """offset removal → band-pass → notch → rectify → envelope, zero-phase, as
    tests/fixtures/make_fixtures.py (the centred RMS window is 2·round(w·fs/2)+1 samples)."""
    y = np.asarray(x, dtype=float) - np.mean(x)
    if band is not None:
        y = sig.sosfiltfilt(sig.butter(order, band, "bandpass", fs=fs, output="sos"), y)
    if notch is not None:
        f, width = notch
        y = sig.sosfiltfilt(sig.butter(2, [f - width / 2, f + width / 2], "bandstop", fs=fs, output="sos"), y)
    y = np.abs(y)
    if envelope[0] == "rms":
        half = int(math.floor(envelope[1] * fs / 2 + 0.5))
        kernel = np.ones(2 * half + 1)
        return np.sqrt(np.convolve(y**2, kernel, "same") / np.convolve(np.ones_like(y), kernel, "same"))
    return sig.sosfiltfilt(sig.butter(envelope[2], envelope[1], "lowpass", fs=fs, output="sos"), y)


def signals(channels=4, samples=6000, fs=2000.0):
    rng = np.random.default_rng(2007)
    t = np.arange(samples) / fs
    bursts = 0.5 + 0.5 * np.sin(2 * np.pi * 1.3 * t)[None, :]
    return rng.normal(size=(channels, samples)) * bursts * 1e-4 + 3e-5 * np.sin(2 * np.pi * 50 * t)


def close(a, b, tol=1e-10):
    scale = np.max(np.abs(b))
    assert a.shape == b.shape
    assert np.max(np.abs(a - b)) <= tol * scale, np.max(np.abs(a - b)) / scale


def test_the_envelope_is_scipys_chain():
    x = signals()
    fs = 2000.0
    expected = np.stack([scipy_chain(c, fs) for c in x])
    close(myodyn.emg.envelope(x, fs), expected)
    # One channel as a 1-D array; another band, order, a notch and a linear envelope.
    close(myodyn.emg.envelope(x[0], fs), expected[0])
    close(
        myodyn.emg.envelope(x, fs, band=(10, 450), order=4, notch_hz=50.0, rms_s=0.05),
        np.stack([scipy_chain(c, fs, band=(10, 450), order=4, notch=(50.0, 2.0), envelope=("rms", 0.05)) for c in x]),
    )
    close(
        myodyn.emg.envelope(x, fs, lowpass_hz=6.0, lowpass_order=2),
        np.stack([scipy_chain(c, fs, envelope=("lowpass", 6.0, 2)) for c in x]),
    )


def test_single_steps_are_scipys():
    x = signals(channels=2)
    fs = 2000.0
    sos = sig.butter(2, (20, 450), "bandpass", fs=fs, output="sos")
    close(myodyn.emg.bandpass(x, fs, (20, 450)), sig.sosfiltfilt(sos, x, axis=-1))
    close(myodyn.emg.rectify(x), np.abs(x), tol=0)
    low = sig.butter(4, 10.0, "lowpass", fs=fs, output="sos")
    close(myodyn.emg.lowpass(np.abs(x), fs, 10.0, order=4), sig.sosfiltfilt(low, np.abs(x), axis=-1))


def test_nan_samples_are_an_error_unless_allowed():
    x = signals(channels=1)[0]
    x[100] = np.nan
    with pytest.raises(myodyn.MyodynError, match="NaN"):
        myodyn.emg.envelope(x, 2000.0)
    assert np.isfinite(myodyn.emg.envelope(x, 2000.0, allow_gaps=True)).all()


def test_read_gives_a_dataframe_and_write_round_trips(tmp_path):
    frame = myodyn.read(ROOT / "data/arm26/arm26_InverseKinematics.mot")
    assert frame.index.name == "time"
    assert list(frame.columns) == ["r_shoulder_elev", "r_elbow_flex"]
    assert frame.attrs["in_degrees"] is True
    raw = np.loadtxt(ROOT / "data/arm26/arm26_InverseKinematics.mot", skiprows=11)
    np.testing.assert_array_equal(frame.to_numpy(), raw[:, 1:])
    np.testing.assert_array_equal(frame.index.to_numpy(), raw[:, 0])
    for name in ("copy.sto", "copy.csv"):
        myodyn.write(frame, tmp_path / name)
        back = myodyn.read(tmp_path / name)
        pd.testing.assert_frame_equal(back, frame, check_exact=True, check_like=False, check_flags=False)
    assert myodyn.read(tmp_path / "copy.sto").attrs["in_degrees"] is True
    # C3D analogs, with their units.
    c3d = myodyn.read(ROOT / "data/c3d/gait_emg.c3d")
    assert "RTIB" in c3d.columns and len(c3d.attrs["units"]) == c3d.shape[1]
    # A Vicon Nexus CSV export of a cropped region of that capture: the same samples, same clock.
    nexus = myodyn.read(ROOT / "tests/fixtures/nexus_export.csv")
    first = nexus.index[0]
    np.testing.assert_array_equal(nexus["RTIB"].to_numpy(), c3d.loc[first:nexus.index[-1], "RTIB"].to_numpy())
    assert "Trajectories" in " ".join(nexus.attrs["notes"])


def test_bad_input_raises_with_the_librarys_message(tmp_path):
    semi = tmp_path / "semi.sto"
    semi.write_text("x\nendheader\ntime;a\n0;1\n0.1;2\n")
    with pytest.raises(myodyn.MyodynError, match=r"semi\.sto.*separated by ';'"):
        myodyn.read(semi)
    # A CSV separated by semicolons is a spreadsheet's with decimal commas: read.
    european = tmp_path / "semi.csv"
    european.write_text("time;a\n0;1,5\n0,1;2\n")
    assert myodyn.read(european)["a"].tolist() == [1.5, 2.0]
    with pytest.raises(myodyn.MyodynError, match="nope.sto"):
        myodyn.read(tmp_path / "nope.sto")
    with pytest.raises(myodyn.MyodynError, match="bnad_hz"):
        myodyn.check({"run": {"name": "x", "mode": "emg"}, "emg": {"bnad_hz": [20, 450]}})
    with pytest.raises(myodyn.MyodynError, match="expected a 1-D signal or a 2-D array"):
        myodyn.emg.envelope(np.zeros((2, 2, 2)), 1000.0)
    with pytest.raises(myodyn.MyodynError, match="KshapePassive"):
        bad = tmp_path / "arm26.toml"
        bad.write_text((ROOT / "configs/subjects/arm26.toml").read_text().replace("KshapePassive = 4.0", "KshapePassive = 1e308", 1))
        myodyn.Subject.from_toml(bad)


def test_a_run_gives_dataframes_and_a_dict_runs_as_its_file():
    result = myodyn.run(ROOT / "configs/arm26_elbow.toml")
    assert result.trials == ["elbow_flexion"]
    moments = result.moments["elbow_flexion"]
    assert {"r_elbow_flex_model", "r_elbow_flex_inverse_dynamics"} <= set(moments.columns)
    assert list(result.forces["elbow_flexion"].columns) == ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    agreement = result.agreement()
    assert set(agreement["dof"]) == {"r_elbow_flex", "r_shoulder_elev"}
    # The same configuration as a dict (relative paths from base_dir) gives the same numbers.
    import tomllib

    as_dict = tomllib.loads((ROOT / "configs/arm26_elbow.toml").read_text())
    again = myodyn.run(as_dict, base_dir=ROOT / "configs")
    pd.testing.assert_frame_equal(again.agreement(), agreement)
    pd.testing.assert_frame_equal(again.moments["elbow_flexion"], moments)


def test_subjects_from_toml_and_osim():
    s = myodyn.Subject.from_toml(ROOT / "configs/subjects/arm26.toml")
    assert s.dofs == ["r_shoulder_elev", "r_elbow_flex"]
    imported = myodyn.Subject.from_osim(ROOT / "data/arm26/arm26.osim")
    muscles = {m["name"]: m for m in imported.muscles()}
    assert muscles["BIClong"]["max_isometric_force"] == 624.3
    assert muscles["BIClong"]["family"] == "thelen2003"
    ceinms = myodyn.Subject.from_ceinms(ROOT / "data/gait_lowerlimb/subject_calibrated.xml", delay_s=0.1)
    assert len(ceinms.muscles()) > 10 and all(m["delay_s"] == 0.1 for m in ceinms.muscles())
    with pytest.raises(myodyn.MyodynError, match="delay_s = -1"):
        myodyn.Subject.from_ceinms(ROOT / "data/gait_lowerlimb/subject_calibrated.xml", delay_s=-1.0)


def test_a_calibration_recovers_the_gains_of_a_simulation(tmp_path):
    # `myodyn simulate` with the seed's elbow, whose true gains are in truth.json; calibrated on
    # the true excitations (noise free), every gain comes back within 0.5 %.
    text = (ROOT / "configs/vilimek_elbow.toml").read_text()
    text = text.replace('"subjects/', f'"{ROOT}/configs/subjects/').replace('"../runs/vilimek_sim/', f'"{tmp_path}/sim/')
    config = tmp_path / "vilimek.toml"
    config.write_text(text.replace('"../runs/', f'"{tmp_path}/runs/'))
    myodyn.simulate(config, tmp_path / "sim")
    truth = json.loads((tmp_path / "sim/truth/truth.json").read_text())["true_strength_gain"]
    sim = tmp_path / "sim"
    trials = [
        {
            "name": f"trial_{k}",
            "emg": str(sim / f"truth/trial_{k}_excitations.sto"),
            "kinematics": str(sim / f"trial_{k}/kinematics.mot"),
            "inverse_dynamics": str(sim / f"trial_{k}/inverse_dynamics.sto"),
            "dofs": {"r_elbow_flex": "r_elbow_flex_moment"},
        }
        for k in range(1, 5)
    ]
    result = myodyn.calibrate(
        {
            "run": {"name": "noise_free", "mode": "emg_driven"},
            "subject": {"file": str(ROOT / "configs/subjects/vilimek_elbow.toml")},
            "emg": {"input": "envelope", "normalisation": "none"},
            "calibration": {"trials": ["trial_1", "trial_2"], "strength_gain_bounds": [0.3, 3.0]},
            "trial": trials,
            "output": {"dir": str(tmp_path / "noise_free")},
        }
    )
    gains = result.gains
    assert set(gains.index) == set(truth)
    for muscle, g in truth.items():
        assert abs(gains[muscle] / g - 1) < 5e-3, (muscle, gains[muscle], g)
    assert {"initial", "calibrated", "lower", "upper", "ci95_half_width", "flags"} <= set(result.parameters.columns)
    assert result.calibrated_subject is not None and "strength_gain" in result.calibrated_subject
    assert not (tmp_path / "noise_free").exists()  # nothing written unless asked
