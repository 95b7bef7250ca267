//! Calendar dates (proleptic Gregorian, no time zone) on `jiff`'s civil dates: the grammar
//! of the values users write (a date, a timestamp, a trial name's prefix) is ours; the
//! calendar (valid days, leap years, day counts) is jiff's.

use std::fmt;

use serde::{Serialize, Serializer};

use crate::AnalyticsError;

/// A calendar day (years 1–9999). Orders chronologically; prints and serialises as
/// `YYYY-MM-DD`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Date(jiff::civil::Date);

impl Date {
    /// A checked date: `None` unless the day exists in that month and the year is 1–9999.
    pub fn new(year: i32, month: u32, day: u32) -> Option<Self> {
        if !(1..=9999).contains(&year) {
            return None;
        }
        let d = jiff::civil::Date::new(
            i16::try_from(year).ok()?,
            i8::try_from(month).ok()?,
            i8::try_from(day).ok()?,
        )
        .ok()?;
        Some(Self(d))
    }

    /// Year (1–9999).
    pub fn year(self) -> i32 {
        i32::from(self.0.year())
    }

    /// Month (1–12).
    pub fn month(self) -> u32 {
        self.0.month().unsigned_abs().into()
    }

    /// Day of the month (1–31).
    pub fn day(self) -> u32 {
        self.0.day().unsigned_abs().into()
    }

    /// Parses `YYYY-MM-DD`, optionally followed by `T`/space and a time (e.g. an RFC 3339
    /// timestamp `2026-03-01T08:30:00Z`): the date part is taken as written (no time-zone
    /// conversion). `what` names the value in the error.
    pub fn parse(text: &str, what: &str) -> Result<Self, AnalyticsError> {
        let bad = || AnalyticsError::BadDate {
            what: what.to_string(),
            value: text.to_string(),
        };
        let t = text.trim();
        let rest = t.get(10..).unwrap_or("");
        if !(rest.is_empty()
            || rest.starts_with('T')
            || rest.starts_with('t')
            || rest.starts_with(' '))
        {
            return Err(bad());
        }
        Self::parse_dashed(t.get(..10).ok_or_else(bad)?).ok_or_else(bad)
    }

    /// Exactly `YYYY-MM-DD` (RFC 3339's full-date), through jiff's ISO 8601 parser.
    fn parse_dashed(s: &str) -> Option<Self> {
        let b = s.as_bytes();
        if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
            return None;
        }
        let d: jiff::civil::Date = s.parse().ok()?;
        Self::new(i32::from(d.year()), 1, 1).map(|_| Self(d))
    }

    fn from_digits(y: &str, m: &str, d: &str) -> Option<Self> {
        let all_digits = |x: &str| !x.is_empty() && x.bytes().all(|c| c.is_ascii_digit());
        if !(all_digits(y) && all_digits(m) && all_digits(d)) {
            return None;
        }
        Self::new(y.parse().ok()?, m.parse().ok()?, d.parse().ok()?)
    }

    /// The date a trial name starts with: `YYYY-MM-DD` or `YYYYMMDD`, followed by the end of
    /// the name or a non-digit (`2026-03-01_am`, `20260301-chairA`). `None` otherwise.
    pub fn from_name_prefix(name: &str) -> Option<Self> {
        let b = name.as_bytes();
        let ends_ok = |n: usize| b.get(n).is_none_or(|c| !c.is_ascii_digit());
        if b.len() >= 10
            && ends_ok(10)
            && let Some(d) = name.get(..10).and_then(Self::parse_dashed)
        {
            return Some(d);
        }
        if b.len() >= 8 && ends_ok(8) {
            return Self::from_digits(name.get(0..4)?, name.get(4..6)?, name.get(6..8)?);
        }
        None
    }

    /// Days since 1970-01-01 (negative before), for trends.
    pub fn days_since_epoch(self) -> i64 {
        const EPOCH: jiff::civil::Date = jiff::civil::date(1970, 1, 1);
        // Civil days have no leap seconds or zone changes: exactly 86 400 s each.
        self.0.duration_since(EPOCH).as_secs() / 86_400
    }
}

impl fmt::Display for Date {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:04}-{:02}-{:02}",
            self.year(),
            self.month(),
            self.day()
        )
    }
}

impl Serialize for Date {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_dates_and_timestamps() {
        assert_eq!(
            Date::parse("2026-03-01", "x").unwrap(),
            Date::new(2026, 3, 1).unwrap()
        );
        assert_eq!(
            Date::parse("2026-03-01T23:59:00Z", "x")
                .unwrap()
                .to_string(),
            "2026-03-01"
        );
        assert_eq!(Date::parse("2024-02-29", "x").unwrap().day(), 29);
        for bad in [
            "2026-02-29",
            "2026-13-01",
            "2026-3-01",
            "yesterday",
            "2026-03-01x",
            "",
        ] {
            assert!(Date::parse(bad, "x").is_err(), "{bad}");
        }
    }

    #[test]
    fn name_prefixes() {
        assert_eq!(
            Date::from_name_prefix("2026-03-01_am").unwrap().to_string(),
            "2026-03-01"
        );
        assert_eq!(
            Date::from_name_prefix("20260301-chairA")
                .unwrap()
                .to_string(),
            "2026-03-01"
        );
        assert_eq!(
            Date::from_name_prefix("2026-03-01").unwrap().to_string(),
            "2026-03-01"
        );
        assert!(Date::from_name_prefix("trial1").is_none());
        assert!(Date::from_name_prefix("202603011").is_none());
        assert!(Date::from_name_prefix("2026-03-011").is_none());
        assert!(Date::from_name_prefix("2026-0é-01").is_none());
        assert!(Date::from_name_prefix("2026é0301").is_none());
    }

    #[test]
    fn epoch_days() {
        assert_eq!(Date::new(1970, 1, 1).unwrap().days_since_epoch(), 0);
        assert_eq!(Date::new(2000, 3, 1).unwrap().days_since_epoch(), 11_017);
        let a = Date::new(2024, 2, 28).unwrap().days_since_epoch();
        assert_eq!(Date::new(2024, 3, 1).unwrap().days_since_epoch() - a, 2);
        // Day counts of `date -u -d D +%s` / 86400 (GNU coreutils), and the ends of the range.
        for (d, days) in [
            ("1969-12-31", -1),
            ("2000-01-01", 10_957),
            ("2026-03-01", 20_513),
            ("2100-03-01", 47_541),
            ("0001-01-01", -719_162),
            ("9999-12-31", 2_932_896),
        ] {
            assert_eq!(Date::parse(d, "x").unwrap().days_since_epoch(), days, "{d}");
        }
    }

    #[test]
    fn day_boundaries_and_range() {
        // A timestamp's date is the date as written, whatever its offset.
        for t in [
            "2026-03-01T00:00:00Z",
            "2026-03-01T23:59:59.999+05:00",
            "2026-03-01 23:59:59-11:00",
            "2026-03-01t12:00:00z",
        ] {
            assert_eq!(
                Date::parse(t, "x").unwrap().to_string(),
                "2026-03-01",
                "{t}"
            );
        }
        assert!(Date::parse("2026-02-28", "x").unwrap() < Date::parse("2026-03-01", "x").unwrap());
        assert!(Date::parse("2025-12-31", "x").unwrap() < Date::parse("2026-01-01", "x").unwrap());
        for (y, m, d, ok) in [
            (2000, 2, 29, true),
            (1900, 2, 29, false),
            (2026, 4, 31, false),
            (2026, 12, 31, true),
            (0, 1, 1, false),
            (10_000, 1, 1, false),
            (2026, 0, 1, false),
            (2026, 1, 0, false),
        ] {
            assert_eq!(Date::new(y, m, d).is_some(), ok, "{y}-{m}-{d}");
        }
        assert!(Date::parse("0000-01-01", "x").is_err());
        assert_eq!(Date::new(7, 8, 9).unwrap().to_string(), "0007-08-09");
        let d = Date::new(2026, 3, 1).unwrap();
        assert_eq!((d.year(), d.month(), d.day()), (2026, 3, 1));
    }
}
