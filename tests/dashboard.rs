//! The default run's dashboard: the bundled route raises the alarms the product is about,
//! and the `.rrd` it writes carries an activated layout naming every view of the chair, with
//! the running exposure as one row per window.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::io::BufReader;

use common::*;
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
