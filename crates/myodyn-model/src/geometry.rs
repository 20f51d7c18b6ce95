//! Per-trial musculoskeletal geometry: muscle-tendon lengths (m), lengthening speeds (m/s) and
//! moment arms (m) per degree of freedom, on one clock. From OpenSim MuscleAnalysis-style tables
//! (assembled by the pipeline) or from polynomial paths in the joint angles.

use crate::{invalid, ModelError};

/// One trial on its kinematics clock: every muscle's geometry and the inverse-dynamics
/// moments it is compared with. Rows are frames of `times`; muscles are in subject order.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialData {
    /// The frames' times (s).
    pub times: Vec<f64>,
    /// Muscle-tendon lengths (m), `lengths[muscle][frame]`.
    pub lengths: Vec<Vec<f64>>,
    /// Muscle-tendon lengthening speeds (m/s), `velocities[muscle][frame]`.
    pub velocities: Vec<Vec<f64>>,
    /// Moment arms (m), `moment_arms[dof][muscle][frame]`.
    pub moment_arms: Vec<Vec<Vec<f64>>>,
    /// Inverse-dynamics moments (N·m), `inverse_dynamics[dof][frame]`.
    pub inverse_dynamics: Vec<Vec<f64>>,
    /// The degrees of freedom compared, in the order of `moment_arms` and `inverse_dynamics`.
    pub dofs: Vec<String>,
    /// ∂r/∂q of each moment arm about its own degree of freedom, for the joint stiffness.
    pub moment_arm_slopes: MomentArmSlopes,
}

/// ∂r_ij/∂q_j (m/rad): how each moment arm changes with its own joint angle, per
/// `[dof][muscle][frame]`. The joint stiffness needs it (K_j = Σ r_ij²·k_i − F_i·∂r_ij/∂q_j).
#[derive(Debug, Clone, PartialEq)]
pub enum MomentArmSlopes {
    /// −∂²l_MT/∂q_j² of the subject's polynomial paths (exact).
    Paths(Vec<Vec<Vec<f64>>>),
    /// Derivatives of polynomials fitted by least squares to the moment-arm tables against the
    /// trial's joint angles (see [`fitted_moment_arm_slopes`]), with the worst fit's R², muscle
    /// and dof.
    Fitted {
        /// The slopes.
        slopes: Vec<Vec<Vec<f64>>>,
        /// (R², muscle index, dof index) of the worst fit.
        worst_fit: Option<(f64, usize, usize)>,
        /// Dofs whose angle hardly moves in the trial, so that no slope about them can be
        /// fitted: their slopes are 0 (the F·∂r/∂q term left out for them).
        still: Vec<usize>,
    },
    /// Not available (the reason); the joint stiffness then leaves out the F·∂r/∂q term.
    Unavailable(String),
}

impl MomentArmSlopes {
    /// The slopes, when there are any.
    pub fn values(&self) -> Option<&Vec<Vec<Vec<f64>>>> {
        match self {
            MomentArmSlopes::Paths(v) => Some(v),
            MomentArmSlopes::Fitted { slopes, .. } => Some(slopes),
            MomentArmSlopes::Unavailable(_) => None,
        }
    }
}

/// The most frames a moment-arm fit uses (spread evenly over a longer trial): 40 s at 100 Hz,
/// more than enough for a smooth function of up to three angles.
pub const MAX_FIT_FRAMES: usize = 4000;

/// Least squares min ‖A·x − b‖ by Householder QR, A stored by columns (`columns` of
/// `b.len()` rows each, so that every inner loop runs down a contiguous column); `None` when A
/// is rank-deficient to working precision.
pub(crate) fn least_squares(mut a: Vec<f64>, mut b: Vec<f64>, columns: usize) -> Option<Vec<f64>> {
    let rows = b.len();
    let mut diagonal = vec![0.0; columns];
    let largest = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..columns {
        let (done, rest) = a.split_at_mut((k + 1) * rows);
        let v = &mut done[k * rows + k..(k + 1) * rows];
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm <= 1e-12 * largest * (rows as f64).sqrt() {
            return None;
        }
        let alpha = if v[0] > 0.0 { -norm } else { norm };
        // v = the column below the diagonal − alpha·e_k, kept in place.
        v[0] -= alpha;
        let v_norm2: f64 = v.iter().map(|x| x * x).sum();
        for c in 0..columns - k - 1 {
            let column = &mut rest[c * rows + k..(c + 1) * rows];
            let dot: f64 = v.iter().zip(column.iter()).map(|(x, y)| x * y).sum();
            let f = 2.0 * dot / v_norm2;
            column
                .iter_mut()
                .zip(v.iter())
                .for_each(|(y, x)| *y -= f * x);
        }
        let tail = &mut b[k..];
        let dot: f64 = v.iter().zip(tail.iter()).map(|(x, y)| x * y).sum();
        let f = 2.0 * dot / v_norm2;
        tail.iter_mut().zip(v.iter()).for_each(|(y, x)| *y -= f * x);
        diagonal[k] = alpha;
    }
    let mut x = vec![0.0; columns];
    for k in (0..columns).rev() {
        let tail: f64 = (k + 1..columns).map(|c| a[c * rows + k] * x[c]).sum();
        x[k] = (b[k] - tail) / diagonal[k];
    }
    Some(x)
}

/// ∂r/∂q_j per frame of a moment arm `arm` (m, per frame) that depends on the joint angles
/// `angles` (rad, one slice per angle, per frame; `j` indexes the one differentiated).
///
/// The arm is fitted by least squares as a sum of one cubic regression spline per angle (knots
/// evenly spaced over the angle's range, one per ten frames, 4 to 16 of them, so that a wrapping
/// surface's kink is followed closely) plus a bilinear term for every pair of angles, angles
/// centred and scaled to [−1, 1]; the slope is that fit's derivative. A long trial is fitted on
/// [`MAX_FIT_FRAMES`] frames spread evenly over it and differentiated at every frame. Returns
/// the slopes and the fit's R² over every frame (1 for a constant arm); `None` with too few
/// frames, an angle that does not move, or angles that move together so that their shares
/// cannot be told apart.
pub fn fitted_moment_arm_slopes(
    angles: &[&[f64]],
    arm: &[f64],
    j: usize,
) -> Option<(Vec<f64>, f64)> {
    let all_frames = arm.len();
    let stride = all_frames.div_ceil(MAX_FIT_FRAMES).max(1);
    let fitted: Vec<usize> = (0..all_frames).step_by(stride).collect();
    let frames = fitted.len();
    if angles.is_empty() || j >= angles.len() || angles.iter().any(|a| a.len() != all_frames) {
        return None;
    }
    let knots_per_angle = (frames / 10).clamp(4, 16);
    let knots: Vec<f64> = (1..=knots_per_angle)
        .map(|k| -1.0 + 2.0 * k as f64 / (knots_per_angle + 1) as f64)
        .collect();
    let per_angle = 3 + knots.len();
    let pairs = angles.len() * (angles.len() - 1) / 2;
    let columns = 1 + angles.len() * per_angle + pairs;
    if frames < 3 * columns {
        return None;
    }
    let (centre, half): (Vec<f64>, Vec<f64>) = angles
        .iter()
        .map(|a| {
            let low = a.iter().copied().fold(f64::MAX, f64::min);
            let high = a.iter().copied().fold(f64::MIN, f64::max);
            (0.5 * (low + high), 0.5 * (high - low))
        })
        .unzip();
    if half.iter().any(|h| h.is_nan() || *h <= 1e-9) {
        return None;
    }
    let x = |k: usize, f: usize| (angles[k][f] - centre[k]) / half[k];
    let basis = |f: usize, row: &mut Vec<f64>| {
        row.clear();
        row.push(1.0);
        for k in 0..angles.len() {
            let v = x(k, f);
            row.extend([v, v * v, v * v * v]);
            row.extend(knots.iter().map(|t| (v - t).max(0.0).powi(3)));
        }
        for a in 0..angles.len() {
            for b in a + 1..angles.len() {
                row.push(x(a, f) * x(b, f));
            }
        }
    };
    let mut design = vec![0.0; frames * columns];
    let mut row = Vec::with_capacity(columns);
    for (k, &f) in fitted.iter().enumerate() {
        basis(f, &mut row);
        for (c, value) in row.iter().enumerate() {
            design[c * frames + k] = *value;
        }
    }
    let targets: Vec<f64> = fitted.iter().map(|&f| arm[f]).collect();
    let coefficients = least_squares(design, targets, columns)?;
    let mean = arm.iter().sum::<f64>() / all_frames as f64;
    let (mut residual, mut total) = (0.0, 0.0);
    for (f, value) in arm.iter().enumerate() {
        basis(f, &mut row);
        let fit: f64 = row.iter().zip(&coefficients).map(|(b, c)| b * c).sum();
        residual += (value - fit).powi(2);
        total += (value - mean).powi(2);
    }
    let r_squared = if total > 0.0 {
        1.0 - residual / total
    } else {
        1.0
    };
    let own = &coefficients[1 + j * per_angle..1 + (j + 1) * per_angle];
    let slopes = (0..all_frames)
        .map(|f| {
            let v = x(j, f);
            let mut d = own[0] + 2.0 * own[1] * v + 3.0 * own[2] * v * v;
            for (t, c) in knots.iter().zip(&own[3..]) {
                d += 3.0 * c * (v - t).max(0.0).powi(2);
            }
            // Bilinear terms in pair order (a < b).
            let mut index = 1 + angles.len() * per_angle;
            for a in 0..angles.len() {
                for b in a + 1..angles.len() {
                    if a == j {
                        d += coefficients[index] * x(b, f);
                    } else if b == j {
                        d += coefficients[index] * x(a, f);
                    }
                    index += 1;
                }
            }
            d / half[j]
        })
        .collect();
    Some((slopes, r_squared))
}

/// How one muscle's moment-arm tables agree in sign with its lengthening speed. A muscle
/// lengthens at l̇ = −Σ_j r_j q̇_j over the dofs it crosses (r = −∂l/∂q, OpenSim's convention),
/// so the least-squares fit l̇ ≈ Σ_j β_j (−r_j q̇_j) over the frames gives β_j = 1 when every dof
/// it crosses is among `arms` (nearer 0 where an uncompared one moves too), and −1 for a
/// moment arm of the opposite sign. Returns per dof (β_j, the term's share ‖r_j q̇_j‖ / ‖l̇‖),
/// or `None` when a term is zero throughout or the terms move together.
pub fn moment_arm_sign_fit(
    speed: &[f64],
    arms: &[&[f64]],
    angle_rates: &[&[f64]],
) -> Option<Vec<(f64, f64)>> {
    let frames = speed.len();
    let columns = arms.len();
    if columns == 0
        || angle_rates.len() != columns
        || arms.iter().chain(angle_rates).any(|c| c.len() != frames)
        || frames < 3 * columns
    {
        return None;
    }
    let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>().sqrt();
    let speed_norm = norm(&mut speed.iter().copied());
    if !(speed_norm > 0.0 && speed_norm.is_finite()) {
        return None;
    }
    let mut design = vec![0.0; frames * columns];
    let mut shares = Vec::with_capacity(columns);
    for j in 0..columns {
        for f in 0..frames {
            design[j * frames + f] = -arms[j][f] * angle_rates[j][f];
        }
        let term = norm(&mut design[j * frames..(j + 1) * frames].iter().copied());
        if !(term > 0.0 && term.is_finite()) {
            return None;
        }
        shares.push(term / speed_norm);
    }
    let coefficients = least_squares(design, speed.to_vec(), columns)?;
    Some(coefficients.into_iter().zip(shares).collect())
}

/// Derivative of uniformly or non-uniformly sampled data by second-order central differences
/// (one-sided at the ends), as `numpy.gradient(y, t)`.
pub fn gradient(time: &[f64], values: &[f64]) -> Vec<f64> {
    let n = values.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let mut out = vec![0.0; n];
    out[0] = (values[1] - values[0]) / (time[1] - time[0]);
    out[n - 1] = (values[n - 1] - values[n - 2]) / (time[n - 1] - time[n - 2]);
    for i in 1..n - 1 {
        let h0 = time[i] - time[i - 1];
        let h1 = time[i + 1] - time[i];
        // numpy.gradient's weights, in its order of operations: no step is squared, so a
        // clock with a huge step (1e308 s in a corrupted file) gives no inf/inf = NaN.
        let before = -h1 / (h0 * (h0 + h1));
        let here = (h1 - h0) / (h0 * h1);
        let after = h0 / (h1 * (h0 + h1));
        out[i] = before * values[i - 1] + here * values[i] + after * values[i + 1];
    }
    out
}

/// A muscle-tendon length as a polynomial in joint angles (rad):
/// l_MT(q) = Σ_k c_k · Π_j q_j^{p_kj}; moment arms r_j = −∂l_MT/∂q_j, consistent by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct PolynomialPath {
    /// The joint angles q_j it depends on (rad).
    pub coordinates: Vec<String>,
    /// (coefficient c_k, exponents p_kj per coordinate)
    pub terms: Vec<(f64, Vec<u32>)>,
}

impl PolynomialPath {
    /// A path; `place` names it in errors (exponents per coordinate, at least one term).
    pub fn new(
        coordinates: Vec<String>,
        terms: Vec<(f64, Vec<u32>)>,
        place: &str,
    ) -> Result<Self, ModelError> {
        if coordinates.is_empty() || terms.is_empty() {
            return Err(invalid(
                place,
                "a polynomial path needs coordinates and at least one term",
            ));
        }
        for (c, p) in &terms {
            if p.len() != coordinates.len() || !c.is_finite() {
                return Err(invalid(
                    place,
                    format!(
                        "each term is [coefficient, one exponent per coordinate ({})]",
                        coordinates.join(", ")
                    ),
                ));
            }
        }
        Ok(PolynomialPath { coordinates, terms })
    }

    /// Muscle-tendon length at joint angles `q` (same order as `coordinates`).
    pub fn length(&self, q: &[f64]) -> f64 {
        self.terms
            .iter()
            .map(|(c, p)| {
                c * p
                    .iter()
                    .zip(q)
                    .map(|(&e, &x)| x.powi(e as i32))
                    .product::<f64>()
            })
            .sum()
    }

    /// ∂ⁿl_MT/∂q_jⁿ for n = `order` (1 or 2).
    fn derivative(&self, q: &[f64], j: usize, order: u32) -> f64 {
        self.terms
            .iter()
            .filter(|(_, p)| p[j] >= order)
            .map(|(c, p)| {
                c * p
                    .iter()
                    .zip(q)
                    .enumerate()
                    .map(|(k, (&e, &x))| {
                        if k == j {
                            // e·(e−1)·…·(e−order+1) · x^(e−order)
                            let falling: u32 = (0..order).map(|d| e - d).product();
                            falling as f64 * x.powi((e - order) as i32)
                        } else {
                            x.powi(e as i32)
                        }
                    })
                    .product::<f64>()
            })
            .sum::<f64>()
    }

    /// ∂r_j/∂q_j = −∂²l_MT/∂q_j² (m/rad): how the moment arm about coordinate `j` changes with it.
    pub fn moment_arm_slope(&self, q: &[f64], j: usize) -> f64 {
        -self.derivative(q, j, 2)
    }

    /// Moment arm about coordinate `j`: −∂l_MT/∂q_j.
    pub fn moment_arm(&self, q: &[f64], j: usize) -> f64 {
        -self.derivative(q, j, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_is_exact_for_quadratics_on_uneven_clocks() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.5];
        let y: Vec<f64> = t.iter().map(|x| 3.0 * x * x - x + 2.0).collect();
        let d = gradient(&t, &y);
        for i in 1..4 {
            assert!((d[i] - (6.0 * t[i] - 1.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn moment_arms_of_a_two_joint_path_fit_its_speed_with_coefficients_of_one() {
        // l = 0.3 − ∫ r1 dq1 − ∫ r2 dq2 with arms that change with their angles: the speed is
        // −r1 q̇1 − r2 q̇2 exactly, so β = (1, 1); a negated second table gives β2 = −1.
        let times: Vec<f64> = (0..400).map(|k| k as f64 * 0.005).collect();
        let q1: Vec<f64> = times.iter().map(|t| (2.0 * t).sin()).collect();
        let q2: Vec<f64> = times.iter().map(|t| 0.5 * (3.0 * t).cos()).collect();
        let r1: Vec<f64> = q1.iter().map(|q| 0.04 + 0.01 * q).collect();
        let r2: Vec<f64> = q2.iter().map(|q| -0.02 + 0.005 * q * q).collect();
        let rate1: Vec<f64> = times.iter().map(|t| 2.0 * (2.0 * t).cos()).collect();
        let rate2: Vec<f64> = times.iter().map(|t| -1.5 * (3.0 * t).sin()).collect();
        let speed: Vec<f64> = (0..times.len())
            .map(|f| -r1[f] * rate1[f] - r2[f] * rate2[f])
            .collect();
        let fit = moment_arm_sign_fit(&speed, &[&r1, &r2], &[&rate1, &rate2]).unwrap();
        for (beta, share) in &fit {
            assert!((beta - 1.0).abs() < 1e-12 && *share > 0.1, "{fit:?}");
        }
        let negated: Vec<f64> = r2.iter().map(|r| -r).collect();
        let fit = moment_arm_sign_fit(&speed, &[&r1, &negated], &[&rate1, &rate2]).unwrap();
        assert!((fit[0].0 - 1.0).abs() < 1e-12 && (fit[1].0 + 1.0).abs() < 1e-12);
        // A term that is zero throughout cannot be judged.
        let zero = vec![0.0; times.len()];
        assert!(moment_arm_sign_fit(&speed, &[&r1, &zero], &[&rate1, &rate2]).is_none());
    }

    #[test]
    fn gradient_takes_a_huge_step_without_nan() {
        // No step is squared (numpy's weights): 1e308 s gives finite slopes, not inf/inf.
        let d = gradient(&[0.0, 0.01, 0.02, 1e308], &[1.0, 2.0, 4.0, 5.0]);
        assert!(d.iter().all(|v| v.is_finite()), "{d:?}");
        assert!((d[2] - 200.0).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn polynomial_moment_arm_is_minus_the_derivative() {
        let p = PolynomialPath::new(
            vec!["elbow".into(), "shoulder".into()],
            vec![
                (0.3, vec![0, 0]),
                (-0.02, vec![1, 0]),
                (0.004, vec![2, 1]),
                (0.001, vec![0, 3]),
            ],
            "test",
        )
        .unwrap();
        let q = [0.7, -0.3];
        for j in 0..2 {
            let h = 1e-6;
            let mut up = q;
            up[j] += h;
            let mut down = q;
            down[j] -= h;
            let numeric = -(p.length(&up) - p.length(&down)) / (2.0 * h);
            assert!((p.moment_arm(&q, j) - numeric).abs() < 1e-9);
            let slope = (p.moment_arm(&up, j) - p.moment_arm(&down, j)) / (2.0 * h);
            assert!((p.moment_arm_slope(&q, j) - slope).abs() < 1e-8);
        }
    }

    #[test]
    fn a_fitted_moment_arm_has_the_slope_of_the_function_it_samples() {
        // r(q₁, q₂) = 0.04 + 0.01·q₁ − 0.006·q₁² + 0.002·q₁·q₂ + 0.001·q₂³ on a Lissajous path:
        // inside the fitted family, so recovered to rounding.
        let frames = 400;
        let q1: Vec<f64> = (0..frames)
            .map(|f| 1.2 * (0.031 * f as f64).sin())
            .collect();
        let q2: Vec<f64> = (0..frames)
            .map(|f| 0.5 + 0.7 * (0.017 * f as f64).cos())
            .collect();
        let arm: Vec<f64> = (0..frames)
            .map(|f| {
                let (a, b) = (q1[f], q2[f]);
                0.04 + 0.01 * a - 0.006 * a * a + 0.002 * a * b + 0.001 * b.powi(3)
            })
            .collect();
        let (slopes, r_squared) = fitted_moment_arm_slopes(&[&q1, &q2], &arm, 0).unwrap();
        assert!((r_squared - 1.0).abs() < 1e-10);
        for f in 0..frames {
            let exact = 0.01 - 0.012 * q1[f] + 0.002 * q2[f];
            assert!(
                (slopes[f] - exact).abs() < 1e-10,
                "{f}: {} vs {exact}",
                slopes[f]
            );
        }
        let (slopes, _) = fitted_moment_arm_slopes(&[&q1, &q2], &arm, 1).unwrap();
        for f in 0..frames {
            let exact = 0.002 * q1[f] + 0.003 * q2[f] * q2[f];
            assert!((slopes[f] - exact).abs() < 1e-10);
        }
        // A joint that does not move has no slope to fit; two that move in lockstep cannot share
        // one fit.
        let still = vec![0.3; frames];
        assert!(fitted_moment_arm_slopes(&[&still], &arm, 0).is_none());
        let twice: Vec<f64> = q1.iter().map(|q| 2.0 * q).collect();
        assert!(fitted_moment_arm_slopes(&[&q1, &twice], &arm, 0).is_none());
        // A long trial is fitted on a subset of its frames and differentiated at all of them.
        let long = 3 * MAX_FIT_FRAMES + 7;
        let q: Vec<f64> = (0..long).map(|f| 1.1 * (0.0021 * f as f64).sin()).collect();
        let r: Vec<f64> = q
            .iter()
            .map(|a| 0.03 + 0.004 * a - 0.002 * a.powi(3))
            .collect();
        let (slopes, _) = fitted_moment_arm_slopes(&[&q], &r, 0).unwrap();
        assert_eq!(slopes.len(), long);
        for (f, a) in q.iter().enumerate() {
            assert!((slopes[f] - (0.004 - 0.006 * a * a)).abs() < 1e-10);
        }
    }
}
