// Mirrors croquis_reference::layout::{ProjectItem, ScreenPoint, ProjectParams}
// and the reference twin cpu-reference/src/kernels/project.rs.
#ifndef CROQUIS_PROJECT_GLSL
#define CROQUIS_PROJECT_GLSL

#include "camera.glsl"

const uint SCREEN_BEHIND = 1u;
const uint SCREEN_BAD_CAMERA = 2u;
const float MIN_CLIP_W = 1e-6;

struct ProjectItem {
    vec3 position;
    uint camera;
};

struct ScreenPoint {
    vec2 pixel;
    float depth;
    uint flags;
};

struct ProjectParams {
    uint camera_count;
    uint pad[3];
};

// World -> clip in the reference's operation order, without contraction.
vec4 to_clip(CameraGpu cam, vec3 p) {
    precise vec4 c = cam.view_proj[0] * p.x;
    c = cam.view_proj[1] * p.y + c;
    c = cam.view_proj[2] * p.z + c;
    c = c + cam.view_proj[3];
    return c;
}

ScreenPoint project_point(CameraGpu cam, vec3 p) {
    precise vec4 clip = to_clip(cam, p);
    ScreenPoint s = ScreenPoint(vec2(0.0), 0.0, 0u);
    if (isnan(clip.w) || clip.w <= MIN_CLIP_W) {
        s.flags = SCREEN_BEHIND;
        return s;
    }
    precise vec4 ndc = clip / clip.w;
    precise float half_w = 0.5 * cam.viewport.x;
    precise float half_h = 0.5 * cam.viewport.y;
    s.pixel = vec2((ndc.x + 1.0) * half_w, (1.0 - ndc.y) * half_h);
    s.depth = ndc.z;
    return s;
}

#endif
