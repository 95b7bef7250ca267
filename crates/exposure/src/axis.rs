//! The three measurement axes of a seated person (ISO 2631-1 basicentric frame).

/// A measurement axis in the ISO 2631-1 basicentric frame of a seated person.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Axis {
    /// Fore-aft (back to chest).
    X,
    /// Lateral (right to left).
    Y,
    /// Vertical (buttocks to head).
    #[default]
    Z,
}

impl Axis {
    /// The table spelling (`x`, `y`, `z`).
    pub fn as_str(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        }
    }

    /// The three axes in table order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];
}

impl std::fmt::Display for Axis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl serde::Serialize for Axis {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for Axis {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        match s.as_str() {
            "x" => Ok(Axis::X),
            "y" => Ok(Axis::Y),
            "z" => Ok(Axis::Z),
            other => Err(serde::de::Error::custom(format!(
                "unknown axis {other:?} (x, y or z)"
            ))),
        }
    }
}
