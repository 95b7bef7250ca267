//! `wheelvib synth`: synthetic recordings (how `datasets/` was made): road excitations, and a
//! field-style accelerometer record made by a full road-driven run of the model.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use wheelvib_ingest::{IngestError, write_columns, write_recording};
use wheelvib_synth::field::{FieldParams, synthesize_field};
use wheelvib_synth::{RoadClass, SynthKind, SynthParams, synthesize};

use crate::cmd::common::load_params;
use crate::exit::bad_input;

/// What to synthesise.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The paper's case: 5 mm, 2 Hz sine on both tyres (`front_m`, `rear_m`).
    Sine,
    /// 0.5–11 Hz chirp, 5 mm, on both tyres (logarithmic unless `--linear`).
    Sweep,
    /// Rolling off a 5 cm curb (`road_m` + `speed_m_s`).
    Curb,
    /// A 2 cm door threshold bump (`road_m` + `speed_m_s`).
    Threshold,
    /// ISO 8608 random road of `--class` A, B or C at 1 m/s (`road_m` + `speed_m_s`).
    Iso8608,
    /// Pavement with regularly spaced cracks (`road_m` + `speed_m_s`).
    Cracks,
    /// Field-style accelerometer record (`t_s`, `seat_acc_g`, `pelvis_acc_g`): the model
    /// (`--params`) driven over an ISO 8608 road of `--class` (default C), read as a seat pad
    /// and a pelvis sensor would: in g with gravity, a bias, noise, jittered time stamps.
    Field,
    /// A short ride: door threshold at 2 m, rough pavement 4–12 m, curb drop at 14 m
    /// (`--amplitude-m`, default 0.15) (`road_m` + `speed_m_s`; `--seed` sets the roughness).
    Route,
    /// A logger's own layout (`--layout`), written from a known seat signal (a vertical
    /// multi-sine around 1 g, small horizontal sines, the layout's mount and tilt): the
    /// fixtures of the recording-map tests; `--map-out` writes the map that reads it.
    Logger,
}

/// A logger's layout (`synth logger --layout`).
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutArg {
    /// Frame IMU CSV, units in the header, time in s under an "in ms" header, tilted 12°.
    FrameImu,
    /// Phone app: `;`, decimal commas, trailing `;`, time of day, tilted 5°.
    PhoneApp,
    /// Logger with Unix epoch ms, values in g.
    EpochMs,
    /// Headerless fixed-rate text file, one vertical column (m/s²).
    HeadlessFixedRate,
    /// Gravity removed by the app ("linear acceleration").
    GravityRemoved,
    /// Latin-1, `#` metadata, a units row, date-times, mg.
    DatetimeLatin1,
    /// Per-sample millisecond deltas, vertical in g.
    DeltaMs,
}

/// ISO 8608 road class.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Gd(n0) = 16e-6 m³.
    #[value(name = "A", alias = "a")]
    A,
    /// Gd(n0) = 64e-6 m³.
    #[value(name = "B", alias = "b")]
    B,
    /// Gd(n0) = 256e-6 m³.
    #[value(name = "C", alias = "c")]
    C,
}

/// Arguments of `wheelvib synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Kind of excitation.
    #[arg(value_enum)]
    pub kind: Kind,
    /// Output file: `.csv` or `.parquet` (written whole or not at all).
    #[arg(long)]
    pub out: PathBuf,
    /// Duration (s) [default: sine 10, sweep 30, curb 5, threshold 5, iso8608 30, cracks 15,
    /// route 20].
    #[arg(long, allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// Sampling rate (Hz) [default: 1000].
    #[arg(long, allow_negative_numbers = true)]
    pub fs_hz: Option<f64>,
    /// Random seed (iso8608, field).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Travel speed (m/s) for the `road_m` kinds [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    pub speed_m_s: Option<f64>,
    /// Amplitude / curb drop / bump height / crack depth / the route's curb drop (m)
    /// [default: 0.005, 0.005, 0.05, 0.02, -, 0.005, 0.15].
    #[arg(long, allow_negative_numbers = true)]
    pub amplitude_m: Option<f64>,
    /// Sine frequency (Hz) [default: 2].
    #[arg(long, allow_negative_numbers = true)]
    pub freq_hz: Option<f64>,
    /// Sweep start frequency (Hz) [default: 0.5].
    #[arg(long, allow_negative_numbers = true)]
    pub f_start_hz: Option<f64>,
    /// Sweep end frequency (Hz) [default: 11].
    #[arg(long, allow_negative_numbers = true)]
    pub f_end_hz: Option<f64>,
    /// Linear instead of logarithmic sweep.
    #[arg(long)]
    pub linear: bool,
    /// ISO 8608 class [default: B for iso8608, C for field].
    #[arg(long, value_enum)]
    pub class: Option<Class>,
    /// Time at which the curb, threshold or first crack is met (s) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    pub at_s: Option<f64>,
    /// Threshold bump length or crack width (m) [default: 0.10 / 0.02].
    #[arg(long, allow_negative_numbers = true)]
    pub width_m: Option<f64>,
    /// Crack spacing (m) [default: 1.5].
    #[arg(long, allow_negative_numbers = true)]
    pub spacing_m: Option<f64>,
    /// field: model parameters of the synthetic subject [default: the paper's].
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// field: each time stamp is late by a uniform random 0..J s [default: 0.1 period].
    #[arg(long, value_name = "J")]
    pub jitter_s: Option<f64>,
    /// field: sensor noise, r.m.s. (g) [default: 0.002].
    #[arg(long)]
    pub noise_g: Option<f64>,
    /// field: seat pad bias (g) [default: 0.012].
    #[arg(long, allow_negative_numbers = true)]
    pub seat_bias_g: Option<f64>,
    /// field: pelvis sensor bias (g) [default: -0.008].
    #[arg(long, allow_negative_numbers = true)]
    pub pelvis_bias_g: Option<f64>,
    /// field: add a synthetic GPS track (`lat_deg`, `lon_deg`: one fix a second along an
    /// arc at the travel speed, held on the rows between); such a file's positions reach
    /// the outputs, the dashboard's map and `exposure --geojson`.
    #[arg(long)]
    pub gps: bool,
    /// logger: the layout to write.
    #[arg(long, value_enum, required_if_eq("kind", "logger"))]
    pub layout: Option<LayoutArg>,
    /// logger: also write the recording map that reads the file.
    #[arg(long, value_name = "MAP.toml")]
    pub map_out: Option<PathBuf>,
}

/// Runs `wheelvib synth`.
pub fn run(args: SynthArgs) -> anyhow::Result<()> {
    let class = |c: Class| match c {
        Class::A => RoadClass::A,
        Class::B => RoadClass::B,
        Class::C => RoadClass::C,
    };
    if args.kind == Kind::Field {
        return run_field(&args, class(args.class.unwrap_or(Class::C)));
    }
    if args.kind == Kind::Logger {
        return run_logger(&args);
    }
    let kind = match args.kind {
        Kind::Sine => SynthKind::Sine,
        Kind::Sweep => SynthKind::Sweep {
            linear: args.linear,
        },
        Kind::Curb => SynthKind::Curb,
        Kind::Threshold => SynthKind::Threshold,
        Kind::Iso8608 => SynthKind::Iso8608(class(args.class.unwrap_or(Class::B))),
        Kind::Cracks => SynthKind::Cracks,
        Kind::Field | Kind::Logger => {
            return Err(bad_input(
                "field and logger are made by their own functions",
            ));
        }
        Kind::Route => SynthKind::Route,
    };
    let params = SynthParams {
        duration_s: args.duration_s,
        fs_hz: args.fs_hz,
        seed: args.seed,
        speed_m_s: args.speed_m_s,
        amplitude_m: args.amplitude_m,
        freq_hz: args.freq_hz,
        f_start_hz: args.f_start_hz,
        f_end_hz: args.f_end_hz,
        feature_at_s: args.at_s,
        feature_width_m: args.width_m,
        crack_spacing_m: args.spacing_m,
    };
    let chunk = synthesize(kind, &params).map_err(bad_input)?;
    write_recording(&args.out, &chunk).map_err(|e| match e {
        IngestError::UnsupportedFormat { .. } => bad_input(e),
        other => anyhow::Error::new(other),
    })?;
    let cols = match &chunk.road {
        wheelvib_wire::Road::FrontRear { .. } => "t_s, front_m, rear_m",
        wheelvib_wire::Road::RoadSpeed { .. } => "t_s, road_m, speed_m_s",
        wheelvib_wire::Road::Acceleration { .. } => "t_s, <mass>_acc_m_s2",
    };
    let p = params.resolved(kind);
    eprintln!(
        "wrote {}: {} rows ({cols}), {} s at {} Hz, synthetic",
        args.out.display(),
        chunk.len(),
        p.duration_s.unwrap_or_default(),
        p.fs_hz.unwrap_or_default()
    );
    Ok(())
}

/// `wheelvib synth logger`.
fn run_logger(args: &SynthArgs) -> anyhow::Result<()> {
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout};
    let layout = match args.layout {
        Some(LayoutArg::FrameImu) => Layout::FrameImu,
        Some(LayoutArg::PhoneApp) => Layout::PhoneApp,
        Some(LayoutArg::EpochMs) => Layout::EpochMs,
        Some(LayoutArg::HeadlessFixedRate) => Layout::HeadlessFixedRate,
        Some(LayoutArg::GravityRemoved) => Layout::GravityRemoved,
        Some(LayoutArg::DatetimeLatin1) => Layout::DateTimeLatin1,
        Some(LayoutArg::DeltaMs) => Layout::DeltaMs,
        None => return Err(bad_input("synth logger needs --layout")),
    };
    let fs_hz = args.fs_hz.unwrap_or(500.0);
    let duration_s = args.duration_s.unwrap_or(20.0);
    if !(fs_hz.is_finite() && fs_hz > 0.0 && duration_s.is_finite() && duration_s > 0.0) {
        return Err(bad_input(format!(
            "--fs-hz {fs_hz} and --duration-s {duration_s} must be positive"
        )));
    }
    let ms = 1e3 / fs_hz;
    if matches!(
        layout,
        Layout::PhoneApp | Layout::DateTimeLatin1 | Layout::EpochMs
    ) && (ms - ms.round()).abs() > 1e-9
    {
        return Err(bad_input(format!(
            "--fs-hz {fs_hz}: this layout prints milliseconds, so the period must be a whole \
             number of them (e.g. 100, 200, 250, 500, 1000)"
        )));
    }
    let signal = KnownSignal::new(fs_hz, (fs_hz * duration_s).round() as usize);
    write_layout(&args.out, layout, &signal)?;
    let mut map = layout.example_map().to_string();
    if layout == Layout::HeadlessFixedRate {
        map = map.replace("rate_hz = 500", &format!("rate_hz = {fs_hz}"));
    }
    if let Some(m) = &args.map_out {
        wheelvib_fsio::write_atomic(m, ".map", |f| {
            use std::io::Write;
            f.write_all(map.as_bytes())
        })
        .map_err(|e| match e {
            wheelvib_fsio::WriteError::Write(e) => anyhow::anyhow!("{}: {e}", m.display()),
            wheelvib_fsio::WriteError::Commit(e) => anyhow::anyhow!("{e}"),
        })?;
    }
    eprintln!(
        "wrote {}: {} rows, {duration_s} s at {fs_hz} Hz in the {} layout, synthetic{}",
        args.out.display(),
        signal.samples,
        layout.name(),
        args.map_out
            .as_ref()
            .map(|m| format!("; its map: {}", m.display()))
            .unwrap_or_default()
    );
    Ok(())
}

/// `wheelvib synth field`.
fn run_field(args: &SynthArgs, class: RoadClass) -> anyhow::Result<()> {
    let d = FieldParams::default();
    let fs_hz = args.fs_hz.unwrap_or(d.fs_hz);
    let p = FieldParams {
        duration_s: args.duration_s.unwrap_or(d.duration_s),
        fs_hz,
        seed: args.seed,
        class,
        speed_m_s: args.speed_m_s.unwrap_or(d.speed_m_s),
        jitter_s: args.jitter_s.unwrap_or(0.1 / fs_hz),
        noise_g: args.noise_g.unwrap_or(d.noise_g),
        seat_bias_g: args.seat_bias_g.unwrap_or(d.seat_bias_g),
        pelvis_bias_g: args.pelvis_bias_g.unwrap_or(d.pelvis_bias_g),
        resolution_g: d.resolution_g,
        params: load_params(args.params.as_deref())?,
        gps: args.gps,
    };
    let record = synthesize_field(&p).map_err(bad_input)?;
    write_columns(&args.out, &record.named()).map_err(|e| match e {
        IngestError::UnsupportedFormat { .. } => bad_input(e),
        other => anyhow::Error::new(other),
    })?;
    eprintln!(
        "wrote {}: {} rows (t_s, seat_acc_g, pelvis_acc_g{}), {} s at {} Hz nominal, ISO 8608 class {:?} at {} m/s, synthetic",
        args.out.display(),
        record.t_s.len(),
        if p.gps { ", lat_deg, lon_deg" } else { "" },
        p.duration_s,
        p.fs_hz,
        p.class,
        p.speed_m_s
    );
    Ok(())
}
