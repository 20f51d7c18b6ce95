//! The nonlinear calibration parameters: what each changes, its current value in a subject,
//! and a subject with candidate values applied.

use crate::CalibrateError;
use myodyn_activation::{Activation, Dynamics, Shape};
use myodyn_model::Subject;
use myodyn_muscle::MuscleTendonUnit;

/// What a calibration parameter changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// `shape_factor`: A of the exponential excitation–activation shape.
    ShapeFactor,
    /// `delay_s`: the electromechanical delay (s).
    Delay,
    /// `activation_time_constant_s` of first-order or De Groote dynamics (s).
    ActivationTimeConstant,
    /// `deactivation_time_constant_s` of first-order or De Groote dynamics (s).
    DeactivationTimeConstant,
    /// `rise_time_constant_s` of Vilimek's dynamics (s).
    RiseTimeConstant,
    /// `fall_time_constant_s` of Vilimek's dynamics (s).
    FallTimeConstant,
    /// `c1` of the recursive (CEINMS) dynamics.
    C1,
    /// `c2` of the recursive (CEINMS) dynamics.
    C2,
    /// `optimal_fiber_length_scale`: a factor on the optimal fibre length.
    OptimalFiberLengthScale,
    /// `tendon_slack_length_scale`: a factor on the tendon slack length.
    TendonSlackLengthScale,
    /// `max_contraction_velocity` in optimal fibre lengths per second.
    MaxContractionVelocity,
    /// `strength_gain`: not searched but solved exactly with the other gains; a variable of
    /// this kind ties its muscles to one gain (or sets one muscle's gain bounds).
    StrengthGain,
}

impl Kind {
    /// Whether it changes the activation dynamics' response (the delay and the shape are
    /// applied when the response is read).
    pub fn changes_dynamics(self) -> bool {
        matches!(
            self,
            Kind::ActivationTimeConstant
                | Kind::DeactivationTimeConstant
                | Kind::RiseTimeConstant
                | Kind::FallTimeConstant
                | Kind::C1
                | Kind::C2
        )
    }

    /// The kind a configuration names (`[[calibration.parameter]] name`), or None.
    pub fn parse(name: &str) -> Option<Kind> {
        Some(match name {
            "shape_factor" => Kind::ShapeFactor,
            "delay_s" => Kind::Delay,
            "activation_time_constant_s" => Kind::ActivationTimeConstant,
            "deactivation_time_constant_s" => Kind::DeactivationTimeConstant,
            "rise_time_constant_s" => Kind::RiseTimeConstant,
            "fall_time_constant_s" => Kind::FallTimeConstant,
            "c1" => Kind::C1,
            "c2" => Kind::C2,
            "optimal_fiber_length_scale" => Kind::OptimalFiberLengthScale,
            "tendon_slack_length_scale" => Kind::TendonSlackLengthScale,
            "max_contraction_velocity" => Kind::MaxContractionVelocity,
            "strength_gain" => Kind::StrengthGain,
            _ => return None,
        })
    }
}

/// A tuned quantity: one number applied to one or more muscles.
#[derive(Debug, Clone)]
pub struct Variable {
    /// How reports name it, e.g. "delay_s (global)" or "tendon_slack_length_scale soleus_r".
    pub label: String,
    /// What it changes.
    pub kind: Kind,
    /// The muscles it applies to (indices in subject order).
    pub muscles: Vec<usize>,
    /// Its lower bound.
    pub lower: f64,
    /// Its upper bound.
    pub upper: f64,
    /// Where the search starts: the subject's value, clamped into the bounds.
    pub initial: f64,
}

/// How the strength gains are solved: which gain each muscle takes (muscles tied by a
/// `strength_gain` variable share one), each gain's bounds, label and starting value.
#[derive(Debug, Clone, PartialEq)]
pub struct GainLayout {
    /// Per muscle (subject order): the index of its gain.
    pub of_muscle: Vec<usize>,
    /// Per gain: "strength_gain MUSCLE" for a muscle of its own, else the variable's label.
    pub labels: Vec<String>,
    /// Per gain: its lower bound.
    pub lower: Vec<f64>,
    /// Per gain: its upper bound.
    pub upper: Vec<f64>,
    /// Per gain: the mean of its muscles' gains in the subject as given.
    pub initial: Vec<f64>,
}

impl GainLayout {
    /// One gain per muscle within `bounds`, except where a `strength_gain` variable of `ties`
    /// ties its muscles to one gain (its own bounds). A muscle in two ties is an error.
    pub fn new(
        subject: &Subject,
        ties: &[Variable],
        bounds: [f64; 2],
    ) -> Result<GainLayout, CalibrateError> {
        let n = subject.muscles.len();
        let mut of_muscle = vec![usize::MAX; n];
        let mut layout = GainLayout {
            of_muscle: Vec::new(),
            labels: Vec::new(),
            lower: Vec::new(),
            upper: Vec::new(),
            initial: Vec::new(),
        };
        let gain = |i: usize| subject.muscles[i].unit.parameters.strength_gain;
        for tie in ties.iter().filter(|v| v.kind == Kind::StrengthGain) {
            let index = layout.labels.len();
            for &i in &tie.muscles {
                if of_muscle[i] != usize::MAX {
                    return Err(CalibrateError::TiedTwice {
                        muscle: subject.muscles[i].name().to_string(),
                        first: layout.labels[of_muscle[i]].clone(),
                        second: tie.label.clone(),
                    });
                }
                of_muscle[i] = index;
            }
            layout.labels.push(tie.label.clone());
            layout.lower.push(tie.lower);
            layout.upper.push(tie.upper);
            let mean = tie.muscles.iter().map(|&i| gain(i)).sum::<f64>() / tie.muscles.len() as f64;
            layout.initial.push(mean.clamp(tie.lower, tie.upper));
        }
        for i in 0..n {
            if of_muscle[i] == usize::MAX {
                of_muscle[i] = layout.labels.len();
                layout
                    .labels
                    .push(format!("strength_gain {}", subject.muscles[i].name()));
                layout.lower.push(bounds[0]);
                layout.upper.push(bounds[1]);
                layout.initial.push(gain(i));
            }
        }
        layout.of_muscle = of_muscle;
        Ok(layout)
    }

    /// How many gains are solved.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are none (a subject without muscles).
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Every muscle's gain from the solved gains.
    pub fn per_muscle(&self, gains: &[f64]) -> Vec<f64> {
        self.of_muscle.iter().map(|&k| gains[k]).collect()
    }
}

/// The activation-dynamics number a kind names (the delay, a time constant, C1, C2), if the
/// muscle's activation model has it: the one place that maps kinds to fields, for reading and
/// for setting.
fn dynamics_value(kind: Kind, activation: &mut Activation) -> Option<&mut f64> {
    match (kind, &mut activation.dynamics) {
        (Kind::Delay, _) => Some(&mut activation.delay_s),
        (
            Kind::ActivationTimeConstant,
            Dynamics::FirstOrder {
                activation_time_constant_s,
                ..
            }
            | Dynamics::DeGroote2016 {
                activation_time_constant_s,
                ..
            },
        ) => Some(activation_time_constant_s),
        (
            Kind::DeactivationTimeConstant,
            Dynamics::FirstOrder {
                deactivation_time_constant_s,
                ..
            }
            | Dynamics::DeGroote2016 {
                deactivation_time_constant_s,
                ..
            },
        ) => Some(deactivation_time_constant_s),
        (
            Kind::RiseTimeConstant,
            Dynamics::Vilimek {
                rise_time_constant_s,
                ..
            },
        ) => Some(rise_time_constant_s),
        (
            Kind::FallTimeConstant,
            Dynamics::Vilimek {
                fall_time_constant_s,
                ..
            },
        ) => Some(fall_time_constant_s),
        (Kind::C1, Dynamics::Recursive { c1, .. }) => Some(c1),
        (Kind::C2, Dynamics::Recursive { c2, .. }) => Some(c2),
        _ => None,
    }
}

/// The subject's current value of a parameter for muscle `i` (scales are 1).
pub fn current(subject: &Subject, kind: Kind, i: usize) -> Option<f64> {
    let m = &subject.muscles[i];
    match kind {
        Kind::ShapeFactor => match m.activation.shape {
            Shape::Exponential { shape_factor } => Some(shape_factor),
            Shape::Linear => Some(-0.01),
            Shape::Piecewise { .. } => None,
        },
        Kind::OptimalFiberLengthScale | Kind::TendonSlackLengthScale => Some(1.0),
        Kind::MaxContractionVelocity => Some(m.unit.parameters.max_contraction_velocity),
        Kind::StrengthGain => Some(m.unit.parameters.strength_gain),
        _ => dynamics_value(kind, &mut m.activation.clone()).map(|v| *v),
    }
}

/// The subject with the nonlinear parameters `theta` applied and every strength gain set to
/// `gains` (None: kept). Fails if a value makes a muscle invalid.
pub fn apply(
    subject: &Subject,
    variables: &[Variable],
    theta: &[f64],
    gains: Option<&[f64]>,
) -> Result<Subject, CalibrateError> {
    let mut s = subject.clone();
    for (v, &x) in variables.iter().zip(theta) {
        for &i in &v.muscles {
            let m = &mut s.muscles[i];
            let a = &mut m.activation;
            match v.kind {
                Kind::ShapeFactor => a.shape = Shape::Exponential { shape_factor: x },
                Kind::OptimalFiberLengthScale
                | Kind::TendonSlackLengthScale
                | Kind::MaxContractionVelocity
                | Kind::StrengthGain => {}
                kind => match dynamics_value(kind, a) {
                    Some(value) => *value = x,
                    None => {
                        return Err(CalibrateError::NotApplicable {
                            parameter: v.label.clone(),
                            muscle: m.name().to_string(),
                        })
                    }
                },
            }
            a.validate().map_err(|source| CalibrateError::Activation {
                muscle: m.name().to_string(),
                source,
            })?;
        }
    }
    for (i, m) in s.muscles.iter_mut().enumerate() {
        let mut p = subject.muscles[i].unit.parameters.clone();
        for (v, &x) in variables.iter().zip(theta) {
            if v.muscles.contains(&i) {
                match v.kind {
                    Kind::OptimalFiberLengthScale => p.optimal_fiber_length *= x,
                    Kind::TendonSlackLengthScale => p.tendon_slack_length *= x,
                    Kind::MaxContractionVelocity => p.max_contraction_velocity = x,
                    Kind::StrengthGain => p.strength_gain = x,
                    _ => {}
                }
            }
        }
        if let Some(g) = gains {
            p.strength_gain = g[i];
        }
        m.unit = MuscleTendonUnit::new(p).map_err(|source| CalibrateError::Muscle {
            muscle: subject.muscles[i].name().to_string(),
            source,
        })?;
    }
    Ok(s)
}
