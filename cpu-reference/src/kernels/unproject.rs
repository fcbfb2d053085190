//! Kernel 1, per-frame trajectory unprojection (report §5.3):
//! the twin of `shaders/unproject.comp`.
//!
//! One work item = one edited controller at one frame of the edit interval:
//! 1. the old world position goes into the drawing space of that frame
//!    (`to_space`: global, local to a held controller, dynamic offset,
//!    camera; see `trajectory::space`);
//! 2. the camera ray through the frame's stroke point meets the plane through
//!    that position whose normal is the camera's view direction, or the
//!    lock-axis plane, or (two axes locked) the plane that contains the free
//!    axis and faces the camera most, the hit then being taken onto the axis;
//! 3. the hit goes back to world (`from_space`) and to the parent's space.
//!
//! Degenerate cases never produce NaN: the old position is kept and a flag
//! says why ([`UNPROJECT_PARALLEL`], [`UNPROJECT_BEHIND`],
//! [`UNPROJECT_BAD_FRAME`], [`UNPROJECT_NON_FINITE`], [`UNPROJECT_BAD_MODE`]).
//!
//! No square root or normalisation is used: the ray direction and plane
//! normal need not be unit length (the hit does not depend on their
//! scale), so the two backends round alike. Every sum is written out in
//! the shader's order, without fused multiply-add.

use crate::kernel::{table_count, BatchError, Kernel};
use crate::layout::{
    CameraGpu, UnprojectFrame, UnprojectItem, UnprojectOut, UnprojectParams, MODE_AXIS_LINE,
    MODE_AXIS_PLANE, MODE_CAMERA_PLANE, PARALLEL_EPS, UNPROJECT_BAD_FRAME, UNPROJECT_BAD_MODE,
    UNPROJECT_BEHIND, UNPROJECT_NON_FINITE, UNPROJECT_PARALLEL,
};
use glam::{Mat4, Vec2, Vec3, Vec4, Vec4Swizzles};

/// `a · b` summed x, y, z in that order (the shader's order).
pub fn dot3(a: Vec3, b: Vec3) -> f32 {
    let mut s = a.x * b.x;
    s += a.y * b.y;
    s + a.z * b.z
}

/// The affine image of a point (`w = 1`), in the shader's order.
pub fn mul_point(m: &Mat4, p: Vec3) -> Vec3 {
    let mut c = m.x_axis * p.x;
    c += m.y_axis * p.y;
    c += m.z_axis * p.z;
    (c + m.w_axis).xyz()
}

/// The image of a direction (`w = 0`): the linear part only.
pub fn mul_dir(m: &Mat4, d: Vec3) -> Vec3 {
    let mut c = m.x_axis.xyz() * d.x;
    c += m.y_axis.xyz() * d.y;
    c + m.z_axis.xyz() * d.z
}

/// The image of a plane normal under the affine map whose inverse is `inv`:
/// `inv`'s linear part transposed, correct for any invertible affine map.
pub fn mul_normal(inv: &Mat4, n: Vec3) -> Vec3 {
    Vec3::new(
        dot3(inv.x_axis.xyz(), n),
        dot3(inv.y_axis.xyz(), n),
        dot3(inv.z_axis.xyz(), n),
    )
}

/// `a × b`, each component in the shader's order.
pub fn cross3(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(
        a.y * b.z - a.z * b.y,
        a.z * b.x - a.x * b.z,
        a.x * b.y - a.y * b.x,
    )
}

/// Row `i` of a matrix (glam stores columns).
fn row(m: &Mat4, i: usize) -> Vec4 {
    Vec4::new(m.x_axis[i], m.y_axis[i], m.z_axis[i], m.w_axis[i])
}

/// The point on the three planes `p·(X, 1) = 0` (the caller ensures they
/// meet in one point).
fn three_planes(p1: Vec4, p2: Vec4, p3: Vec4) -> Vec3 {
    let (a, b, c) = (p1.xyz(), p2.xyz(), p3.xyz());
    let bc = cross3(b, c);
    let ca = cross3(c, a);
    let ab = cross3(a, b);
    let det = dot3(a, bc);
    let mut x = bc * -p1.w;
    x += ca * -p2.w;
    x += ab * -p3.w;
    x / det
}

/// The world ray through a pixel of a kernel camera as `(near point,
/// direction)`, the direction pointing away from the camera and not
/// normalised. This is the single implementation; `camera::screen_ray`
/// wraps it.
///
/// The ray is the meeting line of the two planes of points whose clip
/// coordinates satisfy `x = ndc_x · w` and `y = ndc_y · w` (rows of
/// `view_proj`), and the near point also lies on `z = 0`. Working from
/// `view_proj` rather than unprojecting near and far points through
/// `inv_view_proj` keeps f32 accuracy: with a 0.01–1000 m depth range the
/// inverse loses about 1e-4 rad of direction, 0.1 px at the screen.
pub fn pixel_ray(cam: &CameraGpu, pixel: Vec2) -> (Vec3, Vec3) {
    let m = &cam.view_proj;
    let ndc_x = 2.0 * pixel.x / cam.viewport.x - 1.0;
    let ndc_y = 1.0 - 2.0 * pixel.y / cam.viewport.y;
    let (r0, r1, r2, r3) = (row(m, 0), row(m, 1), row(m, 2), row(m, 3));
    let px = r0 - r3 * ndc_x;
    let py = r1 - r3 * ndc_y;
    let mut dir = cross3(px.xyz(), py.xyz());
    if dot3(dir, cam.forward.xyz()) < 0.0 {
        dir = -dir;
    }
    (three_planes(px, py, r2), dir)
}

/// Where the ray `origin + t·dir` meets the plane through `point` with
/// normal `normal` (neither need be unit length): `(hit, t)`, or `None`
/// when `|n̂ · d̂| < PARALLEL_EPS` (parallel, scale-free test).
pub fn ray_plane(origin: Vec3, dir: Vec3, point: Vec3, normal: Vec3) -> Option<(Vec3, f32)> {
    let denom = dot3(normal, dir);
    let scale = dot3(normal, normal) * dot3(dir, dir);
    let (lhs, rhs) = (denom * denom, PARALLEL_EPS * PARALLEL_EPS * scale);
    // NaN compares false: parallel, and so is a zero-length normal or ray.
    if lhs < rhs || lhs.is_nan() || rhs.is_nan() || scale == 0.0 {
        return None;
    }
    let t = dot3(normal, point - origin) / denom;
    Some((origin + dir * t, t))
}

/// The old position kept, with `flags` saying why.
fn kept(item: &UnprojectItem, flags: u32) -> UnprojectOut {
    let p = Vec3::from(item.position);
    UnprojectOut {
        world: item.position,
        flags,
        local: mul_point(&item.parent_inv, p).to_array(),
        t: 0.0,
    }
}

/// `a · b` over four components, in the shader's order.
fn dot4(a: Vec4, b: Vec4) -> f32 {
    let mut s = a.x * b.x;
    s += a.y * b.y;
    s += a.z * b.z;
    s + a.w * b.w
}

/// `v` scaled to unit length, or `None` when it has none (zero, NaN).
fn unit3(v: Vec3) -> Option<Vec3> {
    let len = dot3(v, v).sqrt();
    (len > 0.0 && len.is_finite()).then(|| v / len)
}

/// Line mode (two locked axes): the point of the line `p + s·line` whose
/// screen position is nearest `pixel`, in perspective as in orthographic.
/// In homogeneous pixel coordinates the line's points are `a + s·d` (the
/// images of `p` and of the line's point at infinity), so its image is the
/// screen line `l = a × d`; the screen line `k` through the pixel along
/// `l`'s normal meets it at the pixel's foot, reached where
/// `k · (a + s·d) = 0`. `None` when the line is seen end-on (its image is
/// a point) or runs along `k` (scale-free tests, as [`ray_plane`]).
pub fn line_hit(cam: &CameraGpu, p: Vec3, line: Vec3, pixel: Vec2) -> Option<Vec3> {
    let m = &cam.view_proj;
    let (r0, r1, r3) = (row(m, 0), row(m, 1), row(m, 3));
    // Rows giving (x·w, y·w, w) in pixels (y down) for a point (w = 1).
    let u = (r0 + r3) * (0.5 * cam.viewport.x);
    let v = (r3 - r1) * (0.5 * cam.viewport.y);
    let image = |x: Vec4| Vec3::new(dot4(u, x), dot4(v, x), dot4(r3, x));
    let a = image(p.extend(1.0));
    let d = image(line.extend(0.0));
    let l = unit3(cross3(a, d))?;
    // Written as the shader's `!(a >= b)`: NaN is refused too.
    let seen = l.x * l.x + l.y * l.y >= PARALLEL_EPS * PARALLEL_EPS;
    if !seen {
        return None;
    }
    let k = unit3(cross3(
        Vec3::new(pixel.x, pixel.y, 1.0),
        Vec3::new(l.x, l.y, 0.0),
    ))?;
    let (ka, kd) = (dot3(k, a), dot3(k, d));
    let crosses = kd * kd >= PARALLEL_EPS * PARALLEL_EPS * dot3(d, d);
    if !crosses {
        return None;
    }
    Some(p + line * (-ka / kd))
}

/// The per-item function: one controller at one frame.
pub fn unproject(frame: &UnprojectFrame, item: &UnprojectItem) -> UnprojectOut {
    let cam = &frame.camera;
    let p = mul_point(&frame.to_space, Vec3::from(item.position));
    let pixel = Vec2::from(item.pixel);
    let (origin, dir) = pixel_ray(cam, pixel);
    let forward = cam.forward.xyz();
    let axis = Vec3::from(item.axis);
    let (hit, t) = match item.mode {
        MODE_CAMERA_PLANE | MODE_AXIS_PLANE => {
            let normal = if item.mode == MODE_CAMERA_PLANE {
                forward
            } else {
                mul_normal(&frame.from_space, axis)
            };
            match ray_plane(origin, dir, p, normal) {
                Some(hit) => hit,
                None => return kept(item, UNPROJECT_PARALLEL),
            }
        }
        MODE_AXIS_LINE => {
            let line = mul_dir(&frame.to_space, axis);
            let Some(hit) = line_hit(cam, p, line, pixel) else {
                return kept(item, UNPROJECT_PARALLEL);
            };
            // The hit's foot on the pixel's ray: its depth along it.
            (hit, dot3(hit - origin, dir) / dot3(dir, dir))
        }
        _ => return kept(item, UNPROJECT_BAD_MODE),
    };
    if t < 0.0 {
        return kept(item, UNPROJECT_BEHIND);
    }
    let world = mul_point(&frame.from_space, hit);
    let local = mul_point(&item.parent_inv, world);
    if !(world.is_finite() && local.is_finite() && t.is_finite()) {
        return kept(item, UNPROJECT_NON_FINITE);
    }
    UnprojectOut {
        world: world.to_array(),
        flags: 0,
        local: local.to_array(),
        t,
    }
}

/// The unprojection kernel: one item = one controller at one frame.
pub struct Unproject;

impl Kernel for Unproject {
    const NAME: &'static str = "unproject";
    type Params = UnprojectParams;
    type Table = UnprojectFrame;
    type Item = UnprojectItem;
    type Out = UnprojectOut;

    fn check_table(params: &UnprojectParams, table: &[UnprojectFrame]) -> Result<(), BatchError> {
        table_count::<Self>("frame_count", params.frame_count, table.len())
    }

    /// Per scalar, relative to `max(1, |value|)` (see [`Kernel::difference`]
    /// below): positions are metres or centimetres depending on the file.
    fn tolerance() -> f32 {
        1e-5
    }

    /// Largest difference per scalar divided by `max(1, |a|, |b|)`, so the
    /// tolerance is relative for large coordinates and absolute near 0;
    /// infinite when the flags differ.
    fn difference(a: &UnprojectOut, b: &UnprojectOut) -> f32 {
        if a.flags != b.flags {
            return f32::INFINITY;
        }
        let xs = a.world.iter().chain(&a.local).chain([&a.t]);
        let ys = b.world.iter().chain(&b.local).chain([&b.t]);
        xs.zip(ys).fold(0.0, |m, (x, y)| {
            let d = (x - y).abs() / 1f32.max(x.abs()).max(y.abs());
            if d.is_nan() {
                f32::INFINITY
            } else {
                m.max(d)
            }
        })
    }

    fn eval(
        _: &UnprojectParams,
        frames: &[UnprojectFrame],
        input: &[UnprojectItem],
        out: &mut [UnprojectOut],
    ) {
        let item = &input[0];
        out[0] = match frames.get(item.frame as usize) {
            Some(frame) => unproject(frame, item),
            None => kept(item, UNPROJECT_BAD_FRAME),
        };
    }
}
