//! Counters of the work a render did, so that "a scene pays only for what it uses" can be seen.

use std::ops::AddAssign;

/// Per-render work counters (summed over threads).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Camera samples taken.
    pub samples: u64,
    /// Rays from the camera.
    pub camera_rays: u64,
    /// Reflected and transmitted rays (and path-tracing bounces).
    pub secondary_rays: u64,
    /// Shadow rays.
    pub shadow_rays: u64,
    /// Lens points drawn (thin lens only).
    pub lens_samples: u64,
    /// Shutter times drawn (moving scenes only).
    pub time_samples: u64,
    /// Directions drawn in a sphere light's cone.
    pub cone_samples: u64,
    /// Gloss or translucency lobe directions drawn.
    pub lobe_samples: u64,
    /// Ray-triangle tests.
    pub triangle_tests: u64,
    /// Non-finite sample values replaced by zero before reaching the film.
    pub nonfinite_samples: u64,
    /// Rays traced by photons (photon integrator).
    pub photon_rays: u64,
    /// Photons emitted (photon integrator).
    pub photons: u64,
    /// Light paths traced for the path tracer's caustics (`integrator::light_tracer`).
    pub light_paths: u64,
    /// Rays those light paths traced, their camera connections included.
    pub light_path_rays: u64,
}

impl Stats {
    /// All rays traced.
    #[must_use]
    pub fn rays(&self) -> u64 {
        self.camera_rays + self.secondary_rays + self.shadow_rays + self.photon_rays + self.light_path_rays
    }
}

impl AddAssign for Stats {
    fn add_assign(&mut self, o: Self) {
        self.samples += o.samples;
        self.camera_rays += o.camera_rays;
        self.secondary_rays += o.secondary_rays;
        self.shadow_rays += o.shadow_rays;
        self.lens_samples += o.lens_samples;
        self.time_samples += o.time_samples;
        self.cone_samples += o.cone_samples;
        self.lobe_samples += o.lobe_samples;
        self.triangle_tests += o.triangle_tests;
        self.nonfinite_samples += o.nonfinite_samples;
        self.photon_rays += o.photon_rays;
        self.photons += o.photons;
        self.light_paths += o.light_paths;
        self.light_path_rays += o.light_path_rays;
    }
}
