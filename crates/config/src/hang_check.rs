//! `config/hang_check.yaml`: where the hang check looks for cloth around the peg, and how much
//! it must see. The peg's geometry comes from the file it names (`config/peg.yaml`, which the
//! simulated cell builds the peg from) and the table's height from `config/safety.yaml`.

use std::path::{Path, PathBuf};

use garmentflow_hang_check::{HangVolume, TableZone};
use garmentflow_motion::Envelope;
use garmentflow_types::config_file::{parse_yaml_text, read_text};
use garmentflow_types::{InputError, Peg, Point3};
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHangCheck {
    peg: PathBuf,
    safety: PathBuf,
    bar_clearance: f64,
    across: [f64; 2],
    below: f64,
    above: f64,
    beyond_ends: f64,
    min_points: usize,
    on_table: RawOnTable,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOnTable {
    clearance: f64,
    height: f64,
    reach: f64,
    max_share: f64,
}

/// Reads `config/hang_check.yaml` and the files it names into the volume the check looks in.
pub fn hang_volume_from_file(path: &Path) -> Result<HangVolume, InputError> {
    hang_volume_from_yaml_str(&read_text(path)?, path)
}

/// Parses hang-check YAML read from `path` (the files it names relative to its folder).
pub fn hang_volume_from_yaml_str(text: &str, path: &Path) -> Result<HangVolume, InputError> {
    let (raw, text): (RawHangCheck, _) = parse_yaml_text(text, path)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let peg = Peg::from_yaml_file(&dir.join(&raw.peg))?;
    let envelope = Envelope::from_yaml_file(&dir.join(&raw.safety))?;
    let (a, b) = peg.rod(envelope.table_z);
    let volume = HangVolume {
        rod_start: Point3::from(a),
        rod_end: Point3::from(b),
        radius: peg.radius,
        bar_clearance: raw.bar_clearance,
        across: raw.across,
        below: raw.below,
        above: raw.above,
        beyond_ends: raw.beyond_ends,
        min_points: raw.min_points,
        table: TableZone {
            top_z: envelope.table_z,
            clearance: raw.on_table.clearance,
            height: raw.on_table.height,
            reach: raw.on_table.reach,
            max_share: raw.on_table.max_share,
        },
    };
    if raw.min_points == 0 {
        return Err(text.error("min_points", "min_points must be at least 1 (0 would call an empty peg hanging)"));
    }
    if raw.below >= peg.height {
        return Err(text.error(
            "below",
            format!("below ({} m) must stop above the table: the rod is {} m above it", raw.below, peg.height),
        ));
    }
    if raw.below + raw.on_table.height >= peg.height {
        return Err(text.error(
            "below",
            format!(
                "below ({} m) must stop above on_table's height ({} m): the rod is {} m above the table",
                raw.below, raw.on_table.height, peg.height
            ),
        ));
    }
    volume.table.validate().map_err(|e| text.error("on_table", e.to_string()))?;
    volume.validate().map_err(|e| text.error("across", e.to_string()))?;
    Ok(volume)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_loads_and_bad_values_name_the_line() {
        let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let v = hang_volume_from_file(&config.join("hang_check.yaml")).unwrap();
        assert!(v.min_points > 0 && v.across[1] > v.radius);

        let dir = std::env::temp_dir().join(format!("gf-hang-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let shipped = std::fs::read_to_string(config.join("hang_check.yaml")).unwrap();
        let pointed = shipped
            .replace("peg: peg.yaml", &format!("peg: {}", config.join("peg.yaml").display()))
            .replace("safety: safety.yaml", &format!("safety: {}", config.join("safety.yaml").display()));
        let bad = dir.join("hang_check.yaml");
        let below = pointed.lines().position(|l| l.starts_with("below:")).unwrap() + 1;
        let text: String = pointed
            .lines()
            .map(|l| if l.starts_with("below:") { "below: 0.5\n".to_string() } else { format!("{l}\n") })
            .collect();
        std::fs::write(&bad, text).unwrap();
        let e = hang_volume_from_file(&bad).unwrap_err().to_string();
        assert!(e.contains("hang_check.yaml") && e.contains(&format!(":{below}")) && e.contains("table"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_shipped_volume_tells_the_recorded_hanging_frame_from_the_fallen_one() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let volume = hang_volume_from_file(&root.join("config/hang_check.yaml")).unwrap();
        let camera = garmentflow_types::CameraModel::from_yaml_file(&root.join("config/peg_camera.yaml")).unwrap();
        let reading = |name: &str| {
            let mut raw = vec![0u16; (camera.width * camera.height) as usize];
            let path = root.join("operators/hang-check/tests/data").join(name);
            garmentflow_types::png_io::read_gray16_into(&path, camera.width, camera.height, &mut raw).unwrap();
            let depth = garmentflow_types::DepthImage::new(camera.width, camera.height, raw).unwrap();
            garmentflow_hang_check::check(&depth, &camera, &volume).unwrap()
        };
        let (on, off) = (reading("hanging.png"), reading("fallen.png"));
        assert!(on.hanging && !off.hanging, "on the peg {on:?}, slid off {off:?}");
    }
}
