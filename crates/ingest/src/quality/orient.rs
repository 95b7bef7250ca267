//! Sensor orientation: proper rotations taking a device (sensor) frame onto the chair frame.
//!
//! The chair frame is x forward, y left, z up. Every rotation here is `chair_from_sensor`:
//! `v_chair = m · v_sensor`. Its rows are the chair axes written in sensor coordinates
//! (row 0 = chair +x, row 1 = chair +y, row 2 = chair +z).
//!
//! A resting accelerometer reads the gravity *reaction*, which points up; the mean of a
//! record therefore gives the chair's +z in sensor coordinates, up to the vibration and the
//! noise. For `N` samples with independent noise of standard deviation `σ` per axis, the
//! mean's error is about `σ/√N` per axis, so the tilt error is about `σ/(g·√N)` rad per
//! horizontal axis (Rayleigh-distributed, mean `σ·√(π/2)/(g·√N)`). A periodic vibration
//! whose record holds a whole number of periods adds nothing to the mean; otherwise it adds
//! at most `A/(π·f·T)` for amplitude `A`, frequency `f` and record length `T`.

use std::fmt;
use std::str::FromStr;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// Largest accepted entry of `|RᵀR − I|` in [`Rotation::from_rows`].
pub const ORTHONORMAL_TOL: f64 = 1e-6;

/// Smallest accepted angle, in degrees, between the forward axis and the gravity line in
/// [`gravity_rotation`]: below it the forward axis's horizontal projection is too short to
/// define a heading.
pub const MIN_FORWARD_FROM_GRAVITY_DEG: f64 = 10.0;

/// Why an orientation could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrientError {
    /// A matrix entry is NaN or infinite.
    #[error("rotation matrix has a non-finite entry")]
    NonFinite,
    /// The rows are not orthonormal.
    #[error(
        "not a rotation: the largest entry of |RᵀR − I| is {deviation:.3e} (tolerance {ORTHONORMAL_TOL:e}); the rows must be orthogonal unit vectors"
    )]
    NotOrthonormal {
        /// Largest entry of `|RᵀR − I|`.
        deviation: f64,
    },
    /// The rows are orthonormal but form a left-handed frame.
    #[error(
        "not a rotation but a reflection (det = {det:.6}): the frame is left-handed, one axis is mirrored; flip the sign of one row"
    )]
    Reflection {
        /// Determinant (about −1).
        det: f64,
    },
    /// An axis name that [`DeviceAxis::parse`] does not know.
    #[error("unknown device axis {0:?}: use x, y or z with an optional + or - sign (e.g. -z)")]
    UnknownAxis(String),
    /// The forward axis is the up axis or its opposite.
    #[error("forward axis {forward} is parallel to the up axis {up}: it cannot point horizontally")]
    ForwardParallelToUp {
        /// Declared up axis.
        up: DeviceAxis,
        /// Declared forward axis.
        forward: DeviceAxis,
    },
    /// The mean acceleration is zero or not finite: it gives no direction.
    #[error("mean acceleration {0:?} is zero or not finite: it gives no gravity direction")]
    NoGravity([f64; 3]),
    /// The forward axis lies too close to the gravity line to define a heading.
    #[error(
        "forward axis {forward} is only {angle_deg:.1}° from the gravity line (at least {MIN_FORWARD_FROM_GRAVITY_DEG}° needed): its horizontal projection does not define a heading"
    )]
    ForwardAlongGravity {
        /// Declared forward axis.
        forward: DeviceAxis,
        /// Angle between the forward axis and the gravity line, degrees (0–90).
        angle_deg: f64,
    },
    /// A rotation axis of zero length or with a non-finite entry.
    #[error("rotation axis {0:?} is zero or not finite")]
    ZeroAxis([f64; 3]),
}

/// A proper rotation, row-major, `chair_from_sensor`: `v_chair = m · v_sensor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation {
    /// Row-major matrix; row `i` is chair axis `i` in sensor coordinates.
    pub m: [[f64; 3]; 3],
}

impl Rotation {
    /// The identity: sensor frame equals chair frame.
    pub fn identity() -> Self {
        Self {
            m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// A rotation from its rows, checked: finite, orthonormal (every entry of `|RᵀR − I|`
    /// below [`ORTHONORMAL_TOL`]) and right-handed (det = +1; a reflection is an error).
    pub fn from_rows(m: [[f64; 3]; 3]) -> Result<Self, OrientError> {
        if m.iter().flatten().any(|x| !x.is_finite()) {
            return Err(OrientError::NonFinite);
        }
        let r = Self { m };
        let rtr = r.transpose().compose(&r);
        let mut deviation = 0.0_f64;
        for (i, row) in rtr.m.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                let target = if i == j { 1.0 } else { 0.0 };
                deviation = deviation.max((x - target).abs());
            }
        }
        if deviation >= ORTHONORMAL_TOL {
            return Err(OrientError::NotOrthonormal { deviation });
        }
        let det = r.det();
        if det < 0.0 {
            return Err(OrientError::Reflection { det });
        }
        Ok(r)
    }

    /// The rotation by `angle_rad` about `axis` (right-hand rule; the axis need not be
    /// unit length), by Rodrigues' formula.
    pub fn from_axis_angle(axis: [f64; 3], angle_rad: f64) -> Result<Self, OrientError> {
        let n = normalized(axis).ok_or(OrientError::ZeroAxis(axis))?;
        let (s, c) = angle_rad.sin_cos();
        let half = (0.5 * angle_rad).sin();
        Ok(axis_angle(n, s, c, 2.0 * half * half))
    }

    /// `m · v`: a sensor-frame vector in chair coordinates.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        let m = &self.m;
        [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
    }

    /// The inverse rotation (`sensor_from_chair` for a `chair_from_sensor`).
    pub fn transpose(&self) -> Self {
        let m = &self.m;
        Self {
            m: [
                [m[0][0], m[1][0], m[2][0]],
                [m[0][1], m[1][1], m[2][1]],
                [m[0][2], m[1][2], m[2][2]],
            ],
        }
    }

    /// The product `self · other`: with `self` = `a_from_b` and `other` = `b_from_c`, the
    /// result is `a_from_c`.
    pub fn compose(&self, other: &Self) -> Self {
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|k| self.m[i][k] * other.m[k][j]).sum();
            }
        }
        Self { m: out }
    }

    /// Angle of the rotation `self · otherᵀ` that separates the two, degrees in [0, 180].
    ///
    /// Computed as `atan2(|w|, tr − 1)` with `w` the skew part, so it stays accurate to
    /// about 1e-15 rad near 0° (where `acos((tr − 1)/2)` would lose half the digits).
    pub fn angle_deg(&self, other: &Self) -> f64 {
        let d = self.compose(&other.transpose()).m;
        let w = [d[2][1] - d[1][2], d[0][2] - d[2][0], d[1][0] - d[0][1]];
        let trace = d[0][0] + d[1][1] + d[2][2];
        norm(w).atan2(trace - 1.0).to_degrees()
    }

    fn det(&self) -> f64 {
        dot(self.m[0], cross(self.m[1], self.m[2]))
    }
}

impl Default for Rotation {
    fn default() -> Self {
        Self::identity()
    }
}

/// A signed axis of the device (sensor) frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceAxis {
    /// +x
    PosX,
    /// −x
    NegX,
    /// +y
    PosY,
    /// −y
    NegY,
    /// +z
    PosZ,
    /// −z
    NegZ,
}

impl DeviceAxis {
    /// All six axes, in declaration order.
    pub const ALL: [Self; 6] = [
        Self::PosX,
        Self::NegX,
        Self::PosY,
        Self::NegY,
        Self::PosZ,
        Self::NegZ,
    ];

    /// Parses `x`, `+x`, `-x`, … (also `−x` with a Unicode minus; case and surrounding
    /// blanks ignored).
    pub fn parse(s: &str) -> Result<Self, OrientError> {
        let t = s.trim().to_ascii_lowercase();
        let (negative, letter) = if let Some(rest) = t.strip_prefix('-') {
            (true, rest)
        } else if let Some(rest) = t.strip_prefix('\u{2212}') {
            (true, rest)
        } else if let Some(rest) = t.strip_prefix('+') {
            (false, rest)
        } else {
            (false, t.as_str())
        };
        match (letter, negative) {
            ("x", false) => Ok(Self::PosX),
            ("x", true) => Ok(Self::NegX),
            ("y", false) => Ok(Self::PosY),
            ("y", true) => Ok(Self::NegY),
            ("z", false) => Ok(Self::PosZ),
            ("z", true) => Ok(Self::NegZ),
            _ => Err(OrientError::UnknownAxis(s.to_owned())),
        }
    }

    /// Canonical name: `+x`, `-x`, `+y`, `-y`, `+z`, `-z`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::PosX => "+x",
            Self::NegX => "-x",
            Self::PosY => "+y",
            Self::NegY => "-y",
            Self::PosZ => "+z",
            Self::NegZ => "-z",
        }
    }

    /// The axis as a unit vector in sensor coordinates.
    pub fn unit_vector(self) -> [f64; 3] {
        match self {
            Self::PosX => [1.0, 0.0, 0.0],
            Self::NegX => [-1.0, 0.0, 0.0],
            Self::PosY => [0.0, 1.0, 0.0],
            Self::NegY => [0.0, -1.0, 0.0],
            Self::PosZ => [0.0, 0.0, 1.0],
            Self::NegZ => [0.0, 0.0, -1.0],
        }
    }
}

impl fmt::Display for DeviceAxis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for DeviceAxis {
    type Err = OrientError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// The rotation taking device axis `up` onto chair +z and, when given, `forward` onto
/// chair +x.
///
/// Without `forward` the result is the minimal rotation from `up` to +z (the same rule as
/// [`gravity_rotation`] without forward, so both agree for an exact mean): `+z` gives the
/// identity, `-z` the half turn about x (x stays, y and z flip), and a horizontal axis a
/// quarter turn about the horizontal axis perpendicular to it (e.g. `up = +x` maps device
/// −z onto chair +x and keeps y).
///
/// Errors when `forward` is `up` or its opposite.
pub fn up_axis_rotation(
    up: DeviceAxis,
    forward: Option<DeviceAxis>,
) -> Result<Rotation, OrientError> {
    let u = up.unit_vector();
    match forward {
        None => Ok(minimal_rotation_to_z(u)),
        Some(f) => {
            let fv = f.unit_vector();
            if dot(u, fv).abs() > 0.5 {
                return Err(OrientError::ForwardParallelToUp { up, forward: f });
            }
            Ok(frame_from_up_forward(u, fv))
        }
    }
}

/// The rotation that takes the mean acceleration `mean_sensor` (the gravity reaction,
/// pointing up in a resting accelerometer; any unit) onto chair +z.
///
/// Without `forward`: the minimal (geodesic) rotation, by Rodrigues' formula about
/// `mean × z`. When the mean points exactly along −z the axis is undefined and the half
/// turn about device x is used. Near −z the minimal rotation's heading changes fast with
/// the mean's horizontal part (it is undefined at −z): give `forward` for a device mounted
/// upside down.
///
/// With `forward`: chair +z is the mean's direction and chair +x the device forward axis
/// projected onto the chair's horizontal plane (yaw fixed by the forward axis; the tilt is
/// the same as without it). Errors when the forward axis is less than
/// [`MIN_FORWARD_FROM_GRAVITY_DEG`] from the gravity line, naming the angle.
///
/// Errors when the mean is zero or not finite.
pub fn gravity_rotation(
    mean_sensor: [f64; 3],
    forward: Option<DeviceAxis>,
) -> Result<Rotation, OrientError> {
    let u = normalized(mean_sensor).ok_or(OrientError::NoGravity(mean_sensor))?;
    match forward {
        None => Ok(minimal_rotation_to_z(u)),
        Some(f) => {
            let fv = f.unit_vector();
            let angle_deg = norm(cross(fv, u)).atan2(dot(fv, u).abs()).to_degrees();
            if angle_deg < MIN_FORWARD_FROM_GRAVITY_DEG {
                return Err(OrientError::ForwardAlongGravity {
                    forward: f,
                    angle_deg,
                });
            }
            Ok(frame_from_up_forward(u, fv))
        }
    }
}

/// Angle, degrees in [0, 180], between the mean acceleration and the declared up axis.
/// NaN when the mean is zero or not finite.
pub fn tilt_deg(mean_sensor: [f64; 3], declared_up: DeviceAxis) -> f64 {
    if normalized(mean_sensor).is_none() {
        return f64::NAN;
    }
    let a = declared_up.unit_vector();
    norm(cross(mean_sensor, a))
        .atan2(dot(mean_sensor, a))
        .to_degrees()
}

/// The device axis nearest to the mean acceleration's direction (largest signed
/// component; ties go to the earlier axis of x, y, z) and its angle to the mean, degrees
/// (at most 54.7°). `(PosZ, NaN)` when the mean is zero or not finite.
pub fn nearest_up_axis(mean_sensor: [f64; 3]) -> (DeviceAxis, f64) {
    if normalized(mean_sensor).is_none() {
        return (DeviceAxis::PosZ, f64::NAN);
    }
    let mut best = 0;
    for i in 1..3 {
        if mean_sensor[i].abs() > mean_sensor[best].abs() {
            best = i;
        }
    }
    let negative = mean_sensor[best] < 0.0;
    let axis = match (best, negative) {
        (0, false) => DeviceAxis::PosX,
        (0, true) => DeviceAxis::NegX,
        (1, false) => DeviceAxis::PosY,
        (1, true) => DeviceAxis::NegY,
        (_, false) => DeviceAxis::PosZ,
        (_, true) => DeviceAxis::NegZ,
    };
    (axis, tilt_deg(mean_sensor, axis))
}

/// Minimal rotation taking the unit vector `u` onto +z.
fn minimal_rotation_to_z(u: [f64; 3]) -> Rotation {
    // v = u × z = s·n, s = sin θ, c = cos θ.
    let v = [u[1], -u[0], 0.0];
    let s = u[0].hypot(u[1]);
    let c = u[2];
    if s == 0.0 {
        return if c > 0.0 {
            Rotation::identity()
        } else {
            Rotation {
                m: [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
            }
        };
    }
    let n = [v[0] / s, v[1] / s, 0.0];
    // (1 − c)·n nᵀ, written as v vᵀ/(1 + c) for c ≥ 0 to avoid the cancellation in 1 − c.
    let one_minus_c = if c >= 0.0 { s * s / (1.0 + c) } else { 1.0 - c };
    axis_angle(n, s, c, one_minus_c)
}

/// `c·I + s·[n]× + k·n nᵀ` with `k = 1 − c`, for a unit axis `n`.
fn axis_angle(n: [f64; 3], s: f64, c: f64, k: f64) -> Rotation {
    let [x, y, z] = n;
    Rotation {
        m: [
            [c + k * x * x, k * x * y - s * z, k * x * z + s * y],
            [k * y * x + s * z, c + k * y * y, k * y * z - s * x],
            [k * z * x - s * y, k * z * y + s * x, c + k * z * z],
        ],
    }
}

/// Rows: chair x = `forward` made perpendicular to the unit `up`, chair y = z × x,
/// chair z = `up`. `forward` must not be parallel to `up`.
fn frame_from_up_forward(up: [f64; 3], forward: [f64; 3]) -> Rotation {
    let along = dot(forward, up);
    let h = [
        forward[0] - along * up[0],
        forward[1] - along * up[1],
        forward[2] - along * up[2],
    ];
    let hn = norm(h);
    let x = [h[0] / hn, h[1] / hn, h[2] / hn];
    let y = cross(up, x);
    Rotation { m: [x, y, up] }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    a[0].hypot(a[1]).hypot(a[2])
}

/// `a/|a|`, or `None` when `a` is zero or not finite.
fn normalized(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = norm(a);
    (n.is_finite() && n > 0.0).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = STANDARD_GRAVITY_M_S2;
    /// 1e-9 rad in degrees.
    const EXACT_TOL_DEG: f64 = 1e-9 * 180.0 / std::f64::consts::PI;

    /// The gravity reaction a sensor mounted with `chair_from_sensor` reads at rest.
    fn mean_for(chair_from_sensor: &Rotation) -> [f64; 3] {
        chair_from_sensor.transpose().apply([0.0, 0.0, G])
    }

    fn rot(axis: [f64; 3], deg: f64) -> Rotation {
        Rotation::from_axis_angle(axis, deg.to_radians()).unwrap()
    }

    use crate::quality::test_rng::Rng;

    /// Mean of a simulated 60 s record at 200 Hz: gravity reaction plus a 2 Hz, 1 m/s²
    /// vertical (chair z) sine, plus ±0.5 m/s² uniform noise on each sensor axis.
    fn noisy_mean_for(chair_from_sensor: &Rotation, seed: u64) -> [f64; 3] {
        let fs_hz = 200.0;
        let n = 60 * 200;
        let sensor_from_chair = chair_from_sensor.transpose();
        let mut rng = Rng(seed);
        let mut sum = [0.0; 3];
        for i in 0..n {
            let t_s = i as f64 / fs_hz;
            let vert_m_s2 = G + (2.0 * std::f64::consts::PI * 2.0 * t_s).sin();
            let acc_m_s2 = sensor_from_chair.apply([0.0, 0.0, vert_m_s2]);
            for (s, a) in sum.iter_mut().zip(acc_m_s2) {
                *s += a + 0.5 * rng.uniform();
            }
        }
        sum.map(|s| s / n as f64)
    }

    #[test]
    fn from_rows_accepts_rotations_and_rejects_the_rest() {
        let r = rot([1.0, 2.0, 3.0], 40.0);
        assert!(Rotation::from_rows(r.m).is_ok());
        let mirror = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        let e = Rotation::from_rows(mirror).unwrap_err();
        assert!(matches!(e, OrientError::Reflection { .. }));
        assert!(e.to_string().contains("reflection"));
        let skewed = [[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(matches!(
            Rotation::from_rows(skewed),
            Err(OrientError::NotOrthonormal { .. })
        ));
        let nan = [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(Rotation::from_rows(nan), Err(OrientError::NonFinite));
    }

    #[test]
    fn apply_transpose_and_angle() {
        let r = rot([0.0, 0.0, 1.0], 90.0);
        let v = r.apply([1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-15 && (v[1] - 1.0).abs() < 1e-15);
        let back = r.transpose().apply(v);
        assert!((back[0] - 1.0).abs() < 1e-15);
        assert!((r.angle_deg(&Rotation::identity()) - 90.0).abs() < 1e-12);
        let tiny = rot([1.0, 1.0, 0.0], 1e-7_f64.to_degrees());
        let got_rad = tiny.angle_deg(&Rotation::identity()).to_radians();
        assert!((got_rad - 1e-7).abs() < 1e-15, "{got_rad}");
        assert!(
            (rot([0.0, 1.0, 0.0], 180.0).angle_deg(&Rotation::identity()) - 180.0).abs() < 1e-9
        );
    }

    #[test]
    fn axis_names_round_trip() {
        for a in DeviceAxis::ALL {
            assert_eq!(DeviceAxis::parse(a.as_str()).unwrap(), a);
        }
        assert_eq!(DeviceAxis::parse("z").unwrap(), DeviceAxis::PosZ);
        assert_eq!(DeviceAxis::parse(" -Y ").unwrap(), DeviceAxis::NegY);
        assert_eq!("−x".parse::<DeviceAxis>().unwrap(), DeviceAxis::NegX);
        assert!(DeviceAxis::parse("w").is_err());
        assert!(DeviceAxis::parse("--z").is_err());
        assert_eq!(DeviceAxis::NegZ.unit_vector(), [0.0, 0.0, -1.0]);
    }

    #[test]
    fn up_axis_rotation_maps_up_and_forward() {
        for up in DeviceAxis::ALL {
            for fwd in std::iter::once(None).chain(DeviceAxis::ALL.map(Some)) {
                let r = match up_axis_rotation(up, fwd) {
                    Ok(r) => r,
                    Err(OrientError::ForwardParallelToUp { .. }) => {
                        let f = fwd.unwrap();
                        assert_eq!(
                            f.unit_vector().map(f64::abs),
                            up.unit_vector().map(f64::abs)
                        );
                        continue;
                    }
                    Err(e) => panic!("{e}"),
                };
                assert!(Rotation::from_rows(r.m).is_ok());
                let z = r.apply(up.unit_vector());
                assert!((z[2] - 1.0).abs() < 1e-15, "{up} {z:?}");
                if let Some(f) = fwd {
                    let x = r.apply(f.unit_vector());
                    assert!((x[0] - 1.0).abs() < 1e-15);
                }
            }
        }
        // Documented defaults.
        assert_eq!(
            up_axis_rotation(DeviceAxis::PosZ, None).unwrap(),
            Rotation::identity()
        );
        let down = up_axis_rotation(DeviceAxis::NegZ, None).unwrap();
        assert_eq!(down.apply([1.0, 0.0, 0.0]), [1.0, 0.0, 0.0]);
        let side = up_axis_rotation(DeviceAxis::PosX, None).unwrap();
        let x = side.apply([0.0, 0.0, -1.0]);
        assert!((x[0] - 1.0).abs() < 1e-15);
        let y = side.apply([0.0, 1.0, 0.0]);
        assert!((y[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn up_axis_and_gravity_agree_for_exact_means() {
        for up in DeviceAxis::ALL {
            let a = up_axis_rotation(up, None).unwrap();
            let b = gravity_rotation(up.unit_vector().map(|x| x * G), None).unwrap();
            assert!(a.angle_deg(&b) < EXACT_TOL_DEG, "{up}");
        }
    }

    #[test]
    fn recovers_known_tilts_from_exact_means() {
        // 12° about x; 30° about a horizontal skew axis; z down (180° about x).
        for truth in [
            rot([1.0, 0.0, 0.0], 12.0),
            rot([1.0, 2.0, 0.0], 30.0),
            rot([1.0, 0.0, 0.0], 180.0),
        ] {
            let got = gravity_rotation(mean_for(&truth), None).unwrap();
            assert!(
                got.angle_deg(&truth) < EXACT_TOL_DEG,
                "{}",
                got.angle_deg(&truth)
            );
        }
        // With a forward axis: any tilt whose device x stays in the chair's x–z plane.
        for truth in [
            rot([0.0, 1.0, 0.0], 12.0),
            rot([0.0, 1.0, 0.0], 30.0).compose(&rot([1.0, 0.0, 0.0], -20.0)),
            rot([1.0, 0.0, 0.0], 180.0),
        ] {
            let got = gravity_rotation(mean_for(&truth), Some(DeviceAxis::PosX)).unwrap();
            assert!(
                got.angle_deg(&truth) < EXACT_TOL_DEG,
                "{}",
                got.angle_deg(&truth)
            );
        }
    }

    #[test]
    fn forward_fixes_the_heading_of_a_general_rotation() {
        // 30° about a skew axis with a vertical component (includes yaw): gravity fixes
        // the tilt, forward the heading, so the result is the truth with its device x
        // yawed back into the chair's x–z plane.
        let truth = rot([1.0, 2.0, 3.0], 30.0);
        let got = gravity_rotation(mean_for(&truth), Some(DeviceAxis::PosX)).unwrap();
        let x = truth.apply([1.0, 0.0, 0.0]);
        let yaw_back = rot([0.0, 0.0, 1.0], -x[1].atan2(x[0]).to_degrees());
        let expected = yaw_back.compose(&truth);
        assert!(got.angle_deg(&expected) < EXACT_TOL_DEG);
        let fx = got.apply([1.0, 0.0, 0.0]);
        assert!(fx[1].abs() < 1e-15 && fx[0] > 0.0);
        let up = got.apply(mean_for(&truth));
        assert!((up[2] - G).abs() < 1e-12);
    }

    #[test]
    fn recovers_tilts_from_noisy_means_within_a_tenth_of_a_degree() {
        // Bound: σ = 0.5/√3 m/s², N = 12 000 → σ/√N/g ≈ 2.7e-4 rad ≈ 0.015° per
        // horizontal axis; 0.1° is more than 6 standard deviations.
        let cases = [
            (rot([1.0, 0.0, 0.0], 12.0), None),
            (rot([1.0, 2.0, 0.0], 30.0), None),
            (rot([1.0, 0.0, 0.0], 180.0), Some(DeviceAxis::PosX)),
        ];
        for (seed, (truth, fwd)) in cases.into_iter().enumerate() {
            let mean = noisy_mean_for(&truth, seed as u64 + 1);
            let got = gravity_rotation(mean, fwd).unwrap();
            let err = got.angle_deg(&truth);
            assert!(err < 0.1, "case {seed}: {err}°");
        }
    }

    #[test]
    fn gravity_rotation_errors() {
        assert!(matches!(
            gravity_rotation([0.0; 3], None),
            Err(OrientError::NoGravity(_))
        ));
        assert!(matches!(
            gravity_rotation([f64::NAN, 0.0, 9.8], None),
            Err(OrientError::NoGravity(_))
        ));
        let e = gravity_rotation([0.5, 0.0, 9.8], Some(DeviceAxis::PosZ)).unwrap_err();
        match e {
            OrientError::ForwardAlongGravity { angle_deg, .. } => {
                assert!((angle_deg - 0.5_f64.atan2(9.8).to_degrees()).abs() < 1e-9);
            }
            other => panic!("{other}"),
        }
        assert!(matches!(
            up_axis_rotation(DeviceAxis::PosZ, Some(DeviceAxis::NegZ)),
            Err(OrientError::ForwardParallelToUp { .. })
        ));
    }

    #[test]
    fn tilt_and_nearest_axis() {
        let truth = rot([1.0, 0.0, 0.0], 12.0);
        let mean = mean_for(&truth);
        assert!((tilt_deg(mean, DeviceAxis::PosZ) - 12.0).abs() < 1e-9);
        assert!((tilt_deg(mean, DeviceAxis::NegZ) - 168.0).abs() < 1e-9);
        let (axis, angle) = nearest_up_axis(mean);
        assert_eq!(axis, DeviceAxis::PosZ);
        assert!((angle - 12.0).abs() < 1e-9);
        assert_eq!(nearest_up_axis([0.0, -9.8, 0.1]).0, DeviceAxis::NegY);
        assert!(tilt_deg([0.0; 3], DeviceAxis::PosZ).is_nan());
        assert!(nearest_up_axis([0.0; 3]).1.is_nan());
    }
}
