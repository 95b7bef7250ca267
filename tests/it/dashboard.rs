//! The default run's dashboard: the bundled route raises the alarms the product is about,
//! and the `.rrd` it writes carries an activated layout naming every view of the chair, with
//! the running exposure as one row per window.

use std::collections::BTreeMap;
use std::io::BufReader;

use crate::common::*;
use rerun::external::re_log_types::{LogMsg, StoreKind};
use rerun::external::re_sdk_types::blueprint::archetypes::{ContainerBlueprint, ViewBlueprint};
use rerun::log::Chunk;

/// Recording chunks by entity path, and the chunks of the blueprint activated last.
fn decode(path: &std::path::Path) -> (BTreeMap<String, Vec<Chunk>>, Vec<Chunk>) {
    let reader = BufReader::new(std::fs::File::open(path).unwrap());
    let mut data: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    let mut blueprints: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    let mut active = None;
    for msg in re_log_encoding::DecoderApp::decode_eager(reader).unwrap() {
        match msg.unwrap() {
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
                if store.kind() == StoreKind::Blueprint {
                    blueprints
                        .entry(format!("{store:?}"))
                        .or_default()
                        .push(chunk);
                } else {
                    data.entry(chunk.entity_path().to_string())
                        .or_default()
                        .push(chunk);
                }
            }
            LogMsg::BlueprintActivationCommand(cmd) => {
                assert!(cmd.make_active && cmd.make_default);
                active = Some(format!("{:?}", cmd.blueprint_id));
            }
            LogMsg::SetStoreInfo(_) => {}
        }
    }
    let active = active.expect("the recording activates a blueprint");
    (data, blueprints.remove(&active).unwrap())
}

fn strings(chunks: &[Chunk], component: rerun::ComponentIdentifier) -> Vec<String> {
    chunks
        .iter()
        .flat_map(|c| {
            c.iter_slices::<String>(component)
                .flat_map(|s| s.into_iter().map(|x| x.to_string()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Temporal rows of an entity.
fn rows(data: &BTreeMap<String, Vec<Chunk>>, path: &str) -> usize {
    data.get(path)
        .unwrap_or_else(|| panic!("no entity {path}"))
        .iter()
        .filter(|c| !c.is_static())
        .map(Chunk::num_rows)
        .sum()
}

#[test]
fn the_default_run_tells_the_story_on_an_activated_dashboard() {
    let dir = tmp();
    let o = run(&["run"], dir.path());
    assert!(o.status.success(), "wheelvib run failed: {}", stderr(&o));
    let out = dir.path().join("out");

    // The route's threshold, pavement and curb raise strain and exposure alarms.
    let alarms = read_table(&out.join("parquet"), "alarms", "demo", "0", None);
    let kinds: Vec<String> = alarms
        .column("kind")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap().to_string())
        .collect();
    let levels: Vec<String> = alarms
        .column("level")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap().to_string())
        .collect();
    let has = |k: &str, l: &str| kinds.iter().zip(&levels).any(|(a, b)| a == k && b == l);
    assert!(has("strain", "warning"), "{kinds:?} {levels:?}");
    assert!(has("vdv", "warning") && has("vdv", "critical"), "{kinds:?}");
    assert!(has("a8", "warning") && has("a8", "critical"), "{kinds:?}");

    let (data, bp) = decode(&out.join("wheelvib.rrd"));
    let containers = strings(&bp, ContainerBlueprint::descriptor_display_name().component);
    assert!(
        containers.contains(&"demo/0 overview".to_string()),
        "{containers:?}"
    );
    assert!(containers.contains(&"demo/0 specialist".to_string()));
    let views = strings(&bp, ViewBlueprint::descriptor_display_name().component);
    for title in [
        "Side view: motion vs road ×10 (max 0.15 m), links by load",
        "Abdomen–pelvis strain (1 = 100 %) · warning ±0.1, critical ±0.42",
        "Occupant: head, torso, pelvis, seat",
        "Chair: frame, front and rear tire",
        "Body links · relative displacement",
        "Running r.m.s. a_w",
        "Running VDV (m/s^1.75) · EU action 9.1, limit 21",
        "Projected A(8) over 8 h (m/s²) · EU action 0.5, limit 1.15",
        "Alarm log",
        "Model and source",
    ] {
        assert!(
            views.iter().any(|v| v.starts_with(title)),
            "no view {title:?}: {views:#?}"
        );
    }

    // The running exposure: one row per window (the windows table has a row per window).
    let windows = read_table(&out.join("parquet"), "windows", "demo", "0", None).height();
    assert_eq!(windows, 21, "20 s in 1 s windows, plus the last sample's");
    for q in [
        "running_rms_m_s2",
        "vdv_m_s1_75",
        "a8_projected_m_s2",
        "aw_m_s2",
        "mtvv_m_s2",
        "crest_factor",
        "a8_m_s2",
    ] {
        assert_eq!(
            rows(&data, &format!("/demo/0/exposure/{q}")),
            windows,
            "{q}"
        );
    }
    // Every alarm is in the dashboard's log.
    assert_eq!(rows(&data, "/demo/0/alarms"), alarms.height());
}

/// The Rerun CLI 0.36 (`pip install rerun-sdk==0.36.3`), when it is on PATH. Without it the
/// caller is skipped, and says so; with `WHEELVIB_REQUIRE_PYTHON=1` (set by `.ci/run`, which
/// installs it) its absence is a failure.
fn rerun_cli() -> Option<std::path::PathBuf> {
    let ok = std::process::Command::new("rerun")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains(" 0.36."));
    if ok {
        return Some("rerun".into());
    }
    assert!(
        std::env::var_os("WHEELVIB_REQUIRE_PYTHON").is_none_or(|v| v != "1"),
        "WHEELVIB_REQUIRE_PYTHON=1 but the Rerun CLI 0.36 is not on PATH (pip install rerun-sdk==0.36.3)"
    );
    eprintln!("SKIPPED: the Rerun CLI 0.36 is not on PATH (pip install rerun-sdk==0.36.3)");
    None
}

#[test]
fn rerun_rrd_verify_accepts_the_default_runs_recording() {
    let Some(rerun) = rerun_cli() else { return };
    let dir = tmp();
    let o = run(&["run"], dir.path());
    assert!(o.status.success(), "wheelvib run failed: {}", stderr(&o));
    let v = std::process::Command::new(rerun)
        .args(["rrd", "verify"])
        .arg(dir.path().join("out/wheelvib.rrd"))
        .output()
        .unwrap();
    assert!(
        v.status.success(),
        "rerun rrd verify: {}{}",
        String::from_utf8_lossy(&v.stdout),
        String::from_utf8_lossy(&v.stderr)
    );
}

/// Two runs into one live viewer (here the real Rerun CLI saving what it receives): each
/// recording comes with its own blueprint and activates it, so the viewer shows the current
/// stream's panels, not the previous run's.
#[test]
fn two_runs_into_one_viewer_each_activate_their_own_layout() {
    use std::io::BufRead;
    let Some(rerun) = rerun_cli() else { return };
    let dir = tmp();
    let port = free_port();
    let saved = dir.path().join("viewer.rrd");
    let mut command = std::process::Command::new(rerun);
    command
        .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
        .arg(&saved)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .env("RERUN_TELEMETRY_ENABLED", "false")
        // Its "Listening" line, awaited below, is an info log: a RUST_LOG set for wheelvib's
        // own debugging (docs: WHEELVIB_TEST_LOGS) would filter it out.
        .env_remove("RUST_LOG");
    // The viewer is stopped with SIGINT below. A test started from a background shell (or
    // under `nohup`, or by a CI runner that does so) inherits SIGINT as ignored, and so would
    // the viewer: give it the default disposition whatever this process has.
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: between fork and exec the closure only calls signal(2), which is
        // async-signal-safe, and touches no memory of the parent.
        #[allow(unsafe_code)]
        unsafe {
            command.pre_exec(|| {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                Ok(())
            });
        }
    }
    let mut viewer = command.spawn().unwrap();
    // Ready once it says it listens.
    let mut lines = BufReader::new(viewer.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    loop {
        let line = lines
            .next()
            .unwrap_or_else(|| panic!("rerun exited before listening: {seen:#?}"))
            .unwrap();
        if line.contains("Listening for gRPC connections") {
            break;
        }
        seen.push(line);
    }
    let drain = std::thread::spawn(move || lines.count());
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let default = std::fs::read_to_string(repo().join("pipelines/replay.toml")).unwrap();
    let route = dataset("route_threshold_pavement_curb.csv");
    for (trial, chair) in [("demo", "0"), ("second", "1")] {
        let file = dir.path().join(format!("{trial}.toml"));
        let text = default
            .replace(
                "\"../datasets/route_threshold_pavement_curb.csv\"",
                &format!("{:?}", route.to_str().unwrap()),
            )
            .replace("trial = \"demo\"", &format!("trial = \"{trial}\""))
            .replace("chair = \"0\"", &format!("chair = \"{chair}\""));
        std::fs::write(&file, text).unwrap();
        let o = run(
            &["run", file.to_str().unwrap(), "--rerun-connect", &url],
            dir.path(),
        );
        assert!(o.status.success(), "run {trial}/{chair}: {}", stderr(&o));
    }
    // SIGINT: the CLI finishes the file it saves.
    std::process::Command::new("kill")
        .args(["-INT", &viewer.id().to_string()])
        .status()
        .unwrap();
    assert!(wait_bounded(&mut viewer, PROCESS_LIMIT).is_some());
    drain.join().unwrap();

    let reader = BufReader::new(std::fs::File::open(&saved).unwrap());
    let mut blueprints: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    let mut activations = Vec::new();
    for msg in re_log_encoding::DecoderApp::decode_eager(reader).unwrap() {
        match msg.unwrap() {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == StoreKind::Blueprint => {
                blueprints
                    .entry(format!("{store:?}"))
                    .or_default()
                    .push(Chunk::from_arrow_msg(&arrow).unwrap());
            }
            LogMsg::BlueprintActivationCommand(cmd) => {
                assert!(cmd.make_active && cmd.make_default, "{cmd:?}");
                activations.push(format!("{:?}", cmd.blueprint_id));
            }
            _ => {}
        }
    }
    assert_eq!(
        activations.len(),
        2,
        "one activation per run: {activations:?}"
    );
    assert_ne!(activations[0], activations[1], "each run its own blueprint");
    let tabs = |id: &str| {
        strings(
            &blueprints[id],
            ContainerBlueprint::descriptor_display_name().component,
        )
    };
    let (first, last) = (tabs(&activations[0]), tabs(&activations[1]));
    assert!(first.contains(&"demo/0 overview".to_string()), "{first:?}");
    assert!(last.contains(&"second/1 overview".to_string()), "{last:?}");
    assert!(
        !last.iter().any(|t| t.starts_with("demo/0")),
        "the second run's layout shows only its stream: {last:?}"
    );
}
