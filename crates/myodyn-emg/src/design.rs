//! Butterworth filter design as second-order sections, following
//! `scipy.signal.butter(N, Wn, btype, fs=fs, output='sos')`: analog prototype, frequency
//! transform with pre-warping, bilinear transform, then pairing into sections.
//! For band-pass and band-stop, N is the prototype order and the filter has order 2N.

use crate::EmgError;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// One second-order section `[b0, b1, b2, 1, a1, a2]` (scipy's sos row, a0 = 1).
pub type Section = [f64; 6];

#[derive(Debug, Clone, Copy, PartialEq)]
/// A Butterworth filter's kind and corner frequencies (Hz).
pub enum FilterKind {
    /// Low-pass at the cutoff.
    Lowpass(f64),
    /// High-pass at the cutoff.
    Highpass(f64),
    /// Band-pass between the corners.
    Bandpass(f64, f64),
    /// Band-stop between the corners.
    Bandstop(f64, f64),
}

impl FilterKind {
    fn corners(&self) -> Vec<f64> {
        match *self {
            FilterKind::Lowpass(f) | FilterKind::Highpass(f) => vec![f],
            FilterKind::Bandpass(a, b) | FilterKind::Bandstop(a, b) => vec![a, b],
        }
    }

    /// A short description for messages, e.g. "band-pass 20–500 Hz".
    pub fn describe(&self) -> String {
        match *self {
            FilterKind::Lowpass(f) => format!("low-pass {f} Hz"),
            FilterKind::Highpass(f) => format!("high-pass {f} Hz"),
            FilterKind::Bandpass(a, b) => format!("band-pass {a}–{b} Hz"),
            FilterKind::Bandstop(a, b) => format!("band-stop {a}–{b} Hz"),
        }
    }
}

/// Design a digital Butterworth filter of prototype order `order` at sampling rate
/// `sampling_rate` (Hz). Errors if a corner is not strictly between 0 and the Nyquist frequency.
pub fn butter(
    order: usize,
    kind: FilterKind,
    sampling_rate: f64,
) -> Result<Vec<Section>, EmgError> {
    if order == 0 {
        return Err(EmgError::Design("filter order must be at least 1".into()));
    }
    let nyquist = sampling_rate / 2.0;
    for f in kind.corners() {
        if !(f > 0.0 && f < nyquist) {
            return Err(EmgError::Nyquist {
                what: kind.describe(),
                cutoff_hz: f,
                sampling_rate,
            });
        }
    }
    if let FilterKind::Bandpass(a, b) | FilterKind::Bandstop(a, b) = kind {
        if a >= b {
            return Err(EmgError::Design(format!(
                "{}: the low corner must be below the high corner",
                kind.describe()
            )));
        }
    }
    // scipy normalises to fs = 2 and pre-warps: warped = 2·fs·tan(π·Wn/fs) with Wn = 2f/rate.
    let warp = |f: f64| 4.0 * (PI * (2.0 * f / sampling_rate) / 2.0).tan();
    let n = order as i64;
    let prototype_poles: Vec<Complex64> = (0..order)
        .map(|i| {
            let m = (-n + 1 + 2 * i as i64) as f64;
            -(Complex64::new(0.0, PI * m / (2.0 * n as f64))).exp()
        })
        .collect();
    let one = Complex64::new(1.0, 0.0);
    let (zeros, poles, gain) = match kind {
        FilterKind::Lowpass(f) => {
            let wo = warp(f);
            let poles: Vec<Complex64> = prototype_poles.iter().map(|p| p * wo).collect();
            (Vec::new(), poles, wo.powi(order as i32))
        }
        FilterKind::Highpass(f) => {
            let wo = warp(f);
            let poles: Vec<Complex64> = prototype_poles.iter().map(|p| wo / p).collect();
            let product: Complex64 = prototype_poles.iter().map(|p| -p).product();
            (
                vec![Complex64::new(0.0, 0.0); order],
                poles,
                (one / product).re,
            )
        }
        FilterKind::Bandpass(a, b) => {
            let (w1, w2) = (warp(a), warp(b));
            let bandwidth = w2 - w1;
            let wo = (w1 * w2).sqrt();
            let mut poles = Vec::with_capacity(2 * order);
            let lp: Vec<Complex64> = prototype_poles
                .iter()
                .map(|p| p * bandwidth / 2.0)
                .collect();
            poles.extend(lp.iter().map(|p| p + (p * p - wo * wo).sqrt()));
            poles.extend(lp.iter().map(|p| p - (p * p - wo * wo).sqrt()));
            (
                vec![Complex64::new(0.0, 0.0); order],
                poles,
                bandwidth.powi(order as i32),
            )
        }
        FilterKind::Bandstop(a, b) => {
            let (w1, w2) = (warp(a), warp(b));
            let bandwidth = w2 - w1;
            let wo = (w1 * w2).sqrt();
            let hp: Vec<Complex64> = prototype_poles
                .iter()
                .map(|p| (bandwidth / 2.0) / p)
                .collect();
            let mut poles = Vec::with_capacity(2 * order);
            poles.extend(hp.iter().map(|p| p + (p * p - wo * wo).sqrt()));
            poles.extend(hp.iter().map(|p| p - (p * p - wo * wo).sqrt()));
            let mut zeros = vec![Complex64::new(0.0, wo); order];
            zeros.extend(vec![Complex64::new(0.0, -wo); order]);
            let product: Complex64 = prototype_poles.iter().map(|p| -p).product();
            (zeros, poles, (one / product).re)
        }
    };
    let (zeros, poles, gain) = bilinear(zeros, poles, gain);
    Ok(pair_into_sections(zeros, poles, gain))
}

/// scipy.signal.bilinear_zpk with fs = 2.
fn bilinear(
    zeros: Vec<Complex64>,
    poles: Vec<Complex64>,
    gain: f64,
) -> (Vec<Complex64>, Vec<Complex64>, f64) {
    let fs2 = 4.0;
    let degree = poles.len() - zeros.len();
    let numerator: Complex64 = zeros.iter().map(|z| fs2 - z).product();
    let denominator: Complex64 = poles.iter().map(|p| fs2 - p).product();
    let mut digital_zeros: Vec<Complex64> = zeros.iter().map(|z| (fs2 + z) / (fs2 - z)).collect();
    digital_zeros.extend(std::iter::repeat_n(Complex64::new(-1.0, 0.0), degree));
    let digital_poles = poles.iter().map(|p| (fs2 + p) / (fs2 - p)).collect();
    (
        digital_zeros,
        digital_poles,
        gain * (numerator / denominator).re,
    )
}

/// Group poles into conjugate pairs (or pairs of real poles), pair each group with the nearest
/// remaining zeros, the group closest to the unit circle first, and order the sections so that
/// it comes last — the "nearest" pairing of scipy's zpk2sos. The gain goes in the first section.
fn pair_into_sections(zeros: Vec<Complex64>, poles: Vec<Complex64>, gain: f64) -> Vec<Section> {
    const TOLERANCE: f64 = 1e-9;
    let mut pole_groups: Vec<Vec<Complex64>> = Vec::new();
    let mut real_poles: Vec<Complex64> = Vec::new();
    for p in &poles {
        if p.im.abs() <= TOLERANCE * p.norm().max(1.0) {
            real_poles.push(Complex64::new(p.re, 0.0));
        } else if p.im > 0.0 {
            pole_groups.push(vec![*p, p.conj()]);
        }
    }
    real_poles.sort_by(|a, b| a.re.partial_cmp(&b.re).unwrap_or(std::cmp::Ordering::Equal));
    for chunk in real_poles.chunks(2) {
        pole_groups.push(chunk.to_vec());
    }
    let distance_to_circle = |g: &Vec<Complex64>| {
        g.iter()
            .map(|p| (1.0 - p.norm()).abs())
            .fold(f64::INFINITY, f64::min)
    };
    pole_groups.sort_by(|a, b| {
        distance_to_circle(a)
            .partial_cmp(&distance_to_circle(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut remaining: Vec<Complex64> = zeros
        .iter()
        .filter(|z| z.im >= -TOLERANCE * z.norm().max(1.0))
        .map(|z| {
            if z.im.abs() <= TOLERANCE * z.norm().max(1.0) {
                Complex64::new(z.re, 0.0)
            } else {
                *z
            }
        })
        .collect();
    let mut sections: Vec<Section> = Vec::new();
    for group in &pole_groups {
        let anchor = group[0];
        let needed = group.len();
        let mut section_zeros: Vec<Complex64> = Vec::new();
        while section_zeros.len() < needed {
            // A complex zero brings its conjugate, so it only fits an empty two-root section.
            let fits = |z: &Complex64| z.im == 0.0 || (section_zeros.is_empty() && needed == 2);
            let nearest = remaining
                .iter()
                .enumerate()
                .filter(|(_, z)| fits(z))
                .map(|(i, z)| (i, (z - anchor).norm()))
                .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal));
            let Some((index, _)) = nearest else { break };
            let z = remaining.remove(index);
            section_zeros.push(z);
            if z.im != 0.0 {
                section_zeros.push(z.conj());
            }
        }
        sections.push(section_from_roots(&section_zeros, group));
    }
    sections.reverse();
    if let Some(first) = sections.first_mut() {
        for b in first.iter_mut().take(3) {
            *b *= gain;
        }
    }
    sections
}

/// Real polynomial coefficients of up to two roots, as a section row.
fn section_from_roots(zeros: &[Complex64], poles: &[Complex64]) -> Section {
    let quadratic = |roots: &[Complex64]| -> [f64; 3] {
        match roots {
            [] => [1.0, 0.0, 0.0],
            [r] => [1.0, -r.re, 0.0],
            [r1, r2] => [1.0, -(r1 + r2).re, (r1 * r2).re],
            _ => unreachable!("a section has at most two roots"),
        }
    };
    let b = quadratic(zeros);
    let a = quadratic(poles);
    [b[0], b[1], b[2], a[0], a[1], a[2]]
}
