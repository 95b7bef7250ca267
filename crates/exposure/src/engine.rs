//! Alarm thresholds and the hysteresis engine that turns crossings into [`Alarm`]s.
//!
//! Every threshold has its own latch: an alarm is raised when the watched value goes
//! **above** the threshold (strictly) while the latch is clear; the latch clears when the
//! value falls **below** `hysteresis × threshold` (default 0.95) and only then can the same
//! threshold raise again. So a value that never exceeds a threshold raises nothing, a value
//! that crosses once raises exactly one alarm however long it stays up or however much it
//! jitters within the hysteresis band, and the alarm's `t_s` is the time of the first sample
//! above the threshold. Warning and critical levels latch independently: one sample jumping
//! over both raises both.

use serde::{Deserialize, Serialize};

use crate::ExposureError;
use crate::alarm::{Alarm, AlarmLevel};

/// Alarm thresholds (a `[alarms]` table in a pipeline TOML file; unknown keys refused).
///
/// Defaults and sources are listed in the crate documentation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlarmConfig {
    /// |abdomen–pelvis strain| warning threshold (project default 0.10).
    pub strain_warning: f64,
    /// |abdomen–pelvis strain| critical threshold (0.42, breaking index of Patil &
    /// Palanichamy cited by the paper).
    pub strain_critical: f64,
    /// Running VDV action value (EU 2002/44/EC Art. 3(1)(b): 9.1 m/s^1.75).
    pub vdv_action_m_s1_75: f64,
    /// Running VDV limit value (EU 2002/44/EC Art. 3(1)(b): 21 m/s^1.75).
    pub vdv_limit_m_s1_75: f64,
    /// Projected A(8) action value (EU 2002/44/EC Art. 3(1)(b): 0.5 m/s²).
    pub a8_action_m_s2: f64,
    /// Projected A(8) limit value (EU 2002/44/EC Art. 3(1)(a): 1.15 m/s²).
    pub a8_limit_m_s2: f64,
    /// Exposure duration the current a_w is projected over for the A(8) alarm (s, 8 h).
    pub daily_exposure_s: f64,
    /// A raised alarm clears when the value falls below `hysteresis × threshold`
    /// (0 < hysteresis ≤ 1; default 0.95).
    pub hysteresis: f64,
}

impl Default for AlarmConfig {
    fn default() -> Self {
        Self {
            strain_warning: 0.10,
            strain_critical: 0.42,
            vdv_action_m_s1_75: 9.1,
            vdv_limit_m_s1_75: 21.0,
            a8_action_m_s2: 0.5,
            a8_limit_m_s2: 1.15,
            daily_exposure_s: crate::A8_REFERENCE_S,
            hysteresis: 0.95,
        }
    }
}

impl AlarmConfig {
    /// Checks every field: positive finite thresholds, warning ≤ critical (action ≤ limit),
    /// positive finite exposure duration, 0 < hysteresis ≤ 1.
    ///
    /// # Errors
    /// [`ExposureError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ExposureError> {
        let positive = [
            ("strain_warning", self.strain_warning),
            ("strain_critical", self.strain_critical),
            ("vdv_action_m_s1_75", self.vdv_action_m_s1_75),
            ("vdv_limit_m_s1_75", self.vdv_limit_m_s1_75),
            ("a8_action_m_s2", self.a8_action_m_s2),
            ("a8_limit_m_s2", self.a8_limit_m_s2),
            ("daily_exposure_s", self.daily_exposure_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ExposureError::InvalidConfig {
                    field,
                    reason: format!("must be a positive finite number, got {v}"),
                });
            }
        }
        let ordered = [
            ("strain_critical", self.strain_warning, self.strain_critical),
            (
                "vdv_limit_m_s1_75",
                self.vdv_action_m_s1_75,
                self.vdv_limit_m_s1_75,
            ),
            ("a8_limit_m_s2", self.a8_action_m_s2, self.a8_limit_m_s2),
        ];
        for (field, lo, hi) in ordered {
            if hi < lo {
                return Err(ExposureError::InvalidConfig {
                    field,
                    reason: format!("{hi} is below the matching warning/action value {lo}"),
                });
            }
        }
        if !(self.hysteresis > 0.0 && self.hysteresis <= 1.0) {
            return Err(ExposureError::InvalidConfig {
                field: "hysteresis",
                reason: format!("must be in (0, 1], got {}", self.hysteresis),
            });
        }
        Ok(())
    }
}

/// One threshold's hysteresis state, on any monotone transform of the watched value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Latch {
    raise_above: f64,
    clear_below: f64,
    raised: bool,
}

impl Latch {
    pub(crate) fn new(raise_above: f64, clear_below: f64) -> Self {
        Self {
            raise_above,
            clear_below,
            raised: false,
        }
    }

    /// Feeds one value; true exactly when this value raises the latch.
    #[inline]
    pub(crate) fn update(&mut self, v: f64) -> bool {
        if self.raised {
            if v < self.clear_below {
                self.raised = false;
            }
            false
        } else if v > self.raise_above {
            self.raised = true;
            true
        } else {
            false
        }
    }
}

/// What an exposure alarm watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ExposureKind {
    Vdv,
    A8,
}

/// Builds a strain alarm.
pub(crate) fn strain_alarm(t_s: f64, level: AlarmLevel, value: f64, threshold: f64) -> Alarm {
    let what = match level {
        AlarmLevel::Warning => "warning threshold (project default 0.10)",
        AlarmLevel::Critical => {
            "critical strain (breaking index 0.42, Patil & Palanichamy, cited by the paper)"
        }
    };
    Alarm {
        t_s,
        kind: "strain".to_string(),
        level,
        value,
        threshold,
        message: format!("abdomen-pelvis strain {value:.4} exceeds the {what} set to {threshold}"),
    }
}

/// Builds a VDV or A(8) alarm; `location` may be empty.
pub(crate) fn exposure_alarm(
    t_s: f64,
    kind: ExposureKind,
    level: AlarmLevel,
    value: f64,
    threshold: f64,
    location: &str,
    daily_exposure_s: f64,
) -> Alarm {
    let which = match level {
        AlarmLevel::Warning => "daily exposure action value",
        AlarmLevel::Critical => "daily exposure limit value",
    };
    let prefix = if location.is_empty() {
        String::new()
    } else {
        format!("{location}: ")
    };
    let (kind_s, message) = match kind {
        ExposureKind::Vdv => (
            "vdv",
            format!(
                "{prefix}running VDV {value:.3} m/s^1.75 exceeds the EU 2002/44/EC {which} \
                 {threshold} m/s^1.75"
            ),
        ),
        ExposureKind::A8 => (
            "a8",
            format!(
                "{prefix}projected A(8) {value:.3} m/s^2 (a_w so far over {:.2} h) exceeds the \
                 EU 2002/44/EC {which} {threshold} m/s^2",
                daily_exposure_s / 3600.0
            ),
        ),
    };
    Alarm {
        t_s,
        kind: kind_s.to_string(),
        level,
        value,
        threshold,
        message,
    }
}

/// Hysteresis alarms of one stream (strain) and one location (VDV, projected A(8)).
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmEngine {
    cfg: AlarmConfig,
    location: String,
    strain_warning: Latch,
    strain_critical: Latch,
    vdv_action: Latch,
    vdv_limit: Latch,
    a8_action: Latch,
    a8_limit: Latch,
}

impl AlarmEngine {
    /// Engine with all latches clear.
    ///
    /// # Errors
    /// [`ExposureError::InvalidConfig`] when `cfg` does not validate.
    pub fn new(cfg: AlarmConfig) -> Result<Self, ExposureError> {
        cfg.validate()?;
        let h = cfg.hysteresis;
        let latch = |thr: f64| Latch::new(thr, h * thr);
        Ok(Self {
            cfg,
            location: String::new(),
            strain_warning: latch(cfg.strain_warning),
            strain_critical: latch(cfg.strain_critical),
            vdv_action: latch(cfg.vdv_action_m_s1_75),
            vdv_limit: latch(cfg.vdv_limit_m_s1_75),
            a8_action: latch(cfg.a8_action_m_s2),
            a8_limit: latch(cfg.a8_limit_m_s2),
        })
    }

    /// Names the location in exposure alarm messages.
    pub fn with_location(mut self, location: &str) -> Self {
        self.location = location.to_string();
        self
    }

    /// The thresholds in use.
    pub fn config(&self) -> &AlarmConfig {
        &self.cfg
    }

    /// Compares |strain| with the warning and critical thresholds, sample by sample
    /// (kind `strain`).
    ///
    /// # Errors
    /// [`ExposureError::LengthMismatch`] when the slices differ in length (nothing is
    /// evaluated then).
    pub fn strain(&mut self, t_s: &[f64], strain: &[f64]) -> Result<Vec<Alarm>, ExposureError> {
        if t_s.len() != strain.len() {
            return Err(ExposureError::LengthMismatch {
                what: "strain",
                expected: t_s.len(),
                got: strain.len(),
            });
        }
        let mut out = Vec::new();
        if self.strain_quiet(strain) {
            return Ok(out);
        }
        for (&t, &s) in t_s.iter().zip(strain) {
            self.strain_one(t, s, &mut out);
        }
        Ok(out)
    }

    /// True when feeding `strain` to [`AlarmEngine::strain_one`] sample by sample would
    /// change neither strain latch (both lowered, and no `|strain|` above either one's raise
    /// level), so would raise no alarm: one pass the compiler vectorizes, with no early exit.
    pub(crate) fn strain_quiet(&self, strain: &[f64]) -> bool {
        let (w, c) = (&self.strain_warning, &self.strain_critical);
        if w.raised || c.raised {
            return false;
        }
        let (w_above, c_above) = (w.raise_above, c.raise_above);
        !strain.iter().fold(false, |any, s| {
            any | (s.abs() > w_above) | (s.abs() > c_above)
        })
    }

    #[inline]
    pub(crate) fn strain_one(&mut self, t_s: f64, strain: f64, out: &mut Vec<Alarm>) {
        debug_assert!(strain.is_finite(), "non-finite strain {strain} at {t_s} s");
        let v = strain.abs();
        if self.strain_warning.update(v) {
            out.push(strain_alarm(
                t_s,
                AlarmLevel::Warning,
                v,
                self.cfg.strain_warning,
            ));
        }
        if self.strain_critical.update(v) {
            out.push(strain_alarm(
                t_s,
                AlarmLevel::Critical,
                v,
                self.cfg.strain_critical,
            ));
        }
    }

    /// Compares the running VDV and the projected A(8) with the EU action and limit values
    /// (kinds `vdv` and `a8`) at time `t_s`.
    pub fn exposure(&mut self, t_s: f64, vdv: f64, projected_a8: f64) -> Vec<Alarm> {
        debug_assert!(vdv.is_finite() && projected_a8.is_finite());
        let mut out = Vec::new();
        let c = self.cfg;
        let checks = [
            (
                ExposureKind::Vdv,
                AlarmLevel::Warning,
                vdv,
                c.vdv_action_m_s1_75,
            ),
            (
                ExposureKind::Vdv,
                AlarmLevel::Critical,
                vdv,
                c.vdv_limit_m_s1_75,
            ),
            (
                ExposureKind::A8,
                AlarmLevel::Warning,
                projected_a8,
                c.a8_action_m_s2,
            ),
            (
                ExposureKind::A8,
                AlarmLevel::Critical,
                projected_a8,
                c.a8_limit_m_s2,
            ),
        ];
        let latches = [
            &mut self.vdv_action,
            &mut self.vdv_limit,
            &mut self.a8_action,
            &mut self.a8_limit,
        ];
        for ((kind, level, v, thr), latch) in checks.into_iter().zip(latches) {
            if latch.update(v) {
                out.push(exposure_alarm(
                    t_s,
                    kind,
                    level,
                    v,
                    thr,
                    &self.location,
                    c.daily_exposure_s,
                ));
            }
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn engine() -> AlarmEngine {
        AlarmEngine::new(AlarmConfig::default()).unwrap()
    }

    /// Every `[alarms]` key with its default, against the table users read in
    /// docs/interfaces.md (same keys, same values), and the 8 h reference by hand.
    #[test]
    fn defaults_are_the_documented_values_and_validate() {
        let c = AlarmConfig::default();
        c.validate().unwrap();
        let doc = include_str!("../../../docs/interfaces.md");
        let documented: Vec<(String, f64)> = doc
            .lines()
            .skip_while(|l| !l.starts_with("| `[alarms]` key | default |"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
                (cells[0].replace('`', ""), cells[1].parse().unwrap())
            })
            .collect();
        let toml::Value::Table(code) = toml::Value::try_from(c).unwrap() else {
            panic!("AlarmConfig is not a TOML table")
        };
        let mut keys: Vec<&str> = code.keys().map(String::as_str).collect();
        let mut doc_keys: Vec<&str> = documented.iter().map(|(k, _)| k.as_str()).collect();
        keys.sort_unstable();
        doc_keys.sort_unstable();
        assert_eq!(
            keys, doc_keys,
            "docs/interfaces.md lists every [alarms] key"
        );
        for (key, value) in &documented {
            assert_eq!(code[key].as_float(), Some(*value), "{key}");
        }
        assert_eq!(c.daily_exposure_s, 8.0 * 3600.0);
    }

    #[test]
    fn bad_configs_are_refused_with_the_field_name() {
        let bad = [
            AlarmConfig {
                strain_warning: -0.1,
                ..Default::default()
            },
            AlarmConfig {
                strain_critical: 0.05,
                ..Default::default()
            },
            AlarmConfig {
                hysteresis: 1.5,
                ..Default::default()
            },
            AlarmConfig {
                daily_exposure_s: f64::NAN,
                ..Default::default()
            },
        ];
        let fields = [
            "strain_warning",
            "strain_critical",
            "hysteresis",
            "daily_exposure_s",
        ];
        for (c, f) in bad.iter().zip(fields) {
            match AlarmEngine::new(*c) {
                Err(ExposureError::InvalidConfig { field, .. }) => assert_eq!(field, f),
                other => panic!("{f}: {other:?}"),
            }
        }
    }

    #[test]
    fn toml_partial_table_uses_defaults_and_refuses_unknown_keys() {
        let c: AlarmConfig = toml::from_str("strain_warning = 0.2\nhysteresis = 0.9\n").unwrap();
        assert_eq!(c.strain_warning, 0.2);
        assert_eq!(c.hysteresis, 0.9);
        assert_eq!(c.vdv_limit_m_s1_75, 21.0);
        assert!(toml::from_str::<AlarmConfig>("strain_warn = 0.2\n").is_err());
        let round: AlarmConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(round, c);
    }

    #[test]
    fn below_threshold_raises_nothing() {
        let mut e = engine();
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 1e-3).collect();
        let s: Vec<f64> = t.iter().map(|t| 0.0999 * (40.0 * t).sin()).collect();
        assert!(e.strain(&t, &s).unwrap().is_empty());
        for (i, &ti) in t.iter().enumerate() {
            assert!(e.exposure(ti, 9.0 * i as f64 / 1000.0, 0.49).is_empty());
        }
    }

    #[test]
    fn one_crossing_raises_exactly_one_alarm_with_jitter_inside_the_band() {
        let mut e = engine();
        // Up through 0.10 at sample 3, then jitter between 0.096 and 0.104 (inside the
        // 0.095..0.10 band on the way down), then down below 0.095 and up again.
        let s = [
            0.0, 0.05, 0.09, 0.101, 0.104, 0.096, 0.103, 0.0961, 0.12, 0.094, 0.11,
        ];
        let t: Vec<f64> = (0..s.len()).map(|i| i as f64).collect();
        let a = e.strain(&t, &s).unwrap();
        assert_eq!(a.len(), 2, "{a:?}");
        assert_eq!(a[0].t_s, 3.0);
        assert_eq!(a[0].level, AlarmLevel::Warning);
        assert_eq!(a[0].threshold, 0.10);
        assert_eq!(a[0].value, 0.101);
        assert_eq!(a[1].t_s, 10.0);
        assert!(a[0].message.contains("0.101"), "{}", a[0].message);
    }

    /// Blocks of strain through `strain` (which skips a quiet block in one pass) raise the
    /// alarms, and leave the latches, exactly as the same samples one at a time do: blocks
    /// below both levels, blocks that cross them, re-arming after the hysteresis, with the
    /// latches raised or not at a block's start.
    #[test]
    fn a_quiet_block_is_skipped_as_its_samples_would_be() {
        let cfg = AlarmConfig::default();
        let mut blocks = AlarmEngine::new(cfg).unwrap();
        let mut samples = AlarmEngine::new(cfg).unwrap();
        let mut t = 0.0;
        for k in 0..400_u32 {
            let level = [0.02, 0.09, 0.2, 0.5, 0.3, 0.05, 0.45, 0.01][(k % 8) as usize];
            let n = 1 + (k % 13) as usize;
            let ts: Vec<f64> = (0..n).map(|i| t + i as f64 * 1e-3).collect();
            let strain: Vec<f64> = (0..n)
                .map(|i| {
                    let s = level * (0.8 + 0.4 * ((k as usize * 7 + i) % 5) as f64 / 4.0);
                    if i % 2 == 0 { s } else { -s }
                })
                .collect();
            t += n as f64 * 1e-3;
            let got = blocks.strain(&ts, &strain).unwrap();
            let mut want = Vec::new();
            for (&ti, &s) in ts.iter().zip(&strain) {
                samples.strain_one(ti, s, &mut want);
            }
            assert_eq!(format!("{got:?}"), format!("{want:?}"), "block {k}");
            for (a, b) in [
                (&blocks.strain_warning, &samples.strain_warning),
                (&blocks.strain_critical, &samples.strain_critical),
            ] {
                assert_eq!(a.raised, b.raised, "block {k}");
            }
        }
    }

    #[test]
    fn negative_strain_counts_by_magnitude_and_jump_raises_both_levels() {
        let mut e = engine();
        let a = e.strain(&[0.0, 1.0], &[0.0, -0.5]).unwrap();
        let levels: Vec<_> = a.iter().map(|a| a.level).collect();
        assert_eq!(levels, [AlarmLevel::Warning, AlarmLevel::Critical]);
        assert!(a[1].message.contains("0.42") || a[1].message.contains("breaking"));
        assert!(e.strain(&[0.0], &[0.0, 1.0]).is_err());
    }

    #[test]
    fn vdv_and_a8_alarms_name_value_threshold_and_standard() {
        let mut e = engine().with_location("seat");
        assert!(e.exposure(0.0, 9.0, 0.4).is_empty());
        let a = e.exposure(1.0, 9.3, 0.4);
        assert_eq!(a.len(), 1);
        assert_eq!(a[0].kind, "vdv");
        assert_eq!(a[0].level, AlarmLevel::Warning);
        assert_eq!(
            a[0].message,
            "seat: running VDV 9.300 m/s^1.75 exceeds the EU 2002/44/EC daily exposure action \
             value 9.1 m/s^1.75"
        );
        assert!(e.exposure(2.0, 9.4, 0.45).is_empty());
        let a = e.exposure(3.0, 22.0, 1.2);
        let kinds: Vec<_> = a.iter().map(|a| (a.kind.as_str(), a.level)).collect();
        assert_eq!(
            kinds,
            [
                ("vdv", AlarmLevel::Critical),
                ("a8", AlarmLevel::Warning),
                ("a8", AlarmLevel::Critical)
            ]
        );
        assert!(
            a[2].message.contains("limit value 1.15"),
            "{}",
            a[2].message
        );
        assert!(e.exposure(4.0, 23.0, 1.3).is_empty());
    }
}
