//! The streaming solver: windows of road samples in, every response column out.

// The numerical kernels index several parallel buffers by the same loop variable on purpose.
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use nalgebra::DVector;
use wheelvib_model::{LinkEnd, Model};

use crate::modal::{ModalError, ModalForm};
use crate::summary::summarize;
use crate::{Discretization, ResponseChunk, ResponseSchema, SolverError, WindowSummary};

/// Samples processed per inner block (scratch buffers hold one block).
const BLK: usize = 128;
/// Samples per register-blocked chunk of the output map.
const LANES: usize = 8;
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
}

#[derive(Clone, Copy, Debug)]
struct LinkOp {
    a: End,
    b: End,
    k: f64,
    c: f64,
}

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
    acc: Vec<f64>,
    rel: Vec<f64>,
    force: Vec<f64>,
    strain: Vec<f64>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        let ns = 2 * n;
        Self {
            prev_f: vec![0.0; BLK],
            prev_r: vec![0.0; BLK],
            rate_f: vec![0.0; BLK],
            rate_r: vec![0.0; BLK],
            forcing: vec![0.0; ns * BLK],
            z: vec![0.0; ns * BLK],
            x: vec![0.0; ns * BLK],
            acc: vec![0.0; n * BLK],
            rel: vec![0.0; BLK],
            force: vec![0.0; BLK],
            strain: vec![0.0; BLK],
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
/// occurrence, the dominant frequency by the spectral r.m.s. frequency of the window
/// ([`crate::summary::dominant_freq_rms`]: exact for a sine, one vectorised pass), and the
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
    inv_mass: Vec<f64>,
    strain_pair: Option<(usize, usize)>,
    strain_len_m: f64,
    started: bool,
    prev_road: [f64; 2],
    last_t_s: f64,
    window: u64,
    /// Modal state (modal kernel) or physical state (dense kernel).
    state: Vec<f64>,
    scratch: Scratch,
    /// Run the AVX2 build of the block kernel (CPU support detected at construction).
    use_avx2: bool,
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
        };
        let links = model
            .links()
            .iter()
            .map(|l| LinkOp {
                a: end(l.a),
                b: end(l.b),
                k: l.k_n_m,
                c: l.c_n_s_m,
            })
            .collect();
        let schema = Arc::new(ResponseSchema::new(
            model.mass_names().to_vec(),
            model.link_names().to_vec(),
        ));
        let mut s = Self {
            schema,
            n,
            dt_s,
            init,
            static_gain,
            kernel,
            fallback,
            links,
            inv_mass: model.masses_kg().iter().map(|m| 1.0 / m).collect(),
            strain_pair: model.abdomen_index().zip(model.pelvis_index()),
            strain_len_m: model.abdomen_pelvis_length_m(),
            started: false,
            prev_road: [0.0; 2],
            last_t_s: f64::NAN,
            window: 0,
            state: vec![0.0; ns],
            scratch: Scratch::new(n),
            use_avx2: detect_avx2(),
        };
        if let InitialState::Explicit(x0) = &s.init {
            s.state = s.to_internal(x0);
        }
        Ok(s)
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
        for (column, v) in [("t_s", t_s), ("front_m", front_m), ("rear_m", rear_m)] {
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
        for i in 1..t_s.len() {
            check(i, t_s[i] - t_s[i - 1])?;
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
    /// grown). `out` is cleared and given this solver's schema. On error nothing changes.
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
        out.columns.resize_with(self.schema.columns.len(), Vec::new);
        for c in &mut out.columns {
            c.clear();
            c.reserve(t_s.len());
        }
        out.columns[ResponseSchema::COL_T].extend_from_slice(t_s);
        out.columns[ResponseSchema::COL_FRONT].extend_from_slice(front_m);
        out.columns[ResponseSchema::COL_REAR].extend_from_slice(rear_m);
        let mut start = 0;
        while start < t_s.len() {
            let end = (start + BLK).min(t_s.len());
            self.block(&front_m[start..end], &rear_m[start..end], out);
            start = end;
        }
        self.last_t_s = t_s[t_s.len() - 1];
        let summary = summarize(out, self.window);
        self.window += 1;
        Ok(summary)
    }

    /// One block of at most `BLK` samples, with AVX2 code generation when the CPU has it.
    ///
    /// Both versions perform the same IEEE operations in the same order (no fused
    /// multiply-add: Rust never contracts `a * b + c`), so they give bit-identical results;
    /// AVX2 only widens the vectors of the output map and the per-link loops.
    #[allow(unsafe_code)]
    fn block(&mut self, rf: &[f64], rr: &[f64], out: &mut ResponseChunk) {
        #[cfg(target_arch = "x86_64")]
        if self.use_avx2 {
            // SAFETY: `use_avx2` is only true when `is_x86_feature_detected!("avx2")` said
            // the CPU supports AVX2 (set in `with_mode`), which is `block_avx2`'s only
            // requirement.
            unsafe { self.block_avx2(rf, rr, out) };
            return;
        }
        self.block_generic(rf, rr, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn block_avx2(&mut self, rf: &[f64], rr: &[f64], out: &mut ResponseChunk) {
        self.block_generic(rf, rr, out);
    }

    /// Turns the AVX2 path off (for the test that compares both paths).
    #[cfg(test)]
    pub(crate) fn set_avx2(&mut self, on: bool) {
        self.use_avx2 = on && self.use_avx2;
    }

    #[inline(always)]
    fn block_generic(&mut self, rf: &[f64], rr: &[f64], out: &mut ResponseChunk) {
        let len = rf.len();
        let n = self.n;
        let ns = 2 * n;
        // First sample of the stream: the initial state, no step.
        let first = !self.started;
        if first {
            let r0 = [rf[0], rr[0]];
            self.state = self.initial_state(r0);
            self.prev_road = r0;
            self.started = true;
        }
        let s0 = usize::from(first);
        let sc = &mut self.scratch;
        // Previous road samples and road rates.
        let inv_dt = 1.0 / self.dt_s;
        sc.prev_f[0] = self.prev_road[0];
        sc.prev_r[0] = self.prev_road[1];
        sc.prev_f[1..len].copy_from_slice(&rf[..len - 1]);
        sc.prev_r[1..len].copy_from_slice(&rr[..len - 1]);
        for s in 0..len {
            sc.rate_f[s] = (rf[s] - sc.prev_f[s]) * inv_dt;
            sc.rate_r[s] = (rr[s] - sc.prev_r[s]) * inv_dt;
        }
        if first {
            sc.rate_f[0] = 0.0;
            sc.rate_r[0] = 0.0;
        }
        let input = match &self.kernel {
            Kernel::Modal(m) => &m.input,
            Kernel::Dense(d) => &d.input,
        };
        for (k, h) in input.iter().enumerate() {
            let f = &mut sc.forcing[k * BLK..k * BLK + len];
            let (pf, pr) = (&sc.prev_f[..len], &sc.prev_r[..len]);
            for s in 0..len {
                f[s] = h[0] * pf[s] + h[1] * pr[s] + h[2] * rf[s] + h[3] * rr[s];
            }
        }
        let z = &mut self.state;
        match &self.kernel {
            Kernel::Modal(m) => {
                if first {
                    for k in 0..ns {
                        sc.z[k * BLK] = z[k];
                    }
                }
                let np = m.n_pairs;
                for s in s0..len {
                    for (p, bl) in m.pair_blocks.iter().enumerate() {
                        let i = 2 * p;
                        let (a, b) = (z[i], z[i + 1]);
                        let na = bl[0] * a + bl[1] * b + sc.forcing[i * BLK + s];
                        let nb = bl[2] * a + bl[3] * b + sc.forcing[(i + 1) * BLK + s];
                        z[i] = na;
                        z[i + 1] = nb;
                        sc.z[i * BLK + s] = na;
                        sc.z[(i + 1) * BLK + s] = nb;
                    }
                    for (r, d) in m.real_diag.iter().enumerate() {
                        let k = 2 * np + r;
                        let v = d * z[k] + sc.forcing[k * BLK + s];
                        z[k] = v;
                        sc.z[k * BLK + s] = v;
                    }
                }
                output_map(&m.t, ns, &sc.z, &mut sc.x, len);
            }
            Kernel::Dense(d) => {
                if first {
                    for k in 0..ns {
                        sc.x[k * BLK] = z[k];
                    }
                }
                let mut next = vec![0.0; ns];
                for s in s0..len {
                    for (i, nx) in next.iter_mut().enumerate() {
                        let row = &d.ad[i * ns..(i + 1) * ns];
                        let mut acc = 0.0;
                        for (a, x) in row.iter().zip(z.iter()) {
                            acc += a * x;
                        }
                        *nx = acc + sc.forcing[i * BLK + s];
                    }
                    z.copy_from_slice(&next);
                    for k in 0..ns {
                        sc.x[k * BLK + s] = z[k];
                    }
                }
            }
        }
        self.prev_road = [rf[len - 1], rr[len - 1]];

        // Accelerations and link relative displacements.
        for a in &mut sc.acc[..n * BLK] {
            *a = 0.0;
        }
        for (j, op) in self.links.iter().enumerate() {
            let disp = |e: End| -> (&[f64], &[f64]) {
                match e {
                    End::Mass(i) => (
                        &sc.x[i * BLK..i * BLK + len],
                        &sc.x[(n + i) * BLK..(n + i) * BLK + len],
                    ),
                    End::Road(0) => (rf, &sc.rate_f[..len]),
                    End::Road(_) => (rr, &sc.rate_r[..len]),
                }
            };
            let (ya, va) = disp(op.a);
            let (yb, vb) = disp(op.b);
            let rel = &mut sc.rel[..len];
            let force = &mut sc.force[..len];
            for s in 0..len {
                let d = ya[s] - yb[s];
                rel[s] = d;
                force[s] = op.k * d + op.c * (va[s] - vb[s]);
            }
            out.columns[self.schema.col_link(j)].extend_from_slice(rel);
            if let End::Mass(i) = op.a {
                for (acc, f) in sc.acc[i * BLK..i * BLK + len].iter_mut().zip(force.iter()) {
                    *acc -= f;
                }
            }
            if let End::Mass(i) = op.b {
                for (acc, f) in sc.acc[i * BLK..i * BLK + len].iter_mut().zip(force.iter()) {
                    *acc += f;
                }
            }
        }
        for i in 0..n {
            let im = self.inv_mass[i];
            let acc = &mut sc.acc[i * BLK..i * BLK + len];
            for a in acc.iter_mut() {
                *a *= im;
            }
            out.columns[self.schema.col_disp(i)].extend_from_slice(&sc.x[i * BLK..i * BLK + len]);
            out.columns[self.schema.col_vel(i)]
                .extend_from_slice(&sc.x[(n + i) * BLK..(n + i) * BLK + len]);
            out.columns[self.schema.col_acc(i)].extend_from_slice(acc);
        }
        let strain = &mut sc.strain[..len];
        match self.strain_pair {
            Some((ab, pe)) => {
                let ya = &sc.x[ab * BLK..ab * BLK + len];
                let yp = &sc.x[pe * BLK..pe * BLK + len];
                for s in 0..len {
                    strain[s] = (ya[s] - yp[s]) / self.strain_len_m;
                }
            }
            None => strain.fill(f64::NAN),
        }
        out.columns[self.schema.col_strain()].extend_from_slice(strain);
    }
}

fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `x[i][s] = Σ_k t[i][k] z[k][s]` for one block, summed over k in fixed order (from 0.0,
/// k = 0, 1, ...) for every sample, so the result does not depend on where a sample falls
/// in a block. Four outputs and `LANES` samples at a time keep their accumulators in
/// registers and share each load of z; the remainder uses the same operation order.
#[inline(always)]
fn output_map(t: &[f64], ns: usize, z: &[f64], x: &mut [f64], len: usize) {
    let mut i = 0;
    while i + 4 <= ns {
        output_rows::<4>(t, ns, i, z, x, len);
        i += 4;
    }
    while i < ns {
        output_rows::<1>(t, ns, i, z, x, len);
        i += 1;
    }
}

#[inline(always)]
fn output_rows<const R: usize>(
    t: &[f64],
    ns: usize,
    i0: usize,
    z: &[f64],
    x: &mut [f64],
    len: usize,
) {
    let rows: [&[f64]; R] = std::array::from_fn(|r| &t[(i0 + r) * ns..(i0 + r + 1) * ns]);
    let mut s = 0;
    while s + LANES <= len {
        let mut acc = [[0.0f64; LANES]; R];
        for k in 0..ns {
            let zk = &z[k * BLK + s..k * BLK + s + LANES];
            for r in 0..R {
                let c = rows[r][k];
                for l in 0..LANES {
                    acc[r][l] += c * zk[l];
                }
            }
        }
        for (r, a) in acc.iter().enumerate() {
            let o = (i0 + r) * BLK + s;
            x[o..o + LANES].copy_from_slice(a);
        }
        s += LANES;
    }
    for s in s..len {
        for (r, row) in rows.iter().enumerate() {
            let mut acc = 0.0;
            for (k, &c) in row.iter().enumerate() {
                acc += c * z[k * BLK + s];
            }
            x[(i0 + r) * BLK + s] = acc;
        }
    }
}
