//! Prints the paper's analyses computed with the paper's model, next to the paper's numbers:
//! `cargo run --release -p wheelvib-solver --example paper`.

use wheelvib_model::Model;
use wheelvib_solver::analysis;

fn main() -> Result<(), wheelvib_solver::SolverError> {
    let model = Model::paper();
    for md in model.modes().iter().filter(|m| m.eigenvalue_im >= 0.0) {
        println!(
            "mode: λ = {:10.3} {:+10.3}j  f_n = {:7.3} Hz  ζ = {:.3}",
            md.eigenvalue_re, md.eigenvalue_im, md.natural_freq_hz, md.damping_ratio
        );
    }
    let r = analysis::paper_report(&model)?;
    println!("\n5 mm, 2 Hz sine from rest (3 s):");
    for m in &r.sine {
        println!(
            "  {:<11} peak {:.4} mm at {:.4} s; last period {:.4} mm; steady |H|Y0 {:.4} mm, phase {:+.3} rad",
            m.name,
            m.peak_disp_m * 1e3,
            m.peak_t_s,
            m.last_period_amplitude_m * 1e3,
            m.steady_amplitude_m * 1e3,
            m.steady_phase_rad
        );
    }
    println!("\nTable 3: model (paper)");
    for row in &r.table3 {
        println!(
            "  {:<18} rel {:.4} mm ({:.4})  f {:.2} Hz, transient {:.2} Hz ({:.2})  t {:.4} s ({:.4})  steady {:.4} mm",
            row.paper.pair,
            row.rel_amplitude_mm,
            row.paper.rel_amplitude_mm,
            row.freq_hz,
            row.transient_freq_hz,
            row.paper.freq_hz,
            row.time_s,
            row.paper.time_s,
            row.steady_rel_amplitude_mm
        );
    }
    let s = &r.strain;
    println!(
        "\nstrain: peak {:.4} at {:.4} s (length {} m, an assumption) vs critical {} ; paper {}",
        s.peak_strain, s.peak_t_s, s.length_m, s.critical_strain, s.paper_strain
    );
    println!("\nFig. 2 {}/{}:", r.fig2.num, r.fig2.den);
    for (f, v) in r.fig2.freqs_hz.iter().zip(&r.fig2.ratio).step_by(15) {
        println!("  {f:5.2} Hz  {v:.4}");
    }
    Ok(())
}
