//! The `segments` table read back and aggregated over recordings and days
//! (`wheelvib exposure DIR --by label`, `--by surface`: any tag).
//!
//! Per group (the value of the `by` column) and location:
//! - total duration `T = Σ T_i` and energy `E = Σ a_w,i² T_i` (the table's `energy_m2_s3`);
//! - `a_w = √(E / T)`: the energy-equivalent r.m.s. over every segment of the group, the
//!   same combination as ISO 2631-1 §6.4 uses for exposures of different durations;
//! - `VDV = (Σ VDV_i⁴)^¼` (ISO 2631-1 §6.3.2, doses of several periods);
//! - the highest MTVV, crest factor and peak strain of any of its segments;
//! - the ISO 2631-5 dose `Dz = (Σ Dz_i⁶)^{1/6}` where its segments have one (the seat):
//!   Formula 2 over the peaks of all of them, as `Dz` is 1.07 (Σ Az⁶)^{1/6};
//! - the segments and recordings (trial, chair) counted.
//!
//! Segments whose `by` column is empty (an event without that tag, an automatic segment
//! for a tag) are grouped as `(none)`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::Serialize;

use crate::AnalyticsError;
use crate::tables::{f64s, opt_f64s, read_streams, strs};

/// One row of the `segments` table, with its stream.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentRecord {
    /// Trial.
    pub trial: String,
    /// Chair.
    pub chair: String,
    /// Label.
    pub label: String,
    /// Start (s from the recording's first sample).
    pub start_s: f64,
    /// End (s).
    pub end_s: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// Exposure location.
    pub location: String,
    /// a_w (m/s²).
    pub aw_m_s2: f64,
    /// MTVV (m/s²).
    pub mtvv_m_s2: f64,
    /// VDV (m/s^1.75).
    pub vdv_m_s1_75: f64,
    /// Crest factor.
    pub crest_factor: f64,
    /// a_w² T (m²/s³).
    pub energy_m2_s3: f64,
    /// Peak abdomen–pelvis strain, where the model solves it.
    pub peak_strain: Option<f64>,
    /// ISO 2631-5 `Dz` of the segment (m/s²), on the seat rows of a record at 200 Hz or
    /// more.
    pub dz_m_s2: Option<f64>,
    /// The tags, `(name, value)`, in column order.
    pub tags: Vec<(String, String)>,
}

// The columns of the table that are not tags.
use wheelvib_exposure::segment::SEGMENT_COLUMNS as FIXED;

/// Every row of `dir`'s `segments` table (streams in (trial, chair) order, rows in table
/// order), for the streams `keep` picks.
///
/// # Errors
/// [`AnalyticsError::MissingTable`] when there is none; I/O and polars failures.
pub fn read_segments(
    dir: &Path,
    keep: impl Fn(&str, &str) -> bool,
) -> Result<Vec<SegmentRecord>, AnalyticsError> {
    let streams = read_streams(dir, "segments", keep)?;
    if streams.is_empty() {
        return Err(AnalyticsError::MissingTable {
            dir: dir.to_path_buf(),
            table: "segments",
        });
    }
    let mut out = Vec::new();
    for s in streams {
        let df = &s.frame;
        let n = df.height();
        let num = |c: &str| f64s(df, c).unwrap_or_else(|| vec![f64::NAN; n]);
        let text = |c: &str| strs(df, c).unwrap_or_else(|| vec![String::new(); n]);
        let (label, location) = (text("label"), text("location"));
        let (start, end, dur) = (num("start_s"), num("end_s"), num("duration_s"));
        let (aw, mtvv, vdv, cf, energy) = (
            num("aw_m_s2"),
            num("mtvv_m_s2"),
            num("vdv_m_s1_75"),
            num("crest_factor"),
            num("energy_m2_s3"),
        );
        let strain = opt_f64s(df, "peak_strain").unwrap_or_else(|| vec![None; n]);
        // (Older tables have no dose column.)
        let dz = opt_f64s(df, "dz_m_s2").unwrap_or_else(|| vec![None; n]);
        let tag_names: Vec<String> = df
            .get_column_names()
            .into_iter()
            .map(|c| c.to_string())
            .filter(|c| !FIXED.contains(&c.as_str()))
            .collect();
        let tag_values: Vec<Vec<String>> = tag_names.iter().map(|t| text(t)).collect();
        for i in 0..n {
            out.push(SegmentRecord {
                trial: s.trial.clone(),
                chair: s.chair.clone(),
                label: label[i].clone(),
                start_s: start[i],
                end_s: end[i],
                duration_s: dur[i],
                location: location[i].clone(),
                aw_m_s2: aw[i],
                mtvv_m_s2: mtvv[i],
                vdv_m_s1_75: vdv[i],
                crest_factor: cf[i],
                energy_m2_s3: energy[i],
                peak_strain: strain[i],
                dz_m_s2: dz[i],
                tags: tag_names
                    .iter()
                    .zip(&tag_values)
                    .map(|(t, v)| (t.clone(), v[i].clone()))
                    .collect(),
            });
        }
    }
    Ok(out)
}

impl SegmentRecord {
    /// The value of column `by` (`label` or a tag; empty when the row has no such tag).
    pub fn value_of(&self, by: &str) -> &str {
        if by == "label" {
            return &self.label;
        }
        self.tags
            .iter()
            .find(|(t, _)| t == by)
            .map_or("", |(_, v)| v.as_str())
    }
}

/// One group of [`aggregate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentGroup {
    /// The value of the `by` column (`(none)` for rows without it).
    pub group: String,
    /// Exposure location.
    pub location: String,
    /// Segments in the group.
    pub segments: usize,
    /// Recordings (trial, chair) they come from.
    pub recordings: usize,
    /// Σ duration (s).
    pub duration_s: f64,
    /// √(Σ a_w² T / Σ T) (m/s²).
    pub aw_m_s2: f64,
    /// (Σ VDV⁴)^¼ (m/s^1.75).
    pub vdv_m_s1_75: f64,
    /// The highest MTVV of its segments (m/s²).
    pub mtvv_max_m_s2: f64,
    /// The highest crest factor of its segments.
    pub crest_factor_max: f64,
    /// The highest peak strain of its segments, where known.
    pub peak_strain: Option<f64>,
    /// `(Σ Dz⁶)^{1/6}` over its segments with a dose (m/s²); `None` if none has one.
    pub dz_m_s2: Option<f64>,
}

/// The segments grouped by the value of `by` and by location (see the module docs), at
/// the locations `location` picks (`None`: every location), groups whose value is a number
/// (a distance segment's `from_m`) in numeric order first, then the others by name.
///
/// # Errors
/// [`AnalyticsError::UnknownGroup`] when `by` is neither `label` nor a tag of any row.
pub fn aggregate(
    rows: &[SegmentRecord],
    by: &str,
    location: Option<&str>,
) -> Result<Vec<SegmentGroup>, AnalyticsError> {
    if by != "label" && !rows.iter().any(|r| r.tags.iter().any(|(t, _)| t == by)) {
        let mut known: BTreeSet<&str> = BTreeSet::from(["label"]);
        known.extend(
            rows.iter()
                .flat_map(|r| r.tags.iter().map(|(t, _)| t.as_str())),
        );
        return Err(AnalyticsError::UnknownGroup {
            by: by.to_string(),
            known: known.into_iter().collect::<Vec<_>>().join(", "),
        });
    }
    #[derive(Default)]
    struct Acc {
        segments: usize,
        recordings: BTreeSet<(String, String)>,
        duration_s: f64,
        energy: f64,
        vdv4: f64,
        mtvv: f64,
        crest: f64,
        strain: Option<f64>,
        dz6: Option<f64>,
    }
    let mut groups: BTreeMap<(String, String), Acc> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| location.is_none_or(|l| l == r.location))
    {
        let v = r.value_of(by);
        let key = if v.is_empty() { "(none)" } else { v };
        let a = groups
            .entry((key.to_string(), r.location.clone()))
            .or_default();
        a.segments += 1;
        a.recordings.insert((r.trial.clone(), r.chair.clone()));
        a.duration_s += r.duration_s;
        a.energy += r.energy_m2_s3;
        a.vdv4 += r.vdv_m_s1_75.powi(4);
        a.mtvv = a.mtvv.max(r.mtvv_m_s2);
        a.crest = a.crest.max(r.crest_factor);
        if let Some(s) = r.peak_strain {
            a.strain = Some(a.strain.map_or(s, |x| x.max(s)));
        }
        if let Some(d) = r.dz_m_s2.filter(|d| d.is_finite()) {
            a.dz6 = Some(a.dz6.unwrap_or(0.0) + d.powi(6));
        }
    }
    let mut out: Vec<SegmentGroup> = groups
        .into_iter()
        .map(|((group, location), a)| SegmentGroup {
            group,
            location,
            segments: a.segments,
            recordings: a.recordings.len(),
            duration_s: a.duration_s,
            aw_m_s2: if a.duration_s > 0.0 {
                (a.energy / a.duration_s).sqrt()
            } else {
                0.0
            },
            vdv_m_s1_75: a.vdv4.powf(0.25),
            mtvv_max_m_s2: a.mtvv,
            crest_factor_max: a.crest,
            peak_strain: a.strain,
            dz_m_s2: a.dz6.map(|s| s.powf(1.0 / 6.0)),
        })
        .collect();
    // Numbers (distance segments' `from_m`) in numeric order, then the others by name.
    out.sort_by(|a, b| {
        let num = |g: &SegmentGroup| g.group.parse::<f64>().ok().filter(|v| v.is_finite());
        match (num(a), num(b)) {
            (Some(x), Some(y)) => x.total_cmp(&y),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => a.group.cmp(&b.group),
        }
        .then_with(|| a.location.cmp(&b.location))
    });
    Ok(out)
}

/// The groups as CSV (a header, then one line per group).
pub fn groups_csv(by: &str, groups: &[SegmentGroup]) -> String {
    let mut s = format!(
        "{by},location,segments,recordings,duration_s,aw_m_s2,vdv_m_s1_75,mtvv_max_m_s2,crest_factor_max,peak_strain,dz_m_s2\n"
    );
    for g in groups {
        let quoted = if g.group.contains([',', '"', '\n']) {
            format!("\"{}\"", g.group.replace('"', "\"\""))
        } else {
            g.group.clone()
        };
        s.push_str(&format!(
            "{quoted},{},{},{},{},{},{},{},{},{},{}\n",
            g.location,
            g.segments,
            g.recordings,
            g.duration_s,
            g.aw_m_s2,
            g.vdv_m_s1_75,
            g.mtvv_max_m_s2,
            g.crest_factor_max,
            g.peak_strain.map_or(String::new(), |v| v.to_string()),
            g.dz_m_s2.map_or(String::new(), |v| v.to_string())
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(label: &str, surface: &str, t: f64, aw: f64, vdv: f64) -> SegmentRecord {
        SegmentRecord {
            trial: "t".into(),
            chair: label.into(),
            label: label.into(),
            start_s: 0.0,
            end_s: t,
            duration_s: t,
            location: "seat".into(),
            aw_m_s2: aw,
            mtvv_m_s2: 2.0 * aw,
            vdv_m_s1_75: vdv,
            crest_factor: 3.0,
            energy_m2_s3: aw * aw * t,
            peak_strain: Some(aw / 10.0),
            dz_m_s2: Some(10.0 * aw),
            tags: vec![("surface".into(), surface.into())],
        }
    }

    #[test]
    fn groups_combine_energy_and_dose() {
        let rows = [
            rec("a", "grass", 10.0, 1.0, 2.0),
            rec("b", "grass", 30.0, 0.5, 3.0),
            rec("c", "", 5.0, 0.2, 1.0),
        ];
        let g = aggregate(&rows, "surface", Some("seat")).unwrap();
        assert_eq!(g.len(), 2);
        assert_eq!(g[0].group, "(none)");
        let grass = &g[1];
        assert_eq!(grass.segments, 2);
        assert_eq!(grass.recordings, 2);
        assert_eq!(grass.duration_s, 40.0);
        let aw = ((1.0 * 10.0 + 0.25 * 30.0) / 40.0f64).sqrt();
        assert!((grass.aw_m_s2 - aw).abs() < 1e-15);
        assert!((grass.vdv_m_s1_75 - (16.0f64 + 81.0).powf(0.25)).abs() < 1e-12);
        assert_eq!(grass.mtvv_max_m_s2, 2.0);
        assert_eq!(grass.peak_strain, Some(0.1));
        // Dz of 10 and 5: (10⁶ + 5⁶)^(1/6).
        let dz = (1e6f64 + 15_625.0).powf(1.0 / 6.0);
        assert!((grass.dz_m_s2.unwrap() - dz).abs() < 1e-12 * dz);
        let by_label = aggregate(&rows, "label", None).unwrap();
        assert_eq!(by_label.len(), 3);
        let e = aggregate(&rows, "speed", None).unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("label, surface"), "{e}");
        // Numbers sort as numbers.
        let mut far = rec("d", "", 1.0, 0.1, 0.1);
        far.tags = vec![("from_m".into(), "100".into())];
        let mut near = rec("e", "", 1.0, 0.1, 0.1);
        near.tags = vec![("from_m".into(), "20".into())];
        let g2 = aggregate(&[far, near], "from_m", None).unwrap();
        assert_eq!(g2[0].group, "20");
        assert_eq!(g2[1].group, "100");
        let csv = groups_csv("surface", &g);
        assert!(csv.starts_with("surface,location,"));
        assert_eq!(csv.lines().count(), 3);
    }
}
