// Mirrors croquis_reference::layout::{UnprojectFrame, UnprojectItem,
// UnprojectOut, UnprojectParams} and the reference twin
// cpu-reference/src/kernels/unproject.rs (same operation order, no fused
// multiply-add, no normalisation).
#ifndef CROQUIS_UNPROJECT_GLSL
#define CROQUIS_UNPROJECT_GLSL

#include "camera.glsl"

const uint MODE_CAMERA_PLANE = 0u;
const uint MODE_AXIS_PLANE = 1u;
const uint MODE_AXIS_LINE = 2u;

const uint UNPROJECT_PARALLEL = 1u;
const uint UNPROJECT_BEHIND = 2u;
const uint UNPROJECT_BAD_FRAME = 4u;
const uint UNPROJECT_NON_FINITE = 8u;
const uint UNPROJECT_BAD_MODE = 16u;

// croquis_reference::layout::PARALLEL_EPS
const float PARALLEL_EPS = 1e-6;

struct UnprojectFrame {
    CameraGpu camera;
    mat4 to_space;
    mat4 from_space;
};

struct UnprojectItem {
    mat4 parent_inv;
    vec3 position;
    uint frame;
    vec3 axis;
    uint mode;
    vec2 pixel;
    uint pad[2];
};

struct UnprojectOut {
    vec3 world;
    uint flags;
    vec3 local;
    float t;
};

struct UnprojectParams {
    uint frame_count;
    uint pad[3];
};

float dot3(vec3 a, vec3 b) {
    precise float s = a.x * b.x;
    s = s + a.y * b.y;
    s = s + a.z * b.z;
    return s;
}

vec3 mul_point(mat4 m, vec3 p) {
    precise vec4 c = m[0] * p.x;
    c = c + m[1] * p.y;
    c = c + m[2] * p.z;
    c = c + m[3];
    return c.xyz;
}

vec3 mul_dir(mat4 m, vec3 d) {
    precise vec3 c = m[0].xyz * d.x;
    c = c + m[1].xyz * d.y;
    c = c + m[2].xyz * d.z;
    return c;
}

vec3 mul_normal(mat4 inv, vec3 n) {
    return vec3(dot3(inv[0].xyz, n), dot3(inv[1].xyz, n), dot3(inv[2].xyz, n));
}

vec3 cross3(vec3 a, vec3 b) {
    precise float x = a.y * b.z - a.z * b.y;
    precise float y = a.z * b.x - a.x * b.z;
    precise float z = a.x * b.y - a.y * b.x;
    return vec3(x, y, z);
}

vec4 mat_row(mat4 m, int i) {
    return vec4(m[0][i], m[1][i], m[2][i], m[3][i]);
}

vec3 three_planes(vec4 p1, vec4 p2, vec4 p3) {
    vec3 a = p1.xyz;
    vec3 b = p2.xyz;
    vec3 c = p3.xyz;
    precise vec3 bc = cross3(b, c);
    precise vec3 ca = cross3(c, a);
    precise vec3 ab = cross3(a, b);
    precise float det = dot3(a, bc);
    precise vec3 x = bc * -p1.w;
    x = x + ca * -p2.w;
    x = x + ab * -p3.w;
    return x / det;
}

// Near-plane point and away-from-camera direction (not normalised) of the
// ray through `pixel`: the line where clip x = ndc_x w and y = ndc_y w.
void pixel_ray(CameraGpu cam, vec2 pixel, out vec3 origin, out vec3 dir) {
    precise float ndc_x = 2.0 * pixel.x / cam.viewport.x - 1.0;
    precise float ndc_y = 1.0 - 2.0 * pixel.y / cam.viewport.y;
    vec4 r0 = mat_row(cam.view_proj, 0);
    vec4 r1 = mat_row(cam.view_proj, 1);
    vec4 r2 = mat_row(cam.view_proj, 2);
    vec4 r3 = mat_row(cam.view_proj, 3);
    precise vec4 px = r0 - r3 * ndc_x;
    precise vec4 py = r1 - r3 * ndc_y;
    precise vec3 d = cross3(px.xyz, py.xyz);
    if (dot3(d, cam.forward.xyz) < 0.0) {
        d = -d;
    }
    dir = d;
    origin = three_planes(px, py, r2);
}

// Ray `origin + t * dir` against the plane through `point` with `normal`;
// false when parallel (scale-free test).
bool ray_plane(vec3 origin, vec3 dir, vec3 point, vec3 normal, out vec3 hit, out float t) {
    precise float denom = dot3(normal, dir);
    precise float scale = dot3(normal, normal) * dot3(dir, dir);
    precise float lhs = denom * denom;
    precise float rhs = PARALLEL_EPS * PARALLEL_EPS * scale;
    hit = vec3(0.0);
    t = 0.0;
    if (!(lhs >= rhs) || scale == 0.0) {
        return false;
    }
    precise float tt = dot3(normal, point - origin) / denom;
    t = tt;
    hit = origin + dir * tt;
    return true;
}

UnprojectOut unproject_kept(UnprojectItem item, uint flags) {
    return UnprojectOut(item.position, flags, mul_point(item.parent_inv, item.position), 0.0);
}

bool finite3(vec3 v) {
    return !any(isnan(v)) && !any(isinf(v));
}

precise float dot4(vec4 a, vec4 b) {
    precise float s = a.x * b.x;
    s = s + a.y * b.y;
    s = s + a.z * b.z;
    return s + a.w * b.w;
}

// `v` scaled to unit length; false when it has none (zero, NaN).
bool unit3(vec3 v, out vec3 u) {
    precise float len = sqrt(dot3(v, v));
    u = vec3(0.0);
    if (!(len > 0.0) || isinf(len)) {
        return false;
    }
    u = v / len;
    return true;
}

// Line mode: the point of the line `p + s line` whose screen position is
// nearest `pixel` (see `kernels::unproject::line_hit`); false when the
// line is seen end-on or runs along the pixel's perpendicular.
bool line_hit(CameraGpu cam, vec3 p, vec3 line, vec2 pixel, out vec3 hit) {
    hit = vec3(0.0);
    vec4 r0 = mat_row(cam.view_proj, 0);
    vec4 r1 = mat_row(cam.view_proj, 1);
    vec4 r3 = mat_row(cam.view_proj, 3);
    precise vec4 u = (r0 + r3) * (0.5 * cam.viewport.x);
    precise vec4 v = (r3 - r1) * (0.5 * cam.viewport.y);
    vec4 pa = vec4(p, 1.0);
    vec4 pd = vec4(line, 0.0);
    precise vec3 a = vec3(dot4(u, pa), dot4(v, pa), dot4(r3, pa));
    precise vec3 d = vec3(dot4(u, pd), dot4(v, pd), dot4(r3, pd));
    vec3 l;
    if (!unit3(cross3(a, d), l)) {
        return false;
    }
    precise float normal2 = l.x * l.x + l.y * l.y;
    if (!(normal2 >= PARALLEL_EPS * PARALLEL_EPS)) {
        return false;
    }
    vec3 k;
    if (!unit3(cross3(vec3(pixel, 1.0), vec3(l.x, l.y, 0.0)), k)) {
        return false;
    }
    precise float ka = dot3(k, a);
    precise float kd = dot3(k, d);
    if (!(kd * kd >= PARALLEL_EPS * PARALLEL_EPS * dot3(d, d))) {
        return false;
    }
    precise float s = -ka / kd;
    hit = p + line * s;
    return true;
}

UnprojectOut unproject(UnprojectFrame frame, UnprojectItem item) {
    CameraGpu cam = frame.camera;
    precise vec3 p = mul_point(frame.to_space, item.position);
    vec3 origin;
    vec3 dir;
    pixel_ray(cam, item.pixel, origin, dir);
    vec3 forward = cam.forward.xyz;
    vec3 hit;
    float t;
    if (item.mode == MODE_CAMERA_PLANE || item.mode == MODE_AXIS_PLANE) {
        vec3 normal = item.mode == MODE_CAMERA_PLANE ? forward : mul_normal(frame.from_space, item.axis);
        if (!ray_plane(origin, dir, p, normal, hit, t)) {
            return unproject_kept(item, UNPROJECT_PARALLEL);
        }
    } else if (item.mode == MODE_AXIS_LINE) {
        vec3 line = mul_dir(frame.to_space, item.axis);
        if (!line_hit(cam, p, line, item.pixel, hit)) {
            return unproject_kept(item, UNPROJECT_PARALLEL);
        }
        precise float tt = dot3(hit - origin, dir) / dot3(dir, dir);
        t = tt;
    } else {
        return unproject_kept(item, UNPROJECT_BAD_MODE);
    }
    if (t < 0.0) {
        return unproject_kept(item, UNPROJECT_BEHIND);
    }
    precise vec3 world = mul_point(frame.from_space, hit);
    precise vec3 local = mul_point(item.parent_inv, world);
    if (!(finite3(world) && finite3(local) && !isnan(t) && !isinf(t))) {
        return unproject_kept(item, UNPROJECT_NON_FINITE);
    }
    return UnprojectOut(world, 0u, local, t);
}

#endif
