//! Small geometric helpers: orthonormal frames, reflection, refraction, ray offsets.

use glam::Vec3A;

/// An orthonormal frame (s, t, n).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// First tangent.
    pub s: Vec3A,
    /// Second tangent.
    pub t: Vec3A,
    /// The axis (normal or lobe axis).
    pub n: Vec3A,
}

impl Frame {
    /// A frame around unit `n` without branches on near-parallel axes (Duff et al. 2017).
    #[inline]
    #[must_use]
    pub fn from_z(n: Vec3A) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3A::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3A::new(b, sign + n.y * n.y * a, -n.y);
        Self { s, t, n }
    }

    /// Local (x, y, z) to world.
    #[inline]
    #[must_use]
    pub fn to_world(&self, v: Vec3A) -> Vec3A {
        self.s * v.x + self.t * v.y + self.n * v.z
    }

    /// World to local.
    #[inline]
    #[must_use]
    pub fn to_local(&self, v: Vec3A) -> Vec3A {
        Vec3A::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
}

/// Mirror reflection of incoming direction `d` (pointing at the surface) about unit normal `n`.
#[inline]
#[must_use]
pub fn reflect(d: Vec3A, n: Vec3A) -> Vec3A {
    d - 2.0 * d.dot(n) * n
}

/// Refraction of `d` (unit, pointing at the surface) through unit normal `n` facing `d`'s side
/// (`d·n < 0`), with `eta` = n_incident / n_transmitted. `None` on total internal reflection.
#[inline]
#[must_use]
pub fn refract(d: Vec3A, n: Vec3A, eta: f32) -> Option<Vec3A> {
    let cos_i = -d.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * d + (eta * cos_i - cos_t) * n).normalize())
}

/// Unpolarised Fresnel reflectance of a dielectric interface for `cos_i` > 0 and relative
/// index `eta` = n_incident / n_transmitted (1 on total internal reflection).
#[must_use]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// Distance by which a new ray leaves a surface at `p` to escape its own rounding error: grows
/// with the magnitude of the coordinates (f32 has 24 bits; 2^-16 relative covers the hit error).
#[inline]
#[must_use]
pub fn offset_scale(p: Vec3A) -> f32 {
    1e-4 + p.abs().max_element() * (1.0 / 65536.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_orthonormal_for_every_axis() {
        for n in [
            Vec3A::Z,
            -Vec3A::Z,
            Vec3A::X,
            Vec3A::new(0.0, -1e-8, -1.0).normalize(),
            Vec3A::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let f = Frame::from_z(n);
            assert!(f.s.dot(f.t).abs() < 1e-6 && f.s.dot(n).abs() < 1e-6 && f.t.dot(n).abs() < 1e-6);
            assert!((f.s.length() - 1.0).abs() < 1e-6 && (f.t.length() - 1.0).abs() < 1e-6);
            let v = Vec3A::new(0.3, -0.5, 0.8);
            assert!((f.to_local(f.to_world(v)) - v).length() < 1e-6);
        }
    }

    #[test]
    fn refraction_obeys_snell_and_reports_tir() {
        let d = Vec3A::new(0.6, -0.8, 0.0);
        let t = refract(d, Vec3A::Y, 1.0 / 1.5).unwrap();
        assert!((t.x - 0.6 / 1.5).abs() < 1e-6);
        assert_eq!(refract(d, Vec3A::Y, 1.0).unwrap(), d);
        assert!(refract(Vec3A::new(0.9, -0.435_889_9, 0.0), Vec3A::Y, 1.5).is_none());
        assert!((fresnel_dielectric(1.0, 1.0 / 1.5) - 0.04).abs() < 1e-6);
        assert_eq!(fresnel_dielectric(0.1, 1.5), 1.0);
    }
}
