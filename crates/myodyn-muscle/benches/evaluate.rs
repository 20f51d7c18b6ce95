//! Evaluations per second of one muscle-tendon unit (arm26's BIClong with its Thelen
//! parameters) over a sweep of lengths and activations, rigid and quasi-static elastic tendon,
//! force only and the full state (with stiffness, three evaluations); and frame series at
//! 100 Hz: rigid, quasi-static and dynamic elastic tendon (fibre dynamics), Thelen and Millard.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use myodyn_muscle::{Curves, MuscleParameters, MuscleTendonUnit, Pennation, Tendon, ThelenCurves};

fn unit(tendon: Tendon) -> MuscleTendonUnit {
    let mut p = MuscleParameters::new(
        "BIClong",
        Curves::Thelen2003(ThelenCurves {
            fmax_tendon_strain: 0.033,
            kshape_active: 0.5,
            kshape_passive: 4.0,
            af: 0.3,
            flen: 1.8,
            ..ThelenCurves::default()
        }),
    );
    p.max_isometric_force = 624.3;
    p.optimal_fiber_length = 0.1157;
    p.tendon_slack_length = 0.2723;
    p.pennation_angle_at_optimal = 0.1;
    p.pennation = Pennation::ConstantThickness;
    p.tendon = tendon;
    MuscleTendonUnit::new(p).unwrap()
}

fn bench(c: &mut Criterion) {
    let inputs: Vec<(f64, f64, f64)> = (0..1000)
        .map(|i| {
            let x = i as f64 / 1000.0;
            (
                0.05 + 0.9 * x,
                0.33 + 0.12 * (7.0 * x).sin().abs(),
                0.2 * (3.0 * x).cos(),
            )
        })
        .collect();
    let mut group = c.benchmark_group("muscle_evaluations");
    group.throughput(Throughput::Elements(inputs.len() as u64));
    for (name, tendon) in [
        ("rigid", Tendon::Rigid),
        ("quasi_static", Tendon::QuasiStatic),
    ] {
        let u = unit(tendon);
        group.bench_function(format!("{name}_tendon_force"), |b| {
            b.iter(|| {
                inputs
                    .iter()
                    .map(|&(a, l, v)| u.tendon_force(a, l, v))
                    .sum::<f64>()
            })
        });
        group.bench_function(format!("{name}_full_state"), |b| {
            b.iter(|| {
                inputs
                    .iter()
                    .map(|&(a, l, v)| u.evaluate(a, l, v).stiffness)
                    .sum::<f64>()
            })
        });
    }
    // A frame sequence as calibration evaluates it: 100 Hz, smooth, each frame's equilibrium
    // started from the previous frame's fibre length.
    let frames: Vec<(f64, f64, f64)> = (0..1000)
        .map(|i| {
            let t = i as f64 / 100.0;
            let phase = 2.0 * std::f64::consts::PI * t;
            (
                0.3 + 0.25 * phase.sin(),
                0.37 + 0.03 * phase.cos(),
                -0.03 * 2.0 * std::f64::consts::PI * phase.sin(),
            )
        })
        .collect();
    // The force-only path calibration takes (rigid: no equilibrium, no pennation angle).
    let u = unit(Tendon::Rigid);
    group.bench_function("rigid_force_near_sequence", |b| {
        b.iter(|| {
            frames
                .iter()
                .map(|&(a, l, v)| u.force_near(a, l, v, None).tendon_force)
                .sum::<f64>()
        })
    });
    let times: Vec<f64> = (0..frames.len()).map(|i| i as f64 / 100.0).collect();
    let (activation, length, velocity): (Vec<f64>, Vec<f64>, Vec<f64>) = (
        frames.iter().map(|f| f.0).collect(),
        frames.iter().map(|f| f.1).collect(),
        frames.iter().map(|f| f.2).collect(),
    );
    group.bench_function("rigid_force_series", |b| {
        b.iter(|| {
            u.force_series(&times, &activation, &length, &velocity)
                .0
                .iter()
                .sum::<f64>()
        })
    });
    let u = unit(Tendon::QuasiStatic);
    group.bench_function("quasi_static_warm_started_sequence", |b| {
        b.iter(|| {
            let mut guess = None;
            frames
                .iter()
                .map(|&(a, l, v)| {
                    let s = u.state_near(a, l, v, guess.as_ref());
                    guess = Some(s);
                    s.tendon_force
                })
                .sum::<f64>()
        })
    });
    // The same sequence as one series: each equilibrium started from the quadratic
    // extrapolation of the last three frames.
    group.bench_function("quasi_static_force_series", |b| {
        b.iter(|| {
            u.force_series(&times, &activation, &length, &velocity)
                .0
                .iter()
                .sum::<f64>()
        })
    });
    // Fibre dynamics: Thelen's curves, and Millard's (damped, as OpenSim's default).
    let u = unit(Tendon::Elastic);
    group.bench_function("dynamic_thelen_force_series", |b| {
        b.iter(|| {
            u.force_series(&times, &activation, &length, &velocity)
                .0
                .iter()
                .sum::<f64>()
        })
    });
    let mut p = unit(Tendon::Elastic).parameters;
    p.curves = Curves::by_name("millard2012").unwrap();
    p.fiber_damping = 0.1;
    let u = MuscleTendonUnit::new(p).unwrap();
    group.bench_function("dynamic_millard_force_series", |b| {
        b.iter(|| {
            u.force_series(&times, &activation, &length, &velocity)
                .0
                .iter()
                .sum::<f64>()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
