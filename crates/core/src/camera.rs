//! Pinhole and thin-lens camera (Cook 1984; conventions of `shared/peers`: planar focus).

use crate::sampling::warp::{concentric_disk, regular_polygon};
use glam::{DVec2, Vec2, Vec3A};

/// A perspective camera with an optional thin lens and a shutter interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Lens centre.
    pub position: Vec3A,
    /// Unit view direction.
    pub forward: Vec3A,
    /// Unit right vector (`forward × up`).
    pub right: Vec3A,
    /// Unit true up (`right × forward`).
    pub up: Vec3A,
    /// tan(vfov / 2).
    pub tan_half_vfov: f32,
    /// Lens radius in world units (0 = pinhole): of the disk, or of the circle through the
    /// corners of a polygonal aperture.
    pub aperture_radius: f32,
    /// Straight aperture blades (0 = a round aperture; else at least 3).
    pub aperture_blades: u32,
    /// Angle of the first corner of a polygonal aperture, radians from the camera's right.
    pub aperture_rotation: f32,
    /// Distance of the plane in focus along `forward`.
    pub focus_distance: f32,
    /// Shutter open time.
    pub shutter_open: f32,
    /// Shutter close time.
    pub shutter_close: f32,
}

impl Camera {
    /// Whether the lens needs sampling.
    #[must_use]
    pub fn has_lens(&self) -> bool {
        self.aperture_radius > 0.0
    }

    /// Direction through continuous image point `(px, py)` of a `w × h` image (row 0 on top),
    /// not normalised: `forward + sx·right + sy·up`.
    #[inline]
    #[must_use]
    pub fn pinhole_dir(&self, px: f32, py: f32, w: u32, h: u32) -> Vec3A {
        self.dir_through(&self.raster(w, h), px, py)
    }

    /// [`Camera::pinhole_dir`] with the raster map of the image.
    #[inline]
    fn dir_through(&self, r: &Raster, px: f32, py: f32) -> Vec3A {
        self.forward + (px * r.sx + r.ox) * self.right + (py * r.sy + r.oy) * self.up
    }

    /// The affine map from raster coordinates of a `w × h` image to the image plane at unit
    /// distance, for [`Camera::ray_through`] (computed once per image, not per ray).
    #[inline]
    #[must_use]
    pub fn raster(&self, w: u32, h: u32) -> Raster {
        let ax = self.tan_half_vfov * (w as f32 / h as f32);
        Raster { sx: 2.0 * ax / w as f32, ox: -ax, sy: -2.0 * self.tan_half_vfov / h as f32, oy: self.tan_half_vfov }
    }

    /// The ray through image point `(px, py)` of the image with raster map `r` and lens sample
    /// `u_lens` (ignored for a pinhole): from lens point `a` towards
    /// `position + d·focus/(d·forward)` on the focal plane.
    #[inline]
    #[must_use]
    pub fn ray_through(&self, r: &Raster, px: f32, py: f32, u_lens: Vec2) -> (Vec3A, Vec3A) {
        let d = self.dir_through(r, px, py);
        if !self.has_lens() {
            return (self.position, d.normalize());
        }
        // d·forward = 1 by construction, so the focal point is position + d·focus.
        let focus = self.position + d * self.focus_distance;
        let l = self.lens_point(u_lens) * self.aperture_radius;
        let origin = self.position + l.x * self.right + l.y * self.up;
        let dir = (focus - origin).normalize();
        (origin, if dir.is_finite() { dir } else { d.normalize() })
    }

    /// The point on the focal plane that every lens ray through image point `(px, py)` passes.
    #[inline]
    #[must_use]
    pub fn focus_point(&self, r: &Raster, px: f32, py: f32) -> Vec3A {
        self.position + self.dir_through(r, px, py) * self.focus_distance
    }

    /// Uniform point of the aperture shape at unit radius for lens sample `u`.
    #[inline]
    #[must_use]
    pub fn lens_point(&self, u: Vec2) -> Vec2 {
        if self.aperture_blades == 0 {
            concentric_disk(u)
        } else {
            regular_polygon(self.aperture_blades, self.aperture_rotation, u)
        }
    }

    /// Area of the aperture (the disk, or the polygon inscribed in it).
    #[must_use]
    pub fn lens_area(&self) -> f32 {
        let r2 = self.aperture_radius * self.aperture_radius;
        if self.aperture_blades == 0 {
            std::f32::consts::PI * r2
        } else {
            let n = self.aperture_blades as f32;
            0.5 * n * (std::f32::consts::TAU / n).sin() * r2
        }
    }

    /// Whether lens point `l` (world units along `right` and `up` from the centre) lies on the
    /// aperture: within the radius, and for a polygon inside the edge of its sector.
    #[must_use]
    pub fn lens_contains(&self, l: Vec2) -> bool {
        let r = self.aperture_radius;
        if l.length_squared() > r * r {
            return false;
        }
        if self.aperture_blades == 0 {
            return true;
        }
        let n = self.aperture_blades as f32;
        let step = std::f32::consts::TAU / n;
        let k = ((l.y.atan2(l.x) - self.aperture_rotation) / step).floor();
        let normal = self.aperture_rotation + (k + 0.5) * step;
        l.dot(Vec2::new(normal.cos(), normal.sin())) <= r * (0.5 * step).cos()
    }

    /// Depth along `forward` of a world point.
    #[must_use]
    pub fn depth_of(&self, p: Vec3A) -> f32 {
        (p - self.position).dot(self.forward)
    }
}

/// Raster to image plane: `sx = px·sx + ox`, `sy = py·sy + oy` (see [`Camera::raster`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Raster {
    sx: f32,
    ox: f32,
    sy: f32,
    oy: f32,
}

impl Raster {
    /// Image-plane coordinates at unit distance (u along `right`, v along `up`) of raster
    /// point `(px, py)`, in f64.
    #[must_use]
    pub fn image_plane(&self, px: f64, py: f64) -> (f64, f64) {
        (px * f64::from(self.sx) + f64::from(self.ox), py * f64::from(self.sy) + f64::from(self.oy))
    }

    /// The box of pixel `(x, y)` on the image plane: its lowest and highest (u, v).
    #[must_use]
    pub fn pixel_box(&self, x: u32, y: u32) -> (DVec2, DVec2) {
        let (x0, y0) = self.image_plane(f64::from(x), f64::from(y));
        let (x1, y1) = self.image_plane(f64::from(x) + 1.0, f64::from(y) + 1.0);
        (DVec2::new(x0.min(x1), y0.min(y1)), DVec2::new(x0.max(x1), y0.max(y1)))
    }

    /// Raster coordinates of image-plane point `(u, v)` (the inverse of the map).
    #[must_use]
    pub fn to_raster(&self, u: f32, v: f32) -> (f32, f32) {
        ((u - self.ox) / self.sx, (v - self.oy) / self.sy)
    }
}
