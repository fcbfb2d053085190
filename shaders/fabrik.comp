#version 450
// Batched FABRIK: one invocation = one chain (tree) at one frame, reading
// params.joints item rows and writing as many output rows; the table is the
// batch's chain shape. Reference twin: cpu-reference/src/kernels/fabrik.rs.
#include "kernel.glsl"

layout(local_size_x = WG_SIZE) in;

#include "fabrik.glsl"

layout(std430, binding = 0) readonly buffer Table { FabrikLink links[]; };
layout(std430, binding = 1) readonly buffer Items { FabrikJoint items[]; };
layout(std430, binding = 2) writeonly buffer Outs { FabrikOut outs[]; };
DECLARE_PUSH(FabrikParams)

void main() {
    WORK_INDEX(work)
    uint j = pc.params.joints;
    uint base = work * j;
    bool ok = j > 0u && j <= FABRIK_MAX_JOINTS && uint(links.length()) >= j;
    if (ok) {
        for (uint i = 0u; i < j; i++) {
            f_link_parent[i] = links[i].parent;
            f_link_flags[i] = links[i].flags;
        }
    }
    if (!ok || !fabrik_topology(j)) {
        for (uint i = 0u; i < j; i++) {
            FabrikJoint row = items[base + i];
            outs[base + i] = FabrikOut(
                vec3(row.position[0], row.position[1], row.position[2]), FABRIK_BAD_BATCH);
        }
        return;
    }
    for (uint i = 0u; i < j; i++) {
        FabrikJoint row = items[base + i];
        f_p[i] = vec3(row.position[0], row.position[1], row.position[2]);
        f_t[i] = vec3(row.target[0], row.target[1], row.target[2]);
    }
    uint iters = fabrik_solve(j, pc.params);
    for (uint i = 0u; i < j; i++) {
        outs[base + i] = FabrikOut(f_p[i], iters);
    }
}
