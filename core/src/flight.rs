//! Flight kinematics (paper section III.A) and the one boundary between the paper's angle
//! conventions and REP 103.
//!
//! World frame: ENU = arena axes (X east, Y north, Z up). Body frame: FLU (x forward along the nose,
//! y out of the left wing, z up). Attitude is a unit quaternion body->world; it is the canonical state
//! (it is what the sim publishes in odometry, so a controller on the other side of DDS derives exactly
//! the same inputs).
//!
//! Paper conventions: + yaw = nose right, + pitch = nose up, + roll = right wing down. In FLU, a positive
//! rotation about +z turns the nose left, about +y pitches the nose down, about +x lowers the right
//! wing; the signs are converted in one place, [`kernel::paper_to_flu_rad`], which [`paper_to_flu`]
//! and the batched path call.
//!
//! Transcendental functions come from `libm` (a pure-Rust port of musl's libm) so results are the same
//! bits on every platform, unlike the platform libm behind `f64::sin`.

use glam::{DQuat, DVec3};

use crate::kernel::{self, Quat, V3};

/// Body-axis rotation rates in the paper's convention, degrees per step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PaperRotation {
    /// + nose right.
    pub yaw_deg: f64,
    /// + nose up.
    pub pitch_deg: f64,
    /// + right wing down.
    pub roll_deg: f64,
}

/// Rotation angles about the FLU body axes (right-handed, radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluRotation {
    pub about_x_rad: f64,
    pub about_y_rad: f64,
    pub about_z_rad: f64,
}

/// The one conversion from the paper's signs to FLU body rotations.
pub fn paper_to_flu(r: PaperRotation) -> FluRotation {
    let (about_x_rad, about_y_rad, about_z_rad) = kernel::paper_to_flu_rad(r.yaw_deg, r.pitch_deg, r.roll_deg);
    FluRotation { about_x_rad, about_y_rad, about_z_rad }
}

pub fn deg_to_rad(deg: f64) -> f64 {
    deg * (core::f64::consts::PI / 180.0)
}

pub fn rad_to_deg(rad: f64) -> f64 {
    rad * (180.0 / core::f64::consts::PI)
}

/// Quaternion for a rotation of `angle_rad` about a unit axis, built with libm's sin/cos.
fn axis_quat(axis: DVec3, angle_rad: f64) -> DQuat {
    let (s, c) = libm::sincos(angle_rad * 0.5);
    DQuat::from_xyzw(axis.x * s, axis.y * s, axis.z * s, c)
}

/// Attitude whose nose points horizontally at `heading_rad` (counter-clockwise from +X), level.
pub fn level_attitude(heading_rad: f64) -> DQuat {
    axis_quat(DVec3::Z, heading_rad)
}

/// Apply one step's body rotations: yaw first, then pitch, then roll, each about the body axes as
/// they stand after the previous one (intrinsic z-y-x). Renormalised so the attitude never drifts.
/// The arithmetic is [`kernel::rotate_body`], which serves angles up to 90 degrees (the settings
/// cap `max_turn_deg` there).
pub fn rotate_body(attitude: DQuat, r: FluRotation) -> DQuat {
    kernel::rotate_body(attitude.into(), r.about_x_rad, r.about_y_rad, r.about_z_rad).into()
}

/// Body axes in world coordinates: (forward, left, up).
pub fn body_axes(attitude: DQuat) -> (DVec3, DVec3, DVec3) {
    let q = Quat::from(attitude);
    let axis = |x, y, z| DVec3::from(q.rotate(V3::splat(x, y, z)));
    (axis(1.0, 0.0, 0.0), axis(0.0, 1.0, 0.0), axis(0.0, 0.0, 1.0))
}

/// Pitch in the paper's sense, degrees in [-90, 90], + nose up.
pub fn pitch_deg(forward: DVec3) -> f64 {
    rad_to_deg(libm::asin(forward.z.clamp(-1.0, 1.0)))
}

/// Roll in the paper's sense, degrees in [-180, 180], + right wing down (left wing up).
pub fn roll_deg(left: DVec3, up: DVec3) -> f64 {
    rad_to_deg(libm::atan2(left.z, up.z))
}

/// Heading of the nose projected on the ground, degrees counter-clockwise from +X (ENU yaw).
pub fn heading_deg(forward: DVec3) -> f64 {
    rad_to_deg(libm::atan2(forward.y, forward.x))
}

/// Table II's psi: the angle from the nose (projected on the ground plane) to the target (projected
/// likewise), degrees in [0, 360), 0 when heading at the target, increasing counter-clockwise.
/// A vertical nose has no ground projection; then psi is measured from +X (atan2(0, 0) = 0).
pub fn horizontal_angle_deg(forward: DVec3, position: DVec3, target: DVec3) -> f64 {
    let to_target = target - position;
    let cross = forward.x * to_target.y - forward.y * to_target.x;
    let dot = forward.x * to_target.x + forward.y * to_target.y;
    let psi = rad_to_deg(libm::atan2(cross, dot));
    let wrapped = if psi < 0.0 { psi + 360.0 } else { psi };
    // -0.0 + 360 and tiny negatives rounding to 360.0 must stay inside [0, 360).
    if wrapped >= 360.0 {
        0.0
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn positive_paper_yaw_turns_nose_right() {
        // Heading north (+Y); nose right is east (+X).
        let q = rotate_body(level_attitude(deg_to_rad(90.0)), paper_to_flu(PaperRotation { yaw_deg: 1.0, ..Default::default() }));
        let (f, _, _) = body_axes(q);
        assert!(f.x > 0.0, "nose moved towards east: {f}");
        assert!(close(heading_deg(f), 89.0));
    }

    #[test]
    fn positive_paper_pitch_raises_nose() {
        let q = rotate_body(level_attitude(0.0), paper_to_flu(PaperRotation { pitch_deg: 1.0, ..Default::default() }));
        let (f, l, u) = body_axes(q);
        assert!(f.z > 0.0);
        assert!(close(pitch_deg(f), 1.0));
        assert!(close(roll_deg(l, u), 0.0));
    }

    #[test]
    fn positive_paper_roll_lowers_right_wing() {
        let q = rotate_body(level_attitude(0.0), paper_to_flu(PaperRotation { roll_deg: 1.0, ..Default::default() }));
        let (f, l, u) = body_axes(q);
        // Right wing is -left; it went down, so the left wing went up.
        assert!(l.z > 0.0);
        assert!(close(roll_deg(l, u), 1.0));
        assert!(close(pitch_deg(f), 0.0));
    }

    #[test]
    fn psi_is_counter_clockwise_from_nose() {
        let p = DVec3::ZERO;
        let f = DVec3::X;
        assert_eq!(horizontal_angle_deg(f, p, DVec3::new(10.0, 0.0, 50.0)), 0.0);
        assert!(close(horizontal_angle_deg(f, p, DVec3::new(0.0, 10.0, 0.0)), 90.0));
        assert!(close(horizontal_angle_deg(f, p, DVec3::new(0.0, -10.0, 0.0)), 270.0));
        assert!(close(horizontal_angle_deg(f, p, DVec3::new(-10.0, 0.0, 0.0)), 180.0));
        // Pitch does not matter: the nose is projected on the ground.
        let pitched = DVec3::new(0.5, 0.0, 0.8).normalize();
        assert!(close(horizontal_angle_deg(pitched, p, DVec3::new(10.0, 10.0, 0.0)), 45.0));
        let tiny_negative = horizontal_angle_deg(f, p, DVec3::new(10.0, -1e-300, 0.0));
        assert!((0.0..360.0).contains(&tiny_negative));
    }

    #[test]
    fn attitude_stays_unit_after_many_steps() {
        let mut q = level_attitude(0.3);
        for i in 0..10_000 {
            let s = (i % 7) as f64 / 7.0 - 0.5;
            q = rotate_body(q, paper_to_flu(PaperRotation { yaw_deg: s, pitch_deg: -s, roll_deg: 0.9 }));
        }
        assert!((q.length() - 1.0).abs() < 1e-12);
    }
}
