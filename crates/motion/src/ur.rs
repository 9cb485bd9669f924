//! Universal Robots kinematics in standard Denavit–Hartenberg form.
//!
//! Frames follow UR's DH table: `a = [0, a2, a3, 0, 0, 0]`, `d = [d1, 0, 0, d4, d5, d6]`,
//! `α = [π/2, 0, 0, π/2, −π/2, 0]`; the tool frame is the flange. The inverse is the classical
//! closed form (shoulder, wrist 3, wrist 2, then the planar elbow and wrist 1).

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector4};

/// Six joint angles, radians, base to wrist 3.
pub type Joints = [f64; 6];

/// Below this `|sin θ5|` the wrist is singular: θ6 is then taken from the current joints.
const WRIST_SINGULAR: f64 = 1e-9;

/// A UR arm's DH parameters (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrModel {
    /// Shoulder height.
    pub d1: f64,
    /// Upper-arm length (negative in UR's convention).
    pub a2: f64,
    /// Forearm length (negative).
    pub a3: f64,
    /// Wrist 1 offset.
    pub d4: f64,
    /// Wrist 2 offset.
    pub d5: f64,
    /// Wrist 3 (flange) offset.
    pub d6: f64,
}

impl UrModel {
    /// The UR5 (CB3).
    pub const UR5: UrModel = UrModel { d1: 0.089159, a2: -0.425, a3: -0.39225, d4: 0.10915, d5: 0.09465, d6: 0.0823 };
    /// The UR5e.
    pub const UR5E: UrModel = UrModel { d1: 0.1625, a2: -0.425, a3: -0.3922, d4: 0.1333, d5: 0.0997, d6: 0.0996 };

    fn a(&self) -> [f64; 6] {
        [0.0, self.a2, self.a3, 0.0, 0.0, 0.0]
    }

    fn d(&self) -> [f64; 6] {
        [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6]
    }

    /// The transform of joint `i` (0-based) at angle `theta`: `Rz(θ)·Tz(d)·Tx(a)·Rx(α)`.
    pub(crate) fn link_transform(&self, i: usize, theta: f64) -> Matrix4<f64> {
        const ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
        let (ct, st) = (theta.cos(), theta.sin());
        let (ca, sa) = (ALPHA[i].cos(), ALPHA[i].sin());
        let (a, d) = (self.a()[i], self.d()[i]);
        #[rustfmt::skip]
        let m = Matrix4::new(
            ct, -st * ca,  st * sa, a * ct,
            st,  ct * ca, -ct * sa, a * st,
            0.0,      sa,       ca,      d,
            0.0,     0.0,      0.0,    1.0,
        );
        m
    }

    /// The flange pose in the base frame.
    pub fn forward(&self, q: &Joints) -> Isometry3<f64> {
        let m = (0..6).fold(Matrix4::identity(), |m, i| m * self.link_transform(i, q[i]));
        to_isometry(&m)
    }

    /// Every joint solution reaching `pose` (up to eight), angles wrapped to (−π, π]. At a wrist
    /// singularity (`sin θ5 ≈ 0`) θ6 is not determined and `q6_hint` is used for it.
    pub fn inverse(&self, pose: &Isometry3<f64>, q6_hint: f64) -> Vec<Joints> {
        let t = pose.to_homogeneous();
        let (n, o, a, p) = (t.column(0), t.column(1), t.column(2), t.column(3));
        let mut out = Vec::new();
        // Shoulder: the wrist-2 centre p05 lies d4 off the plane of the arm.
        let p05 = (p[0] - self.d6 * a[0], p[1] - self.d6 * a[1]);
        let r = p05.0.hypot(p05.1);
        if r < self.d4.abs() {
            return out;
        }
        let psi = p05.1.atan2(p05.0);
        let phi = (self.d4 / r).clamp(-1.0, 1.0).acos();
        for q1 in [psi + phi + FRAC_PI_2, psi - phi + FRAC_PI_2] {
            let (s1, c1) = q1.sin_cos();
            let c5 = (p[0] * s1 - p[1] * c1 - self.d4) / self.d6;
            if c5.abs() > 1.0 + 1e-12 {
                continue;
            }
            let base5 = c5.clamp(-1.0, 1.0).acos();
            for q5 in [base5, -base5] {
                let s5 = q5.sin();
                let q6 = if s5.abs() < WRIST_SINGULAR {
                    q6_hint
                } else {
                    ((-o[0] * s1 + o[1] * c1) / s5).atan2((n[0] * s1 - n[1] * c1) / s5)
                };
                // The elbow plane: frame 1 to frame 4 without the wrist.
                let t14 = inverse_h(&self.link_transform(0, q1))
                    * t
                    * inverse_h(&(self.link_transform(4, q5) * self.link_transform(5, q6)));
                let p13 = t14 * Vector4::new(0.0, -self.d4, 0.0, 1.0);
                let (x, y) = (p13[0], p13[1]);
                let dist2 = x * x + y * y;
                let c3 = (dist2 - self.a2 * self.a2 - self.a3 * self.a3) / (2.0 * self.a2 * self.a3);
                if c3.abs() > 1.0 + 1e-12 {
                    continue;
                }
                let base3 = c3.clamp(-1.0, 1.0).acos();
                for q3 in [base3, -base3] {
                    let q2 = -y.atan2(-x) + (self.a3 * q3.sin() / dist2.sqrt()).clamp(-1.0, 1.0).asin();
                    let t34 = inverse_h(&(self.link_transform(1, q2) * self.link_transform(2, q3))) * t14;
                    let q4 = t34[(1, 0)].atan2(t34[(0, 0)]);
                    out.push([q1, q2, q3, q4, q5, q6].map(wrap));
                }
            }
        }
        out
    }

    /// The solution for `pose` nearest to `current` (see [`UrModel::ranked`]); `None` when the
    /// pose is unreachable within the limits.
    pub fn nearest(&self, pose: &Isometry3<f64>, current: &Joints, limits: &[(f64, f64); 6]) -> Option<Joints> {
        self.ranked(pose, current, limits).into_iter().next()
    }

    /// Every solution for `pose` whose joints, each taken as the 2π-equivalent nearest to the
    /// current angle, lie within `limits`, nearest first by [`joint_cost`].
    pub fn ranked(&self, pose: &Isometry3<f64>, current: &Joints, limits: &[(f64, f64); 6]) -> Vec<Joints> {
        let mut out: Vec<Joints> = self
            .inverse(pose, current[5])
            .into_iter()
            .filter_map(|q| {
                let mut near = [0.0; 6];
                for i in 0..6 {
                    near[i] = current[i] + wrap(q[i] - current[i]);
                    if !(limits[i].0..=limits[i].1).contains(&near[i]) {
                        return None;
                    }
                }
                Some(near)
            })
            .collect();
        out.sort_by(|a, b| joint_cost(a, current).total_cmp(&joint_cost(b, current)));
        out
    }
}

/// How far apart two configurations are: squared joint differences, the base, shoulder and
/// elbow weighted 4× because they swing the whole arm.
pub fn joint_cost(a: &Joints, b: &Joints) -> f64 {
    const WEIGHT: [f64; 6] = [4.0, 4.0, 4.0, 1.0, 1.0, 1.0];
    (0..6).map(|i| WEIGHT[i] * (a[i] - b[i]).powi(2)).sum()
}

/// The largest absolute joint difference.
pub fn max_step(a: &Joints, b: &Joints) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// A pose written as UR does: `[x, y, z, rx, ry, rz]`, metres and a rotation vector (radians).
pub fn pose_from_ur(p: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(p[3], p[4], p[5])),
    )
}

/// The UR form `[x, y, z, rx, ry, rz]` of a pose.
pub fn pose_to_ur(pose: &Isometry3<f64>) -> [f64; 6] {
    let t = pose.translation.vector;
    let r = pose.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// An angle in (−π, π].
pub fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI {
        y + 2.0 * PI
    } else {
        y
    }
}

fn inverse_h(m: &Matrix4<f64>) -> Matrix4<f64> {
    let r = m.fixed_view::<3, 3>(0, 0).transpose();
    let t = -(r * m.fixed_view::<3, 1>(0, 3));
    let mut inv = Matrix4::identity();
    inv.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    inv.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
    inv
}

pub(crate) fn to_isometry(m: &Matrix4<f64>) -> Isometry3<f64> {
    // A product of DH transforms is a rotation up to rounding, so it is read directly (Shepperd's
    // method) and renormalised. `Rotation3::from_matrix` fits one iteratively from the identity
    // and stalls at half turns: the tool pointing straight down came back unrotated.
    let r = Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
    let q = UnitQuaternion::new_normalize(*UnitQuaternion::from_rotation_matrix(&r).quaternion());
    Isometry3::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), q)
}
