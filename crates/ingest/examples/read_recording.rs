//! Reads an acceleration recording as `wheelvib simulate` does (validation with the
//! quality scan, then the read), and prints what it read: for timing a read of a file of
//! your own from outside, e.g. a logger's file through its map against the same samples in
//! the `t_s` + `<mass>_acc_m_s2` layout.
//!
//! ```sh
//! cargo run --release -p wheelvib-ingest --example read_recording -- FILE DRIVE [MAP.toml]
//! ```
//!
//! `wheelvib synth logger --layout frame-imu --out imu.csv --map-out imu.toml` writes a
//! file and its map to try it on.

use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

use wheelvib_ingest::{AccelReadOptions, RecordingMap, open_accel_timed, validate_accel};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(file), Some(drive)) = (args.first(), args.get(1)) else {
        eprintln!("usage: read_recording FILE DRIVE [MAP.toml]");
        return ExitCode::from(2);
    };
    match read(Path::new(file), drive, args.get(2).map(Path::new)) {
        Ok((rows, channels)) => {
            println!("{file}: {rows} grid rows, {channels} channel(s)");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn read(
    file: &Path,
    drive: &str,
    map: Option<&Path>,
) -> Result<(u64, usize), Box<dyn std::error::Error>> {
    let map = match map {
        Some(p) => Some(Arc::new(RecordingMap::parse(
            p,
            &std::fs::read_to_string(p)?,
        )?)),
        None => None,
    };
    let opts = AccelReadOptions {
        drive: Some(drive.into()),
        map,
        ..AccelReadOptions::default()
    };
    let summary = validate_accel(file, &opts)?;
    let mut rows = 0u64;
    for chunk in open_accel_timed(file, &opts, &summary.source)? {
        rows += chunk?.t_s.len() as u64;
    }
    Ok((rows, summary.channels.len()))
}
