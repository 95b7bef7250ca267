//! Exact discretisation for piecewise-linear (first-order-hold) sampled road input.

use nalgebra::DMatrix;
use wheelvib_model::Model;

use crate::SolverError;

/// Exact one-sample update for road input that is linear between samples:
/// `x_{n+1} = ad x_n + g0 r_n + g1 r_{n+1}` with `r = [front, rear]` road displacements and
/// `x = [y_1..y_n, dy_1..dy_n]` (the model's state ordering).
///
/// Computed once per sample period by Van Loan's method: the augmented matrix
/// `F = [[A, B_k, B_c], [0, 0, I], [0, 0, 0]]` (state `[x, r, dr/dt]`, with `B_k`, `B_c` the
/// displacement and rate columns of B) is exponentiated over `dt_s` (nalgebra's
/// scaling-and-squaring Padé(13)); its blocks give `ad = Φ11`, and, since
/// `dr/dt = (r_{n+1} − r_n) / dt` on the interval, `g0 = Φ12 − Φ13 / dt`, `g1 = Φ13 / dt`.
#[derive(Clone, Debug, PartialEq)]
pub struct Discretization {
    /// Sample period, s.
    pub dt_s: f64,
    /// State transition `e^{A dt}`, 2n × 2n.
    pub ad: DMatrix<f64>,
    /// Weight of the road sample at the start of the interval, 2n × 2.
    pub g0: DMatrix<f64>,
    /// Weight of the road sample at the end of the interval, 2n × 2.
    pub g1: DMatrix<f64>,
}

impl Discretization {
    /// Discretises `model` for sample period `dt_s` (positive, finite).
    pub fn new(model: &Model, dt_s: f64) -> Result<Self, SolverError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(SolverError::BadDt { dt_s });
        }
        let ss = model.state_space();
        let ns = ss.a.nrows();
        let dim = ns + 4;
        let mut f = DMatrix::zeros(dim, dim);
        f.view_mut((0, 0), (ns, ns)).copy_from(&ss.a);
        f.view_mut((0, ns), (ns, 4)).copy_from(&ss.b);
        f[(ns, ns + 2)] = 1.0;
        f[(ns + 1, ns + 3)] = 1.0;
        let phi = (f * dt_s).exp();
        let ad = phi.view((0, 0), (ns, ns)).into_owned();
        let phi12 = phi.view((0, ns), (ns, 2)).into_owned();
        let phi13 = phi.view((0, ns + 2), (ns, 2)).into_owned();
        let g1 = &phi13 / dt_s;
        let g0 = phi12 - &g1;
        Ok(Self { dt_s, ad, g0, g1 })
    }

    /// One exact step: the state at the end of an interval that starts in `x` with road
    /// `r0` and ends with road `r1`.
    pub fn step(&self, x: &[f64], r0: [f64; 2], r1: [f64; 2]) -> Vec<f64> {
        let ns = self.ad.nrows();
        (0..ns)
            .map(|i| {
                let mut acc = 0.0;
                for (k, xk) in x.iter().enumerate() {
                    acc += self.ad[(i, k)] * xk;
                }
                acc + self.g0[(i, 0)] * r0[0]
                    + self.g0[(i, 1)] * r0[1]
                    + self.g1[(i, 0)] * r1[0]
                    + self.g1[(i, 1)] * r1[1]
            })
            .collect()
    }
}
