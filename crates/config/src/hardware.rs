//! `config/robot.yaml` and `config/gripper.yaml`: where the arm's controller and the gripper are,
//! and how the driver nodes talk to them. Strict like every config file: unknown keys and bad
//! values name the file and line.

use std::path::Path;
use std::time::Duration;

use garmentflow_drivers::{GripperConfig, UrConfig};
use garmentflow_motion::Envelope;
use garmentflow_types::config_file::{parse_yaml_text, read_text};
use garmentflow_types::InputError;
use serde::Deserialize;

/// The robot node's settings.
#[derive(Debug, Clone)]
pub struct RobotSettings {
    /// Connection to the controller.
    pub driver: UrConfig,
    /// The envelope the node checks every command against once more before sending it.
    pub envelope: Envelope,
    /// `movej` acceleration, rad/s².
    pub joint_acceleration: f64,
    /// `movel` acceleration, m/s².
    pub linear_acceleration: f64,
    /// `stopj` deceleration, rad/s².
    pub stop_deceleration: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    host: String,
    script_port: u16,
    rtde_port: u16,
    frequency: f64,
    timeout_ms: u64,
    joint_acceleration: f64,
    linear_acceleration: f64,
    stop_deceleration: f64,
    safety: std::path::PathBuf,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGripper {
    device: std::path::PathBuf,
    baud: u32,
    timeout_ms: u64,
}

impl RobotSettings {
    /// Reads `config/robot.yaml`; `safety` is relative to the file's folder.
    pub fn from_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&read_text(path)?, path)
    }

    /// Parses robot YAML read from `path` (`safety` relative to its folder).
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let (raw, text): (RawRobot, _) = parse_yaml_text(text, path)?;
        let err = |key: &str, msg: String| text.error(key, msg);
        if !(raw.frequency > 0.0 && raw.frequency <= 500.0) {
            return Err(err("frequency", format!("frequency must be in (0, 500] Hz, not {}", raw.frequency)));
        }
        for (key, v) in [
            ("joint_acceleration", raw.joint_acceleration),
            ("linear_acceleration", raw.linear_acceleration),
            ("stop_deceleration", raw.stop_deceleration),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(key, format!("{key} must be a positive number, not {v}")));
            }
        }
        if raw.timeout_ms == 0 {
            return Err(err("timeout_ms", "timeout_ms must be positive".into()));
        }
        let envelope = Envelope::from_yaml_file(&path.parent().unwrap_or(Path::new(".")).join(&raw.safety))?;
        Ok(Self {
            driver: UrConfig {
                host: raw.host,
                script_port: raw.script_port,
                rtde_port: raw.rtde_port,
                frequency: raw.frequency,
                timeout: Duration::from_millis(raw.timeout_ms),
            },
            envelope,
            joint_acceleration: raw.joint_acceleration,
            linear_acceleration: raw.linear_acceleration,
            stop_deceleration: raw.stop_deceleration,
        })
    }
}

/// Reads `config/gripper.yaml`.
pub fn gripper_from_file(path: &Path) -> Result<GripperConfig, InputError> {
    gripper_from_yaml_str(&read_text(path)?, path)
}

/// Parses gripper YAML read from `path`.
pub fn gripper_from_yaml_str(text: &str, path: &Path) -> Result<GripperConfig, InputError> {
    let (raw, text): (RawGripper, _) = parse_yaml_text(text, path)?;
    if raw.timeout_ms == 0 {
        return Err(text.error("timeout_ms", "timeout_ms must be positive"));
    }
    Ok(GripperConfig { device: raw.device, baud: raw.baud, timeout: Duration::from_millis(raw.timeout_ms) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use garmentflow_motion::UrModel;

    fn config(name: &str) -> std::path::PathBuf {
        Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
            .join("../../config")
            .join(name)
    }

    #[test]
    fn the_shipped_files_load() {
        let r = RobotSettings::from_file(&config("robot.yaml")).unwrap();
        assert_eq!((r.driver.script_port, r.driver.rtde_port), (30002, 30004));
        assert_eq!(r.envelope.arm, UrModel::UR5);
        let g = gripper_from_file(&config("gripper.yaml")).unwrap();
        assert_eq!(g.baud, 115200);
    }

    #[test]
    fn bad_values_name_the_line() {
        let dir = std::env::temp_dir().join(format!("gf-hw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(config("safety.yaml"), dir.join("safety.yaml")).unwrap();
        let text = std::fs::read_to_string(config("robot.yaml")).unwrap();
        let line = text.lines().position(|l| l.starts_with("frequency:")).unwrap() + 1;
        std::fs::write(dir.join("robot.yaml"), text.replace("frequency: 125", "frequency: 900")).unwrap();
        let e = RobotSettings::from_file(&dir.join("robot.yaml")).unwrap_err().to_string();
        assert!(e.contains(&format!("robot.yaml:{line}:")) && e.contains("frequency must be in (0, 500]"), "{e}");
        std::fs::write(dir.join("gripper.yaml"), "device: /dev/ttyACM0\nbaud: 115200\ntimeout: 3\n").unwrap();
        let e = gripper_from_file(&dir.join("gripper.yaml")).unwrap_err().to_string();
        assert!(e.contains("gripper.yaml:3:") && e.contains("unknown field `timeout`"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
