//! `wheelvib paper`: the paper's analyses reproduced with this model.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;
use wheelvib_solver::analysis::{self, PaperReport};

use crate::cmd::common::classify;
use crate::plot::{Chart, HLine, Series, line_chart};

/// Arguments of `wheelvib paper`.
#[derive(Args, Debug)]
#[command(
    after_help = "Runs the paper's case (5 mm sine at 2 Hz under both tyres, from rest) through \
the corrected model of docs/model.md, prints a Table 3 equivalent next to the paper's printed numbers, \
checks the abdomen-pelvis strain against the 42 % breaking index, tabulates the pelvis/seat \
acceleration ratio over 0.5-11 Hz (the paper's Fig. 2) and draws it to a PNG, and lists the \
errata that were corrected. The paper's figures that this model does not reproduce are labelled."
)]
pub struct PaperArgs {
    /// Model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Where to draw the acceleration-ratio plot.
    #[arg(long, default_value = "out/paper_fig2_acceleration_ratio.png")]
    pub png: PathBuf,
    /// Do not draw the plot.
    #[arg(long)]
    pub no_png: bool,
}

/// Runs `wheelvib paper`.
pub fn run(a: PaperArgs) -> anyhow::Result<()> {
    let model = wheelvib_pipeline::load_model(a.params.as_deref()).map_err(classify)?;
    let r = analysis::paper_report(&model)?;
    if !a.no_png {
        if let Some(dir) = a.png.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let series = vec![Series {
            label: format!("model: |a_{}| / |a_{}|", r.fig2.num, r.fig2.den),
            points: r
                .fig2
                .freqs_hz
                .iter()
                .copied()
                .zip(r.fig2.ratio.iter().copied())
                .collect(),
            dashed: false,
        }];
        line_chart(
            &a.png,
            &Chart {
                title: "Acceleration ratio pelvis / seat (paper Fig. 2, model curve)",
                x_label: "frequency [Hz]",
                y_label: "acceleration ratio [-]",
                series,
                hlines: vec![HLine {
                    label: "ratio 1".into(),
                    y: 1.0,
                }],
            },
        )?;
    }
    let mut out = String::new();
    if a.json {
        let mut doc = to_json(&r);
        if let Some(o) = doc.as_object_mut() {
            o.insert(
                "iso5982_seat_to_head".into(),
                crate::cmd::model::iso5982_json(model.params())?,
            );
        }
        outln!(out, "{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_report(&mut out, &r);
        outln!(
            out,
            "\n6. The occupant against the seated human\n   {}",
            crate::cmd::validate::summary_line(model.params())?
        );
        if !a.no_png {
            outln!(out, "\nPlot: {}", a.png.display());
        }
    }
    crate::cmd::common::emit(&out)
}

fn to_json(r: &PaperReport) -> serde_json::Value {
    json!({
        "input": {"amplitude_m": analysis::PAPER_AMPLITUDE_M, "freq_hz": analysis::PAPER_SINE_FREQ_HZ,
                  "duration_s": analysis::TABLE3_DURATION_S, "dt_s": analysis::TABLE3_DT_S},
        "sine_response": r.sine.iter().map(|m| json!({
            "mass": m.name, "peak_disp_m": m.peak_disp_m, "peak_t_s": m.peak_t_s,
            "last_period_amplitude_m": m.last_period_amplitude_m,
            "steady_amplitude_m": m.steady_amplitude_m, "steady_phase_rad": m.steady_phase_rad,
        })).collect::<Vec<_>>(),
        "table3": r.table3.iter().map(|t| json!({
            "pair": t.paper.pair,
            "model": {"rel_amplitude_mm": t.rel_amplitude_mm, "freq_hz": t.freq_hz, "time_s": t.time_s,
                      "transient_freq_hz": t.transient_freq_hz, "steady_rel_amplitude_mm": t.steady_rel_amplitude_mm},
            "paper": {"rel_amplitude_mm": t.paper.rel_amplitude_mm, "freq_hz": t.paper.freq_hz, "time_s": t.paper.time_s},
        })).collect::<Vec<_>>(),
        "strain": {"model_peak": r.strain.peak_strain, "peak_t_s": r.strain.peak_t_s,
                   "abdomen_pelvis_length_m": r.strain.length_m, "critical": r.strain.critical_strain,
                   "paper": r.strain.paper_strain, "below_critical": r.strain.below_critical},
        "fig2": {"num": r.fig2.num, "den": r.fig2.den, "freq_hz": r.fig2.freqs_hz, "ratio": r.fig2.ratio},
        "errata": r.errata,
    })
}

fn print_report(out: &mut String, r: &PaperReport) {
    outln!(
        out,
        "The paper's case: y0(t) = {} mm · sin(2π·{} Hz·t) under both tyres, from rest, {} s at dt = {} s.",
        analysis::PAPER_AMPLITUDE_M * 1e3,
        analysis::PAPER_SINE_FREQ_HZ,
        analysis::TABLE3_DURATION_S,
        analysis::TABLE3_DT_S
    );
    outln!(out, "\n1. Displacement response of every mass (model)");
    outln!(
        out,
        "{:>12} {:>12} {:>10} {:>16} {:>16} {:>12}",
        "mass",
        "peak [mm]",
        "at [s]",
        "last period [mm]",
        "steady |H|Y0 [mm]",
        "phase [deg]"
    );
    for m in &r.sine {
        outln!(
            out,
            "{:>12} {:>12.4} {:>10.4} {:>16.4} {:>16.4} {:>12.1}",
            m.name,
            m.peak_disp_m * 1e3,
            m.peak_t_s,
            m.last_period_amplitude_m * 1e3,
            m.steady_amplitude_m * 1e3,
            m.steady_phase_rad.to_degrees()
        );
    }
    outln!(
        out,
        "\n2. Table 3 equivalent: maximum relative displacement of adjacent parts"
    );
    outln!(
        out,
        "{:>18} | {:>10} {:>9} {:>8} {:>10} | {:>10} {:>9} {:>8}",
        "pair",
        "model [mm]",
        "f [Hz]",
        "t [s]",
        "steady[mm]",
        "paper [mm]",
        "f [Hz]",
        "t [s]"
    );
    for t in &r.table3 {
        outln!(
            out,
            "{:>18} | {:>10.4} {:>9.2} {:>8.4} {:>10.4} | {:>10.4} {:>9.2} {:>8.4}",
            t.paper.pair,
            t.rel_amplitude_mm,
            t.freq_hz,
            t.time_s,
            t.steady_rel_amplitude_mm,
            t.paper.rel_amplitude_mm,
            t.paper.freq_hz,
            t.paper.time_s
        );
    }
    outln!(
        out,
        "   The paper's amplitudes (~0.02 mm for a 5 mm input) and frequencies up to 12.87 Hz are not \
reproduced by its own parameters (docs/model.md); the model's numbers are shown, not tuned."
    );
    outln!(out, "\n3. Abdomen-pelvis strain");
    outln!(
        out,
        "   model peak |strain| = {:.2} % at t = {:.3} s (reference length {:.3} m, an assumption: the \
paper gives none)\n   paper: {:.1} %; critical (breaking index, Patil & Palanichamy): {:.0} % -> {}",
        r.strain.peak_strain * 100.0,
        r.strain.peak_t_s,
        r.strain.length_m,
        r.strain.paper_strain * 100.0,
        r.strain.critical_strain * 100.0,
        if r.strain.below_critical {
            "below critical"
        } else {
            "AT OR ABOVE CRITICAL"
        }
    );
    outln!(
        out,
        "\n4. Acceleration ratio |a_{}| / |a_{}| (paper Fig. 2; the paper's experimental curve is not \
published, so its 89.7 % goodness-of-fit cannot be recomputed; see `wheelvib validate`)",
        r.fig2.num,
        r.fig2.den
    );
    outln!(out, "{:>10} {:>10}", "f [Hz]", "ratio");
    for (f, v) in r.fig2.freqs_hz.iter().zip(&r.fig2.ratio) {
        let on_grid = ((f * 2.0).round() - f * 2.0).abs() < 1e-9;
        if on_grid {
            outln!(out, "{f:>10.1} {v:>10.4}");
        }
    }
    outln!(out, "\n5. Errata corrected (docs/model.md)");
    for (i, e) in r.errata.iter().enumerate() {
        outln!(out, "   {}. {e}", i + 1);
    }
}
