//! A replay pipeline's recording, read and checked before anything is written.

use super::*;

/// What a replay pipeline publishes: a road recording, or an acceleration recording read
/// (validated, resampled) into a spool — or, when no spool can be made, read twice.
#[allow(clippy::large_enum_variant)] // one per replay pipeline, never moved in bulk
pub(super) enum ReplaySource {
    Road(wheelvib_ingest::Prepared),
    Accel(wheelvib_ingest::Spool<wheelvib_ingest::AccelSummary>),
    AccelReread(Box<wheelvib_ingest::AccelReader>),
}

/// Reads and checks a replay pipeline's file before anything is written. For an
/// acceleration recording the stage takes the offsets of the read pass (the same values
/// `simulate` uses, so the stream need not be held).
pub(super) fn prepare_replay(
    file: &Path,
    model: &Model,
    stage: &mut StageConfig,
    p: &PipelineFile,
    notes: &mut Vec<String>,
) -> Result<(ReplaySource, u64), PipelineError> {
    let map = crate::load_map(p.source.map.as_deref())?;
    let kind = wheelvib_ingest::detect_with(file, map.as_deref())?;
    let (mass, offset) = match stage.drive.for_recording(&kind)? {
        None => {
            // Read (so validate) and encode the file once into a temporary spool; if no
            // spool can be made, validate now and read the file again to publish.
            let reader = wheelvib_ingest::open_with(
                file,
                wheelvib_ingest::ReadOptions {
                    chunk_rows: wheelvib_ingest::READ_CHUNK_ROWS,
                    allow_gaps: false,
                },
            )?;
            let prepared = wheelvib_ingest::Prepared::prepare(reader, p.source.chunk_rows, |_| {})?;
            if let Some(e) = prepared.spool_error() {
                notes.push(format!(
                    "{e}; validated first, then read the file again to replay it"
                ));
            }
            let summary = prepared.summary().clone();
            crate::check_layout(&summary, model)?;
            return Ok((ReplaySource::Road(prepared), summary.rows));
        }
        Some((mass, offset)) => (mass.clone(), offset.clone()),
    };
    model.driven_at(&mass)?;
    let input = crate::InputOptions {
        resample_hz: p.source.resample_hz,
        map,
    };
    let mut opts = crate::accel_read_options(model, &mass, &offset, input);
    // The data-quality findings of the read pass, printed as notes (the live stream that
    // carries the samples has no place for them; `simulate` raises them as alarms).
    opts.quality = true;
    let timing = wheelvib_ingest::scan_timing(file, &opts)?;
    opts.chunk_rows = p.source.chunk_rows.max(2);
    let reader = wheelvib_ingest::open_accel_timed(file, &opts, &timing)?;
    let (source, summary) =
        match wheelvib_ingest::Spool::build_accel(reader, p.source.chunk_rows, |_| {}) {
            Ok(spool) => {
                let summary = spool.summary().clone();
                (ReplaySource::Accel(spool), summary)
            }
            Err(e @ wheelvib_ingest::IngestError::Spool { .. }) => {
                notes.push(format!(
                    "{e}; validated first, then read the file again to replay it"
                ));
                let summary = wheelvib_ingest::validate_accel(file, &opts)?;
                let reader = wheelvib_ingest::open_accel_timed(file, &opts, &summary.source)?;
                (ReplaySource::AccelReread(Box::new(reader)), summary)
            }
            Err(e) => return Err(e.into()),
        };
    for f in &summary.findings {
        notes.push(format!("input_quality: {}: {}", f.kind.as_str(), f.message));
    }
    stage.drive = DriveConfig::Mass {
        mass,
        offset: crate::known_offsets(&summary),
    };
    Ok((source, summary.rows))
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
