//! Import muscle parameters from an OpenSim model (`.osim`, read with roxmltree) into the text
//! of a myodyn subject file, for every muscle class OpenSim 4.6 ships:
//!
//! | OpenSim class | myodyn |
//! | --- | --- |
//! | Millard2012EquilibriumMuscle | `millard2012`, the curves as OpenSim uses them |
//! | Millard2012AccelerationMuscle | `millard2012` curves; its fibre mass is not modelled |
//! | Thelen2003Muscle | `thelen2003` |
//! | DeGrooteFregly2016Muscle | `degroote2016` |
//! | RigidTendonMuscle | `points` through its spline curves, rigid tendon, no activation dynamics |
//! | Schutte1993Muscle_Deprecated, Delp1990Muscle_Deprecated | `points` through their curves |
//!
//! What the import cannot reproduce exactly is returned per muscle ([`Imported::notes`]) for
//! the terminal, and written into the file beside the muscle.

use crate::{invalid, ModelError};
use myodyn_muscle::MillardShape;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The muscle classes the import reads.
pub const CLASSES: [&str; 7] = [
    "Millard2012EquilibriumMuscle",
    "Millard2012AccelerationMuscle",
    "Thelen2003Muscle",
    "DeGrooteFregly2016Muscle",
    "RigidTendonMuscle",
    "Schutte1993Muscle_Deprecated",
    "Delp1990Muscle_Deprecated",
];

/// RigidTendonMuscle's default curves in OpenSim 4.6 (SimmSplines; read off its Python package).
const RIGID_TENDON_ACTIVE: [[f64; 21]; 2] = [
    [
        -5.307692, -4.307692, -1.923077, -0.884615, -0.269231, 0.230769, 0.461538, 0.52725,
        0.62875, 0.71875, 0.86125, 1.045, 1.2175, 1.43875, 1.5, 1.615385, 2.0, 2.961538, 3.692308,
        5.461538, 9.901902,
    ],
    [
        0.012188, 0.021899, 0.036466, 0.052493, 0.075312, 0.114158, 0.157859, 0.226667, 0.636667,
        0.856667, 0.95, 0.993333, 0.77, 0.246667, 0.193821, 0.133252, 0.072683, 0.044417, 0.036341,
        0.021899, 0.007332,
    ],
];
const RIGID_TENDON_PASSIVE: [[f64; 13]; 2] = [
    [
        -5.0, 0.998, 0.999, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.601, 1.602, 5.0,
    ],
    [
        0.0, 0.0, 0.0, 0.0, 0.035, 0.12, 0.26, 0.55, 1.17, 2.0, 2.0, 2.0, 2.0,
    ],
];
const RIGID_TENDON_VELOCITY: [[f64; 42]; 2] = [
    [
        -1.001, -1.0, -0.95, -0.9, -0.85, -0.8, -0.75, -0.7, -0.65, -0.6, -0.55, -0.5, -0.45, -0.4,
        -0.35, -0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35,
        0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0,
    ],
    [
        0.0, 0.0, 0.010417, 0.021739, 0.034091, 0.047619, 0.0625, 0.078947, 0.097222, 0.117647,
        0.140625, 0.166667, 0.196429, 0.230769, 0.270833, 0.318182, 0.375, 0.444444, 0.53125,
        0.642857, 0.791667, 1.0, 1.482014, 1.601571, 1.655791, 1.686739, 1.706751, 1.720753,
        1.731099, 1.739055, 1.745365, 1.75049, 1.754736, 1.758312, 1.761364, 1.763999, 1.766298,
        1.768321, 1.770115, 1.771717, 1.773155, 1.774455,
    ],
];

fn spline_of<const N: usize>(points: &[[f64; N]; 2]) -> Spline {
    Spline {
        class: "SimmSpline".into(),
        x: points[0].to_vec(),
        y: points[1].to_vec(),
    }
}

/// One imported muscle: class, name and its properties as written in the model.
#[derive(Debug, Clone, PartialEq)]
pub struct OsimMuscle {
    /// Its OpenSim class, e.g. "Thelen2003Muscle".
    pub class: String,
    /// Its name.
    pub name: String,
    /// Its scalar properties, as written in the file.
    pub properties: BTreeMap<String, String>,
    /// The scalar properties of its sub-objects (curves, activation model) by the sub-object's
    /// tag, e.g. `ActiveForceLengthCurve` → `min_norm_active_fiber_length` → "0.4441".
    pub objects: BTreeMap<String, BTreeMap<String, String>>,
    /// Curves given as functions through points, by property name (e.g.
    /// `active_force_length_curve`): the function's class and its x and y values.
    pub splines: BTreeMap<String, Spline>,
}

/// A function through points read from a model (SimmSpline, NaturalCubicSpline, …).
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    /// Its OpenSim class.
    pub class: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
}

/// A model's coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct OsimCoordinate {
    /// Its name.
    pub name: String,
    /// A translation (pelvis_tx, a slider), not a rotation.
    pub translational: bool,
    /// Driven by another coordinate through a CoordinateCouplerConstraint (e.g. the patella's
    /// knee_angle_r_beta).
    pub dependent: bool,
}

fn scalar_children(node: roxmltree::Node) -> BTreeMap<String, String> {
    node.children()
        .filter(|c| c.is_element())
        .filter_map(|c| {
            let text = c.text()?.trim();
            (!text.is_empty() && c.children().all(|g| !g.is_element()))
                .then(|| (c.tag_name().name().to_string(), text.to_string()))
        })
        .collect()
}

fn numbers(text: &str) -> Option<Vec<f64>> {
    text.split_whitespace().map(|t| t.parse().ok()).collect()
}

/// The functions through points held by a muscle's properties: `<prop><SimmSpline><x>…</x><y>…`.
fn splines_of(node: roxmltree::Node) -> BTreeMap<String, Spline> {
    let mut out = BTreeMap::new();
    for property in node.children().filter(|c| c.is_element()) {
        let Some(function) = property.children().find(|c| c.is_element()) else {
            continue;
        };
        let values = |tag: &str| {
            function
                .children()
                .find(|c| c.has_tag_name(tag))
                .and_then(|c| c.text())
                .and_then(numbers)
        };
        if let (Some(x), Some(y)) = (values("x"), values("y")) {
            out.insert(
                property.tag_name().name().to_string(),
                Spline {
                    class: function.tag_name().name().to_string(),
                    x,
                    y,
                },
            );
        }
    }
    out
}

/// The coordinates and supported muscles of a model.
pub fn read_osim(
    text: &str,
    source: &str,
) -> Result<(Vec<OsimCoordinate>, Vec<OsimMuscle>), ModelError> {
    let document = roxmltree::Document::parse(text)
        .map_err(|e| invalid(source, format!("not a readable OpenSim model (XML): {e}")))?;
    let axis_coordinates = |prefix: &str| -> Vec<String> {
        document
            .descendants()
            .filter(|n| {
                n.has_tag_name("TransformAxis")
                    && n.attribute("name").is_some_and(|a| a.starts_with(prefix))
            })
            .filter_map(|n| n.children().find(|c| c.has_tag_name("coordinates")))
            .filter_map(|c| c.text())
            .flat_map(|t| t.split_whitespace().map(str::to_string).collect::<Vec<_>>())
            .collect()
    };
    let (rotations, translations) = (
        axis_coordinates("rotation"),
        axis_coordinates("translation"),
    );
    let in_sliders: Vec<String> = document
        .descendants()
        .filter(|n| n.has_tag_name("SliderJoint"))
        .flat_map(|j| j.descendants().filter(|c| c.has_tag_name("Coordinate")))
        .filter_map(|c| c.attribute("name").map(str::to_string))
        .collect();
    let dependent: Vec<String> = document
        .descendants()
        .filter(|n| n.has_tag_name("CoordinateCouplerConstraint"))
        .filter_map(|n| {
            n.children()
                .find(|c| c.has_tag_name("dependent_coordinate_name"))
        })
        .filter_map(|c| c.text().map(|t| t.trim().to_string()))
        .collect();
    let coordinates = document
        .descendants()
        .filter(|n| n.has_tag_name("Coordinate"))
        .filter_map(|n| {
            let name = n.attribute("name")?.to_string();
            let motion = scalar_children(n).get("motion_type").cloned();
            let translational = match motion.as_deref() {
                Some("translational") => true,
                Some("rotational") | Some("coupled") => false,
                _ => {
                    in_sliders.contains(&name)
                        || (translations.contains(&name) && !rotations.contains(&name))
                }
            };
            Some(OsimCoordinate {
                dependent: dependent.contains(&name),
                name,
                translational,
            })
        })
        .collect();
    let muscles = document
        .descendants()
        .filter(|n| CLASSES.iter().any(|c| n.has_tag_name(*c)))
        .map(|n| OsimMuscle {
            class: n.tag_name().name().to_string(),
            name: n.attribute("name").unwrap_or_default().to_string(),
            properties: scalar_children(n),
            objects: n
                .children()
                .filter(|c| c.is_element() && c.attribute("name").is_some())
                .map(|c| (c.tag_name().name().to_string(), scalar_children(c)))
                .collect(),
            splines: splines_of(n),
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
    /// The degrees of freedom (default: every coordinate that is neither a translation nor
    /// driven by a coupler constraint).
    pub dofs: Vec<String>,
}

/// An imported subject: the file's text and what the import could not reproduce exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The subject file.
    pub text: String,
    /// One line per muscle (or per model) that departs from OpenSim, e.g. a curve approximated.
    pub notes: Vec<String>,
}

/// The text of a subject file for the model, with the notes of what departs from OpenSim.
pub fn import_subject(
    text: &str,
    source: &str,
    options: &ImportOptions,
) -> Result<Imported, ModelError> {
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
    let mut notes = Vec::new();
    let dofs: Vec<String> = if options.dofs.is_empty() {
        let left_out: Vec<&str> = coordinates
            .iter()
            .filter(|c| c.translational || c.dependent)
            .map(|c| c.name.as_str())
            .collect();
        if !left_out.is_empty() {
            notes.push(format!(
                "dofs: left out {} (translations and coordinates driven by a coupler constraint; choose with --dofs)",
                left_out.join(", ")
            ));
        }
        coordinates
            .iter()
            .filter(|c| !(c.translational || c.dependent))
            .map(|c| c.name.clone())
            .collect()
    } else {
        for dof in &options.dofs {
            if !coordinates.iter().any(|c| &c.name == dof) {
                return Err(invalid(
                    source,
                    format!(
                        "--dofs: the model has no coordinate '{dof}'; its coordinates are: {}",
                        coordinates
                            .iter()
                            .map(|c| c.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
        }
        options.dofs.clone()
    };
    let model_name = source
        .rsplit(['/', '\\'])
        .next()
        .unwrap_or(source)
        .trim_end_matches(".osim");
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Subject imported by `myodyn import-osim` from {}.",
        source.replace(['\r', '\n'], " ")
    );
    let _ = writeln!(out, "# Values are the model's own; properties the model leaves out take the OpenSim 4.6 class defaults.");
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
        dofs.iter()
            .map(|c| crate::toml_string(c))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for m in muscles {
        let muscle_notes = write_muscle(&mut out, m, options, source)?;
        notes.extend(
            muscle_notes
                .into_iter()
                .map(|n| format!("muscle '{}' ({}): {n}", m.name, m.class)),
        );
    }
    Ok(Imported { text: out, notes })
}

fn parse_number(text: &str, place: &str, key: &str) -> Result<f64, ModelError> {
    text.parse::<f64>()
        .map_err(|_| invalid(place, format!("property {key} = '{text}' is not a number")))
}

fn number(m: &OsimMuscle, key: &str, source: &str) -> Result<Option<f64>, ModelError> {
    m.properties
        .get(key)
        .map(|text| parse_number(text, &format!("{source}: muscle '{}'", m.name), key))
        .transpose()
}

fn object_number(
    m: &OsimMuscle,
    object: &str,
    key: &str,
    source: &str,
) -> Result<Option<f64>, ModelError> {
    m.objects
        .get(object)
        .and_then(|o| o.get(key))
        .map(|text| {
            parse_number(
                text,
                &format!("{source}: muscle '{}' {object}", m.name),
                key,
            )
        })
        .transpose()
}

fn flag(m: &OsimMuscle, key: &str) -> bool {
    m.properties.get(key).is_some_and(|v| v.trim() == "true")
}

/// The Millard shape written in the model, OpenSim's defaults where it leaves a property out.
fn millard_shape(m: &OsimMuscle, source: &str) -> Result<MillardShape, ModelError> {
    let mut s = MillardShape::default();
    let get = |object: &str, key: &str| object_number(m, object, key, source);
    macro_rules! take {
        ($object:literal, $key:literal, $field:ident) => {
            if let Some(v) = get($object, $key)? {
                s.$field = v;
            }
        };
        ($object:literal, $key:literal, $field:ident, optional) => {
            s.$field = get($object, $key)?;
        };
    }
    take!(
        "ActiveForceLengthCurve",
        "min_norm_active_fiber_length",
        min_norm_active_fiber_length
    );
    take!(
        "ActiveForceLengthCurve",
        "transition_norm_fiber_length",
        transition_norm_fiber_length
    );
    take!(
        "ActiveForceLengthCurve",
        "max_norm_active_fiber_length",
        max_norm_active_fiber_length
    );
    take!(
        "ActiveForceLengthCurve",
        "shallow_ascending_slope",
        shallow_ascending_slope
    );
    take!("ActiveForceLengthCurve", "minimum_value", minimum_value);
    take!(
        "ForceVelocityCurve",
        "concentric_slope_at_vmax",
        concentric_slope_at_vmax
    );
    take!(
        "ForceVelocityCurve",
        "concentric_slope_near_vmax",
        concentric_slope_near_vmax
    );
    take!("ForceVelocityCurve", "isometric_slope", isometric_slope);
    take!(
        "ForceVelocityCurve",
        "eccentric_slope_at_vmax",
        eccentric_slope_at_vmax
    );
    take!(
        "ForceVelocityCurve",
        "eccentric_slope_near_vmax",
        eccentric_slope_near_vmax
    );
    take!(
        "ForceVelocityCurve",
        "max_eccentric_velocity_force_multiplier",
        max_eccentric_velocity_force_multiplier
    );
    take!(
        "ForceVelocityCurve",
        "concentric_curviness",
        concentric_curviness
    );
    take!(
        "ForceVelocityCurve",
        "eccentric_curviness",
        eccentric_curviness
    );
    take!(
        "FiberForceLengthCurve",
        "strain_at_zero_force",
        fiber_strain_at_zero_force
    );
    take!(
        "FiberForceLengthCurve",
        "strain_at_one_norm_force",
        fiber_strain_at_one_norm_force
    );
    take!(
        "FiberForceLengthCurve",
        "stiffness_at_low_force",
        fiber_stiffness_at_low_force,
        optional
    );
    take!(
        "FiberForceLengthCurve",
        "stiffness_at_one_norm_force",
        fiber_stiffness_at_one_norm_force,
        optional
    );
    take!(
        "FiberForceLengthCurve",
        "curviness",
        fiber_curviness,
        optional
    );
    take!(
        "TendonForceLengthCurve",
        "strain_at_one_norm_force",
        tendon_strain_at_one_norm_force
    );
    take!(
        "TendonForceLengthCurve",
        "stiffness_at_one_norm_force",
        tendon_stiffness_at_one_norm_force,
        optional
    );
    take!(
        "TendonForceLengthCurve",
        "norm_force_at_toe_end",
        tendon_norm_force_at_toe_end,
        optional
    );
    take!(
        "TendonForceLengthCurve",
        "curviness",
        tendon_curviness,
        optional
    );
    // OpenSim uses the optional fibre (tendon) parameters only when all of them are given;
    // write what it uses.
    let in_use = s.in_use();
    s.fiber_stiffness_at_low_force = Some(in_use.fiber_stiffness_at_low_force);
    s.fiber_stiffness_at_one_norm_force = Some(in_use.fiber_stiffness_at_one_norm_force);
    s.fiber_curviness = Some(in_use.fiber_curviness);
    s.tendon_stiffness_at_one_norm_force = Some(in_use.tendon_stiffness_at_one_norm_force);
    s.tendon_norm_force_at_toe_end = Some(in_use.tendon_norm_force_at_toe_end);
    s.tendon_curviness = Some(in_use.tendon_curviness);
    Ok(s)
}

/// `key = value` lines of a Millard shape, in the subject file's key names.
fn write_millard_curve(out: &mut String, s: &MillardShape) {
    for (key, value) in s.entries() {
        if let Some(v) = value {
            let _ = writeln!(out, "{key} = {v:?}");
        }
    }
}

fn write_points(out: &mut String, key: &str, spline: &Spline) {
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        out,
        "{key} = {{ x = [{}], y = [{}] }}",
        list(&spline.x),
        list(&spline.y)
    );
}

/// Writes one muscle; returns what departs from OpenSim.
fn write_muscle(
    out: &mut String,
    m: &OsimMuscle,
    options: &ImportOptions,
    source: &str,
) -> Result<Vec<String>, ModelError> {
    let place = format!("{source}: muscle '{}'", m.name);
    let get = |key: &str| number(m, key, source);
    let required = |key: &str| get(key)?.ok_or_else(|| invalid(&place, format!("has no {key}")));
    let class = m.class.as_str();
    let mut notes: Vec<String> = Vec::new();
    let deprecated = class.ends_with("_Deprecated");
    let family = match class {
        "Millard2012EquilibriumMuscle" | "Millard2012AccelerationMuscle" => "millard2012",
        "Thelen2003Muscle" => "thelen2003",
        "DeGrooteFregly2016Muscle" => "degroote2016",
        _ => "points",
    };
    // The tendon: RigidTendonMuscle is rigid by definition; the rest follow
    // ignore_tendon_compliance.
    let rigid = class == "RigidTendonMuscle" || flag(m, "ignore_tendon_compliance");
    let damping = match class {
        "Millard2012EquilibriumMuscle" => get("fiber_damping")?.unwrap_or(0.1),
        "Millard2012AccelerationMuscle" => get("fiber_damping")?.unwrap_or(0.01),
        "DeGrooteFregly2016Muscle" => get("fiber_damping")?.unwrap_or(0.0),
        _ => 0.0,
    };
    let pennation_angle = match get("pennation_angle_at_optimal")? {
        Some(v) => v,
        // The deprecated classes name it pennation_angle.
        None => get("pennation_angle")?.unwrap_or(0.0),
    };
    let _ = writeln!(out, "\n[[muscle]]");
    let _ = writeln!(out, "name = {}", crate::toml_string(&m.name));
    // Where the muscle's notes go once known (what the import cannot reproduce).
    let note_at = out.len();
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
    let _ = writeln!(out, "pennation_angle_at_optimal = {pennation_angle:?}");
    let _ = writeln!(
        out,
        "max_contraction_velocity = {:?}",
        get("max_contraction_velocity")?.unwrap_or(10.0)
    );
    let maximum_pennation = match class {
        "Millard2012EquilibriumMuscle" | "Thelen2003Muscle" => {
            Some(get("maximum_pennation_angle")?.unwrap_or(0.1f64.acos()))
        }
        _ => get("maximum_pennation_angle")?,
    };
    if let Some(v) = maximum_pennation {
        let _ = writeln!(out, "maximum_pennation_angle = {v:?}");
    }
    let _ = writeln!(
        out,
        "tendon = {:?}",
        if rigid { "rigid" } else { "elastic" }
    );
    let _ = writeln!(out, "pennation = \"constant_thickness\"");
    // OpenSim switches the Millard muscle to its undamped model below 0.001.
    let damped = damping >= 0.001;
    if damped && family != "points" {
        let _ = writeln!(out, "fiber_damping = {damping:?}");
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
    let _ = writeln!(out, "\n[muscle.curve]");
    match class {
        "Millard2012EquilibriumMuscle" | "Millard2012AccelerationMuscle" => {
            let written = millard_shape(m, source)?;
            let shape = if class == "Millard2012EquilibriumMuscle" {
                let used = written.as_opensim_uses(damped || rigid);
                for (key, before, after) in [
                    ("minimum_value", written.minimum_value, used.minimum_value),
                    (
                        "concentric_slope_at_vmax",
                        written.concentric_slope_at_vmax,
                        used.concentric_slope_at_vmax,
                    ),
                    (
                        "eccentric_slope_at_vmax",
                        written.eccentric_slope_at_vmax,
                        used.eccentric_slope_at_vmax,
                    ),
                ] {
                    if before != after {
                        let model = if damped || rigid {
                            "damped or rigid-tendon"
                        } else {
                            "classic undamped"
                        };
                        let line = format!(
                            "{key} {before} in the model is {after} as OpenSim 4.6 uses it in the {model} model"
                        );
                        let _ = writeln!(out, "{}", crate::toml_comment(&line));
                    }
                }
                used
            } else {
                notes.push("its fibre mass (second-order fibre dynamics) is not modelled; its curves are used with the equilibrium model".into());
                written
            };
            myodyn_muscle::MillardCurves::new(shape)
                .map_err(|e| invalid(&place, format!("OpenSim's curves cannot be built: {e}")))?;
            write_millard_curve(out, &shape);
        }
        "Thelen2003Muscle" => {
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
        }
        "DeGrooteFregly2016Muscle" => {
            for (key, default) in [
                ("passive_fiber_strain_at_one_norm_force", 0.6),
                ("tendon_strain_at_one_norm_force", 0.049),
            ] {
                let _ = writeln!(out, "{key} = {:?}", get(key)?.unwrap_or(default));
            }
            if let Some(scale) = get("active_force_width_scale")? {
                if scale != 1.0 {
                    notes.push(format!(
                        "active_force_width_scale = {scale} is not modelled (1 is used)"
                    ));
                }
            }
        }
        _ => {
            // Curves through points; the class's default where the model leaves a curve out.
            let (active, passive, velocity) = if class == "RigidTendonMuscle" {
                (
                    spline_of(&RIGID_TENDON_ACTIVE),
                    spline_of(&RIGID_TENDON_PASSIVE),
                    spline_of(&RIGID_TENDON_VELOCITY),
                )
            } else {
                let d = myodyn_muscle::PointCurves::ceinms_default();
                let own = |c: &myodyn_muscle::PointCurve| Spline {
                    class: "default".into(),
                    x: c.x().to_vec(),
                    y: c.y().to_vec(),
                };
                (
                    own(&d.active_force_length),
                    own(&d.passive_force_length),
                    own(&d.force_velocity),
                )
            };
            let mut curves = Vec::new();
            for (key, property, default) in [
                ("active_force_length", "active_force_length_curve", active),
                (
                    "passive_force_length",
                    "passive_force_length_curve",
                    passive,
                ),
                ("force_velocity", "force_velocity_curve", velocity),
            ] {
                let spline = match m.splines.get(property) {
                    Some(s) => s.clone(),
                    None if class == "RigidTendonMuscle" => default,
                    None if property == "force_velocity_curve"
                        && class == "Schutte1993Muscle_Deprecated" =>
                    {
                        notes.push("Schutte's force–velocity formula is replaced by CEINMS's default force–velocity points".into());
                        default
                    }
                    None => {
                        notes.push(format!(
                            "{property} is not in the model: CEINMS's default points are used"
                        ));
                        default
                    }
                };
                curves.push((key, property, spline));
            }
            if !rigid {
                let Some(t) = m.splines.get("tendon_force_length_curve") else {
                    return Err(invalid(
                        &place,
                        "an elastic tendon needs a tendon_force_length_curve; the model has none",
                    ));
                };
                // The deprecated classes give tendon force over tendon strain; the points
                // family takes it over l_T/l_TS = 1 + strain.
                let mut t = t.clone();
                t.x.iter_mut().for_each(|x| *x += 1.0);
                curves.push(("tendon_force_length", "tendon_force_length_curve", t));
            }
            for (key, property, spline) in curves {
                if !["SimmSpline", "default"].contains(&spline.class.as_str()) {
                    notes.push(format!(
                        "{property} is a {}: evaluated as a cubic spline through its points",
                        spline.class
                    ));
                }
                write_points(out, key, &spline);
            }
            notes.push("curves through points are constant beyond their end points (OpenSim's splines extrapolate)".into());
            if deprecated {
                notes.push("its activation dynamics (activation1/activation2, timescale) are replaced by first-order dynamics".into());
            }
        }
    }
    let _ = writeln!(out, "\n[muscle.activation]");
    let activation_object = m.objects.get("MuscleFirstOrderActivationDynamicModel");
    let ignore_activation = class == "RigidTendonMuscle" || flag(m, "ignore_activation_dynamics");
    if ignore_activation {
        let _ = writeln!(out, "model = \"none\"");
    } else {
        match class {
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
                // OpenSim 4.6's defaults by class: Millard 10/40 ms, Thelen 15/50 ms, minimum
                // activation 0.01 (the Millard acceleration muscle's activation model: 10/40 ms, 0).
                let (tau_a, tau_d, minimum) = match class {
                    "Millard2012EquilibriumMuscle" => (0.01, 0.04, 0.01),
                    "Millard2012AccelerationMuscle" => (0.01, 0.04, 0.0),
                    _ => (0.015, 0.05, 0.01),
                };
                let from_object = |key: &str| {
                    activation_object
                        .and_then(|o| o.get(key))
                        .map(|t| parse_number(t, &place, key))
                        .transpose()
                };
                let value = |key: &str, default: f64| -> Result<f64, ModelError> {
                    Ok(match get(key)? {
                        Some(v) => v,
                        None => from_object(key)?.unwrap_or(default),
                    })
                };
                let _ = writeln!(out, "model = \"first_order\"");
                let _ = writeln!(
                    out,
                    "activation_time_constant_s = {:?}",
                    value("activation_time_constant", tau_a)?
                );
                let _ = writeln!(
                    out,
                    "deactivation_time_constant_s = {:?}",
                    value("deactivation_time_constant", tau_d)?
                );
                let _ = writeln!(
                    out,
                    "minimum_activation = {:?}",
                    value("minimum_activation", minimum)?
                );
            }
        }
    }
    if !notes.is_empty() {
        let line = format!(
            "note = {}\n",
            crate::toml_string(&format!("import from {class}: {}", notes.join("; ")))
        );
        out.insert_str(note_at, &line);
    }
    Ok(notes)
}
