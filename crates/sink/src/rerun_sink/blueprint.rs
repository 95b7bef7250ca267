//! A small declarative layout (containers and views) and its encoding as a Rerun blueprint.
//!
//! The SDK's own builder (`rerun::blueprint::Blueprint`) logs the blueprint archetypes
//! (`ContainerBlueprint`, `ViewBlueprint`, `ViewContents`, `ViewportBlueprint`, panels) into a
//! blueprint store and sends it with an activation command. In 0.36 its Rust views cannot
//! carry view properties (legend placement, a fixed y range, the 2D view's visible bounds),
//! which this dashboard needs, so this module logs the same archetypes itself, plus those
//! properties, and sends them the same way (`RecordingStream::send_blueprint`).

use rerun::blueprint::components::{
    ActiveTab, AutoLayout, AutoViews, ColumnShare, ContainerKind, Corner2D, IncludedContent,
    PanelState, PlayState, QueryExpression, RootContainer, RowShare, TextLogColumn, TimelineName,
    ViewClass,
};
use rerun::blueprint::datatypes::{self, TextLogColumnKind};
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg, RecordingId};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, PanelBlueprint, PlotLegend, ScalarAxis, TextLogColumns, TimeAxis,
    TimePanelBlueprint, ViewBlueprint, ViewContents, ViewportBlueprint, VisualBounds2D,
};
use rerun::external::re_sdk_types::components::{Name, Visible};
use rerun::external::re_sdk_types::datatypes::{Bool, Float32, Range2D, Uuid};
use rerun::{RecordingStream, RecordingStreamBuilder, RecordingStreamResult};

/// What a view shows.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum ViewKind {
    /// Scalars over time.
    TimeSeries {
        /// Where the legend sits (`None`: hidden).
        legend: Option<Corner2D>,
        /// A fixed y range (`None`: fitted to the data).
        y_range: Option<[f64; 2]>,
    },
    /// A 2D scene framed on `x_range` × `y_range` (drawing units).
    Spatial2D {
        /// Visible x range.
        x_range: [f64; 2],
        /// Visible y range (Rerun's 2D y axis points down).
        y_range: [f64; 2],
    },
    /// A text log (`entity_column`: show which entity logged each line).
    TextLog {
        /// Show the entity path column.
        entity_column: bool,
    },
    /// A markdown document.
    TextDocument,
    /// Bar charts (`BarChart` entities).
    BarChart,
    /// A map (`GeoPoints`, `GeoLineStrings`; tiles need network, the data does not).
    Map,
}

/// One view: its title, kind and the entities it shows.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct View {
    /// Title shown in the view's tab.
    pub name: String,
    /// What it shows.
    pub kind: ViewKind,
    /// Entity paths shown (each an exact path, or ending in `/**` for a subtree).
    pub contents: Vec<String>,
}

/// A container or a view.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Node {
    /// Children side by side, stacked, or as tabs.
    Container {
        /// How the children are arranged.
        kind: ContainerKind,
        /// Title (shown on a tab).
        name: Option<String>,
        /// Relative sizes of the children (columns of a horizontal container, rows of a
        /// vertical one); empty = equal.
        shares: Vec<f32>,
        /// The children.
        children: Vec<Node>,
    },
    /// A view.
    View(View),
}

impl Node {
    /// Children left to right.
    pub fn horizontal(shares: &[f32], children: Vec<Node>) -> Self {
        Self::container(ContainerKind::Horizontal, None, shares, children)
    }
    /// Children top to bottom.
    pub fn vertical(shares: &[f32], children: Vec<Node>) -> Self {
        Self::container(ContainerKind::Vertical, None, shares, children)
    }
    /// Children as tabs, the first one active.
    pub fn tabs(name: Option<String>, children: Vec<Node>) -> Self {
        Self::container(ContainerKind::Tabs, name, &[], children)
    }
    fn container(kind: ContainerKind, name: Option<String>, shares: &[f32], c: Vec<Node>) -> Self {
        Self::Container {
            kind,
            name,
            shares: shares.to_vec(),
            children: c,
        }
    }
    /// A time series view.
    pub fn time_series(name: String, legend: Option<Corner2D>, contents: Vec<String>) -> Self {
        Self::View(View {
            name,
            kind: ViewKind::TimeSeries {
                legend,
                y_range: None,
            },
            contents,
        })
    }
    /// The same container with a title (a view keeps its own).
    pub fn named(self, title: String) -> Self {
        match self {
            Node::Container {
                kind,
                shares,
                children,
                ..
            } => Node::Container {
                kind,
                name: Some(title),
                shares,
                children,
            },
            view => view,
        }
    }
}

/// Deterministic blueprint ids: a per-blueprint prefix and a counter.
struct Ids {
    prefix: [u8; 8],
    next: u64,
}

impl Ids {
    fn next(&mut self) -> Uuid {
        let mut bytes = [0u8; 16];
        bytes[..8].copy_from_slice(&self.prefix);
        bytes[8..].copy_from_slice(&self.next.to_be_bytes());
        self.next += 1;
        Uuid { bytes }
    }
}

fn uuid_text(u: &Uuid) -> String {
    let h: String = u.bytes.iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &h[..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..]
    )
}

/// Logs `node` (children first) and returns its blueprint entity path and id.
fn log_node(
    rec: &RecordingStream,
    ids: &mut Ids,
    node: &Node,
) -> RecordingStreamResult<(String, Uuid)> {
    let id = ids.next();
    match node {
        Node::Container {
            kind,
            name,
            shares,
            children,
        } => {
            let mut paths = Vec::with_capacity(children.len());
            for c in children {
                paths.push(log_node(rec, ids, c)?.0);
            }
            let path = format!("container/{}", uuid_text(&id));
            let mut arch = ContainerBlueprint::new(*kind)
                .with_visible(Visible(Bool(true)))
                .with_contents(paths.iter().map(|p| IncludedContent(p.as_str().into())));
            if let Some(n) = name {
                arch = arch.with_display_name(Name(n.as_str().into()));
            }
            if !shares.is_empty() {
                arch = match kind {
                    ContainerKind::Horizontal => {
                        arch.with_col_shares(shares.iter().map(|&s| ColumnShare(Float32(s))))
                    }
                    ContainerKind::Vertical => {
                        arch.with_row_shares(shares.iter().map(|&s| RowShare(Float32(s))))
                    }
                    _ => arch,
                };
            }
            if *kind == ContainerKind::Tabs
                && let Some(first) = paths.first()
            {
                arch = arch.with_active_tab(ActiveTab(first.as_str().into()));
            }
            rec.log(path.as_str(), &arch)?;
            Ok((path, id))
        }
        Node::View(v) => {
            let path = format!("view/{}", uuid_text(&id));
            rec.log(
                format!("{path}/ViewContents"),
                &ViewContents::new(
                    v.contents
                        .iter()
                        .map(|q| QueryExpression(q.as_str().into())),
                ),
            )?;
            let class = match v.kind {
                ViewKind::TimeSeries { .. } => "TimeSeries",
                ViewKind::Spatial2D { .. } => "2D",
                ViewKind::TextLog { .. } => "TextLog",
                ViewKind::TextDocument => "TextDocument",
                ViewKind::BarChart => "BarChart",
                ViewKind::Map => "Map",
            };
            rec.log(
                path.as_str(),
                &ViewBlueprint::new(ViewClass(class.into()))
                    .with_display_name(Name(v.name.as_str().into()))
                    .with_space_origin("/")
                    .with_visible(Visible(Bool(true))),
            )?;
            match v.kind {
                ViewKind::TimeSeries { legend, y_range } => {
                    let l = match legend {
                        Some(corner) => PlotLegend::new()
                            .with_corner(corner)
                            .with_visible(Visible(Bool(true))),
                        None => PlotLegend::new().with_visible(Visible(Bool(false))),
                    };
                    rec.log(format!("{path}/PlotLegend"), &l)?;
                    // The whole record on the x axis, whenever its data was logged (the
                    // segments' bands arrive once each segment has ended).
                    rec.log(
                        format!("{path}/TimeAxis"),
                        &TimeAxis::new().with_view_range(rerun::blueprint::components::TimeRange(
                            rerun::external::re_types_core::datatypes::TimeRange::EVERYTHING,
                        )),
                    )?;
                    if let Some(r) = y_range {
                        rec.log(
                            format!("{path}/ScalarAxis"),
                            &ScalarAxis::new().with_range(r),
                        )?;
                    }
                }
                ViewKind::Spatial2D { x_range, y_range } => {
                    rec.log(
                        format!("{path}/VisualBounds2D"),
                        &VisualBounds2D::new(Range2D {
                            x_range: x_range.into(),
                            y_range: y_range.into(),
                        }),
                    )?;
                }
                ViewKind::TextLog { entity_column } => {
                    let col = |kind, visible: bool| {
                        TextLogColumn(datatypes::TextLogColumn {
                            visible: Bool(visible),
                            kind,
                        })
                    };
                    rec.log(
                        format!("{path}/TextLogColumns"),
                        &TextLogColumns::new().with_text_log_columns([
                            col(TextLogColumnKind::EntityPath, entity_column),
                            col(TextLogColumnKind::LogLevel, true),
                            col(TextLogColumnKind::Body, true),
                        ]),
                    )?;
                }
                ViewKind::TextDocument | ViewKind::BarChart | ViewKind::Map => {}
            }
            Ok((path, id))
        }
    }
}

/// Encodes `root` as a blueprint for `app_id`: automatic views and layout off, the side
/// panels collapsed, the time panel following the newest data on `timeline`. Returns the
/// messages and the blueprint's store id (`None` if nothing was logged).
pub(crate) fn encode(
    app_id: &'static str,
    root: &Node,
    timeline: &str,
) -> RecordingStreamResult<Option<(Vec<LogMsg>, rerun::StoreId)>> {
    let bp_id = RecordingId::random();
    let (rec, storage) = RecordingStreamBuilder::new(app_id)
        .recording_id(bp_id.clone())
        .blueprint()
        .memory()?;
    rec.set_time_sequence("blueprint", 0);
    let mut prefix = [0u8; 8];
    for (i, b) in bp_id.to_string().bytes().enumerate() {
        prefix[i % 8] = prefix[i % 8].rotate_left(3) ^ b;
    }
    let mut ids = Ids { prefix, next: 0 };
    // The viewport's root must be a container.
    let wrapped;
    let root = match root {
        Node::Container { .. } => root,
        Node::View(_) => {
            wrapped = Node::tabs(None, vec![root.clone()]);
            &wrapped
        }
    };
    let (_, root_id) = log_node(&rec, &mut ids, root)?;
    rec.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(root_id))
            .with_auto_layout(AutoLayout(Bool(false)))
            .with_auto_views(AutoViews(Bool(false))),
    )?;
    rec.log(
        "blueprint_panel",
        &PanelBlueprint::new().with_state(PanelState::Collapsed),
    )?;
    rec.log(
        "selection_panel",
        &PanelBlueprint::new().with_state(PanelState::Collapsed),
    )?;
    rec.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(TimelineName(timeline.into()))
            .with_play_state(PlayState::Following),
    )?;
    // `take` flushes the blueprint stream first.
    let msgs = storage.take();
    Ok(msgs
        .first()
        .map(|m| m.store_id().clone())
        .map(|id| (msgs, id)))
}

/// Sends `root` to `rec` as its blueprint, activated now and made the application's default,
/// so the viewer shows this run's layout rather than one it kept from an earlier run.
pub(crate) fn send(
    rec: &RecordingStream,
    app_id: &'static str,
    root: &Node,
) -> RecordingStreamResult<()> {
    if let Some((msgs, blueprint_id)) = encode(app_id, root, crate::rerun_sink::TIMELINE)? {
        rec.send_blueprint(
            msgs,
            BlueprintActivationCommand {
                blueprint_id,
                make_active: true,
                make_default: true,
            },
        );
    }
    Ok(())
}
