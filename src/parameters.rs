//! The nonlinear calibration parameters of `[[calibration.parameter]]`, validated against the
//! subject: which muscles each applies to, its bounds and its starting value.

use crate::error::{Error, Result};
use myodyn_calibrate::parameters::current;
use myodyn_calibrate::{Kind, Variable};
use myodyn_io::config::{CalibrationSection, Config, Scope};
use myodyn_model::Subject;

/// The nonlinear parameters of `[[calibration.parameter]]` for `subject`, one per tuned number
/// (a `per_muscle` parameter gives one per muscle); errors name the key.
pub fn variables(
    config: &Config,
    subject: &Subject,
    section: &CalibrationSection,
) -> Result<Vec<Variable>> {
    let mut out = Vec::new();
    let names = subject.muscle_names();
    for (g, group) in section.groups.iter().enumerate() {
        let bad = |m: String| {
            Error::in_file(&config.source, m).with_location(format!(
                "key calibration.group[{}] ({})",
                g + 1,
                group.name
            ))
        };
        if group.muscles.is_empty() {
            return Err(bad("a group needs muscles = [...]".into()));
        }
        if section.groups[..g].iter().any(|o| o.name == group.name) {
            return Err(bad(format!("a second group named '{}'", group.name)));
        }
        if names.contains(&group.name) {
            return Err(bad(format!(
                "'{}' is a muscle's name; a group needs a name of its own",
                group.name
            )));
        }
        if let Some(m) = group.muscles.iter().find(|m| !names.contains(m)) {
            return Err(bad(format!("no muscle '{m}' in the subject")));
        }
    }
    for (k, p) in section.parameters.iter().enumerate() {
        let place = format!("key calibration.parameter[{}] ({})", k + 1, p.name);
        let bad = |m: String| Error::in_file(&config.source, m).with_location(place.clone());
        let kind = Kind::parse(&p.name).ok_or_else(|| bad(format!("unknown parameter '{}': expected shape_factor, delay_s, activation_time_constant_s, deactivation_time_constant_s, rise_time_constant_s, fall_time_constant_s, c1, c2, optimal_fiber_length_scale, tendon_slack_length_scale, max_contraction_velocity or strength_gain", p.name)))?;
        let groups_defined = &section.groups;
        let muscle_index = |m: &str| -> Result<usize> {
            names
                .iter()
                .position(|n| n == m)
                .ok_or_else(|| bad(format!("no muscle '{m}' in the subject")))
        };
        // A group's name stands for its muscles.
        let expand = |listed: &[String]| -> Result<Vec<usize>> {
            let mut out = Vec::new();
            for m in listed {
                match groups_defined.iter().find(|g| &g.name == m) {
                    Some(g) => {
                        for n in &g.muscles {
                            out.push(muscle_index(n)?);
                        }
                    }
                    None => out.push(muscle_index(m)?),
                }
            }
            out.sort_unstable();
            out.dedup();
            Ok(out)
        };
        let muscles: Vec<usize> = if p.muscles.is_empty() {
            (0..names.len()).collect()
        } else {
            expand(&p.muscles)?
        };
        if p.scope != Scope::PerGroup && !p.groups.is_empty() {
            return Err(bad(
                "groups = [...] belongs to scope = \"per_group\" (name groups in muscles = [...] otherwise)".into(),
            ));
        }
        // (label suffix, muscles) of each value.
        let groups: Vec<(Option<String>, Vec<usize>)> = match p.scope {
            Scope::Global | Scope::Group => vec![(None, muscles.clone())],
            Scope::PerMuscle => muscles.iter().map(|&i| (None, vec![i])).collect(),
            Scope::PerGroup => {
                if groups_defined.is_empty() {
                    return Err(bad(
                        "scope = \"per_group\" needs [[calibration.group]] tables (name, muscles)"
                            .into(),
                    ));
                }
                let chosen: Vec<&myodyn_io::config::MuscleGroup> = if p.groups.is_empty() {
                    groups_defined.iter().collect()
                } else {
                    p.groups
                        .iter()
                        .map(|g| {
                            groups_defined.iter().find(|d| &d.name == g).ok_or_else(|| {
                                bad(format!(
                                    "no [[calibration.group]] named '{g}'; the groups are: {}",
                                    groups_defined
                                        .iter()
                                        .map(|d| d.name.as_str())
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                ))
                            })
                        })
                        .collect::<Result<_>>()?
                };
                chosen
                    .iter()
                    .map(|g| Ok((Some(g.name.clone()), expand(&g.muscles)?)))
                    .collect::<Result<_>>()?
            }
        };
        if p.scope == Scope::Group && p.muscles.is_empty() {
            return Err(bad("scope = \"group\" needs muscles = [...]".into()));
        }
        for (group_name, group) in groups {
            let values: Vec<f64> = group
                .iter()
                .map(|&i| {
                    current(subject, kind, i).ok_or_else(|| {
                        bad(format!(
                            "muscle '{}' has no {} (its activation model or shape does not use it)",
                            names[i], p.name
                        ))
                    })
                })
                .collect::<Result<_>>()?;
            let initial = values[0];
            let [first, second] = p.bounds;
            if !(first.is_finite() && second.is_finite() && first < second) {
                return Err(bad(format!(
                    "bounds = [{first}, {second}]: expected two finite numbers, lower < upper"
                )));
            }
            let (mut lower, mut upper) = if p.relative {
                (initial * p.bounds[0], initial * p.bounds[1])
            } else {
                (p.bounds[0], p.bounds[1])
            };
            // Relative bounds on a negative value (a shape factor) come out reversed.
            if lower > upper {
                std::mem::swap(&mut lower, &mut upper);
            }
            if lower.partial_cmp(&upper) != Some(std::cmp::Ordering::Less) {
                return Err(bad(format!(
                    "bounds {:?} must have lower < upper",
                    p.bounds
                )));
            }
            let label = match (p.scope, group.len()) {
                (Scope::PerGroup, _) => {
                    format!("{} [{}]", p.name, group_name.clone().unwrap_or_default())
                }
                (Scope::PerMuscle, _) => format!("{} {}", p.name, names[group[0]]),
                (Scope::Group, _) => format!(
                    "{} [{}]",
                    p.name,
                    group
                        .iter()
                        .map(|&i| names[i].as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                _ => format!("{} (global)", p.name),
            };
            let variable = Variable {
                label,
                kind,
                muscles: group,
                lower,
                upper,
                initial: initial.clamp(lower, upper),
            };
            // Both ends must be values every muscle of the variable can take, or the calibration
            // would run for minutes and then fail on the first candidate near a bound.
            for end in [lower, upper] {
                myodyn_calibrate::parameters::apply(
                    subject,
                    std::slice::from_ref(&variable),
                    &[end],
                    None,
                )
                .map_err(|e| {
                    bad(format!(
                        "bounds [{lower}, {upper}]: a muscle cannot take {} = {end}: {e}",
                        p.name
                    ))
                })?;
            }
            if kind == Kind::StrengthGain {
                if let Some((earlier, muscle)) = out
                    .iter()
                    .filter(|o: &&Variable| o.kind == Kind::StrengthGain)
                    .find_map(|o| {
                        o.muscles
                            .iter()
                            .find(|i| variable.muscles.contains(i))
                            .map(|&i| (o.label.clone(), names[i].clone()))
                    })
                {
                    return Err(bad(format!(
                        "muscle '{muscle}' already takes the gain {earlier}; a muscle's strength gain can be tied once"
                    )));
                }
            }
            out.push(variable);
        }
    }
    Ok(out)
}
