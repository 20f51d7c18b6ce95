//! Static-optimisation frames per second (Σ a², reserves) for 7 and 50 muscles, 2 dofs, on one
//! core and on two; and the other criteria (Σ stress³, min–max, Σ a³) for 7 muscles on one core,
//! by their exact methods and by clarabel.
//! `scripts/bench_so_scipy.py` times scipy SLSQP on the same frames.

use criterion::{criterion_group, criterion_main, Criterion as Bench, Throughput};
use myodyn_optim::static_opt::{Criterion, FrameSolver};
use rayon::prelude::*;

/// Deterministic frames, the same formula as scripts/bench_so_scipy.py.
pub fn frames(muscles: usize, count: usize) -> Vec<(Vec<Vec<f64>>, Vec<f64>)> {
    (0..count)
        .map(|f| {
            let c = (0..2)
                .map(|j| {
                    (0..muscles)
                        .map(|i| {
                            40.0 * (0.3 * i as f64 + 1.7 * j as f64 + 0.01 * f as f64).sin() + 10.0
                        })
                        .collect()
                })
                .collect();
            let m = vec![
                20.0 + 10.0 * (0.05 * f as f64).sin(),
                5.0 * (0.03 * f as f64).cos(),
            ];
            (c, m)
        })
        .collect()
}

fn bench(c: &mut Bench) {
    let mut group = c.benchmark_group("static_optimization_frames");
    group.sample_size(10);
    for muscles in [7usize, 50] {
        let problems = frames(muscles, 200);
        group.throughput(Throughput::Elements(problems.len() as u64));
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        group.bench_function(format!("{muscles}_muscles_one_core"), |b| {
            b.iter(|| {
                one.install(|| {
                    problems
                        .par_iter()
                        .map_init(
                            || FrameSolver::new(Criterion::ActivationSquared, 1e4),
                            |solver, (c, m)| solver.solve(c, m, None).unwrap().activations[0],
                        )
                        .sum::<f64>()
                })
            })
        });
        group.bench_function(format!("{muscles}_muscles_two_cores"), |b| {
            b.iter(|| {
                problems
                    .par_iter()
                    .map_init(
                        || FrameSolver::new(Criterion::ActivationSquared, 1e4),
                        |solver, (c, m)| solver.solve(c, m, None).unwrap().activations[0],
                    )
                    .sum::<f64>()
            })
        });
    }
    // The other criteria: Newton's method (Σ stress³, Σ a^p) and the search over the peak
    // (min–max), each exact; `clarabel_` rows solve the same frames by clarabel's interior-point
    // method (problem updated per frame), the reference they are tested against.
    let problems = frames(7, 200);
    group.throughput(Throughput::Elements(problems.len() as u64));
    let stress = vec![1.0; 7];
    for (name, criterion) in [
        (
            "stress_cubed",
            Criterion::StressCubed {
                stress_per_activation: stress.clone(),
            },
        ),
        (
            "min_max_activation",
            Criterion::MinMaxActivation { tie_break: 1e-4 },
        ),
        (
            "activation_cubed",
            Criterion::ActivationPower { exponent: 3.0 },
        ),
    ] {
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        for conic in [false, true] {
            let label = if conic { "clarabel_" } else { "" };
            group.bench_function(format!("7_muscles_one_core_{label}{name}"), |b| {
                b.iter(|| {
                    one.install(|| {
                        problems
                            .par_iter()
                            .map_init(
                                || {
                                    let solver = FrameSolver::new(criterion.clone(), 1e4);
                                    if conic {
                                        solver.conic_only()
                                    } else {
                                        solver
                                    }
                                },
                                |solver, (c, m)| {
                                    solver.solve(c, m, Some(&stress)).unwrap().activations[0]
                                },
                            )
                            .sum::<f64>()
                    })
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
