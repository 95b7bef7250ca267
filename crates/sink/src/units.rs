//! Units of output columns, read off the unit suffix every column name carries.

/// The SI unit of a column, from its name's suffix; `"1"` for dimensionless quantities
/// (strain, crest factor, window number) and `""` for text columns.
pub fn unit_of(column: &str) -> &'static str {
    const SUFFIXES: [(&str, &str); 13] = [
        ("_rms_error", "1"),
        ("_m_s1_75", "m/s^1.75"),
        ("_m_s1_5", "m/s^1.5"),
        ("_pct", "%"),
        ("_mpa", "MPa"),
        ("_m_s2", "m/s^2"),
        ("_m_s", "m/s"),
        ("_freq_hz", "Hz"),
        ("_hz", "Hz"),
        ("_t_s", "s"),
        ("_s", "s"),
        ("_m", "m"),
        ("_strain", "1"),
    ];
    match column {
        "t_s" => return "s",
        "kind" | "level" | "message" | "location" | "source" | "a8_basis_axis" | "vdv_required"
        | "iso2631_5_applies" => return "",
        "window" | "crest_factor" | "r_factor" | "p_injury" => return "1",
        _ => {}
    }
    for (suffix, unit) in SUFFIXES {
        if column.ends_with(suffix) {
            return unit;
        }
    }
    // `value` and `threshold` of the alarms table: the unit of the alarm's kind.
    "depends on kind"
}

/// A JSON object mapping each column to its unit, for the `wheelvib.units` metadata key.
pub fn units_json<'a>(columns: impl IntoIterator<Item = &'a str>) -> String {
    let map: serde_json::Map<String, serde_json::Value> = columns
        .into_iter()
        .map(|c| (c.to_string(), serde_json::Value::from(unit_of(c))))
        .collect();
    serde_json::Value::Object(map).to_string()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn suffixes() {
        assert_eq!(unit_of("t_s"), "s");
        assert_eq!(unit_of("head_disp_m"), "m");
        assert_eq!(unit_of("head_vel_m_s"), "m/s");
        assert_eq!(unit_of("head_acc_m_s2"), "m/s^2");
        assert_eq!(unit_of("vdv_m_s1_75"), "m/s^1.75");
        assert_eq!(unit_of("head_back_peak_t_s"), "s");
        assert_eq!(unit_of("head_back_dominant_freq_hz"), "Hz");
        assert_eq!(unit_of("abdomen_pelvis_strain"), "1");
        assert_eq!(unit_of("abdomen_pelvis_peak_strain"), "1");
        assert_eq!(unit_of("duration_s"), "s");
        assert_eq!(unit_of("location"), "");
        assert_eq!(unit_of("msdv_m_s1_5"), "m/s^1.5");
        assert_eq!(unit_of("seat_pct"), "%");
        assert_eq!(unit_of("sd_mpa"), "MPa");
        assert_eq!(unit_of("p_injury"), "1");
        assert_eq!(unit_of("a8_basis_axis"), "");
        let j: serde_json::Value =
            serde_json::from_str(&units_json(["t_s", "seat_acc_m_s2"])).unwrap();
        assert_eq!(j["seat_acc_m_s2"], "m/s^2");
    }
}
