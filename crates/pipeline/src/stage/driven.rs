//! The acceleration-driven input of a stage: measured channels in, their constant part
//! removed ([`OffsetConfig`]; a rest-interval or whole-record mean holds the samples until
//! it is known), then handed on like a road.

use super::*;

impl StreamProcessor {
    pub(super) fn push_driven(
        &mut self,
        chunk: &ExcitationChunk,
    ) -> Result<Vec<Output>, PipelineError> {
        let Some(d) = self.driven.as_mut() else {
            return Ok(Vec::new());
        };
        let channels = match &chunk.road {
            Road::Acceleration { channels } => channels,
            Road::FrontRear { .. } | Road::RoadSpeed { .. } => {
                return Err(PipelineError::RoadWithDrive {
                    drive: d.drive.clone(),
                });
            }
        };
        let names: Vec<String> = channels.iter().map(|c| c.mass.clone()).collect();
        match &d.channels {
            None => {
                let drive_ch = names.iter().position(|n| *n == d.drive).ok_or_else(|| {
                    PipelineError::MissingDriveChannel {
                        drive: d.drive.clone(),
                        columns: names.iter().map(|n| format!("{n}_acc_m_s2")).collect(),
                    }
                })?;
                for n in &names {
                    // A three-axis sensor's horizontal channels `<mass>_x`, `<mass>_y`.
                    let mass = wheelvib_ingest::accel::horizontal_base(n)
                        .filter(|m| self.model.mass_index(m).is_some())
                        .unwrap_or(n);
                    if self.model.mass_index(mass).is_none() {
                        return Err(PipelineError::UnknownChannel {
                            column: format!("{n}_acc_m_s2"),
                            masses: self.model.mass_names().to_vec(),
                        });
                    }
                }
                if let OffsetConfig::Known { values: known, .. } = &d.offset {
                    let offsets = names
                        .iter()
                        .map(|n| {
                            known
                                .iter()
                                .find(|(k, _)| k == n)
                                .map(|(_, v)| *v)
                                .ok_or_else(|| {
                                    PipelineError::Internal(format!("no offset for channel {n}"))
                                })
                        })
                        .collect::<Result<Vec<f64>, _>>()?;
                    d.offsets = Some(offsets);
                }
                d.acc = vec![MeanAccumulator::default(); names.len()];
                d.drive_ch = drive_ch;
                d.channels = Some(names);
            }
            Some(known) if *known != names => {
                return Err(PipelineError::ChannelsChanged {
                    was: known.clone(),
                    now: names,
                });
            }
            Some(_) => {}
        }
        let values: Vec<Vec<f64>> = channels.iter().map(|c| c.acc_m_s2.clone()).collect();
        if d.offsets.is_some() {
            // Alarms held before the first chunk fixed known offsets precede it.
            let mut out = if d.held.is_empty() {
                Vec::new()
            } else {
                self.release()?
            };
            self.accept_driven(&chunk.t_s, values, chunk.gps.as_ref());
            out.extend(self.drain(false)?);
            return Ok(out);
        }
        // Offsets unknown: accumulate and hold.
        match d.offset {
            OffsetConfig::RecordMean => {
                for (a, v) in d.acc.iter_mut().zip(&values) {
                    a.push_slice(v);
                }
            }
            OffsetConfig::Rest { from_s, to_s } => {
                let lo = chunk.t_s.partition_point(|t| *t < from_s);
                let hi = chunk.t_s.partition_point(|t| *t <= to_s);
                for (a, v) in d.acc.iter_mut().zip(&values) {
                    a.push_slice(&v[lo..hi.max(lo)]);
                }
            }
            OffsetConfig::Known { .. } => {}
        }
        d.held_samples += chunk.t_s.len() as u64;
        if d.held_samples > MAX_HELD_SAMPLES {
            return Err(PipelineError::HoldTooLong {
                samples: d.held_samples,
                method: d.offset.method(),
            });
        }
        d.held
            .push(Held::Chunk(chunk.t_s.clone(), values, chunk.gps.clone()));
        let rest_over = matches!(d.offset, OffsetConfig::Rest { to_s, .. }
            if chunk.t_s.last().is_some_and(|t| *t >= to_s));
        if rest_over {
            return self.release();
        }
        Ok(Vec::new())
    }

    /// The offsets are known now: computes them, then runs everything held, in order.
    pub(super) fn release(&mut self) -> Result<Vec<Output>, PipelineError> {
        let Some(d) = self.driven.as_mut() else {
            return Ok(Vec::new());
        };
        if d.offsets.is_none() {
            if d.acc.iter().any(|a| a.count() == 0) {
                return Err(match d.offset {
                    OffsetConfig::Rest { from_s, to_s } => {
                        PipelineError::EmptyRest { from_s, to_s }
                    }
                    _ => PipelineError::Internal("offsets of an empty stream".into()),
                });
            }
            d.offsets = Some(d.acc.iter().map(|a| a.mean().unwrap_or(0.0)).collect());
        }
        let held = std::mem::take(&mut d.held);
        let mut out = Vec::new();
        for h in held {
            match h {
                Held::Chunk(t, values, gps) => {
                    self.accept_driven(&t, values, gps.as_ref());
                    out.extend(self.drain(false)?);
                }
                Held::Alarm(a) => {
                    // In order: whatever whole windows precede it are already out.
                    out.push(Output::Alarm(a));
                }
            }
        }
        Ok(out)
    }

    pub(super) fn accept_driven(
        &mut self,
        t_s: &[f64],
        mut values: Vec<Vec<f64>>,
        gps: Option<&Gps>,
    ) {
        let Some(d) = self.driven.as_ref() else {
            return;
        };
        let Some(offsets) = &d.offsets else {
            return;
        };
        for (v, o) in values.iter_mut().zip(offsets) {
            for x in v.iter_mut() {
                *x -= o;
            }
        }
        let drive = values.remove(d.drive_ch);
        let zeros = vec![0.0; t_s.len()];
        self.accept(t_s, &drive, &zeros, values, gps);
    }
}
