//! Subjects from OpenSim models: `myodyn import-osim` and the `osim` subjects of a study. The
//! mapping itself is `myodyn_model::osim`; this reads the model and the EMG map and checks that
//! the written subject reads back.

use crate::error::{Error, Result};
use std::path::Path;

/// An imported subject: its file's text and what the import could not reproduce.
#[derive(Debug, Clone)]
pub struct ImportedOsim {
    /// The subject file's text (it parses as a subject).
    pub text: String,
    /// The subject.
    pub subject: myodyn_model::Subject,
    /// What was not reproduced, one line each.
    pub notes: Vec<String>,
}

/// Import `model`'s muscles (all with an empty `muscles`), the EMG map of `emg_map` (a CSV with
/// columns emg_channel,muscle; a cell "a;b" drives the muscle by their mean) and the dofs
/// (default: every coordinate that is neither a translation nor coupled); `output` names the
/// subject in errors.
pub fn import_osim(
    model: &Path,
    muscles: Vec<String>,
    emg_map: Option<&Path>,
    dofs: Vec<String>,
    output: &Path,
) -> Result<ImportedOsim> {
    let text = std::fs::read_to_string(model).map_err(|e| Error::io(model, &e))?;
    let mut channel_map = Vec::new();
    if let Some(map) = emg_map {
        let table = std::fs::read_to_string(map).map_err(|e| Error::io(map, &e))?;
        let mut lines = table.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<&str> = lines
            .next()
            .unwrap_or("")
            .split(',')
            .map(str::trim)
            .collect();
        let (Some(c), Some(m)) = (
            header.iter().position(|h| *h == "emg_channel"),
            header.iter().position(|h| *h == "muscle"),
        ) else {
            return Err(Error::in_file(
                map,
                "expected a header with columns emg_channel and muscle",
            ));
        };
        for (i, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            match (cells.get(c), cells.get(m)) {
                (Some(channel), Some(muscle)) if !channel.is_empty() && !muscle.is_empty() => {
                    // "a;b": the muscle is driven by the mean of several channels.
                    for part in channel.split(';').map(str::trim).filter(|p| !p.is_empty()) {
                        channel_map.push((part.to_string(), muscle.to_string()));
                    }
                }
                _ => {
                    return Err(Error::at(
                        map,
                        format!("line {}", i + 2),
                        "expected an emg_channel and a muscle",
                    ))
                }
            }
        }
    }
    let options = myodyn_model::osim::ImportOptions {
        muscles,
        channel_map,
        dofs,
    };
    let imported =
        myodyn_model::osim::import_subject(&text, &model.display().to_string(), &options)
            .map_err(|source| Error::Model { path: None, source })?;
    // The written file must read back as a valid subject.
    let subject = myodyn_model::Subject::parse(&imported.text, &output.display().to_string())
        .map_err(|source| Error::Model { path: None, source })?;
    Ok(ImportedOsim {
        text: imported.text,
        subject,
        notes: imported.notes,
    })
}
