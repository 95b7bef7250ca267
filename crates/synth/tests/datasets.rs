//! The bundled datasets: valid, under 2 MB, and exactly what their recipe makes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use wheelvib_ingest::{validate, write_recording};
use wheelvib_synth::{bundled_datasets, synthesize};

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

/// The bundled field-style record: what its recipe and subject file make, byte for byte, a
/// valid acceleration recording (jittered, in g, gravity included), under 2 MB, listed in the
/// README with its command.
#[test]
fn bundled_field_datasets_are_valid_small_and_reproducible() {
    use wheelvib_ingest::{AccelReadOptions, Resampling, validate_accel, write_columns};
    use wheelvib_synth::bundled_field_datasets;
    use wheelvib_synth::field::{FieldParams, synthesize_field};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let tmp = tempfile::tempdir().unwrap();
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for d in bundled_field_datasets() {
        let path = dir.join(d.file);
        let bytes = std::fs::read(&path).unwrap();
        assert!(
            bytes.len() < 2 * 1024 * 1024,
            "{} is {} bytes",
            d.file,
            bytes.len()
        );
        let subject = std::fs::read_to_string(dir.join(d.subject)).unwrap();
        let params = wheelvib_model::Params::from_toml_str(&subject).unwrap();
        // The subject differs from the paper's model in the pelvis_seat link only.
        let paper = wheelvib_model::Params::paper();
        let link = params
            .link
            .iter()
            .find(|l| l.name == "pelvis_seat")
            .unwrap();
        assert_eq!(
            paper
                .with_link("pelvis_seat", link.k_n_m, link.c_n_s_m)
                .unwrap(),
            params
        );
        let again = tmp.path().join(d.file);
        let record = synthesize_field(&FieldParams {
            params,
            ..d.recipe.clone()
        })
        .unwrap();
        write_columns(&again, &record.named()).unwrap();
        assert_eq!(
            std::fs::read(&again).unwrap(),
            bytes,
            "{} differs from its recipe",
            d.file
        );
        let s = validate_accel(
            &path,
            &AccelReadOptions {
                masses: paper.mass.iter().map(|m| m.name.clone()).collect(),
                drive: Some("seat".into()),
                // A file with GPS columns is read through the map they imply.
                map: wheelvib_ingest::RecordingMap::for_gps_columns(&path)
                    .unwrap()
                    .map(std::sync::Arc::new),
                ..AccelReadOptions::default()
            },
        )
        .unwrap();
        assert_eq!(s.resampling, Resampling::Linear, "jittered time stamps");
        assert!(s.gaps.is_empty() && s.ignored_columns.is_empty());
        assert!((s.dt_s - 1e-3).abs() < 1e-6, "{}", s.dt_s);
        // Gravity plus the bias, in m/s².
        let seat = s.channel("seat").unwrap().mean_m_s2;
        assert!((seat / 9.80665 - 1.012).abs() < 0.005, "{seat}");
        assert!(readme.contains(d.command), "README lists `{}`", d.command);
        assert!(readme.contains(d.subject) && readme.contains(d.file));
    }
}
