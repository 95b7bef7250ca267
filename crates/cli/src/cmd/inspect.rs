//! `wheelvib inspect FILE...`: what a recording is, read without solving it (dialect,
//! column roles, sampling, gravity and tilt, data-quality findings), and the map that
//! reads it.

use std::path::PathBuf;

use clap::Args;
use wheelvib_ingest::inspect::{InspectOptions, Inspection, inspect};

use crate::cmd::common::{classify, emit, load_params};
use crate::exit::bad_input;

/// Arguments of `wheelvib inspect`.
#[derive(Args, Debug)]
#[command(
    after_help = "Reads each file completely (constant memory) and reports:\n\
  - the CSV dialect detected (delimiter, decimal mark, encoding, skipped lines, comment prefix, units row);\n\
  - every column's guessed role (time and its unit, acceleration axis and unit, gyro, GPS, other) with the reason;\n\
  - the sampling: median rate, jitter, shortest and longest step, gaps, rows repeating the previous row, and the rate the sensor really delivered;\n\
  - for each three-axis sensor: its gravity vector, magnitude and tilt;\n\
  - data-quality findings: possible_aliasing, repeated_samples, clipping, gravity_missing, wrong_axis.\n\n\
Without --map the roles are guessed from the header, a units row and the values; --write-map \
writes the map that guess makes (a map that runs as it is with `simulate --map`; check it). \
A file already in the `t_s` + `<mass>_acc_m_s2` layout needs no map. Nothing is solved and \
nothing but the map is written. Exit 2 on a file or map that cannot be read. See \
docs/inputs.md (Recording maps)."
)]
pub struct InspectArgs {
    /// Recordings (CSV and other delimited text; Parquet in the t_s/<mass>_acc_* layout).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Read the files through this recording map instead of guessing one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Write the map that reads the file (one file only; an existing file is not overwritten).
    #[arg(long, value_name = "MAP.toml")]
    pub write_map: Option<PathBuf>,
    /// Put the file's single accelerometer on this mass in the map guessed (default: seat).
    #[arg(long, value_name = "MASS")]
    pub mount: Option<String>,
    /// A file without a time column: the logger's sampling rate (Hz).
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Take gravity (and tilt) over this rest interval A:B (s) instead of the whole record.
    #[arg(long, value_name = "A:B", value_parser = crate::cmd::simulate::parse_rest)]
    pub rest_s: Option<(f64, f64)>,
    /// Model parameter file (TOML) whose masses the map's sensors are checked against.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Print one JSON object per file (an array for several) instead of the report.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wheelvib inspect`.
pub fn run(a: InspectArgs) -> anyhow::Result<()> {
    if a.write_map.is_some() && a.files.len() != 1 {
        return Err(bad_input("--write-map takes one input file"));
    }
    let params = load_params(a.params.as_deref())?;
    let masses: Vec<String> = params.mass.iter().map(|m| m.name.clone()).collect();
    let map = wheelvib_pipeline::load_map(a.map.as_deref()).map_err(classify)?;
    if let Some(m) = &a.mount
        && !masses.contains(m)
    {
        return Err(bad_input(format!(
            "--mount {m}: not a mass of the model (its masses are {})",
            masses.join(", ")
        )));
    }
    let opts = InspectOptions {
        map,
        mount: a.mount.clone(),
        masses,
        rate_hz: a.rate_hz,
        rest_s: a.rest_s,
    };
    let mut all = Vec::with_capacity(a.files.len());
    for f in &a.files {
        let i = inspect(f, &opts).map_err(classify)?;
        all.push(i);
    }
    if let (Some(out), Some(i)) = (&a.write_map, all.first()) {
        wheelvib_ingest::inspect::refuse_overwrite(out).map_err(bad_input)?;
        let text = i.map_toml.clone().ok_or_else(|| {
            bad_input(format!(
                "{}: already in the t_s + <mass>_acc_* layout, no map needed",
                i.file.display()
            ))
        })?;
        wheelvib_fsio::write_atomic(out, ".map", |f| {
            use std::io::Write;
            f.write_all(text.as_bytes())
        })
        .map_err(|e| match e {
            wheelvib_fsio::WriteError::Write(e) => anyhow::anyhow!("{}: {e}", out.display()),
            wheelvib_fsio::WriteError::Commit(e) => anyhow::anyhow!("{e}"),
        })?;
    }
    if a.json {
        let v = if all.len() == 1 {
            serde_json::to_string_pretty(&all[0])?
        } else {
            serde_json::to_string_pretty(&all)?
        };
        return emit(&format!("{v}\n"));
    }
    let mut o = String::new();
    for i in &all {
        report(&mut o, i);
    }
    if let Some(out) = &a.write_map {
        outln!(
            o,
            "wrote {} (run it: wheelvib simulate {} --map {} --drive MASS --out DIR)",
            out.display(),
            a.files[0].display(),
            out.display()
        );
    }
    emit(&o)
}

fn report(o: &mut String, i: &Inspection) {
    outln!(o, "{}", i.file.display());
    outln!(
        o,
        "  layout: {}",
        match (i.layout.as_str(), i.map_given) {
            ("canonical", _) => "t_s + <mass>_acc_* columns (no map needed)",
            (_, true) => "read through the map given",
            _ => "a logger's own layout: read through the map guessed below",
        }
    );
    if let Some(d) = &i.dialect {
        outln!(
            o,
            "  dialect: delimiter {:?}, decimal {:?}, {}, {} line(s) skipped{}{}{}{}",
            d.delimiter,
            d.decimal,
            d.encoding,
            d.skip_lines,
            d.comment
                .as_ref()
                .map(|c| format!(", comments {c:?}"))
                .unwrap_or_default(),
            if d.header { "" } else { ", no header row" },
            if d.units_row { ", units row" } else { "" },
            if d.trailing_delimiter {
                ", trailing delimiter"
            } else {
                ""
            }
        );
        for r in &d.reasons {
            outln!(o, "    - {r}");
        }
    }
    if !i.columns.is_empty() {
        outln!(o, "  columns:");
        for c in &i.columns {
            let what = match (&c.axis, &c.unit) {
                (Some(a), Some(u)) => format!("{} {a} [{u}]", c.role),
                (Some(a), None) => format!("{} {a}", c.role),
                (None, Some(u)) => format!("{} [{u}]", c.role),
                (None, None) => c.role.clone(),
            };
            outln!(
                o,
                "    {:<28} {:<22} {}",
                format!("{:?}", c.name),
                what,
                c.reason
            );
        }
    }
    let s = &i.sampling;
    outln!(
        o,
        "  sampling: {} rows over {:.3} s; median {:.3} Hz, jitter {:.3} ms r.m.s., steps {:.3}–{:.3} ms, {} gap(s)",
        s.rows,
        s.duration_s,
        s.median_rate_hz,
        1e3 * s.jitter_rms_s,
        1e3 * s.min_step_s,
        1e3 * s.max_step_s,
        s.gaps
    );
    outln!(
        o,
        "  repeated rows: {:.2} % (effective rate {:.3} Hz){}",
        100.0 * s.repeated_row_share,
        s.effective_rate_hz,
        if s.duplicate_times > 0 {
            format!(
                "; {} row(s) repeating the previous time dropped",
                s.duplicate_times
            )
        } else {
            String::new()
        }
    );
    if let Some(t) = &s.start_utc {
        outln!(o, "  start: {t}");
    }
    for g in &i.sensors {
        match (g.gravity_m_s2, g.gravity_g) {
            (Some(v), Some(mag)) => outln!(
                o,
                "  sensor {} on {} ({}): gravity [{:.4}, {:.4}, {:.4}] m/s² = {:.4} g, tilt {:.2}°{}",
                g.name,
                g.mass,
                g.orientation,
                v[0],
                v[1],
                v[2],
                mag,
                g.tilt_deg.unwrap_or(f64::NAN),
                g.nearest_up
                    .as_ref()
                    .map(|(a, d)| format!(", nearest up axis {a} ({d:.2}° away)"))
                    .unwrap_or_default()
            ),
            _ => outln!(o, "  sensor {} on {} ({})", g.name, g.mass, g.orientation),
        }
    }
    if i.findings.is_empty() {
        outln!(o, "  findings: none");
    } else {
        outln!(o, "  findings:");
        for f in &i.findings {
            outln!(o, "    {}: {}", f.kind, f.message);
        }
    }
    for n in &i.notes {
        outln!(o, "  note: {n}");
    }
    if let (Some(m), false) = (&i.map_toml, i.map_given) {
        outln!(o, "  map (--write-map MAP.toml writes it):");
        for l in m.lines() {
            outln!(o, "    {l}");
        }
    }
    outln!(o);
}
