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

/// Road columns of an excitation chunk.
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
}

/// A run of road-excitation samples. Zero rows marks the end of a stream.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcitationChunk {
    /// Sample times (s), strictly increasing, uniform.
    pub t_s: Vec<f64>,
    /// Road columns, same length as `t_s`.
    pub road: Road,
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
