//! Which build of the block kernel this process runs, and a process-wide ceiling on it (for
//! benches comparing kernels).

use std::sync::atomic::{AtomicU8, Ordering};

use crate::solver::Isa;

/// The highest level any solver of this process may run, as [`Isa::code`] (`u8::MAX`: no
/// ceiling, the detected level).
static CEILING: AtomicU8 = AtomicU8::new(u8::MAX);

impl Isa {
    fn code(self) -> u8 {
        match self {
            Isa::Portable => 0,
            Isa::Avx2 => 1,
            Isa::Avx2Fma => 2,
            Isa::Avx512 => 3,
        }
    }

    /// The process's ceiling ([`force_simd_level`]); the detected level when none is set.
    pub(crate) fn ceiling() -> Isa {
        match CEILING.load(Ordering::Relaxed) {
            0 => Isa::Portable,
            1 => Isa::Avx2,
            2 => Isa::Avx2Fma,
            3 => Isa::Avx512,
            _ => Isa::detected(),
        }
    }

    /// The level solvers of this process run: the detected one, or the ceiling below it.
    pub(crate) fn running() -> Isa {
        Isa::detected().min(Isa::ceiling())
    }

    /// The public name of a level: "avx512", "avx2" (with or without FMA), "portable".
    fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2Fma | Isa::Avx2 => "avx2",
            Isa::Portable => "portable",
        }
    }
}

/// The kernel this process's solvers run: "avx512" (AVX-512F lane kernel), "avx2" (AVX2,
/// with the FMA lane kernel when the CPU has FMA) or "portable" (baseline code).
/// The level detected from the CPU, or the lower one [`force_simd_level`] set.
pub fn simd_level() -> &'static str {
    Isa::running().name()
}

/// Why [`force_simd_level`] refused a level.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SimdLevelError {
    /// Not one of "avx512", "avx2", "portable".
    #[error("unknown SIMD level {0:?} (expected avx512, avx2 or portable)")]
    Unknown(String),
    /// Above what this CPU runs.
    #[error("SIMD level {requested} is not available on this CPU (best: {available})")]
    Unsupported {
        /// The level asked for.
        requested: &'static str,
        /// The best level this CPU runs.
        available: &'static str,
    },
}

/// Makes every solver of this process (existing ones from their next window) run the kernel
/// `name` ("avx512", "avx2" or "portable"), for benches comparing kernels. It only lowers
/// the level below what the CPU runs: a level the CPU lacks is an error and changes
/// nothing; naming the detected level lifts an earlier ceiling. "avx2" keeps fused
/// multiply-adds (and the AVX2 lane kernel) where the CPU has FMA. Results differ between
/// builds only as documented for [`crate::Solver`] (fused against separate multiply-add).
pub fn force_simd_level(name: &str) -> Result<(), SimdLevelError> {
    let detected = Isa::detected();
    let level = match name {
        "avx512" => Isa::Avx512,
        "avx2" => detected.clamp(Isa::Avx2, Isa::Avx2Fma),
        "portable" => Isa::Portable,
        other => return Err(SimdLevelError::Unknown(other.to_string())),
    };
    if level > detected {
        return Err(SimdLevelError::Unsupported {
            requested: level.name(),
            available: detected.name(),
        });
    }
    CEILING.store(level.code(), Ordering::Relaxed);
    Ok(())
}
