//! The muscle-tendon unit: geometry (pennation), tendon (rigid or elastic) and forces.

use crate::curves::{thelen_force_velocity, Curves};

mod dynamics;
pub use dynamics::FIBER_STEP_S;

/// The seed's specific tension (Vilimek 2007): F_max = PCSA · 31.8 N/cm².
pub const DEFAULT_SPECIFIC_TENSION_N_PER_CM2: f64 = 31.8;

/// F_max (N) = PCSA (cm²) × specific tension (N/cm²).
pub fn max_isometric_force_from_pcsa(pcsa_cm2: f64, specific_tension_n_per_cm2: f64) -> f64 {
    pcsa_cm2 * specific_tension_n_per_cm2
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
/// Why a muscle's parameters cannot be used.
pub enum MuscleError {
    #[error("muscle '{muscle}': {parameter} = {value}: {expected}")]
    /// A parameter outside its range.
    Parameter {
        /// The muscle.
        muscle: String,
        /// The parameter.
        parameter: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    #[error("muscle '{muscle}': the {family} family has no tendon force-length curve; use a rigid tendon or the thelen2003, degroote2016 or millard2012 family")]
    /// An elastic tendon with a family that has no tendon curve.
    NoTendonCurve {
        /// The muscle.
        muscle: String,
        /// The family.
        family: &'static str,
    },
}

/// How the fibre's angle to the tendon changes with its length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pennation {
    /// Constant muscle thickness h = l_opt·sin φ₀, φ = asin(h/l_M) (OpenSim's model).
    ConstantThickness,
    /// φ = φ₀ at every length (Vilimek eq. 5).
    ConstantAngle,
    /// φ = 0.
    None,
}

#[derive(Debug, Clone, Copy, PartialEq)]
/// The tendon model.
pub enum Tendon {
    /// Tendon length = tendon slack length.
    Rigid,
    /// An elastic tendon with fibre dynamics: the fibre length is a state integrated over the
    /// frames (as OpenSim's Thelen2003Muscle and Millard2012EquilibriumMuscle); see
    /// [`crate::FIBER_STEP_S`]. A single frame on its own is solved quasi-statically.
    Elastic,
    /// An elastic tendon in quasi-static equilibrium frame by frame: tendon force = fibre
    /// force · cos φ, with the lengthening speed shared between fibre and tendon by their
    /// stiffnesses (an approximation, not an integration of fibre dynamics).
    QuasiStatic,
}

/// Everything that defines one muscle-tendon unit. Lengths in m, forces in N, angles in rad.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleParameters {
    /// The muscle's name.
    pub name: String,
    /// F_max (N).
    pub max_isometric_force: f64,
    /// l_o (m).
    pub optimal_fiber_length: f64,
    /// l_s (m).
    pub tendon_slack_length: f64,
    /// φ_o (rad).
    pub pennation_angle_at_optimal: f64,
    /// Maximum contraction velocity in optimal fibre lengths per second.
    pub max_contraction_velocity: f64,
    /// Scales F_max (calibration tunes it).
    pub strength_gain: f64,
    /// The normalised curves.
    pub curves: Curves,
    /// How pennation changes with fibre length.
    pub pennation: Pennation,
    /// Rigid or elastic tendon.
    pub tendon: Tendon,
    /// Fibre damping β (force per F_max per unit normalised velocity); 0 for none.
    pub fiber_damping: f64,
    /// λ: at activation a the active force–length curve is evaluated at l_M/(l_opt·(λ(1 − a) + 1))
    /// (Lloyd & Besier 2003; CEINMS's `percentageChange`), and a rigid tendon's fibre length
    /// uses that optimal length for the muscle thickness, as CEINMS's stiff tendon; 0 for none.
    pub activation_fiber_length_change: f64,
    /// Pennation cap (OpenSim: acos 0.1 = 84.26°).
    pub maximum_pennation_angle: f64,
}

impl MuscleParameters {
    /// Parameters with defaults for everything but the name and curves.
    pub fn new(name: &str, curves: Curves) -> MuscleParameters {
        MuscleParameters {
            name: name.to_string(),
            max_isometric_force: 1000.0,
            optimal_fiber_length: 0.1,
            tendon_slack_length: 0.2,
            pennation_angle_at_optimal: 0.0,
            max_contraction_velocity: 10.0,
            strength_gain: 1.0,
            curves,
            pennation: Pennation::ConstantThickness,
            tendon: Tendon::Rigid,
            fiber_damping: 0.0,
            activation_fiber_length_change: 0.0,
            maximum_pennation_angle: 0.1f64.acos(),
        }
    }
}

/// Problems of one evaluation, reported rather than hidden.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MuscleFlags {
    /// The elastic-tendon equilibrium was not found to tolerance.
    pub not_converged: bool,
    /// The normalised fibre length is outside the family's range.
    pub fiber_length_out_of_range: bool,
    /// The muscle-tendon unit is shorter than its tendon slack length plus the minimum
    /// projected fibre length: the tendon is slack and no force is transmitted.
    pub slack: bool,
    /// dF/dl_MT < 0: a negative-stiffness region (the descending-limb dip).
    pub negative_stiffness: bool,
    /// |ṽ| > 1, or shortening too fast for the force–velocity curve to give force.
    pub fiber_velocity_beyond_max: bool,
}

impl MuscleFlags {
    /// Whether any flag is set.
    pub fn any(&self) -> bool {
        self.not_converged
            || self.fiber_length_out_of_range
            || self.slack
            || self.negative_stiffness
            || self.fiber_velocity_beyond_max
    }
}

/// The state of a unit at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MuscleState {
    /// l_M (m).
    pub fiber_length: f64,
    /// l̃ = l_M/l_o.
    pub normalized_fiber_length: f64,
    /// m/s, lengthening positive.
    pub fiber_velocity: f64,
    /// ṽ = v_M/(v_max·l_o).
    pub normalized_fiber_velocity: f64,
    /// φ (rad).
    pub pennation_angle: f64,
    /// l_T (m).
    pub tendon_length: f64,
    /// N, along the fibre.
    pub active_fiber_force: f64,
    /// F_max·f_P (N), along the fibre.
    pub passive_fiber_force: f64,
    /// Active + passive (+ damping) force along the fibre (N).
    pub fiber_force: f64,
    /// N, along the tendon: the force the unit applies.
    pub tendon_force: f64,
    /// dF_tendon/dl_MT (N/m) at constant activation and velocity.
    pub stiffness: f64,
    /// What to be wary of at this frame.
    pub flags: MuscleFlags,
}

/// A validated muscle-tendon unit.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleTendonUnit {
    /// Its parameters, validated.
    pub parameters: MuscleParameters,
    /// h = l_opt·sin φ₀ (constant-thickness pennation).
    thickness: f64,
    /// sin of the pennation cap.
    maximum_pennation_sin: f64,
    minimum_fiber_length: f64,
}

/// The fibre's length (m) and speed (m/s) at one state.
#[derive(Debug, Clone, Copy)]
struct Fiber {
    fiber_length: f64,
    fiber_velocity: f64,
    converged: bool,
}

#[derive(Debug, Clone, Copy)]
struct FiberForces {
    normalized_fiber_length: f64,
    normalized_fiber_velocity: f64,
    /// N
    active: f64,
    passive: f64,
    fiber_force: f64,
    cos: f64,
}

/// The curves (per F_max) and pennation at one fibre length, with their slopes.
#[derive(Debug, Clone, Copy)]
struct Terms {
    cos: f64,
    /// d(l_M cos φ)/dl_M
    projection_slope: f64,
    /// d(cos φ)/dl_M (1/m)
    cos_slope: f64,
    tendon: f64,
    /// d f_T/d(l_T/l_TS)
    tendon_slope: f64,
    /// f_L at l̃/s and its slope in its argument
    active: f64,
    active_slope: f64,
    passive: f64,
    passive_slope: f64,
    /// s = λ(1 − a) + 1
    stretch: f64,
}

impl Terms {
    /// Equilibrium residual (F_T − F_fibre·cos φ)/F_max at normalised fibre velocity `v`,
    /// in the order of `fiber_force_components`.
    fn residual(&self, activation: f64, v: f64, p: &MuscleParameters) -> f64 {
        let active = activation * self.active * p.curves.force_velocity(v, activation);
        let damping = p.fiber_damping * v;
        self.tendon - (active + self.passive + damping) * self.cos
    }
}

/// The last three frames of a series: (fibre length (m), normalised fibre velocity, in
/// tension), oldest first.
#[derive(Default)]
struct Recent {
    before: Option<(f64, f64, bool)>,
    previous: Option<(f64, f64, bool)>,
    last: Option<(f64, f64, bool)>,
}

impl Recent {
    fn push(&mut self, fiber_length: f64, normalized_fiber_velocity: f64, in_tension: bool) {
        self.before = self.previous;
        self.previous = self.last;
        self.last = Some((fiber_length, normalized_fiber_velocity, in_tension));
    }
}

/// What [`MuscleTendonUnit::force_near`] returns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Equilibrium {
    /// N
    pub tendon_force: f64,
    /// m
    pub fiber_length: f64,
    /// l̃.
    pub normalized_fiber_length: f64,
    /// ṽ.
    pub normalized_fiber_velocity: f64,
}

/// Equilibrium residual tolerance, per F_max.
const EQUILIBRIUM_TOLERANCE: f64 = 1e-12;
/// Newton's method stops when a step is below this many optimal fibre lengths (convergence is
/// quadratic there, so the root is far closer still)...
const NEWTON_STEP_TOLERANCE: f64 = 1e-9;
/// ...and the velocity split has settled to this normalised fibre velocity.
const VELOCITY_SPLIT_TOLERANCE: f64 = 1e-9;
const MAXIMUM_NEWTON_STEPS: usize = 30;
const MAXIMUM_SPLIT_PASSES: usize = 50;

impl MuscleTendonUnit {
    /// A unit from validated parameters.
    pub fn new(parameters: MuscleParameters) -> Result<MuscleTendonUnit, MuscleError> {
        let p = &parameters;
        let check = |parameter: &'static str, value: f64, ok: bool, expected: &'static str| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(MuscleError::Parameter {
                    muscle: p.name.clone(),
                    parameter,
                    value,
                    expected,
                })
            }
        };
        check(
            "max_isometric_force",
            p.max_isometric_force,
            p.max_isometric_force > 0.0 && p.max_isometric_force <= 1e5,
            "must be positive and at most 1e5 N (the strongest human muscles, e.g. soleus, reach about 1e4 N)",
        )?;
        check(
            "optimal_fiber_length",
            p.optimal_fiber_length,
            p.optimal_fiber_length > 0.0 && p.optimal_fiber_length <= 2.0,
            "must be positive and at most 2 m (the longest human fibres, sartorius', are about 0.5 m)",
        )?;
        check(
            "tendon_slack_length",
            p.tendon_slack_length,
            p.tendon_slack_length >= 0.0 && p.tendon_slack_length <= 5.0,
            "must be zero or positive and at most 5 m",
        )?;
        check(
            "tendon_slack_length",
            p.tendon_slack_length,
            p.tendon == Tendon::Rigid || p.tendon_slack_length > 0.0,
            "must be positive for an elastic tendon (its strain is over the slack length)",
        )?;
        check(
            "pennation_angle_at_optimal",
            p.pennation_angle_at_optimal,
            (0.0..std::f64::consts::FRAC_PI_2).contains(&p.pennation_angle_at_optimal),
            "must lie in [0, π/2) rad",
        )?;
        check(
            "maximum_pennation_angle",
            p.maximum_pennation_angle,
            p.maximum_pennation_angle > p.pennation_angle_at_optimal
                && p.maximum_pennation_angle < std::f64::consts::FRAC_PI_2,
            "must lie between the pennation at optimal length and π/2 rad",
        )?;
        check(
            "max_contraction_velocity",
            p.max_contraction_velocity,
            p.max_contraction_velocity > 0.0 && p.max_contraction_velocity <= 100.0,
            "must be positive and at most 100 optimal fibre lengths per s (human fibres: 2–20, models use 10)",
        )?;
        check(
            "strength_gain",
            p.strength_gain,
            p.strength_gain > 0.0,
            "must be positive",
        )?;
        check(
            "activation_fiber_length_change",
            p.activation_fiber_length_change,
            (0.0..1.0).contains(&p.activation_fiber_length_change),
            "must lie in [0, 1)",
        )?;
        check(
            "fiber_damping",
            p.fiber_damping,
            (0.0..=10.0).contains(&p.fiber_damping),
            "must lie in [0, 10] (OpenSim's Millard default 0.1)",
        )?;
        if p.tendon != Tendon::Rigid && p.curves.tendon_force_length(1.0).is_none() {
            return Err(MuscleError::NoTendonCurve {
                muscle: p.name.clone(),
                family: p.curves.family_name(),
            });
        }
        let thickness = p.optimal_fiber_length * p.pennation_angle_at_optimal.sin();
        let mut minimum_fiber_length = match p.pennation {
            Pennation::ConstantThickness if thickness > 0.0 => {
                (thickness / p.maximum_pennation_angle.sin()).max(0.01 * p.optimal_fiber_length)
            }
            _ => 0.01 * p.optimal_fiber_length,
        };
        if let Curves::Millard2012(m) = &p.curves {
            // OpenSim's Millard muscle also holds the fibre at the active curve's shortest length.
            minimum_fiber_length = minimum_fiber_length
                .max(m.shape.min_norm_active_fiber_length * p.optimal_fiber_length);
        }
        Ok(MuscleTendonUnit {
            thickness,
            maximum_pennation_sin: parameters.maximum_pennation_angle.sin(),
            minimum_fiber_length,
            parameters,
        })
    }

    fn max_force(&self) -> f64 {
        self.parameters.strength_gain * self.parameters.max_isometric_force
    }

    /// cos φ at fibre length l_M.
    fn cos_pennation(&self, fiber_length: f64) -> f64 {
        match self.parameters.pennation {
            Pennation::ConstantThickness => {
                let sin = (self.thickness / fiber_length).min(self.maximum_pennation_sin);
                (1.0 - sin * sin).sqrt()
            }
            Pennation::ConstantAngle => self.parameters.pennation_angle_at_optimal.cos(),
            Pennation::None => 1.0,
        }
    }

    /// Fibre length whose projection on the tendon is `projected` (m).
    fn fiber_length_from_projection(&self, projected: f64) -> f64 {
        match self.parameters.pennation {
            Pennation::ConstantThickness => {
                (self.thickness * self.thickness + projected * projected).sqrt()
            }
            Pennation::ConstantAngle => {
                projected / self.parameters.pennation_angle_at_optimal.cos()
            }
            Pennation::None => projected,
        }
    }

    /// (active, passive, damping) fibre force per F_max at a normalised length and velocity.
    fn fiber_force_components(
        &self,
        activation: f64,
        normalized_length: f64,
        normalized_velocity: f64,
    ) -> (f64, f64, f64) {
        let c = &self.parameters.curves;
        let active_length = normalized_length
            / (self.parameters.activation_fiber_length_change * (1.0 - activation) + 1.0);
        let active = activation
            * c.active_force_length(active_length)
            * c.force_velocity(normalized_velocity, activation);
        let passive = c.passive_force_length(normalized_length);
        (
            active,
            passive,
            self.parameters.fiber_damping * normalized_velocity,
        )
    }

    /// Evaluate the unit at activation `activation` (0–1), muscle-tendon length `length` (m)
    /// and lengthening speed `velocity` (m/s).
    pub fn evaluate(&self, activation: f64, length: f64, velocity: f64) -> MuscleState {
        self.evaluate_near(activation, length, velocity, None)
    }

    /// [`Self::evaluate`] near `previous` (the previous frame's state of this unit): the same
    /// answer to tolerance, from a few Newton steps for an elastic tendon.
    pub fn evaluate_near(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        previous: Option<&MuscleState>,
    ) -> MuscleState {
        let mut state = self.state_near(activation, length, velocity, previous);
        // Stiffness by a central difference of the whole evaluation (it includes the pennation
        // and, for an elastic tendon, the equilibrium), both sides started from this state so
        // that their solver tolerances do not show in the difference.
        let step = 1e-6 * self.parameters.optimal_fiber_length;
        let ahead = self
            .state_near(activation, length + step, velocity, Some(&state))
            .tendon_force;
        let behind = self
            .state_near(activation, length - step, velocity, Some(&state))
            .tendon_force;
        state.stiffness = (ahead - behind) / (2.0 * step);
        state.flags.negative_stiffness = state.stiffness < 0.0;
        state
    }

    /// Only the tendon force (N): the fast path for optimisation loops.
    pub fn tendon_force(&self, activation: f64, length: f64, velocity: f64) -> f64 {
        self.state(activation, length, velocity).tendon_force
    }

    /// The state without the stiffness (one evaluation instead of three).
    pub fn state(&self, activation: f64, length: f64, velocity: f64) -> MuscleState {
        self.state_near(activation, length, velocity, None)
    }

    /// [`Self::state`] near `previous`, e.g. the previous frame's state of the same unit: an
    /// elastic-tendon equilibrium then starts from its fibre length and fibre velocity (Newton's
    /// method, a few steps) instead of bracketing the whole range. Same answer to tolerance.
    pub fn state_near(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        previous: Option<&MuscleState>,
    ) -> MuscleState {
        let guess = previous.map(|s| (s.fiber_length, s.normalized_fiber_velocity));
        match self.fiber(activation, length, velocity, guess) {
            None => self.slack_state(length),
            Some(f) => {
                let flags = MuscleFlags {
                    not_converged: !f.converged,
                    ..MuscleFlags::default()
                };
                let cos = self.cos_pennation(f.fiber_length);
                let tendon_length = match self.parameters.tendon {
                    Tendon::Rigid => self.parameters.tendon_slack_length,
                    Tendon::Elastic | Tendon::QuasiStatic => length - f.fiber_length * cos,
                };
                self.finish(
                    activation,
                    f.fiber_length,
                    f.fiber_velocity,
                    tendon_length,
                    flags,
                )
            }
        }
    }

    /// Only what calibration needs — the tendon force and the fibre's length and speed — near
    /// `previous` (as [`Self::state_near`]); the same numbers as the full state, without its
    /// pennation angle and flags.
    pub fn force_near(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        previous: Option<&Equilibrium>,
    ) -> Equilibrium {
        let guess = previous.map(|e| (e.fiber_length, e.normalized_fiber_velocity));
        match self.fiber(activation, length, velocity, guess) {
            None => Equilibrium {
                tendon_force: 0.0,
                fiber_length: self.minimum_fiber_length,
                normalized_fiber_length: self.minimum_fiber_length
                    / self.parameters.optimal_fiber_length,
                normalized_fiber_velocity: 0.0,
            },
            Some(f) => {
                let forces = self.fiber_forces(activation, f.fiber_length, f.fiber_velocity);
                Equilibrium {
                    tendon_force: forces.fiber_force * forces.cos,
                    fiber_length: f.fiber_length,
                    normalized_fiber_length: forces.normalized_fiber_length,
                    normalized_fiber_velocity: forces.normalized_fiber_velocity,
                }
            }
        }
    }

    /// [`Self::force_near`] over a frame sequence (activation, muscle-tendon length (m) and
    /// lengthening speed (m/s) per frame): the tendon force (N) and normalised fibre length per
    /// frame.
    ///
    /// A rigid tendon's frames are independent, so they are computed a stage at a time over the
    /// whole series (geometry, then the curves' exponentials, then the forces), which lets the
    /// processor overlap frames instead of waiting on each frame's chain of square roots,
    /// divisions and exponentials: the numbers of [`Self::force_near`] bit for bit.
    ///
    /// An elastic tendon's equilibrium starts from the quadratic extrapolation of the last three
    /// frames' fibre lengths and speeds (from the previous frame's where those are not all
    /// in tension, or where the extrapolation leaves the admissible range): the same
    /// equilibrium to the solver's tolerance, in about a third fewer Newton steps on smooth
    /// movements than from the previous frame.
    pub fn force_series(
        &self,
        times: &[f64],
        activation: &[f64],
        length: &[f64],
        velocity: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let n = activation.len().min(length.len()).min(velocity.len());
        match self.parameters.tendon {
            Tendon::Rigid => {
                return self.rigid_series(&activation[..n], &length[..n], &velocity[..n])
            }
            Tendon::Elastic => {
                let states = self.integrate_series(times, activation, length, velocity);
                return (
                    states.iter().map(|s| s.tendon_force).collect(),
                    states.iter().map(|s| s.normalized_fiber_length).collect(),
                );
            }
            Tendon::QuasiStatic => {}
        }
        let solved = self.walk_series(
            &length[..n],
            |f, start| {
                let guess = start.map(|(fiber_length, normalized_fiber_velocity)| Equilibrium {
                    fiber_length,
                    normalized_fiber_velocity,
                    ..Equilibrium::default()
                });
                self.force_near(activation[f], length[f], velocity[f], guess.as_ref())
            },
            |e| (e.fiber_length, e.normalized_fiber_velocity, e.tendon_force),
        );
        (
            solved.iter().map(|e| e.tendon_force).collect(),
            solved.iter().map(|e| e.normalized_fiber_length).collect(),
        )
    }

    /// [`Self::evaluate_near`] over a frame sequence (activation, muscle-tendon length (m) and
    /// lengthening speed (m/s) per frame): the whole state per frame, an elastic tendon's
    /// equilibrium started as in [`Self::force_series`].
    pub fn evaluate_series(
        &self,
        times: &[f64],
        activation: &[f64],
        length: &[f64],
        velocity: &[f64],
    ) -> Vec<MuscleState> {
        let n = activation.len().min(length.len()).min(velocity.len());
        if self.parameters.tendon == Tendon::Elastic {
            return self.integrate_series(times, activation, length, velocity);
        }
        self.walk_series(
            &length[..n],
            |f, start| {
                let guess = start.map(|(fiber_length, normalized_fiber_velocity)| MuscleState {
                    fiber_length,
                    normalized_fiber_velocity,
                    ..MuscleState::default()
                });
                self.evaluate_near(activation[f], length[f], velocity[f], guess.as_ref())
            },
            |s| (s.fiber_length, s.normalized_fiber_velocity, s.tendon_force),
        )
    }

    /// `solve(frame, start)` for every frame of a series with muscle-tendon lengths `length`,
    /// each started where [`Self::extrapolated_start`] says from the frames before (`fiber` of
    /// a solution: its fibre length, normalised fibre velocity and tendon force).
    fn walk_series<S>(
        &self,
        length: &[f64],
        mut solve: impl FnMut(usize, Option<(f64, f64)>) -> S,
        fiber: impl Fn(&S) -> (f64, f64, f64),
    ) -> Vec<S> {
        let mut recent = Recent::default();
        (0..length.len())
            .map(|f| {
                let solution = solve(f, self.extrapolated_start(&recent, length[f]));
                let (fiber_length, normalized_fiber_velocity, tendon_force) = fiber(&solution);
                recent.push(fiber_length, normalized_fiber_velocity, tendon_force > 0.0);
                solution
            })
            .collect()
    }

    /// Where an elastic tendon's equilibrium at muscle-tendon length `length` starts, after the
    /// `recent` frames' (fibre length, normalised fibre velocity): the quadratic extrapolation
    /// of the last three, or the last where those are not all in tension or the extrapolation
    /// leaves the admissible fibre lengths; None for the first frame.
    fn extrapolated_start(&self, recent: &Recent, length: f64) -> Option<(f64, f64)> {
        let latest = recent.last?;
        let (Some(before), Some(previous)) = (recent.before, recent.previous) else {
            return Some((latest.0, latest.1));
        };
        if !(before.2 && previous.2 && latest.2) {
            return Some((latest.0, latest.1));
        }
        let quadratic = |x: f64, y: f64, z: f64| 3.0 * z - 3.0 * y + x;
        let fiber_length = quadratic(before.0, previous.0, latest.0);
        let projected = length - self.parameters.tendon_slack_length;
        let upper = self.fiber_length_from_projection(projected.max(0.0));
        if !(fiber_length > self.minimum_fiber_length && fiber_length < upper) {
            return Some((latest.0, latest.1));
        }
        Some((fiber_length, quadratic(before.1, previous.1, latest.1)))
    }

    /// [`Self::force_series`] for a rigid tendon, in the operations of [`Self::rigid`] and
    /// [`Self::fiber_forces`].
    fn rigid_series(
        &self,
        activation: &[f64],
        length: &[f64],
        velocity: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let p = &self.parameters;
        let n = activation.len();
        let slack_fibre = self.minimum_fiber_length / p.optimal_fiber_length;
        // Stage 1, geometry: fibre length, cos φ and normalised fibre length and speed.
        let mut fibre = vec![0.0; n];
        let mut cos = vec![0.0; n];
        let mut speed = vec![0.0; n];
        let mut slack = vec![false; n];
        let velocity_scale = p.max_contraction_velocity * p.optimal_fiber_length;
        if p.pennation == Pennation::ConstantThickness && p.activation_fiber_length_change <= 0.0 {
            // The common case without a per-frame match.
            let (h, cap) = (self.thickness, self.maximum_pennation_sin);
            for f in 0..n {
                let projected = length[f] - p.tendon_slack_length;
                let kept = projected.max(0.0);
                let fiber_length = (h * h + kept * kept).sqrt();
                let sin = (h / fiber_length).min(cap);
                let c = (1.0 - sin * sin).sqrt();
                slack[f] = projected <= 0.0 || fiber_length < self.minimum_fiber_length;
                cos[f] = c;
                fibre[f] = fiber_length / p.optimal_fiber_length;
                speed[f] = velocity[f] * c / velocity_scale;
            }
        } else {
            for f in 0..n {
                match self.rigid(activation[f], length[f], velocity[f]) {
                    Some(fiber) => {
                        cos[f] = self.cos_pennation(fiber.fiber_length);
                        fibre[f] = fiber.fiber_length / p.optimal_fiber_length;
                        speed[f] = fiber.fiber_velocity / velocity_scale;
                    }
                    None => slack[f] = true,
                }
            }
        }
        // Stage 2, the curves per F_max: a·f_L·f_V + f_P + β·ṽ.
        let mut per_max_force = vec![0.0; n];
        let damping = p.fiber_damping;
        match &p.curves {
            Curves::Thelen2003(c) if p.activation_fiber_length_change == 0.0 => {
                // The curves of `Curves::active_force_length` and `passive_force_length`,
                // each exponential in a loop of its own.
                let passive_scale = c.passive_scale();
                let mut active = vec![0.0; n];
                let mut passive = vec![0.0; n];
                for f in 0..n {
                    active[f] = c.active_exponent(fibre[f]);
                    passive[f] = c.passive_exponent(fibre[f]);
                }
                for exponent in &mut active {
                    *exponent = exponent.exp();
                }
                for f in 0..n {
                    passive[f] = if fibre[f] > 1.0 {
                        (passive[f].exp() - 1.0) / passive_scale
                    } else {
                        0.0
                    };
                }
                for f in 0..n {
                    let a = activation[f];
                    per_max_force[f] = a * active[f] * thelen_force_velocity(c, speed[f], a)
                        + passive[f]
                        + damping * speed[f];
                }
            }
            _ => {
                for f in 0..n {
                    let (active, passive, damping) =
                        self.fiber_force_components(activation[f], fibre[f], speed[f]);
                    per_max_force[f] = active + passive + damping;
                }
            }
        }
        // Stage 3, the tendon force: what a slack unit gives is fixed.
        let f_max = self.max_force();
        let mut force = per_max_force;
        for f in 0..n {
            if slack[f] {
                force[f] = 0.0;
                fibre[f] = slack_fibre;
            } else {
                force[f] = (f_max * force[f]).max(0.0) * cos[f];
            }
        }
        (force, fibre)
    }

    /// The fibre's length (m) and speed (m/s) with `guess` (fibre length, normalised fibre
    /// velocity) of a nearby state; None when the unit is slack.
    fn fiber(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        guess: Option<(f64, f64)>,
    ) -> Option<Fiber> {
        match self.parameters.tendon {
            Tendon::Rigid => self.rigid(activation, length, velocity),
            Tendon::Elastic | Tendon::QuasiStatic => {
                self.elastic(activation, length, velocity, guess)
            }
        }
    }

    /// Fibre forces at a fibre length (m) and speed (m/s).
    fn fiber_forces(&self, activation: f64, fiber_length: f64, fiber_velocity: f64) -> FiberForces {
        let p = &self.parameters;
        let normalized_fiber_length = fiber_length / p.optimal_fiber_length;
        let normalized_fiber_velocity =
            fiber_velocity / (p.max_contraction_velocity * p.optimal_fiber_length);
        let (active, passive, damping) = self.fiber_force_components(
            activation,
            normalized_fiber_length,
            normalized_fiber_velocity,
        );
        let f_max = self.max_force();
        FiberForces {
            normalized_fiber_length,
            normalized_fiber_velocity,
            active: f_max * active,
            passive: f_max * passive,
            // A muscle pulls; damping at fast shortening must not make it push.
            fiber_force: (f_max * (active + passive + damping)).max(0.0),
            cos: self.cos_pennation(fiber_length),
        }
    }

    fn finish(
        &self,
        activation: f64,
        fiber_length: f64,
        fiber_velocity: f64,
        tendon_length: f64,
        mut flags: MuscleFlags,
    ) -> MuscleState {
        let p = &self.parameters;
        let forces = self.fiber_forces(activation, fiber_length, fiber_velocity);
        let (normalized_fiber_length, normalized_fiber_velocity) = (
            forces.normalized_fiber_length,
            forces.normalized_fiber_velocity,
        );
        let (low, high) = p.curves.normalized_fiber_length_range();
        flags.fiber_length_out_of_range |= !(low..=high).contains(&normalized_fiber_length);
        // Beyond v_max, or shortening so fast that the curve gives no force (Thelen's maximum
        // shortening speed falls with activation: (0.25 + 0.75a)·v_max).
        flags.fiber_velocity_beyond_max |= normalized_fiber_velocity.abs() > 1.0
            || (normalized_fiber_velocity < 0.0
                && p.curves
                    .force_velocity(normalized_fiber_velocity, activation)
                    == 0.0);
        MuscleState {
            fiber_length,
            normalized_fiber_length,
            fiber_velocity,
            normalized_fiber_velocity,
            pennation_angle: forces.cos.acos(),
            tendon_length,
            active_fiber_force: forces.active,
            passive_fiber_force: forces.passive,
            fiber_force: forces.fiber_force,
            tendon_force: forces.fiber_force * forces.cos,
            stiffness: 0.0,
            flags,
        }
    }

    fn slack_state(&self, length: f64) -> MuscleState {
        MuscleState {
            fiber_length: self.minimum_fiber_length,
            normalized_fiber_length: self.minimum_fiber_length
                / self.parameters.optimal_fiber_length,
            tendon_length: length,
            flags: MuscleFlags {
                slack: true,
                fiber_length_out_of_range: true,
                ..MuscleFlags::default()
            },
            ..MuscleState::default()
        }
    }

    fn rigid(&self, activation: f64, length: f64, velocity: f64) -> Option<Fiber> {
        let p = &self.parameters;
        let projected = length - p.tendon_slack_length;
        let fiber_length = if p.activation_fiber_length_change > 0.0
            && p.pennation == Pennation::ConstantThickness
        {
            // CEINMS's stiff tendon: thickness from the activation-dependent optimal length.
            let h = self.thickness * (p.activation_fiber_length_change * (1.0 - activation) + 1.0);
            (h * h + projected.max(0.0).powi(2)).sqrt()
        } else {
            self.fiber_length_from_projection(projected.max(0.0))
        };
        if projected <= 0.0 || fiber_length < self.minimum_fiber_length {
            return None;
        }
        let cos = self.cos_pennation(fiber_length);
        // d(l_M)/dt: constant thickness v_MT·cos φ; constant angle v_MT / cos φ₀.
        let fiber_velocity = match p.pennation {
            Pennation::ConstantAngle => velocity / cos,
            _ => velocity * cos,
        };
        Some(Fiber {
            fiber_length,
            fiber_velocity,
            converged: true,
        })
    }

    /// Equilibrium residual (F_T(l_T) − F_fibre(l_M)·cos φ)/F_max at fibre length l_M: per F_max,
    /// so that the equilibrium, and every step towards it, does not depend on the strength gain.
    fn residual(
        &self,
        activation: f64,
        length: f64,
        fiber_length: f64,
        normalized_velocity: f64,
    ) -> f64 {
        self.terms(activation, length, fiber_length).residual(
            activation,
            normalized_velocity,
            &self.parameters,
        )
    }

    /// The curves and pennation at one fibre length, with their slopes: what the equilibrium
    /// residual and the velocity split need, computed once per Newton step.
    fn terms(&self, activation: f64, length: f64, fiber_length: f64) -> Terms {
        let p = &self.parameters;
        let c = &p.curves;
        let cos = self.cos_pennation(fiber_length);
        let (projection_slope, cos_slope) = self.pennation_slopes(fiber_length, cos);
        let tendon_length = length - fiber_length * cos;
        let (tendon, tendon_slope) = c
            .tendon_force_length_with_slope(tendon_length / p.tendon_slack_length)
            .expect("checked in new");
        let normalized_length = fiber_length / p.optimal_fiber_length;
        let stretch = p.activation_fiber_length_change * (1.0 - activation) + 1.0;
        let (active, active_slope) = c.active_force_length_with_slope(normalized_length / stretch);
        let (passive, passive_slope) = c.passive_force_length_with_slope(normalized_length);
        Terms {
            cos,
            projection_slope,
            cos_slope,
            tendon,
            tendon_slope,
            active,
            active_slope,
            passive,
            passive_slope,
            stretch,
        }
    }

    fn elastic(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        guess: Option<(f64, f64)>,
    ) -> Option<Fiber> {
        let p = &self.parameters;
        let projected = length - p.tendon_slack_length;
        let upper = self.fiber_length_from_projection(projected.max(0.0));
        let lower = self.minimum_fiber_length;
        if projected <= 0.0 || upper <= lower {
            return None;
        }
        let guess =
            guess.filter(|(l, v)| l.is_finite() && *l > lower && *l < upper && v.is_finite());
        // From a nearby guess (the previous frame), Newton's method takes a few steps; without
        // one, or where Newton's method cannot be trusted, Brent's method brackets the root.
        // Both stop at the same equilibrium, to tolerance.
        let newton =
            guess.and_then(|(l, v)| self.newton_equilibrium(activation, length, velocity, l, v));
        let (fiber_length, normalized_velocity, converged) = match newton {
            Some((l, v)) => (l, v, true),
            None => self.bracketed_equilibrium(
                activation,
                length,
                velocity,
                lower,
                upper,
                guess.map(|(l, _)| l),
            ),
        };
        Some(Fiber {
            fiber_length,
            fiber_velocity: normalized_velocity
                * p.max_contraction_velocity
                * p.optimal_fiber_length,
            converged,
        })
    }

    /// The fibre's share of the lengthening speed `velocity` (m/s) at fibre length
    /// `fiber_length`, quasi-statically by the series stiffnesses (k_T and the fibre's along the
    /// tendon, k_M, both per F_max per m of projection), from the `terms` at that length:
    /// returns (the normalised fibre velocity this share gives, k_T + k_M). The fibre's
    /// stiffness is taken at the normalised fibre velocity `normalized_velocity`.
    fn velocity_split(
        &self,
        activation: f64,
        velocity: f64,
        terms: &Terms,
        normalized_velocity: f64,
    ) -> (f64, f64) {
        let p = &self.parameters;
        let t = terms;
        let k_tendon = t.tendon_slope / p.tendon_slack_length;
        // The fibre's force along the tendon, (a·f_L(l̃/s)·f_V + f_P(l̃))·cos φ, with
        // s = λ(1 − a) + 1 the activation-dependent optimal length, differentiated in l_M.
        let velocity_factor = p.curves.force_velocity(normalized_velocity, activation);
        let along = activation * t.active * velocity_factor + t.passive;
        let along_slope = (activation * t.active_slope / t.stretch * velocity_factor
            + t.passive_slope)
            / p.optimal_fiber_length;
        let k_fiber = (along_slope * t.cos + along * t.cos_slope) / t.projection_slope;
        let share = if k_tendon + k_fiber.max(0.0) > 0.0 {
            k_tendon / (k_tendon + k_fiber.max(0.0))
        } else {
            1.0
        };
        // The projection moves by share·v_MT; the fibre by that over d(l_M cos φ)/d(l_M)
        // (constant thickness: times cos φ, as with a rigid tendon).
        let fiber_velocity = velocity * share / t.projection_slope;
        (
            fiber_velocity / (p.max_contraction_velocity * p.optimal_fiber_length),
            k_tendon + k_fiber,
        )
    }

    /// (d(l_M cos φ)/dl_M, d(cos φ)/dl_M) at fibre length l_M with cos φ = `cos`.
    fn pennation_slopes(&self, fiber_length: f64, cos: f64) -> (f64, f64) {
        match self.parameters.pennation {
            Pennation::ConstantThickness
                if self.thickness / fiber_length < self.maximum_pennation_sin =>
            {
                // sin φ = h/l_M: d(cos φ)/dl_M = h²/(l_M³ cos φ), and the projection
                // √(l_M² − h²) has slope 1/cos φ.
                let h = self.thickness;
                (1.0 / cos, h * h / (fiber_length.powi(3) * cos))
            }
            // At the pennation cap, or a constant angle: cos φ is constant.
            Pennation::ConstantThickness | Pennation::ConstantAngle => (cos, 0.0),
            Pennation::None => (1.0, 0.0),
        }
    }

    /// Newton's method from `guess` (m, with `velocity_guess` normalised) on the equilibrium, with the velocity split updated at
    /// every step: (fibre length, normalised fibre velocity), or None where a step leaves the
    /// admissible range, the unit's stiffness is not positive or the steps do not settle (the
    /// caller then brackets the root).
    fn newton_equilibrium(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        guess: f64,
        velocity_guess: f64,
    ) -> Option<(f64, f64)> {
        let p = &self.parameters;
        let projected = length - p.tendon_slack_length;
        let upper = self.fiber_length_from_projection(projected);
        let lower = self.minimum_fiber_length;
        let mut fiber_length = guess;
        let mut normalized_velocity = if velocity == 0.0 { 0.0 } else { velocity_guess };
        for _ in 0..MAXIMUM_NEWTON_STEPS {
            let terms = self.terms(activation, length, fiber_length);
            let (next_velocity, stiffness) =
                self.velocity_split(activation, velocity, &terms, normalized_velocity);
            let next_velocity = if velocity == 0.0 { 0.0 } else { next_velocity };
            let residual = terms.residual(activation, next_velocity, p);
            let slope = stiffness * terms.projection_slope;
            if slope.is_nan() || slope <= 0.0 {
                return None;
            }
            let step = residual / slope;
            let next_length = fiber_length + step;
            if !(next_length > lower && next_length < upper) {
                return None;
            }
            let velocity_change = (next_velocity - normalized_velocity).abs();
            fiber_length = next_length;
            normalized_velocity = next_velocity;
            if step.abs() <= NEWTON_STEP_TOLERANCE * p.optimal_fiber_length
                && velocity_change <= VELOCITY_SPLIT_TOLERANCE
            {
                return Some((fiber_length, normalized_velocity));
            }
        }
        None
    }

    /// Brent's method for the equilibrium, repeated with the velocity split of each solution
    /// until the split settles: (fibre length, normalised fibre velocity, converged).
    fn bracketed_equilibrium(
        &self,
        activation: f64,
        length: f64,
        velocity: f64,
        lower: f64,
        upper: f64,
        mut guess: Option<f64>,
    ) -> (f64, f64, bool) {
        let mut normalized_velocity = 0.0;
        for _ in 0..MAXIMUM_SPLIT_PASSES {
            let (fiber_length, converged) =
                self.solve_near(activation, length, lower, upper, normalized_velocity, guess);
            if velocity == 0.0 || !converged {
                return (fiber_length, normalized_velocity, converged);
            }
            guess = Some(fiber_length);
            let terms = self.terms(activation, length, fiber_length);
            let (next_velocity, _) =
                self.velocity_split(activation, velocity, &terms, normalized_velocity);
            let settled = (next_velocity - normalized_velocity).abs() <= VELOCITY_SPLIT_TOLERANCE;
            normalized_velocity = next_velocity;
            if settled {
                let (fiber_length, converged) =
                    self.solve_near(activation, length, lower, upper, normalized_velocity, guess);
                return (fiber_length, normalized_velocity, converged);
            }
        }
        let (fiber_length, _) =
            self.solve_near(activation, length, lower, upper, normalized_velocity, guess);
        (fiber_length, normalized_velocity, false)
    }

    /// The root near `guess` if ±2 % of it brackets one, otherwise over [lower, upper].
    fn solve_near(
        &self,
        activation: f64,
        length: f64,
        lower: f64,
        upper: f64,
        normalized_velocity: f64,
        guess: Option<f64>,
    ) -> (f64, bool) {
        if let Some(g) = guess {
            let (lo, hi) = ((0.98 * g).max(lower), (1.02 * g).min(upper));
            let (f_lo, f_hi) = (
                self.residual(activation, length, lo, normalized_velocity),
                self.residual(activation, length, hi, normalized_velocity),
            );
            if f_lo * f_hi <= 0.0 {
                return self.solve_fiber_length(
                    activation,
                    length,
                    (lo, f_lo),
                    (hi, f_hi),
                    normalized_velocity,
                );
            }
        }
        let f = |l: f64| self.residual(activation, length, l, normalized_velocity);
        self.solve_fiber_length(
            activation,
            length,
            (lower, f(lower)),
            (upper, f(upper)),
            normalized_velocity,
        )
    }

    /// Brent's method on [lower, upper] (with the residual at both ends) for the residual's root:
    /// (fibre length, converged).
    fn solve_fiber_length(
        &self,
        activation: f64,
        length: f64,
        (lower, f_lower): (f64, f64),
        (upper, f_upper): (f64, f64),
        normalized_velocity: f64,
    ) -> (f64, bool) {
        let f = |l: f64| self.residual(activation, length, l, normalized_velocity);
        let tolerance = EQUILIBRIUM_TOLERANCE;
        let (mut a, mut b) = (lower, upper);
        let (mut fa, mut fb) = (f_lower, f_upper);
        if fb.abs() <= tolerance {
            return (b, true);
        }
        if fa.abs() <= tolerance {
            return (a, true);
        }
        if fa * fb > 0.0 {
            // No sign change: the tendon cannot balance the fibre anywhere in the range.
            return (if fa.abs() < fb.abs() { a } else { b }, false);
        }
        let (mut c, mut fc) = (a, fa);
        let mut d = b - a;
        let mut e = d;
        for _ in 0..200 {
            if fb * fc > 0.0 {
                c = a;
                fc = fa;
                d = b - a;
                e = d;
            }
            if fc.abs() < fb.abs() {
                a = b;
                b = c;
                c = a;
                fa = fb;
                fb = fc;
                fc = fa;
            }
            let tol = 2.0 * f64::EPSILON * b.abs() + 1e-15 * self.parameters.optimal_fiber_length;
            let m = 0.5 * (c - b);
            if fb.abs() <= tolerance || m.abs() <= tol {
                return (b, true);
            }
            if e.abs() >= tol && fa.abs() > fb.abs() {
                let s = fb / fa;
                let (mut p, mut q);
                if a == c {
                    p = 2.0 * m * s;
                    q = 1.0 - s;
                } else {
                    let qa = fa / fc;
                    let r = fb / fc;
                    p = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0));
                    q = (qa - 1.0) * (r - 1.0) * (s - 1.0);
                }
                if p > 0.0 {
                    q = -q;
                } else {
                    p = -p;
                }
                if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                    e = d;
                    d = p / q;
                } else {
                    d = m;
                    e = m;
                }
            } else {
                d = m;
                e = m;
            }
            a = b;
            fa = fb;
            b += if d.abs() > tol { d } else { tol.copysign(m) };
            fb = f(b);
        }
        (b, false)
    }
}

#[cfg(test)]
mod gain_tests {
    use super::*;
    use crate::curves::Curves;

    /// The gain scales tendon and fibre force alike, so an elastic unit's force is exactly
    /// proportional to it and its fibre length does not change (calibration relies on this).
    #[test]
    fn elastic_force_is_proportional_to_the_strength_gain() {
        let mut p = MuscleParameters::new("soleus", Curves::by_name("thelen2003").unwrap());
        p.max_isometric_force = 3549.0;
        p.optimal_fiber_length = 0.05;
        p.tendon_slack_length = 0.25;
        p.pennation_angle_at_optimal = 0.436;
        p.tendon = Tendon::QuasiStatic;
        let unit = MuscleTendonUnit::new(p.clone()).unwrap();
        p.strength_gain = 1.7;
        let stronger = MuscleTendonUnit::new(p).unwrap();
        for (a, l, v) in [
            (0.05, 0.30, 0.0),
            (0.5, 0.31, -0.1),
            (1.0, 0.295, 0.2),
            (0.3, 0.305, 0.05),
        ] {
            let (s1, s2) = (unit.state(a, l, v), stronger.state(a, l, v));
            assert!(s1.tendon_force > 0.0);
            assert!(
                (s2.tendon_force - 1.7 * s1.tendon_force).abs() <= 1e-12 * s2.tendon_force,
                "{a} {l} {v}"
            );
            assert_eq!(s2.fiber_length, s1.fiber_length);
        }
    }
}

#[cfg(test)]
mod equilibrium_tests {
    use super::*;
    use crate::curves::Curves;

    fn soleus() -> MuscleTendonUnit {
        let mut p = MuscleParameters::new("soleus", Curves::by_name("thelen2003").unwrap());
        p.max_isometric_force = 3549.0;
        p.optimal_fiber_length = 0.05;
        p.tendon_slack_length = 0.25;
        p.pennation_angle_at_optimal = 0.436;
        p.tendon = Tendon::QuasiStatic;
        MuscleTendonUnit::new(p).unwrap()
    }

    /// Frame `i` of a gait-like sequence at 100 Hz: (activation, length (m), speed (m/s)), the
    /// length swinging by `swing` m around 0.30 m once a second.
    fn frame(i: usize, swing: f64) -> (f64, f64, f64) {
        let phase = 2.0 * std::f64::consts::PI * i as f64 / 100.0;
        (
            0.4 + 0.35 * phase.sin(),
            0.30 + swing * phase.cos(),
            -swing * 2.0 * std::f64::consts::PI * phase.sin(),
        )
    }

    /// A gait-like sequence at 100 Hz: Newton's method from the previous frame and Brent's
    /// method from scratch reach the same equilibrium.
    #[test]
    fn warm_started_and_bracketed_equilibria_agree() {
        let unit = soleus();
        let mut previous: Option<MuscleState> = None;
        let mut newton_frames = 0;
        for i in 0..300 {
            let (a, l, v) = frame(i, 0.01);
            let warm = unit.state_near(a, l, v, previous.as_ref());
            let cold = unit.state(a, l, v);
            assert!(
                !warm.flags.not_converged && !cold.flags.not_converged,
                "frame {i}"
            );
            assert!(
                (warm.tendon_force - cold.tendon_force).abs() <= 1e-9 * cold.tendon_force,
                "frame {i}: {} vs {}",
                warm.tendon_force,
                cold.tendon_force
            );
            assert!(
                (warm.normalized_fiber_velocity - cold.normalized_fiber_velocity).abs() <= 1e-8
            );
            if let Some(p) = &previous {
                newton_frames += unit
                    .newton_equilibrium(a, l, v, p.fiber_length, p.normalized_fiber_velocity)
                    .is_some() as usize;
            }
            previous = Some(warm);
        }
        assert!(
            newton_frames > 290,
            "Newton's method took {newton_frames} of 299 frames"
        );
    }

    /// The quasi-static split is the derivative of the static equilibrium: at a slow speed the
    /// fibre velocity equals dl_M/dl_MT · v_MT, with dl_M/dl_MT by a central difference of
    /// zero-speed equilibria.
    #[test]
    fn slow_fiber_velocity_is_the_derivative_of_the_static_equilibrium() {
        let unit = soleus();
        for (a, l) in [(0.2, 0.295), (0.6, 0.30), (1.0, 0.305)] {
            let step = 1e-6;
            let derivative = (unit.state(a, l + step, 0.0).fiber_length
                - unit.state(a, l - step, 0.0).fiber_length)
                / (2.0 * step);
            let speed = 1e-6;
            let moving = unit.state(a, l, speed);
            let expected = derivative * speed;
            assert!(
                (moving.fiber_velocity - expected).abs() <= 1e-5 * expected.abs(),
                "a = {a}, l = {l}: {} vs {expected}",
                moving.fiber_velocity
            );
        }
    }

    /// The force-only path gives the full state's numbers, bit for bit, rigid and elastic.
    #[test]
    fn force_only_path_matches_the_full_state() {
        for tendon in [Tendon::Rigid, Tendon::QuasiStatic] {
            let mut p = soleus().parameters;
            p.tendon = tendon;
            let unit = MuscleTendonUnit::new(p).unwrap();
            let (mut state, mut equilibrium) = (None::<MuscleState>, None::<Equilibrium>);
            for i in 0..200 {
                let (a, l, v) = frame(i, 0.02);
                let s = unit.state_near(a, l, v, state.as_ref());
                let e = unit.force_near(a, l, v, equilibrium.as_ref());
                assert_eq!(s.tendon_force, e.tendon_force, "{tendon:?} frame {i}");
                assert_eq!(s.normalized_fiber_length, e.normalized_fiber_length);
                assert_eq!(s.normalized_fiber_velocity, e.normalized_fiber_velocity);
                state = Some(s);
                equilibrium = Some(e);
            }
        }
        // Slack: no force.
        let unit = soleus();
        assert_eq!(unit.force_near(1.0, 0.1, 0.0, None).tendon_force, 0.0);
    }

    /// The series path gives the force-only path's numbers frame by frame — bit for bit for a
    /// rigid tendon, to the solver's tolerance for an elastic one (started from an
    /// extrapolation instead of the previous frame): every curve family, pennation model,
    /// tendon, an activation-dependent optimal length, damping, and frames where the unit is
    /// slack or the fibre shortens faster than the curve allows.
    #[test]
    fn force_series_matches_frame_by_frame_forces() {
        let mut cases = 0;
        for family in ["thelen2003", "degroote2016", "vilimek"] {
            for pennation in [
                Pennation::ConstantThickness,
                Pennation::ConstantAngle,
                Pennation::None,
            ] {
                for (tendon, lambda, damping) in [
                    (Tendon::Rigid, 0.0, 0.0),
                    (Tendon::Rigid, 0.15, 0.0),
                    (Tendon::Rigid, 0.0, 0.1),
                    (Tendon::QuasiStatic, 0.0, 0.0),
                ] {
                    if tendon == Tendon::QuasiStatic && family == "vilimek" {
                        continue; // no tendon curve
                    }
                    let mut p = soleus().parameters;
                    p.curves = Curves::by_name(family).unwrap();
                    p.pennation = pennation;
                    p.tendon = tendon;
                    p.activation_fiber_length_change = lambda;
                    p.fiber_damping = damping;
                    p.strength_gain = 1.3;
                    let unit = MuscleTendonUnit::new(p).unwrap();
                    // Lengths from slack (0.24 m < l_TS = 0.25 m) to stretched, speeds up
                    // to ±3 m/s (beyond v_max·l_opt = 0.5 m/s).
                    let frames: Vec<(f64, f64, f64)> = (0..300)
                        .map(|i| {
                            let (a, l, v) = frame(i, 0.06);
                            (a, l, v * 8.0)
                        })
                        .collect();
                    let column = |k: usize| -> Vec<f64> {
                        frames.iter().map(|f| [f.0, f.1, f.2][k]).collect()
                    };
                    let times: Vec<f64> = (0..frames.len()).map(|i| i as f64 * 0.01).collect();
                    let (force, fibre) =
                        unit.force_series(&times, &column(0), &column(1), &column(2));
                    // The full-state series starts every frame where the force series does.
                    let states = unit.evaluate_series(&times, &column(0), &column(1), &column(2));
                    for (s, f) in states.iter().zip(&force) {
                        assert_eq!(s.tendon_force.to_bits(), f.to_bits());
                    }
                    let mut previous = None;
                    let mut slack = 0;
                    for (i, &(a, l, v)) in frames.iter().enumerate() {
                        let e = unit.force_near(a, l, v, previous.as_ref());
                        let label =
                            format!("{family} {pennation:?} {tendon:?} λ {lambda} frame {i}");
                        if tendon == Tendon::Rigid {
                            assert_eq!(force[i].to_bits(), e.tendon_force.to_bits(), "{label}");
                            assert_eq!(
                                fibre[i].to_bits(),
                                e.normalized_fiber_length.to_bits(),
                                "{label}"
                            );
                        } else {
                            // Started elsewhere: the same equilibrium to tolerance, where
                            // there is one (at 8× the speeds, Brent's method finds none in
                            // some frames).
                            if unit.state(a, l, v).flags.not_converged {
                                previous = Some(e);
                                continue;
                            }
                            assert!(
                                (force[i] - e.tendon_force).abs() <= 1e-9 * unit.max_force(),
                                "{label}: {} vs {}",
                                force[i],
                                e.tendon_force
                            );
                            assert!(
                                (fibre[i] - e.normalized_fiber_length).abs() <= 1e-9,
                                "{label}"
                            );
                        }
                        slack += (l <= 0.25) as usize;
                        if l <= 0.25 && tendon == Tendon::Rigid {
                            assert_eq!(force[i], 0.0, "{label}");
                        }
                        previous = Some(e);
                    }
                    assert!(slack > 0 && slack < 300, "{family} {pennation:?}: {slack}");
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, 33);
    }
}

#[cfg(test)]
mod bounds {
    use crate::{Curves, MuscleError, MuscleParameters, MuscleTendonUnit, Tendon};

    /// Each parameter beyond its physiological bound (docs/configuration.md) is refused, naming it.
    #[test]
    fn parameters_beyond_their_bounds_are_refused_by_name() {
        let base = || {
            let mut p = MuscleParameters::new("m", Curves::by_name("thelen2003").unwrap());
            p.tendon = Tendon::Elastic;
            p
        };
        type Edit = fn(&mut MuscleParameters);
        let cases: [(&str, Edit); 7] = [
            ("optimal_fiber_length", |p| p.optimal_fiber_length = 1e308),
            ("tendon_slack_length", |p| p.tendon_slack_length = 6.0),
            ("tendon_slack_length", |p| p.tendon_slack_length = 0.0),
            ("max_isometric_force", |p| p.max_isometric_force = 2e5),
            ("max_contraction_velocity", |p| {
                p.max_contraction_velocity = 1e3
            }),
            ("fiber_damping", |p| p.fiber_damping = 50.0),
            ("pennation_angle_at_optimal", |p| {
                p.pennation_angle_at_optimal = 2.0
            }),
        ];
        assert!(MuscleTendonUnit::new(base()).is_ok());
        for (name, edit) in cases {
            let mut p = base();
            edit(&mut p);
            match MuscleTendonUnit::new(p) {
                Err(MuscleError::Parameter { parameter, .. }) => assert_eq!(parameter, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }
}
