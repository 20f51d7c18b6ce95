//! Polynomial muscle paths fitted to a coordinate sweep (OpenSim's lengths and moment arms at
//! sampled joint angles), so that a model's geometry needs OpenSim once and myodyn thereafter.
//!
//! Each muscle's length is a polynomial of total degree ≤ d in the coordinates it crosses,
//! l(q) = Σ_k c_k Π_j q_j^{p_kj}, fitted by least squares to the sampled lengths *and* moment
//! arms (r_j = −∂l/∂q_j), each residual over its tolerance ([`LENGTH_TOLERANCE_M`],
//! [`MOMENT_ARM_TOLERANCE_M`]): a wrapping surface puts a kink in the moment arm that no
//! polynomial follows, and the length (which sets the fibre length) and the moment arm (which
//! makes the joint moment) then share the misfit in proportion to what each can bear. The fit runs in centred and scaled coordinates
//! u_j = (q_j − centre_j)/half-range_j (so that the normal equations are not built from powers
//! of 2 rad against powers of 0.1 rad) and is expanded back to monomials in q for the subject
//! file. The degree is chosen on held-out samples (every fifth): the degree, up to the maximum,
//! with the smallest held-out error, then refitted on all samples; the errors reported are the
//! held-out ones.

use crate::geometry::{least_squares, PolynomialPath};
use crate::{invalid, ModelError};

/// The length error a path may make (m): 0.1 mm, a thousandth of a typical optimal fibre length.
pub const LENGTH_TOLERANCE_M: f64 = 1e-4;
/// The moment-arm error a path may make (m): 1 mm, about 2 % of a knee extensor's moment arm.
pub const MOMENT_ARM_TOLERANCE_M: f64 = 1e-3;
/// Length rows weigh this much more than moment-arm rows.
const LENGTH_WEIGHT: f64 = MOMENT_ARM_TOLERANCE_M / LENGTH_TOLERANCE_M;

/// How well one muscle's fitted path reproduces the held-out samples.
#[derive(Debug, Clone, PartialEq)]
pub struct PathFit {
    /// The fitted path (monomials in the coordinates, rad).
    pub path: PolynomialPath,
    /// Its total degree.
    pub degree: u32,
    /// RMS and largest |error| of the length over the held-out samples (m).
    pub length_rms_m: f64,
    /// Largest |length error| over the held-out samples (m).
    pub length_max_m: f64,
    /// RMS of the moment-arm error over the held-out samples and coordinates (m).
    pub moment_arm_rms_m: f64,
    /// Largest |moment-arm error| over the held-out samples and coordinates (m).
    pub moment_arm_max_m: f64,
    /// Held-out samples.
    pub held_out: usize,
}

/// Every exponent vector of `n` coordinates with total degree ≤ `degree`, lowest first.
fn exponents(n: usize, degree: u32) -> Vec<Vec<u32>> {
    let mut out = vec![vec![0; n]];
    for total in 1..=degree {
        let mut current = vec![0u32; n];
        collect(&mut out, &mut current, 0, total);
    }
    out
}

fn collect(out: &mut Vec<Vec<u32>>, current: &mut Vec<u32>, index: usize, left: u32) {
    if index + 1 == current.len() {
        current[index] = left;
        out.push(current.clone());
        return;
    }
    for p in (0..=left).rev() {
        current[index] = p;
        collect(out, current, index + 1, left - p);
    }
}

/// Centre and half-range of each coordinate's samples.
fn scaling(q: &[&[f64]]) -> Vec<(f64, f64)> {
    q.iter()
        .map(|c| {
            let (lo, hi) = c
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(*v), h.max(*v))
                });
            ((lo + hi) / 2.0, ((hi - lo) / 2.0).max(1e-9))
        })
        .collect()
}

/// Coefficients (in u) of the degree-≤`degree` polynomial fitted to the samples `rows`.
fn fit_scaled(
    q: &[&[f64]],
    lengths: &[f64],
    arms: &[&[f64]],
    scale: &[(f64, f64)],
    terms: &[Vec<u32>],
    rows: &[usize],
) -> Option<Vec<f64>> {
    let n = q.len();
    let equations = rows.len() * (1 + n);
    let mut a = vec![0.0; equations * terms.len()];
    let mut b = vec![0.0; equations];
    let mut u = vec![0.0; n];
    for (r, &k) in rows.iter().enumerate() {
        for j in 0..n {
            u[j] = (q[j][k] - scale[j].0) / scale[j].1;
        }
        b[r * (1 + n)] = LENGTH_WEIGHT * lengths[k];
        for j in 0..n {
            b[r * (1 + n) + 1 + j] = arms[j][k];
        }
        for (t, p) in terms.iter().enumerate() {
            let column = &mut a[t * equations..(t + 1) * equations];
            column[r * (1 + n)] = LENGTH_WEIGHT * monomial(&u, p);
            for j in 0..n {
                // r_j = −∂l/∂q_j = −(∂l/∂u_j)/half-range_j.
                column[r * (1 + n) + 1 + j] = -derivative(&u, p, j) / scale[j].1;
            }
        }
    }
    least_squares(a, b, terms.len())
}

fn monomial(u: &[f64], p: &[u32]) -> f64 {
    u.iter().zip(p).map(|(x, e)| x.powi(*e as i32)).product()
}

fn derivative(u: &[f64], p: &[u32], j: usize) -> f64 {
    if p[j] == 0 {
        return 0.0;
    }
    u.iter()
        .zip(p)
        .enumerate()
        .map(|(i, (x, e))| {
            if i == j {
                *e as f64 * x.powi(*e as i32 - 1)
            } else {
                x.powi(*e as i32)
            }
        })
        .product()
}

/// The polynomial in u (coefficients over `terms`) as monomials in q: each u_j^p =
/// ((q_j − c_j)/s_j)^p expanded binomially.
fn expand(coefficients: &[f64], terms: &[Vec<u32>], scale: &[(f64, f64)]) -> Vec<(f64, Vec<u32>)> {
    let n = scale.len();
    let mut sum: std::collections::BTreeMap<Vec<u32>, f64> = Default::default();
    for (c, p) in coefficients.iter().zip(terms) {
        // Product over coordinates of Σ_k binom(p_j, k) q_j^k (−c_j)^{p_j−k} / s_j^{p_j}.
        let mut partial: Vec<(f64, Vec<u32>)> = vec![(*c, vec![0; n])];
        for j in 0..n {
            let (centre, half) = scale[j];
            let mut next = Vec::new();
            for (value, e) in &partial {
                let mut binomial = 1.0;
                for k in 0..=p[j] {
                    let factor =
                        binomial * (-centre).powi((p[j] - k) as i32) / half.powi(p[j] as i32);
                    let mut e2 = e.clone();
                    e2[j] = k;
                    next.push((value * factor, e2));
                    binomial = binomial * (p[j] - k) as f64 / (k + 1) as f64;
                }
            }
            partial = next;
        }
        for (value, e) in partial {
            *sum.entry(e).or_insert(0.0) += value;
        }
    }
    sum.into_iter()
        .filter(|(_, v)| *v != 0.0)
        .map(|(e, v)| (v, e))
        .collect()
}

/// Fit one muscle's path: `coordinates` it crosses, their samples `q[j][k]` (rad), its lengths
/// `lengths[k]` (m) and moment arms `arms[j][k]` (m, r = −∂l/∂q_j) at the samples. Degrees 1 to
/// `max_degree` are tried; `place` names the muscle in errors.
pub fn fit_path(
    coordinates: &[String],
    q: &[&[f64]],
    lengths: &[f64],
    arms: &[&[f64]],
    max_degree: u32,
    place: &str,
) -> Result<PathFit, ModelError> {
    let samples = lengths.len();
    if coordinates.is_empty() || q.len() != coordinates.len() || arms.len() != coordinates.len() {
        return Err(invalid(
            place,
            "a path needs at least one coordinate, with its samples and moment arms",
        ));
    }
    if q.iter().chain(arms).any(|c| c.len() != samples) {
        return Err(invalid(
            place,
            "every coordinate and moment arm needs one value per sample",
        ));
    }
    let scale = scaling(q);
    let held_out: Vec<usize> = (0..samples).filter(|k| k % 5 == 4).collect();
    let training: Vec<usize> = (0..samples).filter(|k| k % 5 != 4).collect();
    let errors = |coefficients: &[f64], terms: &[Vec<u32>]| -> (f64, f64, f64, f64) {
        let (mut l2, mut lmax, mut r2, mut rmax) = (0.0, 0.0f64, 0.0, 0.0f64);
        let mut u = vec![0.0; q.len()];
        for &k in &held_out {
            for j in 0..q.len() {
                u[j] = (q[j][k] - scale[j].0) / scale[j].1;
            }
            let l: f64 = coefficients
                .iter()
                .zip(terms)
                .map(|(c, p)| c * monomial(&u, p))
                .sum();
            l2 += (l - lengths[k]).powi(2);
            lmax = lmax.max((l - lengths[k]).abs());
            for j in 0..q.len() {
                let r: f64 = -coefficients
                    .iter()
                    .zip(terms)
                    .map(|(c, p)| c * derivative(&u, p, j))
                    .sum::<f64>()
                    / scale[j].1;
                r2 += (r - arms[j][k]).powi(2);
                rmax = rmax.max((r - arms[j][k]).abs());
            }
        }
        let n = held_out.len().max(1) as f64;
        (
            (l2 / n).sqrt(),
            lmax,
            (r2 / (n * q.len() as f64)).sqrt(),
            rmax,
        )
    };
    let mut best: Option<(u32, (f64, f64, f64, f64))> = None;
    for degree in 1..=max_degree {
        let terms = exponents(q.len(), degree);
        // Enough equations per coefficient to be a fit, not an interpolation.
        if 2 * terms.len() > training.len() * (1 + q.len()) {
            break;
        }
        let Some(c) = fit_scaled(q, lengths, arms, &scale, &terms, &training) else {
            break;
        };
        let e = errors(&c, &terms);
        let score = |e: &(f64, f64, f64, f64)| {
            (e.0 / LENGTH_TOLERANCE_M).powi(2) + (e.2 / MOMENT_ARM_TOLERANCE_M).powi(2)
        };
        if best.as_ref().is_none_or(|(_, b)| score(&e) < score(b)) {
            best = Some((degree, e));
        }
    }
    let Some((degree, (length_rms_m, length_max_m, moment_arm_rms_m, moment_arm_max_m))) = best
    else {
        return Err(invalid(
            place,
            format!(
                "{samples} samples are too few to fit a path in {} coordinate(s)",
                q.len()
            ),
        ));
    };
    let terms = exponents(q.len(), degree);
    let all: Vec<usize> = (0..samples).collect();
    let coefficients = fit_scaled(q, lengths, arms, &scale, &terms, &all).ok_or_else(|| {
        invalid(
            place,
            "the samples do not determine the path (a coordinate that does not vary?)",
        )
    })?;
    let path = PolynomialPath::new(
        coordinates.to_vec(),
        expand(&coefficients, &terms, &scale),
        place,
    )?;
    Ok(PathFit {
        path,
        degree,
        length_rms_m,
        length_max_m,
        moment_arm_rms_m,
        moment_arm_max_m,
        held_out: held_out.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponent_sets_have_the_binomial_count() {
        // C(n + d, d) monomials of total degree ≤ d in n variables.
        assert_eq!(exponents(1, 4).len(), 5);
        assert_eq!(exponents(2, 3).len(), 10);
        assert_eq!(exponents(4, 6).len(), 210);
        assert!(exponents(3, 2).iter().all(|p| p.iter().sum::<u32>() <= 2));
    }

    #[test]
    fn a_polynomial_path_is_recovered_exactly() {
        // l = 0.3 − 0.02·q0 + 0.01·q0·q1 + 0.004·q1³ on q0 ∈ [−2, 0], q1 ∈ [−0.5, 0.6].
        let truth = PolynomialPath::new(
            vec!["knee".into(), "ankle".into()],
            vec![
                (0.3, vec![0, 0]),
                (-0.02, vec![1, 0]),
                (0.01, vec![1, 1]),
                (0.004, vec![0, 3]),
            ],
            "truth",
        )
        .unwrap();
        let n = 200;
        let q0: Vec<f64> = (0..n)
            .map(|k| -2.0 + 2.0 * ((k * 37) % n) as f64 / n as f64)
            .collect();
        let q1: Vec<f64> = (0..n)
            .map(|k| -0.5 + 1.1 * ((k * 91) % n) as f64 / n as f64)
            .collect();
        let lengths: Vec<f64> = (0..n).map(|k| truth.length(&[q0[k], q1[k]])).collect();
        let arms: Vec<Vec<f64>> = (0..2)
            .map(|j| {
                (0..n)
                    .map(|k| truth.moment_arm(&[q0[k], q1[k]], j))
                    .collect()
            })
            .collect();
        let fit = fit_path(
            &truth.coordinates,
            &[&q0, &q1],
            &lengths,
            &[&arms[0], &arms[1]],
            5,
            "test",
        )
        .unwrap();
        assert!(
            fit.length_max_m < 1e-12 && fit.moment_arm_max_m < 1e-11,
            "{fit:?}"
        );
        // Expanded back to monomials in q, it is the same polynomial.
        for k in 0..n {
            let q = [q0[k], q1[k]];
            assert!((fit.path.length(&q) - lengths[k]).abs() < 1e-12);
            assert!((fit.path.moment_arm(&q, 1) - arms[1][k]).abs() < 1e-11);
        }
    }
}
