// Mirrors croquis_reference::layout::{SurfacePatch, SurfaceItem,
// SurfacePoint, SurfaceParams} and the reference twin
// cpu-reference/src/kernels/surface.rs (kernel 4, §4.3).
#ifndef CROQUIS_SURFACE_GLSL
#define CROQUIS_SURFACE_GLSL

const uint SURFACE_BAD_PATCH = 1u;
const uint SURFACE_BAD_FRAME = 2u;

// points[4 * j + i] = P_ij: i along the curve (u), j in time (t).
struct SurfacePatch {
    vec2 points[16];
    float frame0;
    float frame1;
    float inv_span;
    float pad;
};

struct SurfaceItem {
    uint patch_index;
    float frame;
};

struct SurfacePoint {
    vec2 pixel;
    float u;
    uint flags;
};

struct SurfaceParams {
    uint patch_count;
    uint u_samples;
    float u_step;
    uint pad;
};

// Cubic Bernstein basis, in the order of loa::bernstein3.
vec4 bernstein3(float t) {
    precise float s = 1.0 - t;
    precise vec4 b;
    b.x = s * s * s;
    b.y = 3.0 * t * s * s;
    b.z = 3.0 * t * t * s;
    b.w = t * t * t;
    return b;
}

// Time parameter of `frame`; false for NaN. Same branches as patch_time.
bool patch_time(SurfacePatch p, float frame, out float t) {
    t = 0.0;
    if (isnan(frame)) { return false; }
    if (frame <= p.frame0) { t = 0.0; return true; }
    if (frame >= p.frame1) { t = 1.0; return true; }
    precise float x = (frame - p.frame0) * p.inv_span;
    if (isnan(x)) { return false; }
    t = clamp(x, 0.0, 1.0);
    return true;
}

float u_at(SurfaceParams params, uint k) {
    if (k + 1u >= params.u_samples) { return 1.0; }
    precise float u = float(k) * params.u_step;
    return u;
}

// S(u, t): the four column curves in u first, then blended in t.
vec2 eval_patch(SurfacePatch p, vec4 bu, vec4 bt) {
    precise vec2 s = vec2(0.0);
    for (int j = 0; j < 4; ++j) {
        precise vec2 c = p.points[4 * j + 0] * bu.x;
        c = c + p.points[4 * j + 1] * bu.y;
        c = c + p.points[4 * j + 2] * bu.z;
        c = c + p.points[4 * j + 3] * bu.w;
        s = s + c * bt[j];
    }
    return s;
}

#endif
