//! Loggers' layouts written from a known signal: the fixtures that the recording-map
//! reader is tested against, and the example maps of docs/inputs.md.
//!
//! A [`KnownSignal`] is the chair-frame acceleration at one sensor (x forward, y left, z up,
//! m/s², gravity included): a vertical multi-sine around 1 g and small horizontal sines.
//! [`write_layout`] turns it into the device frame (`sensor_from_chair` = the transpose of
//! the layout's `chair_from_sensor`), into the layout's units, time format and dialect, and
//! writes the file. [`Layout::example_map`] is the map that reads it back.

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::Path;

use crate::IngestError;
use crate::quality::Rotation;

/// Standard gravity (m/s²).
const G: f64 = wheelvib_wire::STANDARD_GRAVITY_M_S2;

/// The chair-frame acceleration at a sensor, sampled at a fixed rate.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownSignal {
    /// Sampling rate (Hz).
    pub fs_hz: f64,
    /// Samples.
    pub samples: usize,
    /// The first sample's time, nanoseconds since the Unix epoch (for absolute layouts).
    pub start_unix_ns: i64,
}

impl KnownSignal {
    /// `samples` at `fs_hz`, starting 2019-06-18T15:16:25.443Z.
    pub fn new(fs_hz: f64, samples: usize) -> Self {
        Self {
            fs_hz,
            samples,
            start_unix_ns: 1_560_871_000_000_000_000 - 14_557_000_000_000,
        }
    }

    /// Time of sample `i` since the first (s).
    pub fn t_s(&self, i: usize) -> f64 {
        i as f64 / self.fs_hz
    }

    /// Chair-frame acceleration of sample `i` (m/s², gravity included on z).
    pub fn chair_m_s2(&self, i: usize) -> [f64; 3] {
        let t = self.t_s(i);
        let z = G
            + 0.9 * (TAU * 1.7 * t).sin()
            + 0.45 * (TAU * 4.9 * t + 0.3).sin()
            + 0.2 * (TAU * 11.3 * t + 1.1).sin();
        let x = 0.12 * (TAU * 1.3 * t).sin() + 0.05 * (TAU * 6.1 * t).sin();
        let y = 0.08 * (TAU * 2.3 * t + 0.7).sin();
        [x, y, z]
    }

    /// The GPS fix a phone app writes on sample `i`, if one arrives then: none for the
    /// first second (the receiver has no fix yet), then one fix a second on a straight
    /// walk north-east at 1.2 m/s from 47.3769° N, 8.5417° E. `[lat_deg, lon_deg,
    /// speed_m_s]`.
    pub fn gps_fix(&self, i: usize) -> Option<[f64; 3]> {
        let per_fix = self.fs_hz.round() as usize;
        if i < per_fix || !i.is_multiple_of(per_fix) {
            return None;
        }
        Some(self.position(i))
    }

    /// The position at sample `i`'s time, on the walk of [`KnownSignal::gps_fix`].
    fn position(&self, i: usize) -> [f64; 3] {
        let t = self.t_s(i);
        let speed_m_s = 1.2;
        let north_m = speed_m_s * t * std::f64::consts::FRAC_1_SQRT_2;
        let lat = 47.3769 + north_m / 111_195.0;
        let lon = 8.5417 + north_m / (111_195.0 * 47.3769f64.to_radians().cos());
        [lat, lon, speed_m_s]
    }

    /// The last fix at or before sample `i` (`None` before the first): what a response
    /// row at that sample carries.
    pub fn gps_held(&self, i: usize) -> Option<[f64; 3]> {
        let per_fix = self.fs_hz.round() as usize;
        (i >= per_fix).then(|| self.position(i - i % per_fix))
    }
}

/// A logger's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// A frame IMU's CSV whose header carries the units (`ACCELEROMETER Z (m/s²)`), time in
    /// seconds in a column headed "Time since start in ms ", mounted tilted 12° about x.
    FrameImu,
    /// A phone app's export: `;`, decimal commas, a trailing `;`, time of day
    /// `14:34:33:116`, m/s², tilted 5° about y.
    PhoneApp,
    /// A data logger with Unix epoch milliseconds and accelerations in g (`gFx`…).
    EpochMs,
    /// A headerless fixed-rate text file: one vertical column in m/s², space separated.
    HeadlessFixedRate,
    /// A phone app's "linear acceleration": gravity removed by the app, device z up.
    GravityRemoved,
    /// Latin-1 with `#` metadata lines, a units row and date-times
    /// `2019-06-18 15:16:25:443`, in mg.
    DateTimeLatin1,
    /// Per-sample millisecond deltas and a vertical channel in g.
    DeltaMs,
}

impl Layout {
    /// Every layout.
    pub const ALL: [Layout; 7] = [
        Layout::FrameImu,
        Layout::PhoneApp,
        Layout::EpochMs,
        Layout::HeadlessFixedRate,
        Layout::GravityRemoved,
        Layout::DateTimeLatin1,
        Layout::DeltaMs,
    ];

    /// A short name (file stems, messages).
    pub fn name(self) -> &'static str {
        match self {
            Layout::FrameImu => "frame_imu",
            Layout::PhoneApp => "phone_app",
            Layout::EpochMs => "epoch_ms",
            Layout::HeadlessFixedRate => "headless_fixed_rate",
            Layout::GravityRemoved => "gravity_removed",
            Layout::DateTimeLatin1 => "datetime_latin1",
            Layout::DeltaMs => "delta_ms",
        }
    }

    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Layout::HeadlessFixedRate => "txt",
            _ => "csv",
        }
    }

    /// `chair_from_sensor` of the mount written.
    pub fn chair_from_sensor(self) -> Rotation {
        let about = |axis: [f64; 3], deg: f64| {
            Rotation::from_axis_angle(axis, deg.to_radians())
                .unwrap_or_else(|_| Rotation::identity())
        };
        match self {
            Layout::FrameImu => about([1.0, 0.0, 0.0], 12.0),
            Layout::PhoneApp => about([0.0, 1.0, 0.0], 5.0),
            _ => Rotation::identity(),
        }
    }

    /// True for layouts with three axes.
    pub fn triaxial(self) -> bool {
        !matches!(self, Layout::HeadlessFixedRate | Layout::DeltaMs)
    }

    /// True when gravity is in the values written.
    pub fn has_gravity(self) -> bool {
        self != Layout::GravityRemoved
    }

    /// Decimal places of the values written (their printed precision) and the factor
    /// from the file's unit to m/s².
    pub fn precision(self) -> (usize, f64) {
        match self {
            Layout::EpochMs | Layout::DeltaMs => (7, G),
            Layout::DateTimeLatin1 => (3, 1e-3 * G),
            _ => (6, 1.0),
        }
    }

    /// The recording map that reads this layout, mounted on `mass` (what docs/inputs.md
    /// shows, with `seat`).
    pub fn example_map(self) -> &'static str {
        match self {
            Layout::FrameImu => {
                "[time]
column = \"Time since start in ms\"   # the header says ms; the values are seconds
unit = \"s\"

[sensors.frame]
mass = \"seat\"
columns = [\"ACCELEROMETER X (m/s²)\", \"ACCELEROMETER Y (m/s²)\", \"ACCELEROMETER Z (m/s²)\"]
unit = \"m/s2\"
orientation = \"gravity\"
"
            }
            Layout::PhoneApp => {
                "[time]
column = \"Time\"
unit = \"time_of_day\"
format = \"%H:%M:%S:%3f\"
start_utc = \"2019-06-18\"

[csv]
delimiter = \";\"
decimal = \",\"

[sensors.phone]
mass = \"seat\"
columns = [\"X Accel\", \"Y Accel\", \"Z Accel\"]
unit = \"m/s2\"
orientation = \"gravity\"
forward = \"x\"

[gps]
lat = \"Latitude\"
lon = \"Longitude\"
speed = \"Speed (m/s)\"
"
            }
            Layout::EpochMs => {
                "[time]
column = \"timestamp\"
unit = \"epoch_ms\"

[sensors.logger]
mass = \"seat\"
columns = [\"gFx\", \"gFy\", \"gFz\"]
unit = \"g\"
orientation = \"z\"
"
            }
            Layout::HeadlessFixedRate => {
                "[time]
rate_hz = 500

[csv]
delimiter = \"space\"
header = false
names = [\"az\"]

[sensors.pad]
mass = \"seat\"
columns = [\"az\"]
unit = \"m/s2\"
"
            }
            Layout::GravityRemoved => {
                "[time]
column = \"Time (s)\"
unit = \"s\"

[sensors.phone]
mass = \"seat\"
columns = [
  \"Linear Acceleration x (m/s^2)\",
  \"Linear Acceleration y (m/s^2)\",
  \"Linear Acceleration z (m/s^2)\",
]
unit = \"m/s2\"
orientation = \"z\"      # the app removed gravity: declare the axis that points up
"
            }
            Layout::DateTimeLatin1 => {
                "[time]
column = \"Zeit\"
unit = \"datetime\"
format = \"%Y-%m-%d %H:%M:%S:%3f\"

[csv]
delimiter = \";\"
encoding = \"latin-1\"
comment = \"#\"
units_row = true

[sensors.daq]
mass = \"seat\"
columns = [\"Ax\", \"Ay\", \"Az\"]
unit = \"mg\"
orientation = \"gravity\"
"
            }
            Layout::DeltaMs => {
                "[time]
column = \"dt_ms\"
unit = \"delta_ms\"

[sensors.pad]
mass = \"seat\"
columns = [\"acc_z_g\"]
unit = \"g\"
"
            }
        }
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> IngestError + '_ {
    move |source| IngestError::Io {
        path: path.into(),
        source,
    }
}

/// Time of day of ns since the epoch: `(h, m, s, ms)`.
fn clock(ns: i64) -> (i64, i64, i64, i64) {
    let sod = ns.rem_euclid(86_400_000_000_000);
    let ms = sod / 1_000_000 % 1000;
    let s = sod / 1_000_000_000;
    (s / 3600, s / 60 % 60, s % 60, ms)
}

/// Writes `signal` in `layout` to `path` (complete or not at all). Times are exact to the
/// nanosecond for absolute layouts; values are printed to [`Layout::precision`] decimals.
/// Time of day and date-time layouts need a rate whose period is a whole number of
/// milliseconds (they print milliseconds).
pub fn write_layout(path: &Path, layout: Layout, signal: &KnownSignal) -> Result<(), IngestError> {
    let r = layout.chair_from_sensor();
    let (decimals, unit_m_s2) = layout.precision();
    let mut out: Vec<u8> = Vec::with_capacity(signal.samples * 48);
    let mut line = String::new();
    let header = match layout {
        Layout::FrameImu => Some(
            "Time since start in ms ,ACCELEROMETER X (m/s²),ACCELEROMETER Y (m/s²),ACCELEROMETER Z (m/s²)",
        ),
        Layout::PhoneApp => Some("Time;X Accel;Y Accel;Z Accel;Latitude;Longitude;Speed (m/s);"),
        Layout::EpochMs => Some("timestamp,gFx,gFy,gFz"),
        Layout::HeadlessFixedRate => None,
        Layout::GravityRemoved => Some(
            "Time (s),Linear Acceleration x (m/s^2),Linear Acceleration y (m/s^2),Linear Acceleration z (m/s^2)",
        ),
        Layout::DateTimeLatin1 => None,
        Layout::DeltaMs => Some("dt_ms,acc_z_g"),
    };
    if let Some(h) = header {
        out.extend_from_slice(h.as_bytes());
        out.push(b'\n');
    }
    if layout == Layout::DateTimeLatin1 {
        // Latin-1: `²` is 0xB2, `°` 0xB0.
        out.extend_from_slice(b"# Messfahrt Rollstuhl 3, Sensor am Sitz\n# Temperatur 21\xb0C\n");
        out.extend_from_slice(b"Zeit;Ax;Ay;Az\n;mg;mg;mg\n");
    }
    let ms_period = (1e3 / signal.fs_hz).round() as i64;
    for i in 0..signal.samples {
        let chair = signal.chair_m_s2(i);
        let chair = if layout.has_gravity() {
            chair
        } else {
            [chair[0], chair[1], chair[2] - G]
        };
        // The device frame: sensor_from_chair = chair_from_sensorᵀ.
        let dev = r.transpose().apply(chair);
        let v = dev.map(|x| x / unit_m_s2);
        let t = signal.t_s(i);
        let ns = signal.start_unix_ns + (i as i64) * ms_period * 1_000_000;
        line.clear();
        let f = |x: f64| format!("{x:.decimals$}");
        match layout {
            Layout::FrameImu => {
                let _ = write!(line, "{t:.6},{},{},{}", f(v[0]), f(v[1]), f(v[2]));
            }
            Layout::PhoneApp => {
                let (h, m, s, ms) = clock(ns);
                // GPS: 0;0 before the first fix, as phone apps write it, then a fix
                // on the rows where one arrives and empty cells between.
                let gps = match signal.gps_fix(i) {
                    Some([lat, lon, v]) => format!("{lat:.7};{lon:.7};{v:.2}").replace('.', ","),
                    None if i < signal.fs_hz.round() as usize => "0;0;0".into(),
                    None => ";;".into(),
                };
                let _ = write!(
                    line,
                    "{h:02}:{m:02}:{s:02}:{ms:03};{};{};{};{gps};",
                    f(v[0]).replace('.', ","),
                    f(v[1]).replace('.', ","),
                    f(v[2]).replace('.', ",")
                );
            }
            Layout::EpochMs => {
                let _ = write!(
                    line,
                    "{},{},{},{}",
                    ns / 1_000_000,
                    f(v[0]),
                    f(v[1]),
                    f(v[2])
                );
            }
            Layout::HeadlessFixedRate => {
                let _ = write!(line, "{}", f(v[2]));
            }
            Layout::GravityRemoved => {
                let _ = write!(line, "{t:.6},{},{},{}", f(v[0]), f(v[1]), f(v[2]));
            }
            Layout::DateTimeLatin1 => {
                let date = crate::inspect::format_utc(ns);
                let (h, m, s, ms) = clock(ns);
                let _ = write!(
                    line,
                    "{} {h:02}:{m:02}:{s:02}:{ms:03};{};{};{}",
                    &date[..10],
                    f(v[0]),
                    f(v[1]),
                    f(v[2])
                );
            }
            Layout::DeltaMs => {
                let dt_ms = if i == 0 { 0.0 } else { 1e3 / signal.fs_hz };
                let _ = write!(line, "{dt_ms},{}", f(v[2]));
            }
        }
        out.extend_from_slice(line.as_bytes());
        out.push(b'\n');
    }
    wheelvib_fsio::write_atomic(path, ".layout", |tmp| {
        use std::io::Write;
        tmp.write_all(&out)
    })
    .map_err(|e| match e {
        wheelvib_fsio::WriteError::Write(e) => io(path)(e),
        wheelvib_fsio::WriteError::Commit(e) => io(path)(std::io::Error::other(e.to_string())),
    })
}

/// Writes `signal`'s vertical chair-frame component in the `t_s` + `seat_acc_m_s2` layout
/// (CSV, shortest round-trip values): the reference a mapped layout is compared with.
pub fn write_vertical_reference(path: &Path, signal: &KnownSignal) -> Result<(), IngestError> {
    let t: Vec<f64> = (0..signal.samples).map(|i| signal.t_s(i)).collect();
    let z: Vec<f64> = (0..signal.samples)
        .map(|i| signal.chair_m_s2(i)[2])
        .collect();
    crate::write_columns(path, &[("t_s", &t), ("seat_acc_m_s2", &z)])
}
