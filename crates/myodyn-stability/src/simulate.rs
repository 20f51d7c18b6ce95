//! The seed's two forward simulations, with force–velocity: the agonist–antagonist pair with a
//! mass between the muscles (Figure 5) and a fully active chain of elements in series (Figure 3).
//!
//! Pair: m·L⁰·l̈₁ = F_max·(F₂ − F₁), F_i = a_i·f_L(l_i)·f_V(ṽ_i) + f_P(l_i), ṽ₁ = l̇₁/v_max,
//! ṽ₂ = −ṽ₁ (l in L⁰, v_max in L⁰/s), classical Runge–Kutta with a fixed step.
//!
//! Chain: the seed gives the chain 1 kg in all, 10 g per node for 100 elements. With the
//! force–velocity damping of a 3 mm element (F_max·f_V′(0)/(v_max·L⁰) ≈ 9·10⁴ N·s/m) that mass
//! has a time constant of about 0.1 µs, so the nodes are treated as massless: every element
//! carries the same force F, each element's lengthening speed follows from its force–velocity
//! curve, ṽ_k = f_V⁻¹((F − f_P(l_k))/(a·f_L(l_k))), and F is the force at which the speeds add
//! up to zero (the total length is fixed). Runge–Kutta on the element lengths.

use crate::{force_velocity_with_slope, isometric_force_with_slope, pair::pair_equilibria};
use myodyn_muscle::Curves;

/// The seed's Figure 5 set-up; the defaults are the seed's values.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSimulation {
    /// Activation of muscle 1 (0–1). Default 0.98.
    pub activation_1: f64,
    /// Activation of muscle 2 (0–1). Default 0.91.
    pub activation_2: f64,
    /// l₁ + l₂ (L⁰). Default 2.1.
    pub total_length: f64,
    /// Where to look for the unstable equilibrium to start from: the equilibrium nearest this l₁
    /// (L⁰). Default 1.15.
    pub start_near_length_1: f64,
    /// Added to l₁ at the start (L⁰). Default 0.001 (0.1 % L⁰).
    pub perturbation: f64,
    /// L⁰ (m). Default 0.30.
    pub optimal_fiber_length_m: f64,
    /// F_max (N). Default 525.
    pub max_isometric_force_n: f64,
    /// v_max (L⁰/s). Default 10.
    pub max_contraction_velocity: f64,
    /// The point mass (kg). Default 1.
    pub mass_kg: f64,
    /// Simulated time (s). Default 20.
    pub duration_s: f64,
    /// Integration step (s). Default 1e-4 (the fibres' damping gives a time constant of ~1 ms).
    pub step_s: f64,
    /// Time between output frames (s). Default 0.01.
    pub output_interval_s: f64,
}

impl Default for PairSimulation {
    fn default() -> Self {
        PairSimulation {
            activation_1: 0.98,
            activation_2: 0.91,
            total_length: 2.1,
            start_near_length_1: 1.15,
            perturbation: 0.001,
            optimal_fiber_length_m: 0.30,
            max_isometric_force_n: 525.0,
            max_contraction_velocity: 10.0,
            mass_kg: 1.0,
            duration_s: 20.0,
            step_s: 1e-4,
            output_interval_s: 0.01,
        }
    }
}

/// A simulated pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTrajectory {
    /// The equilibrium the simulation started from, before the perturbation.
    pub start: crate::pair::PairEquilibrium,
    /// Every equilibrium of the pair at these activations and total length.
    pub equilibria: Vec<crate::pair::PairEquilibrium>,
    /// Output times (s).
    pub times: Vec<f64>,
    /// l₁ (L⁰); l₂ = total − l₁.
    pub length_1: Vec<f64>,
    /// F₁ (F_max), with force–velocity.
    pub force_1: Vec<f64>,
    /// F₂ (F_max), with force–velocity.
    pub force_2: Vec<f64>,
}

fn check(ok: bool, what: &str) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(what.to_string())
    }
}

/// Simulate the pair from its unstable equilibrium nearest `start_near_length_1`, perturbed.
/// Errors when the settings are not physical or there is no equilibrium to start from.
pub fn simulate_pair(curves: &Curves, s: &PairSimulation) -> Result<PairTrajectory, String> {
    let positive = [
        s.total_length,
        s.optimal_fiber_length_m,
        s.max_isometric_force_n,
        s.max_contraction_velocity,
        s.mass_kg,
        s.duration_s,
        s.step_s,
        s.output_interval_s,
    ];
    check(
        positive.iter().all(|v| v.is_finite() && *v > 0.0),
        "total length, L⁰, F_max, v_max, mass, duration, step and output interval must be positive and finite",
    )?;
    check(
        (0.0..=1.0).contains(&s.activation_1) && (0.0..=1.0).contains(&s.activation_2),
        "activations must lie in [0, 1]",
    )?;
    check(
        s.perturbation.is_finite() && s.perturbation.abs() < 0.1 * s.total_length,
        "the perturbation must be finite and under a tenth of the total length",
    )?;
    check(
        s.duration_s / s.step_s <= 1e8,
        "more than 1e8 integration steps",
    )?;
    let equilibria = pair_equilibria(curves, s.activation_1, s.activation_2, s.total_length, 1e-4);
    let start = *equilibria
        .iter()
        .min_by(|a, b| {
            (a.length_1 - s.start_near_length_1)
                .abs()
                .total_cmp(&(b.length_1 - s.start_near_length_1).abs())
        })
        .ok_or("the pair has no equilibrium at these activations and total length")?;
    let total = s.total_length;
    let v_max = s.max_contraction_velocity;
    let forces = |l1: f64, rate: f64| {
        let f = |a: f64, l: f64, v: f64| {
            let (active, _) = curves.active_force_length_with_slope(l);
            let (passive, _) = curves.passive_force_length_with_slope(l);
            a * active * force_velocity_with_slope(curves, v, a).0 + passive
        };
        (
            f(s.activation_1, l1, rate / v_max),
            f(s.activation_2, total - l1, -rate / v_max),
        )
    };
    // d/dt (l₁, l̇₁) in L⁰ and L⁰/s.
    let scale = s.max_isometric_force_n / (s.mass_kg * s.optimal_fiber_length_m);
    let derivative = |l1: f64, rate: f64| {
        let (f1, f2) = forces(l1, rate);
        (rate, scale * (f2 - f1))
    };
    let steps = (s.duration_s / s.step_s).round() as usize;
    let every = ((s.output_interval_s / s.step_s).round() as usize).max(1);
    let (mut l1, mut rate) = (start.length_1 + s.perturbation, 0.0);
    let mut out = PairTrajectory {
        start,
        equilibria: equilibria.clone(),
        times: Vec::new(),
        length_1: Vec::new(),
        force_1: Vec::new(),
        force_2: Vec::new(),
    };
    let record = |t: f64, l1: f64, rate: f64, out: &mut PairTrajectory| {
        let (f1, f2) = forces(l1, rate);
        out.times.push(t);
        out.length_1.push(l1);
        out.force_1.push(f1);
        out.force_2.push(f2);
    };
    record(0.0, l1, rate, &mut out);
    let dt = s.step_s;
    for step in 1..=steps {
        let k1 = derivative(l1, rate);
        let k2 = derivative(l1 + 0.5 * dt * k1.0, rate + 0.5 * dt * k1.1);
        let k3 = derivative(l1 + 0.5 * dt * k2.0, rate + 0.5 * dt * k2.1);
        let k4 = derivative(l1 + dt * k3.0, rate + dt * k3.1);
        l1 += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        rate += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        if !(l1.is_finite() && rate.is_finite()) || l1 <= 0.0 || l1 >= total {
            return Err(format!(
                "the pair left the admissible lengths at t = {:.4} s (l₁ = {l1})",
                step as f64 * dt
            ));
        }
        if step % every == 0 {
            record(step as f64 * dt, l1, rate, &mut out);
        }
    }
    Ok(out)
}

/// The seed's Figure 3 set-up; the defaults are the seed's values.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSimulation {
    /// Elements in series. Default 100.
    pub elements: usize,
    /// Activation of every element (0–1]. Default 1.
    pub activation: f64,
    /// Every element's initial length before the non-uniformity (L⁰ of an element). Default
    /// 1.15 (on the descending limb's dip); the seed's stable case is 0.85.
    pub initial_length: f64,
    /// Largest relative deviation of an element's initial length. Default 0.001 (±0.1 %).
    pub non_uniformity: f64,
    /// v_max (element L⁰/s). Default 10.
    pub max_contraction_velocity: f64,
    /// Simulated time (s). Default 5.
    pub duration_s: f64,
    /// Integration step (s). Default 0.002.
    pub step_s: f64,
    /// Time between output frames (s). Default 0.05.
    pub output_interval_s: f64,
    /// Seed of the non-uniformity (a xorshift generator; the same seed, the same chain).
    pub seed: u64,
}

impl Default for ChainSimulation {
    fn default() -> Self {
        ChainSimulation {
            elements: 100,
            activation: 1.0,
            initial_length: 1.15,
            non_uniformity: 0.001,
            max_contraction_velocity: 10.0,
            duration_s: 5.0,
            step_s: 0.002,
            output_interval_s: 0.05,
            seed: 2024,
        }
    }
}

/// A simulated chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainTrajectory {
    /// Output times (s).
    pub times: Vec<f64>,
    /// Element lengths (element L⁰), `lengths[frame][element]`.
    pub lengths: Vec<Vec<f64>>,
    /// The force every element carries (F_max), per frame.
    pub force: Vec<f64>,
}

impl ChainTrajectory {
    /// Longest minus shortest element at output frame `frame` (L⁰).
    pub fn spread(&self, frame: usize) -> f64 {
        let l = &self.lengths[frame];
        l.iter().copied().fold(f64::MIN, f64::max) - l.iter().copied().fold(f64::MAX, f64::min)
    }
}

/// ṽ with a·f_L·f_V(ṽ) = target (the force–velocity curve is increasing on [−1, 1]); safeguarded
/// Newton, clamped to [−1, 1]. Returns (ṽ, dṽ/d target).
fn velocity_for(
    curves: &Curves,
    activation: f64,
    gain: f64,
    target: f64,
    guess: f64,
) -> (f64, f64) {
    let (mut low, mut high) = (-1.0, 1.0);
    let f = |v: f64| {
        let (value, slope) = force_velocity_with_slope(curves, v, activation);
        (gain * value - target, gain * slope)
    };
    if f(low).0 >= 0.0 {
        return (low, 0.0);
    }
    if f(high).0 <= 0.0 {
        return (high, 0.0);
    }
    let mut v = guess.clamp(low, high);
    for _ in 0..100 {
        let (r, slope) = f(v);
        if r < 0.0 {
            low = v;
        } else {
            high = v;
        }
        let mut next = if slope > 0.0 { v - r / slope } else { f64::NAN };
        if !(next > low && next < high) {
            next = 0.5 * (low + high);
        }
        if (next - v).abs() < 1e-14 || high - low < 1e-14 {
            v = next;
            break;
        }
        v = next;
    }
    let slope = f(v).1;
    (v, if slope > 0.0 { 1.0 / slope } else { 0.0 })
}

/// Element speeds ṽ_k (L⁰·v_max units) at lengths `lengths`, and the common force: F is solved
/// so that Σ ṽ_k = 0 (safeguarded Newton in F, started from `force_guess`).
fn chain_speeds(
    curves: &Curves,
    activation: f64,
    lengths: &[f64],
    force_guess: f64,
    speeds: &mut [f64],
) -> f64 {
    let terms: Vec<(f64, f64)> = lengths
        .iter()
        .map(|&l| {
            let (active, _) = curves.active_force_length_with_slope(l);
            let (passive, _) = curves.passive_force_length_with_slope(l);
            (activation * active, passive)
        })
        .collect();
    let total = |force: f64, speeds: &mut [f64]| {
        let (mut sum, mut slope) = (0.0, 0.0);
        for ((gain, passive), v) in terms.iter().zip(speeds.iter_mut()) {
            let (speed, d) = velocity_for(curves, activation, *gain, force - passive, *v);
            *v = speed;
            sum += speed;
            slope += d;
        }
        (sum, slope)
    };
    // Bracket: every element at −v_max gives the smallest force, every one at +v_max the largest.
    let mut low = terms
        .iter()
        .map(|(g, p)| p + g * force_velocity_with_slope(curves, -1.0, activation).0)
        .fold(f64::MAX, f64::min);
    let mut high = terms
        .iter()
        .map(|(g, p)| p + g * force_velocity_with_slope(curves, 1.0, activation).0)
        .fold(f64::MIN, f64::max);
    let mut force = force_guess.clamp(low, high);
    for _ in 0..200 {
        let (sum, slope) = total(force, speeds);
        if sum < 0.0 {
            low = force;
        } else {
            high = force;
        }
        let mut next = if slope > 0.0 {
            force - sum / slope
        } else {
            f64::NAN
        };
        if !(next > low && next < high) {
            next = 0.5 * (low + high);
        }
        if (next - force).abs() < 1e-15 || high - low < 1e-15 {
            force = next;
            break;
        }
        force = next;
    }
    total(force, speeds);
    force
}

/// Simulate the chain. Errors on settings that are not physical.
pub fn simulate_chain(curves: &Curves, s: &ChainSimulation) -> Result<ChainTrajectory, String> {
    check(
        (2..=100_000).contains(&s.elements),
        "a chain has 2 to 100000 elements",
    )?;
    check(
        s.activation > 0.0 && s.activation <= 1.0,
        "the chain's activation must lie in (0, 1] (a passive element has no force–velocity to move it)",
    )?;
    let positive = [
        s.initial_length,
        s.max_contraction_velocity,
        s.duration_s,
        s.step_s,
        s.output_interval_s,
    ];
    check(
        positive.iter().all(|v| v.is_finite() && *v > 0.0),
        "initial length, v_max, duration, step and output interval must be positive and finite",
    )?;
    check(
        (0.0..0.5).contains(&s.non_uniformity),
        "the non-uniformity must lie in [0, 0.5)",
    )?;
    check(
        s.duration_s / s.step_s * s.elements as f64 <= 1e9,
        "more than 1e9 element steps",
    )?;
    let mut state = s.seed.max(1);
    let mut uniform = || {
        // xorshift64*: reproducible without a dependency.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut lengths: Vec<f64> = (0..s.elements)
        .map(|_| s.initial_length * (1.0 + s.non_uniformity * (2.0 * uniform() - 1.0)))
        .collect();
    // Keep the total at elements × initial length: shift every element by the mean deviation.
    let mean = lengths.iter().sum::<f64>() / s.elements as f64;
    for l in &mut lengths {
        *l += s.initial_length - mean;
    }
    let n = s.elements;
    let v_max = s.max_contraction_velocity;
    let mut speeds = vec![0.0; n];
    let mut force = isometric_force_with_slope(curves, s.activation, s.initial_length).0;
    let mut out = ChainTrajectory {
        times: vec![0.0],
        lengths: vec![lengths.clone()],
        force: vec![force],
    };
    let steps = (s.duration_s / s.step_s).round() as usize;
    let every = ((s.output_interval_s / s.step_s).round() as usize).max(1);
    let dt = s.step_s;
    let mut stage = vec![0.0; n];
    let mut k = vec![vec![0.0; n]; 4];
    for step in 1..=steps {
        for r in 0..4 {
            let factor = [0.0, 0.5, 0.5, 1.0][r];
            for e in 0..n {
                stage[e] = lengths[e] + factor * dt * if r == 0 { 0.0 } else { k[r - 1][e] };
            }
            force = chain_speeds(curves, s.activation, &stage, force, &mut speeds);
            for e in 0..n {
                k[r][e] = v_max * speeds[e];
            }
        }
        for e in 0..n {
            lengths[e] += dt / 6.0 * (k[0][e] + 2.0 * k[1][e] + 2.0 * k[2][e] + k[3][e]);
        }
        if lengths.iter().any(|l| !l.is_finite() || *l <= 0.0) {
            return Err(format!(
                "an element's length left the admissible range at t = {:.4} s",
                step as f64 * dt
            ));
        }
        if step % every == 0 {
            let f = chain_speeds(curves, s.activation, &lengths, force, &mut speeds);
            out.times.push(step as f64 * dt);
            out.lengths.push(lengths.clone());
            out.force.push(f);
        }
    }
    Ok(out)
}
