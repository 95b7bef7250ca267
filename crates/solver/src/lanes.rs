//! The modal recurrence with the modes side by side in vector lanes, one build per vector
//! width: [`avx512`] (eight lanes, AVX-512F) and [`avx2`] (four lanes, AVX2 with FMA).
//!
//! Both advance every mode of one block with the forcing computed on the fly from the four
//! road values and the state in registers, leave each sample's vectors in a staging
//! buffer, and hand the output map the samples of every modal row through a small tile
//! (register transposes of 8 × 8 or 4 × 4 lanes). Per lane the operations and their order
//! equal the scalar fused kernels ([`crate::kernel::forcing`], then
//! [`crate::kernel::recur_pairs`] or [`crate::kernel::recur_reals`] with
//! [`crate::kernel::Fused`]), so both builds give the AVX2+FMA scalar build's result bit
//! for bit.

pub(crate) mod avx2;
pub(crate) mod avx512;
