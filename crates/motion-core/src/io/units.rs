//! Length units of motion files, detected from the figure's height.
//!
//! Mocap files come in metres, centimetres, millimetres, inches, feet and the CMU database's own unit
//! (about 0.0564 m: the cgspeed conversions scale inches by 1/0.45). We measure the figure's standing
//! height in file units (the median over frames of its vertical extent, end sites included) and pick the
//! unit that brings it closest to 1.7 m on a log scale. The candidates are far enough apart (factor 2.2 or
//! more) that a child or a crouching actor is still classified right; a caller that knows better passes
//! an explicit scale.

use serde::Serialize;

/// A length unit: its name and how many metres one file unit is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LengthUnit {
    /// Human-readable name ("centimetres", "CMU units", ...).
    pub name: &'static str,
    /// Metres per file unit.
    pub metres_per_unit: f64,
}

/// Metres per CMU mocap unit: inches divided by 0.45.
pub const CMU_UNIT_M: f64 = 0.0254 / 0.45;

/// The candidate units, in the order they are listed in reports.
pub const UNITS: [LengthUnit; 7] = [
    LengthUnit {
        name: "metres",
        metres_per_unit: 1.0,
    },
    LengthUnit {
        name: "decimetres",
        metres_per_unit: 0.1,
    },
    LengthUnit {
        name: "centimetres",
        metres_per_unit: 0.01,
    },
    LengthUnit {
        name: "millimetres",
        metres_per_unit: 0.001,
    },
    LengthUnit {
        name: "inches",
        metres_per_unit: 0.0254,
    },
    LengthUnit {
        name: "feet",
        metres_per_unit: 0.3048,
    },
    LengthUnit {
        name: "CMU units",
        metres_per_unit: CMU_UNIT_M,
    },
];

/// Typical standing height of a person, in metres, used as the reference for unit detection.
pub const REFERENCE_HEIGHT_M: f64 = 1.7;

/// The unit that makes a figure `height` file units tall closest to [`REFERENCE_HEIGHT_M`].
#[must_use]
pub fn detect_unit(height: f64) -> LengthUnit {
    if !(height.is_finite() && height > 0.0) {
        return UNITS[0];
    }
    let mut best = UNITS[0];
    let mut best_err = f64::INFINITY;
    for unit in UNITS {
        let err = (height * unit.metres_per_unit / REFERENCE_HEIGHT_M)
            .ln()
            .abs();
        if err < best_err {
            best_err = err;
            best = unit;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_common_units() {
        assert_eq!(detect_unit(1.75).name, "metres");
        assert_eq!(detect_unit(172.0).name, "centimetres");
        assert_eq!(detect_unit(30.5).name, "CMU units");
        assert_eq!(detect_unit(68.0).name, "inches");
        assert_eq!(detect_unit(1650.0).name, "millimetres");
        assert_eq!(detect_unit(0.0).name, "metres");
    }
}
