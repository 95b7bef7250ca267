//! Reading the hive tables for the report: lazy scans of `exposure`, `windows` and
//! `alarms`, aggregated per (trial, chair), and each record's start time from the Parquet
//! key-value metadata.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use polars::prelude::*;

use crate::{AnalyticsError, Date};

fn pl(table: &'static str) -> impl Fn(PolarsError) -> AnalyticsError {
    move |error| AnalyticsError::Polars { table, error }
}

/// True when `dir` holds at least one `*.parquet` file at any depth (hidden files skipped).
fn has_parquet(dir: &Path) -> Result<bool, AnalyticsError> {
    if !dir.is_dir() {
        return Ok(false);
    }
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let rd = std::fs::read_dir(&d).map_err(|error| AnalyticsError::Io {
            path: d.clone(),
            error,
        })?;
        for e in rd {
            let e = e.map_err(|error| AnalyticsError::Io {
                path: d.clone(),
                error,
            })?;
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else if name.ends_with(".parquet") {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

/// A lazy hive scan of one table, or `None` when the table has no files.
fn scan(dir: &Path, table: &'static str) -> Result<Option<LazyFrame>, AnalyticsError> {
    let root = dir.join(table);
    if !has_parquet(&root)? {
        return Ok(None);
    }
    let hive_schema: SchemaRef = Arc::new(Schema::from_iter([
        Field::new("trial".into(), DataType::String),
        Field::new("chair".into(), DataType::String),
    ]));
    // The `exposure` table of a band-limited run (an acceleration record below 250 Hz) has
    // a `band_limit_hz` column that full-band runs do not write: its files are scanned with
    // that table's whole schema, a column a file lacks read as null.
    let exposure = table == "exposure";
    let args = ScanArgsParquet {
        hive_options: HiveOptions {
            enabled: Some(true),
            hive_start_idx: 0,
            schema: Some(hive_schema),
            try_parse_dates: false,
        },
        schema: exposure.then(exposure_schema),
        allow_missing_columns: exposure,
        ..ScanArgsParquet::default()
    };
    let glob = format!("{}/**/*.parquet", root.display());
    LazyFrame::scan_parquet(PlRefPath::new(glob.as_str()), args)
        .map(Some)
        .map_err(pl(table))
}

/// Every column an `exposure` part can hold (`band_limit_hz` only in band-limited runs;
/// parts written before the triaxial and seat columns existed lack those, read as null).
/// A column the sink writes must be listed here: polars refuses a file with a column
/// outside the given schema (test `tests/it/analytics.rs`).
fn exposure_schema() -> SchemaRef {
    let f64_col = |n: &str| Field::new(n.into(), DataType::Float64);
    Arc::new(Schema::from_iter([
        Field::new("location".into(), DataType::String),
        f64_col("duration_s"),
        f64_col("aw_m_s2"),
        f64_col("mtvv_m_s2"),
        f64_col("vdv_m_s1_75"),
        f64_col("crest_factor"),
        f64_col("a8_m_s2"),
        Field::new("source".into(), DataType::String),
        f64_col("aw_x_m_s2"),
        f64_col("aw_y_m_s2"),
        f64_col("aw_z_m_s2"),
        f64_col("mtvv_x_m_s2"),
        f64_col("mtvv_y_m_s2"),
        f64_col("mtvv_z_m_s2"),
        f64_col("vdv_x_m_s1_75"),
        f64_col("vdv_y_m_s1_75"),
        f64_col("vdv_z_m_s1_75"),
        f64_col("crest_factor_x"),
        f64_col("crest_factor_y"),
        f64_col("crest_factor_z"),
        f64_col("av_m_s2"),
        f64_col("vdv_total_m_s1_75"),
        Field::new("a8_basis_axis".into(), DataType::String),
        Field::new("vdv_required".into(), DataType::Boolean),
        f64_col("msdv_m_s1_5"),
        f64_col("seat_pct"),
        f64_col("dz_m_s2"),
        f64_col("dzd_m_s2"),
        f64_col("sd_mpa"),
        f64_col("r_factor"),
        f64_col("p_injury"),
        Field::new("iso2631_5_applies".into(), DataType::Boolean),
        f64_col("band_limit_hz"),
    ]))
}

fn strs(df: &DataFrame, name: &str, table: &'static str) -> Result<Vec<String>, AnalyticsError> {
    let c = df
        .column(name)
        .map_err(pl(table))?
        .str()
        .map_err(pl(table))?;
    Ok((0..c.len())
        .map(|i| c.get(i).unwrap_or_default().to_string())
        .collect())
}

fn f64s(df: &DataFrame, name: &str, table: &'static str) -> Result<Vec<f64>, AnalyticsError> {
    let s = df
        .column(name)
        .map_err(pl(table))?
        .cast(&DataType::Float64)
        .map_err(pl(table))?;
    let c = s.f64().map_err(pl(table))?;
    Ok((0..c.len()).map(|i| c.get(i).unwrap_or(f64::NAN)).collect())
}

pub(super) type Key = (String, String);

pub(super) struct ExpAgg {
    pub(super) records: u64,
    pub(super) duration_s: f64,
    pub(super) a8_sq: f64,
    pub(super) vdv_4: f64,
}

pub(super) fn read_exposure(
    dir: &Path,
    location: &str,
) -> Result<BTreeMap<Key, ExpAgg>, AnalyticsError> {
    const T: &str = "exposure";
    let Some(lf) = scan(dir, T)? else {
        // Say so when the other tables tell that `exposure` was left out on purpose.
        for other in ["windows", "alarms", "response"] {
            let mut files = Vec::new();
            parts_below(&dir.join(other), &mut files, 3);
            if let Some(tables) = files
                .first()
                .map(|f| kv_metadata(f, "wheelvib.tables", other))
                .transpose()?
                .flatten()
            {
                return Err(AnalyticsError::ExposureNotWritten {
                    dir: dir.to_path_buf(),
                    tables,
                });
            }
        }
        return Err(AnalyticsError::MissingTable {
            dir: dir.to_path_buf(),
            table: T,
        });
    };
    let a8 = col("a8_m_s2");
    let vdv = col("vdv_m_s1_75");
    let df = lf
        .clone()
        .filter(col("location").eq(lit(location)))
        .group_by([col("trial"), col("chair")])
        .agg([
            len().cast(DataType::Float64).alias("records"),
            col("duration_s").sum().alias("duration_s"),
            (a8.clone() * a8).sum().alias("a8_sq"),
            (vdv.clone() * vdv.clone() * vdv.clone() * vdv)
                .sum()
                .alias("vdv_4"),
        ])
        .collect()
        .map_err(pl(T))?;
    if df.height() == 0 {
        let locs = lf
            .select([col("location")])
            .unique(None, UniqueKeepStrategy::Any)
            .collect()
            .map_err(pl(T))?;
        let mut present = strs(&locs, "location", T)?;
        present.sort();
        return Err(AnalyticsError::NoLocation {
            location: location.to_string(),
            present: present.join(", "),
        });
    }
    let (trial, chair) = (strs(&df, "trial", T)?, strs(&df, "chair", T)?);
    let (records, dur) = (f64s(&df, "records", T)?, f64s(&df, "duration_s", T)?);
    let (a8_sq, vdv_4) = (f64s(&df, "a8_sq", T)?, f64s(&df, "vdv_4", T)?);
    let mut out = BTreeMap::new();
    for i in 0..df.height() {
        out.insert(
            (trial[i].clone(), chair[i].clone()),
            ExpAgg {
                records: records[i] as u64,
                duration_s: dur[i],
                a8_sq: a8_sq[i],
                vdv_4: vdv_4[i],
            },
        );
    }
    Ok(out)
}

pub(super) struct WinAgg {
    pub(super) peak_strain: f64,
    pub(super) end_s: f64,
}

pub(super) fn read_windows(dir: &Path) -> Result<Option<BTreeMap<Key, WinAgg>>, AnalyticsError> {
    const T: &str = "windows";
    let Some(lf) = scan(dir, T)? else {
        return Ok(None);
    };
    let df = lf
        .group_by([col("trial"), col("chair")])
        .agg([
            col("abdomen_pelvis_peak_strain").max().alias("peak_strain"),
            col("t_end_s").max().alias("end_s"),
        ])
        .collect()
        .map_err(pl(T))?;
    let (trial, chair) = (strs(&df, "trial", T)?, strs(&df, "chair", T)?);
    let (peak, end) = (f64s(&df, "peak_strain", T)?, f64s(&df, "end_s", T)?);
    Ok(Some(
        (0..df.height())
            .map(|i| {
                (
                    (trial[i].clone(), chair[i].clone()),
                    WinAgg {
                        peak_strain: peak[i],
                        end_s: end[i],
                    },
                )
            })
            .collect(),
    ))
}

#[derive(Default)]
pub(super) struct AlarmAgg {
    pub(super) counts: BTreeMap<String, u64>,
    /// First raise at the report location: (kind, level) → t_s.
    pub(super) first: BTreeMap<(String, String), f64>,
}

pub(super) fn read_alarms(
    dir: &Path,
    location: &str,
) -> Result<Option<BTreeMap<Key, AlarmAgg>>, AnalyticsError> {
    const T: &str = "alarms";
    let Some(lf) = scan(dir, T)? else {
        return Ok(None);
    };
    // The table has no location column: exposure alarms name it as the message prefix
    // `<location>: `. "starts with P" is tested as the byte range P <= message < P' (P with its
    // last byte, the space, raised to `!`), so one scan aggregates everything in polars.
    let (lo, hi) = (format!("{location}: "), format!("{location}:!"));
    let at_loc = col("message")
        .gt_eq(lit(lo))
        .and(col("message").lt(lit(hi)));
    let agg = lf
        .with_column(at_loc.alias("at_location"))
        .group_by([
            col("trial"),
            col("chair"),
            col("kind"),
            col("level"),
            col("at_location"),
        ])
        .agg([
            len().cast(DataType::Float64).alias("n"),
            col("t_s").min().alias("first_t_s"),
        ])
        .collect()
        .map_err(pl(T))?;
    let (trial, chair) = (strs(&agg, "trial", T)?, strs(&agg, "chair", T)?);
    let (kind, level) = (strs(&agg, "kind", T)?, strs(&agg, "level", T)?);
    let (n, first) = (f64s(&agg, "n", T)?, f64s(&agg, "first_t_s", T)?);
    let here = agg
        .column("at_location")
        .map_err(pl(T))?
        .bool()
        .map_err(pl(T))?;
    let mut out: BTreeMap<Key, AlarmAgg> = BTreeMap::new();
    for i in 0..agg.height() {
        let e = out.entry((trial[i].clone(), chair[i].clone())).or_default();
        *e.counts
            .entry(format!("{}.{}", kind[i], level[i]))
            .or_default() += n[i] as u64;
        if here.get(i) == Some(true) && (kind[i] == "vdv" || kind[i] == "a8") {
            let t = e
                .first
                .entry((kind[i].clone(), level[i].clone()))
                .or_insert(f64::INFINITY);
            *t = t.min(first[i]);
        }
    }
    Ok(Some(out))
}

/// Finished parts (`*.parquet`, hidden files skipped) `depth` folder levels below `dir`,
/// sorted (`depth` 2 from a table folder: `trial=*/chair=*/part-*`).
fn parts_below(dir: &Path, out: &mut Vec<PathBuf>, depth: usize) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !n.to_string_lossy().starts_with('.'))
        })
        .collect();
    entries.sort();
    for p in entries {
        if depth > 1 {
            parts_below(&p, out, depth - 1);
        } else if p.extension().is_some_and(|e| e == "parquet") {
            out.push(p);
        }
    }
}

/// One key-value metadata entry of a Parquet file.
fn kv_metadata(
    file: &Path,
    key: &str,
    table: &'static str,
) -> Result<Option<String>, AnalyticsError> {
    let f = File::open(file).map_err(|error| AnalyticsError::Io {
        path: file.to_path_buf(),
        error,
    })?;
    let mut reader = ParquetReader::new(f);
    let meta = reader.get_metadata().map_err(pl(table))?;
    Ok(meta
        .key_value_metadata
        .as_ref()
        .and_then(|kv| kv.iter().find(|k| k.key == key))
        .and_then(|k| k.value.clone()))
}

/// `wheelvib.start_utc` of the stream's first `exposure` part, or else of the first
/// `exposure` part of `trial` (any chair) that has it; `None` when no part has it.
pub(super) fn start_from_metadata(
    dir: &Path,
    trial: &str,
    chair: &str,
) -> Result<Option<Date>, AnalyticsError> {
    let tdir = dir.join("exposure").join(format!("trial={trial}"));
    let mut own = Vec::new();
    parts_below(&tdir.join(format!("chair={chair}")), &mut own, 1);
    let mut all = Vec::new();
    parts_below(&tdir, &mut all, 2);
    for f in own.iter().take(1).chain(all.iter()) {
        if let Some(v) = kv_metadata(f, "wheelvib.start_utc", "exposure")? {
            return Date::parse(&v, &format!("{}: wheelvib.start_utc", f.display())).map(Some);
        }
    }
    Ok(None)
}
