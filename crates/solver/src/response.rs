//! Response data the solver hands downstream: column-major chunks with a shared schema.
//!
//! Column order is the public `response` table order of `docs/outputs.md`:
//! `t_s`, `front_road_m`, `rear_road_m`, then per mass `<mass>_disp_m`, `<mass>_vel_m_s`,
//! `<mass>_acc_m_s2`, then per link `<link>_rel_m`, then `abdomen_pelvis_strain`, then, for a
//! run with measured acceleration channels, `measured_<mass>_acc_m_s2` per channel, then,
//! for a recording with GPS, `lat_deg`, `lon_deg` [, `gps_speed_m_s`] (passed through).
//!
//! A run driven at a mass ([`ResponseSchema::driven`]) keeps the full model's layout, so
//! tables of road- and acceleration-driven runs have the same columns; the columns it does
//! not solve (the road, the drive mass's displacement and velocity, masses and links on the
//! road side of the drive mass) are flagged unsolved, hold NaN in chunks and are written as
//! nulls.

use std::sync::Arc;

/// Names and column layout of one model's response table.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseSchema {
    /// Mass names in model order.
    pub mass_names: Vec<String>,
    /// Link names in model order.
    pub link_names: Vec<String>,
    /// All column names, in table order.
    pub columns: Vec<String>,
    /// Per column: `false` for a column the run does not solve (NaN in chunks, null in
    /// tables). All `true` for a road-driven run.
    pub solved: Vec<bool>,
    /// The drive mass of an acceleration-driven run (`None`: driven by the road).
    pub drive: Option<String>,
    /// Masses with a measured acceleration channel, in the order of their
    /// `measured_<mass>_acc_m_s2` columns (after `abdomen_pelvis_strain`).
    pub measured: Vec<String>,
    /// The GPS columns passed through from the input (after the measured ones): empty,
    /// or `lat_deg`, `lon_deg` [, `gps_speed_m_s`]. NaN where there is no fix.
    pub gps: Vec<String>,
}

impl ResponseSchema {
    /// Builds the schema for the given mass and link names.
    pub fn new(mass_names: Vec<String>, link_names: Vec<String>) -> Self {
        let mut columns = vec!["t_s".into(), "front_road_m".into(), "rear_road_m".into()];
        for m in &mass_names {
            columns.push(format!("{m}_disp_m"));
            columns.push(format!("{m}_vel_m_s"));
            columns.push(format!("{m}_acc_m_s2"));
        }
        for l in &link_names {
            columns.push(format!("{l}_rel_m"));
        }
        columns.push("abdomen_pelvis_strain".into());
        Self {
            solved: vec![true; columns.len()],
            mass_names,
            link_names,
            columns,
            drive: None,
            measured: Vec::new(),
            gps: Vec::new(),
        }
    }

    /// The full model's layout for a run driven at mass `drive`, solving the masses and
    /// links flagged in `solved_masses` / `solved_links` (full model order), plus a
    /// `measured_<mass>_acc_m_s2` column per entry of `measured`. Unsolved: both road
    /// columns, every column of an unsolved mass, the drive mass's displacement and velocity
    /// (its acceleration is the measured drive signal), unsolved links, and the strain when
    /// `strain_solved` is false.
    pub fn driven(
        mass_names: Vec<String>,
        link_names: Vec<String>,
        drive: &str,
        solved_masses: &[bool],
        solved_links: &[bool],
        strain_solved: bool,
        measured: Vec<String>,
    ) -> Self {
        let mut s = Self::new(mass_names, link_names);
        s.solved[Self::COL_FRONT] = false;
        s.solved[Self::COL_REAR] = false;
        for i in 0..s.n_masses() {
            let solved = solved_masses.get(i).copied().unwrap_or(false);
            let is_drive = s.mass_names[i] == drive;
            let (d, v, a) = (s.col_disp(i), s.col_vel(i), s.col_acc(i));
            s.solved[d] = solved;
            s.solved[v] = solved;
            s.solved[a] = solved || is_drive;
        }
        for j in 0..s.n_links() {
            let l = s.col_link(j);
            s.solved[l] = solved_links.get(j).copied().unwrap_or(false);
        }
        let strain = s.col_strain();
        s.solved[strain] = strain_solved;
        s.drive = Some(drive.to_string());
        s.with_measured(measured)
    }

    /// This layout with a `measured_<mass>_acc_m_s2` column per entry of `measured`
    /// (replacing any it had).
    pub fn with_measured(mut self, measured: Vec<String>) -> Self {
        self.measured = measured;
        self.rebuild_tail()
    }

    /// This layout with the GPS columns `gps` (see [`ResponseSchema::gps`]; replacing any
    /// it had).
    pub fn with_gps(mut self, gps: Vec<String>) -> Self {
        self.gps = gps;
        self.rebuild_tail()
    }

    /// The columns after `abdomen_pelvis_strain`: measured channels, then GPS.
    fn rebuild_tail(mut self) -> Self {
        let base = self.col_strain() + 1;
        self.columns.truncate(base);
        self.solved.truncate(base);
        for m in &self.measured {
            self.columns.push(format!("measured_{m}_acc_m_s2"));
            self.solved.push(true);
        }
        for g in &self.gps {
            self.columns.push(g.clone());
            self.solved.push(true);
        }
        self
    }

    /// Index of GPS column `k` (of [`ResponseSchema::gps`]).
    pub fn col_gps(&self, k: usize) -> usize {
        self.col_measured(self.measured.len()) + k
    }

    /// The columns the solver does not compute: unsolved ones (NaN) and those the stage
    /// fills in (measured channels, GPS).
    pub fn passthrough_columns(&self) -> impl Iterator<Item = usize> + '_ {
        (self.col_strain() + 1)..self.columns.len()
    }
    /// Number of masses.
    pub fn n_masses(&self) -> usize {
        self.mass_names.len()
    }
    /// Number of links.
    pub fn n_links(&self) -> usize {
        self.link_names.len()
    }
    /// Index of `t_s`.
    pub const COL_T: usize = 0;
    /// Index of `front_road_m`.
    pub const COL_FRONT: usize = 1;
    /// Index of `rear_road_m`.
    pub const COL_REAR: usize = 2;
    /// Index of `<mass i>_disp_m`.
    pub fn col_disp(&self, i: usize) -> usize {
        3 + 3 * i
    }
    /// Index of `<mass i>_vel_m_s`.
    pub fn col_vel(&self, i: usize) -> usize {
        4 + 3 * i
    }
    /// Index of `<mass i>_acc_m_s2`.
    pub fn col_acc(&self, i: usize) -> usize {
        5 + 3 * i
    }
    /// Index of `<link j>_rel_m`.
    pub fn col_link(&self, j: usize) -> usize {
        3 + 3 * self.n_masses() + j
    }
    /// Index of `abdomen_pelvis_strain`.
    pub fn col_strain(&self) -> usize {
        3 + 3 * self.n_masses() + self.n_links()
    }
    /// Index of the measured channel `k` (of [`ResponseSchema::measured`]).
    pub fn col_measured(&self, k: usize) -> usize {
        self.col_strain() + 1 + k
    }
    /// Whether column `col` holds solved values (false: NaN in chunks, null in tables).
    pub fn is_solved(&self, col: usize) -> bool {
        self.solved.get(col).copied().unwrap_or(false)
    }
    /// Index of a mass by name.
    pub fn mass_index(&self, name: &str) -> Option<usize> {
        self.mass_names.iter().position(|m| m == name)
    }
    /// Index of a column by name.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// A run of consecutive response rows, column-major (`columns[col][row]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseChunk {
    /// Column layout.
    pub schema: Arc<ResponseSchema>,
    /// One vector per schema column, all of equal length.
    pub columns: Vec<Vec<f64>>,
}

impl ResponseChunk {
    /// An empty chunk with capacity for `rows` rows.
    pub fn with_capacity(schema: Arc<ResponseSchema>, rows: usize) -> Self {
        let columns = (0..schema.columns.len())
            .map(|_| Vec::with_capacity(rows))
            .collect();
        Self { schema, columns }
    }
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }
    /// True when the chunk holds no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// A column by index.
    pub fn column(&self, col: usize) -> &[f64] {
        &self.columns[col]
    }
    /// Time column.
    pub fn t_s(&self) -> &[f64] {
        &self.columns[ResponseSchema::COL_T]
    }
    /// Absolute acceleration of mass `i`.
    pub fn acc_m_s2(&self, i: usize) -> &[f64] {
        &self.columns[self.schema.col_acc(i)]
    }
    /// Abdomen–pelvis strain.
    pub fn strain(&self) -> &[f64] {
        &self.columns[self.schema.col_strain()]
    }
}

/// Per-window summary: the `windows` table row.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowSummary {
    /// Window number, counted from 0 per stream.
    pub window: u64,
    /// Time of the first sample in the window.
    pub t_start_s: f64,
    /// Time of the last sample in the window.
    pub t_end_s: f64,
    /// Per link: peak |relative displacement| within the window.
    pub link_peak_rel_m: Vec<f64>,
    /// Per link: time of that peak.
    pub link_peak_t_s: Vec<f64>,
    /// Per link: the "dominant frequency" of the relative displacement within the window
    /// (Hz), estimated as Rice's r.m.s. frequency (the spectral r.m.s. frequency, equal to
    /// the mean zero-crossing rate of a Gaussian signal): exact for a pure sine, and for a
    /// mixture the square root of the power-weighted mean of f², not the spectral peak.
    /// See [`crate::summary::rms_freq_hz`].
    pub link_dominant_freq_hz: Vec<f64>,
    /// Peak |abdomen–pelvis strain| within the window.
    pub abdomen_pelvis_peak_strain: f64,
    /// Per measured channel (the schema's `measured` order): measured against modelled.
    /// Empty for a run without measured channels; the solver leaves it empty and the
    /// pipeline stage fills it.
    pub measured: Vec<MeasuredWindow>,
}

/// One measured channel's comparison with the model over a window: r.m.s. of the
/// offset-removed measured acceleration and of the modelled absolute acceleration of the
/// same mass (unweighted), and the normalised r.m.s. error `rms(model − measured) /
/// rms(measured)`. The model values are NaN when the run does not solve that mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredWindow {
    /// r.m.s. of the measured channel (m/s²).
    pub measured_rms_m_s2: f64,
    /// r.m.s. of the model's acceleration of the same mass (m/s²).
    pub model_rms_m_s2: f64,
    /// `rms(model − measured) / rms(measured)` (dimensionless).
    pub rms_error: f64,
}

impl MeasuredWindow {
    /// The comparison of `model` with `measured` (equal lengths; NaN model → NaN).
    pub fn of(measured: &[f64], model: &[f64]) -> Self {
        let n = measured.len().min(model.len()).max(1) as f64;
        let (mut mm, mut md, mut de) = (0.0, 0.0, 0.0);
        for (m, p) in measured.iter().zip(model) {
            mm += m * m;
            md += p * p;
            de += (p - m) * (p - m);
        }
        let measured_rms_m_s2 = (mm / n).sqrt();
        Self {
            measured_rms_m_s2,
            model_rms_m_s2: (md / n).sqrt(),
            rms_error: (de / n).sqrt() / measured_rms_m_s2,
        }
    }
}
