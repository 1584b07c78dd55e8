//! Field dimensions: the presets in `config/fields/` (compiled in, so the robot binary needs no
//! data files) or explicit numbers from a scene.

use serde::{Deserialize, Serialize};

/// Every measure of an SPL-style field, in mm between line centres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldDimensions {
    /// Distance between the goal lines.
    pub length_mm: f64,
    /// Distance between the touch lines.
    pub width_mm: f64,
    /// Width of every painted line.
    pub line_width_mm: f64,
    /// Depth of the large box from the goal line (0: none).
    pub penalty_area_length_mm: f64,
    /// Width of the large box.
    pub penalty_area_width_mm: f64,
    /// Depth of the small box from the goal line (0: none).
    pub goal_area_length_mm: f64,
    /// Width of the small box.
    pub goal_area_width_mm: f64,
    /// Distance of the penalty mark's centre from the goal line (0: no mark).
    pub penalty_mark_distance_mm: f64,
    /// Size of the penalty mark's cross.
    pub penalty_mark_size_mm: f64,
    /// Diameter of the centre circle (0: none).
    pub center_circle_diameter_mm: f64,
    /// Clear width between the goal posts.
    pub goal_inner_width_mm: f64,
    /// Diameter of a goal post.
    pub goal_post_diameter_mm: f64,
    /// Height of the crossbar.
    pub goal_height_mm: f64,
    /// Depth of the goal net.
    pub goal_depth_mm: f64,
    /// Carpet beyond the outer lines.
    pub border_strip_width_mm: f64,
}

/// A preset name that `config/fields/` does not have.
#[derive(Debug, thiserror::Error)]
#[error("unknown field preset \"{0}\": expected \"spl2020\" or \"spl2019\"")]
pub struct UnknownPreset(pub String);

impl FieldDimensions {
    /// The preset of that name.
    pub fn preset(name: &str) -> Result<Self, UnknownPreset> {
        let text = match name {
            "spl2020" => include_str!("../../config/fields/spl2020.toml"),
            "spl2019" => include_str!("../../config/fields/spl2019.toml"),
            other => return Err(UnknownPreset(other.to_string())),
        };
        Ok(toml::from_str(text).expect("compiled-in field presets parse"))
    }

    /// Longest any measure of a field can be (mm): the SPL field is 9 m × 6 m with its border,
    /// the largest RoboCup fields 22 m × 14 m. Bounding it keeps a typo (1e12) from building
    /// a field model of billions of samples.
    pub const MAX_MM: f64 = 30_000.0;

    /// Widest a line can be (mm): SPL lines are 50 mm, other leagues' up to 125 mm.
    pub const MAX_LINE_WIDTH_MM: f64 = 300.0;

    /// The largest value the measure `name` may take (mm).
    pub fn max_mm(name: &str) -> f64 {
        if name == "line_width_mm" {
            Self::MAX_LINE_WIDTH_MM
        } else {
            Self::MAX_MM
        }
    }

    /// The first measure that is not a finite, sensible number, with why.
    pub fn check(&self) -> Result<(), String> {
        let values = [
            ("length_mm", self.length_mm, true),
            ("width_mm", self.width_mm, true),
            ("line_width_mm", self.line_width_mm, true),
            ("penalty_area_length_mm", self.penalty_area_length_mm, false),
            ("penalty_area_width_mm", self.penalty_area_width_mm, false),
            ("goal_area_length_mm", self.goal_area_length_mm, false),
            ("goal_area_width_mm", self.goal_area_width_mm, false),
            (
                "penalty_mark_distance_mm",
                self.penalty_mark_distance_mm,
                false,
            ),
            ("penalty_mark_size_mm", self.penalty_mark_size_mm, false),
            (
                "center_circle_diameter_mm",
                self.center_circle_diameter_mm,
                false,
            ),
            ("goal_inner_width_mm", self.goal_inner_width_mm, false),
            ("goal_post_diameter_mm", self.goal_post_diameter_mm, false),
            ("goal_height_mm", self.goal_height_mm, false),
            ("goal_depth_mm", self.goal_depth_mm, false),
            ("border_strip_width_mm", self.border_strip_width_mm, false),
        ];
        for (name, value, positive) in values {
            let max = Self::max_mm(name);
            if !value.is_finite() || value < 0.0 || (positive && value == 0.0) || value > max {
                let want = if positive { "above 0" } else { "from 0" };
                return Err(format!(
                    "field {name} = {value}: expected a length {want} to {max} mm"
                ));
            }
        }
        if self.penalty_area_length_mm >= self.length_mm / 2.0
            || self.penalty_area_width_mm > self.width_mm
            || self.goal_area_length_mm >= self.length_mm / 2.0
            || self.goal_area_width_mm > self.width_mm
        {
            return Err("field boxes do not fit inside the field".to_string());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_hold_the_rule_numbers() {
        let f = FieldDimensions::preset("spl2020").unwrap();
        assert_eq!((f.length_mm, f.width_mm), (9000.0, 6000.0));
        assert_eq!(
            (f.penalty_area_length_mm, f.penalty_area_width_mm),
            (1650.0, 4000.0)
        );
        assert_eq!(
            (f.goal_area_length_mm, f.goal_area_width_mm),
            (600.0, 2200.0)
        );
        let f = FieldDimensions::preset("spl2019").unwrap();
        assert_eq!(
            (f.penalty_area_length_mm, f.penalty_area_width_mm),
            (600.0, 2200.0)
        );
        assert_eq!(f.goal_area_length_mm, 0.0);
        assert!(FieldDimensions::preset("spl1999").is_err());
    }
}
