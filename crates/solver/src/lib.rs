//! Streaming time-domain solver for the wheelchair–occupant model.
//!
//! - [`Discretization`]: exact one-sample update for road input that is linear between
//!   samples (first-order hold), from the matrix exponential of an augmented matrix.
//! - [`Solver`]: windows of road samples in, every response column out
//!   ([`ResponseChunk`], [`WindowSummary`]); state carried across windows; modal
//!   (block-diagonal) form for speed with a dense reference mode.
//!   [`Solver::set_columns`] ([`ColumnSet`]) limits the work to the columns a consumer
//!   reads and what they depend on.
//! - [`simd_level`] / [`force_simd_level`]: the kernel build this process runs, and a
//!   lower one for benches comparing kernels.
//! - [`reference::DenseReference`]: the C dense baseline of the speed target in Rust, for
//!   timing in the same process.
//! - [`RoadDelay`]: one road profile plus speed → front and rear inputs.
//! - [`analysis`]: the paper's analyses reproduced with this model.
//!
//! ```
//! use wheelvib_model::Model;
//! use wheelvib_solver::{InitialState, Solver};
//! let model = Model::paper();
//! let mut solver = Solver::new(&model, 1e-3, InitialState::default()).unwrap();
//! let t: Vec<f64> = (0..500).map(|i| i as f64 * 1e-3).collect();
//! let road: Vec<f64> = t.iter().map(|t| 0.005 * (4.0 * std::f64::consts::PI * t).sin()).collect();
//! let (chunk, summary) = solver.process(&t, &road, &road).unwrap();
//! assert_eq!(chunk.len(), 500);
//! assert!(summary.abdomen_pelvis_peak_strain > 0.0);
//! ```

pub mod analysis;
mod columns;
mod delay;
mod discretize;
mod kernel;
#[cfg(target_arch = "x86_64")]
mod lanes;
pub mod modal;
pub mod reference;
pub mod response;
mod simd;
mod solver;
pub mod summary;
mod window;

pub use columns::ColumnSet;
pub use delay::{DEFAULT_MAX_DELAY_S, RoadDelay};
pub use discretize::Discretization;
pub use response::{MeasuredWindow, ResponseChunk, ResponseSchema, WindowSummary};
pub use simd::{SimdLevelError, force_simd_level, simd_level};
pub use solver::{InitialState, Solver, SolverMode};
pub use window::{check_window_s, window_rows};

use wheelvib_model::{Model, ModelError};

/// Why the solver refused its input or configuration.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// The model could not be evaluated.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Window length not positive and finite.
    #[error("window length {window_s} s must be positive and finite")]
    BadWindow {
        /// Offending value.
        window_s: f64,
    },
    /// Sample period not positive and finite.
    #[error("sample period dt_s = {dt_s} must be positive and finite")]
    BadDt {
        /// Offending value.
        dt_s: f64,
    },
    /// Input columns of different lengths.
    #[error("column lengths differ: t_s {t}, front/road {front}, rear/speed {rear}")]
    LengthMismatch {
        /// Length of `t_s`.
        t: usize,
        /// Length of the front (or road) column.
        front: usize,
        /// Length of the rear (or speed) column.
        rear: usize,
    },
    /// A window with no samples.
    #[error("empty window")]
    EmptyWindow,
    /// NaN or infinity in the input.
    #[error("column {column}, row {index}: value {value} is not finite")]
    NonFinite {
        /// Column name.
        column: &'static str,
        /// Row within the window.
        index: usize,
        /// Offending value.
        value: f64,
    },
    /// The time step does not match the solver's sample period (within 1e-6 relative).
    #[error(
        "row {index}: time step {dt_s} s differs from the sample period {expected_s} s (gap or jitter)"
    )]
    DtMismatch {
        /// Row within the window (0 = the step from the previous window's last sample).
        index: usize,
        /// Observed step.
        dt_s: f64,
        /// Expected step.
        expected_s: f64,
    },
    /// Explicit initial state of the wrong length.
    #[error("initial state has {len} values, expected {expected} (displacements then velocities)")]
    BadInitialState {
        /// Given length.
        len: usize,
        /// Expected length (2n).
        expected: usize,
    },
    /// Explicit initial state with NaN or infinity.
    #[error("initial state value {index} is not finite")]
    NonFiniteInitialState {
        /// Index of the value.
        index: usize,
    },
    /// Speed not positive and finite.
    #[error("row {index}: speed {speed_m_s} m/s must be positive and finite")]
    BadSpeed {
        /// Row within the window.
        index: usize,
        /// Offending value.
        speed_m_s: f64,
    },
    /// A road-plus-speed input without a speed column and without a fixed speed.
    #[error("road_m given without speed_m_s and no fixed speed in the parameters")]
    NoSpeed,
    /// Wheelbase not positive and finite.
    #[error("wheelbase {wheelbase_m} m must be positive and finite")]
    BadWheelbase {
        /// Offending value.
        wheelbase_m: f64,
    },
    /// Time not strictly increasing.
    #[error("row {index}: time {t_s} s does not increase")]
    TimeNotIncreasing {
        /// Row within the window.
        index: usize,
        /// Offending time.
        t_s: f64,
    },
    /// Rear delay longer than the stored history.
    #[error(
        "row {index}: rear delay {delay_s} s exceeds the {max_delay_s} s history (speed too low)"
    )]
    DelayTooLong {
        /// Row within the window.
        index: usize,
        /// Required delay.
        delay_s: f64,
        /// History length.
        max_delay_s: f64,
    },
}

/// Solver throughput on this machine, samples per second: `seconds` of a road signal at
/// 1 kHz processed in 1 s windows through [`Solver::process_into`] (every response column
/// and the window summaries), single thread, after one warm-up pass. The whole run's rate;
/// see [`throughput`] for the per-window spread. For a model driven at a mass the same
/// signal, in m/s², is the drive acceleration.
pub fn throughput_samples_per_s(
    model: &Model,
    seconds: f64,
    mode: SolverMode,
) -> Result<f64, SolverError> {
    Ok(throughput(model, seconds, mode)?.overall_samples_per_s)
}

/// Throughput of one run of [`throughput`], samples per second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Throughput {
    /// All samples over the whole run's time.
    pub overall_samples_per_s: f64,
    /// The median of the per-window rates (robust to a busy neighbour on a shared machine).
    pub median_samples_per_s: f64,
    /// The fastest window's rate (what the code does when nothing else competes).
    pub best_samples_per_s: f64,
}

/// Like [`throughput_samples_per_s`], with each 1 s window timed on its own.
pub fn throughput(
    model: &Model,
    seconds: f64,
    mode: SolverMode,
) -> Result<Throughput, SolverError> {
    let dt_s = 1e-3;
    let win = 1000;
    let n_win = (seconds.max(1.0)).ceil() as usize;
    let mut solver = Solver::with_mode(model, dt_s, InitialState::AtRest, mode)?;
    let t: Vec<f64> = (0..win * (n_win + 1)).map(|i| i as f64 * dt_s).collect();
    let road: Vec<f64> = t
        .iter()
        .map(|t| {
            0.005 * (2.0 * std::f64::consts::PI * 2.0 * t).sin()
                + 0.001 * (2.0 * std::f64::consts::PI * 9.0 * t).sin()
        })
        .collect();
    let mut out = ResponseChunk::with_capacity(solver.schema(), win);
    // The second input: the rear road, or zeros for a driven model.
    let zeros = vec![0.0; road.len()];
    let rear = if solver.is_driven() { &zeros } else { &road };
    // Warm-up window.
    solver.process_into(&t[..win], &road[..win], &rear[..win], &mut out)?;
    let mut per_window_s = Vec::with_capacity(n_win);
    let start = std::time::Instant::now();
    for w in 1..=n_win {
        let r = w * win..(w + 1) * win;
        let t0 = std::time::Instant::now();
        solver.process_into(&t[r.clone()], &road[r.clone()], &rear[r], &mut out)?;
        per_window_s.push(t0.elapsed().as_secs_f64().max(1e-12));
    }
    let el = start.elapsed().as_secs_f64().max(1e-12);
    per_window_s.sort_by(f64::total_cmp);
    let rate = |s: f64| win as f64 / s;
    Ok(Throughput {
        overall_samples_per_s: (n_win * win) as f64 / el,
        median_samples_per_s: rate(per_window_s[per_window_s.len() / 2]),
        best_samples_per_s: rate(per_window_s[0]),
    })
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod drive_tests;
