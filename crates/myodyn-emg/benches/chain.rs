//! The seed chain (offset → band-pass 20–500 Hz butter(2) zero-phase → rectify → 75 ms RMS) on
//! 16 channels × 60 s × 2000 Hz, on one core and on all cores. `scripts/bench_emg.sh` runs this
//! and the same chain in scipy on the same signals, and prints the ratio.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use myodyn_emg::{ChainSettings, EmgChain};
use std::f64::consts::PI;

pub const RATE: f64 = 2000.0;
pub const SECONDS: usize = 60;
pub const CHANNELS: usize = 16;

/// Deterministic test signals, the same formula as scripts/bench_emg_scipy.py.
fn signals() -> Vec<Vec<f64>> {
    let n = RATE as usize * SECONDS;
    (0..CHANNELS)
        .map(|c| {
            (0..n)
                .map(|i| {
                    let t = i as f64 / RATE;
                    (2.0 * PI * 83.0 * t).sin() * (1.0 + 0.5 * (2.0 * PI * 0.5 * t).sin())
                        + 0.3 * (2.0 * PI * 137.3 * t + c as f64).sin()
                        + 0.1 * (2.0 * PI * 50.0 * t).sin()
                        + 0.05 * c as f64
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let data = signals();
    let chain = EmgChain::new(&ChainSettings::default(), RATE).unwrap();
    let named: Vec<(String, &[f64])> = data
        .iter()
        .enumerate()
        .map(|(i, s)| (format!("ch{i}"), s.as_slice()))
        .collect();
    let inputs: Vec<(&str, &[f64])> = named.iter().map(|(n, s)| (n.as_str(), *s)).collect();
    let samples = (CHANNELS * SECONDS * RATE as usize) as u64;
    let mut group = c.benchmark_group("emg_chain_16ch_60s_2kHz");
    group.sample_size(10);
    group.throughput(Throughput::Elements(samples));
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    group.bench_function("one_core", |b| {
        b.iter(|| {
            one_thread.install(|| std::hint::black_box(chain.process_channels(&inputs).unwrap()))
        })
    });
    group.bench_function("one_core_one_channel_at_a_time", |b| {
        b.iter(|| {
            for (_, s) in &inputs {
                std::hint::black_box(chain.process(s).unwrap());
            }
        })
    });
    group.bench_function("all_cores_rayon", |b| {
        b.iter(|| std::hint::black_box(chain.process_channels(&inputs).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
