//! How a logger wrote its CSV: text encoding, delimiter, decimal mark, leading junk,
//! header and units rows — detected from the head of the file or fixed by a map file —
//! and a streaming reader that applies the result.
//!
//! Detection works on decoded text of the first [`HEAD_BYTES`] of a file; reading works
//! on raw bytes record by record ([`LoggerCsv`]), so only the header and units rows are
//! decoded, and a data row costs no allocation once the record buffers have grown to
//! the widest row.

use std::io::Read;

use csv::ByteRecord;
use thiserror::Error;

/// How many bytes of the file [`detect`] expects at most (64 KiB).
pub const HEAD_BYTES: usize = 64 * 1024;

/// How many non-empty, non-comment lines [`detect`] looks at.
const SAMPLE_LINES: usize = 60;

/// The byte-order mark of UTF-8.
const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";

/// Delimiter candidates in order of preference when several fit equally well.
const DELIMITERS: [u8; 5] = [b'\t', b';', b',', b'|', b' '];

/// Text encoding of a logger file (only header, units and metadata rows carry non-ASCII).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// UTF-8 without a byte-order mark (invalid sequences decode to U+FFFD).
    Utf8,
    /// UTF-8 starting with the byte-order mark `EF BB BF` (the mark is dropped).
    Utf8Bom,
    /// ISO-8859-1: every byte is the code point of the same value.
    Latin1,
    /// Windows-1250 (Central European); the five bytes it leaves undefined decode to the
    /// C1 control of the same value, as the WHATWG encoding standard does.
    Windows1250,
}

/// Windows-1250 code points for the bytes 0x80–0xFF.
const WINDOWS_1250_HIGH: [u16; 128] = [
    0x20AC, 0x0081, 0x201A, 0x0083, 0x201E, 0x2026, 0x2020, 0x2021, // 0x80
    0x0088, 0x2030, 0x0160, 0x2039, 0x015A, 0x0164, 0x017D, 0x0179, // 0x88
    0x0090, 0x2018, 0x2019, 0x201C, 0x201D, 0x2022, 0x2013, 0x2014, // 0x90
    0x0098, 0x2122, 0x0161, 0x203A, 0x015B, 0x0165, 0x017E, 0x017A, // 0x98
    0x00A0, 0x02C7, 0x02D8, 0x0141, 0x00A4, 0x0104, 0x00A6, 0x00A7, // 0xA0
    0x00A8, 0x00A9, 0x015E, 0x00AB, 0x00AC, 0x00AD, 0x00AE, 0x017B, // 0xA8
    0x00B0, 0x00B1, 0x02DB, 0x0142, 0x00B4, 0x00B5, 0x00B6, 0x00B7, // 0xB0
    0x00B8, 0x0105, 0x015F, 0x00BB, 0x013D, 0x02DD, 0x013E, 0x017C, // 0xB8
    0x0154, 0x00C1, 0x00C2, 0x0102, 0x00C4, 0x0139, 0x0106, 0x00C7, // 0xC0
    0x010C, 0x00C9, 0x0118, 0x00CB, 0x011A, 0x00CD, 0x00CE, 0x010E, // 0xC8
    0x0110, 0x0143, 0x0147, 0x00D3, 0x00D4, 0x0150, 0x00D6, 0x00D7, // 0xD0
    0x0158, 0x016E, 0x00DA, 0x0170, 0x00DC, 0x00DD, 0x0162, 0x00DF, // 0xD8
    0x0155, 0x00E1, 0x00E2, 0x0103, 0x00E4, 0x013A, 0x0107, 0x00E7, // 0xE0
    0x010D, 0x00E9, 0x0119, 0x00EB, 0x011B, 0x00ED, 0x00EE, 0x010F, // 0xE8
    0x0111, 0x0144, 0x0148, 0x00F3, 0x00F4, 0x0151, 0x00F6, 0x00F7, // 0xF0
    0x0159, 0x016F, 0x00FA, 0x0171, 0x00FC, 0x00FD, 0x0163, 0x02D9, // 0xF8
];

impl Encoding {
    /// Decodes `bytes` to text. A leading byte-order mark is dropped for
    /// [`Encoding::Utf8Bom`]; UTF-8 decoding is lossy.
    pub fn decode(self, bytes: &[u8]) -> String {
        match self {
            Self::Utf8 => String::from_utf8_lossy(bytes).into_owned(),
            Self::Utf8Bom => {
                String::from_utf8_lossy(bytes.strip_prefix(UTF8_BOM).unwrap_or(bytes)).into_owned()
            }
            Self::Latin1 => bytes.iter().map(|&b| char::from(b)).collect(),
            Self::Windows1250 => bytes.iter().map(|&b| windows_1250_char(b)).collect(),
        }
    }

    /// Parses an encoding name as a map file writes it: `utf-8`, `utf8`, `utf-8-bom`,
    /// `latin-1`, `latin1`, `iso-8859-1`, `windows-1250`, `cp1250` (case-insensitive).
    pub fn parse_name(name: &str) -> Option<Self> {
        match name.trim().to_ascii_lowercase().as_str() {
            "utf-8" | "utf8" => Some(Self::Utf8),
            "utf-8-bom" | "utf8-bom" | "utf-8-sig" => Some(Self::Utf8Bom),
            "latin-1" | "latin1" | "iso-8859-1" | "iso8859-1" => Some(Self::Latin1),
            "windows-1250" | "cp1250" | "cp-1250" => Some(Self::Windows1250),
            _ => None,
        }
    }

    /// The canonical name, accepted back by [`Encoding::parse_name`].
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Utf8 => "utf-8",
            Self::Utf8Bom => "utf-8-bom",
            Self::Latin1 => "latin-1",
            Self::Windows1250 => "windows-1250",
        }
    }
}

/// One Windows-1250 byte as a character.
fn windows_1250_char(b: u8) -> char {
    if b < 0x80 {
        return char::from(b);
    }
    let code = WINDOWS_1250_HIGH[usize::from(b - 0x80)];
    char::from_u32(u32::from(code)).unwrap_or(char::REPLACEMENT_CHARACTER)
}

/// The layout of one logger CSV file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dialect {
    /// Field separator: `,` `;` `\t` `|` or ` ` (runs of spaces count as one separator).
    pub delimiter: u8,
    /// Decimal mark of numeric fields: `b'.'` or `b','`.
    pub decimal: u8,
    /// Raw lines skipped before anything else (junk or metadata without a comment mark).
    pub skip_lines: usize,
    /// Lines starting with this byte are skipped wherever they occur, e.g. `b'#'`.
    pub comment: Option<u8>,
    /// Whether the first line read (after skipping) names the columns.
    pub header: bool,
    /// Whether the line after the header gives units (`s;m/s²;m/s²`).
    pub units_row: bool,
    /// Text encoding of header, units and metadata rows.
    pub encoding: Encoding,
    /// Whether every line ends with the delimiter (its empty last field is dropped).
    pub trailing_delimiter: bool,
}

impl Default for Dialect {
    /// Plain comma-separated UTF-8 with a header.
    fn default() -> Self {
        Self {
            delimiter: b',',
            decimal: b'.',
            skip_lines: 0,
            comment: None,
            header: true,
            units_row: false,
            encoding: Encoding::Utf8,
            trailing_delimiter: false,
        }
    }
}

/// What a user's map file fixes explicitly; [`detect`] decides every `None`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DialectOverrides {
    /// Fixed field separator.
    pub delimiter: Option<u8>,
    /// Fixed decimal mark (`b'.'` or `b','`).
    pub decimal: Option<u8>,
    /// Fixed number of raw lines to skip first.
    pub skip_lines: Option<usize>,
    /// Fixed comment mark: `Some(None)` says the file has no comment lines.
    pub comment: Option<Option<u8>>,
    /// Fixed presence of a header row.
    pub header: Option<bool>,
    /// Fixed presence of a units row.
    pub units_row: Option<bool>,
    /// Fixed encoding (the only way to get [`Encoding::Windows1250`]).
    pub encoding: Option<Encoding>,
    /// Fixed presence of a trailing delimiter.
    pub trailing_delimiter: Option<bool>,
}

/// The outcome of [`detect`].
#[derive(Debug, Clone, PartialEq)]
pub struct Detected {
    /// The layout to read the file with.
    pub dialect: Dialect,
    /// One human sentence per decision, in the order they were taken.
    pub reasons: Vec<String>,
    /// 0-based raw line index of the header, or of the first data line without a header.
    pub header_line: usize,
}

/// Why a file's layout could not be detected or a record could not be read.
#[derive(Debug, Error)]
pub enum DialectError {
    /// Nothing but empty, comment or skipped lines in the head of the file.
    #[error("no data lines in the first {bytes} bytes (after {skipped} skipped lines)")]
    NoData {
        /// Bytes looked at.
        bytes: usize,
        /// Raw lines skipped before looking.
        skipped: usize,
    },
    /// The overrides contradict each other.
    #[error("invalid dialect: {0}")]
    Invalid(String),
    /// Reading the underlying file failed.
    #[error("reading the logger file: {0}")]
    Io(#[from] std::io::Error),
    /// A header was expected but the file has no lines after skipping.
    #[error("no header line (the file is empty after skipping)")]
    NoHeader,
}

/// Why a field is not a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum FieldError {
    /// The field is empty or blank.
    #[error("missing value")]
    Missing,
    /// The field is not a decimal number.
    #[error("not a number")]
    NonNumeric,
    /// The field is a number but infinite or NaN.
    #[error("not a finite number")]
    NonFinite,
}

/// Parses one numeric field with the given decimal mark (`b'.'` or `b','`).
///
/// Leading and trailing ASCII blanks are ignored. With `decimal == b','` the comma is the
/// decimal point and a `.` makes the field non-numeric (no thousands separators). The
/// `.`-form gives exactly the bits of `str::parse::<f64>`.
pub fn parse_number(field: &[u8], decimal: u8) -> Result<f64, FieldError> {
    let field = field.trim_ascii();
    if field.is_empty() {
        return Err(FieldError::Missing);
    }
    if let Some(v) = plain_decimal(field, decimal) {
        return Ok(v);
    }
    let value: f64 = if decimal == b',' {
        const MAX: usize = 64;
        if field.len() > MAX || field.contains(&b'.') {
            return Err(FieldError::NonNumeric);
        }
        let mut buf = [0u8; MAX];
        for (dst, &src) in buf.iter_mut().zip(field) {
            *dst = if src == b',' { b'.' } else { src };
        }
        fast_float2::parse(&buf[..field.len()]).map_err(|_| FieldError::NonNumeric)?
    } else {
        fast_float2::parse(field).map_err(|_| FieldError::NonNumeric)?
    };
    if value.is_finite() {
        Ok(value)
    } else {
        Err(FieldError::NonFinite)
    }
}

/// Powers of ten that are exact in an `f64` (10^0 to 10^22).
const EXACT_POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The value of a plain decimal field, `[+-]digits[<mark>digits]` with `mark` the decimal
/// mark, when it is exactly what `str::parse` gives by the shortest route; `None` sends the
/// field to the general parser. The route is Clinger's fast path: with at most 19 digits
/// whose integer `m` is at most 2^53 and at most 22 of them after the mark, `m` and `10^k`
/// are exact doubles and one correctly rounded division gives the correctly rounded value
/// of `m / 10^k`, the bits of `str::parse` (tested against it). Loggers' fields nearly all
/// take it, for less than the general parser costs.
#[inline]
pub(crate) fn plain_decimal(field: &[u8], mark: u8) -> Option<f64> {
    let (negative, body) = match field.split_first()? {
        (b'-', rest) => (true, rest),
        (b'+', rest) => (false, rest),
        _ => (false, field),
    };
    // 19 digits and a mark at most: the integer cannot overflow.
    if body.len() > 20 || (body.len() == 20 && !body.contains(&mark)) {
        return None;
    }
    let mut m: u64 = 0;
    let mut i = 0;
    while let Some(&c) = body.get(i) {
        let d = c.wrapping_sub(b'0');
        if d >= 10 {
            break;
        }
        m = m * 10 + u64::from(d);
        i += 1;
    }
    let int_digits = i;
    let mut frac = 0;
    if let Some(&c) = body.get(i) {
        if c != mark {
            return None;
        }
        for &c in &body[i + 1..] {
            let d = c.wrapping_sub(b'0');
            if d >= 10 {
                return None;
            }
            m = m * 10 + u64::from(d);
            frac += 1;
        }
    }
    if int_digits + frac == 0 || m > (1u64 << 53) {
        return None;
    }
    let v = m as f64 / *EXACT_POW10.get(frac)?;
    Some(if negative { -v } else { v })
}

/// Whether a text field is a number with either decimal mark (infinite and NaN count).
fn is_numeric_text(s: &str) -> bool {
    let b = s.as_bytes();
    [b'.', b','].iter().any(|&d| {
        !matches!(
            parse_number(b, d),
            Err(FieldError::NonNumeric | FieldError::Missing)
        )
    })
}

/// Whether a text field looks like a clock or calendar time (`14:34:33:116`,
/// `2019-06-18T15:16:25.443Z`, `18.06.2019 15:16:25`).
pub(crate) fn is_time_like(s: &str) -> bool {
    let s = s.trim();
    let digits = s.bytes().filter(u8::is_ascii_digit).count();
    let allowed = s
        .bytes()
        .all(|b| b.is_ascii_digit() || b":.-T Z/+,".contains(&b));
    let has_sep = s.contains(':')
        || s.get(1..)
            .is_some_and(|rest| rest.contains('-') || rest.contains('/'));
    allowed && digits >= 4 && has_sep && s.as_bytes().first().is_some_and(u8::is_ascii_digit)
}

/// Whether a field is `-?\d+<mark>\d+`.
fn is_plain_decimal(s: &str, mark: u8) -> bool {
    let b = s.trim().as_bytes();
    let b = b.strip_prefix(b"-").unwrap_or(b);
    match b.iter().position(|&c| c == mark) {
        Some(i) => {
            i > 0
                && i + 1 < b.len()
                && b[..i].iter().all(u8::is_ascii_digit)
                && b[i + 1..].iter().all(u8::is_ascii_digit)
        }
        None => false,
    }
}

/// Normalises a unit text: trimmed, brackets dropped, lower case, `˛` (the Windows-1250
/// reading of Latin-1 `²`) read as `²`, blanks removed.
pub(crate) fn normalize_unit(s: &str) -> String {
    let s = s.trim();
    let s = s
        .strip_prefix('(')
        .and_then(|x| x.strip_suffix(')'))
        .or_else(|| s.strip_prefix('[').and_then(|x| x.strip_suffix(']')))
        .unwrap_or(s);
    s.chars()
        .filter(|c| !c.is_whitespace())
        .map(|c| if c == '˛' { '²' } else { c })
        .flat_map(char::to_lowercase)
        .collect()
}

/// Whether a field of a candidate units row looks like a unit.
fn is_unit_like(s: &str) -> bool {
    const UNITS: &[&str] = &[
        "s", "sec", "ms", "us", "µs", "μs", "ns", "m/s²", "m/s^2", "m/s2", "ms^-2", "ms-2", "g",
        "mg", "deg", "°", "rad/s", "deg/s", "°/s", "dps", "m/s", "km/h", "kmh", "hz", "µt", "μt",
        "ut", "°c", "degc", "m", "%", "v", "mv", "hpa", "pa", "rad", "-",
    ];
    UNITS.contains(&normalize_unit(s).as_str())
}

/// Splits a line into fields (double quotes respected; for a space delimiter runs of
/// blanks count as one and the line is trimmed).
fn split_fields(line: &str, delimiter: u8) -> Vec<&str> {
    let line = if delimiter == b' ' { line.trim() } else { line };
    let bytes = line.as_bytes();
    let mut fields = Vec::new();
    let mut start = 0;
    let mut quoted = false;
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'"' {
            quoted = !quoted;
        } else if b == delimiter && !quoted {
            fields.push(&line[start..i]);
            start = i + 1;
        }
    }
    fields.push(&line[start..]);
    if delimiter == b' ' {
        fields.retain(|f| !f.is_empty());
    }
    fields
        .into_iter()
        .map(|f| f.trim().trim_matches('"'))
        .collect()
}

/// Whether a line ends with the delimiter (ignoring trailing blanks and `\r`).
fn ends_with_delimiter(line: &str, delimiter: u8) -> bool {
    delimiter != b' ' && line.trim_end().as_bytes().last() == Some(&delimiter)
}

/// Fields of a line without the empty field a trailing delimiter leaves.
fn fields_of(line: &str, delimiter: u8) -> Vec<&str> {
    let mut fields = split_fields(line, delimiter);
    if ends_with_delimiter(line, delimiter) && fields.len() > 1 {
        fields.pop();
    }
    fields
}

/// A printable name for a delimiter byte.
fn delimiter_name(d: u8) -> String {
    match d {
        b'\t' => "tab".to_owned(),
        b' ' => "space".to_owned(),
        other => format!("'{}'", char::from(other)),
    }
}

/// How well a delimiter fits the sample lines.
struct Fit {
    delimiter: u8,
    fields: usize,
    /// Index (into the sample) of the first line of the consistent block.
    start: usize,
    matching: usize,
}

/// The consistent block for one delimiter: the most common field count (ties: more
/// fields) and the first sample line from which at least 95 % of lines have it. Lines are
/// counted twice, without the empty field a trailing delimiter leaves (a logger that ends
/// every line with the delimiter) and with it (a table whose last columns are often empty,
/// as GPS columns are between fixes); the count with fewer junk lines before the block
/// wins, the first on a tie.
fn fit(sample: &[&str], delimiter: u8) -> Option<Fit> {
    let trimmed = fit_counts(sample, delimiter, |l| fields_of(l, delimiter).len());
    let raw = fit_counts(sample, delimiter, |l| split_fields(l, delimiter).len());
    match (trimmed, raw) {
        (Some(t), Some(r)) if r.start < t.start => Some(r),
        (t, r) => t.or(r),
    }
}

fn fit_counts(sample: &[&str], delimiter: u8, count: impl Fn(&str) -> usize) -> Option<Fit> {
    let counts: Vec<usize> = sample.iter().map(|l| count(l)).collect();
    let mut best: Option<(usize, usize)> = None; // (count, occurrences)
    for &c in &counts {
        let n = counts.iter().filter(|&&x| x == c).count();
        if best.is_none_or(|(bc, bn)| n > bn || (n == bn && c > bc)) {
            best = Some((c, n));
        }
    }
    let (fields, _) = best?;
    let start = counts.iter().position(|&c| c == fields)?;
    let tail = &counts[start..];
    let matching = tail.iter().filter(|&&c| c == fields).count();
    (fields > 1 && matching * 100 >= tail.len() * 95).then_some(Fit {
        delimiter,
        fields,
        start,
        matching,
    })
}

/// Detects the dialect of a logger file from its head (the first up to [`HEAD_BYTES`]
/// bytes); every field fixed in `overrides` is taken as given.
pub fn detect(head: &[u8], overrides: &DialectOverrides) -> Result<Detected, DialectError> {
    let mut reasons = Vec::new();

    // Encoding.
    let has_bom = head.starts_with(UTF8_BOM);
    let encoding = match overrides.encoding {
        Some(e) => {
            reasons.push(format!("encoding {}: given by the map file", e.as_str()));
            e
        }
        None if has_bom => {
            reasons.push("encoding utf-8-bom: the file starts with a UTF-8 byte-order mark".into());
            Encoding::Utf8Bom
        }
        None => match std::str::from_utf8(head) {
            // An error without `error_len` is a character cut at the end of the head.
            Err(e) if e.error_len().is_some() => {
                reasons.push(format!(
                    "encoding latin-1: byte 0x{:02X} at offset {} is not valid UTF-8",
                    head[e.valid_up_to()],
                    e.valid_up_to()
                ));
                Encoding::Latin1
            }
            _ => {
                reasons.push("encoding utf-8: the head is valid UTF-8".into());
                Encoding::Utf8
            }
        },
    };
    let text = encoding.decode(head);
    let text = text.strip_prefix('\u{FEFF}').unwrap_or(&text);

    // Raw lines (`\n`-terminated, as the reader counts them).
    let mut lines: Vec<&str> = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    if text.ends_with('\n') || (head.len() >= HEAD_BYTES && lines.len() > 1) {
        // Drop the empty piece after the last newline, or a line cut by the head limit.
        lines.pop();
    }

    let skip_lines = match overrides.skip_lines {
        Some(n) => {
            reasons.push(format!("skip {n} lines: given by the map file"));
            n
        }
        None => 0,
    };

    // Comment mark.
    let comment = match overrides.comment {
        Some(c) => c,
        None => {
            let first_content = lines
                .iter()
                .skip(skip_lines)
                .find(|l| !l.trim().is_empty() && !l.starts_with('#'));
            let any_hash = lines.iter().skip(skip_lines).any(|l| l.starts_with('#'));
            let hash_before_content = lines
                .iter()
                .skip(skip_lines)
                .take_while(|l| Some(*l) != first_content)
                .any(|l| l.starts_with('#'));
            if any_hash {
                reasons.push(if hash_before_content {
                    "comment '#': metadata lines at the top start with '#'".into()
                } else {
                    "comment '#': some lines start with '#'".into()
                });
                Some(b'#')
            } else {
                None
            }
        }
    };
    let is_skipped =
        |l: &str| l.trim().is_empty() || comment.is_some_and(|c| l.as_bytes().first() == Some(&c));

    // Sample of content lines with their raw indices.
    let sample_idx: Vec<usize> = (skip_lines..lines.len())
        .filter(|&i| !is_skipped(lines[i]))
        .take(SAMPLE_LINES)
        .collect();
    if sample_idx.is_empty() {
        return Err(DialectError::NoData {
            bytes: head.len(),
            skipped: skip_lines,
        });
    }
    let leading_blank = (skip_lines..sample_idx[0])
        .filter(|&i| lines[i].trim().is_empty())
        .count();
    if leading_blank > 0 {
        reasons.push(format!(
            "{leading_blank} empty line(s) before the content are skipped"
        ));
    }
    let sample: Vec<&str> = sample_idx.iter().map(|&i| lines[i]).collect();

    // Delimiter and the start of the consistent block.
    let (delimiter, start) = match overrides.delimiter {
        Some(d) => {
            reasons.push(format!(
                "delimiter {}: given by the map file",
                delimiter_name(d)
            ));
            let start = fit(&sample, d).map_or(0, |f| f.start);
            (d, start)
        }
        None => {
            let fits: Vec<Fit> = DELIMITERS.iter().filter_map(|&d| fit(&sample, d)).collect();
            // Fewest junk lines first, then the preference order of DELIMITERS.
            match fits.iter().min_by_key(|f| f.start) {
                Some(best) => {
                    let others: Vec<String> = fits
                        .iter()
                        .filter(|f| f.delimiter != best.delimiter)
                        .map(|f| delimiter_name(f.delimiter))
                        .collect();
                    let mut reason = format!(
                        "delimiter {}: {} fields on {} of the first {} lines",
                        delimiter_name(best.delimiter),
                        best.fields,
                        best.matching,
                        sample.len() - best.start
                    );
                    if !others.is_empty() {
                        reason.push_str(&format!(
                            " (preferred over {}, which also split consistently)",
                            others.join(", ")
                        ));
                    }
                    reasons.push(reason);
                    (best.delimiter, best.start)
                }
                None => {
                    reasons.push(
                        "delimiter ',': no candidate splits the lines consistently, read as one column"
                            .into(),
                    );
                    (b',', 0)
                }
            }
        }
    };

    // Junk lines before the consistent block become skipped lines.
    let mut skip_lines = skip_lines;
    if start > 0 && overrides.skip_lines.is_none() {
        skip_lines = sample_idx[start];
        reasons.push(format!(
            "skip {skip_lines} lines: the first {start} content line(s) do not have the table's field count"
        ));
    }
    let block = &sample[start..];
    let header_line = sample_idx[start];

    // Header.
    let first_fields = fields_of(block[0], delimiter);
    let header = match overrides.header {
        Some(h) => h,
        None => {
            let named = first_fields
                .iter()
                .find(|f| !f.is_empty() && !is_numeric_text(f) && !is_time_like(f));
            match named {
                Some(name) => {
                    reasons.push(format!(
                        "header: line {} has the non-numeric field '{name}'",
                        header_line + 1
                    ));
                    true
                }
                None => {
                    reasons.push(format!(
                        "no header: line {} holds only numbers or times",
                        header_line + 1
                    ));
                    false
                }
            }
        }
    };

    // Units row.
    let units_row = match overrides.units_row {
        Some(u) => u,
        None if header && block.len() > 1 => {
            let fields = fields_of(block[1], delimiter);
            let units = fields
                .iter()
                .filter(|f| !f.is_empty() && is_unit_like(f))
                .count();
            let empty = fields.iter().filter(|f| f.is_empty()).count();
            let data = fields
                .iter()
                .filter(|f| is_numeric_text(f) || is_time_like(f))
                .count();
            let is_units = data == 0 && units > 0 && 2 * (units + empty) >= fields.len();
            if is_units {
                reasons.push(format!(
                    "units row: {units} of {} fields on the line after the header are units",
                    fields.len()
                ));
            }
            is_units
        }
        None => false,
    };
    let data_lines = &block[usize::from(header) + usize::from(header && units_row)..];

    // Trailing delimiter.
    let trailing_delimiter = match overrides.trailing_delimiter {
        Some(t) => t,
        None => {
            // A header that names a column where the data lines end empty: that column is
            // empty, not a trailing delimiter.
            let header_names_last = header
                && !ends_with_delimiter(block[0], delimiter)
                && data_lines.first().is_some_and(|l| {
                    split_fields(block[0], delimiter).len() == split_fields(l, delimiter).len()
                });
            let t = !data_lines.is_empty()
                && !header_names_last
                && data_lines.iter().all(|l| ends_with_delimiter(l, delimiter));
            if t {
                reasons.push(format!(
                    "trailing delimiter: every data line ends with {}",
                    delimiter_name(delimiter)
                ));
            }
            t
        }
    };

    // Decimal mark.
    let decimal = match overrides.decimal {
        Some(d) => d,
        None if delimiter == b',' => b'.',
        None => {
            let (mut commas, mut dots) = (0usize, 0usize);
            for line in data_lines {
                for f in fields_of(line, delimiter) {
                    commas += usize::from(is_plain_decimal(f, b','));
                    dots += usize::from(is_plain_decimal(f, b'.'));
                }
            }
            if commas > 0 && commas >= dots {
                reasons.push(format!(
                    "decimal ',': {commas} numeric fields like '0,981' and {dots} with a '.'"
                ));
                b','
            } else {
                b'.'
            }
        }
    };
    if decimal == delimiter {
        return Err(DialectError::Invalid(format!(
            "decimal mark and delimiter are both {}",
            delimiter_name(delimiter)
        )));
    }
    if decimal != b'.' && decimal != b',' {
        return Err(DialectError::Invalid(format!(
            "decimal mark must be '.' or ',', not {}",
            delimiter_name(decimal)
        )));
    }

    Ok(Detected {
        dialect: Dialect {
            delimiter,
            decimal,
            skip_lines,
            comment,
            header,
            units_row,
            encoding,
            trailing_delimiter,
        },
        reasons,
        header_line,
    })
}

/// One data record of a [`LoggerCsv`], borrowed until the next read.
#[derive(Debug, Clone, Copy)]
pub struct RecordRef<'a> {
    fields: Fields<'a>,
    line: u64,
}

/// Where a record's fields are: byte ranges of its line (a line without quotes, split in
/// place), or an unquoted copy (a line with quoted fields).
#[derive(Debug, Clone, Copy)]
enum Fields<'a> {
    Ranges(&'a [u8], &'a [(usize, usize)]),
    Record(&'a ByteRecord),
}

impl<'a> RecordRef<'a> {
    /// Number of fields (without the empty field of a trailing delimiter).
    pub fn len(&self) -> usize {
        match self.fields {
            Fields::Ranges(_, r) => r.len(),
            Fields::Record(r) => r.len(),
        }
    }

    /// Whether the record has no fields.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Field `i` as raw bytes, if present.
    #[inline]
    pub fn get(&self, i: usize) -> Option<&'a [u8]> {
        match self.fields {
            Fields::Ranges(line, r) => r.get(i).map(|&(a, b)| &line[a..b]),
            Fields::Record(r) => r.get(i),
        }
    }

    /// The fields in order.
    pub fn iter(&self) -> impl Iterator<Item = &'a [u8]> + 'a {
        let this = *self;
        (0..self.len()).filter_map(move |i| this.get(i))
    }

    /// 1-based line of the record in the file (for error messages).
    pub fn line(&self) -> u64 {
        self.line
    }
}

/// A streaming reader of one logger file: header names and units are read when it is
/// opened, then data records one at a time into reused buffers (constant memory; no
/// allocation per row once the buffers have grown to the longest row).
///
/// Lines are split by the reader itself (not by a `csv::Reader`) so that every record
/// knows its exact file line, counting skipped, empty and comment lines: fields may be
/// double-quoted (`""` is a quote inside a quoted field, and a quoted field may span
/// lines); lines end with `\n` or `\r\n`.
pub struct LoggerCsv<R: Read> {
    input: Lines<R>,
    dialect: Dialect,
    header: Vec<String>,
    units: Option<Vec<String>>,
    /// The current record's line: in place in `input`'s buffer, or (a quoted field that
    /// spans lines) copied into `line_buf`.
    line: LineAt,
    /// The raw lines of a record whose quoted field spans lines.
    line_buf: Vec<u8>,
    /// Unquoted text of a quoted field.
    scratch: Vec<u8>,
    record: ByteRecord,
    /// Field ranges of the current line, when it has no quotes.
    ranges: Vec<(usize, usize)>,
    /// Whether the current record is in `record` (its line had quotes).
    quoted: bool,
    /// Raw lines consumed so far.
    lines_read: u64,
    /// 1-based file line where the current record starts.
    record_line: u64,
    /// The first data record was read while opening (files without a header).
    pending: bool,
}

impl<R: Read> std::fmt::Debug for LoggerCsv<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoggerCsv")
            .field("dialect", &self.dialect)
            .field("header", &self.header)
            .field("units", &self.units)
            .field("record_line", &self.record_line)
            .finish_non_exhaustive()
    }
}

impl<R: Read> LoggerCsv<R> {
    /// Opens a logger file: skips a byte-order mark, the dialect's junk lines, empty and
    /// comment lines, and reads the header and units rows.
    ///
    /// Without a header the columns are named `col1`, `col2`, … after the first data
    /// record. A file without any record gives an empty header.
    pub fn new(reader: R, dialect: &Dialect) -> Result<Self, DialectError> {
        let mut input = Lines::new(reader);
        input.skip_prefix(UTF8_BOM)?;
        let mut this = Self {
            input,
            dialect: dialect.clone(),
            header: Vec::new(),
            units: None,
            line: LineAt::Copied,
            line_buf: Vec::new(),
            scratch: Vec::new(),
            record: ByteRecord::new(),
            ranges: Vec::new(),
            quoted: false,
            lines_read: 0,
            record_line: 0,
            pending: false,
        };
        for _ in 0..dialect.skip_lines {
            if this.input.next_line()?.is_none() {
                break;
            }
            this.lines_read += 1;
        }
        if dialect.header {
            if !this.next_raw()? {
                return Err(DialectError::NoHeader);
            }
            this.header = this.decoded_fields();
            if dialect.units_row && this.next_raw()? {
                this.units = Some(this.decoded_fields());
            }
        } else if this.next_raw()? {
            this.header = (1..=this.field_count())
                .map(|i| format!("col{i}"))
                .collect();
            this.pending = true;
        }
        Ok(this)
    }

    /// The dialect the file is read with.
    pub fn dialect(&self) -> &Dialect {
        &self.dialect
    }

    /// Column names: trimmed and decoded, or `col1`, `col2`, … without a header.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The units row, trimmed and decoded, when the dialect has one.
    pub fn units(&self) -> Option<&[String]> {
        self.units.as_deref()
    }

    /// The next data record, or `None` at the end of the file.
    pub fn read_record(&mut self) -> Result<Option<RecordRef<'_>>, DialectError> {
        if self.pending {
            self.pending = false;
        } else if !self.next_raw()? {
            return Ok(None);
        }
        let fields = if self.quoted {
            Fields::Record(&self.record)
        } else {
            Fields::Ranges(self.current_line(), &self.ranges)
        };
        Ok(Some(RecordRef {
            fields,
            line: self.record_line,
        }))
    }

    /// Fields of the current record, decoded and trimmed.
    /// Fields of the current record.
    fn field_count(&self) -> usize {
        if self.quoted {
            self.record.len()
        } else {
            self.ranges.len()
        }
    }

    fn decoded_fields(&self) -> Vec<String> {
        let decode = |f: &[u8]| self.dialect.encoding.decode(f).trim().to_owned();
        if self.quoted {
            self.record.iter().map(decode).collect()
        } else {
            let line = self.current_line();
            self.ranges
                .iter()
                .map(|&(a, b)| decode(&line[a..b]))
                .collect()
        }
    }

    /// The current record's line (its terminator included).
    fn current_line(&self) -> &[u8] {
        match self.line {
            LineAt::Buffer(a, b) => &self.input.buf[a..b],
            LineAt::Copied => &self.line_buf,
        }
    }

    /// Reads the next record (skipping empty and comment lines) into `self.record`;
    /// `false` at the end of the file.
    fn next_raw(&mut self) -> Result<bool, DialectError> {
        loop {
            let Some((a, b)) = self.input.next_line()? else {
                return Ok(false);
            };
            self.lines_read += 1;
            let start_line = self.lines_read;
            let mut at = LineAt::Buffer(a, b);
            let mut line = strip_terminator(&self.input.buf[a..b]);
            if line.trim_ascii().is_empty() {
                continue;
            }
            if self
                .dialect
                .comment
                .is_some_and(|c| line.first() == Some(&c))
            {
                continue;
            }
            // Lines without quotes (nearly all) are split in place, in one pass that also
            // finds any quote.
            if split_ranges(line, self.dialect.delimiter, &mut self.ranges) {
                let n = self.ranges.len();
                if self.dialect.trailing_delimiter
                    && n > 1
                    && self.ranges[n - 1].0 == self.ranges[n - 1].1
                {
                    self.ranges.truncate(n - 1);
                }
                self.line = at;
                self.quoted = false;
                self.record_line = start_line;
                return Ok(true);
            }
            // A quoted field may continue on the next line: the lines are copied.
            if quote_open(line) {
                self.line_buf.clear();
                self.line_buf.extend_from_slice(&self.input.buf[a..b]);
                while quote_open(&self.line_buf) {
                    let Some((c, d)) = self.input.next_line()? else {
                        break;
                    };
                    self.line_buf.extend_from_slice(&self.input.buf[c..d]);
                    self.lines_read += 1;
                }
                at = LineAt::Copied;
                line = strip_terminator(&self.line_buf);
            }
            split_into(
                line,
                self.dialect.delimiter,
                &mut self.record,
                &mut self.scratch,
            );
            let n = self.record.len();
            if self.dialect.trailing_delimiter && n > 1 && self.record.get(n - 1) == Some(b"") {
                self.record.truncate(n - 1);
            }
            self.line = at;
            self.quoted = true;
            self.record_line = start_line;
            return Ok(true);
        }
    }
}

/// Where the current record's line is.
#[derive(Debug, Clone, Copy)]
enum LineAt {
    /// `Lines::buf[a..b]`.
    Buffer(usize, usize),
    /// `LoggerCsv::line_buf`.
    Copied,
}

/// A line without its `\n` or `\r\n`.
fn strip_terminator(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// Lines of a reader, found in place in one buffer (no copy per line): a line stays valid
/// until the next call.
struct Lines<R> {
    reader: R,
    buf: Vec<u8>,
    /// Unread bytes are `buf[start..end]`.
    start: usize,
    end: usize,
    eof: bool,
}

/// Bytes read from the file at a time.
const READ_BYTES: usize = 256 * 1024;

impl<R: Read> Lines<R> {
    fn new(reader: R) -> Self {
        Self {
            reader,
            buf: vec![0; READ_BYTES],
            start: 0,
            end: 0,
            eof: false,
        }
    }

    /// Skips `prefix` if the input starts with it.
    fn skip_prefix(&mut self, prefix: &[u8]) -> std::io::Result<()> {
        while self.end - self.start < prefix.len() && !self.eof {
            self.fill()?;
        }
        if self.buf[self.start..self.end].starts_with(prefix) {
            self.start += prefix.len();
        }
        Ok(())
    }

    /// Reads more input after what is unread (moved to the front; the buffer grows when a
    /// line does not fit).
    fn fill(&mut self) -> std::io::Result<()> {
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        if self.end == self.buf.len() {
            self.buf.resize(2 * self.buf.len(), 0);
        }
        loop {
            match self.reader.read(&mut self.buf[self.end..]) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(());
                }
                Ok(n) => {
                    self.end += n;
                    return Ok(());
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// The next line as `buf[a..b]` (with its `\n`, if it has one), `None` at the end.
    fn next_line(&mut self) -> std::io::Result<Option<(usize, usize)>> {
        let mut searched = 0;
        loop {
            let unread = &self.buf[self.start + searched..self.end];
            if let Some(p) = memchr::memchr(b'\n', unread) {
                let a = self.start;
                let b = self.start + searched + p + 1;
                self.start = b;
                return Ok(Some((a, b)));
            }
            if self.eof {
                if self.start == self.end {
                    return Ok(None);
                }
                let a = self.start;
                self.start = self.end;
                return Ok(Some((a, self.end)));
            }
            searched = self.end - self.start;
            self.fill()?;
        }
    }
}

/// Splits a line into byte ranges of its fields, with the rules of [`split_into`]; `false`
/// (ranges incomplete) when the line holds a double quote, which `split_into` must read.
fn split_ranges(line: &[u8], delimiter: u8, ranges: &mut Vec<(usize, usize)>) -> bool {
    ranges.clear();
    if delimiter == b' ' {
        if memchr::memchr(b'"', line).is_some() {
            return false;
        }
        let mut i = 0;
        while i < line.len() {
            while line.get(i) == Some(&b' ') {
                i += 1;
            }
            if i == line.len() {
                break;
            }
            let end = line[i..]
                .iter()
                .position(|&b| b == b' ')
                .map_or(line.len(), |p| i + p);
            ranges.push((i, end));
            i = end;
        }
        return true;
    }
    let mut start = 0;
    for i in memchr::memchr2_iter(delimiter, b'"', line) {
        if line[i] == b'"' {
            return false;
        }
        ranges.push((start, i));
        start = i + 1;
    }
    ranges.push((start, line.len()));
    true
}

/// Whether a line ends inside a double-quoted field (an odd number of quotes).
fn quote_open(line: &[u8]) -> bool {
    line.iter().filter(|&&b| b == b'"').count() % 2 == 1
}

/// Splits one line (without its terminator) into `record`. Quoted fields are unquoted
/// (`""` inside them is a quote); for a space delimiter runs of spaces are one separator
/// and leading or trailing spaces make no field.
fn split_into(line: &[u8], delimiter: u8, record: &mut ByteRecord, scratch: &mut Vec<u8>) {
    record.clear();
    let collapse = delimiter == b' ';
    let mut i = 0;
    loop {
        if collapse {
            while line.get(i) == Some(&b' ') {
                i += 1;
            }
            if i == line.len() {
                break;
            }
        }
        let end;
        if line.get(i) == Some(&b'"') {
            scratch.clear();
            i += 1;
            while i < line.len() {
                match line[i] {
                    b'"' if line.get(i + 1) == Some(&b'"') => {
                        scratch.push(b'"');
                        i += 2;
                    }
                    b'"' => {
                        i += 1;
                        break;
                    }
                    b => {
                        scratch.push(b);
                        i += 1;
                    }
                }
            }
            end = line[i..]
                .iter()
                .position(|&b| b == delimiter)
                .map_or(line.len(), |p| i + p);
            scratch.extend_from_slice(&line[i..end]);
            record.push_field(scratch);
        } else {
            end = line[i..]
                .iter()
                .position(|&b| b == delimiter)
                .map_or(line.len(), |p| i + p);
            record.push_field(&line[i..end]);
        }
        if end == line.len() {
            break;
        }
        i = end + 1;
        if i == line.len() && !collapse {
            // The line ends with the delimiter: one more, empty field.
            record.push_field(b"");
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decode_tables() {
        assert_eq!(Encoding::Latin1.decode(b"m/s\xB2 \xB0 \xB5"), "m/s² ° µ");
        assert_eq!(
            Encoding::Windows1250.decode(b"m/s\xB2 \xB0 \xB5 \xC8as \x8A\x80"),
            "m/s˛ ° µ Čas Š€"
        );
        assert_eq!(Encoding::Utf8Bom.decode("\u{FEFF}Zeit".as_bytes()), "Zeit");
        assert_eq!(Encoding::Utf8.decode(b"a\xFFb"), "a\u{FFFD}b");
        // Every high byte decodes to one character, all distinct, and ASCII is itself.
        let high: Vec<u8> = (0x80..=0xFF).collect();
        for enc in [Encoding::Latin1, Encoding::Windows1250] {
            let chars: Vec<char> = enc.decode(&high).chars().collect();
            assert_eq!(chars.len(), 128);
            let mut sorted = chars.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), 128, "{enc:?}");
            assert_eq!(enc.decode(b"abc;1,5"), "abc;1,5");
        }
        // Spot checks against the published Windows-1250 table.
        let w = |b: u8| Encoding::Windows1250.decode(&[b]);
        assert_eq!(
            (w(0x9A), w(0xA3), w(0xB9), w(0xEC), w(0xF8), w(0xFF)),
            (
                "š".into(),
                "Ł".into(),
                "ą".into(),
                "ě".into(),
                "ř".into(),
                "˙".into()
            )
        );
    }

    #[test]
    fn encoding_names() {
        for (name, enc) in [
            ("UTF-8", Encoding::Utf8),
            ("utf8", Encoding::Utf8),
            ("utf-8-bom", Encoding::Utf8Bom),
            ("Latin-1", Encoding::Latin1),
            ("latin1", Encoding::Latin1),
            ("ISO-8859-1", Encoding::Latin1),
            ("Windows-1250", Encoding::Windows1250),
            ("CP1250", Encoding::Windows1250),
        ] {
            assert_eq!(Encoding::parse_name(name), Some(enc), "{name}");
            assert_eq!(Encoding::parse_name(enc.as_str()), Some(enc));
        }
        assert_eq!(Encoding::parse_name("ebcdic"), None);
    }

    #[test]
    fn numbers_match_std_bits() {
        for s in [
            "0.981",
            "-0.981",
            "9.80665",
            "1e-7",
            "123456789.123456789",
            "0.1",
            "+2.5",
            "5",
            "-0",
            ".5",
            "1.",
            "2.2250738585072014e-308",
        ] {
            let want: f64 = s.parse().unwrap();
            assert_eq!(
                parse_number(s.as_bytes(), b'.').unwrap().to_bits(),
                want.to_bits(),
                "{s}"
            );
            let comma = s.replace('.', ",");
            assert_eq!(
                parse_number(comma.as_bytes(), b',').unwrap().to_bits(),
                want.to_bits(),
                "{comma}"
            );
        }
        assert_eq!(parse_number(b"  0,981 ", b','), Ok(0.981));
        assert_eq!(parse_number(b" \t", b'.'), Err(FieldError::Missing));
        assert_eq!(parse_number(b"abc", b'.'), Err(FieldError::NonNumeric));
        assert_eq!(parse_number(b"1.5", b','), Err(FieldError::NonNumeric));
        assert_eq!(parse_number(b"1,5", b'.'), Err(FieldError::NonNumeric));
        assert_eq!(parse_number(b"1.5x", b'.'), Err(FieldError::NonNumeric));
        assert_eq!(parse_number(b"inf", b'.'), Err(FieldError::NonFinite));
        assert_eq!(parse_number(b"NaN", b','), Err(FieldError::NonFinite));
        assert_eq!(parse_number(&[b'1'; 65], b','), Err(FieldError::NonNumeric));
    }

    #[test]
    fn time_like_fields_are_data_not_header() {
        for s in [
            "14:34:33:116",
            "14:34:33.116",
            "2019-06-18 15:16:25:443",
            "2019-06-18T15:16:25.443Z",
            "18.06.2019 15:16:25",
        ] {
            assert!(is_time_like(s), "{s}");
        }
        for s in ["time", "-0.5", "Az", "1e5"] {
            assert!(!is_time_like(s), "{s}");
        }
        let det = detect(
            b"14:34:33:116;0,1;0,2\n14:34:33:121;0,1;0,2\n",
            &DialectOverrides::default(),
        )
        .unwrap();
        assert!(!det.dialect.header);
        assert_eq!(det.dialect.decimal, b',');
    }

    #[test]
    fn units_row_words() {
        for u in [
            "s", "ms", "m/s²", "m/s^2", "m/s2", "g", "mg", "deg", "°", "rad/s", "(m/s²)", "[g]",
            "m/s˛",
        ] {
            assert!(is_unit_like(u), "{u}");
        }
        let det = detect(
            "t;ax\n[s];(m/s²)\n0;1\n".as_bytes(),
            &DialectOverrides::default(),
        )
        .unwrap();
        assert!(det.dialect.units_row);
        let det = detect(b"t;ax\n0;1\n", &DialectOverrides::default()).unwrap();
        assert!(!det.dialect.units_row);
    }

    /// A table whose last columns are mostly empty (GPS between fixes): the empty fields
    /// are columns, not a trailing delimiter, and the header is not junk; a logger that ends
    /// every line (header too) with the delimiter still has one.
    #[test]
    fn empty_last_columns_are_not_a_trailing_delimiter() {
        let mut text = String::from("t_s;ax;lat_deg;lon_deg\n");
        for i in 0..200 {
            if i % 50 == 0 {
                text.push_str(&format!("{i};0,5;47,1;8,2\n"));
            } else {
                text.push_str(&format!("{i};0,5;;\n"));
            }
        }
        let det = detect(text.as_bytes(), &DialectOverrides::default()).unwrap();
        let d = &det.dialect;
        assert_eq!(
            (
                d.delimiter,
                d.decimal,
                d.header,
                d.skip_lines,
                d.trailing_delimiter
            ),
            (b';', b',', true, 0, false),
            "{:#?}",
            det.reasons
        );
        let mut csv = LoggerCsv::new(text.as_bytes(), d).unwrap();
        assert_eq!(csv.header(), ["t_s", "ax", "lat_deg", "lon_deg"]);
        let r = csv.read_record().unwrap().unwrap();
        assert_eq!(r.len(), 4);
        let r = csv.read_record().unwrap().unwrap();
        assert_eq!((r.len(), r.get(2)), (4, Some(&b""[..])));
        // Every line, the header too, ends with the delimiter: a trailing delimiter.
        let det = detect(b"t;ax;\n0;1;\n1;2;\n2;3;\n", &DialectOverrides::default()).unwrap();
        assert!(det.dialect.trailing_delimiter);
        // The data lines alone do: a trailing delimiter too.
        let det = detect(b"t;ax\n0;1;\n1;2;\n2;3;\n", &DialectOverrides::default()).unwrap();
        assert!(det.dialect.trailing_delimiter, "{:#?}", det.reasons);
    }

    #[test]
    fn overrides_win() {
        let head = b"junk\nt,x\n1,2\n";
        let ov = DialectOverrides {
            skip_lines: Some(1),
            header: Some(false),
            comment: Some(None),
            ..DialectOverrides::default()
        };
        let det = detect(head, &ov).unwrap();
        assert_eq!(
            (det.dialect.skip_lines, det.dialect.header, det.header_line),
            (1, false, 1)
        );
        let bad = DialectOverrides {
            delimiter: Some(b','),
            decimal: Some(b','),
            ..DialectOverrides::default()
        };
        assert!(matches!(detect(head, &bad), Err(DialectError::Invalid(_))));
        assert!(matches!(
            detect(b"\n# only\n\n", &DialectOverrides::default()),
            Err(DialectError::NoData { .. })
        ));
    }

    #[test]
    fn reader_line_numbers_comments_crlf_and_quotes() {
        let text = b"# meta\r\n\r\nt;\"a x\";\r\n1;2;\r\n# pause\r\n\r\n3;4;\r\n";
        let det = detect(text, &DialectOverrides::default()).unwrap();
        assert!(det.dialect.trailing_delimiter);
        let mut csv = LoggerCsv::new(&text[..], &det.dialect).unwrap();
        assert_eq!(csv.header(), ["t", "a x"]);
        let mut seen = Vec::new();
        while let Some(r) = csv.read_record().unwrap() {
            seen.push((r.line(), r.len(), r.get(1).map(<[u8]>::to_vec)));
        }
        assert_eq!(
            seen,
            [(4, 2, Some(b"2".to_vec())), (7, 2, Some(b"4".to_vec()))]
        );
    }

    /// A reader that hands out at most `step` bytes per call.
    struct Trickle<'a> {
        data: &'a [u8],
        step: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
            let n = self.step.min(out.len()).min(self.data.len());
            out[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    /// Records and their lines are the same whatever the reads' sizes: lines cut by the
    /// buffer's end, a quoted field spanning lines across it, comments, CRLF, a line longer
    /// than the buffer, a BOM, and a last line without its newline.
    #[test]
    fn records_do_not_depend_on_how_the_input_is_read() {
        let mut text = Vec::from(UTF8_BOM);
        text.extend_from_slice(b"t,a,b\r\n");
        let mut expect = Vec::new();
        let mut line = 1u64;
        for i in 0..40_000u64 {
            line += 1;
            match i % 997 {
                0 => {
                    text.extend_from_slice(format!("{i},\"x\ny\",{i}\n").as_bytes());
                    expect.push((line, vec![i.to_string(), "x\ny".into(), i.to_string()]));
                    line += 1;
                }
                1 => text.extend_from_slice(b"# note\r\n"),
                2 if i == 2 => {
                    let long = "9".repeat(3 * READ_BYTES);
                    text.extend_from_slice(format!("{i},{long},\"q\"\"\"\n").as_bytes());
                    expect.push((line, vec![i.to_string(), long, "q\"".into()]));
                }
                _ => {
                    text.extend_from_slice(format!("{i},{}.5,-{i}\r\n", i * 3).as_bytes());
                    expect.push((
                        line,
                        vec![i.to_string(), format!("{}.5", i * 3), format!("-{i}")],
                    ));
                }
            }
        }
        line += 1;
        text.extend_from_slice(b"7,8,9");
        expect.push((line, vec!["7".into(), "8".into(), "9".into()]));
        let dialect = Dialect {
            comment: Some(b'#'),
            ..Dialect::default()
        };
        for step in [1usize, 7, 4096, READ_BYTES + 13, usize::MAX] {
            let mut csv = LoggerCsv::new(Trickle { data: &text, step }, &dialect).unwrap();
            assert_eq!(csv.header(), ["t", "a", "b"], "reads of {step}");
            let mut seen = Vec::new();
            while let Some(r) = csv.read_record().unwrap() {
                let fields = r
                    .iter()
                    .map(|f| String::from_utf8(f.to_vec()).unwrap())
                    .collect();
                seen.push((r.line(), fields));
            }
            assert_eq!(seen.len(), expect.len(), "reads of {step}");
            assert!(seen == expect, "reads of {step}");
        }
    }

    #[test]
    fn head_cut_in_a_utf8_character_stays_utf8() {
        let text = "t,x (m/s²)\n1,2\n".as_bytes();
        let cut = &text[..text.iter().position(|&b| b == 0xC2).unwrap() + 1];
        let det = detect(cut, &DialectOverrides::default()).unwrap();
        assert_eq!(det.dialect.encoding, Encoding::Utf8);
    }
}
