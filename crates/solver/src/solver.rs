//! The streaming solver: windows of road samples in, every response column out.

// The numerical kernels index several parallel buffers by the same loop variable on purpose.
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use nalgebra::DVector;
use wheelvib_model::{LinkEnd, Model};

use crate::kernel::BLK;
use crate::modal::{ModalError, ModalForm};
use crate::{ColumnSet, Discretization, ResponseChunk, ResponseSchema, SolverError, WindowSummary};

mod block;

pub(crate) use block::Isa;

/// Relative tolerance on the sample period.
const DT_REL_TOL: f64 = 1e-6;

/// The state the stream starts in (the paper's `x(0) = x0`).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum InitialState {
    /// Static equilibrium with the first road sample: `K y = K_r r(t_0)`, velocities zero
    /// (the default; equals [`InitialState::AtRest`] when the first road sample is zero).
    #[default]
    StaticEquilibrium,
    /// Every displacement and velocity zero.
    AtRest,
    /// An explicit state `[y_1..y_n, dy_1..dy_n]` (length 2n, m and m/s).
    Explicit(Vec<f64>),
}

/// How the solver advances the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverMode {
    /// Real block-diagonal modal coordinates (fast; the default when the basis is sound).
    Modal,
    /// Dense 2n × 2n update in physical coordinates (the reference).
    Dense,
}

#[derive(Clone, Copy, Debug)]
enum End {
    Mass(usize),
    Road(usize),
    /// The drive mass of a driven model: zero displacement and velocity (relative frame).
    Base,
}

#[derive(Clone, Copy, Debug)]
struct LinkOp {
    a: End,
    b: End,
    k: f64,
    c: f64,
}

/// Samples per register chunk of the acceleration sums.
const LINK_CHUNK: usize = 32;

#[derive(Clone, Debug)]
struct ModalKernel {
    n_pairs: usize,
    pair_blocks: Vec<[f64; 4]>,
    real_diag: Vec<f64>,
    /// Per modal state `[h0f, h0r, h1f, h1r]`.
    input: Vec<[f64; 4]>,
    /// T row-major (physical state i from modal state k at `i * ns + k`).
    t: Vec<f64>,
    t_inv: Vec<f64>,
    /// The update by lane for the AVX-512 recurrence (`None`: too many modes).
    #[cfg(target_arch = "x86_64")]
    lanes8: Option<Box<crate::lanes::avx512::LaneForm>>,
    /// The update by lane for the AVX2+FMA recurrence (`None`: too many modes).
    #[cfg(target_arch = "x86_64")]
    lanes4: Option<Box<crate::lanes::avx2::LaneForm>>,
}

#[derive(Clone, Debug)]
struct DenseKernel {
    /// Ad row-major.
    ad: Vec<f64>,
    /// Per state `[g0f, g0r, g1f, g1r]`.
    input: Vec<[f64; 4]>,
}

#[derive(Clone, Debug)]
enum Kernel {
    Modal(ModalKernel),
    Dense(DenseKernel),
}

#[derive(Clone, Debug)]
struct Scratch {
    prev_f: Vec<f64>,
    prev_r: Vec<f64>,
    rate_f: Vec<f64>,
    rate_r: Vec<f64>,
    forcing: Vec<f64>,
    z: Vec<f64>,
    x: Vec<f64>,
    /// Link forces of one block (`BLK` per link).
    force: Vec<f64>,
    /// Next state of the dense update.
    next: Vec<f64>,
    /// `BLK` zeros: the displacement and velocity of a driven model's base.
    zeros: Vec<f64>,
    /// The lane recurrence's vectors of one block (either build's).
    #[cfg(target_arch = "x86_64")]
    stage: Vec<f64>,
}

impl Scratch {
    fn new(n: usize, n_links: usize) -> Self {
        let ns = 2 * n;
        Self {
            prev_f: vec![0.0; BLK],
            prev_r: vec![0.0; BLK],
            rate_f: vec![0.0; BLK],
            rate_r: vec![0.0; BLK],
            forcing: vec![0.0; ns * BLK],
            z: vec![0.0; ns * BLK],
            x: vec![0.0; ns * BLK],
            force: vec![0.0; n_links * BLK],
            next: vec![0.0; ns],
            zeros: vec![0.0; BLK],
            #[cfg(target_arch = "x86_64")]
            stage: vec![0.0; crate::lanes::avx512::STAGE_LEN.max(crate::lanes::avx2::STAGE_LEN)],
        }
    }
}

/// Streaming solver for one stream (one wheelchair in one trial).
///
/// Each call of [`Solver::process`] is one window. The state, the previous road sample and
/// the window counter carry over between calls, so splitting a stream into windows of any
/// lengths gives bit-identical output (every sample goes through the same operations in
/// the same order).
///
/// Arithmetic: the kernel build is chosen once per process from the CPU. With AVX2 and FMA
/// (x86-64) it uses fused multiply-adds (one rounding per term); otherwise separate
/// multiplies and adds. The two differ in the last bits (tested to stay below 1e-12 of a
/// column's scale); each is deterministic and independent of window splitting.
/// With AVX-512F, and with AVX2 and FMA, the modal recurrence runs with the modes side by
/// side in vector lanes (eight or four; module `lanes`) and computes its forcing on the
/// fly; its operations per mode are those of the scalar fused recurrence, so the AVX-512,
/// the AVX2+FMA and the scalar fused builds agree bit for bit.
///
/// Sample semantics: the very first sample of the stream is the initial state itself; each
/// further sample advances the state by one exact first-order-hold step
/// ([`Discretization`]). Absolute accelerations come from `M ddy = −C dy − K y + road terms`
/// evaluated link by link. Under first-order hold the road rate jumps at samples, so the
/// tyre accelerations are discontinuous there: at sample `n` the solver uses the road rate
/// of the interval ending at `n`, `(r_n − r_{n−1}) / dt` (zero at the very first sample).
/// Body-mass accelerations are continuous and unaffected by this choice.
///
/// `abdomen_pelvis_strain = (y_abdomen − y_pelvis) / abdomen_pelvis_length_m` (signed; NaN
/// when the model has no abdomen or pelvis).
///
/// Window summary: per link the peak |relative displacement| and the time of its first
/// occurrence, Rice's r.m.s. frequency of the window (`link_dominant_freq_hz`;
/// [`crate::summary::rms_freq_hz`]: exact for a sine, one vectorised pass), and the
/// peak |strain|.
#[derive(Clone, Debug)]
pub struct Solver {
    schema: Arc<ResponseSchema>,
    n: usize,
    dt_s: f64,
    init: InitialState,
    /// Static gain: `y = S r` (n × 2, row-major `[s_f, s_r]`).
    static_gain: Vec<[f64; 2]>,
    kernel: Kernel,
    fallback: Option<ModalError>,
    links: Vec<LinkOp>,
    /// Per mass, the links acting on it in link order (`true`: the mass is end `b`, the
    /// force adds); mass `i` owns `mass_terms[mass_term_at[i]..mass_term_at[i + 1]]`.
    mass_terms: Vec<(usize, bool)>,
    mass_term_at: Vec<usize>,
    inv_mass: Vec<f64>,
    /// Per mass of the model: its displacement, velocity and acceleration columns (the
    /// full model's columns for a driven model).
    disp_col: Vec<usize>,
    vel_col: Vec<usize>,
    acc_col: Vec<usize>,
    /// Per link: its column, counted from the first link column.
    link_rel: Vec<usize>,
    /// A driven model's drive acceleration column (the input, copied).
    drive_acc_col: Option<usize>,
    /// Columns this solver does not compute, set to NaN every window: the unsolved
    /// columns of a driven model and the measured channels (the stage fills those).
    nan_cols: Vec<usize>,
    strain_pair: Option<(End, End)>,
    strain_len_m: f64,
    started: bool,
    prev_road: [f64; 2],
    last_t_s: f64,
    window: u64,
    /// Modal state (modal kernel) or physical state (dense kernel).
    state: Vec<f64>,
    scratch: Scratch,
    /// Which build of the block kernel runs: `isa_cap` ([`Isa::detected`], once per
    /// process, or lower in tests) under the process's ceiling, set each window.
    isa: Isa,
    isa_cap: Isa,
    /// Per mass of the model: whether its velocity, and its acceleration, are computed
    /// ([`Solver::set_columns`]; all by default). Displacements, link columns and the
    /// strain always are.
    vel_on: Vec<bool>,
    acc_on: Vec<bool>,
    /// Per link: whether its force is computed (an acceleration at one of its ends is).
    force_on: Vec<bool>,
    /// Solved columns left uncomputed, set to NaN every window.
    off_cols: Vec<usize>,
    /// Physical states the output map computes (rows of T, or of the dense state), in
    /// order: all of them unless [`Solver::set_columns`] asked for fewer.
    map_rows: Vec<usize>,
    /// The output map's coefficients for `map_rows`, packed for the running build's tiles
    /// (made by the first window, again when the build or the rows change).
    map: crate::kernel::MapPlan,
    /// Whether the modal recurrence may run with the modes across vector lanes (AVX-512 or
    /// AVX2+FMA builds); off only in tests, to compare with the scalar recurrences.
    lane_kernel: bool,
}

/// The response layout of `model`: its own, or for a driven model the full model's with the
/// columns it does not solve flagged.
pub(crate) fn schema_of(model: &Model) -> ResponseSchema {
    let Some(info) = model.drive() else {
        return ResponseSchema::new(model.mass_names().to_vec(), model.link_names().to_vec());
    };
    let mut masses = vec![false; info.full_mass_names.len()];
    for &i in &info.mass_to_full {
        masses[i] = true;
    }
    let mut links = vec![false; info.full_link_names.len()];
    for &j in &info.link_to_full {
        links[j] = true;
    }
    ResponseSchema::driven(
        info.full_mass_names.clone(),
        info.full_link_names.clone(),
        &info.mass,
        &masses,
        &links,
        model.strain_ends().is_some(),
        Vec::new(),
    )
}

fn row_major(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

fn matvec(m: &[f64], ns: usize, x: &[f64]) -> Vec<f64> {
    (0..ns)
        .map(|i| {
            let mut acc = 0.0;
            for k in 0..ns {
                acc += m[i * ns + k] * x[k];
            }
            acc
        })
        .collect()
}

impl Solver {
    /// A solver in modal form (falling back to the dense update if the modal basis is
    /// unsound; see [`Solver::modal_fallback`]).
    pub fn new(model: &Model, dt_s: f64, init: InitialState) -> Result<Self, SolverError> {
        Self::with_mode(model, dt_s, init, SolverMode::Modal)
    }

    /// A solver with an explicit mode.
    pub fn with_mode(
        model: &Model,
        dt_s: f64,
        init: InitialState,
        mode: SolverMode,
    ) -> Result<Self, SolverError> {
        let disc = Discretization::new(model, dt_s)?;
        let n = model.n();
        let ns = 2 * n;
        if let InitialState::Explicit(x0) = &init {
            if x0.len() != ns {
                return Err(SolverError::BadInitialState {
                    len: x0.len(),
                    expected: ns,
                });
            }
            if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
                return Err(SolverError::NonFiniteInitialState { index: i });
            }
        }
        let dense = || DenseKernel {
            ad: row_major(&disc.ad),
            input: (0..ns)
                .map(|k| {
                    [
                        disc.g0[(k, 0)],
                        disc.g0[(k, 1)],
                        disc.g1[(k, 0)],
                        disc.g1[(k, 1)],
                    ]
                })
                .collect(),
        };
        let (kernel, fallback) = match mode {
            SolverMode::Dense => (Kernel::Dense(dense()), None),
            SolverMode::Modal => match ModalForm::new(&model.state_space().a, &disc) {
                Ok(f) => (
                    Kernel::Modal(ModalKernel {
                        #[cfg(target_arch = "x86_64")]
                        lanes8: crate::lanes::avx512::LaneForm::new(
                            &f.pair_blocks[..f.n_pairs.min(f.pair_blocks.len())],
                            &f.real_diag,
                            &f.input,
                        )
                        .map(Box::new),
                        #[cfg(target_arch = "x86_64")]
                        lanes4: crate::lanes::avx2::LaneForm::new(
                            &f.pair_blocks[..f.n_pairs.min(f.pair_blocks.len())],
                            &f.real_diag,
                            &f.input,
                        )
                        .map(Box::new),
                        n_pairs: f.n_pairs,
                        pair_blocks: f.pair_blocks,
                        real_diag: f.real_diag,
                        input: f.input,
                        t: row_major(&f.t),
                        t_inv: row_major(&f.t_inv),
                    }),
                    None,
                ),
                Err(e) => (Kernel::Dense(dense()), Some(e)),
            },
        };
        let kr = model.k_road();
        let lu = model.k().clone().lu();
        let mut static_gain = vec![[0.0; 2]; n];
        for side in 0..2 {
            let col = DVector::from_fn(n, |i, _| kr[(i, side)]);
            let y = lu.solve(&col).ok_or(SolverError::Model(
                wheelvib_model::ModelError::SingularSystem { freq_hz: 0.0 },
            ))?;
            for i in 0..n {
                static_gain[i][side] = y[i];
            }
        }
        let end = |e: LinkEnd| match e {
            LinkEnd::Mass(i) => End::Mass(i),
            LinkEnd::Road(s) => End::Road(s.index()),
            LinkEnd::Base => End::Base,
        };
        let links: Vec<LinkOp> = model
            .links()
            .iter()
            .map(|l| LinkOp {
                a: end(l.a),
                b: end(l.b),
                k: l.k_n_m,
                c: l.c_n_s_m,
            })
            .collect();
        let mut mass_terms = Vec::new();
        let mut mass_term_at = vec![0];
        for i in 0..n {
            for (j, l) in model.links().iter().enumerate() {
                if l.a == LinkEnd::Mass(i) {
                    mass_terms.push((j, false));
                }
                if l.b == LinkEnd::Mass(i) {
                    mass_terms.push((j, true));
                }
            }
            mass_term_at.push(mass_terms.len());
        }
        let schema = Arc::new(schema_of(model));
        let mut s = Self {
            schema,
            n,
            dt_s,
            init,
            static_gain,
            kernel,
            fallback,
            scratch: Scratch::new(n, links.len()),
            links,
            mass_terms,
            mass_term_at,
            inv_mass: model.masses_kg().iter().map(|m| 1.0 / m).collect(),
            disp_col: Vec::new(),
            vel_col: Vec::new(),
            acc_col: Vec::new(),
            link_rel: Vec::new(),
            drive_acc_col: None,
            nan_cols: Vec::new(),
            strain_pair: model.strain_ends().map(|(a, b)| (end(a), end(b))),
            strain_len_m: model.abdomen_pelvis_length_m(),
            started: false,
            prev_road: [0.0; 2],
            last_t_s: f64::NAN,
            window: 0,
            state: vec![0.0; ns],
            isa: Isa::running(),
            isa_cap: Isa::detected(),
            lane_kernel: true,
            map_rows: (0..ns).collect(),
            vel_on: vec![true; n],
            acc_on: vec![true; n],
            force_on: Vec::new(),
            off_cols: Vec::new(),
            map: crate::kernel::MapPlan::default(),
        };
        s.force_on = vec![true; s.links.len()];
        s.map_columns(model);
        if let InitialState::Explicit(x0) = &s.init {
            s.state = s.to_internal(x0);
        }
        Ok(s)
    }

    /// Adds a `measured_<mass>_acc_m_s2` column per entry of `measured` to this solver's
    /// schema (after the strain). The solver sets them to NaN; whoever holds the measured
    /// signals writes them into the chunk after [`Solver::process_into`].
    pub fn with_measured(self, measured: Vec<String>) -> Self {
        let schema = (*self.schema).clone().with_measured(measured);
        self.with_tail(schema)
    }

    /// This solver, its chunks with the GPS columns `gps` after the measured ones (NaN; the
    /// pipeline stage fills them).
    pub fn with_gps(self, gps: Vec<String>) -> Self {
        let schema = (*self.schema).clone().with_gps(gps);
        self.with_tail(schema)
    }

    fn with_tail(mut self, schema: ResponseSchema) -> Self {
        self.schema = Arc::new(schema);
        self.nan_cols = (0..self.schema.columns.len())
            .filter(|&c| !self.schema.is_solved(c))
            .chain(self.schema.passthrough_columns())
            .collect();
        self
    }

    /// The column of each mass and link of `model` in this solver's schema.
    fn map_columns(&mut self, model: &Model) {
        let schema = self.schema.clone();
        let (masses, links): (Vec<usize>, Vec<usize>) = match model.drive() {
            Some(info) => (info.mass_to_full.clone(), info.link_to_full.clone()),
            None => ((0..model.n()).collect(), (0..model.links().len()).collect()),
        };
        self.disp_col = masses.iter().map(|&i| schema.col_disp(i)).collect();
        self.vel_col = masses.iter().map(|&i| schema.col_vel(i)).collect();
        self.acc_col = masses.iter().map(|&i| schema.col_acc(i)).collect();
        let first_link = schema.col_link(0);
        self.link_rel = links
            .iter()
            .map(|&j| schema.col_link(j) - first_link)
            .collect();
        self.drive_acc_col = model.drive().map(|info| schema.col_acc(info.full_index));
        self.nan_cols = (0..schema.columns.len())
            .filter(|&c| !schema.is_solved(c))
            .collect();
    }

    /// Computes only the columns in `wanted` and what they depend on, plus what the window
    /// summary needs; every other solved column holds NaN. The default is every column.
    ///
    /// Dependencies: a mass's acceleration needs the forces of the links acting on it, so
    /// the displacement and velocity of both ends of each; a link's relative displacement
    /// needs its ends' displacements, the strain the abdomen's and the pelvis's. The
    /// [`WindowSummary`] needs every link's relative displacement and the strain, so those,
    /// and every displacement, are always computed. What is skipped: the output map's
    /// velocity rows, the link forces and the accelerations nobody needs. Columns the
    /// solver copies (`t_s`, the road, a driven model's drive acceleration) are always
    /// written; unsolved and passthrough columns (measured channels, GPS) are not its
    /// business. A computed column is bit for bit what the full computation gives.
    pub fn set_columns(&mut self, wanted: &ColumnSet) {
        let n = self.n;
        self.acc_on = (0..n).map(|i| wanted.contains(self.acc_col[i])).collect();
        self.force_on = vec![false; self.links.len()];
        for i in (0..n).filter(|&i| self.acc_on[i]) {
            for &(j, _) in &self.mass_terms[self.mass_term_at[i]..self.mass_term_at[i + 1]] {
                self.force_on[j] = true;
            }
        }
        self.vel_on = (0..n).map(|i| wanted.contains(self.vel_col[i])).collect();
        for (op, _) in self.links.iter().zip(&self.force_on).filter(|(_, on)| **on) {
            for e in [op.a, op.b] {
                if let End::Mass(m) = e {
                    self.vel_on[m] = true;
                }
            }
        }
        self.map_rows = (0..n)
            .chain((0..n).filter(|&i| self.vel_on[i]).map(|i| n + i))
            .collect();
        // The output map's packed coefficients follow the rows.
        self.map = crate::kernel::MapPlan::default();
        self.update_off_cols();
    }

    /// The columns this solver writes with values: the closure of what
    /// [`Solver::set_columns`] asked for, plus the columns it always writes (`t_s`, the
    /// solved road columns, every displacement, link and strain column, a driven model's
    /// drive acceleration). Unsolved and passthrough columns are never in it.
    pub fn computed_columns(&self) -> ColumnSet {
        let schema = &*self.schema;
        let mut set = ColumnSet::none(schema);
        for c in [
            ResponseSchema::COL_T,
            ResponseSchema::COL_FRONT,
            ResponseSchema::COL_REAR,
            schema.col_strain(),
        ] {
            if schema.is_solved(c) {
                set.insert(c);
            }
        }
        for i in 0..self.n {
            set.insert(self.disp_col[i]);
            if self.vel_on[i] {
                set.insert(self.vel_col[i]);
            }
            if self.acc_on[i] {
                set.insert(self.acc_col[i]);
            }
        }
        let first_link = schema.col_link(0);
        for &j in &self.link_rel {
            set.insert(first_link + j);
        }
        if let Some(c) = self.drive_acc_col {
            set.insert(c);
        }
        set
    }

    /// The solved columns [`Solver::set_columns`] left out (NaN every window).
    fn update_off_cols(&mut self) {
        let on = self.computed_columns();
        let schema = &*self.schema;
        self.off_cols = (0..schema.columns.len())
            .filter(|&c| schema.is_solved(c) && !on.contains(c))
            .filter(|&c| c <= schema.col_strain())
            .collect();
    }

    /// True for a model driven at a mass: `front_m` is then the drive acceleration (m/s²)
    /// and `rear_m` must be zeros.
    pub fn is_driven(&self) -> bool {
        self.drive_acc_col.is_some()
    }

    /// The mode actually in use.
    pub fn mode(&self) -> SolverMode {
        match self.kernel {
            Kernel::Modal(_) => SolverMode::Modal,
            Kernel::Dense(_) => SolverMode::Dense,
        }
    }

    /// Why modal form was refused, if it was requested and the dense update is used instead.
    pub fn modal_fallback(&self) -> Option<&ModalError> {
        self.fallback.as_ref()
    }

    /// The response layout a solver of `model` produces (before
    /// [`Solver::with_measured`]): known before the sample period is.
    pub fn schema_for(model: &Model) -> ResponseSchema {
        schema_of(model)
    }

    /// The response table layout.
    pub fn schema(&self) -> Arc<ResponseSchema> {
        self.schema.clone()
    }

    /// Sample period, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Windows processed so far.
    pub fn windows_done(&self) -> u64 {
        self.window
    }

    /// Physical state `[y_1..y_n, dy_1..dy_n]` at the last processed sample (before the
    /// first sample: the explicit initial state, else zeros).
    pub fn state(&self) -> Vec<f64> {
        match &self.kernel {
            Kernel::Modal(m) => matvec(&m.t, 2 * self.n, &self.state),
            Kernel::Dense(_) => self.state.clone(),
        }
    }

    fn to_internal(&self, x: &[f64]) -> Vec<f64> {
        match &self.kernel {
            Kernel::Modal(m) => matvec(&m.t_inv, 2 * self.n, x),
            Kernel::Dense(_) => x.to_vec(),
        }
    }

    fn initial_state(&self, r0: [f64; 2]) -> Vec<f64> {
        let ns = 2 * self.n;
        match &self.init {
            InitialState::StaticEquilibrium => {
                let mut x = vec![0.0; ns];
                for (i, g) in self.static_gain.iter().enumerate() {
                    x[i] = g[0] * r0[0] + g[1] * r0[1];
                }
                self.to_internal(&x)
            }
            InitialState::AtRest => vec![0.0; ns],
            InitialState::Explicit(_) => self.state.clone(),
        }
    }

    fn validate(&self, t_s: &[f64], front_m: &[f64], rear_m: &[f64]) -> Result<(), SolverError> {
        if t_s.len() != front_m.len() || t_s.len() != rear_m.len() {
            return Err(SolverError::LengthMismatch {
                t: t_s.len(),
                front: front_m.len(),
                rear: rear_m.len(),
            });
        }
        if t_s.is_empty() {
            return Err(SolverError::EmptyWindow);
        }
        let names = if self.is_driven() {
            ["t_s", "drive_acc_m_s2", "zeros"]
        } else {
            ["t_s", "front_m", "rear_m"]
        };
        for (column, v) in names.into_iter().zip([t_s, front_m, rear_m]) {
            // Branch-free scan first (vectorises); locate the offender only on failure.
            if v.iter().fold(true, |ok, x| ok & x.is_finite()) {
                continue;
            }
            if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                return Err(SolverError::NonFinite {
                    column,
                    index,
                    value: v[index],
                });
            }
        }
        let tol = DT_REL_TOL * self.dt_s;
        let check = |index: usize, dt: f64| {
            if (dt - self.dt_s).abs() > tol {
                Err(SolverError::DtMismatch {
                    index,
                    dt_s: dt,
                    expected_s: self.dt_s,
                })
            } else {
                Ok(())
            }
        };
        if self.started {
            check(0, t_s[0] - self.last_t_s)?;
        }
        let steps_ok = t_s.windows(2).fold(true, |ok, w| {
            ok & ((w[1] - w[0]) - self.dt_s).abs().le(&tol)
        });
        if !steps_ok {
            for i in 1..t_s.len() {
                check(i, t_s[i] - t_s[i - 1])?;
            }
        }
        Ok(())
    }

    /// Processes one window; returns its response rows and summary.
    pub fn process(
        &mut self,
        t_s: &[f64],
        front_m: &[f64],
        rear_m: &[f64],
    ) -> Result<(ResponseChunk, WindowSummary), SolverError> {
        let mut out = ResponseChunk::with_capacity(self.schema.clone(), t_s.len());
        let summary = self.process_into(t_s, front_m, rear_m, &mut out)?;
        Ok((out, summary))
    }

    /// Like [`Solver::process`] but reuses `out`'s buffers (no allocation once they have
    /// grown). `out` is given this solver's schema and every column the window's length,
    /// and every row is overwritten; a chunk reused for windows of one length is written
    /// once per window (a fresh or shorter one is zero-filled first). On error nothing
    /// changes.
    pub fn process_into(
        &mut self,
        t_s: &[f64],
        front_m: &[f64],
        rear_m: &[f64],
        out: &mut ResponseChunk,
    ) -> Result<WindowSummary, SolverError> {
        self.validate(t_s, front_m, rear_m)?;
        if !Arc::ptr_eq(&out.schema, &self.schema) {
            out.schema = self.schema.clone();
        }
        // Every column takes the window's length (no writes when a reused buffer already
        // has it), and the blocks then overwrite every row of every column.
        out.columns.resize_with(self.schema.columns.len(), Vec::new);
        for c in &mut out.columns {
            c.resize(t_s.len(), 0.0);
        }
        out.columns[ResponseSchema::COL_T].copy_from_slice(t_s);
        out.columns[ResponseSchema::COL_FRONT].copy_from_slice(front_m);
        out.columns[ResponseSchema::COL_REAR].copy_from_slice(rear_m);
        if let Some(col) = self.drive_acc_col {
            out.columns[col].copy_from_slice(front_m);
        }
        for &col in self.nan_cols.iter().chain(&self.off_cols) {
            out.columns[col].fill(f64::NAN);
        }
        let summary = self.run_window(front_m, rear_m, out);
        self.last_t_s = t_s[t_s.len() - 1];
        self.window += 1;
        Ok(summary)
    }
}
