//! Decimal numbers of CSV fields, through `fast-float2`: correctly rounded, so exactly the
//! bits `str::parse` gives, and the same strings accepted (both tested against `str::parse`).

pub(crate) use crate::logger::FieldError;

/// The [`IngestError`] of a field that is not a usable number: file, row, line, column and
/// the value as written.
pub(crate) fn field_error(
    e: FieldError,
    path: &std::path::Path,
    row: u64,
    line: Option<u64>,
    column: String,
    raw: &[u8],
) -> crate::IngestError {
    use crate::IngestError;
    let path = path.into();
    let value = || String::from_utf8_lossy(raw).trim().to_string();
    match e {
        FieldError::Missing => IngestError::MissingValue {
            path,
            row,
            line,
            column,
        },
        FieldError::NonNumeric => IngestError::NonNumeric {
            path,
            row,
            line,
            column,
            value: value(),
        },
        FieldError::NonFinite => IngestError::NonFinite {
            path,
            row,
            line,
            column,
            value: value(),
        },
    }
}

/// Parses one CSV field (surrounding ASCII blanks trimmed); only finite numbers pass.
#[inline]
pub(super) fn parse_field(bytes: &[u8]) -> Result<f64, FieldError> {
    let bytes = bytes.trim_ascii();
    if bytes.is_empty() {
        return Err(FieldError::Missing);
    }
    if let Some(v) = crate::logger::dialect::plain_decimal(bytes, b'.') {
        return Ok(v);
    }
    let v: f64 = fast_float2::parse(bytes).map_err(|_| FieldError::NonNumeric)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldError::NonFinite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the field parser must do, in terms of `str::parse`.
    fn oracle(s: &str) -> Result<f64, FieldError> {
        let t = s.trim_ascii();
        if t.is_empty() {
            return Err(FieldError::Missing);
        }
        match t.parse::<f64>() {
            Err(_) => Err(FieldError::NonNumeric),
            Ok(v) if !v.is_finite() => Err(FieldError::NonFinite),
            Ok(v) => Ok(v),
        }
    }

    /// The parser gives `str::parse`'s bits, or the same refusal.
    fn check(s: &str) {
        let got = parse_field(s.as_bytes());
        match (got, oracle(s)) {
            (Ok(a), Ok(b)) => assert_eq!(a.to_bits(), b.to_bits(), "{s:?}: {a:e} vs {b:e}"),
            (a, b) => assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{s:?}"),
        }
    }

    /// A small deterministic generator (xorshift), no dependency.
    fn xorshift() -> impl FnMut() -> u64 {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }

    #[test]
    fn fields_parse_to_the_bits_of_str_parse() {
        let mut next = xorshift();
        let mut parsed = 0;
        for _ in 0..40_000 {
            let r = next();
            let mag = 10f64.powi((r % 30) as i32 - 15);
            let v = (next() as f64 / u64::MAX as f64 - 0.5) * mag;
            for s in [
                format!("{v}"),
                format!("{v:e}"),
                format!("{v:.6}"),
                format!("{v:.3e}"),
                format!("{v:.9}"),
                format!("{v:.17e}"),
                format!(" {v}\t"),
            ] {
                check(&s);
                parsed += usize::from(parse_field(s.as_bytes()).is_ok());
            }
        }
        // The generated strings are numbers: nearly all must parse (not a vacuous check).
        assert!(parsed > 270_000, "only {parsed} of 280000 strings parsed");
        // 16–19 significant digits and exponents on both sides of the exact range.
        for _ in 0..100_000 {
            let digits = 16 + (next() % 4) as u32;
            let m = next() % 10u64.pow(digits);
            let e = (next() % 50) as i32 - 40;
            for s in [
                format!("{m}e{e}"),
                format!("-{m}E{e}"),
                format!("0.{m:0>19}"),
            ] {
                check(&s);
            }
        }
        for s in [
            "0",
            "-0",
            "+0",
            "0.0",
            "-0.0",
            "1",
            "1.",
            ".5",
            "-.5",
            "+.5",
            "1e5",
            "1E5",
            "1e+5",
            "1e-5",
            "2.5e-22",
            "9007199254740992",
            "9007199254740993",
            "9007199254740995",
            "9007199254740993.5",
            "18014398509481987",
            "4503599627370497.5",
            "12345678901234567e-22",
            "99999999999999999e-22",
            "10000000000000001e-5",
            "0.1",
            "0.2",
            "0.30000000000000004",
            "1.0000000000000002",
            "0.001",
            "123.456e2",
            "000000000000000000000000001.5",
            "1e22",
            "1e23",
            "4.9e-324",
            "2.4703282292062327e-324",
            "2.2250738585072011e-308",
            "1.7976931348623157e308",
            "1.7976931348623159e308",
            "1e400",
            "-1e400",
            "1e-400",
            "123456789012345678901234567890e-10",
            "0.000000000000000000000000000000000000000000001e45",
        ] {
            check(s);
        }
        // Signed zero keeps its sign.
        assert_eq!(
            parse_field(b"-0").map(f64::to_bits),
            Ok((-0.0f64).to_bits())
        );
    }

    #[test]
    fn refusals_are_those_of_str_parse() {
        for s in [
            "",
            " ",
            "\t",
            ".",
            "e5",
            "1e",
            "1e+",
            "--1",
            "+-1",
            "1.2.3",
            "1,5",
            "0x10",
            "1_000",
            "1 2",
            "1e5.0",
            "١",
            "nan",
            "NaN",
            "-nan",
            "inf",
            "-inf",
            "+inf",
            "infinity",
            "-Infinity",
            "infin",
            "nana",
            "1d0",
            "1f",
        ] {
            check(s);
        }
        assert_eq!(parse_field(b" "), Err(FieldError::Missing));
        assert_eq!(parse_field(b"x"), Err(FieldError::NonNumeric));
        assert_eq!(parse_field(b"-inf"), Err(FieldError::NonFinite));
        assert_eq!(parse_field(b"1e999"), Err(FieldError::NonFinite));
        // Random strings over the characters numbers are made of: whatever `str::parse`
        // accepts or refuses, so does the parser.
        let alphabet = b"0123456789+-.eE infatyINFAY";
        let mut next = xorshift();
        let mut accepted = 0;
        for _ in 0..200_000 {
            let len = 1 + (next() % 8) as usize;
            let s: String = (0..len)
                .map(|_| char::from(alphabet[(next() % alphabet.len() as u64) as usize]))
                .collect();
            check(&s);
            accepted += usize::from(oracle(&s).is_ok());
        }
        assert!(
            accepted > 10_000,
            "only {accepted} random strings were numbers"
        );
    }
}
