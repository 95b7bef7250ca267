//! The animated side view: a stylised wheelchair and occupant seen from the side.
//!
//! Drawing units are metres with y up (road at 0, head at about 1.3 m); Rerun's 2D views
//! draw y downwards, so every y is negated when logged. Each mass moves by its motion
//! relative to the mean road height under the two tires, magnified `disp_scale` times and
//! then compressed so that no drawn offset exceeds [`OFFSET_CAP_M`]
//! (`cap · tanh(scale · d / cap)`): millimetres of ride motion show as centimetres, a 2 cm
//! bump lifts the front tire visibly, and a 15 cm curb drop stays inside the frame.

use rerun::{Color, Points2D};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema};

/// Visible x range of the side view (m, drawing units).
pub(crate) const X_RANGE: [f64; 2] = [-1.12, 0.92];
/// Visible y range of the side view, y up (m, drawing units).
pub(crate) const Y_RANGE_UP: [f64; 2] = [-0.22, 1.62];

/// The largest drawn offset from rest (m, drawing units).
pub(crate) const OFFSET_CAP_M: f64 = 0.15;

/// The drawn offset of a motion `d_m` relative to the road: `scale` times, compressed
/// smoothly so it never exceeds [`OFFSET_CAP_M`] (linear within a few centimetres drawn).
pub(crate) fn drawn_offset(d_m: f64, scale: f64) -> f64 {
    OFFSET_CAP_M * (scale * d_m / OFFSET_CAP_M).tanh()
}

/// The largest `|v|` of the finite values (0 when there is none).
///
/// Eight running maxima side by side, so that the loop vectorizes (a single running
/// maximum with `f64::max` does not). The maximum of values that are never NaN is the
/// same whatever the order, so this equals the one-at-a-time fold exactly.
pub(crate) fn finite_abs_peak(v: &[f64]) -> f64 {
    const LANES: usize = 8;
    let at_most = |acc: f64, x: f64| {
        let x = if x.is_finite() { x.abs() } else { 0.0 };
        if x > acc { x } else { acc }
    };
    let mut acc = [0.0_f64; LANES];
    let blocks = v.chunks_exact(LANES);
    let tail = blocks.remainder();
    for b in blocks {
        for (a, &x) in acc.iter_mut().zip(b) {
            *a = at_most(*a, x);
        }
    }
    let peak = tail.iter().fold(0.0, |a, &x| at_most(a, x));
    acc.iter().fold(peak, |a, &x| if x > a { x } else { a })
}

/// Rerun's 2D y axis points down: a drawing-unit point with y up.
pub(crate) fn draw([x, y]: [f32; 2]) -> [f32; 2] {
    [x, -y]
}

/// Labels are drawn centred below their point: a label's point sits this far above the
/// line it names (about half a label's height at the default view size).
const LABEL_LIFT_M: f32 = 0.045;
/// Centre of the right-hand label column.
const RIGHT_LABELS_X: f32 = 0.54;
/// Centre of the left-hand label column.
const LEFT_LABELS_X: f32 = -0.56;

/// Where each mass sits at rest (x, y up) and the x of its label's centre.
fn rest_position(name: &str, i: usize) -> ([f32; 2], f32) {
    // The visceral column and the chair are labelled on the right, the back and the rear
    // tire on the left, each at its own height, so no two labels share a line.
    match name {
        "head" => ([0.02, 1.30], RIGHT_LABELS_X),
        "back" => ([-0.16, 0.98], LEFT_LABELS_X),
        "torso" => ([0.00, 1.04], RIGHT_LABELS_X),
        "thorax" => ([0.10, 0.93], RIGHT_LABELS_X),
        "diaphragm" => ([0.10, 0.83], RIGHT_LABELS_X),
        "abdomen" => ([0.10, 0.73], RIGHT_LABELS_X),
        "pelvis" => ([0.00, 0.61], RIGHT_LABELS_X),
        "seat" => ([0.00, 0.49], RIGHT_LABELS_X),
        "suspension" => ([0.00, 0.34], RIGHT_LABELS_X),
        "front_tire" => ([0.38, 0.10], 0.66),
        "rear_tire" => ([-0.26, 0.16], LEFT_LABELS_X),
        _ => {
            let x = 0.6 + 0.1 * i as f32;
            ([x, 0.5], x)
        }
    }
}

/// What a mass is called on the drawing.
fn label(name: &str) -> String {
    match name {
        "suspension" => "frame".into(),
        "front_tire" => "front tire".into(),
        "rear_tire" => "rear tire".into(),
        other => other.replace('_', " "),
    }
}

/// Green → yellow → red for load 0 → 1 (clamped; not finite shows red).
pub(crate) fn load_color(x: f64) -> Color {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let (r, g) = if x < 0.5 {
        ((510.0 * x) as u8, 200)
    } else {
        (255, (200.0 * (2.0 - 2.0 * x)) as u8)
    };
    Color::from_rgb(r, g, 40)
}

/// Splits `<massA>_<massB>` (or `<mass>_road`) using the known mass names.
pub(crate) fn split_link(link: &str, masses: &[String]) -> (Option<usize>, Option<usize>) {
    for (i, a) in masses.iter().enumerate() {
        if let Some(rest) = link
            .strip_prefix(a.as_str())
            .and_then(|r| r.strip_prefix('_'))
        {
            if let Some(j) = masses.iter().position(|m| m == rest) {
                return (Some(i), Some(j));
            }
            if rest == "road" {
                return (Some(i), None);
            }
        }
    }
    (None, None)
}

/// Side-view layout of one schema: rest positions, box sizes, link ends.
pub(crate) struct Layout {
    /// Rest position (x, y up) of each mass.
    pub rest: Vec<[f32; 2]>,
    /// Half sizes of the boxes.
    pub half: Vec<[f32; 2]>,
    /// Label centre x of each mass (its label is at the mass's rest height).
    label_x: Vec<f32>,
    labels: Vec<String>,
    /// Link endpoints: mass index, or `None` for the road under that tyre.
    pub ends: Vec<(Option<usize>, Option<usize>)>,
    /// For road ends: the x of the tyre, and whether it is the front road.
    pub road_x: Vec<f32>,
    pub front: Vec<bool>,
    /// The abdomen–pelvis link (coloured by strain).
    pub strain_link: Option<usize>,
    /// x of the front and rear tyres (where the road strokes are drawn).
    pub tyre_x: [f32; 2],
}

impl Layout {
    pub fn new(schema: &ResponseSchema) -> Self {
        let masses = &schema.mass_names;
        let (rest, label_x): (Vec<_>, Vec<_>) = masses
            .iter()
            .enumerate()
            .map(|(i, m)| rest_position(m, i))
            .unzip();
        let half = masses
            .iter()
            .map(|m| match m.as_str() {
                "torso" | "pelvis" => [0.08, 0.045],
                "head" => [0.07, 0.07],
                "back" => [0.035, 0.16],
                "seat" => [0.16, 0.025],
                "suspension" => [0.24, 0.03],
                "front_tire" => [0.06, 0.06],
                "rear_tire" => [0.12, 0.12],
                _ => [0.05, 0.03],
            })
            .collect();
        let tyre_x = [
            schema.mass_index("front_tire").map_or(0.38, |i| rest[i][0]),
            schema.mass_index("rear_tire").map_or(-0.26, |i| rest[i][0]),
        ];
        let mut ends = Vec::new();
        let mut road_x = Vec::new();
        let mut front = Vec::new();
        for link in &schema.link_names {
            let (a, b) = split_link(link, masses);
            let touching = a.or(b);
            road_x.push(touching.map_or(0.0, |i| rest[i][0]));
            front.push(touching.is_some_and(|i| masses[i].starts_with("front")));
            ends.push((a, b));
        }
        Self {
            rest,
            half,
            label_x,
            labels: masses.iter().map(|m| label(m)).collect(),
            ends,
            road_x,
            front,
            strain_link: schema.link_names.iter().position(|l| l == "abdomen_pelvis"),
            tyre_x,
        }
    }

    /// The static labels: one point per mass label (text shown), beside the figure.
    pub fn labels(&self) -> Points2D {
        let at = self
            .rest
            .iter()
            .zip(&self.label_x)
            .map(|(&[_, y], &x)| draw([x, y + LABEL_LIFT_M]));
        Points2D::new(at)
            .with_labels(self.labels.iter().cloned())
            .with_radii([0.002f32])
            .with_colors([Color::from_rgb(200, 200, 200)])
            .with_show_labels(true)
    }

    /// Static thin leader lines from each label's inner edge to its mass's rest position.
    pub fn leaders(&self) -> Vec<Vec<[f32; 2]>> {
        self.rest
            .iter()
            .zip(&self.label_x)
            .map(|(&m, &x)| {
                // Labels are about 0.2 m wide at the default view size.
                let edge = if x > m[0] { x - 0.12 } else { x + 0.12 };
                vec![draw([edge, m[1]]), draw(m)]
            })
            .collect()
    }
}

/// The colour-scale legend (static): a vertical bar of swatches from load 0 (bottom) to 1
/// (top) at the left edge, the strain levels marked beside it.
pub(crate) struct Legend {
    /// One thick stroke per swatch (drawn).
    pub swatches: Vec<Vec<[f32; 2]>>,
    /// Half the stroke width.
    pub radius: f32,
    /// Swatch colours.
    pub colors: Vec<Color>,
    /// Labels: point (drawn) and text.
    pub labels: Vec<([f32; 2], String)>,
}

/// The legend for the given strain levels.
pub(crate) fn legend(strain_warning: f64, strain_critical: f64) -> Legend {
    let n = 16;
    let (x, y0, y1) = (-1.02_f32, 0.62_f32, 1.40_f32);
    let h = (y1 - y0) / n as f32;
    let swatches = (0..n)
        .map(|k| {
            let y = y0 + h * (k as f32 + 0.5);
            vec![draw([x - 0.02, y]), draw([x + 0.02, y])]
        })
        .collect();
    let colors = (0..n)
        .map(|k| load_color((k as f64 + 0.5) / n as f64))
        .collect();
    let at = |load: f64| y0 + (y1 - y0) * load.clamp(0.0, 1.0) as f32;
    let warn = if strain_critical > 0.0 {
        strain_warning / strain_critical
    } else {
        0.0
    };
    let tick = |load: f64, text: String| (draw([-0.76, at(load) + LABEL_LIFT_M]), text);
    let labels = vec![
        (
            draw([-0.95, y1 + 0.10 + LABEL_LIFT_M]),
            "link load".to_string(),
        ),
        tick(1.0, format!("critical {strain_critical}")),
        tick(warn, format!("warning {strain_warning}")),
        tick(0.0, "0".to_string()),
        (
            draw([-0.90, y0 - 0.10 + LABEL_LIFT_M]),
            "abdomen–pelvis: strain".to_string(),
        ),
        (
            draw([-0.90, y0 - 0.21 + LABEL_LIFT_M]),
            "other links: ÷ own peak".to_string(),
        ),
    ];
    Legend {
        swatches,
        radius: h / 2.0,
        colors,
        labels,
    }
}

/// Side-view frames gathered for one `send_columns` per entity (each frame is one time
/// point: `nm` boxes, `nl` link strips and 2 road strips).
#[derive(Default)]
pub(crate) struct Frames {
    pub t_s: Vec<f64>,
    pub centers: Vec<[f32; 2]>,
    pub strips: Vec<Vec<[f32; 2]>>,
    pub colors: Vec<Color>,
    pub road: Vec<Vec<[f32; 2]>>,
}

/// Per-stream state of the side view.
pub(crate) struct SideView {
    pub layout: Layout,
    /// Running peak |rel| per link, for the colours of links without a level.
    link_peak_m: Vec<f64>,
    pub pending: Frames,
}

impl SideView {
    pub fn new(schema: &ResponseSchema) -> Self {
        Self {
            layout: Layout::new(schema),
            link_peak_m: vec![0.0; schema.n_links()],
            pending: Frames::default(),
        }
    }

    /// Adds the frames of `rows` of `chunk` to the pending batch.
    pub fn queue(
        &mut self,
        chunk: &ResponseChunk,
        rows: &[usize],
        disp_scale: f64,
        strain_critical: f64,
    ) {
        let s = &chunk.schema;
        let nm = s.n_masses();
        let nl = s.n_links();
        // Running peaks over everything seen (all rows, not only the drawn ones).
        for j in 0..nl {
            let peak = finite_abs_peak(chunk.column(s.col_link(j)));
            self.link_peak_m[j] = self.link_peak_m[j].max(peak);
        }
        if rows.is_empty() {
            return;
        }
        let lay = &self.layout;
        let f = &mut self.pending;
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        for &r in rows {
            let front = finite(chunk.column(ResponseSchema::COL_FRONT)[r]);
            let rear = finite(chunk.column(ResponseSchema::COL_REAR)[r]);
            let mean = 0.5 * (front + rear);
            let rel = |v: f64| drawn_offset(finite(v) - mean, disp_scale) as f32;
            let pos: Vec<[f32; 2]> = (0..nm)
                .map(|i| {
                    let [x, y] = lay.rest[i];
                    [x, y + rel(chunk.column(s.col_disp(i))[r])]
                })
                .collect();
            f.centers.extend(pos.iter().map(|&p| draw(p)));
            let road_y = |is_front: bool| rel(if is_front { front } else { rear });
            for j in 0..nl {
                let road = || [lay.road_x[j], road_y(lay.front[j])];
                let (a, b) = lay.ends[j];
                let pa = a.map_or_else(road, |i| pos[i]);
                let pb = b.map_or_else(road, |i| pos[i]);
                f.strips.push(vec![draw(pa), draw(pb)]);
                let v = chunk.column(s.col_link(j))[r];
                let load = if Some(j) == lay.strain_link && strain_critical > 0.0 {
                    chunk.column(s.col_strain())[r].abs() / strain_critical
                } else if self.link_peak_m[j] > 0.0 {
                    v.abs() / self.link_peak_m[j]
                } else {
                    0.0
                };
                f.colors.push(if v.is_finite() {
                    load_color(load)
                } else {
                    Color::from_rgb(90, 90, 90)
                });
            }
            // The road under each tyre: a short level stroke.
            for (x, y) in [
                (lay.tyre_x[0], road_y(true)),
                (lay.tyre_x[1], road_y(false)),
            ] {
                f.road.push(vec![draw([x - 0.16, y]), draw([x + 0.16, y])]);
            }
        }
        f.t_s.extend(rows.iter().map(|&r| chunk.t_s()[r]));
    }
}

#[cfg(test)]
mod tests {
    use super::finite_abs_peak;

    /// Equal, bit for bit, to one running `f64::max` over the finite values, for every
    /// length around the lanes' width and with NaN, infinities and negative zeros mixed in.
    #[test]
    fn finite_abs_peak_equals_the_plain_fold() {
        let special = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 0.0];
        for n in 0..41 {
            for seed in 0..7_u64 {
                let v: Vec<f64> = (0..n as u64)
                    .map(|i| {
                        let h = (i + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seed;
                        if h % 5 == 0 {
                            special[(h / 5 % 5) as usize]
                        } else {
                            ((h % 2001) as f64 - 1000.0) * 1e-3
                        }
                    })
                    .collect();
                let want = v
                    .iter()
                    .filter(|x| x.is_finite())
                    .fold(0.0_f64, |a, x| a.max(x.abs()));
                assert_eq!(finite_abs_peak(&v).to_bits(), want.to_bits(), "{v:?}");
            }
        }
    }
}
