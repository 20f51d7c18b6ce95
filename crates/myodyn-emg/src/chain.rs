//! The conditioning chain, one small function per step, and [`EmgChain`] that runs them in
//! the protocol's order on many channels in parallel.

use crate::design::{butter, FilterKind, Section};
use crate::filter::{
    interleave_into, lane, sosfiltfilt_interleaved, sosfiltfilt_signals, Interleaved, LANES,
};
use crate::EmgError;
use rayon::prelude::*;
use std::borrow::Cow;
use std::cell::RefCell;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
/// What is removed from a channel before filtering.
pub enum Offset {
    /// Its mean.
    Mean,
    /// Nothing.
    None,
}

#[derive(Debug, Clone, Copy, PartialEq)]
/// A mains notch: band-stops around the mains frequency and its multiples.
pub struct NotchSettings {
    /// Mains frequency (Hz).
    pub frequency_hz: f64,
    /// Number of multiples of the mains frequency to remove (1 = fundamental only).
    pub harmonics: usize,
    /// Width of each band-stop (Hz).
    pub width_hz: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
/// How the rectified signal becomes an envelope.
pub enum EnvelopeSettings {
    /// Centred RMS over a window of `window_s` seconds (2·round(w·fs/2) + 1 samples).
    Rms {
        /// Window length (s).
        window_s: f64,
    },
    /// Zero-phase Butterworth low-pass of prototype order `order` at `cutoff_hz`.
    Lowpass {
        /// Cutoff (Hz).
        cutoff_hz: f64,
        /// Butterworth prototype order N.
        order: usize,
    },
    /// No envelope: the rectified signal.
    None,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
/// What a NaN sample does.
pub enum GapPolicy {
    /// A NaN sample is an error naming its index.
    Error,
    /// Interior NaN runs are bridged linearly; leading and trailing runs hold the nearest value.
    Interpolate,
}

/// Everything that defines a chain, independent of the sampling rate.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSettings {
    /// Offset removal before filtering.
    pub offset: Offset,
    /// Band-pass corners (Hz), or none.
    pub band_hz: Option<(f64, f64)>,
    /// Butterworth prototype order N (scipy's `butter(N, ...)`); the band-pass has order 2N
    /// and twice that again after forward–backward filtering.
    pub order: usize,
    /// Mains notch, if any.
    pub notch: Option<NotchSettings>,
    /// Full-wave rectification.
    pub rectify: bool,
    /// The envelope.
    pub envelope: EnvelopeSettings,
    /// What a NaN sample does.
    pub gaps: GapPolicy,
}

/// The seed protocol's values (Vilimek 2007), the defaults of [`ChainSettings`], of a
/// configuration's `[emg]` table and of `myodyn emg`: one place for each.
pub mod defaults {
    /// Band-pass corners (Hz).
    pub const BAND_HZ: (f64, f64) = (20.0, 500.0);
    /// Butterworth prototype order N of the band-pass and of the envelope low-pass.
    pub const ORDER: usize = 2;
    /// Centred RMS window (s).
    pub const RMS_WINDOW_S: f64 = 0.075;
    /// Cutoff of a linear envelope's low-pass (Hz).
    pub const LOWPASS_HZ: f64 = 6.0;
    /// Width of each mains notch (Hz).
    pub const NOTCH_WIDTH_HZ: f64 = 2.0;
    /// Mains multiples notched (1: the fundamental only).
    pub const NOTCH_HARMONICS: usize = 1;
}

impl Default for ChainSettings {
    /// The seed protocol (Vilimek 2007): offset, band-pass 20–500 Hz, rectify, 75 ms RMS.
    fn default() -> Self {
        ChainSettings {
            offset: Offset::Mean,
            band_hz: Some(defaults::BAND_HZ),
            order: defaults::ORDER,
            notch: None,
            rectify: true,
            envelope: EnvelopeSettings::Rms {
                window_s: defaults::RMS_WINDOW_S,
            },
            gaps: GapPolicy::Error,
        }
    }
}

/// A chain designed for one sampling rate.
#[derive(Debug, Clone)]
pub struct EmgChain {
    /// What it does.
    pub settings: ChainSettings,
    /// The rate it was designed for (Hz).
    pub sampling_rate: f64,
    band: Option<Vec<Section>>,
    notches: Vec<Vec<Section>>,
    /// Notch centre frequencies actually applied (harmonics at or above Nyquist are skipped).
    pub notch_frequencies_hz: Vec<f64>,
    envelope_lowpass: Option<Vec<Section>>,
}

impl EmgChain {
    /// Design every filter of the chain for `sampling_rate` (Hz).
    pub fn new(settings: &ChainSettings, sampling_rate: f64) -> Result<EmgChain, EmgError> {
        if !(sampling_rate.is_finite() && sampling_rate > 0.0) {
            return Err(EmgError::Design(format!(
                "sampling rate {sampling_rate} Hz is not positive"
            )));
        }
        if let EnvelopeSettings::Rms { window_s } = settings.envelope {
            // A window longer than 10⁹ samples cannot be a smoothing window; an infinite one
            // would overflow the sample count.
            let samples = window_s * sampling_rate;
            if !(window_s.is_finite() && window_s > 0.0 && samples < 1e9) {
                return Err(EmgError::Design(format!(
                    "RMS window {window_s} s must be positive and finite (shorter than 10⁹ samples)"
                )));
            }
        }
        if settings.order == 0 || settings.order > MAX_ORDER {
            return Err(EmgError::Design(format!(
                "filter order {} must lie in 1–{MAX_ORDER}",
                settings.order
            )));
        }
        let band = settings
            .band_hz
            .map(|(low, high)| {
                butter(
                    settings.order,
                    FilterKind::Bandpass(low, high),
                    sampling_rate,
                )
            })
            .transpose()?;
        let mut notches = Vec::new();
        let mut notch_frequencies_hz = Vec::new();
        if let Some(notch) = settings.notch {
            for k in 1..=notch.harmonics {
                let centre = notch.frequency_hz * k as f64;
                let band = (centre - notch.width_hz / 2.0, centre + notch.width_hz / 2.0);
                if k > 1 && band.1 >= sampling_rate / 2.0 {
                    break;
                }
                notches.push(butter(
                    2,
                    FilterKind::Bandstop(band.0, band.1),
                    sampling_rate,
                )?);
                notch_frequencies_hz.push(centre);
            }
        }
        let envelope_lowpass = match settings.envelope {
            EnvelopeSettings::Lowpass { cutoff_hz, order } => Some(butter(
                order,
                FilterKind::Lowpass(cutoff_hz),
                sampling_rate,
            )?),
            _ => None,
        };
        Ok(EmgChain {
            settings: settings.clone(),
            sampling_rate,
            band,
            notches,
            notch_frequencies_hz,
            envelope_lowpass,
        })
    }

    /// Run the chain on one signal: offset → band-pass → notch → rectify → envelope.
    pub fn process(&self, signal: &[f64]) -> Result<Vec<f64>, EmgError> {
        Ok(self
            .process_lanes(vec![Cow::Borrowed(signal)])
            .map_err(|(_, e)| e)?
            .remove(0))
    }

    /// The chain on up to [`LANES`] signals of equal length, filtered side by side. A failing
    /// lane is returned with the error. The signals are dropped once they are read into the
    /// filter's buffer (before the envelopes are allocated), which frees them when owned.
    fn process_lanes(
        &self,
        signals: Vec<Cow<'_, [f64]>>,
    ) -> Result<Vec<Vec<f64>>, (usize, EmgError)> {
        let n_signals = signals.len();
        // One pass gives each signal's sum and says whether all is finite: a sum of finite
        // numbers is finite unless it overflows, and a NaN or infinity makes it non-finite (then,
        // or on overflow, the samples are checked one by one).
        let mut sums: Vec<Option<f64>> = Vec::with_capacity(signals.len());
        let filled: Vec<Cow<[f64]>> = signals
            .into_iter()
            .enumerate()
            .map(|(l, s)| {
                let sum: f64 = s.iter().sum();
                if sum.is_finite() || s.iter().all(|v| v.is_finite()) {
                    sums.push(Some(sum).filter(|v| v.is_finite()));
                    Ok(s)
                } else {
                    sums.push(None);
                    fill_gaps(&s, self.settings.gaps)
                        .map(Cow::Owned)
                        .map_err(|e| (l, e))
                }
            })
            .collect::<Result<_, _>>()?;
        let offsets: Vec<f64> = match self.settings.offset {
            // The mean as `mean` computes it: the same sum over the same samples.
            Offset::Mean => filled
                .iter()
                .zip(&sums)
                .map(|(s, sum)| match sum {
                    Some(sum) => sum / s.len().max(1) as f64,
                    None => mean(s),
                })
                .collect(),
            Offset::None => vec![0.0; filled.len()],
        };
        // Large working buffers are kept per thread: allocating megabytes per call costs more
        // in page faults than the filtering itself.
        thread_local! {
            static BUFFERS: RefCell<(Interleaved, Interleaved, Vec<f64>)> = RefCell::default();
        }
        // The seed's chain (band-pass, no notch, RMS envelope) in two passes over memory: the
        // RMS needs only squares, and |x|² = x², so rectifying changes nothing it reads.
        if let (Some(band), true, EnvelopeSettings::Rms { window_s }) =
            (&self.band, self.notches.is_empty(), self.settings.envelope)
        {
            return BUFFERS.with(|buffers| {
                let scratch = &mut buffers.borrow_mut().1;
                let views: Vec<&[f64]> = filled.iter().map(|c| c.as_ref()).collect();
                let filtered =
                    sosfiltfilt_signals(band, &views, &offsets, scratch).map_err(|e| (0, e))?;
                drop(views);
                drop(filled);
                Ok(rms_lanes(filtered, n_signals, self.sampling_rate, window_s))
            });
        }
        BUFFERS.with(|buffers| {
            let (data, scratch, one_lane) = &mut *buffers.borrow_mut();
            let views: Vec<&[f64]> = filled.iter().map(|c| c.as_ref()).collect();
            interleave_into(&views, &offsets, data);
            drop(views);
            drop(filled);
            for sections in self.band.iter().chain(&self.notches) {
                sosfiltfilt_interleaved(sections, data, scratch).map_err(|e| (0, e))?;
            }
            if self.settings.rectify {
                data.iter_mut()
                    .for_each(|v| v.iter_mut().for_each(|x| *x = x.abs()));
            }
            let lanes = 0..n_signals;
            match self.settings.envelope {
                EnvelopeSettings::Rms { window_s } => Ok(lanes
                    .map(|l| {
                        one_lane.clear();
                        one_lane.extend(data.iter().map(|v| v[l]));
                        rms_envelope(one_lane, self.sampling_rate, window_s)
                    })
                    .collect()),
                EnvelopeSettings::Lowpass { .. } => {
                    let sections = self.envelope_lowpass.as_ref().expect("designed in new");
                    sosfiltfilt_interleaved(sections, data, scratch).map_err(|e| (0, e))?;
                    Ok(lanes.map(|l| lane(data, l)).collect())
                }
                EnvelopeSettings::None => Ok(lanes.map(|l| lane(data, l)).collect()),
            }
        })
    }

    /// Run the chain on named channels, [`LANES`] at a time and groups in parallel; an error
    /// names its channel.
    pub fn process_channels(&self, channels: &[(&str, &[f64])]) -> Result<Vec<Vec<f64>>, EmgError> {
        self.process_signals(
            channels
                .iter()
                .map(|(name, signal)| (*name, Cow::Borrowed(*signal)))
                .collect(),
        )
    }

    /// [`process_channels`](Self::process_channels) of signals handed over: each group's
    /// samples are freed as soon as its envelopes are made, so that a long recording is not
    /// held twice (raw and conditioned) at once.
    pub fn process_owned_channels(
        &self,
        channels: Vec<(&str, Vec<f64>)>,
    ) -> Result<Vec<Vec<f64>>, EmgError> {
        self.process_signals(
            channels
                .into_iter()
                .map(|(name, signal)| (name, Cow::Owned(signal)))
                .collect(),
        )
    }

    fn process_signals(
        &self,
        channels: Vec<(&str, Cow<'_, [f64]>)>,
    ) -> Result<Vec<Vec<f64>>, EmgError> {
        if channels.is_empty() {
            return Err(EmgError::NoChannels);
        }
        let named = |name: &str, e: EmgError| EmgError::Channel {
            channel: name.to_string(),
            sampling_rate: self.sampling_rate,
            source: Box::new(e),
        };
        let n_channels = channels.len();
        // Groups of up to LANES signals of one length: (channel index, name, samples).
        type Group<'n, 's> = Vec<(usize, &'n str, Cow<'s, [f64]>)>;
        let mut groups: Vec<Group<'_, '_>> = Vec::new();
        for (i, (name, signal)) in channels.into_iter().enumerate() {
            match groups
                .iter_mut()
                .find(|g| g.len() < LANES && g[0].2.len() == signal.len())
            {
                Some(g) => g.push((i, name, signal)),
                None => groups.push(vec![(i, name, signal)]),
            }
        }
        let results: Vec<Vec<(usize, Vec<f64>)>> = groups
            .into_par_iter()
            .map(|g| {
                let mut places = Vec::with_capacity(g.len());
                let mut signals = Vec::with_capacity(g.len());
                for (i, name, signal) in g {
                    places.push((i, name));
                    signals.push(signal);
                }
                let envelopes = self
                    .process_lanes(signals)
                    .map_err(|(lane, e)| named(places[lane].1, e))?;
                Ok(places.iter().map(|(i, _)| *i).zip(envelopes).collect())
            })
            .collect::<Result<_, _>>()?;
        let mut out = vec![Vec::new(); n_channels];
        for (i, values) in results.into_iter().flatten() {
            out[i] = values;
        }
        Ok(out)
    }
}

/// Design a chain, naming the channel in a design error (a cutoff above Nyquist, say).
pub fn chain_for_channel(
    settings: &ChainSettings,
    sampling_rate: f64,
    channel: &str,
) -> Result<EmgChain, EmgError> {
    EmgChain::new(settings, sampling_rate).map_err(|e| EmgError::Channel {
        channel: channel.to_string(),
        sampling_rate,
        source: Box::new(e),
    })
}

/// Apply the gap policy: an error at the first NaN, or linear bridging of NaN runs.
pub fn fill_gaps(signal: &[f64], policy: GapPolicy) -> Result<Vec<f64>, EmgError> {
    let first_gap = signal.iter().position(|v| !v.is_finite());
    let Some(first_gap) = first_gap else {
        return Ok(signal.to_vec());
    };
    if policy == GapPolicy::Error {
        return Err(EmgError::Gap { index: first_gap });
    }
    let known: Vec<usize> = (0..signal.len())
        .filter(|&i| signal[i].is_finite())
        .collect();
    if known.is_empty() {
        return Err(EmgError::NoData);
    }
    let mut out = signal.to_vec();
    for (i, value) in out.iter_mut().enumerate() {
        if value.is_finite() {
            continue;
        }
        let after = known.partition_point(|&k| k < i);
        *value = match (
            after.checked_sub(1).map(|b| known[b]),
            known.get(after).copied(),
        ) {
            (Some(a), Some(b)) => {
                signal[a] + (signal[b] - signal[a]) * (i - a) as f64 / (b - a) as f64
            }
            (Some(a), None) => signal[a],
            (None, Some(b)) => signal[b],
            (None, None) => unreachable!("known is not empty"),
        };
    }
    Ok(out)
}

fn mean(signal: &[f64]) -> f64 {
    signal.iter().sum::<f64>() / signal.len().max(1) as f64
}

/// Subtract the signal's mean.
pub fn remove_mean(signal: &mut [f64]) {
    let mean = mean(signal);
    signal.iter_mut().for_each(|v| *v -= mean);
}

/// Full-wave rectification.
pub fn rectify(signal: &mut [f64]) {
    signal.iter_mut().for_each(|v| *v = v.abs());
}

/// The highest Butterworth order a chain accepts: above it a design in double precision is
/// no longer accurate.
pub const MAX_ORDER: usize = 20;

/// Number of samples in the RMS window: 2·round(w·fs/2) + 1 (round half away from zero).
pub fn rms_window_samples(sampling_rate: f64, window_s: f64) -> usize {
    2 * (window_s * sampling_rate / 2.0).round() as usize + 1
}

/// Centred moving RMS. At the ends the window is cut to the samples that exist and the mean is
/// over those.
pub fn rms_envelope(signal: &[f64], sampling_rate: f64, window_s: f64) -> Vec<f64> {
    let squares: Vec<f64> = signal.iter().map(|v| v * v).collect();
    rms_of_squares(&squares, sampling_rate, window_s)
}

/// [`rms_envelope`] of the signal whose squares are `squares` (the fused chain squares as it
/// filters).
pub fn rms_of_squares(squares: &[f64], sampling_rate: f64, window_s: f64) -> Vec<f64> {
    let n = squares.len();
    let half = (rms_window_samples(sampling_rate, window_s) - 1) / 2;
    let window_sum = |i: usize| -> f64 {
        let (lo, hi) = (i.saturating_sub(half), (i + half).min(n - 1));
        squares[lo..=hi].iter().sum()
    };
    let count = |i: usize| ((i + half).min(n - 1) - i.saturating_sub(half) + 1) as f64;
    if n <= 2 * half + 2 {
        return (0..n).map(|i| (window_sum(i) / count(i)).sqrt()).collect();
    }
    // Interior: the window sum moves by one square in and one out. The running sum restarts
    // from an exact sum every block so that rounding cannot accumulate over a long recording.
    const BLOCK: usize = 4096;
    let mut out = vec![0.0; n];
    let interior = half + 1..n - half;
    let mut i = interior.start;
    while i < interior.end {
        let block_end = (i + BLOCK).min(interior.end);
        let mut sum = window_sum(i);
        out[i] = sum;
        let entering = &squares[i + 1 + half..block_end + half];
        let leaving = &squares[i - half..block_end - half - 1];
        for ((o, e), l) in out[i + 1..block_end].iter_mut().zip(entering).zip(leaving) {
            sum += e - l;
            *o = sum;
        }
        i = block_end;
    }
    let inverse_full = 1.0 / (2 * half + 1) as f64;
    for o in &mut out[interior.clone()] {
        *o = (o.max(0.0) * inverse_full).sqrt();
    }
    for i in (0..interior.start).chain(interior.end..n) {
        out[i] = (window_sum(i) / count(i)).sqrt();
    }
    out
}

/// [`rms_envelope`] of the first `lanes` lanes of interleaved signals at once: the window sums
/// of all lanes move together (one vector operation for the four), each lane's arithmetic the
/// same, in the same order, as [`rms_envelope`] of that lane alone.
pub fn rms_lanes(
    signals: &[[f64; LANES]],
    lanes: usize,
    sampling_rate: f64,
    window_s: f64,
) -> Vec<Vec<f64>> {
    let n = signals.len();
    let half = (rms_window_samples(sampling_rate, window_s) - 1) / 2;
    let lane_of = |l: usize| -> Vec<f64> { signals.iter().map(|v| v[l]).collect() };
    if n <= 2 * half + 2 {
        return (0..lanes)
            .map(|l| rms_envelope(&lane_of(l), sampling_rate, window_s))
            .collect();
    }
    let window_sum = |i: usize, l: usize| -> f64 {
        let (lo, hi) = (i.saturating_sub(half), (i + half).min(n - 1));
        signals[lo..=hi].iter().map(|v| v[l] * v[l]).sum()
    };
    let count = |i: usize| ((i + half).min(n - 1) - i.saturating_sub(half) + 1) as f64;
    const BLOCK: usize = 4096;
    thread_local! {
        // The running sums, kept per thread: a fresh buffer per call costs page faults.
        static SUMS: RefCell<Vec<[f64; LANES]>> = const { RefCell::new(Vec::new()) };
    }
    let interior = half + 1..n - half;
    let inverse_full = 1.0 / (2 * half + 1) as f64;
    let mut outputs: Vec<Vec<f64>> = (0..lanes).map(|_| Vec::with_capacity(n)).collect();
    for (l, out) in outputs.iter_mut().enumerate() {
        out.extend((0..interior.start).map(|i| (window_sum(i, l) / count(i)).sqrt()));
    }
    SUMS.with(|sums| {
        let sums = &mut *sums.borrow_mut();
        sums.clear();
        sums.resize(interior.len(), [0.0; LANES]);
        let mut i = interior.start;
        while i < interior.end {
            let block_end = (i + BLOCK).min(interior.end);
            let mut sum: [f64; LANES] =
                std::array::from_fn(|l| if l < lanes { window_sum(i, l) } else { 0.0 });
            let first = i - interior.start;
            sums[first] = sum;
            let entering = &signals[i + 1 + half..block_end + half];
            let leaving = &signals[i - half..block_end - half - 1];
            for ((o, e), x) in sums[first + 1..block_end - interior.start]
                .iter_mut()
                .zip(entering)
                .zip(leaving)
            {
                for l in 0..LANES {
                    sum[l] += e[l] * e[l] - x[l] * x[l];
                }
                *o = sum;
            }
            i = block_end;
        }
        for (l, out) in outputs.iter_mut().enumerate() {
            out.extend(sums.iter().map(|s| (s[l].max(0.0) * inverse_full).sqrt()));
        }
    });
    for (l, out) in outputs.iter_mut().enumerate() {
        out.extend((interior.end..n).map(|i| (window_sum(i, l) / count(i)).sqrt()));
    }
    outputs
}

/// Peak of an envelope (the MVC reference of one trial).
pub fn peak(envelope: &[f64]) -> f64 {
    envelope.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// Peak of the envelope's moving average over `window` samples (the whole envelope when it is
/// shorter): the MVC reference most labs use (e.g. the best 0.5–1 s of the contraction), which a
/// noisy envelope's single highest sample overestimates.
pub fn windowed_peak(envelope: &[f64], window: usize) -> f64 {
    let n = envelope.len();
    let w = window.clamp(1, n.max(1));
    if n == 0 {
        return f64::NEG_INFINITY;
    }
    let mut sum: f64 = envelope[..w].iter().sum();
    let mut best = sum;
    for i in w..n {
        sum += envelope[i] - envelope[i - w];
        best = best.max(sum);
    }
    best / w as f64
}

/// How often and how far a normalised envelope went above 1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Exceedance {
    /// Samples above 1.
    pub samples_above_one: usize,
    /// The largest value.
    pub peak: f64,
}

/// Divide by the MVC peak; report samples above 1 rather than clipping them.
pub fn normalise(envelope: &mut [f64], mvc_peak: f64) -> Exceedance {
    let mut report = Exceedance::default();
    for v in envelope.iter_mut() {
        *v /= mvc_peak;
        if *v > 1.0 {
            report.samples_above_one += 1;
        }
        report.peak = report.peak.max(*v);
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fused seed chain gives the numbers of its steps run one after the other
    /// (interleave, zero-phase band-pass, rectify, one lane, RMS), bit for bit, for a full and a
    /// partial group of lanes.
    #[test]
    fn the_fused_chain_is_its_steps_bit_for_bit() {
        let rate = 2000.0;
        let n = 9000;
        let signals: Vec<Vec<f64>> = (0..4)
            .map(|c| {
                (0..n)
                    .map(|i| {
                        let t = i as f64 / rate;
                        (2.0 * std::f64::consts::PI * (83.0 + 7.0 * c as f64) * t).sin()
                            * (1.0 + 0.5 * (3.1 * t).sin())
                            + 0.2 * ((i * 7919 + c * 104729) % 1000) as f64 / 1000.0
                            + 0.3 * c as f64
                    })
                    .collect()
            })
            .collect();
        let settings = ChainSettings::default();
        let chain = EmgChain::new(&settings, rate).unwrap();
        let EnvelopeSettings::Rms { window_s } = settings.envelope else {
            panic!("the default envelope is RMS");
        };
        for lanes in [4, 3, 1] {
            let views: Vec<&[f64]> = signals[..lanes].iter().map(|s| s.as_slice()).collect();
            let named: Vec<(&str, &[f64])> = views.iter().map(|s| ("ch", *s)).collect();
            let fused = chain.process_channels(&named).unwrap();
            let offsets: Vec<f64> = views.iter().map(|s| mean(s)).collect();
            let mut data = Vec::new();
            interleave_into(&views, &offsets, &mut data);
            sosfiltfilt_interleaved(chain.band.as_ref().unwrap(), &mut data, &mut Vec::new())
                .unwrap();
            for (l, fused) in fused.iter().enumerate() {
                let rectified: Vec<f64> = lane(&data, l).iter().map(|x| x.abs()).collect();
                let stepwise = rms_envelope(&rectified, rate, window_s);
                assert_eq!(fused.len(), stepwise.len());
                for (a, b) in fused.iter().zip(&stepwise) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{lanes} lanes, lane {l}");
                }
            }
        }
    }

    #[test]
    fn rms_of_constant_is_the_constant_and_ends_are_cut() {
        let x = vec![2.0; 50];
        let env = rms_envelope(&x, 100.0, 0.1);
        assert!(env.iter().all(|v| (v - 2.0).abs() < 1e-15));
        let y: Vec<f64> = (0..5).map(|i| i as f64).collect();
        // window 3 at 10 Hz and 0.2 s: first sample averages samples 0 and 1.
        let env = rms_envelope(&y, 10.0, 0.2);
        assert!((env[0] - (0.5f64).sqrt()).abs() < 1e-15);
        assert!((env[2] - ((1.0 + 4.0 + 9.0) / 3.0f64).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn gaps_error_or_bridge() {
        let x = [1.0, f64::NAN, 3.0, f64::NAN];
        assert_eq!(
            fill_gaps(&x, GapPolicy::Error),
            Err(EmgError::Gap { index: 1 })
        );
        assert_eq!(
            fill_gaps(&x, GapPolicy::Interpolate).unwrap(),
            vec![1.0, 2.0, 3.0, 3.0]
        );
    }

    #[test]
    fn normalisation_reports_exceedance() {
        let mut x = vec![0.5, 1.5, 2.0];
        let r = normalise(&mut x, 1.0);
        assert_eq!(r.samples_above_one, 2);
        assert_eq!(r.peak, 2.0);
    }

    #[test]
    fn nyquist_error_names_the_channel_and_largest_cutoff() {
        let e = chain_for_channel(&ChainSettings::default(), 960.0, "VL").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("'VL'"), "{text}");
        assert!(text.contains("960 Hz"), "{text}");
        assert!(text.contains("below 480 Hz"), "{text}");
    }
}

/// The `p`-th percentile (0–100) with linear interpolation between order statistics, as
/// `numpy.percentile(x, p)` by default. NaN for an empty signal.
pub fn percentile(signal: &[f64], p: f64) -> f64 {
    let mut sorted: Vec<f64> = signal.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    let rank = p / 100.0 * (sorted.len() - 1) as f64;
    let low = rank.floor() as usize;
    let high = rank.ceil() as usize;
    sorted[low] + (rank - low as f64) * (sorted[high] - sorted[low])
}

#[cfg(test)]
mod windowed_peak_tests {
    use super::*;

    #[test]
    fn a_spike_does_not_set_the_windowed_peak() {
        // 1.0 for 100 samples with one spike of 3.0: the 10-sample window peaks at 1.2.
        let mut e = vec![1.0; 100];
        e[50] = 3.0;
        assert_eq!(peak(&e), 3.0);
        assert!((windowed_peak(&e, 10) - 1.2).abs() < 1e-12);
        assert!((windowed_peak(&e, 1) - 3.0).abs() < 1e-12);
        // A window longer than the envelope is its mean.
        assert!((windowed_peak(&e, 1000) - 1.02).abs() < 1e-12);
    }
}
