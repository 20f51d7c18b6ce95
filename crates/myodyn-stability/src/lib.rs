//! # myodyn-stability — when a Hill-type muscle model is mechanically unstable
//!
//! A study beside the myodyn flow, on the same curves ([`myodyn_muscle::Curves`]): the seed
//! review on the numerical instability of Hill-type models (Song et al.; REFERENCES §3,
//! "Negative stiffness") shows that on the descending limb's dip f_L + f_P has a negative slope,
//! so that two opposing muscles, or a chain of elements in series, can sit in an equilibrium that a
//! tiny perturbation leaves for good. This crate reproduces its three experiments:
//!
//! - [`pair`]: two muscles with the same curves pulling on a point mass, total length fixed. Every
//!   static equilibrium (equal isometric forces), and its effective stiffness
//!   K = dF₁/dl₁ + dF₂/dl₂ (F_max/L⁰); K < 0 is unstable. [`pair::grid_study`] searches the seed's
//!   grid of total lengths × both activations (101³ = 1,030,301 points).
//! - [`simulate::simulate_pair`]: the seed's Figure 5, the two muscles (with force–velocity) and
//!   the 1 kg mass started at an unstable equilibrium and perturbed by 0.1 % L⁰.
//! - [`simulate::simulate_chain`]: the seed's Figure 3, one hundred fully active elements in
//!   series, total length fixed, lengths 0.1 % non-uniform at the start.
//!
//! Lengths are in units of the optimal fibre length L⁰ and forces in units of F_max; the fibres are
//! rigidly attached (no tendon, no pennation), as in the seed.
//!
//! ```
//! use myodyn_muscle::Curves;
//! use myodyn_stability::pair::pair_equilibria;
//! let curves = Curves::by_name("millard2012").unwrap();
//! // The seed's Figure 5: activations 98 % and 91 %, total length 2.1 L⁰.
//! let found = pair_equilibria(&curves, 0.98, 0.91, 2.1, 1e-3);
//! let unstable: Vec<_> = found.iter().filter(|e| e.is_unstable()).collect();
//! assert_eq!(unstable.len(), 1);
//! assert!((unstable[0].length_1 - 1.15).abs() < 0.01);
//! ```

#![warn(missing_docs)]
pub mod pair;
pub mod simulate;

use myodyn_muscle::Curves;

/// Isometric fibre force a·f_L(l̃) + f_P(l̃) (F_max) and its slope d/dl̃ (F_max/L⁰).
pub fn isometric_force_with_slope(curves: &Curves, activation: f64, length: f64) -> (f64, f64) {
    let (active, active_slope) = curves.active_force_length_with_slope(length);
    let (passive, passive_slope) = curves.passive_force_length_with_slope(length);
    (
        activation * active + passive,
        activation * active_slope + passive_slope,
    )
}

/// Force–velocity multiplier and its slope d f_V/dṽ: exact for the Bézier curves of
/// millard2012, a central difference (step 1e-7) for the others.
pub fn force_velocity_with_slope(curves: &Curves, velocity: f64, activation: f64) -> (f64, f64) {
    if let Curves::Millard2012(m) = curves {
        return m.force_velocity.value_and_slope(velocity);
    }
    let step = 1e-7;
    let value = curves.force_velocity(velocity, activation);
    let slope = (curves.force_velocity(velocity + step, activation)
        - curves.force_velocity(velocity - step, activation))
        / (2.0 * step);
    (value, slope)
}
