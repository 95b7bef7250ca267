//! Data-quality checks for wheelchair-vibration recordings: sensor orientation, a
//! streaming Welch spectrum, and findings (aliasing, repeated samples, clipping, missing
//! gravity, wrong up axis). Pure computation: no I/O, bounded memory.

pub mod findings;
pub mod orient;
pub mod spectrum;
#[cfg(test)]
mod test_rng;

pub use findings::{
    BODY_BAND_HZ, ClipStats, Finding, FindingKind, QualityError, QualityOptions, QualityScan,
};
pub use orient::{
    DeviceAxis, OrientError, Rotation, STANDARD_GRAVITY_M_S2, gravity_rotation, nearest_up_axis,
    tilt_deg, up_axis_rotation,
};
pub use spectrum::{SpectrumError, Welch, default_nfft};
