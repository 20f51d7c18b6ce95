//! The seed review's figures (numerical-instability-of-hill-type-models, §3), reproduced with
//! OpenSim's default Millard curves (checked against OpenSim 4.6 in myodyn-muscle's tests). The
//! seed does not list its curve parameters beyond "Millard's standardised curves"; where its
//! numbers and ours differ, the test says by how much and why.

use myodyn_muscle::Curves;
use myodyn_stability::pair::{grid_study, pair_equilibria, GridSettings};
use myodyn_stability::simulate::{simulate_chain, simulate_pair, ChainSimulation, PairSimulation};

fn millard() -> Curves {
    Curves::by_name("millard2012").unwrap()
}

#[test]
fn five_percent_of_the_agonist_antagonist_grid_is_unstable() {
    let settings = GridSettings::default();
    let outcome = grid_study(&millard(), &settings);
    assert_eq!(outcome.points, 1_030_301);
    // Seed: 51,654 points (5.0 %) over 1.8–2.8 L⁰ (its Figure 4; its text says 2.7, which gives
    // 5.7 % here). Ours: 52,572 (5.10 %), within 2 % of the seed's count.
    let relative = outcome.points_with_unstable as f64 / 51_654.0 - 1.0;
    assert!(
        relative.abs() < 0.03,
        "{} points",
        outcome.points_with_unstable
    );
    // Seed: "within 1.8–2.2 L⁰, 27.4 % of all solutions are unstable". As a fraction of that
    // sub-grid's 418,241 points it would be 114,598 points, more than the whole grid's 51,654, so
    // it must be the share of the unstable points that lie in 1.8–2.2 L⁰: ours is 23 %.
    let (points, unstable) = outcome.count_between(1.8, 2.2);
    assert_eq!(points, 41 * 101 * 101);
    assert!(0.274 * points as f64 > 51_654.0);
    let share = unstable as f64 / outcome.points_with_unstable as f64;
    assert!((0.18..0.30).contains(&share), "share {share}");
    // Instability is most frequent when both are co-activated equally and highly: the diagonal
    // a₁ = a₂ above 50 % is unstable at far more total lengths than the grid as a whole.
    let n = settings.activations;
    let diagonal: usize = (0..settings.total_lengths)
        .map(|i| (n / 2..n).filter(|&j| outcome.is_unstable(i, j, j)).count())
        .sum();
    let diagonal_fraction = diagonal as f64 / (settings.total_lengths * (n - n / 2)) as f64;
    assert!(
        diagonal_fraction > 4.0 * outcome.unstable_fraction(),
        "{diagonal_fraction}"
    );
}

/// The same grid scanned with OpenSim 4.6's own curves and numpy
/// (tests/fixtures/make_stability_fixture.py): the same unstable points at every total length.
#[test]
fn the_grid_counts_match_opensims_curves_scanned_by_numpy() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/stability_grid_opensim.json");
    let fixture: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let expected: Vec<usize> = fixture["points_unstable_per_total_length"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let settings = GridSettings::default();
    let outcome = grid_study(&millard(), &settings);
    let per_length = settings.activations * settings.activations;
    for (i, expected) in expected.iter().enumerate() {
        let ours = outcome.unstable[i * per_length..(i + 1) * per_length]
            .iter()
            .filter(|u| **u)
            .count();
        assert_eq!(ours, *expected, "total length {}", settings.total_length(i));
    }
}

#[test]
fn halving_the_scan_step_changes_no_count_that_matters() {
    let coarse = GridSettings {
        activations: 41,
        ..GridSettings::default()
    };
    let fine = GridSettings {
        scan_step: 2.5e-4,
        ..coarse.clone()
    };
    let a = grid_study(&millard(), &coarse);
    let b = grid_study(&millard(), &fine);
    let differ = a
        .unstable
        .iter()
        .zip(&b.unstable)
        .filter(|(x, y)| x != y)
        .count();
    assert!(
        differ as f64 <= 1e-3 * a.points as f64,
        "{differ} points differ"
    );
}

#[test]
fn figure_5_unstable_equilibrium_and_where_it_settles() {
    let curves = millard();
    let found = pair_equilibria(&curves, 0.98, 0.91, 2.1, 1e-4);
    let unstable: Vec<_> = found.iter().filter(|e| e.is_unstable()).collect();
    assert_eq!(unstable.len(), 1);
    let e = unstable[0];
    // Seed: lengths 1.15 and 0.95 L⁰ (two digits), force 0.894 F_max, stiffness −0.572 F_max/L⁰.
    // Ours: 1.1488 / 0.9512, 0.9060 F_max (+1.3 %), −0.629 F_max/L⁰ (+10 %). The seed's force
    // implies f_L(0.95) = 0.894/0.91 = 0.982; OpenSim's default curve has 0.9951 there, so the
    // seed's plateau is slightly narrower than OpenSim's, which shows most in the slopes.
    assert!((e.length_1 - 1.15).abs() < 0.005 && (e.length_2 - 0.95).abs() < 0.005);
    assert!((e.force / 0.894 - 1.0).abs() < 0.02, "force {}", e.force);
    assert!(
        (e.stiffness / -0.572 - 1.0).abs() < 0.12,
        "stiffness {}",
        e.stiffness
    );
    // Perturbed by 0.1 % L⁰ towards a longer muscle 1 the pair settles at the seed's 0.794 F_max
    // (ours 0.7996, +0.7 %), taking seconds to move visibly (seed: about five).
    let run = simulate_pair(&curves, &PairSimulation::default()).unwrap();
    let last = run.times.len() - 1;
    assert!(
        (run.force_1[last] / 0.794 - 1.0).abs() < 0.01,
        "{}",
        run.force_1[last]
    );
    assert!((run.force_1[last] - run.force_2[last]).abs() < 1e-6);
    let stable = found.iter().find(|e| e.length_1 > 1.2).unwrap();
    // Still creeping towards it after 20 s (the approach is slow where K is small).
    assert!((run.length_1[last] - stable.length_1).abs() < 1e-3);
    let moved = run
        .times
        .iter()
        .zip(&run.length_1)
        .find(|(_, l)| (**l - run.length_1[0]).abs() > 0.01)
        .map(|(t, _)| *t)
        .unwrap();
    assert!((2.0..8.0).contains(&moved), "moved 0.01 L⁰ after {moved} s");
    // The other way it settles at the third equilibrium.
    let other = simulate_pair(
        &curves,
        &PairSimulation {
            perturbation: -0.001,
            ..PairSimulation::default()
        },
    )
    .unwrap();
    let shorter = found.iter().find(|e| e.length_1 < 1.0).unwrap();
    assert!((other.length_1[last] - shorter.length_1).abs() < 1e-3);
}

#[test]
fn figure_3_the_chain_is_stable_on_the_ascending_limb_and_bifurcates_on_the_dip() {
    let curves = millard();
    let ascending = simulate_chain(
        &curves,
        &ChainSimulation {
            initial_length: 0.85,
            ..ChainSimulation::default()
        },
    )
    .unwrap();
    let last = ascending.times.len() - 1;
    assert!(ascending.spread(last) < 1e-3 * ascending.spread(0));
    let descending = simulate_chain(&curves, &ChainSimulation::default()).unwrap();
    assert!(descending.spread(last) > 100.0 * descending.spread(0));
    // Two groups: elements that shortened towards the plateau and elements stretched until the
    // passive force makes up for the lost active force: those have settled at the chain's force
    // (the shorter group is still creeping along the plateau after 5 s).
    let lengths = &descending.lengths[last];
    let shorter: Vec<f64> = lengths.iter().copied().filter(|l| *l < 1.15).collect();
    let longer: Vec<f64> = lengths.iter().copied().filter(|l| *l > 1.15).collect();
    assert!(!shorter.is_empty() && !longer.is_empty());
    assert!(longer.iter().all(|l| *l > 1.4) && shorter.iter().all(|l| *l < 1.1));
    let force = descending.force[last];
    for l in &longer {
        let isometric = myodyn_stability::isometric_force_with_slope(&curves, 1.0, *l).0;
        assert!(
            (isometric - force).abs() < 0.01,
            "{l}: {isometric} vs {force}"
        );
    }
    let total: f64 = lengths.iter().sum();
    assert!((total - 115.0).abs() < 1e-9);
}

#[test]
fn every_family_has_a_table_row() {
    for family in ["millard2012", "degroote2016", "thelen2003", "vilimek"] {
        let outcome = grid_study(
            &Curves::by_name(family).unwrap(),
            &GridSettings {
                activations: 21,
                total_lengths: 21,
                ..GridSettings::default()
            },
        );
        // Every family has a dip on its descending limb, so some co-activations are unstable,
        // and most of the grid is not.
        assert!(outcome.points_with_unstable > 0, "{family}");
        assert!(outcome.unstable_fraction() < 0.2, "{family}");
    }
}
