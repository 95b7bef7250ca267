//! `wheelvib model`: eigenvalues, natural frequencies, damping ratios and transmissibility.

use std::path::PathBuf;

use std::fmt::Write as _;

use clap::Args;
use serde_json::json;
use wheelvib_model::{Model, RoadWeights};

use crate::cmd::common::classify;
use crate::plot::{Chart, Series, line_chart};

/// Arguments of `wheelvib model`.
#[derive(Args, Debug)]
#[command(
    after_help = "Transmissibility is |Y_mass / Y_road| with both tyres on the same road and no \
delay; for absolute acceleration it is the same ratio. `--json` prints one object with \
`eigenvalues` ([re, im] pairs, rad/s), `modes`, and `transmissibility` (`freq_hz` and one array per mass)."
)]
pub struct ModelArgs {
    /// Model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Lowest frequency of the transmissibility grid (Hz).
    #[arg(long, default_value_t = 0.1)]
    pub f_min_hz: f64,
    /// Highest frequency of the transmissibility grid (Hz).
    #[arg(long, default_value_t = 20.0)]
    pub f_max_hz: f64,
    /// Grid step (Hz).
    #[arg(long, default_value_t = 0.1)]
    pub df_hz: f64,
    /// Also draw the transmissibility curves to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Print the parameters as TOML (a starting point for --params) and exit.
    #[arg(long)]
    pub print_params: bool,
}

/// The frequency grid `[lo, lo + df, ..., hi]`.
pub fn grid(lo: f64, hi: f64, df: f64) -> anyhow::Result<Vec<f64>> {
    if !(lo.is_finite() && hi.is_finite() && df.is_finite() && lo >= 0.0 && hi > lo && df > 0.0) {
        return Err(crate::exit::bad_input(format!(
            "bad frequency grid: need 0 <= f-min < f-max and df > 0, got {lo}, {hi}, {df}"
        )));
    }
    let n = ((hi - lo) / df).round() as usize;
    if n > 1_000_000 {
        return Err(crate::exit::bad_input(format!(
            "frequency grid of {n} points is too fine"
        )));
    }
    Ok((0..=n).map(|i| lo + i as f64 * df).collect())
}

/// The loaded parameters against ISO 5982's seat-to-head curve, as JSON.
pub fn iso5982_json(p: &wheelvib_model::Params) -> anyhow::Result<serde_json::Value> {
    let r = &wheelvib_analytics::validate::reference::ISO5982_SEAT_TO_HEAD;
    let c = r.compare(p).map_err(crate::cmd::common::classify)?;
    Ok(json!({
        "reference": r.name,
        "f_min_hz": r.f_min_hz,
        "f_max_hz": r.f_max_hz,
        "reference_peak": c.reference_peak,
        "model_peak": c.model_peak,
        "fit_percent": c.goodness_of_fit.fit_percent,
    }))
}

/// Runs `wheelvib model`.
pub fn run(a: ModelArgs) -> anyhow::Result<()> {
    let model: Model = wheelvib_pipeline::load_model(a.params.as_deref()).map_err(classify)?;
    if a.print_params {
        return crate::cmd::common::emit(&model.params().to_toml_string()?);
    }
    let freqs = grid(a.f_min_hz, a.f_max_hz, a.df_hz)?;
    let modes = model.modes();
    let fr = model.frequency_response(&freqs, RoadWeights::SameRoad)?;
    let mut out = String::new();
    if a.json {
        let mut tr = serde_json::Map::new();
        tr.insert("freq_hz".into(), json!(freqs));
        for (i, name) in model.mass_names().iter().enumerate() {
            tr.insert(name.clone(), json!(fr.disp_transmissibility(i)));
        }
        let iso = iso5982_json(model.params())?;
        let doc = json!({
            "iso5982_seat_to_head": iso,
            "masses": model.mass_names(),
            "links": model.link_names(),
            "state_order": "x = [y_1..y_n, dy_1..dy_n] in mass order (m, m/s)",
            "eigenvalues": modes.iter().map(|m| [m.eigenvalue_re, m.eigenvalue_im]).collect::<Vec<_>>(),
            "modes": modes.iter().map(|m| json!({
                "eigenvalue": [m.eigenvalue_re, m.eigenvalue_im],
                "natural_freq_hz": m.natural_freq_hz,
                "damping_ratio": m.damping_ratio,
            })).collect::<Vec<_>>(),
            "transmissibility": tr,
        });
        outln!(out, "{}", serde_json::to_string_pretty(&doc)?);
    } else {
        outln!(
            out,
            "Modes of the {}-mass model (eigenvalues of A: one line per real eigenvalue or complex-conjugate pair):",
            model.n()
        );
        outln!(
            out,
            "{:>4} {:>14} {:>14} {:>10} {:>9}",
            "#",
            "Re λ [1/s]",
            "Im λ [rad/s]",
            "f_n [Hz]",
            "ζ"
        );
        let mut k = 0;
        for m in modes.iter().filter(|m| m.eigenvalue_im >= 0.0) {
            k += 1;
            outln!(
                out,
                "{k:>4} {:>14.4} {:>14.4} {:>10.3} {:>9.4}",
                m.eigenvalue_re,
                m.eigenvalue_im,
                m.natural_freq_hz,
                m.damping_ratio
            );
        }
        let show = [0.5, 1.0, 2.0, 4.0, 5.0, 8.0, 11.0];
        let idx: Vec<usize> = show
            .iter()
            .filter_map(|f| freqs.iter().position(|g| (g - f).abs() < a.df_hz / 2.0))
            .collect();
        outln!(
            out,
            "\nDisplacement (= acceleration) transmissibility |Y/Y_road|, same road under both tyres:"
        );
        outp!(out, "{:>12}", "mass");
        for &i in &idx {
            outp!(out, " {:>8}", format!("{} Hz", freqs[i]));
        }
        outln!(out);
        for (m, name) in model.mass_names().iter().enumerate() {
            let t = fr.disp_transmissibility(m);
            outp!(out, "{name:>12}");
            for &i in &idx {
                outp!(out, " {:>8.3}", t[i]);
            }
            outln!(out);
        }
        outln!(
            out,
            "\n{}",
            crate::cmd::validate::summary_line(model.params())?
        );
        outln!(out, "\n(--json for the full grid, --png FILE for a plot)");
    }
    crate::cmd::common::emit(&out)?;
    if let Some(png) = &a.png {
        let series = model
            .mass_names()
            .iter()
            .enumerate()
            .filter(|(_, n)| {
                ["head", "torso", "abdomen", "pelvis", "seat", "suspension"].contains(&n.as_str())
            })
            .map(|(i, n)| Series {
                label: n.clone(),
                points: freqs
                    .iter()
                    .copied()
                    .zip(fr.disp_transmissibility(i))
                    .collect(),
                dashed: false,
            })
            .collect();
        line_chart(
            png,
            &Chart {
                title: "Transmissibility |Y/Y_road| (same road under both tyres)",
                x_label: "frequency [Hz]",
                y_label: "|Y / Y_road| [-]",
                series,
                hlines: vec![],
            },
        )?;
        eprintln!("wrote {}", png.display());
    }
    Ok(())
}
