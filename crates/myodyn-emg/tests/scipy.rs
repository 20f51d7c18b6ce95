//! myodyn-emg against scipy: filter design, sosfilt, sosfiltfilt, envelopes and Welch spectra
//! on random signals at 2000 and 1111 Hz, and the full chain on the real C3D EMG.
//! Fixtures: tests/fixtures/make_fixtures.py.

use myodyn_emg::chain::{rms_envelope, ChainSettings, EmgChain, EnvelopeSettings, NotchSettings};
use myodyn_emg::{butter, quality, sosfilt, sosfiltfilt, FilterKind};
use serde_json::Value;
use std::path::Path;

/// A JSON array of numbers.
fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}
fn fixture(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("tests/fixtures")
        .join(name);
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Largest absolute difference relative to the RMS of the reference signal.
fn relative_error(ours: &[f64], reference: &[f64], scale: f64) -> f64 {
    assert_eq!(ours.len(), reference.len());
    ours.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

fn kind(name: &str, corners: &[f64]) -> FilterKind {
    match name {
        "lowpass" => FilterKind::Lowpass(corners[0]),
        "highpass" => FilterKind::Highpass(corners[0]),
        "bandpass" => FilterKind::Bandpass(corners[0], corners[1]),
        "bandstop" => FilterKind::Bandstop(corners[0], corners[1]),
        other => panic!("unknown kind {other}"),
    }
}

#[test]
fn butterworth_filters_match_scipy_causal_and_zero_phase() {
    let data = fixture("emg_filters.json");
    let mut checked = 0;
    for case in data["cases"].as_array().unwrap() {
        let fs = case["sampling_rate"].as_f64().unwrap();
        let x = floats(&case["signal"]);
        let scale = rms(&x);
        for f in case["filters"].as_array().unwrap() {
            let corners = floats(&f["corners_hz"]);
            let order = f["order"].as_u64().unwrap() as usize;
            let sos = butter(order, kind(f["kind"].as_str().unwrap(), &corners), fs).unwrap();
            let label = format!("{} {:?} order {} at {} Hz", f["kind"], corners, order, fs);
            assert_eq!(
                sos.len(),
                f["sos"].as_array().unwrap().len(),
                "{label}: section count"
            );
            let causal = relative_error(&sosfilt(&sos, &x), &floats(&f["sosfilt"]), scale);
            let zero_phase = relative_error(
                &sosfiltfilt(&sos, &x).unwrap(),
                &floats(&f["sosfiltfilt"]),
                scale,
            );
            assert!(
                causal <= 1e-10,
                "{label}: sosfilt differs by {causal:e} of the signal RMS"
            );
            assert!(
                zero_phase <= 1e-10,
                "{label}: sosfiltfilt differs by {zero_phase:e}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 30);
}

#[test]
fn envelopes_match_scipy_chain() {
    let data = fixture("emg_filters.json");
    for case in data["cases"].as_array().unwrap() {
        let fs = case["sampling_rate"].as_f64().unwrap();
        let x = floats(&case["signal"]);
        let scale = rms(&x);
        let settings = [
            ("rms_75ms", ChainSettings::default()),
            (
                "lowpass_6hz_order2",
                ChainSettings {
                    envelope: EnvelopeSettings::Lowpass {
                        cutoff_hz: 6.0,
                        order: 2,
                    },
                    ..ChainSettings::default()
                },
            ),
            (
                "band_10_450_order4_notch50_rms_50ms",
                ChainSettings {
                    band_hz: Some((10.0, 450.0)),
                    order: 4,
                    notch: Some(NotchSettings {
                        frequency_hz: 50.0,
                        harmonics: 1,
                        width_hz: 2.0,
                    }),
                    envelope: EnvelopeSettings::Rms { window_s: 0.05 },
                    ..ChainSettings::default()
                },
            ),
        ];
        for (name, s) in settings {
            let ours = EmgChain::new(&s, fs).unwrap().process(&x).unwrap();
            let err = relative_error(&ours, &floats(&case["envelopes"][name]), scale);
            assert!(err <= 1e-10, "{name} at {fs} Hz: {err:e}");
        }
        // The RMS window on its own, directly on the signal.
        let direct = rms_envelope(&x, fs, 0.075);
        assert!(direct.iter().all(|v| v.is_finite() && *v >= 0.0));
    }
}

#[test]
fn welch_spectrum_matches_scipy() {
    let data = fixture("emg_filters.json");
    for case in data["cases"].as_array().unwrap() {
        let fs = case["sampling_rate"].as_f64().unwrap();
        let mut x = floats(&case["signal"]);
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        x.iter_mut().for_each(|v| *v -= mean);
        let segment = case["welch_segment"].as_u64().unwrap() as usize;
        let ours = quality::welch(&x, fs, segment);
        let reference = floats(&case["welch_density"]);
        let frequency = floats(&case["welch_frequency_hz"]);
        let peak = reference.iter().copied().fold(0.0, f64::max);
        assert_eq!(ours.density.len(), reference.len());
        for k in 0..reference.len() {
            assert!((ours.frequency_hz[k] - frequency[k]).abs() < 1e-9);
            assert!(
                (ours.density[k] - reference[k]).abs() <= 1e-10 * peak,
                "bin {k}"
            );
        }
    }
}

#[test]
fn full_chain_on_real_c3d_emg_matches_scipy() {
    let data = fixture("c3d_chain.json");
    for run in data["runs"].as_array().unwrap() {
        let file = run["file"].as_str().unwrap();
        let table = myodyn_io::read_c3d_analogs(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../..")
                .join("data/c3d")
                .join(file),
        )
        .unwrap();
        let fs = run["rate_hz"].as_f64().unwrap();
        let settings = match run["setting"].as_str().unwrap() {
            "seed_rms" => ChainSettings::default(),
            "lowpass_envelope" => ChainSettings {
                band_hz: Some((10.0, 450.0)),
                envelope: EnvelopeSettings::Lowpass {
                    cutoff_hz: 6.0,
                    order: 2,
                },
                ..ChainSettings::default()
            },
            other => panic!("{other}"),
        };
        let chain = EmgChain::new(&settings, fs).unwrap();
        // All channels at once (side by side in lanes) and one at a time must agree exactly.
        let names: Vec<&String> = run["channels"].as_object().unwrap().keys().collect();
        let inputs: Vec<(&str, &[f64])> = names
            .iter()
            .map(|n| (n.as_str(), table.column(n).unwrap()))
            .collect();
        let together = chain.process_channels(&inputs).unwrap();
        for (k, (channel, reference)) in run["channels"].as_object().unwrap().iter().enumerate() {
            let x = table.column(channel).unwrap();
            let ours = chain.process(x).unwrap();
            assert_eq!(
                ours, together[k],
                "{channel}: lanes differ from the single-channel path"
            );
            let indices: Vec<usize> = reference["indices"]
                .as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_u64().unwrap() as usize)
                .collect();
            let picked: Vec<f64> = indices.iter().map(|&i| ours[i]).collect();
            let err = relative_error(&picked, &floats(&reference["envelope"]), rms(x));
            assert!(err <= 1e-10, "{file} {channel} {}: {err:e}", run["setting"]);
        }
    }
}

#[test]
fn quality_flags_the_clipped_and_flat_channels_of_gait_emg() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("data/c3d/gait_emg.c3d");
    let table = myodyn_io::read_c3d_analogs(&path).unwrap();
    let fs = table.uniform_rate(1e-9).unwrap();
    let q = |label: &str| quality::channel_quality(table.column(label).unwrap(), fs);
    // The data README: RGAS reaches ±10 V on 13 samples, RTIB on 2; channels 21–32 are zero.
    assert!(q("RGAS").clipped);
    assert!(q("RTIB").clipped);
    assert!(!q("RVAS").clipped);
    for clean in ["RLAT", "LVAS", "LLAT", "LGAS", "LTIB"] {
        assert!(!q(clean).clipped, "{clean}");
    }
    // The force-plate channels are a few to a few tens of quantisation steps from their
    // medians: their repeated quantised peaks are not a converter rail (they were false alarms).
    for plate in [
        "F1X", "F1Y", "F1Z", "M1X", "M1Y", "M1Z", "F2X", "F2Y", "F2Z", "M2X", "M2Y", "M2Z",
    ] {
        assert!(!q(plate).clipped, "{plate}");
    }
    assert!(q("analog_21").flat);
    assert!(!q("RVAS").flat);
    let vas = q("RVAS");
    let mean_f = vas.mean_frequency_hz.unwrap();
    assert!(mean_f > 20.0 && mean_f < 500.0);
}

#[test]
fn mains_ratio_sees_a_50_hz_hum() {
    let fs = 2000.0;
    let n = 8000;
    let mut state = 12345u64;
    let mut noise = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let clean: Vec<f64> = (0..n).map(|_| noise()).collect();
    let hum: Vec<f64> = clean
        .iter()
        .enumerate()
        .map(|(i, v)| v + 2.0 * (2.0 * std::f64::consts::PI * 50.0 * i as f64 / fs).sin())
        .collect();
    let quiet = quality::channel_quality(&clean, fs);
    let loud = quality::channel_quality(&hum, fs);
    assert_eq!(loud.mains_hz, 50.0);
    assert!(loud.mains_ratio > 0.9, "{}", loud.mains_ratio);
    assert!(quiet.mains_ratio < 0.02, "{}", quiet.mains_ratio);
}
