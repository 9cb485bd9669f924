//! URScript programs the driver sends to port 30002/30003. Each motion program first writes its
//! command id to `output_int_register_0` and raises `output_bit_register_64`, and lowers the bit
//! when the motion is done (the bit rises first), so the RTDE stream tells the executive which command runs and when
//! it ends (URScript itself has no acknowledgement). A new program replaces a running one.

/// The integer register that carries the running command's id.
pub const ID_REGISTER: &str = "output_int_register_0";
/// The boolean register that is true while a motion program runs.
pub const BUSY_REGISTER: &str = "output_bit_register_64";

use crate::DriverError;

fn checked(values: &[f64], what: &str) -> Result<String, DriverError> {
    if let Some(x) = values.iter().find(|x| !x.is_finite()) {
        return Err(DriverError::Refused(format!("{what} contains {x}, which URScript cannot take")));
    }
    Ok(values.iter().map(|x| format!("{x:.6}")).collect::<Vec<_>>().join(", "))
}

fn speeds(a: f64, v: f64) -> Result<(), DriverError> {
    if a.is_finite() && a > 0.0 && v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(DriverError::Refused(format!("acceleration {a} and speed {v} must be positive")))
    }
}

/// The busy bit goes up before the id changes, so no sample shows the new id as finished; the
/// TCP is the flange, because every target the executive checked is a flange pose.
fn motion_program(id: u32, motion: &str) -> String {
    format!(
        "def garmentflow_motion():\n  set_tcp(p[0, 0, 0, 0, 0, 0])\n  write_output_boolean_register(64, True)\n  write_output_integer_register(0, {id})\n  {motion}\n  write_output_boolean_register(64, False)\nend\n"
    )
}

/// `movej` to joint angles `q` (rad) with acceleration `a` (rad/s²) and speed `v` (rad/s).
pub fn movej(id: u32, q: &[f64; 6], a: f64, v: f64) -> Result<String, DriverError> {
    speeds(a, v)?;
    Ok(motion_program(id, &format!("movej([{}], a={a:.6}, v={v:.6})", checked(q, "a joint target")?)))
}

/// `movel` to the flange pose `p` (`[x, y, z, rx, ry, rz]`, base frame, TCP offset zero) with
/// acceleration `a` (m/s²) and speed `v` (m/s).
pub fn movel(id: u32, p: &[f64; 6], a: f64, v: f64) -> Result<String, DriverError> {
    speeds(a, v)?;
    Ok(motion_program(id, &format!("movel(p[{}], a={a:.6}, v={v:.6})", checked(p, "a pose target")?)))
}

/// Decelerates the arm to a stop (replacing any running program).
pub fn stopj(a: f64) -> String {
    format!("def garmentflow_stop():\n  stopj({a:.6})\n  write_output_boolean_register(64, False)\nend\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn programs_carry_the_id_and_the_busy_flag() {
        let s = movej(7, &[0.0, -1.5, 1.5, -1.5, -1.5, 0.0], 1.0, 0.5).unwrap();
        assert!(s.starts_with(
            "def garmentflow_motion():\n  set_tcp(p[0, 0, 0, 0, 0, 0])\n  write_output_boolean_register(64, True)\n  write_output_integer_register(0, 7)\n"
        ));
        assert!(s.contains(
            "movej([0.000000, -1.500000, 1.500000, -1.500000, -1.500000, 0.000000], a=1.000000, v=0.500000)"
        ));
        assert!(s.ends_with("write_output_boolean_register(64, False)\nend\n"));
        assert!(movel(1, &[0.5, 0.0, 0.3, 3.0, 0.0, 0.0], 0.5, 0.1).unwrap().contains("movel(p[0.500000,"));
    }

    #[test]
    fn non_finite_or_non_positive_values_are_refused() {
        assert!(movej(1, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 1.0).unwrap_err().to_string().contains("NaN"));
        assert!(movel(1, &[0.0; 6], 1.0, 0.0).is_err());
        assert!(movej(1, &[0.0; 6], f64::INFINITY, 1.0).is_err());
    }
}
