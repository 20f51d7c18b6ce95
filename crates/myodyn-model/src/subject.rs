//! The subject file (TOML): degrees of freedom, muscles with their parameters, activation
//! models and EMG channels. A `[defaults]` table gives values every muscle takes unless it sets
//! its own; every table rejects unknown keys. Documented in docs/subject.md.

use crate::geometry::PolynomialPath;
use crate::{invalid, ModelError};
use myodyn_activation::{Activation, Dynamics, Shape};
use myodyn_muscle::{
    max_isometric_force_from_pcsa, Curves, MuscleParameters, MuscleTendonUnit, Pennation,
    PointCurve, Tendon, DEFAULT_SPECIFIC_TENSION_N_PER_CM2,
};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
/// A subject file as written (TOML), before validation: see [`Subject::parse`].
pub struct SubjectFile {
    /// The subject's name.
    pub name: Option<String>,
    /// Degrees of freedom (coordinate names) the subject's moments are computed about.
    pub dofs: Vec<String>,
    #[serde(default)]
    /// `[defaults]`: values every muscle takes unless it sets its own.
    pub defaults: MuscleSpec,
    #[serde(default, rename = "muscle")]
    /// `[[muscle]]`: the muscles, in order.
    pub muscles: Vec<MuscleSpec>,
}

/// One muscle's entries (or the defaults). Every key is optional here; what a muscle needs
/// and neither it nor `[defaults]` gives is an error naming the muscle and the key.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MuscleSpec {
    /// The muscle's name (the column of the geometry tables).
    pub name: Option<String>,
    /// Subject-file key `max_isometric_force`, N (docs/subject.md).
    pub max_isometric_force: Option<f64>,
    /// Subject-file key `pcsa_cm2`, cm² (with the specific tension instead of F_max) (docs/subject.md).
    pub pcsa_cm2: Option<f64>,
    /// Subject-file key `specific_tension_n_per_cm2`, N/cm² (docs/subject.md).
    pub specific_tension_n_per_cm2: Option<f64>,
    /// Subject-file key `optimal_fiber_length`, m (docs/subject.md).
    pub optimal_fiber_length: Option<f64>,
    /// Subject-file key `tendon_slack_length`, m (docs/subject.md).
    pub tendon_slack_length: Option<f64>,
    /// Subject-file key `pennation_angle_at_optimal`, rad (docs/subject.md).
    pub pennation_angle_at_optimal: Option<f64>,
    /// Subject-file key `max_contraction_velocity`, optimal fibre lengths per s (docs/subject.md).
    pub max_contraction_velocity: Option<f64>,
    /// Subject-file key `maximum_pennation_angle`, rad (docs/subject.md).
    pub maximum_pennation_angle: Option<f64>,
    /// Subject-file key `strength_gain`: the factor on F_max calibration tunes (docs/subject.md).
    pub strength_gain: Option<f64>,
    /// Subject-file key `fiber_damping`, normalised (docs/subject.md).
    pub fiber_damping: Option<f64>,
    /// λ: the optimal fibre length grows as l_opt·(λ(1 − a) + 1) at low activation (CEINMS's
    /// `percentageChange`, Lloyd & Besier 2003); 0 for none.
    pub activation_fiber_length_change: Option<f64>,
    /// vilimek | thelen2003 | degroote2016 | millard2012 | points
    pub family: Option<String>,
    /// constant_thickness | constant_angle | none
    pub pennation: Option<String>,
    /// rigid | elastic
    pub tendon: Option<String>,
    /// `[muscle.curve]`: the family's curve parameters.
    pub curve: Option<CurveSpec>,
    /// `[muscle.activation]`: the activation model.
    pub activation: Option<ActivationSpec>,
    /// EMG channels whose weighted mean is this muscle's excitation; `[]` for a muscle
    /// declared without EMG.
    pub channels: Option<Vec<String>>,
    /// Weights of `channels` (default: equal).
    pub weights: Option<Vec<f64>>,
    /// `[muscle.path]`: a polynomial path in the joint angles.
    pub path: Option<PathSpec>,
    /// Free text (e.g. how an import mapped the muscle).
    pub note: Option<String>,
}

/// Curve parameter overrides; each belongs to one family.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    // vilimek
    /// Subject-file key `active_half_width` (vilimek) (docs/subject.md).
    pub active_half_width: Option<f64>,
    /// Subject-file key `hill_curvature` (vilimek) (docs/subject.md).
    pub hill_curvature: Option<f64>,
    /// Subject-file key `eccentric_plateau` (vilimek) (docs/subject.md).
    pub eccentric_plateau: Option<f64>,
    /// Subject-file key `eccentric_curvature` (vilimek) (docs/subject.md).
    pub eccentric_curvature: Option<f64>,
    // thelen2003 (OpenSim property names)
    #[serde(rename = "FmaxTendonStrain")]
    /// Subject-file key `FmaxTendonStrain` (thelen2003) (docs/subject.md).
    pub fmax_tendon_strain: Option<f64>,
    #[serde(rename = "FmaxMuscleStrain")]
    /// Subject-file key `FmaxMuscleStrain` (thelen2003) (docs/subject.md).
    pub fmax_muscle_strain: Option<f64>,
    #[serde(rename = "KshapeActive")]
    /// Subject-file key `KshapeActive` (thelen2003) (docs/subject.md).
    pub kshape_active: Option<f64>,
    #[serde(rename = "KshapePassive")]
    /// Subject-file key `KshapePassive` (thelen2003) (docs/subject.md).
    pub kshape_passive: Option<f64>,
    #[serde(rename = "Af")]
    /// Subject-file key `Af` (thelen2003) (docs/subject.md).
    pub af: Option<f64>,
    #[serde(rename = "Flen")]
    /// Subject-file key `Flen` (thelen2003) (docs/subject.md).
    pub flen: Option<f64>,
    /// Subject-file key `fv_linear_extrap_threshold` (thelen2003) (docs/subject.md).
    pub fv_linear_extrap_threshold: Option<f64>,
    // degroote2016
    /// Subject-file key `passive_fiber_strain_at_one_norm_force` (degroote2016) (docs/subject.md).
    pub passive_fiber_strain_at_one_norm_force: Option<f64>,
    /// Subject-file key `passive_shape` (degroote2016) (docs/subject.md).
    pub passive_shape: Option<f64>,
    /// Subject-file key `tendon_strain_at_one_norm_force` (degroote2016) (docs/subject.md).
    pub tendon_strain_at_one_norm_force: Option<f64>,
    // millard2012 (OpenSim property names; the fibre and tendon curves' prefixed fiber_/tendon_;
    // tendon_strain_at_one_norm_force is shared with degroote2016)
    /// Subject-file key `min_norm_active_fiber_length` (millard2012; OpenSim's property) (docs/subject.md).
    pub min_norm_active_fiber_length: Option<f64>,
    /// Subject-file key `transition_norm_fiber_length` (millard2012; OpenSim's property) (docs/subject.md).
    pub transition_norm_fiber_length: Option<f64>,
    /// Subject-file key `max_norm_active_fiber_length` (millard2012; OpenSim's property) (docs/subject.md).
    pub max_norm_active_fiber_length: Option<f64>,
    /// Subject-file key `shallow_ascending_slope` (millard2012; OpenSim's property) (docs/subject.md).
    pub shallow_ascending_slope: Option<f64>,
    /// Subject-file key `minimum_value` (millard2012; OpenSim's property) (docs/subject.md).
    pub minimum_value: Option<f64>,
    /// Subject-file key `concentric_slope_at_vmax` (millard2012; OpenSim's property) (docs/subject.md).
    pub concentric_slope_at_vmax: Option<f64>,
    /// Subject-file key `concentric_slope_near_vmax` (millard2012; OpenSim's property) (docs/subject.md).
    pub concentric_slope_near_vmax: Option<f64>,
    /// Subject-file key `isometric_slope` (millard2012; OpenSim's property) (docs/subject.md).
    pub isometric_slope: Option<f64>,
    /// Subject-file key `eccentric_slope_at_vmax` (millard2012; OpenSim's property) (docs/subject.md).
    pub eccentric_slope_at_vmax: Option<f64>,
    /// Subject-file key `eccentric_slope_near_vmax` (millard2012; OpenSim's property) (docs/subject.md).
    pub eccentric_slope_near_vmax: Option<f64>,
    /// Subject-file key `max_eccentric_velocity_force_multiplier` (millard2012; OpenSim's property) (docs/subject.md).
    pub max_eccentric_velocity_force_multiplier: Option<f64>,
    /// Subject-file key `concentric_curviness` (millard2012; OpenSim's property) (docs/subject.md).
    pub concentric_curviness: Option<f64>,
    /// Subject-file key `eccentric_curviness` (millard2012; OpenSim's property) (docs/subject.md).
    pub eccentric_curviness: Option<f64>,
    /// Subject-file key `fiber_strain_at_zero_force` (millard2012; OpenSim's property) (docs/subject.md).
    pub fiber_strain_at_zero_force: Option<f64>,
    /// Subject-file key `fiber_strain_at_one_norm_force` (millard2012; OpenSim's property) (docs/subject.md).
    pub fiber_strain_at_one_norm_force: Option<f64>,
    /// Subject-file key `fiber_stiffness_at_low_force` (millard2012; OpenSim's property) (docs/subject.md).
    pub fiber_stiffness_at_low_force: Option<f64>,
    /// Subject-file key `fiber_stiffness_at_one_norm_force` (millard2012; OpenSim's property) (docs/subject.md).
    pub fiber_stiffness_at_one_norm_force: Option<f64>,
    /// Subject-file key `fiber_curviness` (millard2012; OpenSim's property) (docs/subject.md).
    pub fiber_curviness: Option<f64>,
    /// Subject-file key `tendon_stiffness_at_one_norm_force` (millard2012; OpenSim's property) (docs/subject.md).
    pub tendon_stiffness_at_one_norm_force: Option<f64>,
    /// Subject-file key `tendon_norm_force_at_toe_end` (millard2012; OpenSim's property) (docs/subject.md).
    pub tendon_norm_force_at_toe_end: Option<f64>,
    /// Subject-file key `tendon_curviness` (millard2012; OpenSim's property) (docs/subject.md).
    pub tendon_curviness: Option<f64>,
    // points: curves through points (default: CEINMS's curves)
    /// Subject-file key `active_force_length` (points) (docs/subject.md).
    pub active_force_length: Option<PointsSpec>,
    /// Subject-file key `passive_force_length` (points) (docs/subject.md).
    pub passive_force_length: Option<PointsSpec>,
    /// Subject-file key `force_velocity` (points) (docs/subject.md).
    pub force_velocity: Option<PointsSpec>,
    /// Subject-file key `tendon_force_length` (points) (docs/subject.md).
    pub tendon_force_length: Option<PointsSpec>,
}

/// A curve through points: `{ x = [...], y = [...] }`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointsSpec {
    /// Abscissae, increasing.
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa.
    pub y: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
/// `[muscle.activation]` as written.
pub struct ActivationSpec {
    /// none | vilimek | first_order | degroote2016 | recursive
    pub model: Option<String>,
    /// Subject-file key `activation_time_constant_s`, s (docs/subject.md).
    pub activation_time_constant_s: Option<f64>,
    /// Subject-file key `deactivation_time_constant_s`, s (docs/subject.md).
    pub deactivation_time_constant_s: Option<f64>,
    /// Subject-file key `minimum_activation` (docs/subject.md).
    pub minimum_activation: Option<f64>,
    /// Subject-file key `rise_time_constant_s`, s (docs/subject.md).
    pub rise_time_constant_s: Option<f64>,
    /// Subject-file key `fall_time_constant_s`, s (docs/subject.md).
    pub fall_time_constant_s: Option<f64>,
    /// Subject-file key `smoothing` (degroote2016 dynamics) (docs/subject.md).
    pub smoothing: Option<f64>,
    /// Subject-file key `c1` (recursive) (docs/subject.md).
    pub c1: Option<f64>,
    /// Subject-file key `c2` (recursive) (docs/subject.md).
    pub c2: Option<f64>,
    /// Subject-file key `reference_rate_hz` (recursive), Hz (docs/subject.md).
    pub reference_rate_hz: Option<f64>,
    /// Subject-file key `delay_s`: electromechanical delay, s (docs/subject.md).
    pub delay_s: Option<f64>,
    /// linear | exponential | piecewise
    pub shape: Option<String>,
    /// Subject-file key `shape_factor` (docs/subject.md).
    pub shape_factor: Option<f64>,
    /// Subject-file key `max_step_s`: the longest integration step, s (docs/subject.md).
    pub max_step_s: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[muscle.path]` as written: coordinates and terms [c, p_1, …, p_n].
pub struct PathSpec {
    /// Joint angles (rad) the polynomial is in, as named in the kinematics file.
    pub coordinates: Vec<String>,
    /// Each term: [coefficient, exponent of each coordinate...].
    pub terms: Vec<Vec<f64>>,
}

/// One muscle of a subject, ready to evaluate.
#[derive(Debug, Clone)]
pub struct SubjectMuscle {
    /// Its muscle-tendon unit.
    pub unit: MuscleTendonUnit,
    /// Its activation model.
    pub activation: Activation,
    /// The EMG channels that drive it.
    pub channels: Vec<String>,
    /// Normalised to sum to one.
    pub weights: Vec<f64>,
    /// Its polynomial path, if its geometry comes from joint angles.
    pub path: Option<PolynomialPath>,
    /// The subject file's `note`, e.g. what an import could not reproduce (the report shows
    /// it).
    pub note: Option<String>,
}

impl SubjectMuscle {
    /// Its name.
    pub fn name(&self) -> &str {
        &self.unit.parameters.name
    }
}

#[derive(Debug, Clone)]
/// A subject: its degrees of freedom and muscles, validated.
pub struct Subject {
    /// Its name.
    pub name: String,
    /// Its degrees of freedom.
    pub dofs: Vec<String>,
    /// Its muscles, in order.
    pub muscles: Vec<SubjectMuscle>,
}

macro_rules! pick {
    ($m:expr, $d:expr, $field:ident) => {
        $m.$field.clone().or_else(|| $d.$field.clone())
    };
}

impl Subject {
    /// Parse a subject file's text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Subject, ModelError> {
        let file: SubjectFile = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| {
                    format!(
                        ", line {}",
                        text[..s.start.min(text.len())].matches('\n').count() + 1
                    )
                })
                .unwrap_or_default();
            invalid(format!("{source}{line}"), e.message().trim().to_string())
        })?;
        Subject::from_file(file, source)
    }

    /// A subject from a parsed subject file; `source` names it in errors.
    pub fn from_file(file: SubjectFile, source: &str) -> Result<Subject, ModelError> {
        if file.dofs.is_empty() {
            return Err(invalid(
                source,
                "dofs is empty: list the degrees of freedom, e.g. dofs = [\"r_elbow_flex\"]",
            ));
        }
        if file.muscles.is_empty() {
            return Err(invalid(source, "no [[muscle]] tables"));
        }
        let mut muscles = Vec::with_capacity(file.muscles.len());
        for (i, spec) in file.muscles.iter().enumerate() {
            let name = spec
                .name
                .clone()
                .ok_or_else(|| invalid(format!("{source}: muscle {}", i + 1), "has no name"))?;
            if muscles.iter().any(|m: &SubjectMuscle| m.name() == name) {
                return Err(invalid(
                    format!("{source}: muscle '{name}'"),
                    "is defined twice",
                ));
            }
            muscles.push(build_muscle(&name, spec, &file.defaults, source)?);
        }
        Ok(Subject {
            name: file.name.unwrap_or_else(|| "subject".into()),
            dofs: file.dofs,
            muscles,
        })
    }

    /// The muscles' names, in order.
    pub fn muscle_names(&self) -> Vec<String> {
        self.muscles.iter().map(|m| m.name().to_string()).collect()
    }

    /// Every EMG channel any muscle uses, in first-use order.
    pub fn channels(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for m in &self.muscles {
            for c in &m.channels {
                if !out.contains(c) {
                    out.push(c.clone());
                }
            }
        }
        out
    }
}

fn build_muscle(
    name: &str,
    m: &MuscleSpec,
    d: &MuscleSpec,
    source: &str,
) -> Result<SubjectMuscle, ModelError> {
    let place = format!("{source}: muscle '{name}'");
    let missing = |key: &str| {
        invalid(
            &place,
            format!("no {key} (set it in the muscle or in [defaults])"),
        )
    };
    let family = pick!(m, d, family).unwrap_or_else(|| "thelen2003".into());
    let mut curves = Curves::by_name(&family).ok_or_else(|| {
        invalid(
            &place,
            format!("family '{family}': expected vilimek, thelen2003, degroote2016, millard2012 or points"),
        )
    })?;
    let merged_curve = merge_curve(d.curve.as_ref(), m.curve.as_ref());
    apply_curve_overrides(&mut curves, &merged_curve, &place)?;
    let mut p = MuscleParameters::new(name, curves);
    p.max_isometric_force = match (pick!(m, d, max_isometric_force), m.pcsa_cm2) {
        (_, Some(pcsa)) => max_isometric_force_from_pcsa(
            pcsa,
            pick!(m, d, specific_tension_n_per_cm2).unwrap_or(DEFAULT_SPECIFIC_TENSION_N_PER_CM2),
        ),
        (Some(f), None) => f,
        (None, None) => return Err(missing("max_isometric_force or pcsa_cm2")),
    };
    p.optimal_fiber_length =
        pick!(m, d, optimal_fiber_length).ok_or_else(|| missing("optimal_fiber_length"))?;
    p.tendon_slack_length =
        pick!(m, d, tendon_slack_length).ok_or_else(|| missing("tendon_slack_length"))?;
    p.pennation_angle_at_optimal = pick!(m, d, pennation_angle_at_optimal).unwrap_or(0.0);
    if let Some(v) = pick!(m, d, max_contraction_velocity) {
        p.max_contraction_velocity = v;
    }
    if let Some(v) = pick!(m, d, maximum_pennation_angle) {
        p.maximum_pennation_angle = v;
    }
    p.strength_gain = pick!(m, d, strength_gain).unwrap_or(1.0);
    p.fiber_damping = pick!(m, d, fiber_damping).unwrap_or(0.0);
    p.activation_fiber_length_change = pick!(m, d, activation_fiber_length_change).unwrap_or(0.0);
    p.pennation = match pick!(m, d, pennation)
        .as_deref()
        .unwrap_or("constant_thickness")
    {
        "constant_thickness" => Pennation::ConstantThickness,
        "constant_angle" => Pennation::ConstantAngle,
        "none" => Pennation::None,
        other => {
            return Err(invalid(
                &place,
                format!("pennation '{other}': expected constant_thickness, constant_angle or none"),
            ))
        }
    };
    p.tendon = match pick!(m, d, tendon).as_deref().unwrap_or("rigid") {
        "rigid" => Tendon::Rigid,
        "elastic" => Tendon::Elastic,
        "quasi_static" => Tendon::QuasiStatic,
        other => {
            return Err(invalid(
                &place,
                format!(
                    "tendon '{other}': expected rigid, elastic (fibre dynamics) or quasi_static"
                ),
            ))
        }
    };
    let unit = MuscleTendonUnit::new(p).map_err(|e| invalid(source, e.to_string()))?;
    let activation_spec = merge_activation(d.activation.as_ref(), m.activation.as_ref());
    let activation = build_activation(&activation_spec, &place)?;
    let channels = m.channels.clone().ok_or_else(|| {
        invalid(&place, "no channels key: list the EMG channels that drive it, or write channels = [] for a muscle without EMG")
    })?;
    let weights = match &m.weights {
        None => vec![1.0; channels.len()],
        Some(w) if w.len() == channels.len() && w.iter().all(|x| *x >= 0.0) && w.iter().sum::<f64>() > 0.0 => w.clone(),
        Some(w) => {
            return Err(invalid(
                &place,
                format!("weights {w:?}: expected one non-negative weight per channel ({} channels), not all zero", channels.len()),
            ))
        }
    };
    let total: f64 = weights.iter().sum();
    let weights = weights
        .iter()
        .map(|w| if total > 0.0 { w / total } else { 0.0 })
        .collect();
    let path = match &m.path {
        None => None,
        Some(spec) => {
            let mut terms = Vec::with_capacity(spec.terms.len());
            for t in &spec.terms {
                let (c, exponents) = t
                    .split_first()
                    .ok_or_else(|| invalid(&place, "empty path term"))?;
                let exponents = exponents
                    .iter()
                    .map(|e| {
                        if *e >= 0.0 && e.fract() == 0.0 {
                            Ok(*e as u32)
                        } else {
                            Err(invalid(
                                &place,
                                format!("path exponent {e} is not a whole number ≥ 0"),
                            ))
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                terms.push((*c, exponents));
            }
            Some(PolynomialPath::new(
                spec.coordinates.clone(),
                terms,
                &place,
            )?)
        }
    };
    Ok(SubjectMuscle {
        unit,
        activation,
        channels,
        weights,
        path,
        note: m.note.clone(),
    })
}

fn merge_curve(d: Option<&CurveSpec>, m: Option<&CurveSpec>) -> CurveSpec {
    let d = d.cloned().unwrap_or_default();
    let m = m.cloned().unwrap_or_default();
    CurveSpec {
        active_half_width: m.active_half_width.or(d.active_half_width),
        hill_curvature: m.hill_curvature.or(d.hill_curvature),
        eccentric_plateau: m.eccentric_plateau.or(d.eccentric_plateau),
        eccentric_curvature: m.eccentric_curvature.or(d.eccentric_curvature),
        fmax_tendon_strain: m.fmax_tendon_strain.or(d.fmax_tendon_strain),
        fmax_muscle_strain: m.fmax_muscle_strain.or(d.fmax_muscle_strain),
        kshape_active: m.kshape_active.or(d.kshape_active),
        kshape_passive: m.kshape_passive.or(d.kshape_passive),
        af: m.af.or(d.af),
        flen: m.flen.or(d.flen),
        fv_linear_extrap_threshold: m
            .fv_linear_extrap_threshold
            .or(d.fv_linear_extrap_threshold),
        passive_fiber_strain_at_one_norm_force: m
            .passive_fiber_strain_at_one_norm_force
            .or(d.passive_fiber_strain_at_one_norm_force),
        passive_shape: m.passive_shape.or(d.passive_shape),
        tendon_strain_at_one_norm_force: m
            .tendon_strain_at_one_norm_force
            .or(d.tendon_strain_at_one_norm_force),
        min_norm_active_fiber_length: m
            .min_norm_active_fiber_length
            .or(d.min_norm_active_fiber_length),
        transition_norm_fiber_length: m
            .transition_norm_fiber_length
            .or(d.transition_norm_fiber_length),
        max_norm_active_fiber_length: m
            .max_norm_active_fiber_length
            .or(d.max_norm_active_fiber_length),
        shallow_ascending_slope: m.shallow_ascending_slope.or(d.shallow_ascending_slope),
        minimum_value: m.minimum_value.or(d.minimum_value),
        concentric_slope_at_vmax: m.concentric_slope_at_vmax.or(d.concentric_slope_at_vmax),
        concentric_slope_near_vmax: m
            .concentric_slope_near_vmax
            .or(d.concentric_slope_near_vmax),
        isometric_slope: m.isometric_slope.or(d.isometric_slope),
        eccentric_slope_at_vmax: m.eccentric_slope_at_vmax.or(d.eccentric_slope_at_vmax),
        eccentric_slope_near_vmax: m.eccentric_slope_near_vmax.or(d.eccentric_slope_near_vmax),
        max_eccentric_velocity_force_multiplier: m
            .max_eccentric_velocity_force_multiplier
            .or(d.max_eccentric_velocity_force_multiplier),
        concentric_curviness: m.concentric_curviness.or(d.concentric_curviness),
        eccentric_curviness: m.eccentric_curviness.or(d.eccentric_curviness),
        fiber_strain_at_zero_force: m
            .fiber_strain_at_zero_force
            .or(d.fiber_strain_at_zero_force),
        fiber_strain_at_one_norm_force: m
            .fiber_strain_at_one_norm_force
            .or(d.fiber_strain_at_one_norm_force),
        fiber_stiffness_at_low_force: m
            .fiber_stiffness_at_low_force
            .or(d.fiber_stiffness_at_low_force),
        fiber_stiffness_at_one_norm_force: m
            .fiber_stiffness_at_one_norm_force
            .or(d.fiber_stiffness_at_one_norm_force),
        fiber_curviness: m.fiber_curviness.or(d.fiber_curviness),
        tendon_stiffness_at_one_norm_force: m
            .tendon_stiffness_at_one_norm_force
            .or(d.tendon_stiffness_at_one_norm_force),
        tendon_norm_force_at_toe_end: m
            .tendon_norm_force_at_toe_end
            .or(d.tendon_norm_force_at_toe_end),
        tendon_curviness: m.tendon_curviness.or(d.tendon_curviness),
        active_force_length: m.active_force_length.or(d.active_force_length),
        passive_force_length: m.passive_force_length.or(d.passive_force_length),
        force_velocity: m.force_velocity.or(d.force_velocity),
        tendon_force_length: m.tendon_force_length.or(d.tendon_force_length),
    }
}

fn apply_curve_overrides(
    curves: &mut Curves,
    s: &CurveSpec,
    place: &str,
) -> Result<(), ModelError> {
    let family = curves.family_name();
    let foreign = |keys: &[(&str, Option<f64>)]| -> Result<(), ModelError> {
        match keys.iter().find(|(_, v)| v.is_some()) {
            Some((k, _)) => Err(invalid(
                place,
                format!("curve key {k} does not belong to the {family} family"),
            )),
            None => Ok(()),
        }
    };
    let vilimek_keys = [
        ("active_half_width", s.active_half_width),
        ("hill_curvature", s.hill_curvature),
        ("eccentric_plateau", s.eccentric_plateau),
        ("eccentric_curvature", s.eccentric_curvature),
    ];
    let thelen_keys = [
        ("FmaxTendonStrain", s.fmax_tendon_strain),
        ("FmaxMuscleStrain", s.fmax_muscle_strain),
        ("KshapeActive", s.kshape_active),
        ("KshapePassive", s.kshape_passive),
        ("Af", s.af),
        ("Flen", s.flen),
        ("fv_linear_extrap_threshold", s.fv_linear_extrap_threshold),
    ];
    let degroote_keys = [
        (
            "passive_fiber_strain_at_one_norm_force",
            s.passive_fiber_strain_at_one_norm_force,
        ),
        ("passive_shape", s.passive_shape),
        (
            "tendon_strain_at_one_norm_force",
            s.tendon_strain_at_one_norm_force,
        ),
    ];
    let millard_keys = [
        (
            "min_norm_active_fiber_length",
            s.min_norm_active_fiber_length,
        ),
        (
            "transition_norm_fiber_length",
            s.transition_norm_fiber_length,
        ),
        (
            "max_norm_active_fiber_length",
            s.max_norm_active_fiber_length,
        ),
        ("shallow_ascending_slope", s.shallow_ascending_slope),
        ("minimum_value", s.minimum_value),
        ("concentric_slope_at_vmax", s.concentric_slope_at_vmax),
        ("concentric_slope_near_vmax", s.concentric_slope_near_vmax),
        ("isometric_slope", s.isometric_slope),
        ("eccentric_slope_at_vmax", s.eccentric_slope_at_vmax),
        ("eccentric_slope_near_vmax", s.eccentric_slope_near_vmax),
        (
            "max_eccentric_velocity_force_multiplier",
            s.max_eccentric_velocity_force_multiplier,
        ),
        ("concentric_curviness", s.concentric_curviness),
        ("eccentric_curviness", s.eccentric_curviness),
        ("fiber_strain_at_zero_force", s.fiber_strain_at_zero_force),
        (
            "fiber_strain_at_one_norm_force",
            s.fiber_strain_at_one_norm_force,
        ),
        (
            "fiber_stiffness_at_low_force",
            s.fiber_stiffness_at_low_force,
        ),
        (
            "fiber_stiffness_at_one_norm_force",
            s.fiber_stiffness_at_one_norm_force,
        ),
        ("fiber_curviness", s.fiber_curviness),
        (
            "tendon_stiffness_at_one_norm_force",
            s.tendon_stiffness_at_one_norm_force,
        ),
        (
            "tendon_norm_force_at_toe_end",
            s.tendon_norm_force_at_toe_end,
        ),
        ("tendon_curviness", s.tendon_curviness),
    ];
    let point_keys = [
        ("active_force_length", s.active_force_length.as_ref()),
        ("passive_force_length", s.passive_force_length.as_ref()),
        ("force_velocity", s.force_velocity.as_ref()),
        ("tendon_force_length", s.tendon_force_length.as_ref()),
    ];
    if !matches!(curves, Curves::Points(_)) {
        if let Some((k, _)) = point_keys.iter().find(|(_, v)| v.is_some()) {
            return Err(invalid(
                place,
                format!("curve key {k} (points) does not belong to the {family} family; set family = \"points\""),
            ));
        }
    }
    match curves {
        Curves::Points(shared) => {
            foreign(&vilimek_keys)?;
            foreign(&thelen_keys)?;
            foreign(&degroote_keys)?;
            foreign(&millard_keys)?;
            let mut points = (**shared).clone();
            let build = |key: &str, spec: &PointsSpec| {
                PointCurve::new(spec.x.clone(), spec.y.clone())
                    .map_err(|e| invalid(place, format!("curve key {key}: {e}")))
            };
            if let Some(spec) = &s.active_force_length {
                points.active_force_length = build("active_force_length", spec)?;
            }
            if let Some(spec) = &s.passive_force_length {
                points.passive_force_length = build("passive_force_length", spec)?;
            }
            if let Some(spec) = &s.force_velocity {
                points.force_velocity = build("force_velocity", spec)?;
            }
            if let Some(spec) = &s.tendon_force_length {
                points.tendon_force_length = Some(build("tendon_force_length", spec)?);
            }
            *shared = std::sync::Arc::new(points);
        }
        Curves::Vilimek(c) => {
            foreign(&thelen_keys)?;
            foreign(&degroote_keys)?;
            foreign(&millard_keys)?;
            c.active_half_width = s.active_half_width.unwrap_or(c.active_half_width);
            c.hill_curvature = s.hill_curvature.unwrap_or(c.hill_curvature);
            c.eccentric_plateau = s.eccentric_plateau.unwrap_or(c.eccentric_plateau);
            c.eccentric_curvature = s.eccentric_curvature.unwrap_or(c.eccentric_curvature);
        }
        Curves::Thelen2003(c) => {
            foreign(&vilimek_keys)?;
            foreign(&degroote_keys)?;
            foreign(&millard_keys)?;
            c.fmax_tendon_strain = s.fmax_tendon_strain.unwrap_or(c.fmax_tendon_strain);
            c.fmax_muscle_strain = s.fmax_muscle_strain.unwrap_or(c.fmax_muscle_strain);
            c.kshape_active = s.kshape_active.unwrap_or(c.kshape_active);
            c.kshape_passive = s.kshape_passive.unwrap_or(c.kshape_passive);
            c.af = s.af.unwrap_or(c.af);
            c.flen = s.flen.unwrap_or(c.flen);
            c.fv_linear_extrap_threshold = s
                .fv_linear_extrap_threshold
                .unwrap_or(c.fv_linear_extrap_threshold);
        }
        Curves::DeGroote2016(c) => {
            foreign(&vilimek_keys)?;
            foreign(&thelen_keys)?;
            foreign(&millard_keys)?;
            c.passive_fiber_strain_at_one_norm_force = s
                .passive_fiber_strain_at_one_norm_force
                .unwrap_or(c.passive_fiber_strain_at_one_norm_force);
            c.passive_shape = s.passive_shape.unwrap_or(c.passive_shape);
            c.tendon_strain_at_one_norm_force = s
                .tendon_strain_at_one_norm_force
                .unwrap_or(c.tendon_strain_at_one_norm_force);
        }
        Curves::Millard2012(shared) => {
            foreign(&vilimek_keys)?;
            foreign(&thelen_keys)?;
            foreign(&degroote_keys[..2])?;
            let mut shape = shared.shape;
            shape.min_norm_active_fiber_length = s
                .min_norm_active_fiber_length
                .unwrap_or(shape.min_norm_active_fiber_length);
            shape.transition_norm_fiber_length = s
                .transition_norm_fiber_length
                .unwrap_or(shape.transition_norm_fiber_length);
            shape.max_norm_active_fiber_length = s
                .max_norm_active_fiber_length
                .unwrap_or(shape.max_norm_active_fiber_length);
            shape.shallow_ascending_slope = s
                .shallow_ascending_slope
                .unwrap_or(shape.shallow_ascending_slope);
            shape.minimum_value = s.minimum_value.unwrap_or(shape.minimum_value);
            shape.concentric_slope_at_vmax = s
                .concentric_slope_at_vmax
                .unwrap_or(shape.concentric_slope_at_vmax);
            shape.concentric_slope_near_vmax = s
                .concentric_slope_near_vmax
                .unwrap_or(shape.concentric_slope_near_vmax);
            shape.isometric_slope = s.isometric_slope.unwrap_or(shape.isometric_slope);
            shape.eccentric_slope_at_vmax = s
                .eccentric_slope_at_vmax
                .unwrap_or(shape.eccentric_slope_at_vmax);
            shape.eccentric_slope_near_vmax = s
                .eccentric_slope_near_vmax
                .unwrap_or(shape.eccentric_slope_near_vmax);
            shape.max_eccentric_velocity_force_multiplier = s
                .max_eccentric_velocity_force_multiplier
                .unwrap_or(shape.max_eccentric_velocity_force_multiplier);
            shape.concentric_curviness =
                s.concentric_curviness.unwrap_or(shape.concentric_curviness);
            shape.eccentric_curviness = s.eccentric_curviness.unwrap_or(shape.eccentric_curviness);
            shape.fiber_strain_at_zero_force = s
                .fiber_strain_at_zero_force
                .unwrap_or(shape.fiber_strain_at_zero_force);
            shape.fiber_strain_at_one_norm_force = s
                .fiber_strain_at_one_norm_force
                .unwrap_or(shape.fiber_strain_at_one_norm_force);
            shape.fiber_stiffness_at_low_force = s
                .fiber_stiffness_at_low_force
                .or(shape.fiber_stiffness_at_low_force);
            shape.fiber_stiffness_at_one_norm_force = s
                .fiber_stiffness_at_one_norm_force
                .or(shape.fiber_stiffness_at_one_norm_force);
            shape.fiber_curviness = s.fiber_curviness.or(shape.fiber_curviness);
            shape.tendon_stiffness_at_one_norm_force = s
                .tendon_stiffness_at_one_norm_force
                .or(shape.tendon_stiffness_at_one_norm_force);
            shape.tendon_norm_force_at_toe_end = s
                .tendon_norm_force_at_toe_end
                .or(shape.tendon_norm_force_at_toe_end);
            shape.tendon_curviness = s.tendon_curviness.or(shape.tendon_curviness);
            shape.tendon_strain_at_one_norm_force = s
                .tendon_strain_at_one_norm_force
                .unwrap_or(shape.tendon_strain_at_one_norm_force);
            for (key, value) in &millard_keys {
                if let Some(v) = value {
                    if !v.is_finite() {
                        return Err(invalid(
                            place,
                            format!("curve key {key} = {v} is not a finite number"),
                        ));
                    }
                }
            }
            let curves = myodyn_muscle::MillardCurves::new(shape)
                .map_err(|e| invalid(place, format!("millard2012 curves: {e}")))?;
            *shared = std::sync::Arc::new(curves);
            // Checked by the curve builder (OpenSim's own ranges), not as positive numbers.
            return Ok(());
        }
    }
    // Positive, and no larger than any published curve uses by an order of magnitude: beyond
    // these the exponentials overflow or the curves lose their shape (docs/subject.md).
    let largest = |name: &str| -> f64 {
        match name {
            "active_half_width" => 1.0,
            "eccentric_plateau" | "Flen" => 5.0,
            "FmaxTendonStrain" | "tendon_strain_at_one_norm_force" => 0.5,
            "FmaxMuscleStrain" | "passive_fiber_strain_at_one_norm_force" => 5.0,
            "KshapePassive" | "passive_shape" => 50.0,
            _ => 10.0,
        }
    };
    let check_positive = |name: &str, v: Option<f64>| match v {
        Some(x) if !(x.is_finite() && x > 0.0 && x <= largest(name)) => Err(invalid(
            place,
            format!(
                "curve key {name} = {x} must be positive and at most {}",
                largest(name)
            ),
        )),
        _ => Ok(()),
    };
    for (k, v) in vilimek_keys
        .iter()
        .chain(&thelen_keys)
        .chain(&degroote_keys)
    {
        check_positive(k, *v)?;
    }
    // Where the curves' formulas need more than a positive number.
    if let Curves::Thelen2003(c) = curves {
        if c.flen <= 1.0 {
            return Err(invalid(
                place,
                format!("curve key Flen = {} must exceed 1 (the eccentric force plateau is Flen × F_max; at 1 Thelen's force–velocity curve divides by zero)", c.flen),
            ));
        }
        let threshold = c.fv_linear_extrap_threshold;
        if !(threshold * c.flen > 1.0 && threshold < 1.0) {
            return Err(invalid(
                place,
                format!("curve key fv_linear_extrap_threshold = {threshold} must lie in (1/Flen, 1) = ({:.4}, 1): the force–velocity curve is extrapolated from there", 1.0 / c.flen),
            ));
        }
    }
    Ok(())
}

fn merge_activation(d: Option<&ActivationSpec>, m: Option<&ActivationSpec>) -> ActivationSpec {
    let d = d.cloned().unwrap_or_default();
    let m = m.cloned().unwrap_or_default();
    ActivationSpec {
        model: m.model.or(d.model),
        activation_time_constant_s: m
            .activation_time_constant_s
            .or(d.activation_time_constant_s),
        deactivation_time_constant_s: m
            .deactivation_time_constant_s
            .or(d.deactivation_time_constant_s),
        minimum_activation: m.minimum_activation.or(d.minimum_activation),
        rise_time_constant_s: m.rise_time_constant_s.or(d.rise_time_constant_s),
        fall_time_constant_s: m.fall_time_constant_s.or(d.fall_time_constant_s),
        smoothing: m.smoothing.or(d.smoothing),
        c1: m.c1.or(d.c1),
        c2: m.c2.or(d.c2),
        reference_rate_hz: m.reference_rate_hz.or(d.reference_rate_hz),
        delay_s: m.delay_s.or(d.delay_s),
        shape: m.shape.or(d.shape),
        shape_factor: m.shape_factor.or(d.shape_factor),
        max_step_s: m.max_step_s.or(d.max_step_s),
    }
}

fn build_activation(s: &ActivationSpec, place: &str) -> Result<Activation, ModelError> {
    let model = s.model.as_deref().unwrap_or("first_order");
    let need = |key: &str, v: Option<f64>| {
        v.ok_or_else(|| invalid(place, format!("activation model '{model}' needs {key}")))
    };
    let dynamics = match model {
        "none" => Dynamics::None,
        "vilimek" => Dynamics::Vilimek {
            rise_time_constant_s: need("rise_time_constant_s", s.rise_time_constant_s)?,
            fall_time_constant_s: need("fall_time_constant_s", s.fall_time_constant_s)?,
        },
        "first_order" => Dynamics::FirstOrder {
            activation_time_constant_s: s.activation_time_constant_s.unwrap_or(0.015),
            deactivation_time_constant_s: s.deactivation_time_constant_s.unwrap_or(0.050),
            minimum_activation: s.minimum_activation.unwrap_or(0.01),
        },
        "degroote2016" => Dynamics::DeGroote2016 {
            activation_time_constant_s: s.activation_time_constant_s.unwrap_or(0.015),
            deactivation_time_constant_s: s.deactivation_time_constant_s.unwrap_or(0.060),
            smoothing: s.smoothing.unwrap_or(10.0),
        },
        "recursive" => Dynamics::Recursive {
            c1: need("c1", s.c1)?,
            c2: need("c2", s.c2)?,
            reference_rate_hz: need("reference_rate_hz", s.reference_rate_hz)?,
        },
        other => {
            return Err(invalid(place, format!("activation model '{other}': expected none, vilimek, first_order, degroote2016 or recursive")))
        }
    };
    let shape = match s.shape.as_deref().unwrap_or("linear") {
        "linear" => Shape::Linear,
        "exponential" => Shape::Exponential {
            shape_factor: need("shape_factor", s.shape_factor)?,
        },
        "piecewise" => Shape::Piecewise {
            shape_factor: need("shape_factor", s.shape_factor)?,
        },
        other => {
            return Err(invalid(
                place,
                format!("activation shape '{other}': expected linear, exponential or piecewise"),
            ))
        }
    };
    let activation = Activation {
        dynamics,
        shape,
        delay_s: s.delay_s.unwrap_or(0.0),
        max_step_s: s.max_step_s.unwrap_or(Activation::default().max_step_s),
    };
    activation
        .validate()
        .map_err(|e| invalid(place, e.to_string()))?;
    Ok(activation)
}

/// Write a subject back as a subject file. `comments[muscle]` lines are written as TOML
/// comments above the muscle (calibration writes initial values, bounds and flags there);
/// `header` lines at the top.
pub fn subject_to_toml(
    subject: &Subject,
    header: &[String],
    comments: &std::collections::BTreeMap<String, Vec<String>>,
) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    for line in header {
        let _ = writeln!(out, "{}", crate::toml_comment(line));
    }
    let _ = writeln!(out, "name = {}", crate::toml_string(&subject.name));
    let _ = writeln!(
        out,
        "dofs = [{}]",
        subject
            .dofs
            .iter()
            .map(|d| crate::toml_string(d))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for m in &subject.muscles {
        let p = &m.unit.parameters;
        let _ = writeln!(out, "\n[[muscle]]");
        for line in comments.get(&p.name).into_iter().flatten() {
            let _ = writeln!(out, "{}", crate::toml_comment(line));
        }
        let _ = writeln!(out, "name = {}", crate::toml_string(&p.name));
        if let Some(note) = &m.note {
            let _ = writeln!(out, "note = {}", crate::toml_string(note));
        }
        let _ = writeln!(
            out,
            "family = {}",
            crate::toml_string(p.curves.family_name())
        );
        let _ = writeln!(out, "max_isometric_force = {:?}", p.max_isometric_force);
        let _ = writeln!(out, "optimal_fiber_length = {:?}", p.optimal_fiber_length);
        let _ = writeln!(out, "tendon_slack_length = {:?}", p.tendon_slack_length);
        let _ = writeln!(
            out,
            "pennation_angle_at_optimal = {:?}",
            p.pennation_angle_at_optimal
        );
        let _ = writeln!(
            out,
            "maximum_pennation_angle = {:?}",
            p.maximum_pennation_angle
        );
        let _ = writeln!(
            out,
            "max_contraction_velocity = {:?}",
            p.max_contraction_velocity
        );
        let _ = writeln!(out, "strength_gain = {:?}", p.strength_gain);
        if p.fiber_damping > 0.0 {
            let _ = writeln!(out, "fiber_damping = {:?}", p.fiber_damping);
        }
        if p.activation_fiber_length_change > 0.0 {
            let _ = writeln!(
                out,
                "activation_fiber_length_change = {:?}",
                p.activation_fiber_length_change
            );
        }
        let _ = writeln!(
            out,
            "pennation = {:?}",
            match p.pennation {
                Pennation::ConstantThickness => "constant_thickness",
                Pennation::ConstantAngle => "constant_angle",
                Pennation::None => "none",
            }
        );
        let _ = writeln!(
            out,
            "tendon = {:?}",
            match p.tendon {
                Tendon::Rigid => "rigid",
                Tendon::Elastic => "elastic",
                Tendon::QuasiStatic => "quasi_static",
            }
        );
        let _ = writeln!(
            out,
            "channels = [{}]",
            m.channels
                .iter()
                .map(|c| crate::toml_string(c))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(
            out,
            "weights = [{}]",
            m.weights
                .iter()
                .map(|w| format!("{w:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(out, "\n[muscle.curve]");
        match &p.curves {
            Curves::Points(points) => {
                let list = |v: &[f64]| {
                    v.iter()
                        .map(|x| format!("{x:?}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let mut curves = vec![
                    ("active_force_length", &points.active_force_length),
                    ("passive_force_length", &points.passive_force_length),
                    ("force_velocity", &points.force_velocity),
                ];
                if let Some(t) = &points.tendon_force_length {
                    curves.push(("tendon_force_length", t));
                }
                for (key, c) in curves {
                    let _ = writeln!(
                        out,
                        "{key} = {{ x = [{}], y = [{}] }}",
                        list(c.x()),
                        list(c.y())
                    );
                }
            }
            Curves::Vilimek(c) => {
                let _ = writeln!(out, "active_half_width = {:?}\nhill_curvature = {:?}\neccentric_plateau = {:?}\neccentric_curvature = {:?}", c.active_half_width, c.hill_curvature, c.eccentric_plateau, c.eccentric_curvature);
            }
            Curves::Thelen2003(c) => {
                let _ = writeln!(
                    out,
                    "FmaxTendonStrain = {:?}\nFmaxMuscleStrain = {:?}\nKshapeActive = {:?}\nKshapePassive = {:?}\nAf = {:?}\nFlen = {:?}\nfv_linear_extrap_threshold = {:?}",
                    c.fmax_tendon_strain, c.fmax_muscle_strain, c.kshape_active, c.kshape_passive, c.af, c.flen, c.fv_linear_extrap_threshold
                );
            }
            Curves::Millard2012(m) => {
                for (key, value) in m.shape.entries() {
                    if let Some(v) = value {
                        let _ = writeln!(out, "{key} = {v:?}");
                    }
                }
            }
            Curves::DeGroote2016(c) => {
                let _ = writeln!(out, "passive_fiber_strain_at_one_norm_force = {:?}\npassive_shape = {:?}\ntendon_strain_at_one_norm_force = {:?}", c.passive_fiber_strain_at_one_norm_force, c.passive_shape, c.tendon_strain_at_one_norm_force);
            }
        }
        let a = &m.activation;
        let _ = writeln!(out, "\n[muscle.activation]");
        match a.dynamics {
            Dynamics::None => {
                let _ = writeln!(out, "model = \"none\"");
            }
            Dynamics::Vilimek {
                rise_time_constant_s,
                fall_time_constant_s,
            } => {
                let _ = writeln!(out, "model = \"vilimek\"\nrise_time_constant_s = {rise_time_constant_s:?}\nfall_time_constant_s = {fall_time_constant_s:?}");
            }
            Dynamics::FirstOrder {
                activation_time_constant_s,
                deactivation_time_constant_s,
                minimum_activation,
            } => {
                let _ = writeln!(out, "model = \"first_order\"\nactivation_time_constant_s = {activation_time_constant_s:?}\ndeactivation_time_constant_s = {deactivation_time_constant_s:?}\nminimum_activation = {minimum_activation:?}");
            }
            Dynamics::DeGroote2016 {
                activation_time_constant_s,
                deactivation_time_constant_s,
                smoothing,
            } => {
                let _ = writeln!(out, "model = \"degroote2016\"\nactivation_time_constant_s = {activation_time_constant_s:?}\ndeactivation_time_constant_s = {deactivation_time_constant_s:?}\nsmoothing = {smoothing:?}");
            }
            Dynamics::Recursive {
                c1,
                c2,
                reference_rate_hz,
            } => {
                let _ = writeln!(out, "model = \"recursive\"\nc1 = {c1:?}\nc2 = {c2:?}\nreference_rate_hz = {reference_rate_hz:?}");
            }
        }
        let _ = writeln!(
            out,
            "delay_s = {:?}\nmax_step_s = {:?}",
            a.delay_s, a.max_step_s
        );
        match a.shape {
            Shape::Linear => {
                let _ = writeln!(out, "shape = \"linear\"");
            }
            Shape::Exponential { shape_factor } => {
                let _ = writeln!(
                    out,
                    "shape = \"exponential\"\nshape_factor = {shape_factor:?}"
                );
            }
            Shape::Piecewise { shape_factor } => {
                let _ = writeln!(
                    out,
                    "shape = \"piecewise\"\nshape_factor = {shape_factor:?}"
                );
            }
        }
        if let Some(path) = &m.path {
            let _ = writeln!(out, "\n[muscle.path]");
            let _ = writeln!(
                out,
                "coordinates = [{}]",
                path.coordinates
                    .iter()
                    .map(|c| crate::toml_string(c))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            let terms: Vec<String> = path
                .terms
                .iter()
                .map(|(c, e)| {
                    format!(
                        "[{c:?}, {}]",
                        e.iter()
                            .map(|x| x.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })
                .collect();
            let _ = writeln!(out, "terms = [{}]", terms.join(", "));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names with quotes, control characters and non-ASCII letters, and comments with
    /// newlines, survive writing and reading back (Rust's `{:?}` escaping did not: `\u{1b}`
    /// is not TOML).
    #[test]
    fn written_subjects_read_back_with_any_name() {
        let text = r#"
name = "knee \"left\"\t\u001b ß"
dofs = ["knee\u001b"]
[[muscle]]
name = "vas \"lat\"\u0007"
family = "thelen2003"
max_isometric_force = 1000.0
optimal_fiber_length = 0.1
tendon_slack_length = 0.2
channels = ["VL\u001b"]
"#;
        let subject = Subject::parse(text, "subject.toml").unwrap();
        let mut comments = std::collections::BTreeMap::new();
        comments.insert(
            subject.muscles[0].name().to_string(),
            vec!["a note\nname = \"not a key\"".to_string()],
        );
        let written = subject_to_toml(&subject, &["header\nwith a newline".into()], &comments);
        let again = Subject::parse(&written, "written.toml").unwrap();
        assert_eq!(again.name, subject.name);
        assert_eq!(again.dofs, subject.dofs);
        assert_eq!(again.muscles[0].name(), subject.muscles[0].name());
        assert_eq!(again.muscles[0].channels, subject.muscles[0].channels);
    }
}
