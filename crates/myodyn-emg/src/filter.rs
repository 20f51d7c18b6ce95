//! Applying second-order sections: causal (`scipy.signal.sosfilt`) and zero-phase
//! (`scipy.signal.sosfiltfilt` with its defaults: odd extension of the default pad length,
//! each section started from its steady state). Sections run as `biquad` transposed
//! direct-form II biquads, the same recursion as scipy's.

use crate::design::Section;
use crate::EmgError;
use biquad::{Biquad, Coefficients, DirectForm2Transposed};

fn biquads(
    sections: &[Section],
    initial_state: Option<&[[f64; 2]]>,
) -> Vec<DirectForm2Transposed<f64>> {
    sections
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut q = DirectForm2Transposed::<f64>::new(Coefficients {
                a1: s[4] / s[3],
                a2: s[5] / s[3],
                b0: s[0] / s[3],
                b1: s[1] / s[3],
                b2: s[2] / s[3],
            });
            if let Some(state) = initial_state {
                q.s1 = state[i][0];
                q.s2 = state[i][1];
            }
            q
        })
        .collect()
}

fn run_cascade(filters: &mut [DirectForm2Transposed<f64>], data: &mut [f64]) {
    for x in data.iter_mut() {
        let mut v = *x;
        for f in filters.iter_mut() {
            v = f.run(v);
        }
        *x = v;
    }
}

/// Causal filtering from rest, as `scipy.signal.sosfilt(sos, x)`.
pub fn sosfilt(sections: &[Section], signal: &[f64]) -> Vec<f64> {
    let mut out = signal.to_vec();
    run_cascade(&mut biquads(sections, None), &mut out);
    out
}

/// Steady-state initial conditions for a unit step, as `scipy.signal.sosfilt_zi`.
pub fn sosfilt_zi(sections: &[Section]) -> Vec<[f64; 2]> {
    let mut scale = 1.0;
    sections
        .iter()
        .map(|s| {
            let (b0, b1, b2) = (s[0] / s[3], s[1] / s[3], s[2] / s[3]);
            let (a1, a2) = (s[4] / s[3], s[5] / s[3]);
            // lfilter_zi for a biquad: solve (I − Aᵀ) z = b[1:] − a[1:]·b0.
            let r0 = b1 - a1 * b0;
            let r1 = b2 - a2 * b0;
            let z0 = (r0 + r1) / (1.0 + a1 + a2);
            let z1 = r1 - a2 * z0;
            let state = [scale * z0, scale * z1];
            scale *= (b0 + b1 + b2) / (1.0 + a1 + a2);
            state
        })
        .collect()
}

/// scipy's default pad length for `sosfiltfilt`.
pub fn default_pad_length(sections: &[Section]) -> usize {
    let zero_b2 = sections.iter().filter(|s| s[2] == 0.0).count();
    let zero_a2 = sections.iter().filter(|s| s[5] == 0.0).count();
    let taps = 2 * sections.len() + 1 - zero_b2.min(zero_a2);
    3 * taps
}

/// Zero-phase forward–backward filtering, as `scipy.signal.sosfiltfilt(sos, x)`.
pub fn sosfiltfilt(sections: &[Section], signal: &[f64]) -> Result<Vec<f64>, EmgError> {
    let pad = default_pad_length(sections);
    let n = signal.len();
    if n <= pad {
        return Err(EmgError::TooShort {
            samples: n,
            needed: pad + 1,
        });
    }
    // Odd extension: 2·x[0] − x[pad..0], the signal, 2·x[n−1] − x[n−2..n−2−pad].
    let mut extended = Vec::with_capacity(n + 2 * pad);
    extended.extend((1..=pad).rev().map(|i| 2.0 * signal[0] - signal[i]));
    extended.extend_from_slice(signal);
    extended.extend((1..=pad).map(|i| 2.0 * signal[n - 1] - signal[n - 1 - i]));

    let zi = sosfilt_zi(sections);
    let scaled = |x0: f64| -> Vec<[f64; 2]> { zi.iter().map(|z| [z[0] * x0, z[1] * x0]).collect() };
    let x0 = extended[0];
    run_cascade(&mut biquads(sections, Some(&scaled(x0))), &mut extended);
    extended.reverse();
    let y0 = extended[0];
    run_cascade(&mut biquads(sections, Some(&scaled(y0))), &mut extended);
    extended.reverse();
    Ok(extended[pad..pad + n].to_vec())
}
