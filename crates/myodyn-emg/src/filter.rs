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

/// Channels filtered side by side: the IIR recursion is serial along time, so independent
/// channels interleaved in one loop keep the floating-point units busy (and vectorise).
pub const LANES: usize = 4;

/// Samples of up to [`LANES`] channels side by side: `data[i][lane]`.
pub type Interleaved = Vec<[f64; LANES]>;

/// Interleave up to [`LANES`] equal-length signals, subtracting `offsets[lane]` from each
/// (unused lanes are zero).
pub fn interleave(signals: &[&[f64]], offsets: &[f64]) -> Interleaved {
    let mut data = Vec::new();
    interleave_into(signals, offsets, &mut data);
    data
}

/// [`interleave`] into a buffer that is reused.
pub fn interleave_into(signals: &[&[f64]], offsets: &[f64], data: &mut Interleaved) {
    assert!(signals.len() <= LANES && !signals.is_empty());
    let n = signals[0].len();
    assert!(
        signals.iter().all(|s| s.len() == n),
        "lanes must have equal length"
    );
    let offset = |lane: usize| offsets.get(lane).copied().unwrap_or(0.0);
    data.clear();
    data.extend((0..n).map(|i| {
        std::array::from_fn(|lane| match signals.get(lane) {
            Some(s) => s[i] - offset(lane),
            None => 0.0,
        })
    }));
}

/// One lane of an interleaved buffer as a signal.
pub fn lane(data: &[[f64; LANES]], lane: usize) -> Vec<f64> {
    data.iter().map(|v| v[lane]).collect()
}

/// [`sosfiltfilt`] of up to [`LANES`] signals of equal length at once. The arithmetic is the
/// same, in the same order, as the single-signal path, so the results are identical.
pub fn sosfiltfilt_lanes(
    sections: &[Section],
    signals: &[&[f64]],
) -> Result<Vec<Vec<f64>>, EmgError> {
    let mut data = interleave(signals, &[]);
    let mut scratch = Vec::new();
    sosfiltfilt_interleaved(sections, &mut data, &mut scratch)?;
    Ok((0..signals.len()).map(|l| lane(&data, l)).collect())
}

/// Zero-phase filtering of an interleaved buffer in place, as `sosfiltfilt` per lane;
/// `scratch` is reused between calls to avoid allocating the padded copy each time.
pub fn sosfiltfilt_interleaved(
    sections: &[Section],
    data: &mut [[f64; LANES]],
    scratch: &mut Interleaved,
) -> Result<(), EmgError> {
    let n = data.len();
    let pad = default_pad_length(sections);
    if n <= pad {
        return Err(EmgError::TooShort {
            samples: n,
            needed: pad + 1,
        });
    }
    let total = n + 2 * pad;
    scratch.clear();
    scratch.reserve(total);
    let (first, last) = (data[0], data[n - 1]);
    let odd = |edge: [f64; LANES], v: [f64; LANES]| -> [f64; LANES] {
        std::array::from_fn(|l| 2.0 * edge[l] - v[l])
    };
    scratch.extend((1..=pad).rev().map(|i| odd(first, data[i])));
    scratch.extend_from_slice(data);
    scratch.extend((1..=pad).map(|i| odd(last, data[n - 1 - i])));
    filter_padded(sections, scratch, pad);
    data.copy_from_slice(&scratch[pad..pad + n]);
    Ok(())
}

/// Forward and then backward through the cascade, in place over the padded buffer, each pass
/// started from scipy's steady state for its first sample; the backward pass stops at the
/// first kept sample (index `pad`): the left pad's backward values are thrown away anyway.
fn filter_padded(sections: &[Section], padded: &mut [[f64; LANES]], pad: usize) {
    let (coefficients, initial) = cascade(sections);
    let in_place = |v: &&mut [f64; LANES]| **v;
    let store = |v: &mut [f64; LANES], y: [f64; LANES]| *v = y;
    let forward_start = initial(&padded[0]);
    run_lanes(
        &coefficients,
        forward_start,
        padded.iter_mut(),
        in_place,
        store,
    );
    let backward_start = initial(&padded[padded.len() - 1]);
    run_lanes(
        &coefficients,
        backward_start,
        padded[pad..].iter_mut().rev(),
        in_place,
        store,
    );
}

/// The sections' coefficients over a0, and the cascade's initial state for a first sample
/// (scipy's `sosfilt_zi` scaled by it), shared by the interleaved paths.
#[allow(clippy::type_complexity)]
fn cascade(
    sections: &[Section],
) -> (
    Vec<[f64; 5]>,
    impl Fn(&[f64; LANES]) -> Vec<[[f64; LANES]; 2]>,
) {
    let zi = sosfilt_zi(sections);
    let coefficients = sections
        .iter()
        .map(|s| {
            [
                s[0] / s[3],
                s[1] / s[3],
                s[2] / s[3],
                s[4] / s[3],
                s[5] / s[3],
            ]
        })
        .collect();
    let initial = move |x0: &[f64; LANES]| -> Vec<[[f64; LANES]; 2]> {
        zi.iter()
            .map(|z| {
                [
                    std::array::from_fn(|l| z[0] * x0[l]),
                    std::array::from_fn(|l| z[1] * x0[l]),
                ]
            })
            .collect()
    };
    (coefficients, initial)
}

/// [`sosfiltfilt_interleaved`] of up to [`LANES`] signals, each minus `offsets[lane]`, read
/// straight from the signals into the padded buffer `scratch`; returns the filtered samples
/// (the kept part of `scratch`) — the same arithmetic in the same order as interleaving and
/// filtering one after the other, so the same numbers bit for bit, with fewer passes over
/// memory: no separate interleaved copy, and the backward pass stops at the first kept sample
/// (the left pad's backward values are thrown away anyway).
pub fn sosfiltfilt_signals<'s>(
    sections: &[Section],
    signals: &[&[f64]],
    offsets: &[f64],
    scratch: &'s mut Interleaved,
) -> Result<&'s [[f64; LANES]], EmgError> {
    assert!(signals.len() <= LANES && !signals.is_empty());
    let n = signals[0].len();
    assert!(
        signals.iter().all(|s| s.len() == n),
        "lanes must have equal length"
    );
    let pad = default_pad_length(sections);
    if n <= pad {
        return Err(EmgError::TooShort {
            samples: n,
            needed: pad + 1,
        });
    }
    let offset = |lane: usize| offsets.get(lane).copied().unwrap_or(0.0);
    let at = |i: usize| -> [f64; LANES] {
        std::array::from_fn(|lane| match signals.get(lane) {
            Some(s) => s[i] - offset(lane),
            None => 0.0,
        })
    };
    let (first, last) = (at(0), at(n - 1));
    let odd = |edge: [f64; LANES], v: [f64; LANES]| -> [f64; LANES] {
        std::array::from_fn(|l| 2.0 * edge[l] - v[l])
    };
    let total = n + 2 * pad;
    // The padded signal in simple loops (chained iterators would cost a branch per sample).
    scratch.clear();
    scratch.reserve(total);
    for i in (1..=pad).rev() {
        scratch.push(odd(first, at(i)));
    }
    match signals.len() {
        LANES => {
            let offsets: [f64; LANES] = std::array::from_fn(offset);
            // Sample i of every lane at once: the index is shared by the four signals.
            #[allow(clippy::needless_range_loop)]
            for i in 0..n {
                scratch.push(std::array::from_fn(|l| signals[l][i] - offsets[l]));
            }
        }
        _ => scratch.extend((0..n).map(at)),
    }
    for i in 1..=pad {
        scratch.push(odd(last, at(n - 1 - i)));
    }
    filter_padded(sections, scratch, pad);
    Ok(&scratch[pad..pad + n])
}

/// The cascade over interleaved samples: each item's samples (`read`) through every section,
/// the result handed to `write` with the item. Common section counts get a fixed-size state
/// array so that the whole state lives in registers.
fn run_lanes<T>(
    coefficients: &[[f64; 5]],
    state: Vec<[[f64; LANES]; 2]>,
    items: impl Iterator<Item = T>,
    read: impl Fn(&T) -> [f64; LANES],
    mut write: impl FnMut(T, [f64; LANES]),
) {
    fn fixed<T, const S: usize>(
        coefficients: &[[f64; 5]],
        state: Vec<[[f64; LANES]; 2]>,
        items: impl Iterator<Item = T>,
        read: impl Fn(&T) -> [f64; LANES],
        mut write: impl FnMut(T, [f64; LANES]),
    ) {
        let c: [[f64; 5]; S] = coefficients.try_into().expect("S sections");
        let mut s: [[[f64; LANES]; 2]; S] = state.try_into().expect("S sections");
        for item in items {
            let mut v = read(&item);
            for k in 0..S {
                section_step(&c[k], &mut s[k], &mut v);
            }
            write(item, v);
        }
    }
    match coefficients.len() {
        1 => fixed::<T, 1>(coefficients, state, items, read, write),
        2 => fixed::<T, 2>(coefficients, state, items, read, write),
        3 => fixed::<T, 3>(coefficients, state, items, read, write),
        4 => fixed::<T, 4>(coefficients, state, items, read, write),
        5 => fixed::<T, 5>(coefficients, state, items, read, write),
        6 => fixed::<T, 6>(coefficients, state, items, read, write),
        _ => {
            let mut s = state;
            for item in items {
                let mut v = read(&item);
                for (k, c) in coefficients.iter().enumerate() {
                    section_step(c, &mut s[k], &mut v);
                }
                write(item, v);
            }
        }
    }
}

/// One biquad section on every lane, transposed direct form II as `biquad` and scipy compute it.
#[inline(always)]
fn section_step(c: &[f64; 5], s: &mut [[f64; LANES]; 2], v: &mut [f64; LANES]) {
    let [b0, b1, b2, a1, a2] = *c;
    for lane in 0..LANES {
        let x = v[lane];
        let out = s[0][lane] + b0 * x;
        s[0][lane] = s[1][lane] + b1 * x - a1 * out;
        s[1][lane] = b2 * x - a2 * out;
        v[lane] = out;
    }
}
