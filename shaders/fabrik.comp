#version 450
// croquis:variants JOINTS=2..=16
// croquis:works_per_invocation 4
#ifdef JOINTS
#extension GL_EXT_control_flow_attributes : require
#endif
// Batched FABRIK: one invocation = one chain (tree) at one frame, reading
// params.joints item rows and writing as many output rows; the table is the
// batch's chain shape. Reference twin: cpu-reference/src/kernels/fabrik.rs.
// The JOINTS variants (chosen by the engine from params.joints, for plain
// simple chains only: Fabrik::variant) handle WORKS_PER_INVOCATION
// consecutive chains per invocation through the unrolled
// fabrik_solve_chains, and carry no general solver (lavapipe JITs each
// variant; the general code would double that time).
#include "kernel.glsl"

layout(local_size_x = WG_SIZE) in;

#include "fabrik.glsl"

layout(std430, binding = 0) readonly buffer Table { FabrikLink links[]; };
layout(std430, binding = 1) readonly buffer Items { FabrikJoint items[]; };
layout(std430, binding = 2) writeonly buffer Outs { FabrikOut outs[]; };
DECLARE_PUSH(FabrikParams)

#ifdef JOINTS
// Whether the table is the plain simple chain of JOINTS joints (joint i's
// parent is i - 1, the only effector the end, no pole on an inner joint,
// no limit): what the engine sends this variant, and what the CPU's
// `Topology::is_plain_chain` accepts of a valid table. Checked per
// invocation with the links read in unrolled code (the general
// fabrik_topology keeps its arrays in memory on lavapipe).
bool fabrik_variant_table_ok(uint j) {
    uint rows = uint(links.length());
    bool ok = j == uint(JOINTS) && rows >= j;
    [[unroll]] for (int i = 0; i < JOINTS; i++) {
        FabrikLink l = links[min(uint(i), max(rows, 1u) - 1u)];
        uint parent = i == 0 ? FABRIK_ROOT : uint(i - 1);
        bool effector = (l.flags & LINK_EFFECTOR) != 0u;
        bool inner = i > 0 && i < JOINTS - 1;
        ok = ok && l.parent == parent && effector == (i == JOINTS - 1)
            && (l.flags & (LINK_HINGE | LINK_CONE)) == 0u
            && !(inner && (l.flags & LINK_POLE) != 0u);
    }
    return ok;
}
#else
// Reads the table and derives the shape; false when the batch is malformed.
bool fabrik_read_shape(uint j) {
    bool ok = j > 0u && j <= FABRIK_MAX_JOINTS && uint(links.length()) >= j;
    if (ok) {
        for (uint i = 0u; i < j; i++) {
            f_link_parent[i] = links[i].parent;
            f_link_flags[i] = links[i].flags;
            f_link_frame[i] = links[i].frame;
            f_link_limit[i] = vec4(links[i].limit[0], links[i].limit[1], links[i].limit[2], links[i].limit[3]);
        }
    }
    return ok && fabrik_topology(j);
}
#endif

// One work item's positions copied through, flagged FABRIK_BAD_BATCH.
void fabrik_reject(uint work, uint j) {
    uint base = work * j;
    for (uint i = 0u; i < j; i++) {
        FabrikJoint row = items[base + i];
        outs[base + i] = FabrikOut(
            vec3(row.position[0], row.position[1], row.position[2]), FABRIK_BAD_BATCH);
    }
}

#ifndef JOINTS
// One work item through the general solver (or flagged when `ok` is false).
void fabrik_general(uint work, uint j, bool ok) {
    uint base = work * j;
    if (!ok) {
        fabrik_reject(work, j);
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
#endif

void main() {
    uint j = pc.params.joints;
#ifdef JOINTS
    uint first = gl_GlobalInvocationID.x * uint(FABRIK_WORKS);
    uint count = pc.dispatch.x;
    if (first >= count) {
        return;
    }
    if (fabrik_variant_table_ok(j)) {
        // Past the chunk's end a slot repeats the last item; it is not written.
        vec3 cp[FABRIK_WORKS][JOINTS];
        vec3 te[FABRIK_WORKS];
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            uint base = min(first + uint(w), count - 1u) * uint(JOINTS);
            [[unroll]] for (int i = 0; i < JOINTS; i++) {
                FabrikJoint row = items[base + uint(i)];
                cp[w][i] = vec3(row.position[0], row.position[1], row.position[2]);
            }
            FabrikJoint last = items[base + uint(JOINTS - 1)];
            te[w] = vec3(last.target[0], last.target[1], last.target[2]);
        }
        uint iters[FABRIK_WORKS];
        fabrik_solve_chains(cp, te, pc.params, iters);
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            uint work = first + uint(w);
            if (work < count) {
                [[unroll]] for (int i = 0; i < JOINTS; i++) {
                    outs[work * uint(JOINTS) + uint(i)] = FabrikOut(cp[w][i], iters[w]);
                }
            }
        }
        return;
    }
    // Not a table this variant serves (the engine never sends one here).
    for (uint w = 0u; w < uint(FABRIK_WORKS); w++) {
        if (first + w < count) {
            fabrik_reject(first + w, j);
        }
    }
#else
    WORK_INDEX(work)
    fabrik_general(work, j, fabrik_read_shape(j));
#endif
}
