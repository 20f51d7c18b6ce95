//! Fibre dynamics of an elastic tendon ([`Tendon::Elastic`]): the fibre length is a state,
//! integrated over a frame series. At every instant the tendon force equals the fibre force
//! along the tendon,
//!
//!   f_T(l_T/l_TS) = [a·f_L(l̃)·f_V(ṽ) + f_P(l̃) + β·ṽ]·cos φ,   l_T = l_MT − l_M·cos φ,
//!
//! which fixes the fibre velocity ṽ through the force–velocity curve, as OpenSim's
//! Thelen2003Muscle and Millard2012EquilibriumMuscle (its damped model with β > 0) do. The
//! equation is stiff (its time constant falls to milliseconds at low activation), so it is
//! integrated implicitly, by the 3-stage Radau IIA method (order 5, L-stable; Hairer & Wanner,
//! Solving ODEs II, IV.5), from the equilibrium OpenSim's `computeInitialFiberEquilibrium`
//! finds (Millard's static, Thelen's with the lengthening speed shared by stiffness, De Groote's
//! with the tendon force constant). The rate dl_M/dt at a fibre
//! length is the fibre velocity that balances the forces, found by a bracketed Newton
//! iteration. Between frames, activation is
//! interpolated linearly and the muscle-tendon length by the cubic Hermite interpolant of its
//! lengths and lengthening speeds; each frame interval is cut into steps of at most
//! [`FIBER_STEP_S`].

use super::{MuscleFlags, MuscleState, MuscleTendonUnit, Tendon};
use crate::curves::Curves;

/// The longest integration step of the fibre dynamics (s). At 2 ms, on frames 1 ms or 10 ms
/// apart, the fibre length and tendon force of the Millard muscle stay within 2e-5 (relative)
/// of OpenSim 4.6's integration at accuracy 1e-9 (tests/opensim.rs).
pub const FIBER_STEP_S: f64 = 0.002;

/// The cubic Hermite interpolant at fraction `s` of an interval of `interval` s between
/// (length, speed) at its ends: the muscle-tendon length between frames, to fourth order (the
/// tendon force is so sensitive to it that linear interpolation between millisecond frames
/// would move it by 0.5 % of F_max).
fn hermite(start: (f64, f64), end: (f64, f64), interval: f64, s: f64) -> f64 {
    let (s2, s3) = (s * s, s * s * s);
    (2.0 * s3 - 3.0 * s2 + 1.0) * start.0
        + (s3 - 2.0 * s2 + s) * interval * start.1
        + (-2.0 * s3 + 3.0 * s2) * end.0
        + (s3 - s2) * interval * end.1
}

/// Thelen's normalised fibre velocity at active force `demanded` = a·f_L·f_V (per F_max) with
/// a·f_L = `active_length`: Thelen (2003) eqs. 6–7 as OpenSim's `calcdlceN` writes them,
/// continued linearly below zero force and beyond the eccentric threshold.
fn thelen_velocity(
    t: &crate::curves::ThelenCurves,
    activation: f64,
    active_length: f64,
    demanded: f64,
) -> f64 {
    let (af, flen) = (t.af, t.flen);
    let k = 0.25 + 0.75 * activation;
    let afl = active_length;
    let eccentric_asymptote = afl * flen;
    let threshold = t.fv_linear_extrap_threshold;
    let b_and_slope = |force: f64| {
        if force <= afl {
            (afl + force / af, 1.0 / af)
        } else {
            (
                (2.0 + 2.0 / af) * (afl * flen - force) / (flen - 1.0),
                -(2.0 + 2.0 / af) / (flen - 1.0),
            )
        }
    };
    if demanded > 0.0 && demanded < eccentric_asymptote * threshold {
        let (b, _) = b_and_slope(demanded);
        return k * (demanded - afl) / b;
    }
    let edge = if demanded <= 0.0 {
        0.0
    } else {
        threshold * eccentric_asymptote
    };
    let (b, db) = b_and_slope(edge);
    let at_edge = k * (edge - afl) / b;
    let slope = k / b - k * (edge - afl) / (b * b) * db;
    at_edge + slope * (demanded - edge)
}

/// The last Radau step's stage increments and step: its collocation polynomial predicts the next
/// step's stages.
#[derive(Debug, Clone, Copy)]
struct Predictor {
    stages: [f64; 3],
    step: f64,
}

impl Predictor {
    /// The next step's stage increments (relative to its start, the last step's end) from the
    /// cubic through (0, 0) and (c_i, Z_i) of the last step, at 1 + c_i·h/h_last.
    fn extrapolate(&self, c: &[f64; 3], h: f64) -> [f64; 3] {
        let nodes = [0.0, c[0], c[1], c[2]];
        let values = [0.0, self.stages[0], self.stages[1], self.stages[2]];
        let at = |tau: f64| -> f64 {
            (1..4)
                .map(|j| {
                    let basis: f64 = (0..4)
                        .filter(|&k| k != j)
                        .map(|k| (tau - nodes[k]) / (nodes[j] - nodes[k]))
                        .product();
                    values[j] * basis
                })
                .sum()
        };
        let w = h / self.step;
        let end = self.stages[2];
        [
            at(1.0 + c[0] * w) - end,
            at(1.0 + c[1] * w) - end,
            at(1.0 + c[2] * w) - end,
        ]
    }
}

/// The lowest activation the fibre dynamics of an undamped muscle take (OpenSim's 0.01).
pub const UNDAMPED_MINIMUM_ACTIVATION: f64 = 0.01;

/// One integrated instant: fibre length (m), fibre velocity (m/s).
#[derive(Debug, Clone, Copy)]
struct FiberPoint {
    fiber_length: f64,
    fiber_velocity: f64,
    clamped: bool,
}

impl MuscleTendonUnit {
    /// The force–velocity multiplier the fibre dynamics use. Thelen's curve, which OpenSim
    /// gives as velocity from force, continues linearly below zero force (OpenSim's
    /// `calcdlceN` extrapolates there) so that every tendon force has a fibre velocity.
    fn dynamic_force_velocity(&self, normalized_velocity: f64, activation: f64) -> f64 {
        let c = &self.parameters.curves;
        if let Curves::Thelen2003(t) = c {
            let k = 0.25 + 0.75 * activation;
            if normalized_velocity < -k {
                return (normalized_velocity + k) / (k * (1.0 + 1.0 / t.af));
            }
        }
        c.force_velocity(normalized_velocity, activation)
    }

    /// dl_M/dt (m/s) at fibre length `fiber_length` (m): the fibre velocity where the force
    /// balance holds, zero where the fibre is held at its minimum length and would shorten (as
    /// OpenSim's `isFiberStateClamped`). `guess` is a nearby normalised velocity.
    ///
    /// The curves at the fibre length are evaluated once; then the velocity: Thelen's from its
    /// published inverse in closed form (OpenSim's `calcdlceN`), Millard's by Newton's method
    /// on its force–velocity curve and damping from the inverse curve's estimate (as OpenSim's
    /// damped model), any other family by a bracketed Newton iteration.
    fn fiber_rate(&self, activation: f64, length: f64, fiber_length: f64, guess: f64) -> f64 {
        let p = &self.parameters;
        let c = &p.curves;
        let cos = self.cos_pennation(fiber_length);
        let tendon = c
            .tendon_force_length((length - fiber_length * cos) / p.tendon_slack_length)
            .expect("checked in new");
        let normalized_length = fiber_length / p.optimal_fiber_length;
        let stretch = p.activation_fiber_length_change * (1.0 - activation) + 1.0;
        let active_length = activation * c.active_force_length(normalized_length / stretch);
        let passive = c.passive_force_length(normalized_length);
        let beta = p.fiber_damping;
        // The active force the tendon asks of the fibre (per F_max, along the fibre, without
        // damping).
        let demanded = tendon / cos - passive;
        let v = match c {
            Curves::Thelen2003(t) if beta == 0.0 => {
                thelen_velocity(t, activation, active_length, demanded)
            }
            Curves::Millard2012(m) => {
                // Start from the inverse curve at the undamped force–velocity demand.
                let start = if active_length > 1e-9 {
                    m.force_velocity_inverse.value(demanded / active_length)
                } else {
                    guess
                };
                let mut v = if beta > 0.0 {
                    start.clamp(-1.0, 1.0)
                } else {
                    start
                };
                if beta > 0.0 {
                    for _ in 0..50 {
                        let (f_v, slope) = m.force_velocity.value_and_slope(v);
                        let residual = demanded - active_length * f_v - beta * v;
                        let derivative = active_length * slope + beta;
                        let step = residual / derivative;
                        v += step;
                        if step.abs() <= 1e-13 {
                            break;
                        }
                    }
                }
                v
            }
            _ => self.bracketed_velocity(activation, active_length, demanded, guess),
        };
        let v = if v.is_finite() {
            v
        } else {
            self.bracketed_velocity(activation, active_length, demanded, 0.0)
        };
        if fiber_length <= self.minimum_fiber_length && v < 0.0 {
            return 0.0;
        }
        v * p.max_contraction_velocity * p.optimal_fiber_length
    }

    /// The normalised velocity where a·f_L·f_V(ṽ) + β·ṽ equals `demanded`, bracketed Newton:
    /// for families without an inverse of their force–velocity curve.
    fn bracketed_velocity(
        &self,
        activation: f64,
        active_length: f64,
        demanded: f64,
        guess: f64,
    ) -> f64 {
        let beta = self.parameters.fiber_damping;
        // Falls with ṽ.
        let r = |v: f64| {
            demanded - active_length * self.dynamic_force_velocity(v, activation) - beta * v
        };
        // Curves through points are flat beyond ±v_max (as CEINMS): the velocity stays there.
        if matches!(self.parameters.curves, Curves::Points(_)) && beta == 0.0 {
            let (r_low, r_high) = (r(-1.0), r(1.0));
            if r_low <= 0.0 {
                return -1.0;
            }
            if r_high >= 0.0 {
                return 1.0;
            }
        }
        let mut v = if guess.is_finite() { guess } else { 0.0 };
        let (mut lo, mut hi) = (v - 0.05, v + 0.05);
        let (mut r_lo, mut r_hi) = (r(lo), r(hi));
        let mut width = 0.05;
        while r_lo < 0.0 && width < 1e6 {
            (hi, r_hi) = (lo, r_lo);
            width *= 2.0;
            lo = hi - width;
            r_lo = r(lo);
        }
        let mut width = 0.05;
        while r_hi > 0.0 && width < 1e6 {
            (lo, r_lo) = (hi, r_hi);
            width *= 2.0;
            hi = lo + width;
            r_hi = r(hi);
        }
        if r_lo < 0.0 || r_hi > 0.0 {
            // No velocity balances the forces (a curve family that is flat beyond ±v_max):
            // the bound the forces point to.
            return if r_lo < 0.0 { lo } else { hi };
        }
        v = v.clamp(lo, hi);
        let delta = 1e-9;
        for _ in 0..60 {
            let value = r(v);
            if value > 0.0 {
                lo = v;
            } else {
                hi = v;
            }
            let slope = (r(v + delta) - value) / delta;
            let newton = v - value / slope;
            let next = if slope < 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            let step = (next - v).abs();
            v = next;
            if step <= 1e-13 || hi - lo <= 1e-13 {
                break;
            }
        }
        v
    }

    /// One step of the 3-stage Radau IIA method (order 5, L-stable) from fibre length
    /// `fiber_length` at fraction `s0` of the frame interval to `s0 + ds`: the fibre length at
    /// the step's end and its rate there. `inputs(s)` gives (activation, muscle-tendon length) at
    /// fraction s, `h` is the step (s). The stage equations are solved by simplified Newton with
    /// the rate's slope at the step's start.
    #[allow(clippy::too_many_arguments)]
    fn radau_step(
        &self,
        fiber_length: f64,
        rate: f64,
        h: f64,
        s0: f64,
        ds: f64,
        inputs: &impl Fn(f64) -> (f64, f64),
        predictor: &mut Option<Predictor>,
    ) -> Option<(f64, f64)> {
        let p = &self.parameters;
        let scale = p.optimal_fiber_length;
        let velocity_scale = p.max_contraction_velocity * p.optimal_fiber_length;
        let sqrt6 = 6f64.sqrt();
        let c = [(4.0 - sqrt6) / 10.0, (4.0 + sqrt6) / 10.0, 1.0];
        let a = [
            [
                (88.0 - 7.0 * sqrt6) / 360.0,
                (296.0 - 169.0 * sqrt6) / 1800.0,
                (-2.0 + 3.0 * sqrt6) / 225.0,
            ],
            [
                (296.0 + 169.0 * sqrt6) / 1800.0,
                (88.0 + 7.0 * sqrt6) / 360.0,
                (-2.0 - 3.0 * sqrt6) / 225.0,
            ],
            [(16.0 - sqrt6) / 36.0, (16.0 + sqrt6) / 36.0, 1.0 / 9.0],
        ];
        let stage_inputs: Vec<(f64, f64)> = c.iter().map(|ci| inputs(s0 + ci * ds)).collect();
        let g = |i: usize, l: f64, guess: f64| {
            let (activation, length) = stage_inputs[i];
            self.fiber_rate(activation, length, l, guess / velocity_scale)
        };
        // The rate's slope in the fibre length at the start (for the Newton matrix).
        let (a0, l0) = inputs(s0);
        let delta = 1e-7 * scale;
        let slope =
            (self.fiber_rate(a0, l0, fiber_length + delta, rate / velocity_scale) - rate) / delta;
        // M = I − h·slope·A, factorised once.
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = if i == j { 1.0 } else { 0.0 } - h * slope * a[i][j];
            }
        }
        let solve = |rhs: [f64; 3]| -> [f64; 3] {
            // Cramer's rule on the 3×3 system.
            let det = |m: &[[f64; 3]; 3]| {
                m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
            };
            let d = det(&m);
            let mut out = [0.0; 3];
            for k in 0..3 {
                let mut mk = m;
                for i in 0..3 {
                    mk[i][k] = rhs[i];
                }
                out[k] = det(&mk) / d;
            }
            out
        };
        // Stage increments Z_i = l_i − l_n: from the last step's collocation polynomial where
        // there is one (Newton's method then starts closer), else from the rate at the start.
        let mut z = match predictor {
            Some(previous) => previous.extrapolate(&c, h),
            None => [c[0] * h * rate, c[1] * h * rate, h * rate],
        };
        let mut rates = [rate; 3];
        let mut converged = false;
        for _ in 0..12 {
            for i in 0..3 {
                rates[i] = g(i, fiber_length + z[i], rates[i]);
            }
            let mut residual = [0.0; 3];
            for i in 0..3 {
                residual[i] =
                    -(z[i] - h * (a[i][0] * rates[0] + a[i][1] * rates[1] + a[i][2] * rates[2]));
            }
            let dz = solve(residual);
            let mut largest = 0.0f64;
            for i in 0..3 {
                z[i] += dz[i];
                largest = largest.max(dz[i].abs());
            }
            if !largest.is_finite() {
                return None;
            }
            if largest <= 1e-10 * scale {
                converged = true;
                break;
            }
        }
        if !converged {
            *predictor = None;
            return None;
        }
        *predictor = Some(Predictor { stages: z, step: h });
        // Radau IIA is stiffly accurate: the step ends at the last stage, whose rate the last
        // iteration evaluated (within the tolerance of the converged increment).
        let end = fiber_length + z[2];
        if end <= self.minimum_fiber_length {
            let end = self.minimum_fiber_length;
            return Some((end, g(2, end, rates[2])));
        }
        Some((end, rates[2]))
    }

    /// [`Self::radau_step`], halving the step where its stage equations do not converge (down
    /// to 1/16 of it; then backward Euler, which always has a solution).
    #[allow(clippy::too_many_arguments)]
    fn adaptive_step(
        &self,
        fiber_length: f64,
        rate: f64,
        h: f64,
        s0: f64,
        ds: f64,
        inputs: &impl Fn(f64) -> (f64, f64),
        depth: u32,
        predictor: &mut Option<Predictor>,
    ) -> (f64, f64) {
        if let Some(end) = self.radau_step(fiber_length, rate, h, s0, ds, inputs, predictor) {
            return end;
        }
        if depth >= 4 {
            *predictor = None;
            return self.euler_step(fiber_length, h, s0 + ds, inputs);
        }
        let (middle, middle_rate) = self.adaptive_step(
            fiber_length,
            rate,
            0.5 * h,
            s0,
            0.5 * ds,
            inputs,
            depth + 1,
            predictor,
        );
        self.adaptive_step(
            middle,
            middle_rate,
            0.5 * h,
            s0 + 0.5 * ds,
            0.5 * ds,
            inputs,
            depth + 1,
            predictor,
        )
    }

    /// A backward Euler step to fraction `s1`: the fibre length l where l = l_n + h·rate(l),
    /// by bisection (the difference falls with l: the rate does not rise faster than 1/h).
    fn euler_step(
        &self,
        fiber_length: f64,
        h: f64,
        s1: f64,
        inputs: &impl Fn(f64) -> (f64, f64),
    ) -> (f64, f64) {
        let (activation, length) = inputs(s1);
        let lower = self.minimum_fiber_length;
        let upper = self
            .fiber_length_from_projection(length.max(lower))
            .max(lower * 1.000001);
        let f = |l: f64| fiber_length + h * self.fiber_rate(activation, length, l, 0.0) - l;
        let (mut lo, mut hi) = (lower, upper);
        if f(lo) <= 0.0 {
            return (lo, 0.0);
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-13 * self.parameters.optimal_fiber_length {
                break;
            }
        }
        let l = 0.5 * (lo + hi);
        (l, (l - fiber_length) / h)
    }

    /// The fibre dynamics over a frame series: `times` (s, increasing), activation, muscle-tendon
    /// length (m) and lengthening speed (m/s) per frame; the state at every frame.
    pub(super) fn integrate_series(
        &self,
        times: &[f64],
        activation: &[f64],
        length: &[f64],
        velocity: &[f64],
    ) -> Vec<MuscleState> {
        let n = times
            .len()
            .min(activation.len())
            .min(length.len())
            .min(velocity.len());
        if n == 0 {
            return Vec::new();
        }
        debug_assert_eq!(self.parameters.tendon, Tendon::Elastic);
        // Without damping, a fibre with no activation has no velocity that balances its forces:
        // OpenSim holds such muscles at an activation of at least 0.01 (Millard's classic model
        // requires it, Thelen's clamps to its minimum activation); so do the fibre dynamics.
        let undamped = self.parameters.fiber_damping == 0.0;
        let floor = |a: f64| {
            if undamped {
                a.max(UNDAMPED_MINIMUM_ACTIVATION)
            } else {
                a
            }
        };
        let activation: Vec<f64> = activation[..n].iter().map(|&a| floor(a)).collect();
        // The fibre at frame k in the equilibrium OpenSim 4.6 initialises each muscle with.
        let restart = |k: usize| {
            let fiber_length = self.initial_fiber_length(activation[k], length[k], velocity[k]);
            let rate = self.fiber_rate(activation[k], length[k], fiber_length, 0.0);
            let point = FiberPoint {
                fiber_length,
                fiber_velocity: rate,
                clamped: false,
            };
            (
                fiber_length,
                rate,
                self.dynamic_state(activation[k], length[k], point),
            )
        };
        let mut states = Vec::with_capacity(n);
        let (mut fiber_length, mut rate, first) = restart(0);
        states.push(first);
        let mut predictor: Option<Predictor> = None;
        // A gap in the frames (a cycle left out) restarts the fibre at its equilibrium.
        let mut intervals: Vec<f64> = times[..n].windows(2).map(|w| w[1] - w[0]).collect();
        intervals.sort_by(f64::total_cmp);
        let typical = intervals.get(intervals.len() / 2).copied().unwrap_or(0.0);
        for k in 1..n {
            let interval = times[k] - times[k - 1];
            if interval <= 0.0 || interval.is_nan() {
                // A repeated time: the same state.
                let last = *states.last().expect("one state");
                states.push(last);
                continue;
            }
            if interval > 5.0 * typical {
                predictor = None;
                let state;
                (fiber_length, rate, state) = restart(k);
                states.push(state);
                continue;
            }
            let steps = (interval / FIBER_STEP_S).ceil().max(1.0) as usize;
            let h = interval / steps as f64;
            let inputs = |s: f64| {
                (
                    activation[k - 1] + s * (activation[k] - activation[k - 1]),
                    hermite(
                        (length[k - 1], velocity[k - 1]),
                        (length[k], velocity[k]),
                        interval,
                        s,
                    ),
                )
            };
            for j in 0..steps {
                let ds = 1.0 / steps as f64;
                (fiber_length, rate) = self.adaptive_step(
                    fiber_length,
                    rate,
                    h,
                    j as f64 * ds,
                    ds,
                    &inputs,
                    0,
                    &mut predictor,
                );
            }
            if !(fiber_length.is_finite() && rate.is_finite()) {
                // Never a NaN out: the frame's quasi-static equilibrium, flagged, and the
                // integration goes on from there.
                let mut state = self.state(activation[k], length[k], velocity[k]);
                state.flags.not_converged = true;
                predictor = None;
                fiber_length = state.fiber_length;
                rate = 0.0;
                states.push(state);
                continue;
            }
            let clamped = fiber_length <= self.minimum_fiber_length && rate == 0.0;
            states.push(self.dynamic_state(
                activation[k],
                length[k],
                FiberPoint {
                    fiber_length,
                    fiber_velocity: rate,
                    clamped,
                },
            ));
        }
        states
    }

    /// The fibre length a series starts from, as OpenSim 4.6's `computeInitialFiberEquilibrium`
    /// of each class: Millard's static equilibrium (fibre velocity 0), Thelen's with the
    /// lengthening speed shared by the series stiffnesses, De Groote's with the tendon force
    /// constant (the whole lengthening speed in the fibre, v_M = v_MT·cos φ).
    fn initial_fiber_length(&self, activation: f64, length: f64, velocity: f64) -> f64 {
        let p = &self.parameters;
        let (speed, rigid_split) = match p.curves {
            Curves::Thelen2003(_) => (velocity, false),
            Curves::DeGroote2016(_) => (velocity, true),
            _ => (0.0, false),
        };
        if !rigid_split || velocity == 0.0 {
            return match self.elastic(activation, length, speed, None) {
                Some(f) => f.fiber_length,
                None => self.minimum_fiber_length,
            };
        }
        // Bisection on the force balance with the fibre at the rigid tendon's velocity.
        let balance = |l: f64| {
            let cos = self.cos_pennation(l);
            let tendon = p
                .curves
                .tendon_force_length((length - l * cos) / p.tendon_slack_length)
                .expect("checked in new");
            let v = velocity * cos / (p.max_contraction_velocity * p.optimal_fiber_length);
            let normalized = l / p.optimal_fiber_length;
            let fiber = activation
                * p.curves.active_force_length(normalized)
                * p.curves.force_velocity(v, activation)
                + p.curves.passive_force_length(normalized)
                + p.fiber_damping * v;
            tendon - fiber * cos
        };
        let (mut lo, mut hi) = (
            self.minimum_fiber_length,
            self.fiber_length_from_projection(length.max(self.minimum_fiber_length)),
        );
        if balance(lo) <= 0.0 {
            return lo;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if balance(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-14 * p.optimal_fiber_length {
                break;
            }
        }
        0.5 * (lo + hi)
    }

    /// dF/dl_MT (N/m) of the tendon and the fibre in series at a state, the fibre at its current
    /// velocity: k_T·k_M/(k_T + k_M), k_M the fibre's stiffness along the tendon per metre of
    /// its projection (as in the quasi-static equilibrium, where it is exactly dF/dl_MT). 0
    /// where the tendon is slack.
    pub(super) fn series_stiffness(
        &self,
        activation: f64,
        length: f64,
        state: &MuscleState,
    ) -> f64 {
        let p = &self.parameters;
        let t = self.terms(activation, length, state.fiber_length);
        if t.tendon <= 0.0 {
            return 0.0;
        }
        let k_tendon = t.tendon_slope / p.tendon_slack_length;
        let velocity_factor = p
            .curves
            .force_velocity(state.normalized_fiber_velocity, activation);
        let along = activation * t.active * velocity_factor
            + t.passive
            + p.fiber_damping * state.normalized_fiber_velocity;
        let along_slope = (activation * t.active_slope / t.stretch * velocity_factor
            + t.passive_slope)
            / p.optimal_fiber_length;
        let k_fiber = (along_slope * t.cos + along * t.cos_slope) / t.projection_slope;
        if k_tendon + k_fiber == 0.0 {
            return 0.0;
        }
        self.max_force() * k_tendon * k_fiber / (k_tendon + k_fiber)
    }

    /// The state at a frame from its integrated fibre length and velocity.
    fn dynamic_state(&self, activation: f64, length: f64, point: FiberPoint) -> MuscleState {
        let p = &self.parameters;
        let cos = self.cos_pennation(point.fiber_length);
        let tendon_length = length - point.fiber_length * cos;
        let tendon = p
            .curves
            .tendon_force_length(tendon_length / p.tendon_slack_length)
            .expect("checked in new");
        let mut state = self.finish(
            activation,
            point.fiber_length,
            point.fiber_velocity,
            tendon_length,
            MuscleFlags {
                slack: tendon <= 0.0,
                ..MuscleFlags::default()
            },
        );
        // The force the unit applies is the tendon's (equal to the fibre's along the tendon
        // but where the fibre is held at its minimum length).
        state.tendon_force = self.max_force() * tendon.max(0.0);
        state.stiffness = self.series_stiffness(activation, length, &state);
        state.flags.negative_stiffness = state.stiffness < 0.0;
        if point.clamped {
            state.flags.fiber_length_out_of_range = true;
        }
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MuscleParameters, Pennation};

    /// gait2392's soleus (F_max, l_opt, l_TS, pennation) with `family`'s curves and `tendon`.
    fn soleus(family: &str, tendon: Tendon) -> MuscleParameters {
        let mut p = MuscleParameters::new("soleus", Curves::by_name(family).unwrap());
        p.max_isometric_force = 3549.0;
        p.optimal_fiber_length = 0.05;
        p.tendon_slack_length = 0.25;
        p.pennation_angle_at_optimal = 0.4363;
        p.pennation = Pennation::ConstantThickness;
        p.tendon = tendon;
        p
    }

    /// At an isometric equilibrium the series formula is the derivative of the quasi-static
    /// tendon force in l_MT (a central difference of the whole equilibrium).
    #[test]
    fn the_series_stiffness_is_the_equilibriums_derivative() {
        for family in ["thelen2003", "millard2012", "degroote2016"] {
            let unit = MuscleTendonUnit::new(soleus(family, Tendon::QuasiStatic)).unwrap();
            for (activation, length) in [(0.6, 0.30), (0.05, 0.31), (1.0, 0.285), (0.3, 0.33)] {
                let state = unit.evaluate(activation, length, 0.0);
                let series = unit.series_stiffness(activation, length, &state);
                assert!(
                    (series - state.stiffness).abs() < 1e-5 * state.stiffness.abs().max(1.0),
                    "{family} a={activation} l={length}: {series} vs {}",
                    state.stiffness
                );
            }
        }
    }

    /// Activation 0 (no active force to balance an undamped fibre), a slack tendon, a fibre at
    /// its minimum length and speeds beyond v_max: every family's fibre dynamics stay finite.
    #[test]
    fn fibre_dynamics_stay_finite_where_the_force_balance_has_no_velocity() {
        for family in ["thelen2003", "millard2012", "degroote2016", "points"] {
            for damping in [0.0, 0.1] {
                let mut p = soleus(family, Tendon::Elastic);
                p.fiber_damping = damping;
                if family == "points" {
                    let mut points = crate::PointCurves::ceinms_default();
                    points.tendon_force_length = Some(
                        crate::PointCurve::new(
                            vec![1.0, 1.02, 1.04, 1.1],
                            vec![0.0, 0.3, 1.0, 4.0],
                        )
                        .unwrap(),
                    );
                    p.curves = Curves::Points(std::sync::Arc::new(points));
                }
                let unit = MuscleTendonUnit::new(p).unwrap();
                let n = 400;
                let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
                let activation: Vec<f64> = (0..n)
                    .map(|i| {
                        if (100..200).contains(&i) {
                            0.0
                        } else {
                            0.5 * (i % 7) as f64 / 6.0
                        }
                    })
                    .collect();
                // From slack (0.22 m < l_TS) to stretched, fast.
                let length: Vec<f64> = times
                    .iter()
                    .map(|t| 0.29 + 0.07 * (9.0 * t).sin())
                    .collect();
                let velocity: Vec<f64> = times.iter().map(|t| 0.63 * (9.0 * t).cos()).collect();
                let started = std::time::Instant::now();
                let states = unit.evaluate_series(&times, &activation, &length, &velocity);
                eprintln!(
                    "{family} β {damping}: {:.3} s for {n} frames",
                    started.elapsed().as_secs_f64()
                );
                for (i, s) in states.iter().enumerate() {
                    assert!(
                        s.fiber_length.is_finite()
                            && s.tendon_force.is_finite()
                            && s.fiber_velocity.is_finite()
                            && s.tendon_force >= 0.0,
                        "{family} β {damping} frame {i}: {s:?}"
                    );
                }
            }
        }
    }
}
