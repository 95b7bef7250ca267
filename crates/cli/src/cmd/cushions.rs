//! `wheelvib cushions`: the same recordings through several cushion parameter sets, ranked.

use std::path::{Path, PathBuf};

use clap::Args;
use wheelvib_pipeline::config::InitialStateConfig;
use wheelvib_pipeline::cushion::{
    CushionComparison, CushionPreset, RankBy, RoadInput, StageSettings, compare_cushions,
};

use crate::cmd::common::{classify, emit, load_params};
use crate::plot::{Chart, Series, line_chart};
use wheelvib_pipeline::stage::OffsetConfig;

/// Arguments of `wheelvib cushions`.
#[derive(Args, Debug)]
#[command(
    after_help = "Each preset overrides the pelvis_seat link (and optionally seat_suspension and the seat \
mass) of the base parameters. Every recording runs through the same solver and ISO 2631-1 Wk meters as \
`wheelvib simulate` (static equilibrium start unless --at-rest). Metrics: peak |abdomen-pelvis strain|, seat \
a_w, seat VDV, seat A(8), SEAT = a_w(seat) / a_w(suspension) (ISO 10326-1 style, both Wk-weighted), and from \
the model the peak of the pelvis/seat acceleration ratio over 0.5-20 Hz and its frequency. Over several \
recordings VDV combines as (sum VDV^4)^(1/4) and a_w as the duration-weighted r.m.s.\n\n\
Ranking (--rank-by): seat (default: SEAT, ISO 10326-1), pelvis_vdv (combined pelvis VDV, what reaches the \
body through the cushion), seat_vdv, seat_aw or peak_strain; lowest first, ties by peak strain (by seat VDV for \
peak_strain), then by name. The model's seat mass is the cushion itself, so a stiff cushion calms it while the \
body shakes more: ranked by SEAT, no_cushion can come first, and a note then names the preset the pelvis VDV \
ranks first. Where SEAT is not known (--drive seat or above) the default is pelvis_vdv, with a note.\n\n\
Bundled presets (params/cushions/*.toml; all but paper_foam are stated assumptions scaled from the paper's \
foam, not measurements): paper_foam, soft_foam, firm_foam, viscoelastic_foam, air_cell, no_cushion. \
See docs/analytics.md.\n\n\
Field-trial records: with --drive MASS the recordings are accelerometer records (`<mass>_acc_m_s2` or \
`<mass>_acc_g`, as for `wheelvib simulate --drive`); each drives the model cut at MASS. With --drive seat the \
seat acceleration is the measured one (the same under every cushion; only what is above the seat depends on \
it, through pelvis_seat), so rank by pelvis_vdv or peak_strain; SEAT needs the suspension and is NaN."
)]
pub struct CushionsArgs {
    /// Recorded road excitation files (CSV or Parquet), as for `wheelvib simulate`; with
    /// `--drive`, accelerometer records.
    #[arg(required_unless_present = "list")]
    pub inputs: Vec<PathBuf>,
    /// Drive the model at this mass with its measured acceleration (`seat`, `suspension`, …),
    /// or `road` (the default).
    #[arg(long, default_value = "road")]
    pub drive: String,
    /// Acceleration records: remove each channel's mean over this rest interval `A:B` (s)
    /// instead of the record's mean.
    #[arg(long, value_name = "A:B", value_parser = crate::cmd::simulate::parse_rest)]
    pub rest_s: Option<(f64, f64)>,
    /// Acceleration records: resample onto this rate (Hz) instead of the median period.
    #[arg(long)]
    pub resample_hz: Option<f64>,
    /// A logger's file: read the recording through this recording map (TOML; docs/inputs.md,
    /// `wheelvib inspect FILE --write-map MAP` writes one).
    #[arg(long, value_name = "FILE")]
    pub map: Option<std::path::PathBuf>,
    /// Presets to compare: bundled names or preset .toml files, comma separated or repeated
    /// (default: every bundled preset).
    #[arg(long = "preset", value_delimiter = ',', value_name = "NAME|FILE")]
    pub presets: Vec<String>,
    /// Base model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Solver window in seconds (does not change any metric).
    #[arg(long, default_value_t = 1.0)]
    pub window_s: f64,
    /// Start at rest at zero instead of static equilibrium on the first road sample.
    #[arg(long)]
    pub at_rest: bool,
    /// Print the comparison as one JSON object (with per-recording metrics and the curves).
    #[arg(long)]
    pub json: bool,
    /// Write a PNG of every preset's pelvis/seat acceleration-ratio curve to this file.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// List the bundled presets with their sources and exit.
    #[arg(long)]
    pub list: bool,
    /// Ranking criterion: seat (SEAT, the default where it is known), pelvis_vdv (the
    /// default where it is not), seat_vdv, seat_aw or peak_strain; lowest first.
    #[arg(long, value_parser = parse_rank_by)]
    pub rank_by: Option<RankBy>,
}

fn parse_rank_by(s: &str) -> Result<RankBy, String> {
    RankBy::parse(s).ok_or_else(|| {
        let all: Vec<&str> = RankBy::ALL.iter().map(|r| r.as_str()).collect();
        format!("expected one of {}", all.join(", "))
    })
}

/// Whether `rank_by` varies with the cushion under `drive`: false when the drive fixes
/// its metric (the same under every cushion) or does not solve it.
fn rank_by_known(
    model: &wheelvib_model::Model,
    drive: &str,
    rank_by: RankBy,
) -> anyhow::Result<bool> {
    if drive == "road" {
        return Ok(true);
    }
    let sub = model
        .driven_at(drive)
        .map_err(|e| classify(wheelvib_pipeline::PipelineError::from(e)))?;
    let solved = |m: &str| sub.mass_names().iter().any(|n| n == m);
    Ok(match rank_by {
        RankBy::SeatVdv | RankBy::SeatAw => solved("seat"),
        RankBy::Seat => solved("seat") && (solved("suspension") || drive == "suspension"),
        RankBy::PelvisVdv => solved("pelvis"),
        RankBy::PeakStrain => sub.strain_ends().is_some(),
    })
}

/// The ranking: the one asked for, refused when the drive fixes or does not solve its
/// metric; else SEAT where it is known and the pelvis VDV where it is not (with a note).
fn choose_rank_by(
    model: &wheelvib_model::Model,
    drive: &str,
    asked: Option<RankBy>,
) -> anyhow::Result<RankBy> {
    match asked {
        Some(r) if rank_by_known(model, drive, r)? => Ok(r),
        Some(r) => Err(crate::exit::bad_input(format!(
            "--rank-by {}: with --drive {drive} that metric is the measured signal (the same for every \
             cushion) or is not solved; rank by one of the masses above {drive} (pelvis_vdv, peak_strain)",
            r.as_str()
        ))),
        None if rank_by_known(model, drive, RankBy::Seat)? => Ok(RankBy::Seat),
        None => {
            eprintln!(
                "note: with --drive {drive} SEAT is not known (it needs the seat and the frame \
                 below it solved): ranked by pelvis VDV instead"
            );
            Ok(RankBy::PelvisVdv)
        }
    }
}

/// A note when SEAT's best preset is not the one the pelvis VDV ranks first.
fn seat_note(c: &CushionComparison) -> Option<String> {
    if c.rank_by != RankBy::Seat {
        return None;
    }
    let first = c.results.first()?;
    let by_body = c.results.iter().min_by(|a, b| {
        a.combined
            .pelvis_vdv_m_s1_75
            .total_cmp(&b.combined.pelvis_vdv_m_s1_75)
            .then(a.preset.name.cmp(&b.preset.name))
    })?;
    (by_body.preset.name != first.preset.name).then(|| {
        format!(
            "note: ranked by SEAT, the model's seat mass (the cushion itself) over the frame; by \
             pelvis VDV, what reaches the body, {} comes first ({:.4} against {:.4} m/s^1.75 for {}): \
             --rank-by pelvis_vdv",
            by_body.preset.name,
            by_body.combined.pelvis_vdv_m_s1_75,
            first.combined.pelvis_vdv_m_s1_75,
            first.preset.name
        )
    })
}

/// Runs `wheelvib cushions`.
pub fn run(a: CushionsArgs) -> anyhow::Result<()> {
    if a.list {
        let mut out = String::new();
        for p in CushionPreset::bundled().map_err(anyhow::Error::new)? {
            outln!(
                out,
                "{:<18} {}\n{:<18} source: {}",
                p.name,
                p.description,
                "",
                p.source
            );
        }
        return emit(&out);
    }
    wheelvib_solver::check_window_s(a.window_s)
        .map_err(|e| crate::exit::bad_input(format!("--window-s: {e}")))?;
    let base = load_params(a.params.as_deref())?;
    let presets: Vec<CushionPreset> = if a.presets.is_empty() {
        CushionPreset::bundled().map_err(anyhow::Error::new)?
    } else {
        a.presets
            .iter()
            .map(|p| CushionPreset::resolve(p))
            .collect::<Result<_, _>>()
            .map_err(classify)?
    };
    let mut names: Vec<&str> = presets.iter().map(|p| p.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(crate::exit::bad_input(format!(
            "preset {:?} is given twice",
            w[0]
        )));
    }
    if a.drive == "road" && (a.rest_s.is_some() || a.resample_hz.is_some()) {
        return Err(crate::exit::bad_input(
            "--rest-s and --resample-hz apply to acceleration records: add --drive MASS",
        ));
    }
    let base_model = base
        .build()
        .map_err(|e| classify(wheelvib_pipeline::PipelineError::from(e)))?;
    let rank_by = choose_rank_by(&base_model, &a.drive, a.rank_by)?;
    let offset = match a.rest_s {
        Some((from_s, to_s)) => OffsetConfig::Rest { from_s, to_s },
        None => OffsetConfig::RecordMean,
    };
    let map = if a.drive == "road" {
        None
    } else {
        wheelvib_pipeline::load_map(a.map.as_deref()).map_err(classify)?
    };
    let mut roads = Vec::with_capacity(a.inputs.len());
    for path in &a.inputs {
        if a.drive == "road" {
            roads.push(RoadInput::load_road(path, &base).map_err(classify)?);
            continue;
        }
        let input = wheelvib_pipeline::InputOptions {
            resample_hz: a.resample_hz,
            map: map.clone(),
            events: None,
        };
        let (road, gaps) =
            RoadInput::load_acceleration(path, &base_model, &a.drive, &offset, input)
                .map_err(classify)?;
        if gaps > 0 {
            eprintln!(
                "note: {}: {gaps} gap(s) in the record; the solver continues across each from its last state",
                path.display()
            );
        }
        roads.push(road);
    }
    let settings = StageSettings {
        window_s: a.window_s,
        initial_state: if a.at_rest {
            InitialStateConfig::Rest
        } else {
            InitialStateConfig::Equilibrium
        },
    };
    let cmp = compare_cushions(&base, &presets, &roads, &settings, rank_by).map_err(classify)?;
    if let Some(note) = seat_note(&cmp) {
        eprintln!("{note}");
    }
    if let Some(path) = &a.plot {
        plot(&cmp, path)?;
        eprintln!("chart: {}", path.display());
    }
    if a.json {
        emit(&(serde_json::to_string_pretty(&cmp)? + "\n"))
    } else {
        emit(&table(&cmp))
    }
}

fn table(c: &CushionComparison) -> String {
    let mut out = String::new();
    outln!(
        out,
        "Cushions ranked by {} over {} recording(s): {}",
        c.criterion,
        c.recordings.len(),
        c.recordings.join(", ")
    );
    outln!(out);
    outln!(
        out,
        "{:>4} {:<18} {:>11} {:>12} {:>12} {:>12} {:>7} {:>11} {:>9} {:>9}",
        "rank",
        "preset",
        "peak strain",
        "seat aw",
        "seat VDV",
        "seat A(8)",
        "SEAT",
        "pelvis VDV",
        "f_res Hz",
        "peak P/S"
    );
    outln!(
        out,
        "{:>4} {:<18} {:>11} {:>12} {:>12} {:>12} {:>7} {:>11} {:>9} {:>9}",
        "",
        "",
        "[-]",
        "[m/s^2]",
        "[m/s^1.75]",
        "[m/s^2]",
        "[-]",
        "[m/s^1.75]",
        "",
        "[-]"
    );
    for r in &c.results {
        let m = &r.combined;
        outln!(
            out,
            "{:>4} {:<18} {:>11.5} {:>12.5} {:>12.5} {:>12.6} {:>7.3} {:>11.5} {:>9.3} {:>9.3}",
            r.rank,
            r.preset.name,
            m.peak_strain,
            m.seat_aw_m_s2,
            m.seat_vdv_m_s1_75,
            m.seat_a8_m_s2,
            m.seat_ratio,
            m.pelvis_vdv_m_s1_75,
            r.transmissibility.peak_hz,
            r.transmissibility.peak_ratio
        );
    }
    outln!(out);
    outln!(
        out,
        "SEAT = a_w(seat) / a_w(suspension), Wk; f_res and peak P/S: maximum of |a_pelvis / a_seat| over 0.5-20 Hz."
    );
    for r in &c.results {
        outln!(out, "  {:<18} {}", r.preset.name, r.preset.source);
    }
    out
}

fn plot(c: &CushionComparison, path: &Path) -> anyhow::Result<()> {
    let series = c
        .results
        .iter()
        .map(|r| Series {
            label: format!("#{} {}", r.rank, r.preset.name),
            points: r
                .transmissibility
                .freq_hz
                .iter()
                .copied()
                .zip(r.transmissibility.ratio.iter().copied())
                .collect(),
            dashed: false,
        })
        .collect();
    line_chart(
        path,
        &Chart {
            title: "Pelvis/seat acceleration ratio per cushion",
            x_label: "frequency [Hz]",
            y_label: "|a_pelvis / a_seat| [-]",
            series,
            hlines: Vec::new(),
        },
    )
}
