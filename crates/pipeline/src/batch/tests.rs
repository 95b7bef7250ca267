#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use super::*;

fn touch(p: &Path) {
    if let Some(d) = p.parent() {
        std::fs::create_dir_all(d).unwrap();
    }
    std::fs::write(p, "t_s,front_m,rear_m\n0,0,0\n0.001,0,0\n").unwrap();
}

#[test]
fn inputs_expand_folders_and_patterns_in_order_each_once() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path();
    for f in [
        "a/t1_c1.csv",
        "a/t1_c2.parquet",
        "a/sub/t2_c1.pq",
        "a/.hidden.csv",
        "a/notes.txt",
        "b/t3_c1.csv",
    ] {
        touch(&root.join(f));
    }
    touch(&root.join("a/.cache/t9_c9.csv"));
    let got = expand_inputs(&[
        root.join("a"),
        PathBuf::from(format!("{}/b/*.csv", root.display())),
        root.join("a/t1_c1.csv"),
    ])
    .unwrap();
    let rel: Vec<String> = got
        .iter()
        .map(|p| p.strip_prefix(root).unwrap().display().to_string())
        .collect();
    assert_eq!(
        rel,
        [
            "a/sub/t2_c1.pq",
            "a/t1_c1.csv",
            "a/t1_c2.parquet",
            "b/t3_c1.csv"
        ]
    );
    let e = expand_inputs(&[root.join("b/*.parquet")]).unwrap_err();
    assert!(e.to_string().contains("no recording"), "{e}");
    let e = expand_inputs(&[root.join("missing.csv")]).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("missing.csv"),
        "{e}"
    );
}

#[test]
fn stems_name_streams_or_say_why_not() {
    // Without a pattern: the stem is the trial and the chair is 0, as for one file.
    let id = name_from_stem(Path::new("x/2026-03-01_am_c07.parquet"), None).unwrap();
    assert_eq!(
        (id.trial.as_str(), id.chair.as_str()),
        ("2026-03-01_am_c07", "0")
    );
    let id = name_from_stem(Path::new("x/a b.csv"), None).unwrap();
    assert_eq!((id.trial.as_str(), id.chair.as_str()), ("a_b", "0"));
    // With one: each placeholder takes as much as it can.
    let pat = NamePattern::parse("{trial}_{chair}").unwrap();
    let id = name_from_stem(Path::new("x/2026-03-01_am_c07.parquet"), Some(&pat)).unwrap();
    assert_eq!(
        (id.trial.as_str(), id.chair.as_str()),
        ("2026-03-01_am", "c07")
    );
    let pat2 = NamePattern::parse("ride-{chair}-{trial}").unwrap();
    let id = name_from_stem(Path::new("ride-c3-monday.csv"), Some(&pat2)).unwrap();
    assert_eq!((id.trial.as_str(), id.chair.as_str()), ("monday", "c3"));
    let e = name_from_stem(Path::new("x/kerb.csv"), Some(&pat))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("kerb.csv") && e.contains("--manifest") && e.contains("{trial}_{chair}"),
        "{e}"
    );
    let e = name_from_stem(Path::new("x/a b_c.csv"), Some(&pat))
        .unwrap_err()
        .to_string();
    assert!(e.contains("a b"), "{e}");
    for bad in [
        "{chair}",
        "{trial}{chair}",
        "{trial}_{oops}",
        "{trial}_{trial}",
    ] {
        assert!(NamePattern::parse(bad).is_err(), "{bad}");
    }
    let recs: Vec<Recording> = ["a/t_1.csv", "b/t_1.csv"]
        .iter()
        .map(|p| Recording {
            path: p.into(),
            id: name_from_stem(Path::new(p), None).unwrap(),
            start_utc: None,
            map: None,
            events: None,
        })
        .collect();
    let e = check_unique(&recs).unwrap_err().to_string();
    assert!(e.contains("a/t_1.csv") && e.contains("b/t_1.csv"), "{e}");
}

#[test]
fn manifests_name_rows_and_columns_in_errors() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("m.csv");
    let ok = |s: &str| {
        if s.starts_with("2026") {
            Ok(())
        } else {
            Err(format!("{s:?} is not a date"))
        }
    };
    std::fs::write(&m, "# archive\nchair,file,trial,start_utc\nc1, r/one.csv ,day1,2026-03-01T08:00:00Z\nc2,/abs/two.parquet,day1,\n").unwrap();
    let rows = read_manifest(&m, ok).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].path, d.path().join("r/one.csv"));
    assert_eq!(rows[0].start_utc.as_deref(), Some("2026-03-01T08:00:00Z"));
    assert_eq!(rows[1].path, PathBuf::from("/abs/two.parquet"));
    assert_eq!(
        (rows[1].id.chair.as_str(), rows[1].start_utc.as_deref()),
        ("c2", None)
    );
    for (body, needles) in [
        ("file,trial\nx.csv,t\n", vec!["chair", "missing"]),
        (
            "file,trial,chair,notes\nx.csv,t,c,hi\n",
            vec!["notes", "unknown column"],
        ),
        (
            "file,trial,chair\nx.csv,t,c\ny.csv,bad/name,c\n",
            vec!["row 2", "trial", "bad/name"],
        ),
        (
            "file,trial,chair,start_utc\nx.csv,t,c,yesterday\n",
            vec!["row 1", "start_utc", "yesterday"],
        ),
        ("file,trial,chair\n,t,c\n", vec!["row 1", "file"]),
    ] {
        std::fs::write(&m, body).unwrap();
        let e = read_manifest(&m, ok).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let e = e.to_string();
        assert!(e.contains("m.csv"), "{e}");
        for n in needles {
            assert!(e.contains(n), "{n:?} in {e}");
        }
    }
    // Selecting files: those listed, in the order given; an unlisted one is refused.
    std::fs::write(&m, "file,trial,chair\na.csv,t,1\nb.csv,t,2\n").unwrap();
    let rows = read_manifest(&m, ok).unwrap();
    let sel = from_manifest(rows.clone(), &m, Some(vec![d.path().join("b.csv")])).unwrap();
    assert_eq!(sel.len(), 1);
    assert_eq!(sel[0].id.chair, "2");
    let e = from_manifest(rows, &m, Some(vec![d.path().join("c.csv")])).unwrap_err();
    assert!(e.to_string().contains("not listed"), "{e}");
}

#[test]
fn settings_hash_changes_with_what_decides_the_outputs() {
    let p = PipelineFile::from_toml_str("[source]\nkind = \"live\"\n", "t").unwrap();
    let h = |p: &PipelineFile, start: Option<&str>, params: &str| {
        RunSettings::of(p, start).text_and_hash(params).unwrap().1
    };
    let base = h(&p, None, "k = 1");
    assert_eq!(base, h(&p, None, "k = 1"), "deterministic");
    assert!(base.starts_with("blake3:"));
    assert_ne!(base, h(&p, None, "k = 2"));
    assert_ne!(base, h(&p, Some("2026-03-01"), "k = 1"));
    let mut q = p.clone();
    q.solver.window_s = 0.5;
    assert_ne!(base, h(&q, None, "k = 1"));
    let mut q = p.clone();
    q.alarms.strain_warning = 0.2;
    assert_ne!(base, h(&q, None, "k = 1"));
    // Output choices are not settings: they are compared per table.
    let mut q = p.clone();
    q.sinks.parquet_response_hz = Some(100.0);
    assert_eq!(base, h(&q, None, "k = 1"));
}
