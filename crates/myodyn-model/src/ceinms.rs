//! Import a CEINMS / CEINMS-RT subject file (XML, read with roxmltree) into the text of a myodyn
//! subject file, with CEINMS's model choices: curves through its points (family `points`, the
//! same Forsythe–Malcolm–Moler spline), a stiff tendon, fibre damping and the
//! activation-dependent optimal fibre length (`percentageChange`), the recursive activation
//! filter (C1, C2) with the exponential shape (shapeFactor), and the strength coefficient as the
//! strength gain. Pennation angles are converted from degrees. Channels come from the subject's
//! `<Channels>` (CEINMS-RT) or from a CEINMS excitation-generator file.

use crate::{invalid, ModelError};
use roxmltree::{Document, Node};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// What to import.
#[derive(Debug, Clone)]
pub struct CeinmsImportOptions {
    /// Only these muscles (default: the muscles of the subject's `<DoFs>`, the ones CEINMS
    /// simulates).
    pub muscles: Vec<String>,
    /// The text of a CEINMS excitation-generator file and its name (overrides `<Channels>`).
    pub excitations: Option<(String, String)>,
    /// The rate (Hz) at which CEINMS ran the recursive filter: its EMG sampling rate.
    pub emg_rate_hz: f64,
    /// Electromechanical delay (s), which CEINMS keeps in its calibration setup (`EMD`).
    pub delay_s: f64,
}

/// A named curve through points: (CEINMS name, x, y).
type NamedCurve = (String, Vec<f64>, Vec<f64>);

/// One `<muscle>` of the subject file: its scalar entries by tag.
struct CeinmsMuscle {
    name: String,
    values: BTreeMap<String, f64>,
    curves: Vec<NamedCurve>,
}

fn numbers(text: &str, place: &str) -> Result<Vec<f64>, ModelError> {
    text.split_whitespace()
        .map(|v| {
            v.parse::<f64>()
                .map_err(|_| invalid(place, format!("'{v}' is not a number")))
        })
        .collect()
}

fn child<'a>(node: Node<'a, 'a>, tag: &str) -> Option<Node<'a, 'a>> {
    node.children().find(|c| c.has_tag_name(tag))
}

fn text_of(node: Node, tag: &str) -> Option<String> {
    child(node, tag)
        .and_then(|c| c.text())
        .map(|t| t.trim().to_string())
}

/// `<Curve><name>…</name><xPoints>…</xPoints><yPoints>…</yPoints></Curve>` children of `node`.
fn curves_of(node: Node, place: &str) -> Result<Vec<NamedCurve>, ModelError> {
    node.children()
        .filter(|c| c.has_tag_name("Curve"))
        .map(|c| {
            let name = text_of(c, "name").unwrap_or_default();
            let here = format!("{place}, curve '{name}'");
            let x = numbers(&text_of(c, "xPoints").unwrap_or_default(), &here)?;
            let y = numbers(&text_of(c, "yPoints").unwrap_or_default(), &here)?;
            if x.len() != y.len() || x.len() < 2 {
                return Err(invalid(
                    &here,
                    format!(
                        "{} xPoints and {} yPoints: expected the same number, at least 2",
                        x.len(),
                        y.len()
                    ),
                ));
            }
            Ok((name, x, y))
        })
        .collect()
}

/// CEINMS curve names → myodyn `points` curve keys.
fn curve_key(name: &str) -> Option<&'static str> {
    match name {
        "activeForceLength" => Some("active_force_length"),
        "passiveForceLength" => Some("passive_force_length"),
        "forceVelocity" => Some("force_velocity"),
        "tendonForceStrain" | "tendonForceLength" => Some("tendon_force_length"),
        _ => None,
    }
}

fn list(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn quoted(values: &[String]) -> String {
    values
        .iter()
        .map(|v| crate::toml_string(v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Muscle → (channels, weights) from an excitation-generator file:
/// `<mapping><excitation id="muscle"><input weight="w">channel</input>…</excitation>…</mapping>`.
fn excitation_map(
    text: &str,
    source: &str,
) -> Result<BTreeMap<String, Vec<(String, f64)>>, ModelError> {
    let document = Document::parse(text).map_err(|e| {
        invalid(
            source,
            format!("not a readable excitation-generator file (XML): {e}"),
        )
    })?;
    let root = document.root_element();
    let mapping = child(root, "mapping").ok_or_else(|| {
        invalid(
            source,
            "no <mapping> element (a CEINMS excitation generator has <inputSignals> and <mapping>)",
        )
    })?;
    let mut map = BTreeMap::new();
    for excitation in mapping.children().filter(|c| c.has_tag_name("excitation")) {
        let muscle = excitation
            .attribute("id")
            .ok_or_else(|| invalid(source, "an <excitation> without id"))?;
        let mut inputs = Vec::new();
        for input in excitation.children().filter(|c| c.has_tag_name("input")) {
            let channel = input.text().unwrap_or_default().trim().to_string();
            let weight = match input.attribute("weight") {
                None => 1.0,
                Some(w) => w.trim().parse::<f64>().map_err(|_| {
                    invalid(
                        source,
                        format!("excitation '{muscle}': weight '{w}' is not a number"),
                    )
                })?,
            };
            if channel.is_empty() {
                return Err(invalid(
                    source,
                    format!("excitation '{muscle}': an <input> without a channel name"),
                ));
            }
            inputs.push((channel, weight));
        }
        map.insert(muscle.to_string(), inputs);
    }
    Ok(map)
}

/// The text of a myodyn subject file made from a CEINMS subject file.
pub fn import_ceinms(
    text: &str,
    source: &str,
    options: &CeinmsImportOptions,
) -> Result<String, ModelError> {
    let document = Document::parse(text).map_err(|e| {
        invalid(
            source,
            format!("not a readable CEINMS subject file (XML): {e}"),
        )
    })?;
    let root = document.root_element();
    if !root.has_tag_name("subject") {
        return Err(invalid(
            source,
            format!(
                "root element <{}>: a CEINMS subject file has <subject>",
                root.tag_name().name()
            ),
        ));
    }
    let defaults = child(root, "muscleDefault");
    let default_curves = match defaults {
        Some(d) => curves_of(d, &format!("{source}: <muscleDefault>"))?,
        None => Vec::new(),
    };
    let default_value = |tag: &str| -> Result<Option<f64>, ModelError> {
        match defaults.and_then(|d| text_of(d, tag)) {
            None => Ok(None),
            Some(t) => t.parse::<f64>().map(Some).map_err(|_| {
                invalid(
                    source,
                    format!("<muscleDefault> <{tag}> '{t}' is not a number"),
                )
            }),
        }
    };
    let percentage_change = default_value("percentageChange")?.unwrap_or(0.15);
    let damping = default_value("damping")?.unwrap_or(0.1);
    let muscles_node =
        child(root, "muscles").ok_or_else(|| invalid(source, "no <muscles> element"))?;
    let mut muscles = Vec::new();
    for m in muscles_node.children().filter(|c| c.has_tag_name("muscle")) {
        let name =
            text_of(m, "name").ok_or_else(|| invalid(source, "a <muscle> without <name>"))?;
        let place = format!("{source}: muscle '{name}'");
        let mut values = BTreeMap::new();
        for c in m.children().filter(|c| c.is_element()) {
            let tag = c.tag_name().name();
            if tag == "name" || tag == "Curve" {
                continue;
            }
            let t = c.text().unwrap_or_default().trim();
            if t.is_empty() {
                continue;
            }
            let v = t
                .parse::<f64>()
                .map_err(|_| invalid(&place, format!("<{tag}> '{t}' is not a number")))?;
            values.insert(tag.to_string(), v);
        }
        let curves = curves_of(m, &place)?;
        muscles.push(CeinmsMuscle {
            name,
            values,
            curves,
        });
    }
    // Degrees of freedom and the muscles CEINMS simulates.
    let mut dofs = Vec::new();
    let mut dof_muscles: Vec<String> = Vec::new();
    if let Some(d) = child(root, "DoFs") {
        for dof in d.children().filter(|c| c.has_tag_name("DoF")) {
            if let Some(n) = text_of(dof, "name") {
                dofs.push(n);
            }
            for m in text_of(dof, "muscleSequence")
                .unwrap_or_default()
                .split_whitespace()
            {
                if !dof_muscles.iter().any(|x| x == m) {
                    dof_muscles.push(m.to_string());
                }
            }
        }
    }
    let wanted: Vec<String> = if !options.muscles.is_empty() {
        options.muscles.clone()
    } else if !dof_muscles.is_empty() {
        dof_muscles
    } else {
        muscles.iter().map(|m| m.name.clone()).collect()
    };
    for w in &wanted {
        if !muscles.iter().any(|m| &m.name == w) {
            return Err(invalid(
                source,
                format!("muscle '{w}' is not in the subject's <muscles>"),
            ));
        }
    }
    // Channel → muscles (CEINMS-RT), turned into muscle → channels.
    let mut channels: BTreeMap<String, Vec<(String, f64)>> = BTreeMap::new();
    let mut channel_source = "the subject's <Channels>".to_string();
    if let Some((text, name)) = &options.excitations {
        channels = excitation_map(text, name)?;
        channel_source = format!("the excitation generator {name}");
    } else if let Some(c) = child(root, "Channels") {
        for channel in c.children().filter(|c| c.has_tag_name("Channel")) {
            let Some(channel_name) = text_of(channel, "name") else {
                continue;
            };
            for m in text_of(channel, "muscleSequence")
                .unwrap_or_default()
                .split_whitespace()
            {
                channels
                    .entry(m.to_string())
                    .or_default()
                    .push((channel_name.clone(), 1.0));
            }
        }
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Subject imported by `myodyn import-ceinms` from {source}, with CEINMS's model choices:\n\
         # curves through its points (family \"points\"), stiff tendon, fibre damping {damping} and\n\
         # optimal-fibre-length change {percentage_change} with activation (<muscleDefault>), the recursive\n\
         # activation filter C1, C2 at {rate} Hz (CEINMS runs it once per EMG sample: set\n\
         # reference_rate_hz to the EMG rate it was calibrated at) with the exponential shape,\n\
         # strengthCoefficient as strength_gain, pennation converted from degrees, v_max 10 l_opt/s.\n\
         # Channels from {channel_source}.",
        rate = options.emg_rate_hz
    );
    let _ = writeln!(
        out,
        "name = {}",
        crate::toml_string(root.attribute("name").unwrap_or("ceinms"))
    );
    let _ = writeln!(out, "dofs = [{}]", quoted(&dofs));
    let _ = writeln!(
        out,
        "\n[defaults]\nfamily = \"points\"\ntendon = \"rigid\"\npennation = \"constant_thickness\"\nmax_contraction_velocity = 10.0\nfiber_damping = {damping:?}\nactivation_fiber_length_change = {percentage_change:?}"
    );
    if !default_curves.is_empty() {
        let _ = writeln!(out, "\n[defaults.curve]");
        for (name, x, y) in &default_curves {
            match curve_key(name) {
                Some(key) => {
                    let _ = writeln!(out, "{key} = {{ x = [{}], y = [{}] }}", list(x), list(y));
                }
                None => {
                    let _ = writeln!(
                        out,
                        "# curve '{name}' has no myodyn counterpart; not imported"
                    );
                }
            }
        }
    }
    let _ = writeln!(
        out,
        "\n[defaults.activation]\nmodel = \"recursive\"\nreference_rate_hz = {:?}\nshape = \"exponential\"\ndelay_s = {:?}",
        options.emg_rate_hz, options.delay_s
    );
    for name in &wanted {
        let m = muscles.iter().find(|m| &m.name == name).expect("checked");
        let place = format!("{source}: muscle '{name}'");
        let need = |tag: &str| -> Result<f64, ModelError> {
            m.values
                .get(tag)
                .copied()
                .ok_or_else(|| invalid(&place, format!("no <{tag}>")))
        };
        let _ = writeln!(out, "\n[[muscle]]\nname = {}", crate::toml_string(name));
        let _ = writeln!(
            out,
            "max_isometric_force = {:?}",
            need("maxIsometricForce")?
        );
        let _ = writeln!(out, "strength_gain = {:?}", need("strengthCoefficient")?);
        let _ = writeln!(
            out,
            "optimal_fiber_length = {:?}",
            need("optimalFiberLength")?
        );
        let _ = writeln!(
            out,
            "tendon_slack_length = {:?}",
            need("tendonSlackLength")?
        );
        let degrees = need("pennationAngle")?;
        let _ = writeln!(
            out,
            "pennation_angle_at_optimal = {:?}   # {degrees}°",
            degrees.to_radians()
        );
        let inputs = channels.get(name).cloned().unwrap_or_default();
        let names: Vec<String> = inputs.iter().map(|(c, _)| c.clone()).collect();
        let weights: Vec<f64> = inputs.iter().map(|(_, w)| *w).collect();
        let total: f64 = weights.iter().sum();
        if inputs.len() > 1 || (inputs.len() == 1 && (total - 1.0).abs() > 1e-12) {
            let _ = writeln!(
                out,
                "# excitation: the weighted mean of its channels (weights as given, normalised to sum 1)"
            );
        }
        let _ = writeln!(out, "channels = [{}]", quoted(&names));
        if !weights.is_empty() {
            let _ = writeln!(out, "weights = [{}]", list(&weights));
        }
        if !m.curves.is_empty() {
            let _ = writeln!(out, "\n[muscle.curve]");
            for (curve, x, y) in &m.curves {
                if let Some(key) = curve_key(curve) {
                    let _ = writeln!(out, "{key} = {{ x = [{}], y = [{}] }}", list(x), list(y));
                }
            }
        }
        let _ = writeln!(
            out,
            "\n[muscle.activation]\nc1 = {:?}\nc2 = {:?}\nshape_factor = {:?}",
            need("C1")?,
            need("C2")?,
            need("shapeFactor")?
        );
    }
    Ok(out)
}
