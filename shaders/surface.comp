#version 450
// Kernel 4, action-surface evaluation: one invocation = one patch at one
// frame, writing its u_samples points. Reference twin:
// cpu-reference/src/kernels/surface.rs.
#include "kernel.glsl"
#include "surface.glsl"

layout(local_size_x = WG_SIZE) in;

layout(std430, binding = 0) readonly buffer Table { SurfacePatch patches[]; };
layout(std430, binding = 1) readonly buffer Items { SurfaceItem items[]; };
layout(std430, binding = 2) writeonly buffer Outs { SurfacePoint outs[]; };
DECLARE_PUSH(SurfaceParams)

void main() {
    WORK_INDEX(work)
    SurfaceItem item = items[work];
    uint n = pc.params.u_samples;
    uint flags = 0u;
    float t = 0.0;
    SurfacePatch p;
    if (item.patch_index >= pc.params.patch_count) {
        flags = SURFACE_BAD_PATCH;
    } else {
        p = patches[item.patch_index];
        if (!patch_time(p, item.frame, t)) {
            flags = SURFACE_BAD_FRAME;
            t = 0.0;
        }
    }
    vec4 bt = bernstein3(t);
    for (uint k = 0u; k < n; ++k) {
        float u = u_at(pc.params, k);
        vec2 pixel = vec2(0.0);
        if (flags == 0u) {
            pixel = eval_patch(p, bernstein3(u), bt);
        }
        outs[work * n + k] = SurfacePoint(pixel, u, flags);
    }
}
