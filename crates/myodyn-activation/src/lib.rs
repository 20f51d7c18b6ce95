//! # myodyn-activation — excitation → activation
//!
//! Stage of the myodyn flow between the EMG envelope and the muscle. Models (REFERENCES §2):
//!
//! - [`Dynamics::Vilimek`]: ȧ = (u² − u·a)/τ_rise + (u − a)/τ_fall (Vilimek 2007, eq. 7);
//! - [`Dynamics::FirstOrder`]: OpenSim / Thelen 2003, ȧ = (u − a)/τ with
//!   τ = τ_a(0.5 + 1.5a) when u > a, τ_d/(0.5 + 1.5a) otherwise, and a ≥ a_min;
//! - [`Dynamics::DeGroote2016`]: the tanh-smoothed blend of the two time constants;
//! - [`Dynamics::Recursive`]: Lloyd & Besier (2003) / CEINMS,
//!   u(t) = α·e(t) − β₁·u(t−1) − β₂·u(t−2), β₁ = C1 + C2, β₂ = C1·C2, α = 1 + β₁ + β₂.
//!
//! then an optional nonlinear [`Shape`] (exponential, or Manal & Buchanan's piecewise) and an
//! electromechanical delay d: the activation at time t is the dynamics' response at t − d (the
//! same as driving the dynamics with the excitation at t − d, since they are time-invariant; the
//! response is computed once and read at any delay, which calibration uses).
//!
//! **Sampling-rate independence.** Every model runs on an internal clock of at most
//! [`Activation::max_step_s`] (default 0.5 ms), with the excitation interpolated linearly
//! between its samples (each internal step uses the excitation at its end), and is read back
//! at the input's times. The first-order models use an
//! exact exponential update over each internal step (the time constant held at the step's
//! start), which stays between the current activation and the excitation for any step. The
//! recursive filter's C1, C2 are per-sample coefficients *at `reference_rate_hz`*: they are
//! converted to the two time constants τᵢ = −Δt_ref / ln(−Cᵢ) and rediscretised at the internal
//! step, so a configured filter gives the same activation whatever the EMG rate.
//!
//! ```
//! use myodyn_activation::Activation;
//! // A step of excitation to 1 held for 1 s: first-order dynamics reach full activation.
//! let excitation = vec![1.0; 1000];
//! let activation = Activation::default().simulate(&excitation, 1000.0)?;
//! assert!(activation[999] > 0.999);
//! assert!(activation.iter().all(|a| (0.0..=1.0).contains(a)));
//! # Ok::<(), myodyn_activation::ActivationError>(())
//! ```

#![warn(missing_docs)]
use std::f64::consts::FRAC_1_SQRT_2;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
/// Why activation dynamics cannot run.
pub enum ActivationError {
    #[error("activation parameter {name} = {value}: {expected}")]
    /// A parameter outside its range.
    Parameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    #[error("excitation sample {index} is {value}: expected a finite number")]
    /// An excitation sample is NaN or infinite.
    NonFinite {
        /// The sample's index.
        index: usize,
        /// Its value.
        value: f64,
    },
    #[error("sampling rate {0} Hz is not positive")]
    /// The sampling rate is not positive.
    Rate(f64),
}

/// The activation dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dynamics {
    /// No dynamics: activation = excitation (then shape and delay).
    None,
    /// Vilimek (2007): two first-order time constants, rise and fall.
    Vilimek {
        /// Time constant while excitation exceeds activation (s).
        rise_time_constant_s: f64,
        /// Time constant while it is below (s).
        fall_time_constant_s: f64,
    },
    /// Thelen (2003), as OpenSim's FirstOrderMuscleActivationDynamics.
    FirstOrder {
        /// Activation time constant (s).
        activation_time_constant_s: f64,
        /// Deactivation time constant (s).
        deactivation_time_constant_s: f64,
        /// The lowest activation (OpenSim's minimum_activation).
        minimum_activation: f64,
    },
    /// De Groote et al. (2016): smooth switch between the time constants.
    DeGroote2016 {
        /// Activation time constant (s).
        activation_time_constant_s: f64,
        /// Deactivation time constant (s).
        deactivation_time_constant_s: f64,
        /// The tanh smoothing b (0.1 in the paper's table; 10 recommended).
        smoothing: f64,
    },
    /// CEINMS's second-order recursive filter, u_t = α e_{t−d} − β₁ u_{t−1} − β₂ u_{t−2}.
    Recursive {
        /// C1 of β₁ = C1 + C2, β₂ = C1·C2 (−1 < C1 < 1).
        c1: f64,
        /// C2 (−1 < C2 < 1).
        c2: f64,
        /// Rate at which C1 and C2 are per-sample coefficients.
        reference_rate_hz: f64,
    },
}

impl Dynamics {
    /// The lowest activation the dynamics allow (the first-order model's minimum; 0 otherwise).
    pub fn minimum_activation(&self) -> f64 {
        match self {
            Dynamics::FirstOrder {
                minimum_activation, ..
            } => *minimum_activation,
            _ => 0.0,
        }
    }

    /// OpenSim's Thelen2003Muscle defaults.
    pub fn first_order_default() -> Dynamics {
        Dynamics::FirstOrder {
            activation_time_constant_s: 0.015,
            deactivation_time_constant_s: 0.050,
            minimum_activation: 0.01,
        }
    }
}

/// The nonlinear excitation-to-activation shape applied after the dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// a = u.
    Linear,
    /// a = (e^{A·u} − 1)/(e^{A} − 1), A ∈ [−3, 3], A ≠ 0 (CEINMS shape factor; Lloyd & Besier use [−3, 0)).
    Exponential {
        /// A.
        shape_factor: f64,
    },
    /// Manal & Buchanan (2003), A ∈ (0, 0.12]: logarithmic below x₀ = 0.3085 − A·cos 45°,
    /// linear from (x₀, y₀ = 0.3085 + A·sin 45°) to (1, 1); value and slope continuous at x₀.
    Piecewise {
        /// A.
        shape_factor: f64,
    },
}

impl Shape {
    /// Whether the parameters are within their ranges.
    pub fn validate(&self) -> Result<(), ActivationError> {
        match *self {
            Shape::Linear => Ok(()),
            Shape::Exponential { shape_factor } => {
                // Lloyd & Besier's range is [-3, 0); CEINMS's uncalibrated subjects start at
                // A = 0.1 (slightly convex), so small positive values are accepted too.
                if shape_factor.is_finite()
                    && shape_factor != 0.0
                    && (-3.0 - 1e-12..=3.0).contains(&shape_factor)
                {
                    Ok(())
                } else {
                    Err(ActivationError::Parameter {
                        name: "shape_factor",
                        value: shape_factor,
                        expected: "the exponential shape factor A must lie in [-3, 3] and not be 0 (use shape = \"linear\")",
                    })
                }
            }
            Shape::Piecewise { shape_factor } => {
                if shape_factor > 0.0 && shape_factor <= 0.12 {
                    Ok(())
                } else {
                    Err(ActivationError::Parameter {
                        name: "shape_factor",
                        value: shape_factor,
                        expected: "the piecewise shape factor A must lie in (0, 0.12]",
                    })
                }
            }
        }
    }

    /// Apply the shape to a neural activation u ∈ [0, 1].
    pub fn apply(&self, u: f64) -> f64 {
        self.prepare().apply(u)
    }

    /// The shape with its constants computed once, for applying it to a whole series.
    fn prepare(&self) -> PreparedShape {
        match *self {
            Shape::Linear => PreparedShape::Linear,
            Shape::Exponential { shape_factor } => PreparedShape::Exponential {
                shape_factor,
                denominator: shape_factor.exp_m1(),
            },
            Shape::Piecewise { shape_factor } => {
                PreparedShape::Piecewise(PiecewiseShape::new(shape_factor))
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum PreparedShape {
    Linear,
    Exponential { shape_factor: f64, denominator: f64 },
    Piecewise(PiecewiseShape),
}

impl PreparedShape {
    fn apply(&self, u: f64) -> f64 {
        match *self {
            PreparedShape::Linear => u,
            PreparedShape::Exponential {
                shape_factor,
                denominator,
            } => (shape_factor * u).exp_m1() / denominator,
            PreparedShape::Piecewise(p) => p.apply(u),
        }
    }
}

/// The Manal & Buchanan curve's constants for one shape factor.
#[derive(Debug, Clone, Copy)]
struct PiecewiseShape {
    x0: f64,
    slope: f64,
    intercept: f64,
    log_scale: f64,
    log_rate: f64,
}

impl PiecewiseShape {
    fn new(shape_factor: f64) -> Self {
        let x0 = 0.3085 - shape_factor * FRAC_1_SQRT_2;
        let y0 = 0.3085 + shape_factor * FRAC_1_SQRT_2;
        let slope = (1.0 - y0) / (1.0 - x0);
        let intercept = 1.0 - slope;
        // Log part d·ln(c·u + 1) through (x0, y0) with slope m there:
        // d·c/(c·x0 + 1) = m and d·ln(c·x0 + 1) = y0  ⇒  y0·c = m·(c·x0 + 1)·ln(c·x0 + 1).
        // Solve for c by bisection (the left side minus the right is monotone in c > 0).
        let residual = |c: f64| m_ln(c, x0, slope) - y0 * c;
        let (mut lo, mut hi) = (1e-9, 1.0);
        while residual(hi) < 0.0 && hi < 1e12 {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if residual(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let c = 0.5 * (lo + hi);
        let d = y0 / (c * x0).ln_1p();
        PiecewiseShape {
            x0,
            slope,
            intercept,
            log_scale: d,
            log_rate: c,
        }
    }

    fn apply(&self, u: f64) -> f64 {
        if u < self.x0 {
            self.log_scale * (self.log_rate * u).ln_1p()
        } else {
            self.slope * u + self.intercept
        }
    }
}

fn m_ln(c: f64, x0: f64, m: f64) -> f64 {
    m * (c * x0 + 1.0) * (c * x0).ln_1p()
}

/// A configured activation model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Activation {
    /// Excitation → neural activation over time.
    pub dynamics: Dynamics,
    /// Neural activation → muscle activation.
    pub shape: Shape,
    /// Electromechanical delay d (s): activation at t is the dynamics' response at t − d.
    pub delay_s: f64,
    /// Longest internal integration step (s).
    pub max_step_s: f64,
}

impl Default for Activation {
    fn default() -> Self {
        Activation {
            dynamics: Dynamics::first_order_default(),
            shape: Shape::Linear,
            delay_s: 0.0,
            max_step_s: 0.0005,
        }
    }
}

/// A time constant of activation or deactivation: positive and at most 1 s. Muscles activate
/// in 5–20 ms and deactivate in 20–200 ms (Winters 1995; Thelen 2003 uses 15 and 50 ms); a
/// second is an order of magnitude beyond, where a value is in the wrong unit.
fn time_constant(name: &'static str, value: f64) -> Result<(), ActivationError> {
    if value.is_finite() && value > 0.0 && value <= 1.0 {
        Ok(())
    } else {
        Err(ActivationError::Parameter {
            name,
            value,
            expected: "a time constant must lie in (0, 1] s (muscles: 5–200 ms)",
        })
    }
}

/// The longest electromechanical delay accepted (s): measured delays are 10–100 ms (Cavanagh &
/// Komi 1979; Lloyd & Besier 2003 calibrate within 10–100 ms).
pub const MAX_DELAY_S: f64 = 0.5;

impl Activation {
    /// Whether every part is within its range.
    pub fn validate(&self) -> Result<(), ActivationError> {
        self.shape.validate()?;
        if !(self.delay_s.is_finite() && self.delay_s >= 0.0 && self.delay_s <= MAX_DELAY_S) {
            return Err(ActivationError::Parameter {
                name: "delay_s",
                value: self.delay_s,
                expected:
                    "the electromechanical delay must lie in [0, 0.5] s (measured: 10–100 ms)",
            });
        }
        if !(self.max_step_s.is_finite() && self.max_step_s > 0.0 && self.max_step_s <= 0.01) {
            return Err(ActivationError::Parameter {
                name: "max_step_s",
                value: self.max_step_s,
                expected: "the integration step must lie in (0, 0.01] s",
            });
        }
        match self.dynamics {
            Dynamics::None => Ok(()),
            Dynamics::Vilimek {
                rise_time_constant_s,
                fall_time_constant_s,
            } => {
                time_constant("rise_time_constant_s", rise_time_constant_s)?;
                time_constant("fall_time_constant_s", fall_time_constant_s)
            }
            Dynamics::FirstOrder {
                activation_time_constant_s,
                deactivation_time_constant_s,
                minimum_activation,
            } => {
                time_constant("activation_time_constant_s", activation_time_constant_s)?;
                time_constant("deactivation_time_constant_s", deactivation_time_constant_s)?;
                if (0.0..1.0).contains(&minimum_activation) {
                    Ok(())
                } else {
                    Err(ActivationError::Parameter {
                        name: "minimum_activation",
                        value: minimum_activation,
                        expected: "must lie in [0, 1)",
                    })
                }
            }
            Dynamics::DeGroote2016 {
                activation_time_constant_s,
                deactivation_time_constant_s,
                smoothing,
            } => {
                time_constant("activation_time_constant_s", activation_time_constant_s)?;
                time_constant("deactivation_time_constant_s", deactivation_time_constant_s)?;
                if !(smoothing.is_finite() && smoothing > 0.0 && smoothing <= 1000.0) {
                    return Err(ActivationError::Parameter {
                        name: "smoothing",
                        value: smoothing,
                        expected: "must lie in (0, 1000] (De Groote et al. use 10)",
                    });
                }
                Ok(())
            }
            Dynamics::Recursive {
                c1,
                c2,
                reference_rate_hz,
            } => {
                for (name, c) in [("c1", c1), ("c2", c2)] {
                    if !(c > -1.0 && c < 0.0) {
                        return Err(ActivationError::Parameter {
                            name,
                            value: c,
                            expected:
                                "C1 and C2 must lie in (-1, 0) (CEINMS bounds: [-0.95, -0.05])",
                        });
                    }
                }
                if !(reference_rate_hz.is_finite()
                    && reference_rate_hz > 0.0
                    && reference_rate_hz <= 1e6)
                {
                    return Err(ActivationError::Parameter {
                        name: "reference_rate_hz",
                        value: reference_rate_hz,
                        expected: "must lie in (0, 1e6] Hz",
                    });
                }
                Ok(())
            }
        }
    }

    /// Activation at the times of `excitation`, sampled uniformly at `rate_hz`. The state starts
    /// at rest with the first excitation (steady state), so there is no start-up transient.
    pub fn simulate(&self, excitation: &[f64], rate_hz: f64) -> Result<Vec<f64>, ActivationError> {
        let response = self.respond(excitation, rate_hz)?;
        Ok(self.read(&response))
    }

    /// The dynamics' response to `excitation` (sampled at `rate_hz`) on the internal clock,
    /// before the delay and the shape: [`Self::read`] turns it into activation. Calibration
    /// keeps it across candidates that change only the delay or the shape factor.
    pub fn respond(
        &self,
        excitation: &[f64],
        rate_hz: f64,
    ) -> Result<DynamicsResponse, ActivationError> {
        respond_together(&[(self, excitation)], rate_hz)
            .pop()
            .expect("one response per model")
    }

    /// The internal steps per excitation sample at `rate_hz`, after checking the model, the
    /// rate and the excitation.
    fn substeps(&self, excitation: &[f64], rate_hz: f64) -> Result<usize, ActivationError> {
        self.validate()?;
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(ActivationError::Rate(rate_hz));
        }
        if let Some((index, &value)) = excitation.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ActivationError::NonFinite { index, value });
        }
        Ok((1.0 / rate_hz / self.max_step_s).ceil().max(1.0) as usize)
    }

    /// Activation at the response's sample times: the response d = `delay_s` earlier (at rest
    /// before the first sample), linearly between internal steps, through the shape. For
    /// time-invariant dynamics, delaying the response is delaying the excitation.
    pub fn read(&self, response: &DynamicsResponse) -> Vec<f64> {
        let steps_per_s = response.rate_hz * response.substeps as f64;
        let shape = self.shape.prepare();
        let last = response.values.len().saturating_sub(1);
        (0..response.samples)
            .map(|k| {
                let x = (k * response.substeps) as f64 - self.delay_s * steps_per_s;
                let value = if x <= 0.0 {
                    response.values[0]
                } else if (x - x.round()).abs() < 1e-9 {
                    // A delay of whole internal steps reads the response exactly.
                    response.values[(x.round() as usize).min(last)]
                } else {
                    let j = (x.floor() as usize).min(last);
                    let w = x - j as f64;
                    let next = response.values[(j + 1).min(last)];
                    response.values[j] + w * (next - response.values[j])
                };
                shape.apply(value)
            })
            .collect()
    }
}

/// The dynamics' response to one excitation on the internal clock (see
/// [`Activation::respond`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicsResponse {
    /// Activation before delay and shape, every internal step from the first sample.
    values: Vec<f64>,
    /// Internal steps per excitation sample.
    substeps: usize,
    rate_hz: f64,
    samples: usize,
}

impl DynamicsResponse {
    /// How many internal steps it holds (its size in memory is 8 bytes each).
    pub fn internal_steps(&self) -> usize {
        self.values.len()
    }
}

/// Models integrated in lock-step by [`respond_together`].
const LANES: usize = 4;

/// First-order models integrated in lock-step: four vectors of four, so that the processor
/// overlaps four chains of vector operations (one vector alone waits on its own chain).
const FIRST_ORDER_LANES: usize = 16;

/// Each model's [`Activation::respond`] to its excitation, all sampled at `rate_hz`: the same
/// responses bit for bit, computed side by side where their lengths, internal steps and kind
/// of dynamics agree — up to 16 first-order models at once (in vectors),
/// up to four of the others. One response's steps form a chain (each exponential waits for the
/// state before it); independent chains side by side let the processor overlap them. The
/// calibration of time constants integrates every muscle's response for every candidate:
/// 3× faster this way on the lower-limb example (docs/PERFORMANCE.md).
pub fn respond_together(
    lanes: &[(&Activation, &[f64])],
    rate_hz: f64,
) -> Vec<Result<DynamicsResponse, ActivationError>> {
    let mut responses: Vec<Option<Result<DynamicsResponse, ActivationError>>> =
        (0..lanes.len()).map(|_| None).collect();
    // The valid lanes, grouped by (samples, internal steps per sample, first-order dynamics)
    // in order of appearance.
    let mut groups: Vec<((usize, usize, bool), Vec<usize>)> = Vec::new();
    for (i, (model, excitation)) in lanes.iter().enumerate() {
        match model.substeps(excitation, rate_hz) {
            Err(e) => responses[i] = Some(Err(e)),
            Ok(substeps) => {
                let first_order = matches!(model.dynamics, Dynamics::FirstOrder { .. });
                let shape = (excitation.len(), substeps, first_order);
                match groups.iter_mut().find(|(s, _)| *s == shape) {
                    Some((_, members)) => members.push(i),
                    None => groups.push((shape, vec![i])),
                }
            }
        }
    }
    for ((samples, substeps, first_order), members) in groups {
        let width = if first_order {
            FIRST_ORDER_LANES
        } else {
            LANES
        };
        for chunk in members.chunks(width) {
            let steps = integrate_lanes(
                chunk.iter().map(|&i| (&lanes[i].0.dynamics, lanes[i].1)),
                samples,
                substeps,
                1.0 / rate_hz / substeps as f64,
            );
            for (&i, values) in chunk.iter().zip(steps) {
                responses[i] = Some(Ok(DynamicsResponse {
                    values,
                    substeps,
                    rate_hz,
                    samples,
                }));
            }
        }
    }
    responses
        .into_iter()
        .map(|r| r.expect("every lane answered"))
        .collect()
}

/// The internal steps of up to [`LANES`] dynamics ([`FIRST_ORDER_LANES`] first-order ones), each driven by its excitation of `samples`
/// samples, in lock-step: `substeps` steps of `h` seconds per sample, the excitation linear
/// in between. The state starts at rest with the first excitation (steady state).
fn integrate_lanes<'a>(
    lanes: impl Iterator<Item = (&'a Dynamics, &'a [f64])>,
    samples: usize,
    substeps: usize,
    h: f64,
) -> Vec<Vec<f64>> {
    let lanes: Vec<(&Dynamics, &[f64])> = lanes.collect();
    if let Some(values) = first_order_lanes(&lanes, samples, substeps, h) {
        return values;
    }
    let count = lanes.len();
    debug_assert!(count <= LANES);
    let mut values: Vec<Vec<f64>> = (0..count)
        .map(|_| Vec::with_capacity(samples.saturating_sub(1) * substeps + 1))
        .collect();
    if samples == 0 {
        return values;
    }
    let mut states = [State::Activation(0.0); LANES];
    for (l, (dynamics, excitation)) in lanes.iter().enumerate() {
        states[l] = State::rest(dynamics, excitation[0]);
        values[l].push(states[l].activation());
    }
    for k in 1..samples {
        for s in 1..=substeps {
            // The excitation at the end of the internal step, as the CEINMS recursion uses
            // e(t) for u(t): at its reference rate the recursive model is CEINMS's exactly.
            let w = s as f64 / substeps as f64;
            for (l, (dynamics, excitation)) in lanes.iter().enumerate() {
                let u = excitation[k - 1] + w * (excitation[k] - excitation[k - 1]);
                states[l].advance(dynamics, u, h);
                values[l].push(states[l].activation());
            }
        }
    }
    values
}

/// One internal step of Thelen's first-order dynamics (OpenSim's
/// FirstOrderMuscleActivationDynamics): ȧ = (target − a)/τ with τ = τ_a·(0.5 + 1.5a) while
/// activating and τ_d/(0.5 + 1.5a) while deactivating, integrated exactly with τ held over the
/// step, a ← target + (a − target)·e^(−h/τ). `h_over_ta` = h/τ_a and `h_over_td` = h/τ_d. Both
/// exponents are formed and one chosen, and the exponential is [`exp_of_negative`]: no branch
/// and no library call, so that [`first_order_lanes`] runs four muscles in one vector.
#[inline(always)]
fn first_order_step(a: f64, u: f64, h_over_ta: f64, h_over_td: f64, minimum: f64) -> f64 {
    let target = if u > minimum { u } else { minimum };
    let z = 0.5 + 1.5 * a;
    let rising = h_over_ta / z;
    let falling = h_over_td * z;
    let exponent = if target > a { rising } else { falling };
    let next = target + (a - target) * exp_of_negative(-exponent);
    if next > minimum {
        next
    } else {
        minimum
    }
}

/// 1/n! for n = 0..=13, the Taylor coefficients of e^r.
const INVERSE_FACTORIALS: [f64; 14] = {
    let mut c = [1.0; 14];
    let mut n = 1;
    while n < 14 {
        c[n] = c[n - 1] / n as f64;
        n += 1;
    }
    c
};

/// e^x for x ≤ 0, within 2 ulp of the correctly rounded value (test:
/// `the_exponential_is_within_two_ulp`), without branches: x = k·ln 2 + r with k the nearest
/// integer to x/ln 2 and |r| ≤ ln 2 / 2 (ln 2 in two parts, Cody and Waite, so k·ln 2 is exact),
/// e^r by its Taylor series to r^13/13! (the remainder below 10^-17; Estrin's scheme), times 2^k built from k's
/// bits. Below −700 it returns e^−700 (≈ 10^−304): the caller multiplies it by a difference of
/// activations, where anything below 10^-300 is zero.
#[inline(always)]
fn exp_of_negative(x: f64) -> f64 {
    // fdlibm's split of ln 2: the high part's low 21 bits are zero, so k·LN2_HIGH is exact.
    const LN2_HIGH: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LOW: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    // 1.5·2^52: adding it rounds to an integer, which then sits in the sum's low bits.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let x = if x > -700.0 { x } else { -700.0 };
    let shifted = x * std::f64::consts::LOG2_E + ROUND;
    let k = shifted - ROUND;
    let r = (x - k * LN2_HIGH) - k * LN2_LOW;
    // Estrin's scheme: pairs, then pairs of pairs — four multiplications deep instead of
    // Horner's thirteen, which would be the step's critical path.
    let c = &INVERSE_FACTORIALS;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let low = (c[0] + c[1] * r + (c[2] + c[3] * r) * r2)
        + (c[4] + c[5] * r + (c[6] + c[7] * r) * r2) * r4;
    let high = (c[8] + c[9] * r + (c[10] + c[11] * r) * r2) + (c[12] + c[13] * r) * r4;
    let series = low + high * r8;
    let k_bits = (shifted.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
    series * f64::from_bits(((k_bits + 1023) as u64) << 52)
}

/// [`integrate_lanes`] for lanes that are all first-order dynamics (None otherwise): the
/// same steps as [`State::advance`]'s ([`first_order_step`]), laid out lane by lane in arrays
/// so that the compiler computes four lanes in each vector — with AVX2 where the processor
/// has it, the same IEEE operations either way, so the results do not depend on the machine.
fn first_order_lanes(
    lanes: &[(&Dynamics, &[f64])],
    samples: usize,
    substeps: usize,
    h: f64,
) -> Option<Vec<Vec<f64>>> {
    if lanes
        .iter()
        .any(|(dynamics, _)| !matches!(dynamics, Dynamics::FirstOrder { .. }))
    {
        return None;
    }
    if samples == 0 {
        return Some(vec![Vec::new(); lanes.len()]);
    }
    // As many vectors of four as the lanes need.
    Some(match lanes.len() {
        0..=4 => first_order_width::<4>(lanes, samples, substeps, h),
        5..=8 => first_order_width::<8>(lanes, samples, substeps, h),
        9..=12 => first_order_width::<12>(lanes, samples, substeps, h),
        _ => first_order_width::<FIRST_ORDER_LANES>(lanes, samples, substeps, h),
    })
}

/// [`first_order_lanes`] in `W` lanes (at least as many as `lanes`).
fn first_order_width<const W: usize>(
    lanes: &[(&Dynamics, &[f64])],
    samples: usize,
    substeps: usize,
    h: f64,
) -> Vec<Vec<f64>> {
    let mut h_over_ta = [1.0; W];
    let mut h_over_td = [1.0; W];
    let mut minimum = [0.0; W];
    for (l, (dynamics, _)) in lanes.iter().enumerate() {
        if let Dynamics::FirstOrder {
            activation_time_constant_s,
            deactivation_time_constant_s,
            minimum_activation,
        } = **dynamics
        {
            h_over_ta[l] = h / activation_time_constant_s;
            h_over_td[l] = h / deactivation_time_constant_s;
            minimum[l] = minimum_activation;
        }
    }
    // Lanes past the last repeat its excitation: computed, not kept.
    let excitations: [&[f64]; W] = std::array::from_fn(|l| lanes[l.min(lanes.len() - 1)].1);
    // Every step is written by the kernel: the series are not zeroed first (that took a tenth
    // of a time-constant calibration).
    let length = (samples - 1) * substeps + 1;
    let mut steps: Vec<Vec<f64>> = (0..lanes.len())
        .map(|_| Vec::with_capacity(length))
        .collect();
    let inputs = FirstOrderLanes {
        excitations,
        h_over_ta,
        h_over_td,
        minimum,
        substeps,
    };
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { first_order_kernel_avx2(&inputs, &mut steps) };
        } else {
            first_order_kernel(&inputs, &mut steps);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    first_order_kernel(&inputs, &mut steps);
    for series in &mut steps {
        // SAFETY: the kernel wrote all `length` steps of every series (the first, then
        // `substeps` per later sample) into its spare capacity.
        unsafe { series.set_len(length) };
    }
    steps
}

/// What [`first_order_kernel`] integrates: W lanes' excitations and constants.
struct FirstOrderLanes<'a, const W: usize> {
    excitations: [&'a [f64]; W],
    h_over_ta: [f64; W],
    h_over_td: [f64; W],
    minimum: [f64; W],
    substeps: usize,
}

/// [`first_order_kernel`] compiled for AVX2 (four lanes per instruction).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn first_order_kernel_avx2<const W: usize>(
    inputs: &FirstOrderLanes<'_, W>,
    steps: &mut [Vec<f64>],
) {
    first_order_kernel(inputs, steps)
}

/// The steps of the first-order lanes, written into the spare capacity of one series per lane
/// kept (`steps`), starting at rest with the first excitation.
#[inline(always)]
fn first_order_kernel<const W: usize>(inputs: &FirstOrderLanes<'_, W>, steps: &mut [Vec<f64>]) {
    let FirstOrderLanes {
        excitations,
        h_over_ta,
        h_over_td,
        minimum,
        substeps,
    } = inputs;
    let samples = excitations[0].len();
    let mut a: [f64; W] = std::array::from_fn(|l| excitations[l][0].max(minimum[l]));
    for (series, &first) in steps.iter_mut().zip(&a) {
        series.spare_capacity_mut()[0].write(first);
    }
    let mut at = 1;
    for k in 1..samples {
        let before: [f64; W] = std::array::from_fn(|l| excitations[l][k - 1]);
        let change: [f64; W] = std::array::from_fn(|l| excitations[l][k] - before[l]);
        for s in 1..=*substeps {
            let w = s as f64 / *substeps as f64;
            for l in 0..W {
                let u = before[l] + w * change[l];
                a[l] = first_order_step(a[l], u, h_over_ta[l], h_over_td[l], minimum[l]);
            }
            for (series, &value) in steps.iter_mut().zip(&a) {
                series.spare_capacity_mut()[at].write(value);
            }
            at += 1;
        }
    }
}

/// Integration state of one model.
#[derive(Debug, Clone, Copy)]
enum State {
    Activation(f64),
    /// Two cascaded first-order lags: the continuous form of the recursive filter.
    Recursive {
        first: f64,
        second: f64,
    },
}

impl State {
    fn rest(dynamics: &Dynamics, u: f64) -> State {
        match *dynamics {
            Dynamics::Recursive { .. } => State::Recursive {
                first: u,
                second: u,
            },
            Dynamics::FirstOrder {
                minimum_activation, ..
            } => State::Activation(u.max(minimum_activation)),
            _ => State::Activation(u),
        }
    }

    fn activation(&self) -> f64 {
        match *self {
            State::Activation(a) => a,
            State::Recursive { second, .. } => second,
        }
    }

    fn advance(&mut self, dynamics: &Dynamics, u: f64, h: f64) {
        // All first-order forms are ȧ = (target − a)/τ over the step, integrated exactly with τ
        // held: a ← target + (a − target)·exp(−h/τ).
        let relax = |a: f64, target: f64, tau: f64| target + (a - target) * (-h / tau).exp();
        *self = match (*self, *dynamics) {
            (State::Activation(_), Dynamics::None) => State::Activation(u),
            (
                State::Activation(a),
                Dynamics::Vilimek {
                    rise_time_constant_s: rise,
                    fall_time_constant_s: fall,
                },
            ) => {
                // ȧ = (u²/τr + u/τf) − a·(u/τr + 1/τf): linear in a, steady state u.
                let rate = u / rise + 1.0 / fall;
                State::Activation(relax(a, u, 1.0 / rate))
            }
            (
                State::Activation(a),
                Dynamics::FirstOrder {
                    activation_time_constant_s: ta,
                    deactivation_time_constant_s: td,
                    minimum_activation,
                },
            ) => State::Activation(first_order_step(a, u, h / ta, h / td, minimum_activation)),
            (
                State::Activation(a),
                Dynamics::DeGroote2016 {
                    activation_time_constant_s: ta,
                    deactivation_time_constant_s: td,
                    smoothing,
                },
            ) => {
                let f = 0.5 * (smoothing * (u - a)).tanh();
                let z = 0.5 + 1.5 * a;
                let rate = (f + 0.5) / (ta * z) + (0.5 - f) * z / td;
                State::Activation(relax(a, u, 1.0 / rate))
            }
            (
                State::Recursive { first, second },
                Dynamics::Recursive {
                    c1,
                    c2,
                    reference_rate_hz,
                },
            ) => {
                let tau = |c: f64| -1.0 / (reference_rate_hz * (-c).ln());
                let first = relax(first, u, tau(c1));
                let second = relax(second, first, tau(c2));
                State::Recursive { first, second }
            }
            (state, _) => state,
        }
    }
}

/// The CEINMS recursive filter exactly as published, per sample at the data's own rate (no
/// rate conversion): for comparison with CEINMS, and to show why myodyn converts C1, C2.
pub fn recursive_filter_per_sample(excitation: &[f64], c1: f64, c2: f64) -> Vec<f64> {
    let beta1 = c1 + c2;
    let beta2 = c1 * c2;
    let alpha = 1.0 + beta1 + beta2;
    let mut out = Vec::with_capacity(excitation.len());
    let (mut u1, mut u2) = match excitation.first() {
        Some(&e) => (e, e),
        None => return out,
    };
    for &e in excitation {
        let u = alpha * e - beta1 * u1 - beta2 * u2;
        out.push(u);
        u2 = u1;
        u1 = u;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step_input(rate: f64, seconds: f64, on_at: f64) -> Vec<f64> {
        (0..(rate * seconds) as usize)
            .map(|i| if i as f64 / rate >= on_at { 1.0 } else { 0.0 })
            .collect()
    }

    #[test]
    fn ceinms_exponential_shape_value() {
        let a = Shape::Exponential { shape_factor: -1.0 }.apply(0.5);
        assert!((a - 0.6224593312).abs() < 1e-10, "{a}");
    }

    #[test]
    fn piecewise_shape_is_continuous_and_ends_at_one() {
        let shape = Shape::Piecewise { shape_factor: 0.1 };
        let p = PiecewiseShape::new(0.1);
        let below = shape.apply(p.x0 - 1e-9);
        let above = shape.apply(p.x0 + 1e-9);
        assert!((below - above).abs() < 1e-7);
        let slope_below = (shape.apply(p.x0 - 1e-6) - shape.apply(p.x0 - 2e-6)) / 1e-6;
        assert!((slope_below - p.slope).abs() < 1e-4);
        assert!((shape.apply(1.0) - 1.0).abs() < 1e-12);
        assert!(shape.apply(0.0).abs() < 1e-12);
        assert!(
            shape.apply(0.2) > 0.2,
            "a positive A lifts small excitations"
        );
    }

    #[test]
    fn vilimek_step_response_is_exponential_with_rate_one_over_rise_plus_fall() {
        // u = 1 from rest: ȧ = (1 − a)(1/τr + 1/τf): a(t) = 1 − exp(−t (1/τr + 1/τf)).
        let (rise, fall) = (0.02, 0.04);
        let model = Activation {
            dynamics: Dynamics::Vilimek {
                rise_time_constant_s: rise,
                fall_time_constant_s: fall,
            },
            ..Activation::default()
        };
        let rate = 1000.0;
        let u = step_input(rate, 0.3, 0.0);
        let mut u = u;
        u[0] = 0.0;
        let a = model.simulate(&u, rate).unwrap();
        for (i, &ai) in a.iter().enumerate().skip(1) {
            let t = i as f64 / rate;
            let exact = 1.0 - (-t * (1.0 / rise + 1.0 / fall)).exp();
            // The excitation is linearly interpolated from 0 to 1 over the first sample.
            assert!(
                (ai - exact).abs() < 0.03 * (-t / 0.02f64).exp() + 1e-12,
                "t = {t}: {ai} vs {exact}"
            );
        }
        // Falling from 1 with u = 0: ȧ = −a/τf.
        let mut down = vec![1.0; 301];
        for v in down.iter_mut().skip(1) {
            *v = 0.0;
        }
        let a = model.simulate(&down, rate).unwrap();
        let t = 0.2;
        assert!((a[200] - (-t / fall).exp()).abs() < 0.02 * (-t / fall).exp());
    }

    #[test]
    fn first_order_deactivation_from_full_matches_its_analytic_solution() {
        // With u = 0 below a: ȧ = −a(0.5 + 1.5a)/τd, whose solution is
        // t(a) = τd/0.5 · ln[(a0 (0.5 + 1.5 a))/(a (0.5 + 1.5 a0))]. Minimum activation 0 here.
        let td = 0.05;
        let model = Activation {
            dynamics: Dynamics::FirstOrder {
                activation_time_constant_s: 0.015,
                deactivation_time_constant_s: td,
                minimum_activation: 0.0,
            },
            max_step_s: 1e-5,
            ..Activation::default()
        };
        let rate = 1000.0;
        let mut u = vec![0.0; 200];
        u[0] = 1.0;
        let a = model.simulate(&u, rate).unwrap();
        for &i in &[20usize, 50, 100, 199] {
            let ai = a[i];
            let t_exact = td / 0.5 * ((1.0 * (0.5 + 1.5 * ai)) / (ai * (0.5 + 1.5))).ln();
            // The excitation ramps from 1 to 0 over the first millisecond.
            let t = i as f64 / rate - 0.0005;
            assert!(
                (t - t_exact).abs() < 2e-5,
                "a = {ai}: t = {t}, analytic {t_exact}"
            );
        }
    }

    #[test]
    fn recursive_at_its_reference_rate_is_ceinms_exactly() {
        let (c1, c2) = (-0.5, -0.3);
        let model = Activation {
            dynamics: Dynamics::Recursive {
                c1,
                c2,
                reference_rate_hz: 100.0,
            },
            max_step_s: 0.01,
            ..Activation::default()
        };
        let e: Vec<f64> = (0..200)
            .map(|i| (0.5 + 0.5 * (i as f64 * 0.13).sin()).powi(2))
            .collect();
        let ours = model.simulate(&e, 100.0).unwrap();
        let ceinms = recursive_filter_per_sample(&e, c1, c2);
        for (a, b) in ours.iter().zip(&ceinms) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    fn smooth_excitation(rate: f64) -> Vec<f64> {
        (0..(rate * 2.0) as usize)
            .map(|i| {
                let t = i as f64 / rate;
                0.45 + 0.4
                    * (2.0 * std::f64::consts::PI * 1.5 * t).sin()
                    * (2.0 * std::f64::consts::PI * 0.4 * t).cos()
            })
            .collect()
    }

    #[test]
    fn same_excitation_at_100_and_2000_hz_gives_the_same_activation() {
        let models = [
            Dynamics::Vilimek {
                rise_time_constant_s: 0.02,
                fall_time_constant_s: 0.04,
            },
            Dynamics::first_order_default(),
            Dynamics::DeGroote2016 {
                activation_time_constant_s: 0.015,
                deactivation_time_constant_s: 0.06,
                smoothing: 10.0,
            },
            Dynamics::Recursive {
                c1: -0.6,
                c2: -0.4,
                reference_rate_hz: 100.0,
            },
        ];
        for dynamics in models {
            let model = Activation {
                dynamics,
                shape: Shape::Exponential { shape_factor: -1.5 },
                delay_s: 0.03,
                ..Activation::default()
            };
            let slow = model.simulate(&smooth_excitation(100.0), 100.0).unwrap();
            let fast = model.simulate(&smooth_excitation(2000.0), 2000.0).unwrap();
            let worst = slow
                .iter()
                .enumerate()
                .map(|(i, a)| (a - fast[i * 20]).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-3, "{dynamics:?}: {worst}");
        }
    }

    #[test]
    fn activation_stays_in_range_for_any_excitation_in_range() {
        let mut seed = 0x2545F4914F6CDD1Du64;
        let mut random = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for trial in 0..200 {
            // Every rate × dynamics × excitation kind (32 combinations) about six times.
            let rate = [50.0, 100.0, 1000.0, 2000.0][trial % 4];
            let jumpy = (trial / 16) % 2 == 0;
            let e: Vec<f64> = (0..300)
                .map(|_| {
                    let x = random();
                    if jumpy {
                        x.round()
                    } else {
                        x
                    }
                })
                .collect();
            let dynamics = [
                Dynamics::Vilimek {
                    rise_time_constant_s: 0.01 + 0.05 * random(),
                    fall_time_constant_s: 0.01 + 0.05 * random(),
                },
                Dynamics::first_order_default(),
                Dynamics::DeGroote2016 {
                    activation_time_constant_s: 0.015,
                    deactivation_time_constant_s: 0.06,
                    smoothing: 0.1 + 10.0 * random(),
                },
                Dynamics::Recursive {
                    c1: -0.05 - 0.9 * random(),
                    c2: -0.05 - 0.9 * random(),
                    reference_rate_hz: 100.0,
                },
            ][(trial / 4) % 4];
            for shape in [
                Shape::Linear,
                Shape::Exponential {
                    shape_factor: -3.0 * random().max(0.01),
                },
                Shape::Piecewise {
                    shape_factor: 0.12 * random().max(0.01),
                },
            ] {
                let model = Activation {
                    dynamics,
                    shape,
                    delay_s: 0.05 * random(),
                    ..Activation::default()
                };
                for a in model.simulate(&e, rate).unwrap() {
                    assert!(
                        (0.0..=1.0 + 1e-12).contains(&a),
                        "{dynamics:?} {shape:?}: {a}"
                    );
                }
            }
        }
    }

    #[test]
    fn delay_shifts_the_activation_later() {
        let model = Activation {
            dynamics: Dynamics::None,
            delay_s: 0.1,
            ..Activation::default()
        };
        let e: Vec<f64> = (0..100).map(|i| i as f64 / 100.0).collect();
        let a = model.simulate(&e, 100.0).unwrap();
        assert!(
            (a[50] - e[40]).abs() < 1e-12,
            "activation at t comes from excitation at t − d"
        );
        assert_eq!(a[5], e[0]);
    }

    #[test]
    fn delaying_the_response_is_delaying_the_excitation() {
        // A delay of three samples: the response read 30 ms late equals the dynamics driven by
        // the excitation shifted by three samples (held at its first value before).
        let e: Vec<f64> = (0..200)
            .map(|i| (0.5 + 0.45 * (i as f64 * 0.07).sin()).powi(3))
            .collect();
        let shifted: Vec<f64> = (0..200).map(|i| e[i.max(3) - 3]).collect();
        for dynamics in [
            Dynamics::first_order_default(),
            Dynamics::Recursive {
                c1: -0.6,
                c2: -0.4,
                reference_rate_hz: 100.0,
            },
        ] {
            let delayed = Activation {
                dynamics,
                shape: Shape::Exponential { shape_factor: -1.5 },
                delay_s: 0.03,
                ..Activation::default()
            };
            let undelayed = Activation {
                delay_s: 0.0,
                ..delayed
            };
            let a = delayed.simulate(&e, 100.0).unwrap();
            let b = undelayed.simulate(&shifted, 100.0).unwrap();
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                assert!((x - y).abs() < 1e-14, "{dynamics:?} sample {i}: {x} vs {y}");
            }
            // One response serves every delay and shape.
            let response = delayed.respond(&e, 100.0).unwrap();
            assert_eq!(delayed.read(&response), a);
        }
    }

    #[test]
    fn the_exponential_is_within_two_ulp() {
        // Against the standard library's exp over the whole range the first-order step uses
        // (uniform near 0, where the step's exponents are, and geometric out to −700).
        let mut worst = 0.0f64;
        let uniform = (0..200_000).map(|i| -(i as f64) * 1e-5);
        let geometric = (0..200_000).map(|i| -1e-12 * (700e12f64).powf(i as f64 / 199_999.0));
        for x in uniform.chain(geometric) {
            let expected = x.exp();
            let ulp = f64::from_bits(expected.to_bits() + 1) - expected;
            worst = worst.max((exp_of_negative(x) - expected).abs() / ulp);
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        assert_eq!(exp_of_negative(0.0), 1.0);
        assert_eq!(exp_of_negative(-1e4), exp_of_negative(-700.0));
    }

    #[test]
    fn vector_and_scalar_first_order_steps_agree_bit_for_bit() {
        // The kernel's lanes against State::advance one step at a time (the generic path), for
        // 1 to 16 lanes of different time constants: the same IEEE operations in both.
        let excitation = smooth_excitation(100.0);
        for count in [1, 3, 4, 5, 11, 16] {
            let models: Vec<Activation> = (0..count)
                .map(|l| Activation {
                    dynamics: Dynamics::FirstOrder {
                        activation_time_constant_s: 0.005 + 0.003 * l as f64,
                        deactivation_time_constant_s: 0.02 + 0.01 * l as f64,
                        minimum_activation: 0.01,
                    },
                    ..Activation::default()
                })
                .collect();
            let shifted: Vec<Vec<f64>> = (0..count)
                .map(|l| {
                    excitation
                        .iter()
                        .map(|e| (e * (1.0 - 0.03 * l as f64)).max(0.0))
                        .collect()
                })
                .collect();
            let lanes: Vec<(&Activation, &[f64])> = models
                .iter()
                .zip(&shifted)
                .map(|(m, e)| (m, e.as_slice()))
                .collect();
            let together = respond_together(&lanes, 100.0);
            for (l, ((model, e), response)) in lanes.iter().zip(&together).enumerate() {
                let substeps = 20;
                let h = 1.0 / 100.0 / substeps as f64;
                let mut state = State::rest(&model.dynamics, e[0]);
                let mut expected = vec![state.activation()];
                for k in 1..e.len() {
                    for s in 1..=substeps {
                        let w = s as f64 / substeps as f64;
                        state.advance(&model.dynamics, e[k - 1] + w * (e[k] - e[k - 1]), h);
                        expected.push(state.activation());
                    }
                }
                assert_eq!(
                    response.as_ref().unwrap().values,
                    expected,
                    "{count} lanes, lane {l}"
                );
            }
        }
    }

    #[test]
    fn responses_together_are_each_the_response_alone() {
        // Six lanes of three kinds of dynamics, two lengths and two internal step sizes, one
        // invalid: each lane's response is its own, bit for bit, and the invalid one reports
        // its own error.
        let thelen = Activation::default();
        let degroote = Activation {
            dynamics: Dynamics::DeGroote2016 {
                activation_time_constant_s: 0.015,
                deactivation_time_constant_s: 0.06,
                smoothing: 10.0,
            },
            ..Activation::default()
        };
        let recursive = Activation {
            dynamics: Dynamics::Recursive {
                c1: -0.5,
                c2: -0.4,
                reference_rate_hz: 100.0,
            },
            max_step_s: 0.002,
            ..Activation::default()
        };
        let long = smooth_excitation(100.0);
        let short: Vec<f64> = long[..150].iter().map(|e| 1.0 - e).collect();
        let mut bad = long.clone();
        bad[7] = f64::NAN;
        let lanes: Vec<(&Activation, &[f64])> = vec![
            (&thelen, &long),
            (&degroote, &short),
            (&recursive, &long),
            (&thelen, &bad),
            (&degroote, &long),
            (&thelen, &short),
            (&thelen, &long[..0]),
        ];
        let together = respond_together(&lanes, 100.0);
        for (k, ((model, excitation), response)) in lanes.iter().zip(&together).enumerate() {
            match (model.respond(excitation, 100.0), response) {
                (Ok(alone), Ok(with_others)) => assert_eq!(&alone, with_others, "lane {k}"),
                (Err(alone), Err(with_others)) => {
                    assert_eq!(alone.to_string(), with_others.to_string(), "lane {k}")
                }
                (alone, with_others) => panic!("lane {k}: {alone:?} against {with_others:?}"),
            }
        }
        assert!(together[3].is_err());
        // And alone is the analytic solution's model: the first lane matches `simulate`.
        assert_eq!(
            thelen.read(together[0].as_ref().unwrap()),
            thelen.simulate(&long, 100.0).unwrap()
        );
    }

    #[test]
    fn bad_parameters_are_named() {
        let model = Activation {
            dynamics: Dynamics::Recursive {
                c1: 0.2,
                c2: -0.3,
                reference_rate_hz: 100.0,
            },
            ..Activation::default()
        };
        let e = model.simulate(&[0.0, 1.0], 100.0).unwrap_err().to_string();
        assert!(e.contains("c1") && e.contains("0.2"), "{e}");
        let e = Activation::default()
            .simulate(&[0.0, f64::NAN], 100.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sample 1"), "{e}");
    }
}
