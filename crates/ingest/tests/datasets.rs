//! The bundled datasets: valid, under 2 MB, and exactly what their recipe makes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use wheelvib_ingest::synth::{bundled_datasets, synthesize};
use wheelvib_ingest::{validate, write_recording};

#[test]
fn bundled_datasets_are_valid_small_and_reproducible() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let tmp = tempfile::tempdir().unwrap();
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for d in bundled_datasets() {
        let path = dir.join(d.file);
        let bytes = std::fs::read(&path).unwrap();
        assert!(
            bytes.len() < 2 * 1024 * 1024,
            "{} is {} bytes",
            d.file,
            bytes.len()
        );
        let s = validate(&path).unwrap();
        assert!((s.dt_s - 1e-3).abs() < 1e-12);
        assert!(s.ignored_columns.is_empty() && s.gaps.is_empty());
        let again = tmp.path().join(d.file);
        write_recording(&again, &synthesize(d.kind, &d.params).unwrap()).unwrap();
        assert_eq!(
            std::fs::read(&again).unwrap(),
            bytes,
            "{} differs from its recipe",
            d.file
        );
        assert!(readme.contains(d.command), "README lists `{}`", d.command);
    }
}
