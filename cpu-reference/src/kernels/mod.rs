//! The reference twins of `shaders/*.comp`, one module per shader.

pub mod fabrik;
pub mod project;
pub mod score;
pub mod surface;
pub mod unproject;

/// A perspective camera as the kernels read it, for the kernels' unit
/// tests (the data model's `Camera::to_gpu` builds the real ones).
#[cfg(test)]
pub(crate) fn test_camera(
    eye: glam::Vec3,
    target: glam::Vec3,
    fov_y: f32,
    viewport: glam::Vec2,
) -> crate::layout::CameraGpu {
    use glam::{Mat4, Vec4};
    let view = Mat4::look_at_rh(eye, target, glam::Vec3::Y);
    let view_proj = Mat4::perspective_rh(fov_y, viewport.x / viewport.y, 0.01, 1000.0) * view;
    crate::layout::CameraGpu {
        view_proj,
        inv_view_proj: view_proj.inverse(),
        eye: eye.extend(1.0),
        forward: (target - eye).normalize().extend(0.0),
        viewport: Vec4::new(viewport.x, viewport.y, 0.0, 0.0),
    }
}
