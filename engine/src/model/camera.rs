//! Cameras: view, projection and viewport; world → pixel, pixel → ray.
//!
//! Conventions: right-handed, Y up, Vulkan clip depth 0..1,
//! pixels with the origin top-left and y down.

use crate::model::clip::Clip;
use crate::model::rig::Rig;
use croquis_reference::kernels::project::project_point;
use croquis_reference::layout::{CameraGpu, ScreenPoint};
use glam::{Mat4, Vec2, Vec3, Vec4, Vec4Swizzles};
use serde::{Deserialize, Serialize};

/// How a camera maps view space to clip space.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum Projection {
    /// Pinhole camera.
    Perspective {
        /// Vertical field of view (radians).
        fov_y: f32,
        /// Near plane distance (metres, > 0).
        near: f32,
        /// Far plane distance (metres, > near).
        far: f32,
    },
    /// Parallel projection.
    Orthographic {
        /// Height of the view volume (metres).
        height: f32,
        /// Near plane distance.
        near: f32,
        /// Far plane distance.
        far: f32,
    },
}

/// A camera at one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// World → view transform.
    pub view: Mat4,
    /// View → clip.
    pub projection: Projection,
    /// Viewport size in pixels.
    pub viewport: Vec2,
}

/// A ray in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point (on the near plane).
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
}

/// A plane `{p : normal · p = offset}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vec3,
    /// Signed distance from the origin along `normal`.
    pub offset: f32,
}

impl Plane {
    /// The plane through `point` with the given normal (normalised here).
    pub fn through(point: Vec3, normal: Vec3) -> Self {
        let normal = normal.normalize_or_zero();
        Self {
            normal,
            offset: normal.dot(point),
        }
    }
}

impl Ray {
    /// Where the ray meets the plane, with its ray parameter; `None` when
    /// the ray is parallel to the plane.
    pub fn intersect(&self, plane: &Plane) -> Option<(Vec3, f32)> {
        // The unprojection kernel's intersection is the one implementation.
        let on_plane = plane.normal * plane.offset;
        croquis_reference::kernels::unproject::ray_plane(
            self.origin,
            self.dir,
            on_plane,
            plane.normal,
        )
    }
}

/// Why a camera cannot be used: it would project every point to NaN or to
/// one pixel, and every tool reading it would give a silently wrong answer.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// The viewport is empty or not finite.
    #[error("camera viewport {0}×{1} px must be finite and positive")]
    Viewport(f32, f32),
    /// The field of view is not in (0, π).
    #[error("camera field of view {0} rad must be in (0, π)")]
    FieldOfView(f32),
    /// The orthographic view height is not finite and positive.
    #[error("orthographic view height {0} must be finite and positive")]
    Height(f32),
    /// The clipping planes are not 0 < near < far (finite).
    #[error("camera clipping planes near {near}, far {far} must be finite with 0 < near < far (orthographic: near < far)")]
    Planes {
        /// Near plane distance.
        near: f32,
        /// Far plane distance.
        far: f32,
    },
    /// The view matrix is not finite or not invertible.
    #[error("camera view matrix is not finite or not invertible")]
    View,
}

impl Camera {
    /// Checks the camera can project: finite positive viewport, a field of
    /// view in (0, π) (or a positive orthographic height), ordered finite
    /// clipping planes, and an invertible finite view matrix.
    pub fn check(&self) -> Result<(), CameraError> {
        let vp = self.viewport;
        if !(vp.is_finite() && vp.x > 0.0 && vp.y > 0.0) {
            return Err(CameraError::Viewport(vp.x, vp.y));
        }
        let (near, far, perspective) = match self.projection {
            Projection::Perspective { fov_y, near, far } => {
                if !(fov_y > 0.0 && fov_y < std::f32::consts::PI) {
                    return Err(CameraError::FieldOfView(fov_y));
                }
                (near, far, true)
            }
            Projection::Orthographic { height, near, far } => {
                if !(height.is_finite() && height > 0.0) {
                    return Err(CameraError::Height(height));
                }
                (near, far, false)
            }
        };
        let near_ok = if perspective {
            near > 0.0
        } else {
            near.is_finite()
        };
        if !(near_ok && far.is_finite() && near < far) {
            return Err(CameraError::Planes { near, far });
        }
        let det = self.view.determinant();
        if !(self.view.is_finite() && det.is_finite() && det.abs() > f32::EPSILON) {
            return Err(CameraError::View);
        }
        Ok(())
    }

    /// A perspective camera at `eye` looking at `target`, Y up.
    pub fn look_at(eye: Vec3, target: Vec3, fov_y: f32, viewport: Vec2) -> Self {
        Self {
            view: Mat4::look_at_rh(eye, target, Vec3::Y),
            projection: Projection::Perspective {
                fov_y,
                near: 0.01,
                far: 1000.0,
            },
            viewport,
        }
    }

    /// The projection matrix (Vulkan depth 0..1, NDC y up; the viewport
    /// transform flips y).
    pub fn projection_matrix(&self) -> Mat4 {
        let aspect = self.viewport.x / self.viewport.y;
        match self.projection {
            Projection::Perspective { fov_y, near, far } => {
                Mat4::perspective_rh(fov_y, aspect, near, far)
            }
            Projection::Orthographic { height, near, far } => {
                let (hw, hh) = (0.5 * height * aspect, 0.5 * height);
                Mat4::orthographic_rh(-hw, hw, -hh, hh, near, far)
            }
        }
    }

    /// The camera as the kernels read it.
    pub fn to_gpu(&self) -> CameraGpu {
        let view_proj = self.projection_matrix() * self.view;
        let inv_view = self.view.inverse();
        let forward = -inv_view.z_axis.xyz().normalize_or_zero();
        let eye = match self.projection {
            Projection::Perspective { .. } => inv_view.w_axis.xyz().extend(1.0),
            Projection::Orthographic { .. } => Vec4::ZERO,
        };
        CameraGpu {
            view_proj,
            inv_view_proj: view_proj.inverse(),
            eye,
            forward: forward.extend(0.0),
            viewport: Vec4::new(self.viewport.x, self.viewport.y, 0.0, 0.0),
        }
    }

    /// A camera JSON file (the CLI's, a host's), parsed and checked; the
    /// error names the file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, String> {
        let at = |e: &dyn std::fmt::Display| format!("camera {}: {e}", path.display());
        let text = std::fs::read_to_string(path).map_err(|e| at(&e))?;
        let camera: Self = serde_json::from_str(&text).map_err(|e| at(&e))?;
        camera.check().map_err(|e| at(&e))?;
        Ok(camera)
    }

    /// Projects a world point to pixels.
    pub fn world_to_screen(&self, p: Vec3) -> ScreenPoint {
        project_point(&self.to_gpu(), p)
    }

    /// The world ray through a pixel.
    pub fn screen_ray(&self, pixel: Vec2) -> Ray {
        screen_ray(&self.to_gpu(), pixel)
    }
}

/// The world ray through a pixel of a kernel camera.
pub fn screen_ray(cam: &CameraGpu, pixel: Vec2) -> Ray {
    // The unprojection kernel's per-item math is the one implementation.
    let (origin, dir) = croquis_reference::kernels::unproject::pixel_ray(cam, pixel);
    Ray {
        origin,
        dir: dir.normalize_or_zero(),
    }
}

/// A camera per frame; frames outside the track hold the nearest end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTrack {
    /// First frame the track covers.
    pub first_frame: i32,
    /// One camera per frame from `first_frame` on (never empty).
    pub cameras: Vec<Camera>,
}

impl CameraTrack {
    /// A camera that never moves.
    pub fn fixed(camera: Camera) -> Self {
        Self {
            first_frame: 0,
            cameras: vec![camera],
        }
    }

    /// The camera at `frame` (clamped to the track).
    pub fn at(&self, frame: i32) -> &Camera {
        let last = self.cameras.len().saturating_sub(1);
        let i = (frame - self.first_frame).clamp(0, last as i32) as usize;
        &self.cameras[i]
    }
}

/// A perspective camera framing every controller of `clip` over `frames`
/// from the front-right, above (a 3/4 view of the bounding box, whatever
/// the file's units), for tools that get no camera (the CLI).
pub fn framing_camera(rig: &Rig, clip: &Clip, frames: (i32, i32), viewport: Vec2) -> Camera {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    // Only frames the clip animates: a frame range from user input may be
    // near the i32 limits, and sampling past the ends repeats them anyway.
    let (first, last) = clip.frame_range().unwrap_or((0.0, 0.0));
    let frames = (
        frames.0.max(first.floor() as i32),
        frames.1.min(last.ceil() as i32),
    );
    for f in frames.0..=frames.1 {
        for p in clip.sample(rig, f as f32).world_positions(rig) {
            if p.is_finite() {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (Vec3::ZERO, Vec3::ONE);
    }
    let centre = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).length()).max(1e-3);
    let fov_y = 40f32.to_radians();
    let distance = 1.3 * radius / (0.5 * fov_y).tan();
    let dir = Vec3::new(0.45, 0.3, 1.0).normalize();
    let mut cam = Camera::look_at(centre + dir * distance, centre, fov_y, viewport);
    cam.projection = Projection::Perspective {
        fov_y,
        near: distance * 1e-3,
        far: distance * 10.0,
    };
    cam
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::look_at(
            Vec3::new(0.0, 1.0, 5.0),
            Vec3::new(0.0, 1.0, 0.0),
            0.8,
            Vec2::new(800.0, 600.0),
        )
    }

    #[test]
    fn target_projects_to_viewport_centre() {
        let s = cam().world_to_screen(Vec3::new(0.0, 1.0, 0.0));
        assert!(
            (s.pixel[0] - 400.0).abs() < 1e-3 && (s.pixel[1] - 300.0).abs() < 1e-3,
            "{s:?}"
        );
    }

    #[test]
    fn up_is_smaller_pixel_y() {
        let s = cam().world_to_screen(Vec3::new(0.0, 2.0, 0.0));
        assert!(s.pixel[1] < 300.0, "y must grow downwards: {s:?}");
    }

    #[test]
    fn screen_ray_passes_through_projected_point() {
        let c = cam();
        let p = Vec3::new(0.3, 1.4, -0.5);
        let s = c.world_to_screen(p);
        let ray = c.screen_ray(Vec2::from(s.pixel));
        let plane = Plane::through(p, c.to_gpu().forward.xyz());
        let Some((hit, _)) = ray.intersect(&plane) else {
            panic!("ray is parallel to the plane")
        };
        assert!(hit.distance(p) < 1e-4, "hit {hit} vs {p}");
    }

    #[test]
    fn behind_camera_is_flagged() {
        let s = cam().world_to_screen(Vec3::new(0.0, 1.0, 10.0));
        assert_eq!(
            s.flags,
            croquis_reference::layout::SCREEN_BEHIND,
            "point behind the eye"
        );
    }
}
