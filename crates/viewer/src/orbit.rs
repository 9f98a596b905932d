//! Mouse camera control on the scene description: orbit around `look_at`, pan, dolly zoom.

use glam::{Quat, Vec3};
use penumbra_core::scene::CameraDesc;

/// Radians of orbit per point of mouse drag.
pub const ORBIT_RAD_PER_POINT: f32 = 0.008;

fn v(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

/// Camera frame of a description: (forward, right, up), or `None` when degenerate.
fn frame(c: &CameraDesc) -> Option<(Vec3, Vec3, Vec3)> {
    let forward = (v(c.look_at) - v(c.position)).try_normalize()?;
    let right = forward.cross(v(c.up)).try_normalize()?;
    Some((forward, right, right.cross(forward)))
}

/// Orbits the camera around `look_at`: `yaw` about the up vector, `pitch` about the right
/// vector (radians), keeping the view from flipping over the poles.
pub fn orbit(c: &mut CameraDesc, yaw: f32, pitch: f32) {
    let (Some(_), Some(world_up)) = (frame(c), v(c.up).try_normalize()) else {
        return;
    };
    let target = v(c.look_at);
    let offset = v(c.position) - target;
    let mut rotated = Quat::from_axis_angle(world_up, -yaw) * offset;
    // Pitch, limited so the angle between the offset and the up vector stays in [2°, 178°].
    let right = (target - (target + rotated)).cross(world_up).try_normalize();
    if let Some(right) = right {
        let angle = rotated.angle_between(world_up);
        let limit = 2f32.to_radians();
        let new_angle = (angle + pitch).clamp(limit, std::f32::consts::PI - limit);
        // A positive rotation about `right` tilts the offset away from `up`.
        rotated = Quat::from_axis_angle(right, new_angle - angle) * rotated;
    }
    if rotated.is_finite() {
        c.position = (target + rotated).to_array();
    }
}

/// Pans the camera and its target in the image plane by `(dx, dy)` fractions of the image
/// height (so a drag across the image moves the scene with the cursor at the target's depth).
pub fn pan(c: &mut CameraDesc, dx: f32, dy: f32) {
    let Some((forward, right, up)) = frame(c) else {
        return;
    };
    let dist = (v(c.look_at) - v(c.position)).length();
    let half_height = dist * (c.vfov_deg.to_radians() / 2.0).tan();
    let shift = (-dx * right + dy * up) * 2.0 * half_height;
    let _ = forward;
    if shift.is_finite() {
        c.position = (v(c.position) + shift).to_array();
        c.look_at = (v(c.look_at) + shift).to_array();
    }
}

/// Moves the camera towards (`factor < 1`) or away from (`factor > 1`) `look_at`.
pub fn zoom(c: &mut CameraDesc, factor: f32) {
    let target = v(c.look_at);
    let offset = v(c.position) - target;
    let len = offset.length();
    if !(factor.is_finite() && factor > 0.0 && len > 0.0) {
        return;
    }
    let new_len = (len * factor).clamp(1e-2, 1e4);
    c.position = (target + offset * (new_len / len)).to_array();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> CameraDesc {
        CameraDesc {
            position: [0.0, 1.0, 5.0],
            look_at: [0.0, 1.0, 0.0],
            up: [0.0, 1.0, 0.0],
            vfov_deg: 40.0,
            aperture_radius: None,
            f_number: None,
            focus_distance: None,
            aperture_blades: None,
            aperture_rotation_deg: None,
            shutter_open: 0.0,
            shutter_close: 0.0,
        }
    }

    fn dist(c: &CameraDesc) -> f32 {
        (v(c.position) - v(c.look_at)).length()
    }

    #[test]
    fn orbit_keeps_distance_and_target() {
        let mut c = cam();
        orbit(&mut c, 0.7, 0.3);
        assert!((dist(&c) - 5.0).abs() < 1e-4);
        assert_eq!(c.look_at, [0.0, 1.0, 0.0]);
        assert!(c.position[0].abs() > 0.5);
        assert!(c.position[1] < 1.0, "positive pitch lowers the camera");
    }

    #[test]
    fn orbit_stops_at_the_pole() {
        let mut c = cam();
        for _ in 0..100 {
            orbit(&mut c, 0.0, -0.5);
        }
        assert!(frame(&c).is_some(), "camera became degenerate: {:?}", c.position);
        assert!((dist(&c) - 5.0).abs() < 1e-3);
    }

    #[test]
    fn pan_moves_both_and_zoom_clamps() {
        let mut c = cam();
        pan(&mut c, 0.5, 0.0);
        assert!(c.position[0] < 0.0 && c.look_at[0] < 0.0);
        zoom(&mut c, 0.0);
        zoom(&mut c, f32::NAN);
        zoom(&mut c, 1e-9);
        assert!((dist(&c) - 1e-2).abs() < 1e-4);
    }
}
