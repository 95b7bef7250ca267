//! `wheelvib synth`: synthetic recordings (how `datasets/` was made): road excitations, and a
//! field-style accelerometer record made by a full road-driven run of the model.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use wheelvib_ingest::synth::field::{FieldParams, synthesize_field};
use wheelvib_ingest::synth::{RoadClass, SynthKind, SynthParams, synthesize};
use wheelvib_ingest::{IngestError, write_columns, write_recording};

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
    let kind = match args.kind {
        Kind::Sine => SynthKind::Sine,
        Kind::Sweep => SynthKind::Sweep {
            linear: args.linear,
        },
        Kind::Curb => SynthKind::Curb,
        Kind::Threshold => SynthKind::Threshold,
        Kind::Iso8608 => SynthKind::Iso8608(class(args.class.unwrap_or(Class::B))),
        Kind::Cracks => SynthKind::Cracks,
        Kind::Field => return Err(bad_input("field is made by run_field")),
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
    };
    let record = synthesize_field(&p).map_err(bad_input)?;
    write_columns(&args.out, &record.named()).map_err(|e| match e {
        IngestError::UnsupportedFormat { .. } => bad_input(e),
        other => anyhow::Error::new(other),
    })?;
    eprintln!(
        "wrote {}: {} rows (t_s, seat_acc_g, pelvis_acc_g), {} s at {} Hz nominal, ISO 8608 class {:?} at {} m/s, synthetic",
        args.out.display(),
        record.t_s.len(),
        p.duration_s,
        p.fs_hz,
        p.class,
        p.speed_m_s
    );
    Ok(())
}
