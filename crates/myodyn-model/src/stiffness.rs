//! Joint stiffness from the muscles, and the antagonist pairs that are mechanically unstable.
//!
//! With r_ij = −∂l_i/∂q_j (OpenSim's convention) the joint moment is M_j = Σ_i r_ij·F_i, so at
//! fixed activations and muscle-tendon speeds its restoring stiffness is
//!
//! K_j = −∂M_j/∂q_j = Σ_i (r_ij²·k_i − F_i·∂r_ij/∂q_j)   (N·m/rad),
//!
//! k_i = dF_i/dl_i the unit's stiffness. K_j < 0 means the muscles push the joint further from
//! where it is when it moves: the seed review's agonist–antagonist instability at the joint. A
//! pair (i with r_ij > 0, m with r_mj < 0), both carrying force, is unstable by itself when its two
//! terms add up to a negative stiffness — the joint analogue of the seed's two muscles and mass.

/// A muscle whose trial-mean moment arm about a dof is below this (m) does not cross it.
pub const CROSSES_JOINT_M: f64 = 1e-4;

/// A co-contracted pair counts only while both muscles carry at least this share of their
/// maximum isometric force (a slack antagonist does not make a pair).
pub const PAIR_FORCE_SHARE: f64 = 0.01;

/// One antagonist pair about one degree of freedom that was unstable in some frames.
#[derive(Debug, Clone, PartialEq)]
pub struct UnstablePair {
    /// Index of the muscle with a positive moment arm.
    pub agonist: usize,
    /// Index of the muscle with a negative moment arm.
    pub antagonist: usize,
    /// Frames in which the pair's stiffness was negative.
    pub frames: usize,
}

/// How much one antagonist pair about one degree of freedom co-contracts over a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct PairCoContraction {
    /// Index of the muscle whose mean moment arm is positive.
    pub agonist: usize,
    /// Index of the muscle whose mean moment arm is negative.
    pub antagonist: usize,
    /// Mean over the frames of 2·min(M_a, |M_b|)/(M_a + |M_b|) with M the two muscles' moments
    /// (each counted only on its own side; 0 in a frame where neither acts).
    pub mean_index: f64,
}

/// The co-contraction index of every antagonist pair about one dof, highest first: pairs of a
/// muscle with a positive and one with a negative trial-mean moment arm (|mean| above
/// `crossing_m`), Falconer & Winter's 2·min/(sum) on the two muscles' moments per frame.
pub fn pair_co_contraction(
    moment_arms: &[Vec<f64>],
    forces: &[Vec<f64>],
    crossing_m: f64,
) -> Vec<PairCoContraction> {
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
    let side: Vec<f64> = moment_arms.iter().map(|a| mean(a)).collect();
    let mut out = Vec::new();
    for (a, &ra) in side.iter().enumerate() {
        if ra <= crossing_m {
            continue;
        }
        for (b, &rb) in side.iter().enumerate() {
            if rb >= -crossing_m {
                continue;
            }
            let frames = forces[a].len();
            let total: f64 = (0..frames)
                .map(|t| {
                    let ma = (moment_arms[a][t] * forces[a][t]).max(0.0);
                    let mb = (-moment_arms[b][t] * forces[b][t]).max(0.0);
                    if ma + mb > 0.0 {
                        2.0 * ma.min(mb) / (ma + mb)
                    } else {
                        0.0
                    }
                })
                .sum();
            out.push(PairCoContraction {
                agonist: a,
                antagonist: b,
                mean_index: total / frames.max(1) as f64,
            });
        }
    }
    out.sort_by(|x, y| y.mean_index.total_cmp(&x.mean_index));
    out
}

/// The joint stiffness of one degree of freedom over a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct DofStiffness {
    /// K_j per frame (N·m/rad).
    pub values: Vec<f64>,
    /// Frames with K_j < 0.
    pub frames_negative: usize,
    /// Frames in which at least one co-contracted antagonist pair has a negative stiffness.
    pub frames_with_unstable_pair: usize,
    /// Per frame, how many co-contracted antagonist pairs have a negative stiffness.
    pub unstable_pairs_per_frame: Vec<usize>,
    /// Per frame, the co-contraction index of the dof's two sides: with M₊ the sum of the
    /// muscles' positive moments and M₋ of their negative ones, 2·min(M₊, |M₋|)/(M₊ + |M₋|)
    /// (0: one side acts alone, 1: both sides equal; Falconer & Winter 1985); 0 without force.
    pub co_contraction: Vec<f64>,
    /// The pairs that were, most frames first.
    pub unstable_pairs: Vec<UnstablePair>,
    /// Every antagonist pair's co-contraction index, highest first.
    pub co_contraction_pairs: Vec<PairCoContraction>,
}

/// K_j per frame and the unstable pairs: `moment_arms[j][i][t]` (m), `slopes[j][i][t]` =
/// ∂r_ij/∂q_j (m/rad; `None` leaves the F·∂r/∂q term out), `forces[i][t]` (N),
/// `unit_stiffness[i][t]` = dF_i/dl_i (N/m), `max_forces[i]` (N, for [`PAIR_FORCE_SHARE`]).
pub fn joint_stiffness(
    moment_arms: &[Vec<Vec<f64>>],
    slopes: Option<&Vec<Vec<Vec<f64>>>>,
    forces: &[Vec<f64>],
    unit_stiffness: &[Vec<f64>],
    max_forces: &[f64],
) -> Vec<DofStiffness> {
    let frames = forces.first().map_or(0, Vec::len);
    moment_arms
        .iter()
        .enumerate()
        .map(|(j, arms)| {
            let muscles = arms.len();
            let term = |i: usize, t: usize| {
                let r = arms[i][t];
                let slope = slopes.map_or(0.0, |s| s[j][i][t]);
                r * r * unit_stiffness[i][t] - forces[i][t] * slope
            };
            let mut values = Vec::with_capacity(frames);
            let mut counts = vec![0usize; muscles * muscles];
            let mut frames_with_unstable_pair = 0;
            let mut unstable_pairs_per_frame = Vec::with_capacity(frames);
            let mut agonists = Vec::new();
            let mut antagonists = Vec::new();
            let mut co_contraction = Vec::with_capacity(frames);
            for t in 0..frames {
                values.push((0..muscles).map(|i| term(i, t)).sum());
                let (mut positive, mut negative) = (0.0, 0.0);
                for i in 0..muscles {
                    let m = arms[i][t] * forces[i][t];
                    if m > 0.0 {
                        positive += m;
                    } else {
                        negative -= m;
                    }
                }
                co_contraction.push(if positive + negative > 0.0 {
                    2.0 * f64::min(positive, negative) / (positive + negative)
                } else {
                    0.0
                });
                agonists.clear();
                antagonists.clear();
                for i in 0..muscles {
                    if forces[i][t] < PAIR_FORCE_SHARE * max_forces[i] {
                        continue;
                    }
                    if arms[i][t] > 0.0 {
                        agonists.push((i, term(i, t)));
                    } else if arms[i][t] < 0.0 {
                        antagonists.push((i, term(i, t)));
                    }
                }
                let mut unstable = 0;
                for &(i, ki) in &agonists {
                    for &(m, km) in &antagonists {
                        if ki + km < 0.0 {
                            counts[i * muscles + m] += 1;
                            unstable += 1;
                        }
                    }
                }
                frames_with_unstable_pair += usize::from(unstable > 0);
                unstable_pairs_per_frame.push(unstable);
            }
            let mut unstable_pairs: Vec<UnstablePair> = counts
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(k, c)| UnstablePair {
                    agonist: k / muscles,
                    antagonist: k % muscles,
                    frames: *c,
                })
                .collect();
            unstable_pairs.sort_by(|a, b| b.frames.cmp(&a.frames).then(a.agonist.cmp(&b.agonist)));
            DofStiffness {
                frames_negative: values.iter().filter(|k| **k < 0.0).count(),
                values,
                frames_with_unstable_pair,
                unstable_pairs_per_frame,
                co_contraction,
                unstable_pairs,
                co_contraction_pairs: pair_co_contraction(arms, forces, CROSSES_JOINT_M),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pair_on_the_dip_is_unstable_and_a_stiff_one_is_not() {
        // Two frames, three muscles about one dof: 0 and 1 oppose each other, 2 is slack.
        let arms = vec![vec![vec![0.05, 0.05], vec![-0.04, -0.04], vec![0.03, 0.03]]];
        let forces = vec![vec![800.0, 800.0], vec![1000.0, 1000.0], vec![0.0, 0.0]];
        // Frame 0: muscle 0 on the dip (−60 kN/m); frame 1 stiff everywhere.
        let k = vec![
            vec![-60_000.0, 20_000.0],
            vec![10_000.0, 10_000.0],
            vec![-5e5, -5e5],
        ];
        let out = joint_stiffness(&arms, None, &forces, &k, &[1000.0, 1500.0, 900.0]);
        let d = &out[0];
        let expected_0 =
            0.05f64.powi(2) * -60_000.0 + 0.04f64.powi(2) * 10_000.0 + 0.03f64.powi(2) * -5e5;
        assert!((d.values[0] - expected_0).abs() < 1e-9);
        assert_eq!(d.frames_with_unstable_pair, 1);
        assert_eq!(d.unstable_pairs_per_frame, vec![1, 0]);
        // 0.05·800 = 40 N·m one way, 0.04·1000 = 40 N·m the other: full co-contraction.
        assert!((d.co_contraction[0] - 1.0).abs() < 1e-12);
        assert_eq!(
            d.unstable_pairs,
            vec![UnstablePair {
                agonist: 0,
                antagonist: 1,
                frames: 1
            }]
        );
        assert_eq!(d.frames_negative, 2); // the slack muscle's term still counts in K
    }

    #[test]
    fn pair_index_by_hand() {
        // Muscle 0 flexes (+), 1 and 2 extend (−). Frame 0: 40 vs 20 N·m → 2·20/60; frame 1:
        // 40 vs 40 → 1. Muscle 2 never acts: its pair with 0 has index 0.
        let arms = vec![vec![0.05, 0.05], vec![-0.04, -0.04], vec![-0.03, -0.03]];
        let forces = vec![vec![800.0, 800.0], vec![500.0, 1000.0], vec![0.0, 0.0]];
        let pairs = pair_co_contraction(&arms, &forces, 1e-4);
        assert_eq!(pairs.len(), 2);
        assert_eq!((pairs[0].agonist, pairs[0].antagonist), (0, 1));
        assert!((pairs[0].mean_index - (40.0 / 60.0 + 1.0) / 2.0).abs() < 1e-12);
        assert_eq!((pairs[1].antagonist, pairs[1].mean_index), (2, 0.0));
    }
}
