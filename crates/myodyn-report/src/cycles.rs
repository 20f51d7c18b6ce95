//! Plausibility of a cyclic trial's reference: segment it into cycles on one signal (e.g. the
//! knee angle), compare every cycle's inverse-dynamics moments with the trial's median cycle,
//! and flag the cycles that are far from it (their distance over the trial's median distance),
//! so that strides
//! corrupted by, e.g., the other foot's ground reaction force can be reported and left out of
//! calibration and agreement figures rather than fitted.

/// Which crossing of the threshold starts a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crossing {
    /// The signal rises through the threshold.
    Rising,
    /// The signal falls through the threshold.
    Falling,
}

/// How cycles are found and judged (defaults in `docs/configuration.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct CycleSettings {
    /// The crossing that starts a cycle.
    pub crossing: Crossing,
    /// Threshold of the segmenting signal; None: midway between its 10th and 90th percentiles.
    pub threshold: Option<f64>,
    /// Hysteresis as a fraction of the 10th–90th percentile range: the signal must go this far
    /// past the threshold the other way before the next crossing counts (noise immunity).
    pub hysteresis: f64,
    /// Cycles shorter or longer than this are flagged as irregular (a missed or extra event).
    pub min_cycle_s: f64,
    /// Longest plausible cycle (s).
    pub max_cycle_s: f64,
    /// A cycle whose distance to the median cycle is more than this many times the trial's
    /// median distance, for any degree of freedom, is flagged.
    pub outlier_ratio: f64,
    /// The swing-phase rule, if any (see [`SwingRule`]).
    pub swing: Option<SwingRule>,
}

/// A rule from physics: while a foot is off the ground, the moment about its ankle can only
/// accelerate the foot — a few N·m. Swing is taken as the frames of a cycle on the far side of
/// the segmenting threshold (below it for cycles that start on a falling crossing, above for a
/// rising one): segmented on the knee angle, that is the part of the stride where the knee is
/// flexed beyond the middle of its range, i.e. swing in walking and in running. A cycle whose
/// inverse-dynamics moment of `dof` exceeds `limit` in magnitude there is flagged. With
/// `off_ground` (per frame, from a ground-reaction-force file) swing is where the foot is off the
/// ground instead.
#[derive(Debug, Clone, PartialEq)]
pub struct SwingRule {
    /// Index of the degree of freedom (the ankle) in the references.
    pub dof: usize,
    /// Largest plausible |moment| in swing (N·m).
    pub limit: f64,
    /// Per frame: whether the foot is off the ground (None: swing from the segmenting signal).
    pub off_ground: Option<Vec<bool>>,
    /// Leave out only the swing frames of a cycle this rule flags, not the whole cycle: for
    /// data whose corruption is confined to swing (the other foot's force applied to a foot in
    /// the air), its stance stays in.
    pub swing_only: bool,
}

/// The defaults of [`CycleSettings`] and of a configuration's `[cycles]` table: one place.
pub mod defaults {
    /// Fraction of the 10th–90th percentile range recrossed before the next event.
    pub const HYSTERESIS: f64 = 0.1;
    /// Shortest plausible cycle (s).
    pub const MIN_CYCLE_S: f64 = 0.4;
    /// Longest plausible cycle (s).
    pub const MAX_CYCLE_S: f64 = 2.5;
    /// Distance to the median cycle, in trial medians, beyond which a cycle is flagged.
    pub const OUTLIER_RATIO: f64 = 2.5;
}

impl Default for CycleSettings {
    fn default() -> Self {
        CycleSettings {
            crossing: Crossing::Falling,
            threshold: None,
            hysteresis: defaults::HYSTERESIS,
            min_cycle_s: defaults::MIN_CYCLE_S,
            max_cycle_s: defaults::MAX_CYCLE_S,
            outlier_ratio: defaults::OUTLIER_RATIO,
            swing: None,
        }
    }
}

/// Why a cycle was flagged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlagReason {
    /// Its duration is outside [min_cycle_s, max_cycle_s].
    Duration,
    /// Its moments are far from the median cycle's.
    Outlier,
    /// Its ankle moment in swing is beyond what the foot's inertia can need ([`SwingRule`]).
    SwingMoment,
}

/// One cycle: frames `start..end` (end exclusive, the next cycle's first frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    /// Its first frame.
    pub start: usize,
    /// The frame after its last.
    pub end: usize,
    /// Its start (s).
    pub start_s: f64,
    /// Its end (s).
    pub end_s: f64,
    /// Per degree of freedom: RMS difference from the median cycle over the median cycle's RMS
    /// (time-normalised to 101 points); NaN for a cycle flagged for its duration.
    pub distance: Vec<f64>,
    /// Per degree of freedom: the distance over the median distance of the trial's cycles.
    pub distance_ratio: Vec<f64>,
    /// With a [`SwingRule`]: the largest |moment| of its dof in the cycle's swing (N·m; NaN
    /// without the rule or without swing frames).
    pub swing_peak: f64,
    /// Why it is flagged, if it is.
    pub flag: Option<FlagReason>,
    /// The frames a flagged cycle leaves out when they are not all of its frames (its swing,
    /// by [`SwingRule::swing_only`]); None: the whole cycle.
    pub left_out: Option<Vec<usize>>,
}

fn percentile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let position = q / 100.0 * (v.len() - 1) as f64;
    let (low, high) = (position.floor() as usize, position.ceil() as usize);
    v[low] + (v[high] - v[low]) * (position - low as f64)
}

fn median(values: &[f64]) -> f64 {
    percentile(values, 50.0)
}

/// The segmenting threshold: the settings', or midway between the 10th and 90th percentiles.
pub fn threshold_of(signal: &[f64], settings: &CycleSettings) -> f64 {
    let (p10, p90) = (percentile(signal, 10.0), percentile(signal, 90.0));
    settings.threshold.unwrap_or(0.5 * (p10 + p90))
}

/// Frame indices where cycles start (threshold crossings with hysteresis).
pub fn cycle_starts(signal: &[f64], settings: &CycleSettings) -> Vec<usize> {
    let (p10, p90) = (percentile(signal, 10.0), percentile(signal, 90.0));
    let threshold = threshold_of(signal, settings);
    let band = settings.hysteresis * (p90 - p10).abs();
    let mut starts = Vec::new();
    let mut armed = false;
    for (i, &s) in signal.iter().enumerate() {
        if !s.is_finite() {
            continue;
        }
        match settings.crossing {
            Crossing::Rising => {
                if s < threshold - band {
                    armed = true;
                } else if armed && s >= threshold {
                    starts.push(i);
                    armed = false;
                }
            }
            Crossing::Falling => {
                if s > threshold + band {
                    armed = true;
                } else if armed && s <= threshold {
                    starts.push(i);
                    armed = false;
                }
            }
        }
    }
    starts
}

/// `reference[j]` sampled at `time` on `points` equally spaced instants of cycle start..end.
fn normalised(
    time: &[f64],
    reference: &[f64],
    start: usize,
    end: usize,
    points: usize,
) -> Vec<f64> {
    let (t0, t1) = (time[start], time[end]);
    let mut k = start;
    (0..points)
        .map(|p| {
            let t = t0 + (t1 - t0) * p as f64 / (points - 1) as f64;
            while k + 1 < end && time[k + 1] < t {
                k += 1;
            }
            let (ta, tb) = (time[k], time[(k + 1).min(end)]);
            let w = if tb > ta {
                ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            reference[k] + w * (reference[(k + 1).min(end)] - reference[k])
        })
        .collect()
}

/// Segment a trial on `signal` and judge each cycle by the moments `references` (one per dof),
/// all on the frame clock `time` (s).
pub fn assess_cycles(
    time: &[f64],
    signal: &[f64],
    references: &[Vec<f64>],
    settings: &CycleSettings,
) -> Vec<Cycle> {
    const POINTS: usize = 101;
    let starts = cycle_starts(signal, settings);
    let dofs = references.len();
    let mut cycles: Vec<Cycle> = starts
        .windows(2)
        .map(|w| {
            let duration = time[w[1]] - time[w[0]];
            let regular = (settings.min_cycle_s..=settings.max_cycle_s).contains(&duration);
            Cycle {
                start: w[0],
                end: w[1],
                start_s: time[w[0]],
                end_s: time[w[1]],
                distance: vec![f64::NAN; dofs],
                distance_ratio: vec![f64::NAN; dofs],
                swing_peak: f64::NAN,
                flag: (!regular).then_some(FlagReason::Duration),
                left_out: None,
            }
        })
        .collect();
    if let Some(rule) = settings.swing.as_ref().filter(|r| r.dof < dofs) {
        let threshold = threshold_of(signal, settings);
        let in_swing = |f: usize| match &rule.off_ground {
            Some(off) => off.get(f).copied().unwrap_or(false),
            None => match settings.crossing {
                Crossing::Falling => signal[f] < threshold,
                Crossing::Rising => signal[f] > threshold,
            },
        };
        for c in cycles.iter_mut() {
            let peak = (c.start..c.end)
                .filter(|&f| in_swing(f))
                .map(|f| references[rule.dof][f].abs())
                .fold(f64::NAN, f64::max);
            c.swing_peak = peak;
            if c.flag.is_none() && peak > rule.limit {
                c.flag = Some(FlagReason::SwingMoment);
                if rule.swing_only {
                    c.left_out = Some((c.start..c.end).filter(|&f| in_swing(f)).collect());
                }
            }
        }
    }
    let regular: Vec<usize> = (0..cycles.len())
        .filter(|&c| cycles[c].flag.is_none())
        .collect();
    // The median cycle needs enough cycles to be a robust reference.
    if regular.len() < 3 {
        return cycles;
    }
    for (j, reference) in references.iter().enumerate() {
        let curves: Vec<Vec<f64>> = regular
            .iter()
            .map(|&c| normalised(time, reference, cycles[c].start, cycles[c].end, POINTS))
            .collect();
        // The median cycle of the cycles closest to it, refined a few times (concentration
        // steps): a plain median is pulled by corrupted cycles when they are close to half of
        // the trial, as in run81's inverse dynamics.
        let mut core: Vec<usize> = (0..curves.len()).collect();
        let mut distances = Vec::new();
        for _ in 0..5 {
            let median_cycle: Vec<f64> = (0..POINTS)
                .map(|p| median(&core.iter().map(|&k| curves[k][p]).collect::<Vec<_>>()))
                .collect();
            let scale = (median_cycle.iter().map(|v| v * v).sum::<f64>() / POINTS as f64)
                .sqrt()
                .max(f64::MIN_POSITIVE);
            distances = curves
                .iter()
                .map(|c| {
                    let rms = (c
                        .iter()
                        .zip(&median_cycle)
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f64>()
                        / POINTS as f64)
                        .sqrt();
                    rms / scale
                })
                .collect();
            let mut order: Vec<usize> = (0..curves.len()).collect();
            order.sort_by(|a, b| distances[*a].total_cmp(&distances[*b]));
            order.truncate(curves.len() / 2 + 1);
            core = order;
        }
        let typical = median(&distances).max(f64::MIN_POSITIVE);
        for (k, &c) in regular.iter().enumerate() {
            cycles[c].distance[j] = distances[k];
            cycles[c].distance_ratio[j] = distances[k] / typical;
        }
    }
    for &c in &regular {
        if cycles[c]
            .distance_ratio
            .iter()
            .any(|r| *r > settings.outlier_ratio)
        {
            cycles[c].flag = Some(FlagReason::Outlier);
        }
    }
    cycles
}

/// Per frame: false inside a flagged cycle, or on the frames it leaves out when those are
/// not all of it ([`Cycle::left_out`]); frames outside every cycle stay in.
pub fn keep_mask(frames: usize, cycles: &[Cycle]) -> Vec<bool> {
    let mut keep = vec![true; frames];
    for c in cycles.iter().filter(|c| c.flag.is_some()) {
        match &c.left_out {
            Some(left_out) => left_out
                .iter()
                .filter(|&&f| f < frames)
                .for_each(|&f| keep[f] = false),
            None => keep
                .iter_mut()
                .take(c.end.min(frames))
                .skip(c.start)
                .for_each(|k| *k = false),
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_has_one_cycle_per_period_and_a_distorted_one_is_flagged() {
        let rate = 100.0;
        let period = 1.1;
        let time: Vec<f64> = (0..2000).map(|i| i as f64 / rate).collect();
        let signal: Vec<f64> = time
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * t / period).cos())
            .collect();
        let mut moment: Vec<f64> = time
            .iter()
            .map(|t| 50.0 * (2.0 * std::f64::consts::PI * t / period).sin().max(0.0))
            .collect();
        // A second peak in cycle 7's "swing" (negative half).
        let starts = cycle_starts(&signal, &CycleSettings::default());
        let (a, b) = (starts[7], starts[8]);
        for (i, m) in moment.iter_mut().enumerate().take(b).skip(a) {
            let x = (i - a) as f64 / (b - a) as f64;
            *m += 80.0 * (-((x - 0.3) / 0.05).powi(2)).exp();
        }
        let cycles = assess_cycles(&time, &signal, &[moment], &CycleSettings::default());
        // 20 s / 1.1 s: 18 complete cycles between the first and last crossing.
        assert_eq!(cycles.len(), 17);
        for (k, c) in cycles.iter().enumerate() {
            assert!((c.end_s - c.start_s - period).abs() < 0.015);
            assert_eq!(c.flag.is_some(), c.start == a, "cycle {k}: {c:?}");
        }
        let keep = keep_mask(time.len(), &cycles);
        assert!(!keep[a] && !keep[b - 1] && keep[b] && keep[a - 1]);
    }

    #[test]
    fn a_moment_in_swing_flags_its_cycle_by_the_swing_rule() {
        // The signal falls through 0 into "swing" (negative half); the moment acts in stance
        // only, except in cycle 4, where 30 N·m act in swing.
        let rate = 100.0;
        let period = 1.0;
        let time: Vec<f64> = (0..1500).map(|i| i as f64 / rate).collect();
        let phase = |t: f64| 2.0 * std::f64::consts::PI * t / period;
        let signal: Vec<f64> = time.iter().map(|t| phase(*t).cos()).collect();
        // (A perfectly periodic signal sampled at 100 Hz gives cycles of 99 and 100 frames,
        // whose tiny distances the outlier rule would magnify: this test is about swing.)
        let settings = CycleSettings {
            swing: Some(SwingRule {
                off_ground: None,
                dof: 0,
                limit: 20.0,
                swing_only: false,
            }),
            outlier_ratio: f64::INFINITY,
            ..CycleSettings::default()
        };
        let starts = cycle_starts(&signal, &settings);
        let (a, b) = (starts[4], starts[5]);
        let moment: Vec<f64> = time
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let stance = if phase(*t).cos() >= 0.0 {
                    60.0 * phase(*t).cos()
                } else {
                    2.0
                };
                stance
                    + if (a..b).contains(&i) && phase(*t).cos() < -0.5 {
                        30.0
                    } else {
                        0.0
                    }
            })
            .collect();
        let cycles = assess_cycles(&time, &signal, std::slice::from_ref(&moment), &settings);
        for c in &cycles {
            if c.start == a {
                assert_eq!(c.flag, Some(FlagReason::SwingMoment));
                assert!((c.swing_peak - 32.0).abs() < 1e-9, "{}", c.swing_peak);
            } else {
                assert_eq!(c.flag, None, "{c:?}");
                assert!((c.swing_peak - 2.0).abs() < 1e-9, "{}", c.swing_peak);
            }
        }
        // The whole flagged cycle is left out.
        let keep = keep_mask(time.len(), &cycles);
        assert!((a..b).all(|f| !keep[f]));
        assert!(keep[..a].iter().chain(&keep[b..]).all(|k| *k));
        // Leaving out its swing only: its stance frames (signal on the stance side) stay in,
        // every other cycle is whole.
        let swing_only = CycleSettings {
            swing: settings.swing.clone().map(|r| SwingRule {
                swing_only: true,
                ..r
            }),
            ..settings.clone()
        };
        let cycles = assess_cycles(&time, &signal, &[moment], &swing_only);
        let flagged: Vec<&Cycle> = cycles.iter().filter(|c| c.flag.is_some()).collect();
        assert_eq!(flagged.len(), 1);
        assert_eq!(flagged[0].start, a);
        let keep = keep_mask(time.len(), &cycles);
        for f in 0..time.len() {
            let in_swing = signal[f] < threshold_of(&signal, &swing_only);
            assert_eq!(keep[f], !((a..b).contains(&f) && in_swing), "frame {f}");
        }
        assert!((a..b).filter(|&f| keep[f]).count() > (b - a) / 3);
    }
}
