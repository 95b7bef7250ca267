//! Alarms as UTF-8 JSON objects.

use serde::{Deserialize, Serialize};
use wheelvib_exposure::alarm::{Alarm, AlarmLevel};

use crate::stream::StreamId;
use crate::{MAX_ALARM_BYTES, WireError};

#[derive(Serialize)]
struct AlarmOut<'a> {
    trial: &'a str,
    chair: &'a str,
    t_s: f64,
    kind: &'a str,
    level: AlarmLevel,
    value: f64,
    threshold: f64,
    message: &'a str,
}

#[derive(Deserialize)]
struct AlarmIn {
    trial: String,
    chair: String,
    t_s: f64,
    kind: String,
    level: AlarmLevel,
    // JSON has no NaN/inf: serde_json writes them as null, read back as NaN.
    value: Option<f64>,
    threshold: Option<f64>,
    message: String,
}

/// Encodes an alarm as a JSON object with the `alarms` table fields plus `trial` and
/// `chair`. Non-finite `value`/`threshold` become `null`.
pub fn encode_alarm(id: &StreamId, alarm: &Alarm) -> Vec<u8> {
    let out = AlarmOut {
        trial: &id.trial,
        chair: &id.chair,
        t_s: alarm.t_s,
        kind: &alarm.kind,
        level: alarm.level,
        value: alarm.value,
        threshold: alarm.threshold,
        message: &alarm.message,
    };
    // A struct of strings and floats always serialises (non-finite floats become null).
    serde_json::to_vec(&out).unwrap_or_default()
}

/// Decodes an alarm JSON object; `null` `value`/`threshold` read as NaN.
pub fn decode_alarm(bytes: &[u8]) -> Result<(StreamId, Alarm), WireError> {
    if bytes.len() > MAX_ALARM_BYTES {
        return Err(WireError::TooLarge {
            bytes: bytes.len(),
            limit: MAX_ALARM_BYTES,
        });
    }
    let a: AlarmIn = serde_json::from_slice(bytes)?;
    let id = StreamId::new(&a.trial, &a.chair)?;
    let alarm = Alarm {
        t_s: a.t_s,
        kind: a.kind,
        level: a.level,
        value: a.value.unwrap_or(f64::NAN),
        threshold: a.threshold.unwrap_or(f64::NAN),
        message: a.message,
    };
    Ok((id, alarm))
}
