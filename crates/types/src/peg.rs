//! The peg garments are hung on, as `config/peg.yaml` states it: a vertical post on the table and
//! a horizontal rod along +X from its top, both square bars. The simulated cell builds it and the
//! hang check looks for cloth around it, so its geometry is written once.

use std::path::Path;

use serde::Deserialize;

use crate::config_file::{parse_yaml_text, read_text};
use crate::InputError;

/// The peg, in the robot base frame (metres). Heights are above the table top, whose height
/// `config/safety.yaml` states.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peg {
    /// The post's foot on the table, `[x, y]`.
    pub post: [f64; 2],
    /// Height of the rod's axis above the table.
    pub height: f64,
    /// Rod length along +X from the post.
    pub rod_length: f64,
    /// Half the bars' thickness.
    pub radius: f64,
    /// Friction of the bars' surface (the simulated cell's contact; a real rod's is what it is).
    pub friction: f64,
}

impl Peg {
    /// Reads `config/peg.yaml`; every length must be positive and the friction not negative.
    pub fn from_yaml_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&read_text(path)?, path)
    }

    /// Parses peg YAML read from `path`, with the same checks.
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let (peg, text): (Peg, _) = parse_yaml_text(text, path)?;
        for (key, v) in [("height", peg.height), ("rod_length", peg.rod_length), ("radius", peg.radius)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(text.error(key, format!("{key} must be a positive length, not {v}")));
            }
        }
        if !(peg.friction.is_finite() && peg.friction >= 0.0) || peg.post.iter().any(|c| !c.is_finite()) {
            return Err(text.error("friction", "post and friction must be finite, friction not negative"));
        }
        Ok(peg)
    }

    /// The rod's axis, from the post's top along +X, for a table top at `table_z`.
    pub fn rod(&self, table_z: f64) -> ([f64; 3], [f64; 3]) {
        let z = table_z + self.height;
        let [x, y] = self.post;
        ([x, y, z], [x + self.rod_length, y, z])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_shipped_file_and_names_bad_lines() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/peg.yaml");
        let peg = Peg::from_yaml_file(&root).unwrap();
        let (a, b) = peg.rod(0.0);
        assert!((b[0] - a[0] - peg.rod_length).abs() < 1e-12 && a[2] == peg.height);

        let dir = std::env::temp_dir().join(format!("gf-peg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("peg.yaml");
        std::fs::write(&bad, "post: [0, 0]\nheight: 0.4\nrod_length: -1\nradius: 0.03\nfriction: 1\n").unwrap();
        let e = Peg::from_yaml_file(&bad).unwrap_err().to_string();
        assert!(e.contains("peg.yaml") && e.contains(":3") && e.contains("rod_length"), "{e}");
        std::fs::write(&bad, "post: [0, 0]\nheight: 0.4\nrod_length: 1\nradius: 0.03\nfriction: 1\nhook: 2\n").unwrap();
        let e = Peg::from_yaml_file(&bad).unwrap_err().to_string();
        assert!(e.contains("hook"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
