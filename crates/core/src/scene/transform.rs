//! Placement of objects and included files: scale, then rotate, then translate, as one affine
//! map applied to points, directions and normals at build time (the BVH sees world-space
//! shapes, so a transform costs nothing per ray).

use super::desc::{Rotate, Scale, V3};
use glam::{Affine3A, Mat3A, Quat, Vec3A};

/// An affine placement with what its normals need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// The map of points.
    pub m: Affine3A,
    /// Inverse transpose of the linear part, or `None` when the linear part is a multiple of
    /// the identity (normals keep their direction; skipping it keeps such meshes' normals bit
    /// for bit what they were before transforms existed).
    normal: Option<Mat3A>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::from_affine(Affine3A::IDENTITY)
    }
}

impl Transform {
    /// A transform from its matrix (must be invertible).
    #[must_use]
    pub fn from_affine(m: Affine3A) -> Self {
        let l = m.matrix3;
        let s = l.x_axis.x;
        let uniform = l.x_axis == Vec3A::new(s, 0.0, 0.0)
            && l.y_axis == Vec3A::new(0.0, s, 0.0)
            && l.z_axis == Vec3A::new(0.0, 0.0, s);
        Self { m, normal: (!uniform).then(|| l.inverse().transpose()) }
    }

    /// `scale`, then `rotate`, then `translate` (each optional). Errors are messages for the
    /// key named first in the pair.
    pub fn from_parts(
        translate: Option<V3>,
        rotate: Option<&Rotate>,
        scale: Option<Scale>,
    ) -> Result<Self, (&'static str, String)> {
        let s = match scale {
            None => Vec3A::ONE,
            Some(Scale::Uniform(s)) if s.is_finite() && s > 0.0 => Vec3A::splat(s),
            Some(Scale::Uniform(s)) => return Err(("scale", format!("must be a number > 0, got {s}"))),
            Some(Scale::Axes(a)) if a.iter().all(|x| x.is_finite() && *x != 0.0) => Vec3A::from_array(a),
            Some(Scale::Axes(a)) => {
                return Err(("scale", format!("components must be finite and non-zero, got {a:?}")));
            }
        };
        let q = match rotate {
            None => None,
            Some(r) => Some(r.quat().ok_or_else(|| ("rotate", "must be finite (a quaternion also non-zero)".into()))?),
        };
        let t = match translate {
            None => Vec3A::ZERO,
            Some(t) if t.iter().all(|x| x.is_finite()) => Vec3A::from_array(t),
            Some(t) => return Err(("translate", format!("must be finite, got {t:?}"))),
        };
        let linear = match q {
            None => Mat3A::from_diagonal(s.into()),
            Some(q) => Mat3A::from_quat(q) * Mat3A::from_diagonal(s.into()),
        };
        Ok(Self::from_affine(Affine3A::from_mat3_translation(linear.into(), t.into())))
    }

    /// `self` after `inner`: a point goes through `inner` first (a child node in its parent).
    #[must_use]
    pub fn after(&self, inner: &Transform) -> Self {
        if *inner == Self::default() {
            return *self;
        }
        Self::from_affine(self.m * inner.m)
    }

    /// A point.
    #[inline]
    #[must_use]
    pub fn point(&self, p: Vec3A) -> Vec3A {
        self.m.transform_point3a(p)
    }

    /// A direction or an edge (no translation).
    #[inline]
    #[must_use]
    pub fn vector(&self, v: Vec3A) -> Vec3A {
        self.m.transform_vector3a(v)
    }

    /// A normal, unnormalised (inverse transpose; unchanged for a uniform scale).
    #[inline]
    #[must_use]
    pub fn normal(&self, n: Vec3A) -> Vec3A {
        self.normal.map_or(n, |m| m * n)
    }

    /// The matrix taking normals to the placed space (up to length: the identity for a
    /// uniform scale).
    #[must_use]
    pub fn normal_matrix(&self) -> Mat3A {
        self.normal.unwrap_or(Mat3A::IDENTITY)
    }

    /// Whether the map mirrors (negative determinant): triangle winding flips, so builders
    /// swap two vertices to keep the geometric normal pointing out.
    #[must_use]
    pub fn mirrors(&self) -> bool {
        self.m.matrix3.determinant() < 0.0
    }

    /// The factor a sphere's radius scales by, if the linear part is a rotation times a
    /// uniform scale (else a sphere would become an ellipsoid).
    #[must_use]
    pub fn uniform_scale(&self) -> Option<f32> {
        let l = self.m.matrix3;
        let (a, b, c) = (l.x_axis.length(), l.y_axis.length(), l.z_axis.length());
        let tol = 1e-4 * a;
        let orthogonal = l.x_axis.dot(l.y_axis).abs() <= tol * a
            && l.y_axis.dot(l.z_axis).abs() <= tol * a
            && l.x_axis.dot(l.z_axis).abs() <= tol * a;
        ((a - b).abs() <= tol && (a - c).abs() <= tol && orthogonal).then_some(a)
    }
}

impl Rotate {
    /// The rotation as a unit quaternion; `None` if not finite (or a zero quaternion).
    #[must_use]
    pub fn quat(&self) -> Option<Quat> {
        let q = match *self {
            // About x first, then y, then z, all fixed axes.
            Rotate::Degrees([x, y, z]) => {
                Quat::from_rotation_z(z.to_radians())
                    * Quat::from_rotation_y(y.to_radians())
                    * Quat::from_rotation_x(x.to_radians())
            }
            Rotate::Quaternion(q) => {
                let v = glam::Vec4::from_array(q).try_normalize()?;
                Quat::from_vec4(v)
            }
            Rotate::AxisAngle { axis, angle } => {
                Quat::from_axis_angle(Vec3A::from_array(axis).try_normalize()?.into(), angle.to_radians())
            }
        };
        q.is_finite().then_some(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_compose_scale_then_rotate_then_translate() {
        let r = Rotate::Degrees([0.0, 0.0, 90.0]);
        let t = Transform::from_parts(Some([1.0, 0.0, 0.0]), Some(&r), Some(Scale::Uniform(2.0))).unwrap();
        let p = t.point(Vec3A::X);
        assert!((p - Vec3A::new(1.0, 2.0, 0.0)).length() < 1e-6, "{p}");
        assert_eq!(t.uniform_scale().map(|s| (s * 1e4).round()), Some(2e4));
        let q = Rotate::Quaternion([0.0, 0.0, (0.5f32).sqrt(), (0.5f32).sqrt()]).quat().unwrap();
        let a = Rotate::AxisAngle { axis: [0.0, 0.0, 2.0], angle: 90.0 }.quat().unwrap();
        assert!(q.angle_between(r.quat().unwrap()) < 1e-5 && a.angle_between(q) < 1e-5);
    }

    #[test]
    fn normals_follow_the_inverse_transpose_and_mirrors_are_found() {
        let t = Transform::from_parts(None, None, Some(Scale::Axes([2.0, 1.0, 1.0]))).unwrap();
        // The plane x = y has normal (1, -1, 0); stretched along x it becomes x = 2y.
        let n = t.normal(Vec3A::new(1.0, -1.0, 0.0)).normalize();
        let on_plane = t.vector(Vec3A::new(1.0, 1.0, 0.0));
        assert!(n.dot(on_plane).abs() < 1e-6);
        assert!(t.uniform_scale().is_none() && !t.mirrors());
        let m = Transform::from_parts(None, None, Some(Scale::Axes([-1.0, 1.0, 1.0]))).unwrap();
        assert!(m.mirrors());
        assert!(Transform::from_parts(None, None, Some(Scale::Uniform(0.0))).is_err());
    }
}
