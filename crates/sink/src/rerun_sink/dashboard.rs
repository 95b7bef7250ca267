//! The dashboard: which entities each stream logs, how they are grouped and coloured, and
//! the default layout (a blueprint) that shows them.

use rerun::Color;
use rerun::blueprint::components::Corner2D;
use wheelvib_exposure::AlarmConfig;
use wheelvib_exposure::shock::SD_GUIDANCE_MPA;

use super::blueprint::{Node, View, ViewKind};
use super::side_view;

/// Masses plotted together as "the occupant" on the overview.
pub(crate) const OCCUPANT: [&str; 4] = ["head", "torso", "pelvis", "seat"];
/// Masses of the chair.
pub(crate) const CHAIR: [&str; 3] = ["suspension", "front_tire", "rear_tire"];

/// Which acceleration (and displacement, velocity) group a mass belongs to: `occupant`
/// (head, torso, pelvis, seat), `trunk` (the other body masses) or `chair` (frame and
/// tyres). Masses of another model are `other`.
pub(crate) fn mass_group(mass: &str) -> &'static str {
    if OCCUPANT.contains(&mass) {
        "occupant"
    } else if CHAIR.contains(&mass) {
        "chair"
    } else if ["back", "thorax", "diaphragm", "abdomen"].contains(&mass) {
        "trunk"
    } else {
        "other"
    }
}

/// The groups in plotting order.
pub(crate) const MASS_GROUPS: [&str; 4] = ["occupant", "trunk", "chair", "other"];

/// `body` for links inside the occupant (down to pelvis–seat), `chair` for links that
/// touch the frame, a tyre or the road.
pub(crate) fn link_group(link: &str) -> &'static str {
    let chairish = CHAIR.iter().any(|m| link.contains(m)) || link.ends_with("_road");
    if chairish { "chair" } else { "body" }
}

/// One colour per mass, the same in every plot (distinct within each group).
pub(crate) fn mass_color(mass: &str, i: usize) -> Color {
    let (r, g, b) = match mass {
        "head" => (230, 60, 60),
        "torso" => (70, 140, 230),
        "pelvis" => (70, 200, 90),
        "seat" => (190, 110, 230),
        "back" => (255, 150, 40),
        "thorax" => (180, 120, 70),
        "diaphragm" => (250, 130, 200),
        "abdomen" => (0, 200, 200),
        "suspension" => (240, 210, 40),
        "front_tire" => (170, 170, 170),
        "rear_tire" => (90, 170, 255),
        _ => return palette(i),
    };
    Color::from_rgb(r, g, b)
}

/// A categorical palette (links, chairs).
pub(crate) fn palette(k: usize) -> Color {
    const P: [(u8, u8, u8); 12] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (188, 189, 34),
        (23, 190, 207),
        (250, 250, 250),
        (255, 187, 120),
        (152, 223, 138),
    ];
    let (r, g, b) = P[k % P.len()];
    Color::from_rgb(r, g, b)
}

/// Colour of warning / action level lines.
pub(crate) fn warning_color() -> Color {
    Color::from_rgb(255, 165, 0)
}
/// Colour of critical / limit level lines.
pub(crate) fn critical_color() -> Color {
    Color::from_rgb(255, 40, 40)
}

/// Running-exposure quantities: entity name, series suffix, shown on the overview.
pub(crate) const EXPOSURE: [&str; 9] = [
    "running_rms_m_s2",
    "vdv_m_s1_75",
    "a8_projected_m_s2",
    "aw_m_s2",
    "mtvv_m_s2",
    "crest_factor",
    "a8_m_s2",
    "av_m_s2",
    "dz_m_s2",
];

/// Entity paths of one stream.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Paths {
    /// `/<trial>/<chair>`
    pub base: String,
    /// `<trial>/<chair>` for titles.
    pub label: String,
    /// The drive mass of an acceleration-driven stream (`wheelvib.drive`), `None` for a
    /// road-driven one.
    pub drive: Option<String>,
    /// The stream carries GPS (a map view of its route).
    pub gps: bool,
    /// The stream has measured channels or a drive (the per-window comparison view).
    pub measured: bool,
    /// The stream has segments (their bands and per-label bars).
    pub segments: bool,
}

impl Paths {
    pub fn new(trial: &str, chair: &str) -> Self {
        Self {
            base: format!("/{trial}/{chair}"),
            label: format!("{trial}/{chair}"),
            drive: None,
            gps: false,
            measured: false,
            segments: false,
        }
    }

    /// The same stream, driven at `drive` (a mass) unless it is `road`.
    pub fn driven(mut self, drive: Option<&str>) -> Self {
        self.drive = drive.filter(|d| *d != "road").map(str::to_string);
        self
    }
    pub fn at(&self, rest: &str) -> String {
        format!("{}/{rest}", self.base)
    }
    /// Everything below `rest` (the entity itself included).
    fn tree(&self, rest: &str) -> String {
        format!("{}/{rest}/**", self.base)
    }
}

/// Titles and level values shown in the layout.
pub(crate) struct Labels<'a> {
    pub alarms: &'a AlarmConfig,
    pub disp_scale: f64,
    pub side_view: bool,
}

fn ts(name: String, legend: Option<Corner2D>, contents: Vec<String>) -> Node {
    Node::time_series(name, legend, contents)
}

/// The overview of one stream: what a reviewer reads in five seconds.
fn overview(p: &Paths, l: &Labels<'_>) -> Node {
    let a = l.alarms;
    let side = Node::View(View {
        name: format!(
            "Side view: motion vs road ×{} (max {} m), links by load",
            l.disp_scale,
            side_view::OFFSET_CAP_M
        ),
        kind: ViewKind::Spatial2D {
            x_range: side_view::X_RANGE,
            y_range: [-side_view::Y_RANGE_UP[1], -side_view::Y_RANGE_UP[0]],
        },
        contents: vec![p.tree("side_view")],
    });
    let strain = ts(
        format!(
            "Abdomen–pelvis strain (1 = 100 %) · warning ±{}, critical ±{}",
            a.strain_warning, a.strain_critical
        ),
        Some(Corner2D::RightBottom),
        vec![p.at("strain"), p.at("levels/strain")],
    );
    let alarms = Node::View(View {
        name: "Alarm log (strain, seat VDV, projected A(8))".into(),
        kind: ViewKind::TextLog {
            entity_column: false,
        },
        contents: vec![p.at("alarms")],
    });
    let model = Node::View(View {
        name: "Model and source".into(),
        kind: ViewKind::TextDocument,
        contents: vec![p.at("model")],
    });
    let occupant = ts(
        "Occupant: head, torso, pelvis, seat · absolute acceleration (m/s²)".into(),
        Some(Corner2D::RightTop),
        vec![p.tree("body/acc_m_s2/occupant")],
    );
    // A driven run solves nothing below its drive: its place shows the drive and the
    // measured channels per window, beside the model's.
    let chair = match &p.drive {
        None => ts(
            "Chair: frame, front and rear tire · absolute acceleration (m/s²)".into(),
            Some(Corner2D::RightTop),
            vec![p.tree("body/acc_m_s2/chair")],
        ),
        Some(m) => ts(
            format!(
                "Per window: r.m.s. (thin) and peak |a| of the {m} (the drive) and each measured \
                 channel beside the model's (m/s²)"
            ),
            Some(Corner2D::RightTop),
            vec![p.tree("windows/rms_m_s2"), p.tree("windows/peak_m_s2")],
        ),
    };
    let links = ts(
        "Body links · relative displacement, upper minus lower mass (m)".into(),
        Some(Corner2D::RightTop),
        vec![p.at("links/rel_m/body")],
    );
    let rms = ts(
        "Running r.m.s. a_w, τ = 1 s, Wk (m/s²) · seat, head, pelvis".into(),
        Some(Corner2D::LeftTop),
        vec![p.at("exposure/running_rms_m_s2")],
    );
    let vdv = ts(
        format!(
            "Running VDV (m/s^1.75) · EU action {}, limit {}",
            a.vdv_action_m_s1_75, a.vdv_limit_m_s1_75
        ),
        Some(Corner2D::LeftTop),
        vec![p.at("exposure/vdv_m_s1_75"), p.at("levels/vdv_m_s1_75")],
    );
    let a8_h = a.daily_exposure_s / 3600.0;
    let a8 = ts(
        format!(
            "Projected A(8) over {a8_h} h (m/s²) · EU action {}, limit {}",
            a.a8_action_m_s2, a.a8_limit_m_s2
        ),
        Some(Corner2D::LeftTop),
        vec![p.at("exposure/a8_projected_m_s2"), p.at("levels/a8_m_s2")],
    );
    let top = if l.side_view {
        Node::horizontal(
            &[1.1, 1.5, 1.0],
            vec![
                side,
                strain,
                Node::vertical(&[2.0, 1.0], vec![alarms, model]),
            ],
        )
    } else {
        Node::horizontal(
            &[1.5, 1.0],
            vec![strain, Node::vertical(&[2.0, 1.0], vec![alarms, model])],
        )
    };
    let av = ts(
        "Vector sum a_v so far, √Σ k²·a_w² over the axes measured (m/s²)".into(),
        Some(Corner2D::LeftTop),
        vec![p.at("exposure/av_m_s2")],
    );
    let dz = ts(
        format!(
            "ISO 2631-5 spinal dose Dz so far (m/s²) · seat · lines: Dz at which {a8_h} h a day \
             reaches Sd {} / {} MPa",
            SD_GUIDANCE_MPA[0], SD_GUIDANCE_MPA[1]
        ),
        Some(Corner2D::LeftTop),
        vec![p.at("exposure/dz_m_s2"), p.at("levels/dz_m_s2")],
    );
    let mut rows = vec![
        top,
        Node::horizontal(&[], vec![occupant, chair, links]),
        Node::horizontal(&[], vec![rms, vdv, a8, av, dz]),
    ];
    let mut shares = vec![1.6, 1.0, 1.0];
    if p.segments || p.gps {
        let mut field = Vec::new();
        if p.segments {
            field.push(ts(
                "Segments on the time axis · one band per label (seat)".into(),
                Some(Corner2D::LeftTop),
                vec![p.tree("segments/spans")],
            ));
            field.push(bars(
                "a_w per segment label, seat (m/s²) · segments combined by energy".into(),
                vec![p.tree("segments/aw_m_s2")],
            ));
            field.push(bars(
                "VDV per segment label, seat (m/s^1.75) · (Σ VDV⁴)^¼".into(),
                vec![p.tree("segments/vdv_m_s1_75")],
            ));
        }
        if p.gps {
            field.push(Node::View(View {
                name:
                    "Route · coloured by the seat's running r.m.s. (blue low, red high), alarms red"
                        .into(),
                kind: ViewKind::Map,
                contents: vec![p.tree("route")],
            }));
        }
        rows.push(Node::horizontal(&[], field));
        shares.push(1.2);
    }
    Node::vertical(&shares, rows)
}

/// The specialist tab: every mass and link, velocities, window peaks, every metric.
fn specialist(p: &Paths) -> Node {
    let v = |name: &str, contents: Vec<String>| ts(name.into(), Some(Corner2D::RightTop), contents);
    Node::vertical(
        &[],
        vec![
            Node::horizontal(
                &[],
                vec![
                    v(
                        "Road height under the front and rear tires (m)",
                        vec![p.at("road")],
                    ),
                    v(
                        "Every mass · displacement from rest (m)",
                        vec![p.tree("body/disp_m")],
                    ),
                    v("Every mass · velocity (m/s)", vec![p.tree("body/vel_m_s")]),
                    v(
                        "Every mass · absolute acceleration (m/s²)",
                        vec![p.tree("body/acc_m_s2")],
                    ),
                ],
            ),
            Node::horizontal(
                &[],
                vec![
                    v(
                        "Every link · relative displacement (m)",
                        vec![p.tree("links/rel_m")],
                    ),
                    v(
                        "Every link · peak |relative displacement| per window (m)",
                        vec![p.at("windows/peak_rel_m")],
                    ),
                    v(
                        "Abdomen–pelvis · peak |strain| per window (1 = 100 %)",
                        vec![p.at("windows/peak_strain"), p.at("levels/peak_strain")],
                    ),
                ],
            ),
            Node::horizontal(
                &[],
                vec![
                    v("a_w so far, Wk (m/s²)", vec![p.at("exposure/aw_m_s2")]),
                    v(
                        "MTVV so far, τ = 1 s (m/s²)",
                        vec![p.at("exposure/mtvv_m_s2")],
                    ),
                    v(
                        "Crest factor so far (peak / a_w)",
                        vec![p.at("exposure/crest_factor")],
                    ),
                    v(
                        "Partial daily exposure A(8) of this record, on the Directive's basis max k·a_w (m/s²)",
                        vec![p.at("exposure/a8_m_s2")],
                    ),
                ],
            ),
            Node::horizontal(
                &[],
                vec![
                    bars(
                        "1/3-octave band r.m.s. of the window at the cursor (m/s²) · x = log10(f / Hz): 0 is 1 Hz, 1 is 10 Hz"
                            .into(),
                        vec![p.tree("spectra/window")],
                    ),
                    bars(
                        "1/3-octave band r.m.s. of the whole record (m/s²) · x = log10(f / Hz)"
                            .into(),
                        vec![p.tree("spectra/record")],
                    ),
                ],
            ),
        ],
    )
}

/// A bar-chart view.
fn bars(name: String, contents: Vec<String>) -> Node {
    Node::View(View {
        name,
        kind: ViewKind::BarChart,
        contents,
    })
}

/// The fleet tab (several streams): every chair's peak strain per window and every alarm.
fn fleet(streams: &[Paths], a: &AlarmConfig) -> Node {
    let mut strain: Vec<String> = streams
        .iter()
        .map(|p| p.at("windows/peak_strain"))
        .collect();
    if let Some(first) = streams.first() {
        strain.push(first.at("levels/peak_strain"));
    }
    Node::horizontal(
        &[1.6, 1.0],
        vec![
            ts(
                format!(
                    "Every chair · peak |abdomen–pelvis strain| per window · warning {}, critical {}",
                    a.strain_warning, a.strain_critical
                ),
                Some(Corner2D::LeftTop),
                strain,
            ),
            Node::View(View {
                name: "Every chair · alarm log".into(),
                kind: ViewKind::TextLog {
                    entity_column: true,
                },
                contents: streams.iter().map(|p| p.at("alarms")).collect(),
            }),
        ],
    )
}

/// The whole layout. One stream: its overview and specialist tabs. Several: an "every
/// chair" tab, then a tab per stream holding its overview and specialist tabs.
pub(crate) fn layout(streams: &[Paths], l: &Labels<'_>) -> Node {
    let chair = |p: &Paths, prefix: &str| {
        vec![
            overview(p, l).named(format!("{prefix}overview")),
            specialist(p).named(format!("{prefix}specialist")),
        ]
    };
    match streams {
        [one] => Node::tabs(None, chair(one, &format!("{} ", one.label))),
        _ => {
            let mut tabs =
                vec![fleet(streams, l.alarms).named(format!("Every chair ({})", streams.len()))];
            for p in streams {
                tabs.push(Node::tabs(Some(p.label.clone()), chair(p, "")));
            }
            Node::tabs(None, tabs)
        }
    }
}
