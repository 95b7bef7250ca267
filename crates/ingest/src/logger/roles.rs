//! Guessing what each column of a logger file holds from its header name, its units-row
//! entry and a few statistics of its first values.

use super::dialect::{is_time_like, normalize_unit};

/// A sensor axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// X axis.
    X,
    /// Y axis.
    Y,
    /// Z axis.
    Z,
    /// A single unlabeled (vertical) acceleration.
    Vertical,
}

/// The unit of an acceleration column, as far as it could be told.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AccelUnitGuess {
    /// Metres per second squared.
    MPerS2,
    /// Standard gravity (g-force).
    G,
    /// Thousandths of g.
    Mg,
    /// Not known.
    Unknown,
}

impl AccelUnitGuess {
    /// The map-file spelling (`m/s2`, `g`, `mg`, `unknown`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::MPerS2 => "m/s2",
            Self::G => "g",
            Self::Mg => "mg",
            Self::Unknown => "unknown",
        }
    }
}

/// What a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Time stamps (any `TimeUnit`).
    Time,
    /// Acceleration along an axis.
    Accel {
        /// The axis.
        axis: Axis,
        /// The unit, if it could be told.
        unit: AccelUnitGuess,
    },
    /// Angular rate about an axis.
    Gyro {
        /// The axis.
        axis: Axis,
    },
    /// GPS latitude.
    Latitude,
    /// GPS longitude.
    Longitude,
    /// Ground speed.
    Speed,
    /// Anything else (magnetometer, magnitudes, counters, …).
    Other,
}

/// A role guess for one column and why it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct Guess {
    /// The guessed role.
    pub role: Role,
    /// One human sentence saying why.
    pub reason: String,
}

/// Statistics of a column's first rows, computed by the caller.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ColumnStats {
    /// Whether the values parsed as numbers.
    pub numeric: bool,
    /// Mean of the numeric values.
    pub mean: f64,
    /// Minimum of the numeric values.
    pub min: f64,
    /// Maximum of the numeric values.
    pub max: f64,
    /// The first value as text when the column is not numeric.
    pub first_text: Option<String>,
}

/// Parses an acceleration unit as a map file or a header writes it: `m/s2`, `m/s²`,
/// `m/s^2`, `m s-2`, `g`, `g-force`, `mg` (brackets, case and blanks ignored).
pub fn parse_accel_unit(text: &str) -> Option<AccelUnitGuess> {
    match normalize_unit(text).as_str() {
        "m/s2" | "m/s²" | "m/s^2" | "ms-2" | "ms^-2" | "m/s/s" | "mps2" | "m/sec2" | "m/sec^2" => {
            Some(AccelUnitGuess::MPerS2)
        }
        "g" | "gs" | "g-force" | "gforce" | "gf" => Some(AccelUnitGuess::G),
        "mg" => Some(AccelUnitGuess::Mg),
        _ => None,
    }
}

/// What kind of sensor a name word stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sensor {
    Accel,
    /// g-force: acceleration in g.
    GForce,
    Gyro,
    Magnetometer,
}

/// The sensor named by a whole word.
fn sensor_word(word: &str) -> Option<Sensor> {
    match word {
        "accelerometer" | "accel" | "acc" | "acceleration" | "accelerations" | "accl" | "a" => {
            Some(Sensor::Accel)
        }
        "gforce" | "gf" => Some(Sensor::GForce),
        "gyro" | "gyroscope" | "gyr" | "rot" | "rotation" | "angular" | "w" | "omega" | "g" => {
            Some(Sensor::Gyro)
        }
        "magnetometer" | "mag" | "magnetic" | "m" => Some(Sensor::Magnetometer),
        _ => None,
    }
}

/// An axis letter.
fn axis_letter(c: char) -> Option<Axis> {
    match c {
        'x' => Some(Axis::X),
        'y' => Some(Axis::Y),
        'z' => Some(Axis::Z),
        _ => None,
    }
}

/// Splits a compact word such as `accz`, `xaccel`, `gfz` into sensor and axis.
fn compact_sensor(word: &str) -> Option<(Sensor, Axis)> {
    let mut chars = word.chars();
    let last = word.chars().last().and_then(axis_letter);
    let first = chars.next().and_then(axis_letter);
    if let Some(axis) = last
        && let Some(s) = sensor_word(&word[..word.len() - 1])
    {
        return Some((s, axis));
    }
    if let Some(axis) = first
        && let Some(s) = sensor_word(&word[1..])
    {
        return Some((s, axis));
    }
    None
}

/// The header text without bracketed parts, and the bracketed parts.
fn split_brackets(name: &str) -> (String, Vec<String>) {
    let mut bare = String::new();
    let mut inside = Vec::new();
    let mut current = String::new();
    let mut depth = 0usize;
    for c in name.chars() {
        match c {
            '(' | '[' | '{' => {
                depth += 1;
                bare.push(' ');
            }
            ')' | ']' | '}' if depth > 0 => {
                depth -= 1;
                if depth == 0 {
                    inside.push(std::mem::take(&mut current));
                }
            }
            _ if depth > 0 => current.push(c),
            _ => bare.push(c),
        }
    }
    if !current.is_empty() {
        inside.push(current);
    }
    (bare, inside)
}

/// Lower-case words of a header: split on non-alphanumerics and at lower→upper
/// boundaries (`AccZ` → `acc`, `z`).
fn words(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for part in text.split(|c: char| !c.is_alphanumeric()) {
        let mut word = String::new();
        let mut prev_lower = false;
        for c in part.chars() {
            if c.is_uppercase() && prev_lower && !word.is_empty() {
                out.push(std::mem::take(&mut word).to_lowercase());
            }
            prev_lower = c.is_lowercase() || c.is_ascii_digit();
            word.push(c);
        }
        if !word.is_empty() {
            out.push(word.to_lowercase());
        }
    }
    out
}

/// The role of one column from its name alone (acceleration units still open), with a
/// reason.
fn role_from_name(name: &str, unit_text: &[String]) -> Option<(Role, String)> {
    let (bare, brackets) = split_brackets(name);
    let lower_name = name.to_lowercase();
    let compact: String = bare
        .chars()
        .filter(|c| c.is_alphanumeric())
        .flat_map(char::to_lowercase)
        .collect();
    let words = words(&bare);
    let has = |w: &[&str]| words.iter().any(|x| w.contains(&x.as_str()));
    let units: Vec<String> = brackets
        .iter()
        .chain(unit_text)
        .map(|u| normalize_unit(u))
        .collect();
    let unit_is = |u: &[&str]| units.iter().any(|x| u.contains(&x.as_str()));
    let quoted = format!("header '{}'", name.trim());

    // GPS.
    if has(&["lat", "latitude"]) {
        return Some((Role::Latitude, format!("{quoted} names a latitude")));
    }
    if has(&["lon", "lng", "long", "longitude"]) {
        return Some((Role::Longitude, format!("{quoted} names a longitude")));
    }
    if has(&["speed", "velocity", "vel", "spd"]) {
        return Some((Role::Speed, format!("{quoted} names a speed")));
    }
    if has(&["total", "magnitude", "norm", "abs", "resultant", "sum"]) {
        return Some((
            Role::Other,
            format!("{quoted} names a magnitude, not an axis"),
        ));
    }

    // Sensor and axis: compact forms (`Az`, `gFz`, `accel_x`) first, then words.
    let axis_word = words.iter().rev().find_map(|w| {
        let mut c = w.chars();
        match (c.next(), c.next()) {
            (Some(a), None) => axis_letter(a),
            _ => None,
        }
    });
    let mut sensor = compact_sensor(&compact).map(|(s, a)| (s, Some(a)));
    if sensor.is_none() {
        sensor = words
            .iter()
            .find_map(|w| compact_sensor(w).map(|(s, a)| (s, Some(a))))
            .or_else(|| {
                // Single-letter words (`a`, `g`, `w`, `m`) only count with an axis word.
                words
                    .iter()
                    .filter(|w| w.chars().count() > 1 || axis_word.is_some())
                    .find_map(|w| sensor_word(w))
                    .map(|s| (s, axis_word))
            });
    }
    if unit_is(&["rad/s", "deg/s", "°/s", "dps", "rpm"])
        || lower_name.contains("rad/s")
        || lower_name.contains("deg/s")
    {
        let axis = sensor
            .and_then(|(_, a)| a)
            .or(axis_word)
            .unwrap_or(Axis::Vertical);
        return Some((
            Role::Gyro { axis },
            format!("{quoted} has an angular-rate unit"),
        ));
    }
    if unit_is(&["µt", "μt", "ut", "gauss"]) {
        return Some((
            Role::Other,
            format!("{quoted} has a magnetic-field unit (magnetometer)"),
        ));
    }
    match sensor {
        Some((Sensor::Magnetometer, _)) => {
            return Some((Role::Other, format!("{quoted} names a magnetometer")));
        }
        Some((Sensor::Gyro, axis)) => {
            let axis = axis.unwrap_or(Axis::Vertical);
            return Some((Role::Gyro { axis }, format!("{quoted} names a gyroscope")));
        }
        Some((s @ (Sensor::Accel | Sensor::GForce), axis)) => {
            let unit = if s == Sensor::GForce
                || lower_name.contains("g-force")
                || lower_name.contains("gforce")
            {
                AccelUnitGuess::G
            } else {
                units
                    .iter()
                    .find_map(|u| parse_accel_unit(u))
                    .or_else(|| {
                        ["m/s²", "m/s^2", "m/s2", "m/s˛"]
                            .iter()
                            .any(|u| lower_name.contains(u))
                            .then_some(AccelUnitGuess::MPerS2)
                    })
                    .unwrap_or(AccelUnitGuess::Unknown)
            };
            let axis_text = match axis {
                Some(a) => format!("axis {a:?}"),
                None => "no axis (taken as the vertical)".to_owned(),
            };
            let unit_text = match unit {
                AccelUnitGuess::Unknown => String::new(),
                u if s == Sensor::GForce => format!(", unit {} (g-force)", u.as_str()),
                u => format!(", unit {} from the header/units", u.as_str()),
            };
            return Some((
                Role::Accel {
                    axis: axis.unwrap_or(Axis::Vertical),
                    unit,
                },
                format!("{quoted} names an acceleration, {axis_text}{unit_text}"),
            ));
        }
        None => {}
    }

    // Time.
    let time_words = [
        "time",
        "timestamp",
        "t",
        "ts",
        "elapsed",
        "datetime",
        "date",
        "clock",
        "epoch",
        "unix",
        "utc",
        "seconds",
        "sec",
        "millis",
        "dt",
        "delta",
        "interval",
        "zeit",
        "tijd",
        "temps",
        "czas",
        "čas",
        "cas",
    ];
    if has(&time_words) || compact == "ts" || compact == "ms" {
        return Some((Role::Time, format!("{quoted} names a time")));
    }
    None
}

/// Guesses the role of every column.
///
/// `units` is the units row, if any; `stats` are per-column statistics of the first rows
/// (missing entries count as non-numeric). Acceleration units come from the header text
/// or the units row; otherwise one unit is guessed for all acceleration columns together
/// from the values: an axis with |mean| near 1000 → mg, near 9.8 → m/s², near 1 → g;
/// failing that, max |value| > 4 → m/s², else g.
pub fn guess_roles(
    header: &[String],
    units: Option<&[String]>,
    stats: &[ColumnStats],
) -> Vec<Guess> {
    let mut guesses: Vec<Guess> = header
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let unit_text: Vec<String> = units
                .and_then(|u| u.get(i))
                .filter(|u| !u.trim().is_empty())
                .cloned()
                .into_iter()
                .collect();
            let stat = stats.get(i);
            if let Some((role, reason)) = role_from_name(name, &unit_text) {
                return Guess { role, reason };
            }
            if let Some(text) = stat
                .and_then(|s| s.first_text.as_deref())
                .filter(|t| is_time_like(t))
            {
                return Guess {
                    role: Role::Time,
                    reason: format!(
                        "column '{}' holds clock times such as '{text}'",
                        name.trim()
                    ),
                };
            }
            Guess {
                role: Role::Other,
                reason: format!("header '{}' names no known quantity", name.trim()),
            }
        })
        .collect();

    // One unit for every acceleration column whose unit is still open.
    let open: Vec<usize> = guesses
        .iter()
        .enumerate()
        .filter(|(i, g)| {
            matches!(
                g.role,
                Role::Accel {
                    unit: AccelUnitGuess::Unknown,
                    ..
                }
            ) && stats.get(*i).is_some_and(|s| s.numeric)
        })
        .map(|(i, _)| i)
        .collect();
    if open.is_empty() {
        return guesses;
    }
    let all_accel: Vec<(usize, &ColumnStats)> = guesses
        .iter()
        .enumerate()
        .filter(|(_, g)| matches!(g.role, Role::Accel { .. }))
        .filter_map(|(i, _)| stats.get(i).filter(|s| s.numeric).map(|s| (i, s)))
        .collect();
    let near = |lo: f64, hi: f64| {
        all_accel
            .iter()
            .find(|(_, s)| (lo..=hi).contains(&s.mean.abs()))
            .map(|&(i, s)| (i, s.mean))
    };
    let max_abs = all_accel
        .iter()
        .map(|(_, s)| s.min.abs().max(s.max.abs()))
        .fold(0.0f64, f64::max);
    let (unit, why) = if let Some((i, mean)) = near(700.0, 1300.0) {
        (
            AccelUnitGuess::Mg,
            format!(
                "|mean| {:.1} on '{}' is near 1000 mg",
                mean.abs(),
                header[i].trim()
            ),
        )
    } else if let Some((i, mean)) = near(7.0, 13.0) {
        (
            AccelUnitGuess::MPerS2,
            format!(
                "|mean| {:.2} on '{}' is near 9.8 m/s²",
                mean.abs(),
                header[i].trim()
            ),
        )
    } else if let Some((i, mean)) = near(0.7, 1.3) {
        (
            AccelUnitGuess::G,
            format!(
                "|mean| {:.3} on '{}' is near 1 g",
                mean.abs(),
                header[i].trim()
            ),
        )
    } else if max_abs > 4.0 {
        (
            AccelUnitGuess::MPerS2,
            format!("max |value| {max_abs:.2} exceeds 4"),
        )
    } else {
        (
            AccelUnitGuess::G,
            format!("max |value| {max_abs:.2} is at most 4"),
        )
    };
    for i in open {
        if let Role::Accel { axis, .. } = guesses[i].role {
            guesses[i].role = Role::Accel { axis, unit };
            guesses[i].reason = format!(
                "{}; unit {} guessed from the values: {why}",
                guesses[i].reason,
                unit.as_str()
            );
        }
    }
    guesses
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(mean: f64, min: f64, max: f64) -> ColumnStats {
        ColumnStats {
            numeric: true,
            mean,
            min,
            max,
            first_text: None,
        }
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn accel_units_as_written() {
        for (text, unit) in [
            ("m/s2", AccelUnitGuess::MPerS2),
            ("m/s²", AccelUnitGuess::MPerS2),
            ("(m/s^2)", AccelUnitGuess::MPerS2),
            ("[m/s˛]", AccelUnitGuess::MPerS2),
            ("g", AccelUnitGuess::G),
            ("[G]", AccelUnitGuess::G),
            ("g-force", AccelUnitGuess::G),
            ("mg", AccelUnitGuess::Mg),
        ] {
            assert_eq!(parse_accel_unit(text), Some(unit), "{text}");
        }
        assert_eq!(parse_accel_unit("rad/s"), None);
    }

    #[test]
    fn units_from_header_units_row_and_values() {
        let header = names(&["Ax [g]", "ay", "az", "t"]);
        let units = names(&["", "mg", "", "s"]);
        let st = vec![
            stats(0.0, -0.1, 0.1),
            stats(0.0, -50.0, 50.0),
            stats(1000.0, 900.0, 1100.0),
            stats(1.0, 0.0, 2.0),
        ];
        let g = guess_roles(&header, Some(&units), &st);
        assert_eq!(
            g[0].role,
            Role::Accel {
                axis: Axis::X,
                unit: AccelUnitGuess::G
            }
        );
        assert_eq!(
            g[1].role,
            Role::Accel {
                axis: Axis::Y,
                unit: AccelUnitGuess::Mg
            }
        );
        // z: from the values (|mean| near 1000 → mg).
        assert_eq!(
            g[2].role,
            Role::Accel {
                axis: Axis::Z,
                unit: AccelUnitGuess::Mg
            }
        );
        assert!(
            g[2].reason.contains("guessed from the values"),
            "{}",
            g[2].reason
        );
        assert_eq!(g[3].role, Role::Time);

        let header = names(&["ax", "ay", "az"]);
        let ms2 = guess_roles(
            &header,
            None,
            &[
                stats(0.1, -1.0, 1.0),
                stats(0.0, -1.0, 1.0),
                stats(9.79, 8.0, 11.0),
            ],
        );
        assert!(ms2.iter().all(|g| matches!(
            g.role,
            Role::Accel {
                unit: AccelUnitGuess::MPerS2,
                ..
            }
        )));
        let linear = guess_roles(
            &header,
            None,
            &[
                stats(0.0, -6.0, 6.0),
                stats(0.0, -1.0, 1.0),
                stats(0.0, -2.0, 2.0),
            ],
        );
        assert!(
            matches!(
                linear[0].role,
                Role::Accel {
                    unit: AccelUnitGuess::MPerS2,
                    ..
                }
            ),
            "max > 4"
        );
        let small = guess_roles(
            &header,
            None,
            &[
                stats(0.0, -0.5, 0.5),
                stats(0.0, -1.0, 1.0),
                stats(0.0, -2.0, 2.0),
            ],
        );
        assert!(
            matches!(
                small[0].role,
                Role::Accel {
                    unit: AccelUnitGuess::G,
                    ..
                }
            ),
            "max ≤ 4"
        );
    }

    #[test]
    fn text_clock_columns_are_time() {
        let header = names(&["stamp", "value"]);
        let st = vec![
            ColumnStats {
                first_text: Some("14:34:33:116".into()),
                ..ColumnStats::default()
            },
            stats(1.0, 0.0, 2.0),
        ];
        let g = guess_roles(&header, None, &st);
        assert_eq!(g[0].role, Role::Time);
        assert_eq!(g[1].role, Role::Other);
    }
}
