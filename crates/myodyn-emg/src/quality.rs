//! Signal quality of one raw EMG channel, as data for the report and `myodyn emg --qa`.
//!
//! The spectrum is Welch's (as `scipy.signal.welch(x, fs, window='hann', nperseg=n,
//! noverlap=n // 2, detrend='constant', scaling='density')`) with 1 s segments, so that bins
//! are 1 Hz wide and the ±1 Hz mains band is resolved.

use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use std::f64::consts::PI;

/// Power spectral density on a one-sided frequency grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Frequencies (Hz).
    pub frequency_hz: Vec<f64>,
    /// V²/Hz for a signal in volts.
    pub density: Vec<f64>,
}

/// Welch PSD with a periodic Hann window of `segment` samples and 50 % overlap.
pub fn welch(signal: &[f64], sampling_rate: f64, segment: usize) -> Spectrum {
    let segment = segment.min(signal.len()).max(1);
    let step = segment - segment / 2;
    let window: Vec<f64> = (0..segment)
        .map(|k| 0.5 - 0.5 * (2.0 * PI * k as f64 / segment as f64).cos())
        .collect();
    let window_power: f64 = window.iter().map(|w| w * w).sum();
    let scale = 1.0 / (sampling_rate * window_power);
    let n_bins = segment / 2 + 1;
    let mut density = vec![0.0; n_bins];
    let fft = FftPlanner::new().plan_fft_forward(segment);
    let mut buffer = vec![Complex64::new(0.0, 0.0); segment];
    let n_segments = if signal.len() >= segment {
        (signal.len() - segment) / step + 1
    } else {
        0
    };
    for s in 0..n_segments {
        let part = &signal[s * step..s * step + segment];
        let mean = part.iter().sum::<f64>() / segment as f64;
        for (b, (x, w)) in buffer.iter_mut().zip(part.iter().zip(&window)) {
            *b = Complex64::new((x - mean) * w, 0.0);
        }
        fft.process(&mut buffer);
        for (d, b) in density.iter_mut().zip(&buffer) {
            *d += b.norm_sqr();
        }
    }
    for (k, d) in density.iter_mut().enumerate() {
        *d *= scale / n_segments.max(1) as f64;
        let is_nyquist = segment.is_multiple_of(2) && k == n_bins - 1;
        if k != 0 && !is_nyquist {
            *d *= 2.0;
        }
    }
    let frequency_hz = (0..n_bins)
        .map(|k| k as f64 * sampling_rate / segment as f64)
        .collect();
    Spectrum {
        frequency_hz,
        density,
    }
}

impl Spectrum {
    /// Sum of the density over bins with `low <= f <= high`, times the bin width.
    pub fn band_power(&self, low: f64, high: f64) -> f64 {
        let width = self.bin_width();
        self.frequency_hz
            .iter()
            .zip(&self.density)
            .filter(|(f, _)| **f >= low && **f <= high)
            .map(|(_, d)| d * width)
            .sum()
    }

    fn bin_width(&self) -> f64 {
        if self.frequency_hz.len() > 1 {
            self.frequency_hz[1] - self.frequency_hz[0]
        } else {
            1.0
        }
    }

    /// Power-weighted mean frequency over `[low, high]`.
    pub fn mean_frequency(&self, low: f64, high: f64) -> f64 {
        let (mut weighted, mut total) = (0.0, 0.0);
        for (f, d) in self.frequency_hz.iter().zip(&self.density) {
            if *f >= low && *f <= high {
                weighted += f * d;
                total += d;
            }
        }
        weighted / total
    }

    /// The first frequency in `[low, high]` at which the cumulative power reaches half.
    pub fn median_frequency(&self, low: f64, high: f64) -> f64 {
        let total: f64 = self
            .frequency_hz
            .iter()
            .zip(&self.density)
            .filter(|(f, _)| **f >= low && **f <= high)
            .map(|(_, d)| d)
            .sum();
        let mut cumulative = 0.0;
        for (f, d) in self.frequency_hz.iter().zip(&self.density) {
            if *f >= low && *f <= high {
                cumulative += d;
                if cumulative >= total / 2.0 {
                    return *f;
                }
            }
        }
        f64::NAN
    }
}

/// The quality figures of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelQuality {
    /// Samples in the channel.
    pub samples: usize,
    /// Fraction of samples at the channel's minimum or maximum (within 1e-6 of the range).
    pub clipped_fraction: f64,
    /// Consecutive samples sit on the minimum or maximum: the converter range was reached.
    pub clipped: bool,
    /// The channel carries no signal (standard deviation 0, or below 1e-12 of its magnitude).
    pub flat: bool,
    /// Mains frequency with the larger ratio (50 or 60 Hz).
    pub mains_hz: f64,
    /// Power within ±1 Hz of the mains frequency over power in the EMG band.
    pub mains_ratio: f64,
    /// None for a flat channel (no spectrum to speak of).
    pub mean_frequency_hz: Option<f64>,
    /// None for a flat channel.
    pub median_frequency_hz: Option<f64>,
    /// RMS of the quietest 100 ms windows (10th percentile), offset removed, in signal units.
    pub baseline_noise: f64,
    /// Whole-channel RMS (offset removed) over the baseline noise.
    pub signal_to_noise: f64,
}

/// The EMG band for spectral figures: 20–500 Hz, cut to just below Nyquist.
pub fn emg_band(sampling_rate: f64) -> (f64, f64) {
    (20.0, 500.0_f64.min(sampling_rate / 2.0 - 1.0))
}

/// Quantisation steps from a channel's median beyond which a flat top is a converter rail.
pub const RAIL_STEPS: f64 = 256.0;

/// Whether the maximum and the minimum lie at least [`RAIL_STEPS`] quantisation steps from the
/// median (the step: the smallest gap between distinct values of `finite`).
fn extremes_far_from_median(finite: &[f64], min: f64, max: f64) -> (bool, bool) {
    if finite.is_empty() {
        return (false, false);
    }
    let mut scratch = finite.to_vec();
    let median = *scratch
        .select_nth_unstable_by(finite.len() / 2, f64::total_cmp)
        .1;
    // The step needs the values sorted. Any two samples' difference bounds it from above
    // (rounding is monotonic, so no pair's rounded difference is below that of the closest
    // sorted pair between them): distances already far in steps of that bound are far in
    // steps, and the sort is left for the rest (a channel of a few counts).
    let step_bound = finite
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    let far = |step: f64, distance: f64| step.is_finite() && distance >= RAIL_STEPS * step;
    let (top, bottom) = (far(step_bound, max - median), far(step_bound, median - min));
    if (top && bottom) || !step_bound.is_finite() {
        return (top, bottom);
    }
    scratch.sort_unstable_by(f64::total_cmp);
    let step = smallest_gap(&scratch);
    (far(step, max - median), far(step, median - min))
}

/// The smallest positive difference of neighbours in sorted values (infinite if none).
fn smallest_gap(sorted: &[f64]) -> f64 {
    sorted
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
}

/// The quality figures of one raw channel.
pub fn channel_quality(signal: &[f64], sampling_rate: f64) -> ChannelQuality {
    let n = signal.len();
    let finite: Vec<f64> = signal.iter().copied().filter(|v| v.is_finite()).collect();
    let min = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let max = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = finite.iter().sum::<f64>() / finite.len().max(1) as f64;
    let variance =
        finite.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / finite.len().max(1) as f64;
    let std = variance.sqrt();
    let flat = finite.is_empty() || std <= 1e-12 * max.abs().max(min.abs()) || std == 0.0;

    let range = max - min;
    let tolerance = 1e-6 * range;
    let at_max = finite.iter().filter(|&&v| v >= max - tolerance).count();
    let at_min = finite.iter().filter(|&&v| v <= min + tolerance).count();
    // A converter rail shows as a flat top: consecutive samples at the extreme value, far from
    // the signal's middle in quantisation steps. A single extreme sample, a quantised peak hit
    // twice apart, or a small signal whose quantised peak repeats a few steps above its median
    // (a force-plate channel of a few counts) is normal signal; the rails of a converter of 9 bits
    // or more are at least 256 steps from mid-scale.
    let (top, bottom) = extremes_far_from_median(&finite, min, max);
    let flat_top = finite.windows(2).any(|w| {
        (top && w[0] >= max - tolerance && w[1] >= max - tolerance)
            || (bottom && w[0] <= min + tolerance && w[1] <= min + tolerance)
    });
    let clipped = !flat && flat_top;
    let clipped_fraction = if flat || n == 0 {
        0.0
    } else {
        (at_max + at_min) as f64 / n as f64
    };

    let centred: Vec<f64> = finite.iter().map(|v| v - mean).collect();
    let spectrum = welch(&centred, sampling_rate, sampling_rate.round() as usize);
    let (low, high) = emg_band(sampling_rate);
    let band_power = spectrum.band_power(low, high);
    let (mains_hz, mains_ratio) = [50.0, 60.0]
        .iter()
        .map(|&f| (f, spectrum.band_power(f - 1.0, f + 1.0) / band_power))
        .fold((50.0, f64::NEG_INFINITY), |best, x| {
            if x.1 > best.1 {
                x
            } else {
                best
            }
        });
    let (mean_frequency_hz, median_frequency_hz) = if flat {
        (None, None)
    } else {
        (
            Some(spectrum.mean_frequency(low, high)),
            Some(spectrum.median_frequency(low, high)),
        )
    };

    let window = ((0.1 * sampling_rate).round() as usize).max(1);
    let mut window_rms: Vec<f64> = centred
        .chunks(window)
        .filter(|c| c.len() == window)
        .map(|c| (c.iter().map(|v| v * v).sum::<f64>() / window as f64).sqrt())
        .collect();
    window_rms.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let baseline_noise = window_rms
        .get(window_rms.len() / 10)
        .copied()
        .unwrap_or(std);
    ChannelQuality {
        samples: n,
        clipped_fraction,
        clipped,
        flat,
        mains_hz,
        mains_ratio: if flat { 0.0 } else { mains_ratio },
        mean_frequency_hz,
        median_frequency_hz,
        baseline_noise,
        signal_to_noise: if baseline_noise > 0.0 {
            std / baseline_noise
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_top_at_the_rail_is_clipping_and_a_small_quantised_peak_is_not() {
        let fs = 1000.0;
        let burst: Vec<f64> = (0..4000)
            .map(|i| 3.0 * (i as f64 * 0.37).sin() * (i as f64 * 0.003).sin())
            .collect();
        // A ±2 V converter: the burst saturates in runs of samples.
        let rail: Vec<f64> = burst.iter().map(|v| v.clamp(-2.0, 2.0)).collect();
        assert!(channel_quality(&rail, fs).clipped);
        assert!(!channel_quality(&burst, fs).clipped);
        // A small signal quantised to 12 bits of ±10 V: its peak of a few counts repeats.
        let step = 20.0 / 4096.0;
        let small: Vec<f64> = burst
            .iter()
            .map(|v| (0.01 * v / step).round() * step)
            .collect();
        assert!(!channel_quality(&small, fs).clipped);
        // The same burst quantised at full scale, clamped at its rails: clipping again.
        let quantised: Vec<f64> = rail.iter().map(|v| (v / step).round() * step).collect();
        assert!(channel_quality(&quantised, fs).clipped);
    }

    #[test]
    fn the_step_bound_decides_as_the_sorted_values_do() {
        // The reference: sort, median, smallest gap, as the check was first written.
        let reference = |finite: &[f64]| {
            let mut sorted = finite.to_vec();
            sorted.sort_unstable_by(f64::total_cmp);
            let (min, max) = (sorted[0], sorted[sorted.len() - 1]);
            let median = sorted[sorted.len() / 2];
            let step = smallest_gap(&sorted);
            let far = |d: f64| step.is_finite() && d >= RAIL_STEPS * step;
            (far(max - median), far(median - min))
        };
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut decided_by_the_bound = 0;
        for case in 0..3000 {
            let n = 1 + case % 97;
            let counts = [1.0, 3.0, 40.0, 300.0, 5000.0][case % 5];
            let step = [1e-3, 20.0 / 4096.0, 0.1][case % 3];
            let signal: Vec<f64> = (0..n)
                .map(|i| {
                    let v = counts * (2.0 * uniform() - 1.0);
                    match case % 4 {
                        0 => v,                         // unquantised
                        1 => (v / step).round() * step, // quantised
                        2 => (v.clamp(-0.5 * counts, 0.5 * counts) / step).round() * step,
                        _ => {
                            if i % 7 == 0 {
                                counts
                            } else {
                                (v / step).round() * step * 0.01
                            }
                        }
                    }
                })
                .collect();
            let min = signal.iter().copied().fold(f64::INFINITY, f64::min);
            let max = signal.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(
                extremes_far_from_median(&signal, min, max),
                reference(&signal),
                "case {case}"
            );
            let bound = signal
                .windows(2)
                .map(|w| (w[1] - w[0]).abs())
                .filter(|d| *d > 0.0)
                .fold(f64::INFINITY, f64::min);
            let median = reference_median(&signal);
            if max - median >= RAIL_STEPS * bound && median - min >= RAIL_STEPS * bound {
                decided_by_the_bound += 1;
            }
        }
        // Both paths are exercised.
        assert!(
            decided_by_the_bound > 300 && decided_by_the_bound < 2700,
            "{decided_by_the_bound}"
        );
    }

    fn reference_median(values: &[f64]) -> f64 {
        let mut sorted = values.to_vec();
        sorted.sort_unstable_by(f64::total_cmp);
        sorted[sorted.len() / 2]
    }
}
