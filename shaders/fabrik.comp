#version 450
// croquis:variants JOINTS=2..=32
#ifdef JOINTS
#extension GL_EXT_control_flow_attributes : require
#endif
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
#ifdef JOINTS
    // Built for this joint count (see fabrik_solve_chain).
    if (fabrik_is_plain_chain(j)) {
        vec3 cp[JOINTS];
        [[unroll]] for (int i = 0; i < JOINTS; i++) {
            FabrikJoint row = items[base + uint(i)];
            cp[i] = vec3(row.position[0], row.position[1], row.position[2]);
        }
        FabrikJoint last = items[base + uint(JOINTS - 1)];
        vec3 te = vec3(last.target[0], last.target[1], last.target[2]);
        uint chain_iters = fabrik_solve_chain(cp, te, pc.params);
        [[unroll]] for (int i = 0; i < JOINTS; i++) {
            outs[base + uint(i)] = FabrikOut(cp[i], chain_iters);
        }
        return;
    }
#endif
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
