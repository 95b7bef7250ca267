//! A replay pipeline's recording, read and checked before anything is written.

use super::*;
use crate::replay::{ChunkSize, ReplayInput, ReplaySource, ReplaySummary};

/// Reads and checks a replay pipeline's file before anything is written
/// ([`crate::replay::prepare_replay`]). For an acceleration recording the stage takes the
/// offsets of the read pass (the same values `simulate` uses, so the stream need not be
/// held).
pub(super) fn prepare_replay(
    file: &Path,
    model: &Model,
    stage: &mut StageConfig,
    p: &PipelineFile,
    notes: &mut Vec<String>,
) -> Result<(ReplaySource, u64), PipelineError> {
    let map = crate::map_for(p.source.map.as_deref(), file)?;
    let kind = wheelvib_ingest::detect_with(file, map.as_deref())?;
    let chunk = ChunkSize::Rows(p.source.chunk_rows);
    let input = match stage.drive.for_recording(&kind)? {
        None => ReplayInput::Road,
        Some((mass, offset)) => {
            model.driven_at(mass)?;
            let input = crate::InputOptions {
                resample_hz: p.source.resample_hz,
                map,
                events: None,
            };
            let mut opts = crate::accel_read_options(model, mass, offset, input);
            // The data-quality findings of the read pass, printed as notes (the live stream
            // that carries the samples has no place for them; `simulate` raises them as
            // alarms).
            opts.quality = true;
            ReplayInput::Accel(opts)
        }
    };
    let prepared = crate::replay::prepare_replay(file, input, chunk, |_| {})?;
    if let Some(e) = &prepared.reread_because {
        notes.push(format!(
            "{e}; validated first, then read the file again to replay it"
        ));
    }
    match &prepared.summary {
        ReplaySummary::Road(summary) => crate::check_layout(summary, model)?,
        ReplaySummary::Accel(summary) => {
            for f in &summary.findings {
                notes.push(format!("input_quality: {}: {}", f.kind.as_str(), f.message));
            }
            if let DriveConfig::Mass { mass, .. } = &stage.drive {
                stage.drive = DriveConfig::Mass {
                    mass: mass.clone(),
                    offset: crate::known_offsets(summary),
                };
            }
        }
    }
    let (rows, _) = prepared.summary.rows_and_span();
    // The pipeline's events become segments of this recording.
    if let Some(path) = &p.source.events {
        let resolved = crate::replay::resolve_events(&prepared.summary, path)?;
        notes.extend(resolved.notes);
        stage.segments.events = resolved.segments;
    }
    Ok((prepared.source, rows))
}

/// Trial name for a file: its stem, reduced to `[A-Za-z0-9_-]`.
pub fn default_trial(file: &Path) -> String {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    if clean.is_empty() {
        "trial".into()
    } else {
        clean
    }
}
