#version 450
// Kernel 1, per-frame trajectory unprojection: one invocation = one edited
// controller at one frame. Reference twin: cpu-reference/src/kernels/unproject.rs.
#include "kernel.glsl"
#include "unproject.glsl"

layout(local_size_x = WG_SIZE) in;

layout(std430, binding = 0) readonly buffer Table { UnprojectFrame frames[]; };
layout(std430, binding = 1) readonly buffer Items { UnprojectItem items[]; };
layout(std430, binding = 2) writeonly buffer Outs { UnprojectOut outs[]; };
DECLARE_PUSH(UnprojectParams)

void main() {
    WORK_INDEX(work)
    UnprojectItem item = items[work];
    if (item.frame >= pc.params.frame_count) {
        outs[work] = unproject_kept(item, UNPROJECT_BAD_FRAME);
        return;
    }
    outs[work] = unproject(frames[item.frame], item);
}
