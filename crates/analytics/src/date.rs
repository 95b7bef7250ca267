//! Calendar dates (proleptic Gregorian, no time zone) without a date library.

use std::fmt;

use serde::{Serialize, Serializer};

use crate::AnalyticsError;

/// A calendar day. Orders chronologically; prints and serialises as `YYYY-MM-DD`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Date {
    /// Year (1–9999).
    pub year: i32,
    /// Month (1–12).
    pub month: u32,
    /// Day of the month (1–31, checked against the month).
    pub day: u32,
}

fn is_leap(y: i32) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i32, m: u32) -> u32 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap(y) => 29,
        2 => 28,
        _ => 0,
    }
}

impl Date {
    /// A checked date.
    pub fn new(year: i32, month: u32, day: u32) -> Option<Self> {
        ((1..=9999).contains(&year)
            && (1..=12).contains(&month)
            && day >= 1
            && day <= days_in_month(year, month))
        .then_some(Self { year, month, day })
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

    fn parse_dashed(s: &str) -> Option<Self> {
        let b = s.as_bytes();
        if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
            return None;
        }
        Self::from_digits(&s[0..4], &s[5..7], &s[8..10])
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
        // Howard Hinnant's days_from_civil.
        let y = i64::from(self.year) - i64::from(self.month <= 2);
        let era = y.div_euclid(400);
        let yoe = y - era * 400;
        let m = i64::from(self.month);
        let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(self.day) - 1;
        let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
        era * 146_097 + doe - 719_468
    }
}

impl fmt::Display for Date {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04}-{:02}-{:02}", self.year, self.month, self.day)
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
        assert_eq!(Date::parse("2024-02-29", "x").unwrap().day, 29);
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
    }
}
