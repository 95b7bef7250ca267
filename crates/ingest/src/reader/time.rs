//! Checks of the time column, row by row as a file streams in.

use std::path::Path;

use super::{GapInfo, UNIFORM_REL_TOL};
use crate::IngestError;

/// A streaming check of the `t_s` column.
pub(crate) trait TimeRule {
    /// Rows checked so far.
    fn rows(&self) -> u64;
    /// Checks the next time; `row` is 1-based, `line` the CSV file line.
    fn check(
        &mut self,
        path: &Path,
        row: u64,
        line: Option<u64>,
        t_s: f64,
    ) -> Result<(), IngestError>;

    /// Checks the next times, rows `rows() + 1` on, of a source without line numbers: the
    /// same as [`TimeRule::check`] on each in turn.
    fn check_block(&mut self, path: &Path, t_s: &[f64]) -> Result<(), IngestError> {
        check_each(self, path, t_s)
    }
}

/// [`TimeRule::check`] on each of `t_s` in turn, rows `rows() + 1` on.
fn check_each(
    rule: &mut (impl TimeRule + ?Sized),
    path: &Path,
    t_s: &[f64],
) -> Result<(), IngestError> {
    for &t in t_s {
        rule.check(path, rule.rows() + 1, None, t)?;
    }
    Ok(())
}

/// Road recordings: strictly increasing and uniform within [`UNIFORM_REL_TOL`] (the first
/// step sets the interval); a whole multiple (≥ 2) of it is a gap, an error unless
/// `allow_gaps`.
#[derive(Debug, Clone)]
pub(crate) struct TimeChecker {
    allow_gaps: bool,
    pub rows: u64,
    pub t0_s: f64,
    pub prev_t_s: f64,
    pub dt_s: f64,
    pub gaps: Vec<GapInfo>,
}

impl TimeChecker {
    pub fn new(allow_gaps: bool) -> Self {
        Self {
            allow_gaps,
            rows: 0,
            t0_s: f64::NAN,
            prev_t_s: f64::NAN,
            dt_s: f64::NAN,
            gaps: Vec::new(),
        }
    }
}

impl TimeRule for TimeChecker {
    fn rows(&self) -> u64 {
        self.rows
    }

    #[inline]
    fn check(
        &mut self,
        path: &Path,
        row: u64,
        line: Option<u64>,
        t_s: f64,
    ) -> Result<(), IngestError> {
        self.rows = row;
        if row == 1 {
            self.t0_s = t_s;
            self.prev_t_s = t_s;
            return Ok(());
        }
        let step = t_s - self.prev_t_s;
        if step <= 0.0 {
            return Err(IngestError::NonMonotonicTime {
                path: path.into(),
                row,
                line,
                prev_t_s: self.prev_t_s,
                t_s,
            });
        }
        if row == 2 {
            self.dt_s = step;
        } else if (step - self.dt_s).abs() > UNIFORM_REL_TOL * self.dt_s {
            let m = (step / self.dt_s).round();
            if m >= 2.0 && (step - m * self.dt_s).abs() <= UNIFORM_REL_TOL * m * self.dt_s {
                let gap = GapInfo {
                    row,
                    t_before_s: self.prev_t_s,
                    t_after_s: t_s,
                    missing_samples: m as u64 - 1,
                };
                if !self.allow_gaps {
                    return Err(IngestError::Gap {
                        path: path.into(),
                        row,
                        line,
                        t_before_s: gap.t_before_s,
                        t_after_s: gap.t_after_s,
                        missing_samples: gap.missing_samples,
                    });
                }
                self.gaps.push(gap);
            } else {
                return Err(IngestError::NonUniformTime {
                    path: path.into(),
                    row,
                    line,
                    dt_s: self.dt_s,
                    step_s: step,
                });
            }
        }
        self.prev_t_s = t_s;
        Ok(())
    }

    /// Once the interval is known, a block whose every step is uniform (the usual case) is
    /// accepted in one pass the compiler vectorizes; any other block is checked row by row,
    /// from its start, so errors and gaps are found and reported exactly as by `check`.
    fn check_block(&mut self, path: &Path, t_s: &[f64]) -> Result<(), IngestError> {
        // Rows 1 and 2 set the start and the interval: one at a time.
        let (head, rest) = t_s.split_at(t_s.len().min(2_u64.saturating_sub(self.rows) as usize));
        check_each(self, path, head)?;
        let (Some(&first), Some(&last)) = (rest.first(), rest.last()) else {
            return Ok(());
        };
        let dt_s = self.dt_s;
        // What `check` accepts without a word: a step neither ≤ 0 nor off the interval.
        let uniform = |step: f64| !((step <= 0.0) | ((step - dt_s).abs() > UNIFORM_REL_TOL * dt_s));
        let all_uniform = rest
            .windows(2)
            .fold(uniform(first - self.prev_t_s), |ok, w| {
                ok & uniform(w[1] - w[0])
            });
        if all_uniform {
            self.rows += rest.len() as u64;
            self.prev_t_s = last;
            return Ok(());
        }
        check_each(self, path, rest)
    }
}

/// Irregular recordings (accelerometers): strictly increasing, nothing more. Spacing is
/// the resampler's business.
#[derive(Debug, Clone, Default)]
pub(crate) struct IncreasingTime {
    /// Rows checked.
    pub rows: u64,
    /// First time (s).
    pub first_t_s: f64,
    /// Last time (s).
    pub last_t_s: f64,
}

impl TimeRule for IncreasingTime {
    fn rows(&self) -> u64 {
        self.rows
    }

    #[inline]
    fn check(
        &mut self,
        path: &Path,
        row: u64,
        line: Option<u64>,
        t_s: f64,
    ) -> Result<(), IngestError> {
        if row > 1 && t_s <= self.last_t_s {
            return Err(IngestError::NonMonotonicTime {
                path: path.into(),
                row,
                line,
                prev_t_s: self.last_t_s,
                t_s,
            });
        }
        if row == 1 {
            self.first_t_s = t_s;
        }
        self.rows = row;
        self.last_t_s = t_s;
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn state(c: &TimeChecker, r: &Result<(), IngestError>) -> String {
        format!(
            "{:?} rows {} t0 {:?} prev {:?} dt {:?} gaps {:?}",
            r.as_ref().map_err(ToString::to_string),
            c.rows,
            c.t0_s.to_bits(),
            c.prev_t_s.to_bits(),
            c.dt_s.to_bits(),
            c.gaps
                .iter()
                .map(|g| (g.row, g.missing_samples))
                .collect::<Vec<_>>()
        )
    }

    /// The block check ends in the same state and with the same error as the row-by-row
    /// check, for uniform times, a gap, a step back, an uneven step, a repeated time, a step
    /// just outside the tolerance and a NaN, at every place in the record and with every
    /// block length.
    #[test]
    fn a_block_is_checked_as_its_rows_are() {
        let base: Vec<f64> = (0..40).map(|i| 0.25 + f64::from(i) * 1e-3).collect();
        let mut cases = vec![base.clone()];
        for at in [1, 2, 3, 17, 39] {
            for fault in 0..6 {
                let mut t = base.clone();
                match fault {
                    0 => t[at..].iter_mut().for_each(|v| *v += 2e-3),
                    1 => t[at] = t[at - 1] - 1e-4,
                    2 => t[at] += 4e-4,
                    3 => t[at] = t[at - 1],
                    // A step off by twice the tolerance, and no more.
                    4 => t[at..]
                        .iter_mut()
                        .for_each(|v| *v += 2.0 * UNIFORM_REL_TOL * 1e-3),
                    _ => t[at] = f64::NAN,
                }
                cases.push(t);
            }
        }
        for t in &cases {
            for allow_gaps in [false, true] {
                let mut want = TimeChecker::new(allow_gaps);
                // Row by row, as `check_block`'s default does.
                let r = check_each(&mut want, Path::new("f"), t);
                let want = state(&want, &r);
                for block in [1, 2, 3, 5, 16, 40] {
                    let mut got = TimeChecker::new(allow_gaps);
                    let r = t
                        .chunks(block)
                        .try_for_each(|b| got.check_block(Path::new("f"), b));
                    assert_eq!(state(&got, &r), want, "block {block}, {t:?}");
                }
            }
        }
    }
}
