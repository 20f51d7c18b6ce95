//! Import muscle parameters from an OpenSim model (`.osim`, read with roxmltree) into the text
//! of a myodyn subject file. Thelen2003Muscle and DeGrooteFregly2016Muscle map to the families
//! of the same curves; Millard2012EquilibriumMuscle (quintic Bézier curves) has no exact myodyn
//! family and maps to degroote2016, the nearest smooth family — the file says so per muscle.

use crate::{invalid, ModelError};
use std::collections::BTreeMap;
use std::fmt::Write as _;

const CLASSES: [&str; 3] = [
    "Thelen2003Muscle",
    "Millard2012EquilibriumMuscle",
    "DeGrooteFregly2016Muscle",
];

/// One imported muscle: class, name and its scalar properties as written in the model.
#[derive(Debug, Clone, PartialEq)]
pub struct OsimMuscle {
    /// Its OpenSim class, e.g. "Thelen2003Muscle".
    pub class: String,
    /// Its name.
    pub name: String,
    /// Its scalar properties, as written in the file.
    pub properties: BTreeMap<String, String>,
}

/// The coordinates and supported muscles of a model.
pub fn read_osim(text: &str, source: &str) -> Result<(Vec<String>, Vec<OsimMuscle>), ModelError> {
    let document = roxmltree::Document::parse(text)
        .map_err(|e| invalid(source, format!("not a readable OpenSim model (XML): {e}")))?;
    let coordinates = document
        .descendants()
        .filter(|n| n.has_tag_name("Coordinate"))
        .filter_map(|n| n.attribute("name").map(str::to_string))
        .collect();
    let muscles = document
        .descendants()
        .filter(|n| CLASSES.iter().any(|c| n.has_tag_name(*c)))
        .map(|n| OsimMuscle {
            class: n.tag_name().name().to_string(),
            name: n.attribute("name").unwrap_or_default().to_string(),
            properties: n
                .children()
                .filter(|c| c.is_element())
                .filter_map(|c| {
                    let text = c.text()?.trim();
                    (!text.is_empty() && c.children().all(|g| !g.is_element()))
                        .then(|| (c.tag_name().name().to_string(), text.to_string()))
                })
                .collect(),
        })
        .collect();
    Ok((coordinates, muscles))
}

/// What to import.
#[derive(Debug, Clone, Default)]
pub struct ImportOptions {
    /// Only these muscles (default: every supported muscle).
    pub muscles: Vec<String>,
    /// EMG channel → muscles (default: each muscle driven by a channel of its own name).
    pub channel_map: Vec<(String, String)>,
}

/// The text of a subject file for the model.
pub fn import_subject(
    text: &str,
    source: &str,
    options: &ImportOptions,
) -> Result<String, ModelError> {
    let (coordinates, all) = read_osim(text, source)?;
    let muscles: Vec<&OsimMuscle> = if options.muscles.is_empty() {
        all.iter().collect()
    } else {
        options
            .muscles
            .iter()
            .map(|name| {
                all.iter().find(|m| &m.name == name).ok_or_else(|| {
                    invalid(
                        source,
                        format!(
                            "no supported muscle '{name}' ({}); the muscles are: {}",
                            CLASSES.join(", "),
                            all.iter()
                                .map(|m| m.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })
            })
            .collect::<Result<_, _>>()?
    };
    if muscles.is_empty() {
        return Err(invalid(
            source,
            format!(
                "the model has no muscles of a supported class ({})",
                CLASSES.join(", ")
            ),
        ));
    }
    let model_name = source
        .rsplit(['/', '\\'])
        .next()
        .unwrap_or(source)
        .trim_end_matches(".osim");
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Subject imported by `myodyn import-osim` from {source}."
    );
    let _ = writeln!(out, "# Values are the model's own; properties the model leaves out take the OpenSim class defaults.");
    let _ = writeln!(
        out,
        "# Edit `dofs` to the degrees of freedom you compare with inverse dynamics, and `channels`"
    );
    let _ = writeln!(
        out,
        "# to the EMG channels (labels of your EMG files) that drive each muscle."
    );
    let _ = writeln!(out, "name = {}", crate::toml_string(model_name));
    let _ = writeln!(
        out,
        "dofs = [{}]",
        coordinates
            .iter()
            .map(|c| crate::toml_string(c))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for m in muscles {
        write_muscle(&mut out, m, options, source)?;
    }
    Ok(out)
}

fn number(m: &OsimMuscle, key: &str, source: &str) -> Result<Option<f64>, ModelError> {
    match m.properties.get(key) {
        None => Ok(None),
        Some(text) => text.parse::<f64>().map(Some).map_err(|_| {
            invalid(
                format!("{source}: muscle '{}'", m.name),
                format!("property {key} = '{text}' is not a number"),
            )
        }),
    }
}

fn write_muscle(
    out: &mut String,
    m: &OsimMuscle,
    options: &ImportOptions,
    source: &str,
) -> Result<(), ModelError> {
    let place = format!("{source}: muscle '{}'", m.name);
    let get = |key: &str| number(m, key, source);
    let required = |key: &str| get(key)?.ok_or_else(|| invalid(&place, format!("has no {key}")));
    let (family, note) = match m.class.as_str() {
        "Thelen2003Muscle" => ("thelen2003", None),
        "DeGrooteFregly2016Muscle" => ("degroote2016", None),
        _ => ("degroote2016", Some("Millard2012EquilibriumMuscle: its Bezier curves are approximated by the degroote2016 family; parameters are the model's")),
    };
    let _ = writeln!(out, "\n[[muscle]]");
    let _ = writeln!(out, "name = {}", crate::toml_string(&m.name));
    if let Some(note) = note {
        let _ = writeln!(out, "note = {}", crate::toml_string(note));
    }
    let _ = writeln!(out, "family = {}", crate::toml_string(family));
    let _ = writeln!(
        out,
        "max_isometric_force = {:?}",
        required("max_isometric_force")?
    );
    let _ = writeln!(
        out,
        "optimal_fiber_length = {:?}",
        required("optimal_fiber_length")?
    );
    let _ = writeln!(
        out,
        "tendon_slack_length = {:?}",
        required("tendon_slack_length")?
    );
    let _ = writeln!(
        out,
        "pennation_angle_at_optimal = {:?}",
        get("pennation_angle_at_optimal")?.unwrap_or(0.0)
    );
    let _ = writeln!(
        out,
        "max_contraction_velocity = {:?}",
        get("max_contraction_velocity")?.unwrap_or(10.0)
    );
    if let Some(v) = get("maximum_pennation_angle")? {
        let _ = writeln!(out, "maximum_pennation_angle = {v:?}");
    }
    let rigid = m
        .properties
        .get("ignore_tendon_compliance")
        .map(|v| v == "true")
        .unwrap_or(false);
    let _ = writeln!(
        out,
        "tendon = {:?}",
        if rigid { "rigid" } else { "elastic" }
    );
    let _ = writeln!(out, "pennation = \"constant_thickness\"");
    if let Some(d) = get("fiber_damping")? {
        if d > 0.0 {
            let _ = writeln!(out, "fiber_damping = {d:?}");
        }
    }
    let channels: Vec<&str> = if options.channel_map.is_empty() {
        vec![m.name.as_str()]
    } else {
        options
            .channel_map
            .iter()
            .filter(|(_, muscle)| muscle == &m.name)
            .map(|(c, _)| c.as_str())
            .collect()
    };
    let _ = writeln!(
        out,
        "channels = [{}]",
        channels
            .iter()
            .map(|c| crate::toml_string(c))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if m.class == "Thelen2003Muscle" {
        let _ = writeln!(out, "\n[muscle.curve]");
        for (key, default) in [
            ("FmaxTendonStrain", 0.04),
            ("FmaxMuscleStrain", 0.6),
            ("KshapeActive", 0.45),
            ("KshapePassive", 5.0),
            ("Af", 0.25),
            ("Flen", 1.4),
            ("fv_linear_extrap_threshold", 0.95),
        ] {
            let _ = writeln!(out, "{key} = {:?}", get(key)?.unwrap_or(default));
        }
    } else if m.class == "DeGrooteFregly2016Muscle" {
        let _ = writeln!(out, "\n[muscle.curve]");
        let _ = writeln!(
            out,
            "passive_fiber_strain_at_one_norm_force = {:?}",
            get("passive_fiber_strain_at_one_norm_force")?.unwrap_or(0.6)
        );
        let _ = writeln!(
            out,
            "tendon_strain_at_one_norm_force = {:?}",
            get("tendon_strain_at_one_norm_force")?.unwrap_or(0.049)
        );
    }
    let _ = writeln!(out, "\n[muscle.activation]");
    match m.class.as_str() {
        "DeGrooteFregly2016Muscle" => {
            let _ = writeln!(out, "model = \"degroote2016\"");
            let _ = writeln!(
                out,
                "activation_time_constant_s = {:?}",
                get("activation_time_constant")?.unwrap_or(0.015)
            );
            let _ = writeln!(
                out,
                "deactivation_time_constant_s = {:?}",
                get("deactivation_time_constant")?.unwrap_or(0.060)
            );
        }
        _ => {
            let _ = writeln!(out, "model = \"first_order\"");
            let _ = writeln!(
                out,
                "activation_time_constant_s = {:?}",
                get("activation_time_constant")?.unwrap_or(0.015)
            );
            let _ = writeln!(
                out,
                "deactivation_time_constant_s = {:?}",
                get("deactivation_time_constant")?.unwrap_or(0.050)
            );
            let _ = writeln!(
                out,
                "minimum_activation = {:?}",
                get("minimum_activation")?.unwrap_or(0.01)
            );
        }
    }
    Ok(())
}
