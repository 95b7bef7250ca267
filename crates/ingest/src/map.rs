//! Recording maps: how a logger's file becomes an acceleration recording.
//!
//! A map (TOML, `--map FILE`) says which column holds the time and in what unit, how the
//! CSV is written (what it leaves out is detected), and which columns are which sensor:
//! the mass it is mounted on, one vertical column or three axes, the unit, and how the
//! sensor is oriented. [`RecordingMap::load`] checks everything that does not need the
//! file; [`RecordingMap::resolve`] checks the columns against a file's header. Every
//! refusal names the map file, the key and the value ([`IngestError::Map`]).
//!
//! ```toml
//! [time]
//! column = "timestamp"
//! unit = "epoch_ms"          # s ms us ns epoch_s epoch_ms epoch_us epoch_ns
//!                            # time_of_day datetime delta_s delta_ms; or rate_hz = 200
//! [csv]                      # all optional: detected when left out
//! delimiter = ";"
//! decimal = ","
//!
//! [sensors.frame]
//! mass = "suspension"
//! columns = ["ax", "ay", "az"]
//! unit = "m/s2"              # m/s2, g, mg
//! orientation = "gravity"    # or "-z", or [[1,0,0],[0,1,0],[0,0,1]] (chair_from_sensor)
//! forward = "x"              # optional: the device axis nearest the chair's forward
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::IngestError;
use crate::logger::{DialectOverrides, Encoding, TimeFormat, TimeUnit};
use crate::quality::{DeviceAxis, Rotation};

/// Names of every acceleration unit a map accepts.
pub const ACCEL_UNITS: [&str; 3] = ["m/s2", "g", "mg"];

/// A sensor's unit in a map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MapUnit {
    /// m/s².
    MetrePerSecond2,
    /// Standard gravity (9.80665 m/s²).
    G,
    /// Thousandths of standard gravity.
    MilliG,
}

impl MapUnit {
    /// The factor to m/s².
    pub fn to_m_s2(self) -> f64 {
        match self {
            MapUnit::MetrePerSecond2 => 1.0,
            MapUnit::G => wheelvib_wire::STANDARD_GRAVITY_M_S2,
            MapUnit::MilliG => 1e-3 * wheelvib_wire::STANDARD_GRAVITY_M_S2,
        }
    }

    /// The map's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            MapUnit::MetrePerSecond2 => "m/s2",
            MapUnit::G => "g",
            MapUnit::MilliG => "mg",
        }
    }

    /// Parses a map's unit (`m/s2`, `m/s²`, `m/s^2`, `g`, `mg`).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "m/s2" | "m/s^2" | "m s-2" | "m/s²" => Some(MapUnit::MetrePerSecond2),
            "g" => Some(MapUnit::G),
            "mg" => Some(MapUnit::MilliG),
            _ if s.trim() == "m/s²" => Some(MapUnit::MetrePerSecond2),
            _ => None,
        }
    }
}

/// How a sensor's axes relate to the chair (x forward, y left, z up).
#[derive(Debug, Clone, PartialEq)]
pub enum Orientation {
    /// A single vertical column, up positive (a one-column sensor), or `+z` of a triaxial
    /// one.
    Vertical,
    /// The device axis that points up (and optionally the one nearest forward).
    Axis {
        /// Up.
        up: DeviceAxis,
        /// Forward, when given.
        forward: Option<DeviceAxis>,
    },
    /// The rotation that takes the mean acceleration (over the rest interval, or the whole
    /// record) onto +z; `forward` sets the yaw.
    Gravity {
        /// Forward, when given.
        forward: Option<DeviceAxis>,
    },
    /// An explicit rotation, `chair_from_sensor`.
    Matrix(Rotation),
}

impl Orientation {
    /// Words for reports.
    pub fn describe(&self) -> String {
        match self {
            Orientation::Vertical => "vertical column, up positive".into(),
            Orientation::Axis { up, forward } => match forward {
                Some(f) => format!("device {} up, {} forward", up.as_str(), f.as_str()),
                None => format!("device {} up", up.as_str()),
            },
            Orientation::Gravity { forward } => match forward {
                Some(f) => format!("from gravity, device {} forward", f.as_str()),
                None => "from gravity".into(),
            },
            Orientation::Matrix(_) => "explicit rotation".into(),
        }
    }
}

/// One sensor of a map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSensor {
    /// Its name in the map (`[sensors.<name>]`).
    pub name: String,
    /// The mass it is mounted on.
    pub mass: String,
    /// One vertical column, or three (x, y, z of the device).
    pub columns: Vec<String>,
    /// The unit of its columns.
    pub unit: MapUnit,
    /// How it is oriented.
    pub orientation: Orientation,
}

impl MapSensor {
    /// True for a three-axis sensor.
    pub fn triaxial(&self) -> bool {
        self.columns.len() == 3
    }
}

/// Where the time comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum MapTime {
    /// A column in a unit (with a format for text units).
    Column {
        /// The column.
        column: String,
        /// Its unit.
        unit: TimeUnit,
        /// The format of `time_of_day` / `datetime` values.
        format: Option<TimeFormat>,
        /// The format as written in the map.
        format_text: Option<String>,
    },
    /// No time column: a fixed rate.
    Rate {
        /// Samples per second.
        rate_hz: f64,
    },
}

/// The GPS columns of a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapGps {
    /// Latitude column (degrees).
    pub lat: Option<String>,
    /// Longitude column (degrees).
    pub lon: Option<String>,
    /// Speed column (m/s).
    pub speed: Option<String>,
}

impl MapGps {
    /// The columns given, with their roles.
    pub fn columns(&self) -> Vec<(&'static str, &str)> {
        [
            ("gps.lat", &self.lat),
            ("gps.lon", &self.lon),
            ("gps.speed", &self.speed),
        ]
        .into_iter()
        .filter_map(|(k, c)| c.as_deref().map(|c| (k, c)))
        .collect()
    }
}

/// A checked recording map.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingMap {
    /// The map file (for messages), or a name for a map made in memory.
    pub path: PathBuf,
    /// The time.
    pub time: MapTime,
    /// The recording's start (UTC, RFC 3339) for files whose time carries no date.
    pub start_utc: Option<String>,
    /// What the map fixes of the CSV dialect.
    pub csv: DialectOverrides,
    /// Column names for a file without a header row (`[csv] names`).
    pub names: Option<Vec<String>>,
    /// Sensors, in the map's order of names.
    pub sensors: Vec<MapSensor>,
    /// GPS columns.
    pub gps: MapGps,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    time: RawTime,
    #[serde(default)]
    csv: Option<RawCsv>,
    #[serde(default)]
    sensors: BTreeMap<String, RawSensor>,
    #[serde(default)]
    gps: Option<RawGps>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTime {
    column: Option<String>,
    unit: Option<String>,
    format: Option<String>,
    rate_hz: Option<f64>,
    start_utc: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCsv {
    delimiter: Option<String>,
    decimal: Option<String>,
    skip_lines: Option<usize>,
    comment: Option<String>,
    units_row: Option<bool>,
    encoding: Option<String>,
    header: Option<bool>,
    names: Option<Vec<String>>,
    trailing_delimiter: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    mass: String,
    columns: Vec<String>,
    unit: String,
    #[serde(default)]
    orientation: Option<toml::Value>,
    #[serde(default)]
    forward: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGps {
    lat: Option<String>,
    lon: Option<String>,
    speed: Option<String>,
}

/// A refusal of `path`'s `key` = `value`.
pub(crate) fn map_error(
    path: &Path,
    key: impl Into<String>,
    value: impl Into<String>,
    message: impl Into<String>,
) -> IngestError {
    IngestError::Map {
        map: path.into(),
        key: key.into(),
        value: value.into(),
        message: message.into(),
    }
}

fn one_byte(path: &Path, key: &str, v: &str) -> Result<u8, IngestError> {
    let named = match v {
        "tab" | "\\t" | "\t" => Some(b'\t'),
        "space" | " " => Some(b' '),
        _ => None,
    };
    if let Some(b) = named {
        return Ok(b);
    }
    match v.as_bytes() {
        [b] if b.is_ascii() => Ok(*b),
        _ => Err(map_error(
            path,
            key,
            v,
            "must be one ASCII character (or \"tab\", \"space\")",
        )),
    }
}

impl RecordingMap {
    /// The map through which a canonical acceleration CSV (`t_s`, `<mass>_acc_m_s2` /
    /// `<mass>_acc_g` columns) with GPS columns `lat_deg`, `lon_deg` (and optionally
    /// `gps_speed_m_s`) is read, so that its positions reach the outputs as a logger's
    /// `[gps]` do: each vertical channel a one-column sensor on its mass, time in seconds.
    /// `None` for a file without both GPS columns (or not CSV): it is read as it always was.
    ///
    /// # Errors
    /// [`IngestError::Io`] when the file cannot be read; [`IngestError::Logger`] for a
    /// three-axis channel (`<mass>_x`, `<mass>_y`) beside GPS columns, which needs a map of
    /// its own.
    pub fn for_gps_columns(path: &Path) -> Result<Option<Self>, IngestError> {
        use std::io::BufRead;
        if !path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        {
            return Ok(None);
        }
        let io = |source| IngestError::Io {
            path: path.into(),
            source,
        };
        let mut first = String::new();
        std::io::BufReader::new(std::fs::File::open(path).map_err(io)?)
            .read_line(&mut first)
            .map_err(io)?;
        let header: Vec<String> = first
            .trim_start_matches('\u{feff}')
            .trim_end()
            .split(',')
            .map(|h| h.trim().to_string())
            .collect();
        let has = |c: &str| header.iter().any(|h| h == c);
        if !(has("lat_deg") && has("lon_deg") && has("t_s")) {
            return Ok(None);
        }
        let mut text = String::from(
            "[time]\ncolumn = \"t_s\"\nunit = \"s\"\n[csv]\ndelimiter = \",\"\ndecimal = \".\"\n\
             header = true\nskip_lines = 0\nunits_row = false\ntrailing_delimiter = false\n",
        );
        for h in &header {
            let Some((mass, unit)) = wheelvib_wire::stream::parse_acc_column(h) else {
                continue;
            };
            if mass.ends_with("_x") || mass.ends_with("_y") {
                return Err(IngestError::Logger {
                    path: path.into(),
                    row: None,
                    line: None,
                    column: Some(h.clone()),
                    message: "a file with GPS columns (lat_deg, lon_deg) is read through a \
                              recording map built from its vertical channels; a three-axis \
                              sensor's channels need a map of your own (--map, \
                              docs/inputs.md)"
                        .into(),
                });
            }
            let unit = match unit {
                wheelvib_wire::AccelUnit::MetrePerSecond2 => "m/s2",
                wheelvib_wire::AccelUnit::StandardGravity => "g",
            };
            text.push_str(&format!(
                "[sensors.{mass}]\nmass = \"{mass}\"\ncolumns = [\"{h}\"]\nunit = \"{unit}\"\n"
            ));
        }
        text.push_str("[gps]\nlat = \"lat_deg\"\nlon = \"lon_deg\"\n");
        if has("gps_speed_m_s") {
            text.push_str("speed = \"gps_speed_m_s\"\n");
        }
        Self::parse(path, &text).map(Some)
    }

    /// Reads and checks a map file.
    pub fn load(path: &Path) -> Result<Self, IngestError> {
        let text = std::fs::read_to_string(path).map_err(|source| IngestError::Io {
            path: path.into(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Checks a map's text (`path` names it in messages).
    pub fn parse(path: &Path, text: &str) -> Result<Self, IngestError> {
        let raw: RawMap = toml::from_str(text).map_err(|e| {
            let span = e
                .span()
                .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
            let where_ = span.map_or(String::new(), |l| format!(" (line {l})"));
            map_error(
                path,
                "-",
                "-",
                format!("{}{where_}", e.message().trim_end()),
            )
        })?;
        let time = Self::time(path, &raw.time)?;
        if let Some(s) = &raw.time.start_utc {
            check_start_utc(s).map_err(|m| map_error(path, "time.start_utc", s, m))?;
        }
        let (csv, names) = match &raw.csv {
            None => (DialectOverrides::default(), None),
            Some(c) => Self::csv(path, c)?,
        };
        if raw.sensors.is_empty() {
            return Err(map_error(
                path,
                "sensors",
                "(none)",
                "a map needs at least one [sensors.<name>] table",
            ));
        }
        let mut sensors = Vec::with_capacity(raw.sensors.len());
        for (name, s) in &raw.sensors {
            sensors.push(Self::sensor(path, name, s)?);
        }
        let gps = raw.gps.map_or_else(MapGps::default, |g| MapGps {
            lat: g.lat,
            lon: g.lon,
            speed: g.speed,
        });
        match (&gps.lat, &gps.lon, &gps.speed) {
            (Some(_), None, _) => {
                return Err(map_error(
                    path,
                    "gps.lon",
                    "(none)",
                    "gps.lat needs gps.lon",
                ));
            }
            (None, Some(_), _) => {
                return Err(map_error(
                    path,
                    "gps.lat",
                    "(none)",
                    "gps.lon needs gps.lat",
                ));
            }
            (None, None, Some(speed)) => {
                return Err(map_error(
                    path,
                    "gps.speed",
                    speed,
                    "a GPS speed needs gps.lat and gps.lon",
                ));
            }
            _ => {}
        }
        let map = Self {
            path: path.into(),
            time,
            start_utc: raw.time.start_utc.clone(),
            csv,
            names,
            sensors,
            gps,
        };
        map.check_columns_once()?;
        Ok(map)
    }

    fn time(path: &Path, t: &RawTime) -> Result<MapTime, IngestError> {
        match (&t.column, t.rate_hz) {
            (Some(_), Some(r)) => Err(map_error(
                path,
                "time.rate_hz",
                r.to_string(),
                "give either time.column (with time.unit) or time.rate_hz, not both",
            )),
            (None, Some(r)) => {
                if !(r.is_finite() && r > 0.0) {
                    return Err(map_error(
                        path,
                        "time.rate_hz",
                        r.to_string(),
                        "must be a positive rate in Hz",
                    ));
                }
                for (k, v) in [("time.unit", &t.unit), ("time.format", &t.format)] {
                    if let Some(v) = v {
                        return Err(map_error(
                            path,
                            k,
                            v,
                            "has no meaning with time.rate_hz (no time column)",
                        ));
                    }
                }
                Ok(MapTime::Rate { rate_hz: r })
            }
            (None, None) => Err(map_error(
                path,
                "time",
                "(empty)",
                "give time.column and time.unit, or time.rate_hz for a file without a time column",
            )),
            (Some(column), None) => {
                let unit_text = t.unit.as_deref().ok_or_else(|| {
                    map_error(
                        path,
                        "time.unit",
                        "(missing)",
                        format!("the unit of `{column}` is needed: one of {}", TIME_UNITS),
                    )
                })?;
                let unit = TimeUnit::parse_name(unit_text).ok_or_else(|| {
                    map_error(
                        path,
                        "time.unit",
                        unit_text,
                        format!("unknown time unit: one of {TIME_UNITS}"),
                    )
                })?;
                let format = match (&t.format, unit.needs_format()) {
                    (Some(f), true) => Some(
                        TimeFormat::parse(f)
                            .map_err(|e| map_error(path, "time.format", f, e.to_string()))?,
                    ),
                    (Some(f), false) => {
                        return Err(map_error(
                            path,
                            "time.format",
                            f,
                            format!("has no meaning for the numeric unit {unit_text}"),
                        ));
                    }
                    (None, true) => None,
                    (None, false) => None,
                };
                Ok(MapTime::Column {
                    column: column.clone(),
                    unit,
                    format,
                    format_text: t.format.clone(),
                })
            }
        }
    }

    fn csv(
        path: &Path,
        c: &RawCsv,
    ) -> Result<(DialectOverrides, Option<Vec<String>>), IngestError> {
        let delimiter = c
            .delimiter
            .as_deref()
            .map(|v| one_byte(path, "csv.delimiter", v))
            .transpose()?;
        let decimal = match c.decimal.as_deref() {
            None => None,
            Some(".") => Some(b'.'),
            Some(",") => Some(b','),
            Some(v) => {
                return Err(map_error(path, "csv.decimal", v, "must be \".\" or \",\""));
            }
        };
        if let (Some(d), Some(s)) = (delimiter, decimal)
            && d == s
        {
            return Err(map_error(
                path,
                "csv.decimal",
                (s as char).to_string(),
                "is also the delimiter",
            ));
        }
        let comment = c
            .comment
            .as_deref()
            .map(|v| one_byte(path, "csv.comment", v))
            .transpose()?;
        let encoding = c
            .encoding
            .as_deref()
            .map(|v| {
                Encoding::parse_name(v).ok_or_else(|| {
                    map_error(
                        path,
                        "csv.encoding",
                        v,
                        "unknown encoding: one of utf-8, utf-8-bom, latin-1, windows-1250",
                    )
                })
            })
            .transpose()?;
        if let Some(names) = &c.names {
            if c.header == Some(true) {
                return Err(map_error(
                    path,
                    "csv.names",
                    names.join(","),
                    "names columns of a file without a header row: set csv.header = false",
                ));
            }
            for (i, n) in names.iter().enumerate() {
                if n.trim().is_empty() || names[..i].contains(n) {
                    return Err(map_error(
                        path,
                        "csv.names",
                        n,
                        "each name must be non-empty and given once",
                    ));
                }
            }
        }
        let header = match (&c.names, c.header) {
            (Some(_), _) => Some(false),
            (None, h) => h,
        };
        Ok((
            DialectOverrides {
                delimiter,
                decimal,
                skip_lines: c.skip_lines,
                comment: comment.map(Some),
                header,
                units_row: c.units_row,
                encoding,
                trailing_delimiter: c.trailing_delimiter,
            },
            c.names.clone(),
        ))
    }

    fn sensor(path: &Path, name: &str, s: &RawSensor) -> Result<MapSensor, IngestError> {
        let key = |k: &str| format!("sensors.{name}.{k}");
        if name.is_empty()
            || !name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(map_error(
                path,
                format!("sensors.{name}"),
                name,
                "a sensor name is made of A-Z a-z 0-9 _ -",
            ));
        }
        let unit = MapUnit::parse(&s.unit).ok_or_else(|| {
            map_error(
                path,
                key("unit"),
                &s.unit,
                format!("unknown unit: one of {}", ACCEL_UNITS.join(", ")),
            )
        })?;
        if !matches!(s.columns.len(), 1 | 3) {
            return Err(map_error(
                path,
                key("columns"),
                format!("{:?}", s.columns),
                "one vertical column, or three (the device's x, y, z)",
            ));
        }
        let forward = s
            .forward
            .as_deref()
            .map(|f| {
                DeviceAxis::parse(f).map_err(|_| {
                    map_error(
                        path,
                        key("forward"),
                        f,
                        "a device axis: x, -x, y, -y, z or -z",
                    )
                })
            })
            .transpose()?;
        let orientation = match (&s.orientation, s.columns.len()) {
            (None, 1) => Orientation::Vertical,
            (None, _) => {
                return Err(map_error(
                    path,
                    key("orientation"),
                    "(missing)",
                    "a three-axis sensor needs an orientation: \"gravity\", the device axis \
                     that points up (e.g. \"-z\"), or a 3x3 rotation",
                ));
            }
            (Some(v), n) => {
                let o = Self::orientation(path, &key("orientation"), v, forward)?;
                if n == 1 && o != Orientation::Vertical {
                    return Err(map_error(
                        path,
                        key("orientation"),
                        v.to_string(),
                        "a one-column sensor is read as vertical, up positive: give three \
                         columns to rotate, or leave orientation out (a down-pointing \
                         column: orientation = \"-z\" needs three columns; use unit and sign \
                         in the logger instead)",
                    ));
                }
                o
            }
        };
        if forward.is_some() && s.columns.len() == 1 {
            return Err(map_error(
                path,
                key("forward"),
                s.forward.clone().unwrap_or_default(),
                "needs a three-axis sensor",
            ));
        }
        Ok(MapSensor {
            name: name.into(),
            mass: s.mass.clone(),
            columns: s.columns.clone(),
            unit,
            orientation,
        })
    }

    fn orientation(
        path: &Path,
        key: &str,
        v: &toml::Value,
        forward: Option<DeviceAxis>,
    ) -> Result<Orientation, IngestError> {
        let bad = |m: &str| map_error(path, key, v.to_string(), m);
        match v {
            toml::Value::String(s) if s == "gravity" => Ok(Orientation::Gravity { forward }),
            toml::Value::String(s) if s == "vertical" => Ok(Orientation::Vertical),
            toml::Value::String(s) => {
                let up = DeviceAxis::parse(s).map_err(|_| {
                    bad(
                        "unknown orientation: \"gravity\", a device axis (x, -x, y, -y, z, -z) \
                         or a 3x3 rotation [[..],[..],[..]]",
                    )
                })?;
                if let Some(f) = forward
                    && f.unit_vector()
                        .iter()
                        .zip(up.unit_vector())
                        .any(|(a, b)| *a != 0.0 && b != 0.0)
                {
                    return Err(map_error(
                        path,
                        key.replace("orientation", "forward"),
                        f.as_str(),
                        format!("is parallel to the up axis {}", up.as_str()),
                    ));
                }
                Ok(Orientation::Axis { up, forward })
            }
            toml::Value::Array(rows) => {
                let mut m = [[0.0; 3]; 3];
                if rows.len() != 3 {
                    return Err(bad("a rotation has three rows of three numbers"));
                }
                for (i, r) in rows.iter().enumerate() {
                    let r = r
                        .as_array()
                        .filter(|r| r.len() == 3)
                        .ok_or_else(|| bad("a rotation has three rows of three numbers"))?;
                    for (j, x) in r.iter().enumerate() {
                        m[i][j] = x
                            .as_float()
                            .or_else(|| x.as_integer().map(|i| i as f64))
                            .ok_or_else(|| bad("a rotation has three rows of three numbers"))?;
                    }
                }
                let r = Rotation::from_rows(m).map_err(|e| bad(&e.to_string()))?;
                Ok(Orientation::Matrix(r))
            }
            _ => Err(bad(
                "unknown orientation: \"gravity\", a device axis (x, -x, y, -y, z, -z) or a 3x3 \
                 rotation",
            )),
        }
    }

    /// Refuses a column given to two roles.
    fn check_columns_once(&self) -> Result<(), IngestError> {
        let mut seen: BTreeMap<&str, String> = BTreeMap::new();
        let mut uses: Vec<(String, &str)> = Vec::new();
        if let MapTime::Column { column, .. } = &self.time {
            uses.push(("time.column".into(), column));
        }
        for s in &self.sensors {
            for c in &s.columns {
                uses.push((format!("sensors.{}.columns", s.name), c));
            }
        }
        for (k, c) in self.gps.columns() {
            uses.push((k.into(), c));
        }
        for (key, column) in uses {
            if let Some(first) = seen.get(column) {
                return Err(map_error(
                    &self.path,
                    key,
                    column,
                    format!("column used twice: already {first}"),
                ));
            }
            seen.insert(column, key);
        }
        Ok(())
    }

    /// Checks the sensors' masses against the model's (`masses`, empty: any) and that at
    /// most one sensor sits on each mass.
    pub fn check_masses(&self, masses: &[String]) -> Result<(), IngestError> {
        for (i, s) in self.sensors.iter().enumerate() {
            if !masses.is_empty() && !masses.contains(&s.mass) {
                return Err(map_error(
                    &self.path,
                    format!("sensors.{}.mass", s.name),
                    &s.mass,
                    format!("unknown mass: the model's masses are {}", masses.join(", ")),
                ));
            }
            if let Some(first) = self.sensors[..i].iter().find(|o| o.mass == s.mass) {
                return Err(map_error(
                    &self.path,
                    format!("sensors.{}.mass", s.name),
                    &s.mass,
                    format!("sensor {} is on that mass already", first.name),
                ));
            }
        }
        Ok(())
    }

    /// Checks that every column the map names is in `header` (the file's own names, or
    /// `[csv] names`), and returns each one's index: time (if any), then each sensor's
    /// columns, then the GPS columns in [`MapGps::columns`] order.
    pub fn resolve(&self, file: &Path, header: &[String]) -> Result<Resolved, IngestError> {
        let find = |key: String, column: &str| -> Result<usize, IngestError> {
            header.iter().position(|h| h == column).ok_or_else(|| {
                map_error(
                    &self.path,
                    key,
                    column,
                    format!(
                        "no such column in {}: its columns are {}",
                        file.display(),
                        header
                            .iter()
                            .map(|h| format!("{h:?}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
        };
        let time = match &self.time {
            MapTime::Column { column, .. } => Some(find("time.column".into(), column)?),
            MapTime::Rate { .. } => None,
        };
        let mut sensors = Vec::with_capacity(self.sensors.len());
        for s in &self.sensors {
            let idx = s
                .columns
                .iter()
                .map(|c| find(format!("sensors.{}.columns", s.name), c))
                .collect::<Result<Vec<_>, _>>()?;
            sensors.push(idx);
        }
        let gps = self
            .gps
            .columns()
            .into_iter()
            .map(|(k, c)| find(k.into(), c))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Resolved { time, sensors, gps })
    }
}

/// Header indices of a map's columns in one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Resolved {
    /// The time column.
    pub time: Option<usize>,
    /// Each sensor's columns.
    pub sensors: Vec<Vec<usize>>,
    /// The GPS columns.
    pub gps: Vec<usize>,
}

/// Every time unit a map accepts, for messages.
pub const TIME_UNITS: &str = "s, ms, us, ns, epoch_s, epoch_ms, epoch_us, epoch_ns, \
                              time_of_day, datetime, delta_s, delta_ms";

/// Checks an RFC 3339 UTC start (`2019-06-18T14:00:00Z`, or a date `2019-06-18`).
pub fn check_start_utc(s: &str) -> Result<(), String> {
    parse_start_utc_ns(s).map(|_| ())
}

/// Nanoseconds since the Unix epoch of an RFC 3339 UTC start (`…Z` or `+00:00`), or of a
/// date alone (its midnight, UTC).
pub fn parse_start_utc_ns(s: &str) -> Result<i64, String> {
    let bad = || {
        format!(
            "not a UTC date-time: give e.g. 2019-06-18T14:00:00Z (RFC 3339, UTC) or a date \
             2019-06-18; got {s:?}"
        )
    };
    let s = s.trim();
    let (fmt, text) = if s.len() == 10 {
        ("%Y-%m-%dT%H:%M:%S", format!("{s}T00:00:00"))
    } else {
        let t = s
            .strip_suffix('Z')
            .or_else(|| s.strip_suffix("+00:00"))
            .ok_or_else(bad)?;
        ("%Y-%m-%dT%H:%M:%S%.f", t.to_string())
    };
    let f = TimeFormat::parse(fmt).map_err(|_| bad())?;
    f.parse_ns(text.as_bytes()).map_err(|_| bad())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RecordingMap, IngestError> {
        RecordingMap::parse(Path::new("m.toml"), text)
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    const SENSOR: &str = "[sensors.seat]\nmass = \"seat\"\ncolumns = [\"az\"]\nunit = \"g\"\n";

    #[test]
    fn a_full_map_parses() {
        let m = parse(
            "[time]\ncolumn = \"ts\"\nunit = \"epoch_ms\"\n[csv]\ndelimiter = \";\"\n\
             decimal = \",\"\nencoding = \"windows-1250\"\n\
             [sensors.frame]\nmass = \"suspension\"\ncolumns = [\"x\",\"y\",\"z\"]\n\
             unit = \"m/s2\"\norientation = \"gravity\"\nforward = \"-y\"\n\
             [gps]\nlat = \"Lat\"\nlon = \"Lon\"\n",
        )
        .unwrap();
        assert_eq!(m.sensors.len(), 1);
        assert!(m.sensors[0].triaxial());
        assert_eq!(m.csv.delimiter, Some(b';'));
        assert_eq!(m.csv.decimal, Some(b','));
        assert!(matches!(
            m.sensors[0].orientation,
            Orientation::Gravity { forward: Some(_) }
        ));
        let header: Vec<String> = ["ts", "x", "y", "z", "Lat", "Lon"]
            .map(String::from)
            .to_vec();
        let r = m.resolve(Path::new("f.csv"), &header).unwrap();
        assert_eq!(r.time, Some(0));
        assert_eq!(r.sensors, vec![vec![1, 2, 3]]);
        assert_eq!(r.gps, vec![4, 5]);
    }

    #[test]
    fn bad_maps_name_the_file_key_and_value() {
        let cases = [
            (
                format!("[time]\ncolumn = \"t\"\nunit = \"fortnights\"\n{SENSOR}"),
                "time.unit",
                "fortnights",
            ),
            (
                "[time]\nrate_hz = 100\n[sensors.seat]\nmass = \"seat\"\ncolumns = [\"az\"]\nunit = \"furlong\"\n"
                    .to_string(),
                "sensors.seat.unit",
                "furlong",
            ),
            (
                "[time]\nrate_hz = 100\n[sensors.s]\nmass = \"seat\"\ncolumns = [\"a\",\"b\",\"c\"]\nunit = \"g\"\norientation = \"sideways\"\n"
                    .to_string(),
                "sensors.s.orientation",
                "sideways",
            ),
            (
                "[time]\ncolumn = \"az\"\nunit = \"s\"\n[sensors.seat]\nmass = \"seat\"\ncolumns = [\"az\"]\nunit = \"g\"\n"
                    .to_string(),
                "sensors.seat.columns",
                "az",
            ),
            (
                format!("[time]\nrate_hz = -3\n{SENSOR}"),
                "time.rate_hz",
                "-3",
            ),
            (
                format!("[time]\nrate_hz = 100\n{SENSOR}[gps]\nlat = \"Lat\"\n"),
                "gps.lon",
                "gps.lat needs gps.lon",
            ),
            (
                format!("[time]\nrate_hz = 100\n{SENSOR}[gps]\nspeed = \"v\"\n"),
                "gps.speed",
                "needs gps.lat and gps.lon",
            ),
        ];
        for (text, key, value) in cases {
            let e = err(&text);
            assert!(e.contains("m.toml"), "{e}");
            assert!(e.contains(key), "{key}: {e}");
            assert!(e.contains(value), "{value}: {e}");
        }
        let m = parse(&format!("[time]\nrate_hz = 100\n{SENSOR}")).unwrap();
        let e = m
            .check_masses(&["head".into(), "pelvis".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sensors.seat.mass") && e.contains("seat"), "{e}");
        let e = m
            .resolve(Path::new("f.csv"), &["t".into(), "ax".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sensors.seat.columns") && e.contains("az"),
            "{e}"
        );
    }

    #[test]
    fn unknown_keys_are_refused() {
        let e = err(&format!("[time]\nrate_hz = 100\nspeed = 3\n{SENSOR}"));
        assert!(e.contains("m.toml") && e.contains("speed"), "{e}");
    }

    #[test]
    fn start_utc_parses() {
        assert_eq!(
            parse_start_utc_ns("1970-01-01T00:00:01Z"),
            Ok(1_000_000_000)
        );
        assert_eq!(parse_start_utc_ns("1970-01-02"), Ok(86_400_000_000_000));
        assert!(parse_start_utc_ns("yesterday").is_err());
    }
}
