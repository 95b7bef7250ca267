//! Whole recordings read into memory for the cushion comparison: validated first, as
//! `simulate` validates, then read.

use std::path::Path;

use wheelvib_model::{Model, Params};
use wheelvib_wire::Road;

use super::RoadInput;
use crate::PipelineError;
use crate::simulate::{InputOptions, accel_read_options, known_offsets};
use crate::stage::OffsetConfig;

/// The table name of a recording: its file stem.
fn name_of(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

impl RoadInput {
    /// A whole road recording (`front_m`/`rear_m`, or `road_m` [+ `speed_m_s`], the rear
    /// delayed by the wheelbase as the pipeline does), validated first.
    pub fn load_road(path: &Path, params: &Params) -> Result<Self, PipelineError> {
        wheelvib_ingest::validate(path)?;
        let name = name_of(path);
        let mut t_s = Vec::new();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        // None: no rows yet; Some(None): front/rear; Some(Some(has_speed)): road (+ speed).
        let mut layout: Option<Option<bool>> = None;
        for chunk in wheelvib_ingest::open(path)? {
            let chunk = chunk?;
            t_s.extend_from_slice(&chunk.t_s);
            match chunk.road {
                Road::FrontRear { front_m, rear_m } => {
                    layout = Some(None);
                    a.extend(front_m);
                    b.extend(rear_m);
                }
                Road::RoadSpeed { road_m, speed_m_s } => {
                    layout = Some(Some(speed_m_s.is_some()));
                    a.extend(road_m);
                    b.extend(speed_m_s.unwrap_or_default());
                }
                // The road reader refuses acceleration recordings before this point.
                Road::Acceleration { .. } => {
                    return Err(PipelineError::BadRecording {
                        name,
                        reason: format!(
                            "{}: an acceleration recording, not a road",
                            path.display()
                        ),
                    });
                }
            }
        }
        match layout {
            Some(None) => RoadInput::front_rear(&name, t_s, a, b),
            Some(Some(true)) => RoadInput::road_speed(&name, t_s, &a, Some(&b), &params.geometry),
            Some(Some(false)) | None => {
                RoadInput::road_speed(&name, t_s, &a, None, &params.geometry)
            }
        }
    }

    /// A whole accelerometer record, validated first as `simulate --drive` does: the drive
    /// channel with its constant removed (`offset`: the record mean or the rest interval's
    /// mean), on a uniform axis across gaps (as the pipeline runs it). Also returns the
    /// number of gaps in the record.
    pub fn load_acceleration(
        path: &Path,
        model: &Model,
        drive: &str,
        offset: &OffsetConfig,
        input: InputOptions,
    ) -> Result<(Self, usize), PipelineError> {
        let opts = accel_read_options(model, drive, offset, input);
        let summary = wheelvib_ingest::validate_accel(path, &opts)?;
        let OffsetConfig::Known { values, .. } = known_offsets(&summary) else {
            return Err(PipelineError::Internal(
                "offsets unknown after validation".into(),
            ));
        };
        let offset = values
            .iter()
            .find(|(m, _)| m == drive)
            .map_or(0.0, |(_, v)| *v);
        let reader = wheelvib_ingest::open_accel_timed(path, &opts, &summary.source)?;
        let (mut t_s, mut acc) = (Vec::new(), Vec::new());
        for chunk in reader {
            let chunk = chunk?;
            if let Road::Acceleration { channels } = &chunk.road
                && let Some(c) = channels.iter().find(|c| c.mass == drive)
            {
                t_s.extend_from_slice(&chunk.t_s);
                acc.extend(c.acc_m_s2.iter().map(|v| v - offset));
            }
        }
        // Across gaps the solver runs on a uniform axis, as the pipeline does.
        let dt_s = summary.dt_s;
        let t0 = t_s.first().copied().unwrap_or(0.0);
        let axis = (0..t_s.len()).map(|k| t0 + k as f64 * dt_s).collect();
        let input = RoadInput::drive_acceleration(&name_of(path), axis, drive, acc)?;
        Ok((input, summary.gaps.len()))
    }
}
