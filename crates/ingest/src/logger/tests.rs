//! End-to-end tests: every layout of the field-trial loggers written from a known signal
//! and read back through `detect` + `LoggerCsv` + role guessing + `TimeConverter` +
//! `parse_number`.

use std::io::Read;

use super::dialect::{
    Detected, DialectOverrides, Encoding, HEAD_BYTES, LoggerCsv, detect, parse_number,
};
use super::roles::{AccelUnitGuess, Axis, ColumnStats, Role, guess_roles};
use super::timefmt::{TimeConverter, TimeUnit, detect_format, guess_numeric_unit};

/// Standard gravity, m/s².
const G: f64 = 9.80665;

/// A known signal: 200 Hz with 0–400 µs of jitter (times quantised to `q_ns`), a 2 Hz
/// sine on x and y and 1 g plus a sine on z, in m/s².
struct Truth {
    /// Sample times in ns from `start_ns`' reference (epoch, midnight or 0).
    t_ns: Vec<i64>,
    acc: Vec<[f64; 3]>,
}

fn truth(n: usize, start_ns: i64, q_ns: i64) -> Truth {
    let mut t_ns = Vec::with_capacity(n);
    let mut acc = Vec::with_capacity(n);
    for i in 0..n {
        let nominal = i as i64 * 5_000_000;
        let jitter_us = ((i as u64 + 1).wrapping_mul(2_654_435_761) % 401) as i64;
        let t = (start_ns + nominal + jitter_us * 1_000).div_euclid(q_ns) * q_ns;
        let ts = (t - start_ns) as f64 * 1e-9;
        let phase = 2.0 * std::f64::consts::PI * 2.0 * ts;
        t_ns.push(t);
        acc.push([0.3 * phase.sin(), 0.2 * phase.cos(), G + 0.5 * phase.sin()]);
    }
    Truth { t_ns, acc }
}

/// `v` with `decimals` digits and the given decimal mark.
fn num(v: f64, decimals: usize, mark: char) -> String {
    let s = format!("{v:.decimals$}");
    if mark == ',' { s.replace('.', ",") } else { s }
}

/// Proleptic Gregorian date of a day count since 1970-01-01 (Hinnant), for the writers.
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// `HH:MM:SS<sep>mmm` of ns since midnight (modulo one day).
fn clock(ns: i64, sep: char) -> String {
    let ns = ns.rem_euclid(86_400_000_000_000);
    let ms = ns / 1_000_000;
    format!(
        "{:02}:{:02}:{:02}{sep}{:03}",
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000
    )
}

/// `YYYY-MM-DD<sep>HH:MM:SS<msep>mmm` of a Unix time in ns.
fn date_time(unix_ns: i64, sep: char, msep: char) -> String {
    let (y, m, d) = civil_from_days(unix_ns.div_euclid(86_400_000_000_000));
    format!("{y:04}-{m:02}-{d:02}{sep}{}", clock(unix_ns, msep))
}

/// What the pipeline read.
struct Out {
    det: Detected,
    header: Vec<String>,
    units: Option<Vec<String>>,
    roles: Vec<Role>,
    reasons: Vec<String>,
    time_reason: String,
    t_s: Vec<f64>,
    /// Acceleration in m/s² per axis (NaN where the file has no such axis).
    acc: Vec<[f64; 3]>,
    lines: Vec<u64>,
    conv: TimeConverter,
}

/// Statistics of the first rows of every column.
fn column_stats(rows: &[Vec<Vec<u8>>], columns: usize, decimal: u8) -> Vec<ColumnStats> {
    (0..columns)
        .map(|c| {
            let fields: Vec<&[u8]> = rows
                .iter()
                .take(50)
                .filter_map(|r| r.get(c).map(Vec::as_slice))
                .collect();
            let values: Vec<f64> = fields
                .iter()
                .filter_map(|f| parse_number(f, decimal).ok())
                .collect();
            let numeric = !values.is_empty()
                && values.len() == fields.iter().filter(|f| !f.trim_ascii().is_empty()).count();
            ColumnStats {
                numeric,
                mean: values.iter().sum::<f64>() / values.len().max(1) as f64,
                min: values.iter().copied().fold(f64::INFINITY, f64::min),
                max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                first_text: (!numeric)
                    .then(|| {
                        fields
                            .first()
                            .map(|f| String::from_utf8_lossy(f).into_owned())
                    })
                    .flatten(),
            }
        })
        .collect()
}

/// Reads a whole file the way the product will: detect, open, guess roles and the time
/// unit, convert every row.
fn pipeline(bytes: &[u8], overrides: &DialectOverrides, fixed_rate_hz: Option<f64>) -> Out {
    let det = detect(&bytes[..bytes.len().min(HEAD_BYTES)], overrides).unwrap();
    let mut csv = LoggerCsv::new(bytes, &det.dialect).unwrap();
    let header = csv.header().to_vec();
    let units = csv.units().map(<[String]>::to_vec);
    let decimal = det.dialect.decimal;
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    while let Some(rec) = csv.read_record().unwrap() {
        rows.push(rec.iter().map(<[u8]>::to_vec).collect::<Vec<_>>());
        lines.push(rec.line());
    }
    let stats = column_stats(&rows, header.len(), decimal);
    let guesses = guess_roles(&header, units.as_deref(), &stats);
    let time_col = guesses.iter().position(|g| g.role == Role::Time);
    let (mut conv, time_reason) = match (time_col, fixed_rate_hz) {
        (_, Some(rate)) => (
            TimeConverter::fixed_rate(rate).unwrap(),
            format!("fixed {rate} Hz"),
        ),
        (Some(c), None) if stats[c].numeric => {
            let v: Vec<f64> = rows
                .iter()
                .take(50)
                .map(|r| parse_number(&r[c], decimal).unwrap())
                .collect();
            let mut steps: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
            steps.sort_by(f64::total_cmp);
            let median = steps[steps.len() / 2];
            let hint = units.as_ref().map(|u| u[c].as_str());
            let (unit, reason) = guess_numeric_unit(&header[c], hint, v[0], v[1], median);
            (TimeConverter::new(unit, None).unwrap(), reason)
        }
        (Some(c), None) => {
            let texts: Vec<String> = rows
                .iter()
                .take(10)
                .map(|r| String::from_utf8_lossy(&r[c]).into_owned())
                .collect();
            let samples: Vec<&str> = texts.iter().map(String::as_str).collect();
            let (unit, format) = detect_format(&samples).unwrap();
            (
                TimeConverter::new(unit, Some(format.clone())).unwrap(),
                format.to_string(),
            )
        }
        (None, None) => panic!("no time column in {header:?}"),
    };
    let mut t_s = Vec::new();
    let mut acc = Vec::new();
    for row in &rows {
        let field = time_col.map_or(&[][..], |c| row[c].as_slice());
        t_s.push(conv.push(field, decimal).unwrap());
        let mut a = [f64::NAN; 3];
        for (g, field) in guesses.iter().zip(row) {
            if let Role::Accel { axis, unit } = g.role {
                let scale = match unit {
                    AccelUnitGuess::MPerS2 => 1.0,
                    AccelUnitGuess::G => G,
                    AccelUnitGuess::Mg => G / 1000.0,
                    AccelUnitGuess::Unknown => panic!("unknown unit: {}", g.reason),
                };
                let i = match axis {
                    Axis::X => 0,
                    Axis::Y => 1,
                    Axis::Z | Axis::Vertical => 2,
                };
                a[i] = parse_number(field, decimal).unwrap() * scale;
            }
        }
        acc.push(a);
    }
    Out {
        det,
        header,
        units,
        roles: guesses.iter().map(|g| g.role).collect(),
        reasons: guesses.into_iter().map(|g| g.reason).collect(),
        time_reason,
        t_s,
        acc,
        lines,
        conv,
    }
}

/// Times within 1 µs of the truth (shifted to the first sample for absolute and clock
/// times), values within `tol_ms2` on the axes present.
fn check(out: &Out, truth: &Truth, shifted: bool, tol_ms2: f64) {
    assert_eq!(
        out.t_s.len(),
        truth.t_ns.len(),
        "rows; reasons {:?}",
        out.det.reasons
    );
    let origin = if shifted { truth.t_ns[0] } else { 0 };
    for (i, (&t, &want)) in out.t_s.iter().zip(&truth.t_ns).enumerate() {
        let want = (want - origin) as f64 * 1e-9;
        assert!(
            (t - want).abs() < 1e-6,
            "row {i}: t {t} vs {want} ({})",
            out.time_reason
        );
    }
    for (i, (got, want)) in out.acc.iter().zip(&truth.acc).enumerate() {
        for axis in 0..3 {
            if !got[axis].is_nan() {
                assert!(
                    (got[axis] - want[axis]).abs() <= tol_ms2,
                    "row {i} axis {axis}: {} vs {}",
                    got[axis],
                    want[axis]
                );
            }
        }
    }
}

/// Field-trial phone app: `;`, decimal commas, trailing `;`, clock time with a colon
/// before the millis, g-force columns and a total.
#[test]
fn semicolon_decimal_comma_trailing_time_of_day_gforce() {
    let midnight_ns = 14 * 3_600_000_000_000 + 34 * 60_000_000_000 + 33_116_000_000;
    let truth = truth(400, midnight_ns, 1_000_000);
    let mut s = String::from("time;gFx;gFy;gFz;TgF;\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        let g = a.map(|v| v / G);
        let total = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        s += &format!(
            "{};{};{};{};{};\n",
            clock(*t, ':'),
            num(g[0], 4, ','),
            num(g[1], 4, ','),
            num(g[2], 4, ','),
            num(total, 3, ',')
        );
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    let d = &out.det.dialect;
    assert_eq!(
        (d.delimiter, d.decimal, d.trailing_delimiter, d.header),
        (b';', b',', true, true)
    );
    assert_eq!(out.header, ["time", "gFx", "gFy", "gFz", "TgF"]);
    assert_eq!(
        out.roles[3],
        Role::Accel {
            axis: Axis::Z,
            unit: AccelUnitGuess::G
        }
    );
    assert_eq!(out.roles[4], Role::Other);
    assert_eq!(out.conv.unit(), Some(TimeUnit::TimeOfDay));
    assert_eq!(out.conv.first_ns(), Some(truth.t_ns[0]));
    assert_eq!(out.conv.start_unix_ns(), None);
    check(&out, &truth, true, 0.000_05 * G + 1e-9);
    assert!(
        out.det
            .reasons
            .iter()
            .any(|r| r.starts_with("delimiter ';'")),
        "{:?}",
        out.det.reasons
    );
}

/// "Time since start in ms " holding seconds, full sensor names with units, gyroscope
/// and GPS columns; relative times are not shifted.
#[test]
fn sensor_app_time_in_ms_holding_seconds() {
    let truth = truth(400, 0, 1_000);
    let mut s = String::from(
        "Time since start in ms ,ACCELEROMETER X (m/s²),ACCELEROMETER Y (m/s²),ACCELEROMETER Z (m/s²),GYROSCOPE X (rad/s),Latitude,Longitude,Speed (m/s)\n",
    );
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!(
            "{:.6},{:.4},{:.4},{:.4},0.0012,50.0875,14.4213,1.25\n",
            *t as f64 * 1e-9,
            a[0],
            a[1],
            a[2]
        );
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.conv.unit(), Some(TimeUnit::S), "{}", out.time_reason);
    assert!(out.time_reason.contains("trusted"), "{}", out.time_reason);
    assert_eq!(out.header[0], "Time since start in ms");
    assert_eq!(
        out.roles,
        [
            Role::Time,
            Role::Accel {
                axis: Axis::X,
                unit: AccelUnitGuess::MPerS2
            },
            Role::Accel {
                axis: Axis::Y,
                unit: AccelUnitGuess::MPerS2
            },
            Role::Accel {
                axis: Axis::Z,
                unit: AccelUnitGuess::MPerS2
            },
            Role::Gyro { axis: Axis::X },
            Role::Latitude,
            Role::Longitude,
            Role::Speed,
        ]
    );
    check(&out, &truth, false, 0.000_05 + 1e-9);
    assert!(out.t_s[0] > 0.0, "relative times keep their offset");
}

/// UTF-8 with a byte-order mark, epoch milliseconds, values in g guessed from the data.
#[test]
fn bom_epoch_ms_values_in_g() {
    let start = 1_560_871_000_123_000_000;
    let truth = truth(400, start, 1_000_000);
    let mut s = String::from("\u{FEFF}timestamp,accel_x,accel_y,accel_z\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!(
            "{},{:.5},{:.5},{:.5}\n",
            t / 1_000_000,
            a[0] / G,
            a[1] / G,
            a[2] / G
        );
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.det.dialect.encoding, Encoding::Utf8Bom);
    assert_eq!(out.header[0], "timestamp");
    assert_eq!(
        out.conv.unit(),
        Some(TimeUnit::EpochMs),
        "{}",
        out.time_reason
    );
    assert_eq!(out.conv.start_unix_ns(), Some(truth.t_ns[0]));
    assert_eq!(
        out.roles[2],
        Role::Accel {
            axis: Axis::Y,
            unit: AccelUnitGuess::G
        }
    );
    assert!(
        out.reasons[3].contains("guessed from the values"),
        "{}",
        out.reasons[3]
    );
    check(&out, &truth, true, 0.000_005 * G + 1e-9);
}

/// Latin-1 with `#` metadata (`µ`, `°`), a units row `s;m/s²;…` (`²` = 0xB2), decimal
/// commas.
#[test]
fn latin1_metadata_units_row_decimal_comma() {
    let truth = truth(400, 0, 1_000);
    let mut bytes: Vec<u8> = Vec::new();
    bytes.extend(b"# Ger\xE4t: Logger \xB5Log 3\n# Temperatur: 21 \xB0C\n");
    bytes.extend(b"Zeit;X Accel;Y Accel;Z Accel\ns;m/s\xB2;m/s\xB2;m/s\xB2\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        let line = format!(
            "{};{};{};{}\n",
            num(*t as f64 * 1e-9, 6, ','),
            num(a[0], 4, ','),
            num(a[1], 4, ','),
            num(a[2], 4, ',')
        );
        bytes.extend(line.as_bytes());
    }
    let out = pipeline(&bytes, &DialectOverrides::default(), None);
    let d = &out.det.dialect;
    assert_eq!(d.encoding, Encoding::Latin1);
    assert_eq!(
        (d.comment, d.units_row, d.decimal),
        (Some(b'#'), true, b',')
    );
    assert_eq!(out.det.header_line, 2);
    assert_eq!(
        out.units.as_deref(),
        Some(&["s", "m/s²", "m/s²", "m/s²"].map(String::from)[..])
    );
    assert_eq!(
        out.roles[1],
        Role::Accel {
            axis: Axis::X,
            unit: AccelUnitGuess::MPerS2
        }
    );
    assert_eq!(out.conv.unit(), Some(TimeUnit::S));
    assert_eq!(out.lines[0], 5, "file line of the first record");
    check(&out, &truth, false, 0.000_05 + 1e-9);
}

/// Windows-1250 (given by the map file): `Čas [µs]` and `m/s˛`, tab-separated,
/// microseconds; without the override the bytes read as Latin-1.
#[test]
fn windows_1250_tab_microseconds() {
    let truth = truth(400, 0, 1_000);
    let mut bytes: Vec<u8> = Vec::new();
    bytes.extend(b"\xC8as [\xB5s]\tAx [m/s\xB2]\tAy [m/s\xB2]\tAz [m/s\xB2]\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        bytes.extend(format!("{}\t{:.4}\t{:.4}\t{:.4}\n", t / 1000, a[0], a[1], a[2]).as_bytes());
    }
    let overrides = DialectOverrides {
        encoding: Some(Encoding::Windows1250),
        ..DialectOverrides::default()
    };
    let out = pipeline(&bytes, &overrides, None);
    assert_eq!(out.det.dialect.delimiter, b'\t');
    assert_eq!(
        out.header,
        ["Čas [µs]", "Ax [m/s˛]", "Ay [m/s˛]", "Az [m/s˛]"]
    );
    assert_eq!(out.conv.unit(), Some(TimeUnit::Us), "{}", out.time_reason);
    assert_eq!(
        out.roles[3],
        Role::Accel {
            axis: Axis::Z,
            unit: AccelUnitGuess::MPerS2
        }
    );
    check(&out, &truth, false, 0.000_05 + 1e-9);

    let latin = detect(&bytes, &DialectOverrides::default()).unwrap();
    assert_eq!(latin.dialect.encoding, Encoding::Latin1);
    let csv = LoggerCsv::new(&bytes[..], &latin.dialect).unwrap();
    assert_eq!(csv.header()[1], "Ax [m/s²]");
}

/// An empty first line, `#` metadata, tab-separated, epoch nanoseconds kept exact.
#[test]
fn empty_line_comments_tab_epoch_ns_exact() {
    let start = 1_560_871_000_123_456_789;
    let truth = truth(400, start, 1);
    let mut s =
        String::from("\n# logger: wheel-3\n# rate: 200 Hz\ntimestamp\tX Accel\tY Accel\tZ Accel\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!("{t}\t{:.4}\t{:.4}\t{:.4}\n", a[0], a[1], a[2]);
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.det.header_line, 3);
    assert_eq!(
        out.conv.unit(),
        Some(TimeUnit::EpochNs),
        "{}",
        out.time_reason
    );
    assert_eq!(
        out.conv.start_unix_ns(),
        Some(truth.t_ns[0]),
        "exact to the nanosecond"
    );
    assert_eq!(out.lines[0], 5);
    // Differences are exact integers before the conversion to seconds.
    for (t, want) in out.t_s.iter().zip(&truth.t_ns) {
        assert_eq!(*t, (want - truth.t_ns[0]) as f64 / 1e9);
    }
    check(&out, &truth, true, 0.000_05 + 1e-9);
}

/// Date-time with a colon before the millis, comma-separated.
#[test]
fn datetime_colon_millis() {
    let start = 1_560_870_985_443_000_000; // 2019-06-18 15:16:25.443 UTC
    let truth = truth(400, start, 1_000_000);
    assert_eq!(
        truth.t_ns[0], start,
        "jitter below the millisecond resolution"
    );
    let mut s = String::from("datetime,Ax,Ay,Az\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!(
            "{},{:.4},{:.4},{:.4}\n",
            date_time(*t, ' ', ':'),
            a[0],
            a[1],
            a[2]
        );
    }
    assert!(s.contains("2019-06-18 15:16:25:443,"));
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.det.dialect.delimiter, b',');
    assert_eq!(out.time_reason, "%Y-%m-%d %H:%M:%S:%3f");
    assert_eq!(out.conv.start_unix_ns(), Some(truth.t_ns[0]));
    check(&out, &truth, true, 0.000_05 + 1e-9);
}

/// ISO 8601 with `T` and `Z`, `|`-separated, values in mg.
#[test]
fn iso_datetime_pipe_mg() {
    let start = 1_560_870_985_443_000_000;
    let truth = truth(400, start, 1_000_000);
    let mut s = String::from("time|acc_x|acc_y|acc_z\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        let mg = a.map(|v| v / G * 1000.0);
        s += &format!(
            "{}Z|{:.2}|{:.2}|{:.2}\n",
            date_time(*t, 'T', '.'),
            mg[0],
            mg[1],
            mg[2]
        );
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.det.dialect.delimiter, b'|');
    assert_eq!(out.conv.unit(), Some(TimeUnit::DateTime));
    assert_eq!(out.conv.start_unix_ns(), Some(truth.t_ns[0]));
    assert_eq!(
        out.roles[1],
        Role::Accel {
            axis: Axis::X,
            unit: AccelUnitGuess::Mg
        }
    );
    check(&out, &truth, true, 0.005 * G / 1000.0 + 1e-9);
}

/// Clock time across midnight, space-separated.
#[test]
fn time_of_day_midnight_rollover_space_separated() {
    let start = 86_400_000_000_000 - 1_000_000_000; // 23:59:59.000
    let truth = truth(400, start, 1_000_000);
    let mut s = String::from("t ax ay az\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!("{}  {:.4} {:.4} {:.4}\n", clock(*t, '.'), a[0], a[1], a[2]);
    }
    assert!(s.contains("\n00:00:00.0"));
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.det.dialect.delimiter, b' ');
    assert_eq!(out.conv.rollovers(), 1);
    check(&out, &truth, true, 0.000_05 + 1e-9);

    // With a date the start is a Unix time.
    let mut conv = TimeConverter::new(
        TimeUnit::TimeOfDay,
        Some(super::timefmt::TimeFormat::parse("%H:%M:%S%.f").unwrap()),
    )
    .unwrap()
    .with_date(2019, 6, 18)
    .unwrap();
    conv.push(b"23:59:59.5", b'.').unwrap();
    assert_eq!(conv.start_unix_ns(), Some(1_560_902_399_500_000_000));
}

/// A few junk lines without a comment mark, then `t_s` and a single vertical axis.
#[test]
fn junk_lines_single_vertical() {
    let truth = truth(400, 0, 1_000);
    let mut s = String::from("Logger XYZ v2.1\nSerial 1234\nStart 2019-06-18\nt_s,acceleration\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!("{:.6},{:.4}\n", *t as f64 * 1e-9, a[2]);
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(out.det.dialect.skip_lines, 3);
    assert_eq!(out.det.header_line, 3);
    assert_eq!(
        out.roles[1],
        Role::Accel {
            axis: Axis::Vertical,
            unit: AccelUnitGuess::MPerS2
        }
    );
    assert_eq!(out.lines[0], 5);
    check(&out, &truth, false, 0.000_05 + 1e-9);
}

/// Epoch seconds with a fractional part (µs), `;` with dot decimals.
#[test]
fn epoch_seconds_fractional() {
    let start = 1_560_871_000_125_000_000;
    let truth = truth(400, start, 1_000);
    let mut s = String::from("unix_time;Az\n");
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        s += &format!(
            "{}.{:06};{:.4}\n",
            t / 1_000_000_000,
            t % 1_000_000_000 / 1000,
            a[2]
        );
    }
    assert!(s.contains("\n1560871000.125"), "{}", &s[..40]);
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(
        (out.det.dialect.delimiter, out.det.dialect.decimal),
        (b';', b'.')
    );
    assert_eq!(
        out.conv.unit(),
        Some(TimeUnit::EpochS),
        "{}",
        out.time_reason
    );
    assert_eq!(out.conv.start_unix_ns(), Some(truth.t_ns[0]));
    check(&out, &truth, true, 0.000_05 + 1e-9);
}

/// Per-sample deltas in ms (jittered), units row, decimal commas.
#[test]
fn delta_ms_column() {
    let truth = truth(400, 0, 1_000);
    let mut s = String::from("dt;Ax;Ay;Az\nms;g;g;g\n");
    let mut prev = 0;
    for (t, a) in truth.t_ns.iter().zip(&truth.acc) {
        let dt_ms = (t - prev) as f64 * 1e-6;
        prev = *t;
        s += &format!(
            "{};{};{};{}\n",
            num(dt_ms, 3, ','),
            num(a[0] / G, 5, ','),
            num(a[1] / G, 5, ','),
            num(a[2] / G, 5, ',')
        );
    }
    let out = pipeline(s.as_bytes(), &DialectOverrides::default(), None);
    assert_eq!(
        out.conv.unit(),
        Some(TimeUnit::DeltaMs),
        "{}",
        out.time_reason
    );
    assert_eq!(
        out.roles[1],
        Role::Accel {
            axis: Axis::X,
            unit: AccelUnitGuess::G
        }
    );
    check(&out, &truth, false, 0.000_005 * G + 1e-9);
}

/// Headerless numeric file at a fixed rate.
#[test]
fn headerless_fixed_rate() {
    let truth = truth(400, 0, 1_000);
    let mut s = String::new();
    for a in &truth.acc {
        s += &format!("{:.4},{:.4},{:.4}\n", a[0], a[1], a[2]);
    }
    let det = detect(s.as_bytes(), &DialectOverrides::default()).unwrap();
    assert!(!det.dialect.header);
    let mut csv = LoggerCsv::new(s.as_bytes(), &det.dialect).unwrap();
    assert_eq!(csv.header(), ["col1", "col2", "col3"]);
    let mut conv = TimeConverter::fixed_rate(200.0).unwrap();
    let mut n = 0usize;
    while let Some(rec) = csv.read_record().unwrap() {
        let t = conv.push(b"", b'.').unwrap();
        assert_eq!(t, n as f64 / 200.0);
        let z = parse_number(rec.get(2).unwrap(), b'.').unwrap();
        assert!((z - truth.acc[n][2]).abs() <= 0.000_05 + 1e-9);
        assert_eq!(rec.line(), n as u64 + 1);
        n += 1;
    }
    assert_eq!(n, 400);
}

/// Role names as the loggers write them.
#[test]
fn role_names() {
    let names = [
        "Az",
        "gFx",
        "X Accel",
        "accel_y",
        "acc_z",
        "AccZ",
        "ax",
        "a_x",
        "Gx",
        "gyro_y",
        "wz",
        "GYROSCOPE X (rad/s)",
        "Latitude",
        "lng",
        "Speed (m/s)",
        "mag_x",
        "magnetometer z",
        "timestamp",
        "seconds_elapsed",
        "Time since start in ms ",
        "counter",
    ];
    let header: Vec<String> = names.iter().map(|s| (*s).to_owned()).collect();
    let stats = vec![
        ColumnStats {
            numeric: true,
            mean: 0.98,
            min: 0.9,
            max: 1.1,
            first_text: None,
        };
        header.len()
    ];
    let roles: Vec<Role> = guess_roles(&header, None, &stats)
        .into_iter()
        .map(|g| g.role)
        .collect();
    let acc = |axis| Role::Accel {
        axis,
        unit: AccelUnitGuess::G,
    };
    assert_eq!(
        roles,
        [
            acc(Axis::Z),
            acc(Axis::X),
            acc(Axis::X),
            acc(Axis::Y),
            acc(Axis::Z),
            acc(Axis::Z),
            acc(Axis::X),
            acc(Axis::X),
            Role::Gyro { axis: Axis::X },
            Role::Gyro { axis: Axis::Y },
            Role::Gyro { axis: Axis::Z },
            Role::Gyro { axis: Axis::X },
            Role::Latitude,
            Role::Longitude,
            Role::Speed,
            Role::Other,
            Role::Other,
            Role::Time,
            Role::Time,
            Role::Time,
            Role::Other,
        ]
    );
}

/// A generated file that is never held in memory: header `dt (s),ax,ay,az` and `rows`
/// rows of 1 ms deltas.
struct Generated {
    rows: u64,
    next_row: u64,
    line: Vec<u8>,
    pos: usize,
}

impl Generated {
    fn new(rows: u64) -> Self {
        Self {
            rows,
            next_row: 0,
            line: b"dt (s),ax,ay,az\n".to_vec(),
            pos: 0,
        }
    }
}

impl Read for Generated {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.pos == self.line.len() {
            if self.next_row == self.rows {
                return Ok(0);
            }
            let i = self.next_row;
            self.line.clear();
            let z = 9.8 + (i % 7) as f64 * 0.01;
            self.line.extend(
                format!(
                    "0.001,{:.4},{:.4},{z:.4}\n",
                    (i % 5) as f64 * 0.01,
                    -((i % 3) as f64) * 0.01
                )
                .as_bytes(),
            );
            self.next_row += 1;
            self.pos = 0;
        }
        let n = buf.len().min(self.line.len() - self.pos);
        buf[..n].copy_from_slice(&self.line[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// One hour of 1 kHz triaxial rows with 1 ms deltas in seconds: the sum ends within
/// 1 µs of 3600 s, and rows are read with constant memory: the record's field buffer
/// is never reallocated after the first rows (no allocation per row, by design: the
/// CSV reader fills a reused `ByteRecord`, `parse_number` uses a stack buffer).
#[test]
fn one_hour_1khz_deltas_constant_memory() {
    const ROWS: u64 = 3_600_000;
    let mut head = Vec::new();
    Generated::new(ROWS)
        .take(HEAD_BYTES as u64)
        .read_to_end(&mut head)
        .unwrap();
    let det = detect(&head, &DialectOverrides::default()).unwrap();
    assert_eq!(det.dialect.delimiter, b',');
    let mut csv = LoggerCsv::new(Generated::new(ROWS), &det.dialect).unwrap();
    let (unit, _) = guess_numeric_unit(&csv.header()[0], None, 0.001, 0.001, 0.0);
    assert_eq!(unit, TimeUnit::DeltaS);
    let mut conv = TimeConverter::new(unit, None).unwrap();
    let mut buffer: Option<*const u8> = None;
    let mut t_s = 0.0;
    let mut sum_z = 0.0;
    let mut n = 0u64;
    while let Some(rec) = csv.read_record().unwrap() {
        t_s = conv.push(rec.get(0).unwrap(), b'.').unwrap();
        sum_z += parse_number(rec.get(3).unwrap(), b'.').unwrap();
        n += 1;
        let ptr = rec.get(0).unwrap().as_ptr();
        if n == 10 {
            buffer = Some(ptr);
        } else if n > 10 {
            assert_eq!(Some(ptr), buffer, "record buffer reallocated at row {n}");
        }
    }
    assert_eq!(n, ROWS);
    assert_eq!(csv.read_record().unwrap().map(|r| r.len()), None);
    assert!((t_s - 3600.0).abs() < 1e-6, "t_s {t_s}");
    assert!((sum_z / n as f64 - 9.83).abs() < 1e-3);
}

/// `parse_number` gives `str::parse`'s bits, with either decimal mark, whether a field
/// takes the plain-decimal fast path or the general parser: printed values of every size
/// and precision, and the edge cases of the fast path (a mark at either end, a sign, 15–20
/// digits, 22–23 decimals, leading zeros).
#[test]
fn numbers_parse_to_the_bits_of_str_parse_with_either_mark() {
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut fields: Vec<String> = [
        "0",
        "-0",
        "+0",
        "1.",
        ".5",
        "-.5",
        "+1.25",
        "00012.500",
        "9007199254740992",
        "9007199254740993",
        "0.9007199254740993",
        "1234567890123456789",
        "12345678901234567890",
        "0.1234567890123456789",
        "0.0000000000000000000001",
        "0.00000000000000000000001",
        "123456789012345.6",
        "1.7976931348623157",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for _ in 0..20_000 {
        let mag = 10f64.powi((next() % 24) as i32 - 12);
        let v = (next() as f64 / u64::MAX as f64 - 0.5) * mag;
        let digits = (next() % 18) as usize;
        fields.push(format!("{v:.digits$}"));
        fields.push(format!("{v}"));
    }
    let mut fast = 0;
    for f in &fields {
        let want: f64 = f.parse().unwrap_or_else(|e| panic!("{f:?}: {e}"));
        for (mark, text) in [(b'.', f.clone()), (b',', f.replace('.', ","))] {
            let got =
                parse_number(text.as_bytes(), mark).unwrap_or_else(|e| panic!("{text:?}: {e:?}"));
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "{text:?}: {got:e} vs {want:e}"
            );
            fast += usize::from(super::dialect::plain_decimal(text.as_bytes(), mark).is_some());
        }
    }
    // Both parsers are compared: the fixed-decimal fields take the fast path, the shortest
    // representations of 16–17 digits the general one.
    let total = 2 * fields.len();
    assert!(
        fast > total / 4 && fast < total - total / 4,
        "{fast} fast of {total}"
    );
    for bad in [".", "-", "+", "1.2.3", "1,2", "--1", "1-", " "] {
        assert!(parse_number(bad.as_bytes(), b'.').is_err(), "{bad:?}");
    }
}
