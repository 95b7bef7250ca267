//! Time columns of logger files: units, text time formats, and streaming conversion of
//! a time column into seconds.
//!
//! Absolute times (Unix epoch, calendar date-times) are handled as exact integer
//! nanoseconds; only differences to the first sample are turned into `f64` seconds.

use thiserror::Error;

use super::dialect::parse_number;

/// Nanoseconds in one second.
const NS_PER_S: i64 = 1_000_000_000;
/// Nanoseconds in one day.
const NS_PER_DAY: i64 = 86_400 * NS_PER_S;
/// A step back of more than this in a time of day is a midnight roll-over.
const ROLLOVER_THRESHOLD_NS: i64 = 12 * 3_600 * NS_PER_S;

/// What the values of a time column mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TimeUnit {
    /// Seconds since some start.
    S,
    /// Milliseconds since some start.
    Ms,
    /// Microseconds since some start.
    Us,
    /// Nanoseconds since some start.
    Ns,
    /// Seconds since the Unix epoch (a fractional part is allowed).
    EpochS,
    /// Milliseconds since the Unix epoch (a fractional part is allowed).
    EpochMs,
    /// Microseconds since the Unix epoch.
    EpochUs,
    /// Nanoseconds since the Unix epoch.
    EpochNs,
    /// Clock time without a date, in a [`TimeFormat`].
    TimeOfDay,
    /// Calendar date and time (UTC unless the format has `%z`), in a [`TimeFormat`].
    DateTime,
    /// Seconds since the previous sample.
    DeltaS,
    /// Milliseconds since the previous sample.
    DeltaMs,
}

impl TimeUnit {
    /// Every unit, in declaration order.
    pub const ALL: [Self; 12] = [
        Self::S,
        Self::Ms,
        Self::Us,
        Self::Ns,
        Self::EpochS,
        Self::EpochMs,
        Self::EpochUs,
        Self::EpochNs,
        Self::TimeOfDay,
        Self::DateTime,
        Self::DeltaS,
        Self::DeltaMs,
    ];

    /// Parses a unit name as a map file writes it (`s`, `ms`, `us`, `ns`, `epoch_s`,
    /// `epoch_ms`, `epoch_us`, `epoch_ns`, `time_of_day`, `datetime`, `delta_s`,
    /// `delta_ms`; case-insensitive).
    pub fn parse_name(name: &str) -> Option<Self> {
        let name = name.trim().to_ascii_lowercase();
        Self::ALL.into_iter().find(|u| u.as_str() == name)
    }

    /// The map-file name of the unit.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::S => "s",
            Self::Ms => "ms",
            Self::Us => "us",
            Self::Ns => "ns",
            Self::EpochS => "epoch_s",
            Self::EpochMs => "epoch_ms",
            Self::EpochUs => "epoch_us",
            Self::EpochNs => "epoch_ns",
            Self::TimeOfDay => "time_of_day",
            Self::DateTime => "datetime",
            Self::DeltaS => "delta_s",
            Self::DeltaMs => "delta_ms",
        }
    }

    /// Whether values are points on the Unix time line (epoch units and date-times).
    pub fn is_absolute(self) -> bool {
        matches!(
            self,
            Self::EpochS | Self::EpochMs | Self::EpochUs | Self::EpochNs | Self::DateTime
        )
    }

    /// Whether values are text that needs a [`TimeFormat`].
    pub fn needs_format(self) -> bool {
        matches!(self, Self::TimeOfDay | Self::DateTime)
    }

    /// Nanoseconds per unit for the numeric epoch units.
    fn epoch_ns_per_unit(self) -> Option<i64> {
        match self {
            Self::EpochS => Some(NS_PER_S),
            Self::EpochMs => Some(1_000_000),
            Self::EpochUs => Some(1_000),
            Self::EpochNs => Some(1),
            _ => None,
        }
    }
}

/// Why a time could not be parsed or converted.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TimeError {
    /// A format uses a specifier this parser does not know.
    #[error("unknown specifier '{spec}' in time format '{format}'")]
    UnknownSpecifier {
        /// The specifier, e.g. `%j`.
        spec: String,
        /// The whole format.
        format: String,
    },
    /// A format lacks a field it needs (e.g. `%d` with `%Y`).
    #[error("time format '{format}': {problem}")]
    BadFormat {
        /// The whole format.
        format: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A value does not match the format.
    #[error("time '{value}' does not match format '{format}' at byte {pos}: expected {expected}")]
    NoMatch {
        /// The value, lossily decoded.
        value: String,
        /// The format.
        format: String,
        /// Byte offset in the (trimmed) value where matching failed.
        pos: usize,
        /// What the format wanted there.
        expected: String,
    },
    /// A value matches but a field is out of range (month 13, 25 o'clock, …).
    #[error("time '{value}': {field} {got} is out of range")]
    OutOfRange {
        /// The value, lossily decoded.
        value: String,
        /// Which field.
        field: &'static str,
        /// The value of the field.
        got: i64,
    },
    /// A numeric time field is missing or not a number.
    #[error("time '{value}' is not a valid {unit} value: {problem}")]
    BadNumber {
        /// The value, lossily decoded.
        value: String,
        /// The unit it was read as.
        unit: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A unit that needs a format was given none.
    #[error("time unit {0} needs a time format")]
    MissingFormat(&'static str),
    /// A fixed sampling rate is not a positive finite number.
    #[error("sampling rate {0} Hz is not positive and finite")]
    BadRate(f64),
    /// A calendar date given to [`TimeConverter::with_date`] is invalid.
    #[error("date {year:04}-{month:02}-{day:02} is invalid")]
    BadDate {
        /// Year.
        year: i32,
        /// Month.
        month: u32,
        /// Day.
        day: u32,
    },
}

/// One element of a [`TimeFormat`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Item {
    /// A literal byte.
    Literal(u8),
    /// `%Y`: four-digit year.
    Year,
    /// `%m`: month, 1–2 digits.
    Month,
    /// `%d`: day of month, 1–2 digits.
    Day,
    /// `%H`: hour, 1–2 digits.
    Hour,
    /// `%M`: minute, 1–2 digits.
    Minute,
    /// `%S`: second, 1–2 digits (60 is accepted for a leap second).
    Second,
    /// `%f` (1–9 digits) or `%3f` / `%6f` / `%9f` (exactly that many).
    Fraction(Option<u8>),
    /// `%.f`: optional `.` followed by 1–9 digits.
    OptFraction,
    /// `%z`: `Z`, `±hh`, `±hhmm` or `±hh:mm`.
    Offset,
}

impl Item {
    /// What the item matches, for error messages.
    fn describe(self) -> String {
        match self {
            Self::Literal(b) => format!("'{}'", char::from(b)),
            Self::Year => "a 4-digit year (%Y)".into(),
            Self::Month => "a month (%m)".into(),
            Self::Day => "a day (%d)".into(),
            Self::Hour => "an hour (%H)".into(),
            Self::Minute => "a minute (%M)".into(),
            Self::Second => "a second (%S)".into(),
            Self::Fraction(None) => "fractional digits (%f)".into(),
            Self::Fraction(Some(n)) => format!("{n} fractional digits (%{n}f)"),
            Self::OptFraction => "optional '.' and fraction (%.f)".into(),
            Self::Offset => "a UTC offset or 'Z' (%z)".into(),
        }
    }
}

/// A strftime-style time format (subset): `%Y %m %d %H %M %S %f %3f %6f %9f %.f %z %%`
/// and literal characters, e.g. `%Y-%m-%d %H:%M:%S:%3f`, `%H:%M:%S%.f`,
/// `%Y-%m-%dT%H:%M:%S%.fZ`.
///
/// A format with `%Y`, `%m` and `%d` is a date-time (parsed to ns since the Unix epoch,
/// UTC); one without a date is a time of day (ns since midnight).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TimeFormat {
    text: String,
    items: Vec<Item>,
    has_date: bool,
}

impl std::fmt::Display for TimeFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl TimeFormat {
    /// Parses a format string; unknown specifiers are rejected by name.
    pub fn parse(format: &str) -> Result<Self, TimeError> {
        let bad = |problem: &str| TimeError::BadFormat {
            format: format.to_owned(),
            problem: problem.to_owned(),
        };
        let mut items = Vec::new();
        let mut chars = format.chars().peekable();
        while let Some(c) = chars.next() {
            if c != '%' {
                let mut buf = [0u8; 4];
                items.extend(c.encode_utf8(&mut buf).bytes().map(Item::Literal));
                continue;
            }
            let spec = chars.next().ok_or_else(|| bad("ends with a lone '%'"))?;
            let item = match spec {
                'Y' => Item::Year,
                'm' => Item::Month,
                'd' => Item::Day,
                'H' => Item::Hour,
                'M' => Item::Minute,
                'S' => Item::Second,
                'f' => Item::Fraction(None),
                'z' => Item::Offset,
                '%' => Item::Literal(b'%'),
                '3' | '6' | '9' if chars.peek() == Some(&'f') => {
                    chars.next();
                    Item::Fraction(Some(spec as u8 - b'0'))
                }
                '.' if chars.peek() == Some(&'f') => {
                    chars.next();
                    Item::OptFraction
                }
                other => {
                    let mut spec = format!("%{other}");
                    if other.is_ascii_digit() || other == '.' {
                        spec.extend(chars.peek());
                    }
                    return Err(TimeError::UnknownSpecifier {
                        spec,
                        format: format.to_owned(),
                    });
                }
            };
            items.push(item);
        }
        let has = |i: Item| items.contains(&i);
        let date_parts = [Item::Year, Item::Month, Item::Day]
            .into_iter()
            .filter(|&i| has(i))
            .count();
        if date_parts != 0 && date_parts != 3 {
            return Err(bad("a date needs all of %Y, %m and %d"));
        }
        if !has(Item::Hour) {
            return Err(bad("needs at least %H"));
        }
        if has(Item::Offset) && date_parts == 0 {
            return Err(bad("%z needs a date"));
        }
        let fractions = items
            .iter()
            .filter(|i| matches!(i, Item::Fraction(_) | Item::OptFraction))
            .count();
        if fractions > 1 {
            return Err(bad("more than one fractional-second field"));
        }
        Ok(Self {
            text: format.to_owned(),
            items,
            has_date: date_parts == 3,
        })
    }

    /// The format string as given.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Whether the format has a date (values are absolute) rather than a time of day.
    pub fn has_date(&self) -> bool {
        self.has_date
    }

    /// The unit values in this format have: [`TimeUnit::DateTime`] or
    /// [`TimeUnit::TimeOfDay`].
    pub fn unit(&self) -> TimeUnit {
        if self.has_date {
            TimeUnit::DateTime
        } else {
            TimeUnit::TimeOfDay
        }
    }

    /// Parses one value (ASCII blanks around it ignored) to nanoseconds since midnight
    /// (time of day) or since the Unix epoch, UTC (date-time; proleptic Gregorian).
    /// Integer arithmetic only: exact to the nanosecond.
    pub fn parse_ns(&self, field: &[u8]) -> Result<i64, TimeError> {
        let s = field.trim_ascii();
        let no_match = |pos: usize, item: Item| TimeError::NoMatch {
            value: String::from_utf8_lossy(s).into_owned(),
            format: self.text.clone(),
            pos,
            expected: item.describe(),
        };
        let range = |field: &'static str, got: i64| TimeError::OutOfRange {
            value: String::from_utf8_lossy(s).into_owned(),
            field,
            got,
        };
        let (mut year, mut month, mut day) = (1970i64, 1i64, 1i64);
        let (mut hour, mut minute, mut second, mut frac_ns, mut offset_s) =
            (0i64, 0i64, 0i64, 0i64, 0i64);
        let mut pos = 0usize;
        for &item in &self.items {
            match item {
                Item::Literal(b) => {
                    if s.get(pos) != Some(&b) {
                        return Err(no_match(pos, item));
                    }
                    pos += 1;
                }
                Item::Year => {
                    year = digits(s, &mut pos, 4, 4).ok_or_else(|| no_match(pos, item))?
                }
                Item::Month => {
                    month = digits(s, &mut pos, 1, 2).ok_or_else(|| no_match(pos, item))?
                }
                Item::Day => day = digits(s, &mut pos, 1, 2).ok_or_else(|| no_match(pos, item))?,
                Item::Hour => {
                    hour = digits(s, &mut pos, 1, 2).ok_or_else(|| no_match(pos, item))?
                }
                Item::Minute => {
                    minute = digits(s, &mut pos, 1, 2).ok_or_else(|| no_match(pos, item))?
                }
                Item::Second => {
                    second = digits(s, &mut pos, 1, 2).ok_or_else(|| no_match(pos, item))?
                }
                Item::Fraction(width) => {
                    let (min, max) = width.map_or((1, 9), |w| (usize::from(w), usize::from(w)));
                    frac_ns =
                        fraction_ns(s, &mut pos, min, max).ok_or_else(|| no_match(pos, item))?;
                }
                Item::OptFraction => {
                    if s.get(pos) == Some(&b'.') {
                        pos += 1;
                        frac_ns =
                            fraction_ns(s, &mut pos, 1, 9).ok_or_else(|| no_match(pos, item))?;
                    }
                }
                Item::Offset => {
                    offset_s = utc_offset_s(s, &mut pos).ok_or_else(|| no_match(pos, item))?
                }
            }
        }
        if pos != s.len() {
            return Err(TimeError::NoMatch {
                value: String::from_utf8_lossy(s).into_owned(),
                format: self.text.clone(),
                pos,
                expected: "the end of the value".into(),
            });
        }
        if hour > 23 {
            return Err(range("hour", hour));
        }
        if minute > 59 {
            return Err(range("minute", minute));
        }
        if second > 60 {
            return Err(range("second", second));
        }
        let tod_ns = ((hour * 60 + minute) * 60 + second) * NS_PER_S + frac_ns;
        if !self.has_date {
            return Ok(tod_ns);
        }
        if !(1..=12).contains(&month) {
            return Err(range("month", month));
        }
        if day < 1 || day > days_in_month(year, month) {
            return Err(range("day", day));
        }
        days_from_civil(year, month, day)
            .checked_mul(NS_PER_DAY)
            .and_then(|d| d.checked_add(tod_ns))
            .and_then(|t| t.checked_sub(offset_s * NS_PER_S))
            .ok_or_else(|| range("year (beyond the i64 nanosecond range)", year))
    }
}

/// Reads `min..=max` ASCII digits at `*pos` (greedy).
fn digits(s: &[u8], pos: &mut usize, min: usize, max: usize) -> Option<i64> {
    let run = s[*pos..]
        .iter()
        .take(max)
        .take_while(|b| b.is_ascii_digit())
        .count();
    if run < min {
        return None;
    }
    let value = s[*pos..*pos + run]
        .iter()
        .fold(0i64, |acc, &b| acc * 10 + i64::from(b - b'0'));
    *pos += run;
    Some(value)
}

/// Reads `min..=max` fractional digits at `*pos` as nanoseconds.
fn fraction_ns(s: &[u8], pos: &mut usize, min: usize, max: usize) -> Option<i64> {
    let start = *pos;
    let value = digits(s, pos, min, max)?;
    let n = *pos - start;
    // A longer run of digits than the format allows does not match.
    if s.get(*pos).is_some_and(u8::is_ascii_digit) {
        return None;
    }
    Some(value * 10i64.pow(9 - n as u32))
}

/// Reads `Z`, `±hh`, `±hhmm` or `±hh:mm` at `*pos` as seconds east of UTC.
fn utc_offset_s(s: &[u8], pos: &mut usize) -> Option<i64> {
    match s.get(*pos)? {
        b'Z' | b'z' => {
            *pos += 1;
            Some(0)
        }
        &sign @ (b'+' | b'-') => {
            *pos += 1;
            let hours = digits(s, pos, 2, 2)?;
            if s.get(*pos) == Some(&b':') {
                *pos += 1;
            }
            let minutes = if s.get(*pos).is_some_and(u8::is_ascii_digit) {
                digits(s, pos, 2, 2)?
            } else {
                0
            };
            let total = hours * 3600 + minutes * 60;
            Some(if sign == b'-' { -total } else { total })
        }
        _ => None,
    }
}

/// Whether `year` is a leap year (proleptic Gregorian).
fn is_leap(year: i64) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

/// Days in a month of a year.
fn days_in_month(year: i64, month: i64) -> i64 {
    match month {
        2 if is_leap(year) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Days from 1970-01-01 to a proleptic Gregorian date (Howard Hinnant's algorithm).
pub(crate) fn days_from_civil(year: i64, month: i64, day: i64) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Guesses a time-of-day or date-time format that parses every sample.
///
/// Recognised: `HH:MM:SS` with optional `.fff`, `:fff` (exactly 3 digits) or `,fff`;
/// dates `YYYY-MM-DD`, `YYYY/MM/DD`, `DD.MM.YYYY`; a space or `T` between date and time;
/// a trailing `Z` or UTC offset. Returns `None` when no candidate fits all samples
/// (blank samples are ignored; at least one is needed).
pub fn detect_format(samples: &[&str]) -> Option<(TimeUnit, TimeFormat)> {
    const TIMES: [&str; 3] = ["%H:%M:%S%.f", "%H:%M:%S:%3f", "%H:%M:%S,%f"];
    const DATES: [&str; 3] = ["%Y-%m-%d", "%Y/%m/%d", "%d.%m.%Y"];
    const SEPARATORS: [&str; 2] = [" ", "T"];
    const SUFFIXES: [&str; 3] = ["", "Z", "%z"];
    let samples: Vec<&str> = samples
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    if samples.is_empty() {
        return None;
    }
    let mut candidates: Vec<String> = TIMES.iter().map(|t| (*t).to_owned()).collect();
    for date in DATES {
        for sep in SEPARATORS {
            for time in TIMES {
                for suffix in SUFFIXES {
                    candidates.push(format!("{date}{sep}{time}{suffix}"));
                }
            }
        }
    }
    candidates
        .iter()
        .filter_map(|c| TimeFormat::parse(c).ok())
        .find(|f| samples.iter().all(|s| f.parse_ns(s.as_bytes()).is_ok()))
        .map(|f| (f.unit(), f))
}

/// Parses a numeric epoch value exactly: an optional sign, integer digits and (for
/// units coarser than ns) a fractional part with the given decimal mark. Digits finer
/// than a nanosecond are dropped. Exponent forms fall back to `f64` (lossy).
fn parse_epoch_ns(
    field: &[u8],
    decimal: u8,
    ns_per_unit: i64,
    unit: TimeUnit,
) -> Result<i64, TimeError> {
    let s = field.trim_ascii();
    let bad = |problem: &str| TimeError::BadNumber {
        value: String::from_utf8_lossy(s).into_owned(),
        unit: unit.as_str(),
        problem: problem.to_owned(),
    };
    if s.is_empty() {
        return Err(bad("missing value"));
    }
    if s.iter().any(|&b| b == b'e' || b == b'E') {
        let v = parse_number(s, decimal).map_err(|e| bad(&e.to_string()))?;
        let ns = (v * ns_per_unit as f64).round();
        return if ns.abs() < 9.2e18 {
            Ok(ns as i64)
        } else {
            Err(bad("out of the i64 nanosecond range"))
        };
    }
    let (negative, body) = match s.first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
        _ => (false, s),
    };
    let (int_part, frac_part) = match body.iter().position(|&b| b == decimal) {
        Some(i) => (&body[..i], &body[i + 1..]),
        None => (body, &body[body.len()..]),
    };
    if int_part.is_empty() && frac_part.is_empty() {
        return Err(bad("no digits"));
    }
    if !int_part.iter().chain(frac_part).all(u8::is_ascii_digit) {
        return Err(bad("not an integer or decimal number"));
    }
    let overflow = || bad("out of the i64 nanosecond range");
    let mut whole: i64 = 0;
    for &b in int_part {
        whole = whole
            .checked_mul(10)
            .and_then(|w| w.checked_add(i64::from(b - b'0')))
            .ok_or_else(overflow)?;
    }
    let mut ns = whole.checked_mul(ns_per_unit).ok_or_else(overflow)?;
    let mut place = ns_per_unit;
    for &b in frac_part {
        place /= 10;
        if place == 0 {
            break;
        }
        ns += i64::from(b - b'0') * place;
    }
    Ok(if negative { -ns } else { ns })
}

/// How a [`TimeConverter`] turns fields into seconds.
#[derive(Debug, Clone)]
enum Mode {
    /// Relative numeric time: value / divisor.
    Relative { divisor: f64 },
    /// Numeric epoch time, exact in ns.
    Epoch { ns_per_unit: i64 },
    /// Calendar date-time text.
    DateTime(TimeFormat),
    /// Clock time text with midnight roll-over.
    TimeOfDay(TimeFormat),
    /// Per-sample deltas: value / divisor, summed.
    Delta { divisor: f64 },
    /// A fixed sampling rate; fields are ignored.
    Fixed { rate_hz: f64 },
}

/// Streaming conversion of one time column into seconds (`t_s`), one field per row.
///
/// - relative units (`s`, `ms`, `us`, `ns`): the value scaled to seconds, not shifted;
/// - absolute units (epoch, date-time): exact integer ns, and
///   `t_s = (ns − first_ns) as f64 / 1e9` (the exact difference, correctly
///   rounded to seconds), so the first sample is at 0;
/// - time of day: ns since midnight relative to the first sample; a step back of more
///   than 12 h is a midnight roll-over (+24 h, counted by [`TimeConverter::rollovers`]);
/// - deltas: the running (compensated) sum of the deltas, where the first row's delta
///   is the time of the first sample after 0 (a first delta of 0 starts at 0);
/// - fixed rate: `row_index / rate_hz`, the field ignored.
#[derive(Debug, Clone)]
pub struct TimeConverter {
    unit: Option<TimeUnit>,
    mode: Mode,
    rows: u64,
    first_ns: Option<i64>,
    /// Time of day: the last unwrapped value (ns since the first sample's midnight).
    last_ns: i64,
    /// Time of day: added for each roll-over so far.
    day_offset_ns: i64,
    rollovers: u32,
    /// Time of day: ns from the Unix epoch to the first sample's midnight.
    date_ns: Option<i64>,
    /// Deltas: Neumaier sum and compensation, in seconds.
    sum_s: f64,
    comp_s: f64,
}

impl TimeConverter {
    /// A converter for a time column in `unit`; text units (`time_of_day`, `datetime`)
    /// need a `format`, which other units ignore.
    pub fn new(unit: TimeUnit, format: Option<TimeFormat>) -> Result<Self, TimeError> {
        let mode = match unit {
            TimeUnit::S => Mode::Relative { divisor: 1.0 },
            TimeUnit::Ms => Mode::Relative { divisor: 1e3 },
            TimeUnit::Us => Mode::Relative { divisor: 1e6 },
            TimeUnit::Ns => Mode::Relative { divisor: 1e9 },
            TimeUnit::EpochS | TimeUnit::EpochMs | TimeUnit::EpochUs | TimeUnit::EpochNs => {
                Mode::Epoch {
                    ns_per_unit: unit.epoch_ns_per_unit().unwrap_or(1),
                }
            }
            TimeUnit::TimeOfDay | TimeUnit::DateTime => {
                let format = format.ok_or(TimeError::MissingFormat(unit.as_str()))?;
                if format.unit() != unit {
                    return Err(TimeError::BadFormat {
                        format: format.text.clone(),
                        problem: format!(
                            "unit {} needs a format {} a date",
                            unit.as_str(),
                            if unit == TimeUnit::DateTime {
                                "with"
                            } else {
                                "without"
                            }
                        ),
                    });
                }
                if unit == TimeUnit::DateTime {
                    Mode::DateTime(format)
                } else {
                    Mode::TimeOfDay(format)
                }
            }
            TimeUnit::DeltaS => Mode::Delta { divisor: 1.0 },
            TimeUnit::DeltaMs => Mode::Delta { divisor: 1e3 },
        };
        Ok(Self::with_mode(Some(unit), mode))
    }

    /// A converter for a file without a time column, sampled at `rate_hz`.
    pub fn fixed_rate(rate_hz: f64) -> Result<Self, TimeError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(TimeError::BadRate(rate_hz));
        }
        Ok(Self::with_mode(None, Mode::Fixed { rate_hz }))
    }

    /// Sets the calendar date of the first sample of a time-of-day column, so that
    /// [`TimeConverter::start_unix_ns`] is known. Other units ignore it.
    pub fn with_date(mut self, year: i32, month: u32, day: u32) -> Result<Self, TimeError> {
        let (y, m, d) = (i64::from(year), i64::from(month), i64::from(day));
        if !(1..=12).contains(&m) || d < 1 || d > days_in_month(y, m) {
            return Err(TimeError::BadDate { year, month, day });
        }
        self.date_ns = days_from_civil(y, m, d).checked_mul(NS_PER_DAY);
        if self.date_ns.is_none() {
            return Err(TimeError::BadDate { year, month, day });
        }
        Ok(self)
    }

    /// The shared constructor.
    fn with_mode(unit: Option<TimeUnit>, mode: Mode) -> Self {
        Self {
            unit,
            mode,
            rows: 0,
            first_ns: None,
            last_ns: 0,
            day_offset_ns: 0,
            rollovers: 0,
            date_ns: None,
            sum_s: 0.0,
            comp_s: 0.0,
        }
    }

    /// The unit converted, or `None` for a fixed rate.
    pub fn unit(&self) -> Option<TimeUnit> {
        self.unit
    }

    /// Converts the next row's time field to seconds; `decimal` is the file's decimal
    /// mark.
    pub fn push(&mut self, field: &[u8], decimal: u8) -> Result<f64, TimeError> {
        let t_s = match &self.mode {
            Mode::Relative { divisor } => self.number(field, decimal)? / divisor,
            Mode::Epoch { ns_per_unit } => {
                let unit = self.unit.unwrap_or(TimeUnit::EpochNs);
                let ns = parse_epoch_ns(field, decimal, *ns_per_unit, unit)?;
                self.since_first(ns)
            }
            Mode::DateTime(format) => {
                let ns = format.parse_ns(field)?;
                self.since_first(ns)
            }
            Mode::TimeOfDay(format) => {
                let tod_ns = format.parse_ns(field)?;
                let first = *self.first_ns.get_or_insert(tod_ns);
                let mut ns = tod_ns + self.day_offset_ns;
                if self.rows > 0 && ns < self.last_ns - ROLLOVER_THRESHOLD_NS {
                    self.day_offset_ns += NS_PER_DAY;
                    self.rollovers += 1;
                    ns += NS_PER_DAY;
                }
                self.last_ns = ns;
                (ns - first) as f64 / 1e9
            }
            Mode::Delta { divisor } => {
                let delta_s = self.number(field, decimal)? / divisor;
                // Neumaier's compensated summation.
                let sum = self.sum_s + delta_s;
                if self.sum_s.abs() >= delta_s.abs() {
                    self.comp_s += (self.sum_s - sum) + delta_s;
                } else {
                    self.comp_s += (delta_s - sum) + self.sum_s;
                }
                self.sum_s = sum;
                sum + self.comp_s
            }
            Mode::Fixed { rate_hz } => self.rows as f64 / rate_hz,
        };
        self.rows += 1;
        Ok(t_s)
    }

    /// A numeric field, or a [`TimeError::BadNumber`].
    fn number(&self, field: &[u8], decimal: u8) -> Result<f64, TimeError> {
        parse_number(field, decimal).map_err(|e| TimeError::BadNumber {
            value: String::from_utf8_lossy(field.trim_ascii()).into_owned(),
            unit: self.unit.map_or("fixed rate", TimeUnit::as_str),
            problem: e.to_string(),
        })
    }

    /// Seconds from the first absolute sample (exact difference in integer ns).
    fn since_first(&mut self, ns: i64) -> f64 {
        let first = *self.first_ns.get_or_insert(ns);
        ns.wrapping_sub(first) as f64 / 1e9
    }

    /// Rows converted so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The first sample in exact ns: since the Unix epoch for absolute units, since
    /// midnight for a time of day; `None` for other units or before the first push.
    pub fn first_ns(&self) -> Option<i64> {
        self.first_ns
    }

    /// The Unix time of the first sample in ns (UTC): known for absolute units, and for a
    /// time of day given a date ([`TimeConverter::with_date`]).
    pub fn start_unix_ns(&self) -> Option<i64> {
        match self.mode {
            Mode::Epoch { .. } | Mode::DateTime(_) => self.first_ns,
            Mode::TimeOfDay(_) => self.date_ns.zip(self.first_ns).map(|(d, f)| d + f),
            _ => None,
        }
    }

    /// Midnight roll-overs seen so far (time of day only).
    pub fn rollovers(&self) -> u32 {
        self.rollovers
    }
}

/// A unit named by a header or units-row text, from its word-like tokens.
fn unit_from_text(text: &str) -> Option<TimeUnit> {
    let lower = text.to_lowercase();
    let tokens = lower.split(|c: char| !(c.is_alphanumeric() || c == 'µ' || c == 'μ'));
    let mut found = None;
    for token in tokens {
        let unit = match token {
            "ms" | "msec" | "msecs" | "millis" | "millisecond" | "milliseconds" => TimeUnit::Ms,
            "us" | "µs" | "μs" | "usec" | "usecs" | "micros" | "microsecond" | "microseconds" => {
                TimeUnit::Us
            }
            "ns" | "nsec" | "nsecs" | "nanos" | "nanosecond" | "nanoseconds" => TimeUnit::Ns,
            "s" | "sec" | "secs" | "second" | "seconds" => TimeUnit::S,
            _ => continue,
        };
        // The last unit word wins ("seconds … in ms" is rare; "t_s" is common).
        found = Some(unit);
    }
    found
}

/// Whether a header names per-sample deltas.
fn names_delta(text: &str) -> bool {
    let lower = text.to_lowercase();
    lower.split(|c: char| !c.is_alphanumeric()).any(|t| {
        matches!(
            t,
            "delta" | "dt" | "interval" | "diff" | "deltatime" | "timedelta"
        )
    })
}

/// Divisor from a relative unit to seconds.
fn relative_divisor(unit: TimeUnit) -> f64 {
    match unit {
        TimeUnit::Ms => 1e3,
        TimeUnit::Us => 1e6,
        TimeUnit::Ns => 1e9,
        _ => 1.0,
    }
}

/// Guesses the unit of a numeric time column from its header `name`, a units-row entry
/// (`unit_hint`), its first two values and the median step between successive values.
/// Returns the unit and a human sentence saying why.
///
/// Rules, in order: magnitudes of Unix times (≈1e9 s, 1e12 ms, 1e15 µs, 1e18 ns; the
/// named unit wins when it names one of these); values that stay nearly constant instead
/// of increasing, or a name saying `delta`/`dt`, are deltas (ms from 0.5 upwards unless
/// named); otherwise the named unit, unless its step would mean a sampling rate outside
/// 0.1 Hz–100 kHz, in which case the values are trusted and the unit giving a rate of
/// 10 Hz–20 kHz is taken (e.g. a column named "in ms" whose step is 0.005 holds seconds).
pub fn guess_numeric_unit(
    name: &str,
    unit_hint: Option<&str>,
    first: f64,
    second: f64,
    median_step: f64,
) -> (TimeUnit, String) {
    let hint_unit = unit_hint.and_then(unit_from_text);
    let name_unit = unit_from_text(name);
    let named = hint_unit.or(name_unit);
    let source = if hint_unit.is_some() {
        format!("units row '{}'", unit_hint.unwrap_or_default())
    } else {
        format!("header '{}'", name.trim())
    };
    let magnitude = first.abs();

    // Unix times by magnitude.
    let epoch = if (9e8..1e10).contains(&magnitude) {
        Some((TimeUnit::EpochS, TimeUnit::S))
    } else if (9e11..1e13).contains(&magnitude) {
        Some((TimeUnit::EpochMs, TimeUnit::Ms))
    } else if (9e14..1e16).contains(&magnitude) {
        Some((TimeUnit::EpochUs, TimeUnit::Us))
    } else if (9e17..1e19).contains(&magnitude) {
        Some((TimeUnit::EpochNs, TimeUnit::Ns))
    } else {
        None
    };
    if let Some((epoch_unit, relative)) = epoch
        && (named.is_none() || named == Some(relative))
    {
        return (
            epoch_unit,
            format!(
                "{}: the first value {first} is a Unix time in {} ({})",
                epoch_unit.as_str(),
                relative.as_str(),
                if named.is_some() {
                    format!("{source} agrees")
                } else {
                    "no unit named".into()
                }
            ),
        );
    }

    // Deltas: nearly constant positive values, or a name saying so.
    let steps_like_time =
        median_step > 0.0 && ((second - first) - median_step).abs() <= 0.5 * median_step;
    let nearly_constant =
        first > 0.0 && second > 0.0 && median_step.abs() <= 0.05 * first.min(second);
    if names_delta(name) || (nearly_constant && !steps_like_time) {
        let unit = match named {
            Some(TimeUnit::S) => TimeUnit::DeltaS,
            Some(_) => TimeUnit::DeltaMs,
            None if first >= 0.5 => TimeUnit::DeltaMs,
            None => TimeUnit::DeltaS,
        };
        let why = if names_delta(name) {
            format!("{source} names a per-sample delta")
        } else {
            format!("values stay near {first} instead of increasing (median step {median_step})")
        };
        return (unit, format!("{}: {why}", unit.as_str()));
    }

    // Relative time: the named unit if its rate is plausible, otherwise the values.
    let rate = |unit: TimeUnit| relative_divisor(unit) / median_step;
    let plausible = median_step > 0.0 && median_step.is_finite();
    match named {
        Some(unit) if !plausible || (0.1..=1e5).contains(&rate(unit)) => {
            (unit, format!("{}: from the {source}", unit.as_str()))
        }
        _ if !plausible => (
            TimeUnit::S,
            format!(
                "s: no unit named and no positive step (median {median_step}); seconds assumed"
            ),
        ),
        named => {
            let chosen = [TimeUnit::S, TimeUnit::Ms, TimeUnit::Us, TimeUnit::Ns]
                .into_iter()
                .find(|&u| (10.0..=2e4).contains(&rate(u)))
                .unwrap_or(TimeUnit::S);
            let reason = match named {
                Some(unit) => format!(
                    "{}: the {source} says {} but the median step {median_step} would mean {:.0} Hz; the values are trusted ({:.0} Hz as {})",
                    chosen.as_str(),
                    unit.as_str(),
                    rate(unit),
                    rate(chosen),
                    chosen.as_str()
                ),
                None => format!(
                    "{}: no unit named; the median step {median_step} gives {:.0} Hz as {}",
                    chosen.as_str(),
                    rate(chosen),
                    chosen.as_str()
                ),
            };
            (chosen, reason)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_names_round_trip() {
        for unit in TimeUnit::ALL {
            assert_eq!(TimeUnit::parse_name(unit.as_str()), Some(unit));
        }
        assert_eq!(TimeUnit::parse_name("EPOCH_MS"), Some(TimeUnit::EpochMs));
        assert_eq!(TimeUnit::parse_name("minutes"), None);
        assert!(TimeUnit::DateTime.is_absolute() && TimeUnit::EpochNs.is_absolute());
        assert!(!TimeUnit::TimeOfDay.is_absolute() && !TimeUnit::Ms.is_absolute());
        assert!(TimeUnit::TimeOfDay.needs_format() && !TimeUnit::EpochS.needs_format());
    }

    #[test]
    fn formats_parse_exactly() {
        let f = TimeFormat::parse("%Y-%m-%d %H:%M:%S:%3f").unwrap();
        assert_eq!(
            f.parse_ns(b"2019-06-18 15:16:25:443").unwrap(),
            1_560_870_985_443_000_000
        );
        let f = TimeFormat::parse("%Y-%m-%dT%H:%M:%S%.f%z").unwrap();
        assert_eq!(
            f.parse_ns(b"2019-06-18T15:16:25.443Z").unwrap(),
            1_560_870_985_443_000_000
        );
        assert_eq!(
            f.parse_ns(b"2019-06-18T17:16:25+02:00").unwrap(),
            1_560_870_985_000_000_000
        );
        assert_eq!(f.parse_ns(b"1969-12-31T23:59:59.999999999Z").unwrap(), -1);
        let f = TimeFormat::parse("%H:%M:%S%.f").unwrap();
        assert_eq!(f.unit(), TimeUnit::TimeOfDay);
        assert_eq!(f.parse_ns(b" 14:34:33.116 ").unwrap(), 52_473_116_000_000);
        assert_eq!(f.parse_ns(b"00:00:00.000000001").unwrap(), 1);
        assert_eq!(f.parse_ns(b"14:34:33").unwrap(), 52_473_000_000_000);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(days_from_civil(1900, 2, 28), -25_509);
        assert_eq!(days_from_civil(1970, 1, 1), 0);
    }

    #[test]
    fn format_errors_name_the_problem() {
        match TimeFormat::parse("%Y-%j") {
            Err(TimeError::UnknownSpecifier { spec, .. }) => assert_eq!(spec, "%j"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            TimeFormat::parse("%Y %H"),
            Err(TimeError::BadFormat { .. })
        ));
        assert!(matches!(
            TimeFormat::parse("%M:%S"),
            Err(TimeError::BadFormat { .. })
        ));
        let f = TimeFormat::parse("%H:%M:%S:%3f").unwrap();
        let err = f.parse_ns(b"14:34:33.116").unwrap_err();
        assert!(matches!(&err, TimeError::NoMatch { pos: 8, .. }), "{err:?}");
        let text = err.to_string();
        assert!(
            text.contains("14:34:33.116") && text.contains("%H:%M:%S:%3f") && text.contains("':'"),
            "{text}"
        );
        assert!(matches!(
            f.parse_ns(b"25:00:00:000"),
            Err(TimeError::OutOfRange { field: "hour", .. })
        ));
        assert!(matches!(
            f.parse_ns(b"14:34:33:1160"),
            Err(TimeError::NoMatch { .. })
        ));
        let d = TimeFormat::parse("%Y-%m-%d").map(|_| ());
        assert!(d.is_err(), "a date alone has no time of day");
        let d = TimeFormat::parse("%Y-%m-%d %H:%M").unwrap();
        assert!(matches!(
            d.parse_ns(b"2019-02-29 10:00"),
            Err(TimeError::OutOfRange { field: "day", .. })
        ));
        assert!(d.parse_ns(b"2020-02-29 10:00").is_ok());
    }

    #[test]
    fn detects_formats() {
        let cases: [(&[&str], TimeUnit, &str); 6] = [
            (
                &["14:34:33:116", "14:34:33:121"],
                TimeUnit::TimeOfDay,
                "%H:%M:%S:%3f",
            ),
            (
                &["14:34:33.116", "14:34:34"],
                TimeUnit::TimeOfDay,
                "%H:%M:%S%.f",
            ),
            (
                &["2019-06-18 15:16:25:443"],
                TimeUnit::DateTime,
                "%Y-%m-%d %H:%M:%S:%3f",
            ),
            (
                &["2019-06-18T15:16:25.443Z"],
                TimeUnit::DateTime,
                "%Y-%m-%dT%H:%M:%S%.fZ",
            ),
            (
                &["2019-06-18T15:16:25.443+02:00"],
                TimeUnit::DateTime,
                "%Y-%m-%dT%H:%M:%S%.f%z",
            ),
            (
                &["18.06.2019 15:16:25,443"],
                TimeUnit::DateTime,
                "%d.%m.%Y %H:%M:%S,%f",
            ),
        ];
        for (samples, unit, format) in cases {
            let (u, f) = detect_format(samples).unwrap();
            assert_eq!((u, f.as_str()), (unit, format), "{samples:?}");
        }
        assert!(detect_format(&["0.005"]).is_none());
        assert!(detect_format(&[]).is_none());
    }

    #[test]
    fn epoch_fields_are_exact() {
        let mut c = TimeConverter::new(TimeUnit::EpochNs, None).unwrap();
        assert_eq!(c.push(b"1560871000123456789", b'.').unwrap(), 0.0);
        assert_eq!(c.push(b"1560871000123456790", b'.').unwrap(), 1e-9);
        assert_eq!(c.first_ns(), Some(1_560_871_000_123_456_789));
        let mut c = TimeConverter::new(TimeUnit::EpochS, None).unwrap();
        c.push(b"1560871000,125", b',').unwrap();
        assert_eq!(c.start_unix_ns(), Some(1_560_871_000_125_000_000));
        let mut c = TimeConverter::new(TimeUnit::EpochMs, None).unwrap();
        c.push(b"1560871000123.5", b'.').unwrap();
        assert_eq!(c.start_unix_ns(), Some(1_560_871_000_123_500_000));
        assert!(matches!(
            c.push(b"12a", b'.'),
            Err(TimeError::BadNumber { .. })
        ));
        assert!(matches!(
            c.push(b"99999999999999999999", b'.'),
            Err(TimeError::BadNumber { .. })
        ));
    }

    #[test]
    fn relative_units_scale_without_shift() {
        let mut c = TimeConverter::new(TimeUnit::Ms, None).unwrap();
        assert_eq!(c.push(b"1500", b'.').unwrap(), 1.5);
        let mut c = TimeConverter::new(TimeUnit::Us, None).unwrap();
        assert_eq!(c.push(b"2500000", b'.').unwrap(), 2.5);
        assert_eq!(c.first_ns(), None);
        assert!(TimeConverter::new(TimeUnit::DateTime, None).is_err());
        assert!(TimeConverter::fixed_rate(0.0).is_err());
        assert!(TimeConverter::fixed_rate(f64::NAN).is_err());
    }

    #[test]
    fn time_of_day_rolls_over_midnight() {
        let f = TimeFormat::parse("%H:%M:%S%.f").unwrap();
        let mut c = TimeConverter::new(TimeUnit::TimeOfDay, Some(f)).unwrap();
        assert_eq!(c.push(b"23:59:59.5", b'.').unwrap(), 0.0);
        assert_eq!(c.push(b"00:00:00.25", b'.').unwrap(), 0.75);
        assert_eq!(
            c.push(b"00:00:00.20", b'.').unwrap(),
            0.7,
            "a small step back is no roll-over"
        );
        assert_eq!(c.rollovers(), 1);
        assert_eq!(c.start_unix_ns(), None);
    }

    #[test]
    fn guesses_numeric_units() {
        let g = |name, hint, a, b, step| guess_numeric_unit(name, hint, a, b, step).0;
        assert_eq!(
            g("timestamp", None, 1.56e9, 1.56e9 + 0.005, 0.005),
            TimeUnit::EpochS
        );
        assert_eq!(
            g("timestamp", None, 1.56e12, 1.56e12 + 5.0, 5.0),
            TimeUnit::EpochMs
        );
        assert_eq!(
            g("time_ms", None, 1.56e12, 1.56e12 + 5.0, 5.0),
            TimeUnit::EpochMs
        );
        assert_eq!(g("t", None, 1.56e15, 1.56e15 + 5e3, 5e3), TimeUnit::EpochUs);
        assert_eq!(g("t", None, 1.56e18, 1.56e18 + 5e6, 5e6), TimeUnit::EpochNs);
        assert_eq!(
            g("uptime (ms)", None, 1.2e9, 1.2e9 + 5.0, 5.0),
            TimeUnit::Ms
        );
        let (unit, reason) =
            guess_numeric_unit("Time since start in ms ", None, 0.003, 0.008, 0.005);
        assert_eq!(unit, TimeUnit::S);
        assert!(
            reason.contains("says ms") && reason.contains("trusted"),
            "{reason}"
        );
        assert_eq!(
            g("Time since start in ms", None, 3.0, 8.0, 5.0),
            TimeUnit::Ms
        );
        assert_eq!(g("time", Some("[ms]"), 3.0, 8.0, 5.0), TimeUnit::Ms);
        assert_eq!(g("t (µs)", None, 300.0, 5300.0, 5000.0), TimeUnit::Us);
        assert_eq!(g("time", None, 0.0, 0.005, 0.005), TimeUnit::S);
        assert_eq!(g("time", None, 0.0, 5.0, 5.0), TimeUnit::Ms);
        assert_eq!(g("seconds_elapsed", None, 0.0, 1.0, 1.0), TimeUnit::S);
        assert_eq!(g("interval", None, 5.1, 4.9, 0.01), TimeUnit::DeltaMs);
        assert_eq!(g("step", None, 0.005, 0.005, 0.0), TimeUnit::DeltaS);
        assert_eq!(g("time", None, 100.0, 100.005, 0.005), TimeUnit::S);
    }

    #[test]
    fn deltas_over_an_hour_stay_exact() {
        let mut c = TimeConverter::new(TimeUnit::DeltaMs, None).unwrap();
        let mut t = 0.0;
        for i in 0..3_600_000u32 {
            t = c
                .push(if i % 2 == 0 { b"0.9" } else { b"1.1" }, b'.')
                .unwrap();
        }
        assert!((t - 3600.0).abs() < 1e-6, "{t}");
    }
}
