//! Real block-diagonal (modal) form of the discrete update.
//!
//! Eigenvalues of A come from nalgebra's real Schur decomposition; eigenvectors from inverse
//! iteration with a complex LU of `(A − μI)`, μ a hair off the eigenvalue. A complex pair
//! `λ = σ ± jω` with eigenvector `v = v_r ± j v_i` contributes two real columns `[v_r, v_i]` to
//! the modal matrix T, on which A acts as the 2 × 2 block `[[σ, ω], [−ω, σ]]`; a real
//! eigenvalue contributes one column. Pairs come first, then real modes.

use nalgebra::{Complex, DMatrix, DVector};

use crate::Discretization;

/// Why the modal form was not used (the solver then falls back to the dense update).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModalError {
    /// Two eigenvalues (nearly) coincide; the eigenvector basis may be defective.
    #[error("eigenvalues {0} and {1} nearly coincide")]
    RepeatedEigenvalue(Complex<f64>, Complex<f64>),
    /// Inverse iteration failed or its residual was too large.
    #[error("eigenvector for {0} did not converge (relative residual {1:e})")]
    Eigenvector(Complex<f64>, f64),
    /// T is (numerically) singular or ill-conditioned.
    #[error("modal basis ill-conditioned (‖T T⁻¹ − I‖ = {0:e})")]
    IllConditioned(f64),
    /// The discrete update is not block-diagonal in the computed basis.
    #[error("discrete update not block-diagonal in the modal basis (off-block {0:e})")]
    NotBlockDiagonal(f64),
}

/// The discrete update in modal coordinates `z = T⁻¹ x`:
/// `z_{n+1} = Λ z_n + h0 r_n + h1 r_{n+1}`, `x = T z`.
#[derive(Clone, Debug)]
pub struct ModalForm {
    /// Number of complex-conjugate pairs (states `2p`, `2p+1`).
    pub n_pairs: usize,
    /// Per pair, the 2 × 2 block of Λ row-major `[l00, l01, l10, l11]`.
    pub pair_blocks: Vec<[f64; 4]>,
    /// Per real mode (states `2 n_pairs ..`), its diagonal entry of Λ.
    pub real_diag: Vec<f64>,
    /// Per modal state, `[h0_front, h0_rear, h1_front, h1_rear]`.
    pub input: Vec<[f64; 4]>,
    /// Modal matrix T (physical from modal), 2n × 2n.
    pub t: DMatrix<f64>,
    /// Its inverse.
    pub t_inv: DMatrix<f64>,
}

fn inverse_iteration(
    a: &DMatrix<Complex<f64>>,
    lambda: Complex<f64>,
) -> Option<(DVector<Complex<f64>>, f64)> {
    let ns = a.nrows();
    let scale = lambda.norm().max(1.0);
    let mu = lambda + Complex::new(1e-11, 1e-11) * scale;
    let shifted = a - DMatrix::<Complex<f64>>::identity(ns, ns) * mu;
    let lu = shifted.lu();
    let mut v = DVector::from_fn(ns, |i, _| {
        Complex::new(1.0 + 0.1 * i as f64, 0.3 - 0.05 * i as f64)
    });
    for _ in 0..4 {
        let w = lu.solve(&v)?;
        let nrm = w.norm();
        if !(nrm.is_finite() && nrm > 0.0) {
            return None;
        }
        v = w / Complex::new(nrm, 0.0);
    }
    let anorm = a.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let res = (a * &v - &v * lambda).norm() / (anorm.max(scale));
    Some((v, res))
}

impl ModalForm {
    /// Builds the modal form of `disc` for the continuous system matrix `a`.
    pub fn new(a: &DMatrix<f64>, disc: &Discretization) -> Result<Self, ModalError> {
        let ns = a.nrows();
        let eig = a.complex_eigenvalues();
        let ev: Vec<Complex<f64>> = eig.iter().copied().collect();
        for i in 0..ns {
            for j in i + 1..ns {
                let d = (ev[i] - ev[j]).norm();
                if d <= 1e-8 * ev[i].norm().max(ev[j].norm()).max(1e-300) {
                    return Err(ModalError::RepeatedEigenvalue(ev[i], ev[j]));
                }
            }
        }
        let mut pairs: Vec<Complex<f64>> = ev.iter().copied().filter(|l| l.im > 0.0).collect();
        let mut reals: Vec<f64> = ev.iter().filter(|l| l.im == 0.0).map(|l| l.re).collect();
        pairs.sort_by(|x, y| x.norm().total_cmp(&y.norm()));
        reals.sort_by(|x, y| y.total_cmp(x));
        let ac = a.map(|v| Complex::new(v, 0.0));
        let mut t = DMatrix::zeros(ns, ns);
        let mut col = 0;
        for &l in &pairs {
            let (v, res) = inverse_iteration(&ac, l).ok_or(ModalError::Eigenvector(l, f64::NAN))?;
            if res > 1e-10 {
                return Err(ModalError::Eigenvector(l, res));
            }
            for i in 0..ns {
                t[(i, col)] = v[i].re;
                t[(i, col + 1)] = v[i].im;
            }
            col += 2;
        }
        for &r in &reals {
            let l = Complex::new(r, 0.0);
            let (v, res) = inverse_iteration(&ac, l).ok_or(ModalError::Eigenvector(l, f64::NAN))?;
            // Rotate so the largest component is real, then keep the real part.
            let (imax, _) = v.iter().enumerate().fold((0, 0.0), |(bi, bn), (i, z)| {
                if z.norm() > bn {
                    (i, z.norm())
                } else {
                    (bi, bn)
                }
            });
            let rot = v[imax].conj() / v[imax].norm();
            let vr: Vec<f64> = v.iter().map(|z| (z * rot).re).collect();
            let nrm = vr.iter().map(|x| x * x).sum::<f64>().sqrt();
            if res > 1e-10 || nrm.is_nan() || nrm <= 0.5 {
                return Err(ModalError::Eigenvector(l, res));
            }
            for (i, x) in vr.iter().enumerate() {
                t[(i, col)] = x / nrm;
            }
            col += 1;
        }
        if col != ns {
            return Err(ModalError::IllConditioned(f64::INFINITY));
        }
        let t_inv = t
            .clone()
            .try_inverse()
            .ok_or(ModalError::IllConditioned(f64::INFINITY))?;
        let id_err = (&t * &t_inv - DMatrix::<f64>::identity(ns, ns)).abs().max();
        if id_err.is_nan() || id_err >= 1e-8 {
            return Err(ModalError::IllConditioned(id_err));
        }
        let lam = &t_inv * &disc.ad * &t;
        let n_pairs = pairs.len();
        let mut pair_blocks = Vec::with_capacity(n_pairs);
        let mut real_diag = Vec::with_capacity(reals.len());
        let mut off: f64 = 0.0;
        for i in 0..ns {
            for j in 0..ns {
                let same_block = if i < 2 * n_pairs && j < 2 * n_pairs {
                    i / 2 == j / 2
                } else {
                    i == j
                };
                if !same_block {
                    off = off.max(lam[(i, j)].abs());
                }
            }
        }
        let lam_max = lam.abs().max();
        if off.is_nan() || off > 1e-9 * lam_max {
            return Err(ModalError::NotBlockDiagonal(off / lam_max));
        }
        for p in 0..n_pairs {
            let (i, j) = (2 * p, 2 * p + 1);
            pair_blocks.push([lam[(i, i)], lam[(i, j)], lam[(j, i)], lam[(j, j)]]);
        }
        for k in 2 * n_pairs..ns {
            real_diag.push(lam[(k, k)]);
        }
        let h0 = &t_inv * &disc.g0;
        let h1 = &t_inv * &disc.g1;
        let input = (0..ns)
            .map(|k| [h0[(k, 0)], h0[(k, 1)], h1[(k, 0)], h1[(k, 1)]])
            .collect();
        Ok(Self {
            n_pairs,
            pair_blocks,
            real_diag,
            input,
            t,
            t_inv,
        })
    }
}
