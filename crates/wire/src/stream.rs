//! Stream identity and excitation chunks.

use std::fmt;

/// One wheelchair in one trial. Both parts are short strings of `[A-Za-z0-9_-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StreamId {
    /// Trial name.
    pub trial: String,
    /// Chair name.
    pub chair: String,
}

/// A stream name part that is not `[A-Za-z0-9_-]{1,64}`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {what} name {value:?}: use 1-64 characters of [A-Za-z0-9_-]")]
pub struct InvalidName {
    /// `trial` or `chair`.
    pub what: &'static str,
    /// The offending value.
    pub value: String,
}

fn valid_part(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

impl StreamId {
    /// Validates and builds a stream id.
    pub fn new(trial: &str, chair: &str) -> Result<Self, InvalidName> {
        if !valid_part(trial) {
            return Err(InvalidName {
                what: "trial",
                value: trial.into(),
            });
        }
        if !valid_part(chair) {
            return Err(InvalidName {
                what: "chair",
                value: chair.into(),
            });
        }
        Ok(Self {
            trial: trial.into(),
            chair: chair.into(),
        })
    }
    /// `wheelvib/<trial>/<chair>/excitation`
    pub fn excitation_key(&self) -> String {
        format!("wheelvib/{}/{}/excitation", self.trial, self.chair)
    }
    /// `wheelvib/<trial>/<chair>/response`
    pub fn response_key(&self) -> String {
        format!("wheelvib/{}/{}/response", self.trial, self.chair)
    }
    /// `wheelvib/<trial>/<chair>/alarm`
    pub fn alarm_key(&self) -> String {
        format!("wheelvib/{}/{}/alarm", self.trial, self.chair)
    }
    /// `wheelvib/<trial>/<chair>/ended`: a liveliness token a subscriber declares once it
    /// has received the stream's end-of-stream marker (and so everything before it).
    pub fn ended_key(&self) -> String {
        format!("wheelvib/{}/{}/ended", self.trial, self.chair)
    }
    /// `wheelvib/<trial>/<chair>/recorded`: a liveliness token a results subscriber (`wheelvib
    /// record`) declares once it has the stream's results up to their end-of-stream batch;
    /// the node that published them keeps their recovery caches until it sees one.
    pub fn recorded_key(&self) -> String {
        format!("wheelvib/{}/{}/recorded", self.trial, self.chair)
    }
    /// Parses `wheelvib/<trial>/<chair>/<leaf>` and returns the id and the leaf.
    pub fn from_key(key: &str) -> Option<(Self, &str)> {
        let mut it = key.split('/');
        let (Some("wheelvib"), Some(trial), Some(chair), Some(leaf), None) =
            (it.next(), it.next(), it.next(), it.next(), it.next())
        else {
            return None;
        };
        Self::new(trial, chair).ok().map(|id| (id, leaf))
    }
}

impl fmt::Display for StreamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.trial, self.chair)
    }
}

/// Excitation columns of a chunk: road heights under the tyres, or accelerations measured
/// at masses.
#[derive(Debug, Clone, PartialEq)]
pub enum Road {
    /// Separate road heights under the front and the rear tyres (m).
    FrontRear {
        /// `front_m`
        front_m: Vec<f64>,
        /// `rear_m`
        rear_m: Vec<f64>,
    },
    /// One road profile under the front tyres; the rear sees it `wheelbase / speed` later.
    RoadSpeed {
        /// `road_m`
        road_m: Vec<f64>,
        /// `speed_m_s`, when recorded.
        speed_m_s: Option<Vec<f64>>,
    },
    /// Vertical accelerations measured at masses (m/s², up positive, as recorded: gravity and
    /// sensor bias included; offsets are removed downstream by the stage).
    Acceleration {
        /// One channel per measured mass, in the payload's (or file's) column order.
        channels: Vec<AccelChannel>,
    },
}

/// Standard gravity (m/s²), the factor of `<mass>_acc_g` columns.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// Suffix of an acceleration column in m/s²: `<mass>_acc_m_s2`.
pub const ACC_M_S2_SUFFIX: &str = "_acc_m_s2";

/// Suffix of an acceleration column in units of standard gravity: `<mass>_acc_g`.
pub const ACC_G_SUFFIX: &str = "_acc_g";

/// The road columns a payload or file may carry.
pub const ROAD_COLUMNS: [&str; 4] = ["front_m", "rear_m", "road_m", "speed_m_s"];

/// Unit of a recorded acceleration column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AccelUnit {
    /// `<mass>_acc_m_s2`.
    MetrePerSecond2,
    /// `<mass>_acc_g`: multiples of [`STANDARD_GRAVITY_M_S2`].
    StandardGravity,
}

impl AccelUnit {
    /// The factor that turns a value in this unit into m/s².
    pub fn to_m_s2(self) -> f64 {
        match self {
            AccelUnit::MetrePerSecond2 => 1.0,
            AccelUnit::StandardGravity => STANDARD_GRAVITY_M_S2,
        }
    }

    /// The column suffix of this unit.
    pub fn suffix(self) -> &'static str {
        match self {
            AccelUnit::MetrePerSecond2 => ACC_M_S2_SUFFIX,
            AccelUnit::StandardGravity => ACC_G_SUFFIX,
        }
    }
}

/// The mass and unit of an acceleration column (`<mass>_acc_m_s2` or `<mass>_acc_g`, with a
/// non-empty mass), or `None` for any other column name.
pub fn parse_acc_column(name: &str) -> Option<(&str, AccelUnit)> {
    [AccelUnit::MetrePerSecond2, AccelUnit::StandardGravity]
        .into_iter()
        .find_map(|unit| {
            name.strip_suffix(unit.suffix())
                .filter(|mass| !mass.is_empty())
                .map(|mass| (mass, unit))
        })
}

/// One measured acceleration channel of an excitation chunk.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelChannel {
    /// The mass the sensor is on (a mass name of the model).
    pub mass: String,
    /// Vertical acceleration (m/s², up positive, as recorded: gravity and sensor bias
    /// included).
    pub acc_m_s2: Vec<f64>,
}

impl AccelChannel {
    /// The channel's wire column name, `<mass>_acc_m_s2`.
    pub fn column(&self) -> String {
        format!("{}{ACC_M_S2_SUFFIX}", self.mass)
    }
}

impl Road {
    /// The data columns after `t_s`, in wire order, with their names.
    pub fn columns(&self) -> Vec<(std::borrow::Cow<'static, str>, &[f64])> {
        use std::borrow::Cow;
        match self {
            Road::FrontRear { front_m, rear_m } => vec![
                (Cow::Borrowed("front_m"), front_m.as_slice()),
                (Cow::Borrowed("rear_m"), rear_m.as_slice()),
            ],
            Road::RoadSpeed { road_m, speed_m_s } => {
                let mut cols = vec![(Cow::Borrowed("road_m"), road_m.as_slice())];
                if let Some(s) = speed_m_s {
                    cols.push((Cow::Borrowed("speed_m_s"), s.as_slice()));
                }
                cols
            }
            Road::Acceleration { channels } => channels
                .iter()
                .map(|c| (Cow::Owned(c.column()), c.acc_m_s2.as_slice()))
                .collect(),
        }
    }

    /// The same layout (columns, channels) with the rows `range` only (clamped to the
    /// columns' length).
    pub fn slice(&self, range: std::ops::Range<usize>) -> Road {
        let cut = |v: &[f64]| {
            let end = range.end.min(v.len());
            v[range.start.min(end)..end].to_vec()
        };
        match self {
            Road::FrontRear { front_m, rear_m } => Road::FrontRear {
                front_m: cut(front_m),
                rear_m: cut(rear_m),
            },
            Road::RoadSpeed { road_m, speed_m_s } => Road::RoadSpeed {
                road_m: cut(road_m),
                speed_m_s: speed_m_s.as_deref().map(cut),
            },
            Road::Acceleration { channels } => Road::Acceleration {
                channels: channels
                    .iter()
                    .map(|c| AccelChannel {
                        mass: c.mass.clone(),
                        acc_m_s2: cut(&c.acc_m_s2),
                    })
                    .collect(),
            },
        }
    }

    /// Appends the rows `range` of `other` (same layout: same columns, same channels in the
    /// same order). Returns false, changing nothing, when the layouts differ.
    pub fn extend_from(&mut self, other: &Road, range: std::ops::Range<usize>) -> bool {
        let same = match (&*self, other) {
            (Road::FrontRear { .. }, Road::FrontRear { .. }) => true,
            (Road::RoadSpeed { speed_m_s: a, .. }, Road::RoadSpeed { speed_m_s: b, .. }) => {
                a.is_some() == b.is_some()
            }
            (Road::Acceleration { channels: a }, Road::Acceleration { channels: b }) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.mass == y.mass)
            }
            _ => false,
        };
        if !same {
            return false;
        }
        let add = |to: &mut Vec<f64>, from: &[f64]| {
            let end = range.end.min(from.len());
            to.extend_from_slice(&from[range.start.min(end)..end]);
        };
        match (self, other) {
            (
                Road::FrontRear { front_m, rear_m },
                Road::FrontRear {
                    front_m: f,
                    rear_m: r,
                },
            ) => {
                add(front_m, f);
                add(rear_m, r);
            }
            (
                Road::RoadSpeed { road_m, speed_m_s },
                Road::RoadSpeed {
                    road_m: r,
                    speed_m_s: s,
                },
            ) => {
                add(road_m, r);
                if let (Some(to), Some(from)) = (speed_m_s, s) {
                    add(to, from);
                }
            }
            (Road::Acceleration { channels }, Road::Acceleration { channels: from }) => {
                for (to, from) in channels.iter_mut().zip(from) {
                    add(&mut to.acc_m_s2, &from.acc_m_s2);
                }
            }
            _ => {}
        }
        true
    }

    /// The same layout with zero rows (as the end-of-stream marker carries it).
    pub fn empty_like(&self) -> Road {
        self.slice(0..0)
    }

    /// True for [`Road::Acceleration`].
    pub fn is_acceleration(&self) -> bool {
        matches!(self, Road::Acceleration { .. })
    }
}

/// A run of excitation samples. Zero rows marks the end of a stream.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcitationChunk {
    /// Sample times (s), strictly increasing, uniform.
    pub t_s: Vec<f64>,
    /// Excitation columns, same length as `t_s`.
    pub road: Road,
    /// The receiver's position per sample, when the recording has GPS.
    pub gps: Option<Gps>,
}

/// Payload column of the latitude (degrees north, WGS 84).
pub const GPS_LAT_COLUMN: &str = "lat_deg";
/// Payload column of the longitude (degrees east, WGS 84).
pub const GPS_LON_COLUMN: &str = "lon_deg";
/// Payload column of the GPS ground speed (m/s).
pub const GPS_SPEED_COLUMN: &str = "gps_speed_m_s";

/// GPS positions carried with a chunk, one per sample: the last fix at or before the
/// sample's time. NaN where there is no fix (before the first, or a row the logger marked
/// as none).
#[derive(Debug, Clone, PartialEq)]
pub struct Gps {
    /// Latitude (degrees north, WGS 84).
    pub lat_deg: Vec<f64>,
    /// Longitude (degrees east, WGS 84).
    pub lon_deg: Vec<f64>,
    /// Ground speed (m/s), when the recording has it.
    pub speed_m_s: Option<Vec<f64>>,
}

impl Gps {
    /// The column names this track writes, in order: latitude, longitude, then the speed
    /// when there is one.
    pub fn column_names(with_speed: bool) -> Vec<String> {
        let mut v = vec![GPS_LAT_COLUMN.to_string(), GPS_LON_COLUMN.to_string()];
        if with_speed {
            v.push(GPS_SPEED_COLUMN.to_string());
        }
        v
    }

    /// The columns in [`Gps::column_names`] order.
    pub fn columns(&self) -> Vec<&[f64]> {
        let mut v = vec![self.lat_deg.as_slice(), self.lon_deg.as_slice()];
        if let Some(s) = &self.speed_m_s {
            v.push(s);
        }
        v
    }

    /// An empty track with the same columns.
    pub fn empty_like(&self) -> Self {
        Self {
            lat_deg: Vec::new(),
            lon_deg: Vec::new(),
            speed_m_s: self.speed_m_s.as_ref().map(|_| Vec::new()),
        }
    }

    /// Appends rows `range` of `other` (a track with the same columns).
    pub fn extend_from(&mut self, other: &Self, range: std::ops::Range<usize>) {
        self.lat_deg
            .extend_from_slice(&other.lat_deg[range.clone()]);
        self.lon_deg
            .extend_from_slice(&other.lon_deg[range.clone()]);
        if let (Some(a), Some(b)) = (&mut self.speed_m_s, &other.speed_m_s) {
            a.extend_from_slice(&b[range]);
        }
    }

    /// Rows `range` of the track.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Self {
        Self {
            lat_deg: self.lat_deg[range.clone()].to_vec(),
            lon_deg: self.lon_deg[range.clone()].to_vec(),
            speed_m_s: self.speed_m_s.as_ref().map(|s| s[range].to_vec()),
        }
    }
}

impl ExcitationChunk {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }
    /// True for the end-of-stream marker.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}
