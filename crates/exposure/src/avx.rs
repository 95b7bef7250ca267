//! The crate's two 256-bit memory moves, for its AVX and AVX2 loops (`shock::Cascade`,
//! the weighting lanes' transposes): four `f64` of a slice into a vector and back, the
//! slice's length checked, so that the loops themselves need no `unsafe`.

use std::arch::x86_64::{__m256d, _mm256_loadu_pd, _mm256_storeu_pd};

/// The first four values of `x` (panics if it has fewer).
#[target_feature(enable = "avx")]
pub(crate) fn load4(x: &[f64]) -> __m256d {
    let x = &x[..4];
    // SAFETY: `x` holds the four f64 the load reads.
    #[allow(unsafe_code)]
    unsafe {
        _mm256_loadu_pd(x.as_ptr())
    }
}

/// `v` into the first four values of `x` (panics if it has fewer).
#[target_feature(enable = "avx")]
pub(crate) fn store4(v: __m256d, x: &mut [f64]) {
    let x = &mut x[..4];
    // SAFETY: `x` holds the four f64 the store writes.
    #[allow(unsafe_code)]
    unsafe {
        _mm256_storeu_pd(x.as_mut_ptr(), v)
    }
}
