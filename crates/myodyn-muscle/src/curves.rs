//! Normalised muscle curves: active and passive force–length, force–velocity and tendon
//! force–length, in five families (REFERENCES §3; Millard's in [`crate::bezier`]). Lengths are normalised by the optimal fibre
//! length (l̃) or the tendon slack length; velocities by v_max·l_opt, lengthening positive.

pub use crate::bezier::{MillardCurves, MillardInUse, MillardShape, SegmentedCurve};
use std::f64::consts::E;

/// Vilimek (2007): parabolic active curve, exponential passive curve, Hill concentric and
/// (ours) hyperbolic eccentric force–velocity. No tendon curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VilimekCurves {
    /// Half-width of the parabolic active curve (f_L = 0 beyond 1 ± w).
    pub active_half_width: f64,
    /// Hill's a/F_max (concentric curvature).
    pub hill_curvature: f64,
    /// Eccentric plateau f_ecc.
    pub eccentric_plateau: f64,
    /// Eccentric curvature k_e.
    pub eccentric_curvature: f64,
}

impl Default for VilimekCurves {
    fn default() -> Self {
        VilimekCurves {
            active_half_width: 0.5,
            hill_curvature: 0.25,
            eccentric_plateau: 1.8,
            eccentric_curvature: 0.08,
        }
    }
}

/// OpenSim Thelen2003Muscle (property names as in OpenSim).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThelenCurves {
    /// Tendon strain at one maximum isometric force (e0_T).
    pub fmax_tendon_strain: f64,
    /// Passive fibre strain at one maximum isometric force (e0).
    pub fmax_muscle_strain: f64,
    /// Width γ of the Gaussian active curve.
    pub kshape_active: f64,
    /// Exponential shape k_PE of the passive curve.
    pub kshape_passive: f64,
    /// Force–velocity shape A_f.
    pub af: f64,
    /// Maximum normalised eccentric force F_len.
    pub flen: f64,
    /// Fraction of F_len past which the force–velocity curve is extrapolated linearly.
    pub fv_linear_extrap_threshold: f64,
}

impl ThelenCurves {
    /// The active curve's exponent at l̃: f_L = exp(−(l̃ − 1)²/γ).
    pub(crate) fn active_exponent(&self, l: f64) -> f64 {
        -(l - 1.0).powi(2) / self.kshape_active
    }

    /// The passive curve's exponent at l̃ > 1: f_P = (exp(k_PE(l̃ − 1)/e0) − 1)/(e^{k_PE} − 1).
    pub(crate) fn passive_exponent(&self, l: f64) -> f64 {
        self.kshape_passive * (l - 1.0) / self.fmax_muscle_strain
    }

    /// The passive curve's denominator e^{k_PE} − 1.
    pub(crate) fn passive_scale(&self) -> f64 {
        self.kshape_passive.exp() - 1.0
    }
}

impl Default for ThelenCurves {
    fn default() -> Self {
        ThelenCurves {
            fmax_tendon_strain: 0.04,
            fmax_muscle_strain: 0.6,
            kshape_active: 0.45,
            kshape_passive: 5.0,
            af: 0.25,
            flen: 1.4,
            fv_linear_extrap_threshold: 0.95,
        }
    }
}

/// OpenSim DeGrooteFregly2016Muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeGrooteCurves {
    /// Passive fibre strain at one maximum isometric force.
    pub passive_fiber_strain_at_one_norm_force: f64,
    /// Passive curve exponential shape k_PE.
    pub passive_shape: f64,
    /// Tendon strain at one maximum isometric force (0.049 gives k_T = ln 6 / 0.049).
    pub tendon_strain_at_one_norm_force: f64,
}

impl Default for DeGrooteCurves {
    fn default() -> Self {
        DeGrooteCurves {
            passive_fiber_strain_at_one_norm_force: 0.6,
            passive_shape: 4.0,
            tendon_strain_at_one_norm_force: 0.049,
        }
    }
}

const DEGROOTE_B: [[f64; 4]; 3] = [
    [
        0.8150671134243542,
        1.055033428970575,
        0.162384573599574,
        0.063303448465465,
    ],
    [
        0.433004984392647,
        0.716775413397760,
        -0.029947116970696,
        0.200356847296188,
    ],
    [0.1, 1.0, 0.353553390593274, 0.0],
];
const DEGROOTE_D: [f64; 4] = [-0.3211346127989808, -8.149, -0.374, 0.8825327733249912];

/// A curve through points: the cubic spline of Forsythe, Malcolm & Moler (Computer Methods for
/// Mathematical Computations, 1977, pp. 76–79; the spline of CEINMS's `Curve` and OpenSim's
/// `SimmSpline`), whose end conditions match the third derivative of the cubic through the
/// first (last) four points. Outside the points it is constant at the end values, as CEINMS.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCurve {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

impl PointCurve {
    /// At least two points with strictly increasing x; otherwise a message saying what is wrong.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<PointCurve, String> {
        let n = x.len();
        if n != y.len() {
            return Err(format!("{} x values but {} y values", n, y.len()));
        }
        if n < 2 {
            return Err(format!("{n} points: a curve needs at least 2"));
        }
        if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1] || x[i].is_nan()) {
            return Err(format!(
                "x values must increase strictly: x[{}] = {} follows {}",
                i,
                x[i],
                x[i - 1]
            ));
        }
        if let Some(v) = x.iter().chain(&y).find(|v| !v.is_finite()) {
            return Err(format!("value {v} is not a finite number"));
        }
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        if n == 2 {
            b[0] = (y[1] - y[0]) / (x[1] - x[0]);
            b[1] = b[0];
            return Ok(PointCurve { x, y, b, c, d });
        }
        let last = n - 1;
        // Tridiagonal system for the second-derivative coefficients: b diagonal, d off-diagonal,
        // c right-hand side (divided differences).
        d[0] = x[1] - x[0];
        c[1] = (y[1] - y[0]) / d[0];
        for i in 1..last {
            d[i] = x[i + 1] - x[i];
            b[i] = 2.0 * (d[i - 1] + d[i]);
            c[i + 1] = (y[i + 1] - y[i]) / d[i];
            c[i] = c[i + 1] - c[i];
        }
        b[0] = -d[0];
        b[last] = -d[last - 1];
        c[0] = 0.0;
        c[last] = 0.0;
        if n > 3 {
            // Third derivatives at the ends from divided differences of four points.
            c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
            c[last] = c[last - 1] / (x[last] - x[n - 3]) - c[n - 3] / (x[last - 1] - x[n - 4]);
            c[0] = c[0] * d[0] * d[0] / (x[3] - x[0]);
            c[last] = -c[last] * d[last - 1] * d[last - 1] / (x[last] - x[n - 4]);
        }
        for i in 1..n {
            let t = d[i - 1] / b[i - 1];
            b[i] -= t * d[i - 1];
            c[i] -= t * c[i - 1];
        }
        c[last] /= b[last];
        for i in (0..last).rev() {
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
        }
        b[last] =
            (y[last] - y[last - 1]) / d[last - 1] + d[last - 1] * (c[last - 1] + 2.0 * c[last]);
        for i in 0..last {
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
            d[i] = (c[i + 1] - c[i]) / d[i];
            c[i] *= 3.0;
        }
        c[last] *= 3.0;
        d[last] = d[last - 1];
        Ok(PointCurve { x, y, b, c, d })
    }

    /// The points' abscissae, increasing.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// The points' ordinates.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// The curve at `at` (its end values outside the points).
    pub fn value(&self, at: f64) -> f64 {
        let n = self.x.len();
        if at.is_nan() {
            return f64::NAN;
        }
        if at <= self.x[0] {
            return self.y[0];
        }
        if at >= self.x[n - 1] {
            return self.y[n - 1];
        }
        // The interval x[k] ≤ at < x[k + 1].
        let k = self.x.partition_point(|&v| v <= at) - 1;
        let dx = at - self.x[k];
        self.y[k] + dx * (self.b[k] + dx * (self.c[k] + dx * self.d[k]))
    }

    /// d(value)/d(at): the spline's own derivative, 0 outside the points.
    pub fn slope(&self, at: f64) -> f64 {
        let n = self.x.len();
        if at.is_nan() {
            return f64::NAN;
        }
        if at <= self.x[0] || at >= self.x[n - 1] {
            return 0.0;
        }
        let k = self.x.partition_point(|&v| v <= at) - 1;
        let dx = at - self.x[k];
        self.b[k] + dx * (2.0 * self.c[k] + 3.0 * dx * self.d[k])
    }
}

/// Curves given as points (CEINMS subject files): active and passive force–length over the
/// normalised fibre length, force–velocity over ṽ = v/(v_max·l_opt) (clamped to ±1, as CEINMS
/// does), and optionally the tendon force over the normalised tendon length.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCurves {
    /// f_L(l̃).
    pub active_force_length: PointCurve,
    /// f_P(l̃).
    pub passive_force_length: PointCurve,
    /// f_V(ṽ).
    pub force_velocity: PointCurve,
    /// f_T(ε), if given.
    pub tendon_force_length: Option<PointCurve>,
}

impl PointCurves {
    /// CEINMS's default curves (its subject files' `<muscleDefault>`, e.g. CEINMS-RT's
    /// LowerLimbModel): active force–length from Lloyd & Besier 2003, passive force–length and
    /// force–velocity (eccentric plateau 1.75).
    pub fn ceinms_default() -> PointCurves {
        let curve = |x: &[f64], y: &[f64]| PointCurve::new(x.to_vec(), y.to_vec()).expect("valid");
        PointCurves {
            active_force_length: curve(
                &[
                    -5.0, 0.0, 0.401, 0.402, 0.4035, 0.52725, 0.62875, 0.71875, 0.86125, 1.045,
                    1.2175, 1.43875, 1.61875, 1.62, 1.621, 2.2, 5.0,
                ],
                &[
                    0.0, 0.0, 0.0, 0.0, 0.0, 0.226667, 0.636667, 0.856667, 0.95, 0.993333, 0.77,
                    0.246667, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
            ),
            passive_force_length: curve(
                &[
                    -5.0, 0.998, 0.999, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.601, 1.602, 5.0,
                ],
                &[
                    0.0, 0.0, 0.0, 0.0, 0.035, 0.12, 0.26, 0.55, 1.17, 2.0, 2.0, 2.0, 2.0,
                ],
            ),
            force_velocity: curve(
                &[-10.0, -1.0, -0.6, -0.3, -0.1, 0.0, 0.1, 0.3, 0.6, 0.8, 10.0],
                &[0.0, 0.0, 0.08, 0.2, 0.55, 1.0, 1.4, 1.6, 1.7, 1.75, 1.75],
            ),
            tendon_force_length: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
/// A muscle's normalised curves: one family with its parameters.
pub enum Curves {
    /// Vilimek (2007).
    Vilimek(VilimekCurves),
    /// Thelen (2003), as OpenSim's Thelen2003Muscle.
    Thelen2003(ThelenCurves),
    /// De Groote et al. (2016), as OpenSim's DeGrooteFregly2016Muscle.
    DeGroote2016(DeGrooteCurves),
    /// Curves through points (shared, so cloning a muscle does not copy them).
    Points(std::sync::Arc<PointCurves>),
    /// Millard et al. (2013), OpenSim's quintic Bézier curves as Millard2012EquilibriumMuscle
    /// builds them (shared, like the points).
    Millard2012(std::sync::Arc<MillardCurves>),
}

impl Curves {
    /// The family's name, as a subject file writes it.
    pub fn family_name(&self) -> &'static str {
        match self {
            Curves::Vilimek(_) => "vilimek",
            Curves::Thelen2003(_) => "thelen2003",
            Curves::DeGroote2016(_) => "degroote2016",
            Curves::Points(_) => "points",
            Curves::Millard2012(_) => "millard2012",
        }
    }

    /// A family by name with its default parameters.
    pub fn by_name(name: &str) -> Option<Curves> {
        match name {
            "vilimek" => Some(Curves::Vilimek(VilimekCurves::default())),
            "thelen2003" => Some(Curves::Thelen2003(ThelenCurves::default())),
            "degroote2016" => Some(Curves::DeGroote2016(DeGrooteCurves::default())),
            "points" => Some(Curves::Points(std::sync::Arc::new(
                PointCurves::ceinms_default(),
            ))),
            "millard2012" => Some(Curves::Millard2012(std::sync::Arc::new(
                MillardCurves::new(MillardShape::default()).expect("OpenSim's defaults are valid"),
            ))),
            _ => None,
        }
    }

    /// Normalised fibre lengths over which the family's curves are meant to be used.
    pub fn normalized_fiber_length_range(&self) -> (f64, f64) {
        match self {
            Curves::Vilimek(c) => (1.0 - c.active_half_width, 1.0 + c.active_half_width),
            Curves::Thelen2003(_) | Curves::DeGroote2016(_) => (0.4, 1.8),
            Curves::Millard2012(m) => (
                m.shape.min_norm_active_fiber_length,
                m.shape.max_norm_active_fiber_length,
            ),
            // Where the active force–length curve is above zero.
            Curves::Points(p) => {
                let c = &p.active_force_length;
                let inside: Vec<f64> = c
                    .x()
                    .iter()
                    .zip(c.y())
                    .filter(|(_, y)| **y > 0.0)
                    .map(|(x, _)| *x)
                    .collect();
                match (inside.first(), inside.last()) {
                    (Some(low), Some(high)) => (*low, *high),
                    _ => (0.4, 1.8),
                }
            }
        }
    }

    /// Force–velocity multiplier at normalised fibre velocity `v` (lengthening positive). The
    /// Thelen curve depends on activation (its maximum shortening velocity is
    /// (0.25 + 0.75a)·v_max).
    pub fn force_velocity(&self, v: f64, activation: f64) -> f64 {
        match self {
            Curves::Vilimek(c) => {
                if v <= -1.0 {
                    0.0
                } else if v <= 0.0 {
                    (1.0 + v) / (1.0 - v / c.hill_curvature)
                } else {
                    let f = c.eccentric_plateau;
                    f - (f - 1.0) * c.eccentric_curvature / (c.eccentric_curvature + v)
                }
            }
            Curves::Thelen2003(c) => thelen_force_velocity(c, v, activation),
            Curves::DeGroote2016(_) => {
                let [d1, d2, d3, d4] = DEGROOTE_D;
                let t = d2 * v + d3;
                d1 * (t + (t * t + 1.0).sqrt()).ln() + d4
            }
            Curves::Points(p) => p.force_velocity.value(v.clamp(-1.0, 1.0)),
            Curves::Millard2012(m) => m.force_velocity.value(v),
        }
    }

    /// f_L at normalised fibre length l.
    pub fn active_force_length(&self, l: f64) -> f64 {
        self.active_force_length_with_slope(l).0
    }

    /// f_P at normalised fibre length l.
    pub fn passive_force_length(&self, l: f64) -> f64 {
        self.passive_force_length_with_slope(l).0
    }

    /// Tendon force over maximum isometric force at normalised tendon length l_T/l_TS;
    /// `None` for a family without a tendon curve.
    pub fn tendon_force_length(&self, normalized_tendon_length: f64) -> Option<f64> {
        self.tendon_force_length_with_slope(normalized_tendon_length)
            .map(|(f, _)| f)
    }

    /// (f_L, d f_L/d l̃) at normalised fibre length l̃ (the slope for Newton's method on the
    /// elastic-tendon equilibrium).
    pub fn active_force_length_with_slope(&self, l: f64) -> (f64, f64) {
        match self {
            Curves::Vilimek(c) => {
                let x = (l - 1.0) / c.active_half_width;
                if x.abs() <= 1.0 {
                    (1.0 - x * x, -2.0 * x / c.active_half_width)
                } else {
                    (0.0, 0.0)
                }
            }
            Curves::Thelen2003(c) => {
                let f = c.active_exponent(l).exp();
                (f, -2.0 * (l - 1.0) / c.kshape_active * f)
            }
            Curves::DeGroote2016(_) => DEGROOTE_B.iter().fold((0.0, 0.0), |(f, df), b| {
                let width = b[2] + b[3] * l;
                let value = b[0] * (-0.5 * (l - b[1]).powi(2) / (width * width)).exp();
                let offset = l - b[1];
                (
                    f + value,
                    df + value
                        * (-offset / (width * width) + offset * offset * b[3] / width.powi(3)),
                )
            }),
            Curves::Points(p) => (
                p.active_force_length.value(l),
                p.active_force_length.slope(l),
            ),
            Curves::Millard2012(m) => m.active_force_length.value_and_slope(l),
        }
    }

    /// (f_P, d f_P/d l̃) at normalised fibre length l̃.
    pub fn passive_force_length_with_slope(&self, l: f64) -> (f64, f64) {
        match self {
            Curves::Vilimek(_) => {
                let e = (8.0 * l - 12.9).exp();
                (l.powi(3) * e, (3.0 * l * l + 8.0 * l.powi(3)) * e)
            }
            Curves::Thelen2003(c) => {
                if l > 1.0 {
                    let rate = c.kshape_passive / c.fmax_muscle_strain;
                    let e = c.passive_exponent(l).exp();
                    let scale = c.passive_scale();
                    ((e - 1.0) / scale, rate * e / scale)
                } else {
                    (0.0, 0.0)
                }
            }
            Curves::DeGroote2016(c) => {
                let k = c.passive_shape;
                let e0 = c.passive_fiber_strain_at_one_norm_force;
                let offset = (k * (0.2 - 1.0) / e0).exp();
                let e = (k * (l - 1.0) / e0).exp();
                (
                    (e - offset) / (k.exp() - offset),
                    (k / e0) * e / (k.exp() - offset),
                )
            }
            Curves::Points(p) => (
                p.passive_force_length.value(l),
                p.passive_force_length.slope(l),
            ),
            Curves::Millard2012(m) => m.fiber_force_length.value_and_slope(l),
        }
    }

    /// (f_T, d f_T/d(l_T/l_TS)) at normalised tendon length; `None` for a family without a
    /// tendon curve.
    pub fn tendon_force_length_with_slope(
        &self,
        normalized_tendon_length: f64,
    ) -> Option<(f64, f64)> {
        match self {
            Curves::Vilimek(_) => None,
            Curves::Thelen2003(c) => {
                let strain = normalized_tendon_length - 1.0;
                let (toe_strain, linear_stiffness) = thelen_tendon_constants(c.fmax_tendon_strain);
                Some(if strain > toe_strain {
                    (
                        linear_stiffness * (strain - toe_strain) + 0.33,
                        linear_stiffness,
                    )
                } else if strain > 0.0 {
                    let e = (3.0 * strain / toe_strain).exp();
                    let scale = 0.33 / (E.powi(3) - 1.0);
                    (scale * (e - 1.0), scale * (3.0 / toe_strain) * e)
                } else {
                    (0.0, 0.0)
                })
            }
            Curves::DeGroote2016(c) => {
                let k = 6f64.ln() / c.tendon_strain_at_one_norm_force;
                let e = (k * (normalized_tendon_length - 1.0)).exp();
                Some((0.2 * e - 0.2, 0.2 * k * e))
            }
            Curves::Points(p) => p.tendon_force_length.as_ref().map(|c| {
                (
                    c.value(normalized_tendon_length),
                    c.slope(normalized_tendon_length),
                )
            }),
            Curves::Millard2012(m) => Some(
                m.tendon_force_length
                    .value_and_slope(normalized_tendon_length),
            ),
        }
    }
}

/// Thelen's toe strain ε_toe = 99·e0·e³/(166·e³ − 67) and linear stiffness 0.67/(e0 − ε_toe).
pub fn thelen_tendon_constants(fmax_tendon_strain: f64) -> (f64, f64) {
    let e3 = E.powi(3);
    let toe = 99.0 * fmax_tendon_strain * e3 / (166.0 * e3 - 67.0);
    (toe, 0.67 / (fmax_tendon_strain - toe))
}

/// Thelen's force–velocity curve is published as its inverse, ṽ(F); solved here for the force
/// multiplier given ṽ (F = a·f_L·f_V, so f_V = F/(a·f_L) does not depend on f_L).
pub(crate) fn thelen_force_velocity(c: &ThelenCurves, v: f64, activation: f64) -> f64 {
    let k = 0.25 + 0.75 * activation;
    if v <= 0.0 {
        // Concentric: ṽ = k(f − 1)/(1 + f/A_f)  ⇒  f = (k + ṽ)/(k − ṽ/A_f).
        if v <= -k {
            return 0.0;
        }
        return (k + v) / (k - v / c.af);
    }
    // Eccentric: ṽ = k(f − 1)(F_len − 1)/((2 + 2/A_f)(F_len − f)) up to f0 = threshold·F_len,
    // then linear in f with the slope at f0.
    let g = (2.0 + 2.0 / c.af) / (c.flen - 1.0);
    let f0 = c.fv_linear_extrap_threshold * c.flen;
    let v0 = k * (f0 - 1.0) / (g * (c.flen - f0));
    if v <= v0 {
        let q = v * g;
        (k + q * c.flen) / (k + q)
    } else {
        let slope = k * (c.flen - 1.0) / (g * (c.flen - f0).powi(2));
        f0 + (v - v0) / slope
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() <= 1e-9, "{a} vs {b}");
    }

    #[test]
    fn reference_values_of_references_section_3() {
        let v = Curves::Vilimek(VilimekCurves::default());
        close((v.passive_force_length(1.0) * 1e6).round() / 1e6, 0.007447);
        close((v.passive_force_length(1.5) * 1e4).round() / 1e4, 1.3722);
        close(v.active_force_length(1.0), 1.0);
        close(v.active_force_length(1.6), 0.0);
        close(v.force_velocity(0.0, 1.0), 1.0);
        close(v.force_velocity(-1.0, 1.0), 0.0);
        // The eccentric slope at 0⁺ is twice the concentric slope at 0⁻ (Katz 1939).
        let h = 1e-7;
        let concentric = (v.force_velocity(0.0, 1.0) - v.force_velocity(-h, 1.0)) / h;
        let eccentric = (v.force_velocity(h, 1.0) - v.force_velocity(0.0, 1.0)) / h;
        assert!((eccentric / concentric - 2.0).abs() < 1e-5);

        let d = Curves::DeGroote2016(DeGrooteCurves::default());
        close(d.active_force_length(1.0), 1.0);
        close(d.active_force_length(0.5), 0.0541121530);
        close(d.active_force_length(0.75), 0.7781125487);
        close(d.active_force_length(1.25), 0.6895534689);
        close(d.active_force_length(1.5), 0.2261486279);
        close(d.passive_force_length(1.0), 0.0182288238);
        close(d.passive_force_length(1.4), 0.2635320145);
        close(d.passive_force_length(1.6), 1.0);
        close(d.force_velocity(-1.0, 1.0), 0.0);
        close(d.force_velocity(-0.5, 1.0), 0.2340363935);
        close(d.force_velocity(0.5, 1.0), 1.5884234012);
        close(d.force_velocity(1.0, 1.0), 1.7943429636);
        close(d.tendon_force_length(1.02).unwrap(), 0.2155686246);
        close(d.tendon_force_length(1.049).unwrap(), 1.0);

        let t = Curves::Thelen2003(ThelenCurves::default());
        close(t.active_force_length(1.5), 0.5737534207);
        close(t.passive_force_length(1.4), 0.1833732148);
        close(t.passive_force_length(1.6), 1.0);
        let (toe, k) = thelen_tendon_constants(0.04);
        close(toe, 0.0243446215);
        close(k, 42.7967934882);
        close(t.tendon_force_length(1.02).unwrap(), 0.1860275578);
        let arm26 = Curves::Thelen2003(ThelenCurves {
            kshape_active: 0.5,
            kshape_passive: 4.0,
            fmax_tendon_strain: 0.033,
            af: 0.3,
            flen: 1.8,
            ..ThelenCurves::default()
        });
        close(arm26.active_force_length(1.5), 0.6065306597);
        close(arm26.passive_force_length(1.4), 0.2498578045);
    }

    #[test]
    fn properties_of_every_family() {
        for c in [
            Curves::Vilimek(VilimekCurves::default()),
            Curves::Thelen2003(ThelenCurves::default()),
            Curves::DeGroote2016(DeGrooteCurves::default()),
        ] {
            for a in [0.05, 0.5, 1.0] {
                assert!((c.force_velocity(0.0, a) - 1.0).abs() < 1e-12, "{c:?}");
            }
            let mut previous = f64::NEG_INFINITY;
            for i in 0..=1400 {
                let l = 0.4 + i as f64 * 0.001;
                let p = c.passive_force_length(l);
                assert!(
                    p >= previous - 1e-15 && p.is_finite(),
                    "{c:?} passive at {l}"
                );
                previous = p;
                assert!(c.active_force_length(l) >= 0.0);
            }
            let mut previous = f64::NEG_INFINITY;
            for i in 0..=200 {
                let v = -1.0 + i as f64 * 0.01;
                let f = c.force_velocity(v, 1.0);
                assert!(
                    f >= previous - 1e-12 && f >= 0.0 && f.is_finite(),
                    "{c:?} f_V at {v}"
                );
                previous = f;
            }
            if let Some(t0) = c.tendon_force_length(1.0) {
                assert!(t0.abs() < 1e-12);
            }
        }
    }

    /// Every slope against a central difference of its curve, every family.
    #[test]
    fn slopes_are_the_derivatives_of_the_curves() {
        let families = [
            "vilimek",
            "thelen2003",
            "degroote2016",
            "points",
            "millard2012",
        ];
        for name in families {
            let c = Curves::by_name(name).unwrap();
            let h = 1e-7;
            let check = |what: &str, at: f64, slope: f64, value: &dyn Fn(f64) -> f64| {
                let difference = (value(at + h) - value(at - h)) / (2.0 * h);
                assert!(
                    (slope - difference).abs() <= 1e-6 * difference.abs().max(1.0),
                    "{name} {what} at {at}: {slope} vs {difference}"
                );
            };
            for i in 0..60 {
                let l = 0.45 + 0.02 * i as f64 + 0.003;
                check("active", l, c.active_force_length_with_slope(l).1, &|x| {
                    c.active_force_length(x)
                });
                check("passive", l, c.passive_force_length_with_slope(l).1, &|x| {
                    c.passive_force_length(x)
                });
            }
            if c.tendon_force_length(1.0).is_some() {
                for i in 0..50 {
                    let l = 0.999 + 0.0011 * i as f64 + 1e-5;
                    check(
                        "tendon",
                        l,
                        c.tendon_force_length_with_slope(l).unwrap().1,
                        &|x| c.tendon_force_length(x).unwrap(),
                    );
                }
            } else {
                assert!(c.tendon_force_length_with_slope(1.01).is_none());
            }
        }
    }
}
