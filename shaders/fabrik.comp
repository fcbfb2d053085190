#version 450
// croquis:variants JOINTS=2..=16 LIMITED_JOINTS=2..=8
// croquis:works_per_invocation 4
#if defined(JOINTS) || defined(LIMITED_JOINTS)
#extension GL_EXT_control_flow_attributes : require
#extension GL_EXT_scalar_block_layout : require
#endif
// Batched FABRIK: one invocation = one chain (tree) at one frame, reading
// params.joints item rows and writing as many output rows; the table is the
// batch's chain shape. Reference twin: cpu-reference/src/kernels/fabrik.rs.
// The JOINTS variants (chosen by the engine from params.joints, for plain
// simple chains only: Fabrik::variant) handle WORKS_PER_INVOCATION
// consecutive chains per invocation through the unrolled
// fabrik_solve_chains, and carry no general solver (lavapipe JITs each
// variant; the general code would double that time). The LIMITED_JOINTS
// variants do the same for such a chain with joint limits and its frame
// rows after it (Fabrik::variant: Topology::limited_chain_joints).
#include "kernel.glsl"

layout(local_size_x = WG_SIZE) in;

#include "fabrik.glsl"

layout(std430, binding = 0) readonly buffer Table { FabrikLink links[]; };
#if defined(JOINTS) || defined(LIMITED_JOINTS)
// FabrikJoint's bytes in the scalar block layout (position at 0, target
// at 12, 24 per row: the layout test holds it to the Rust type), so that
// a row's position is one three-float load: lavapipe loads a buffer
// value lane by lane, and three one-float loads cost it a tenth of the
// kernel. Only the variants need the scalarBlockLayout feature (the
// engine runs the plain build on a device without it).
struct FabrikJointRow {
    vec3 position;
    vec3 target;
};
layout(scalar, binding = 1) readonly buffer Items { FabrikJointRow items[]; };
#define ITEM_POSITION(r) items[r].position
#define ITEM_TARGET(r) items[r].target
#else
layout(std430, binding = 1) readonly buffer Items { FabrikJoint items[]; };
#define ITEM_POSITION(r) vec3(items[r].position[0], items[r].position[1], items[r].position[2])
#define ITEM_TARGET(r) vec3(items[r].target[0], items[r].target[1], items[r].target[2])
#endif
layout(std430, binding = 2) writeonly buffer Outs { FabrikOut outs[]; };
DECLARE_PUSH(FabrikParams)

#ifdef LIMITED_JOINTS
// Whether the table is a plain chain of LIMITED_JOINTS joints followed by
// frame rows (roots, no effector or limit) only, every limited joint naming one of
// them: what the engine sends this variant (the CPU's
// `Topology::limited_chain_joints`; the seam checked each limit). Reads
// the chain's limits and frame rows.
bool fabrik_limited_table_ok(uint j, out uint kind[LIMITED_JOINTS], out vec4 lim[LIMITED_JOINTS],
                             out uint frame[LIMITED_JOINTS]) {
    uint rows = uint(links.length());
    bool ok = j > uint(LIMITED_JOINTS) && j <= FABRIK_MAX_JOINTS && rows >= j;
    [[unroll]] for (int i = 0; i < LIMITED_JOINTS; i++) {
        FabrikLink l = links[min(uint(i), max(rows, 1u) - 1u)];
        uint parent = i == 0 ? FABRIK_ROOT : uint(i - 1);
        bool effector = (l.flags & LINK_EFFECTOR) != 0u;
        kind[i] = l.flags & (LINK_HINGE | LINK_CONE);
        lim[i] = vec4(l.limit[0], l.limit[1], l.limit[2], l.limit[3]);
        frame[i] = l.frame;
        bool frame_ok = kind[i] == 0u
            || (i < LIMITED_JOINTS - 1 && l.frame >= uint(LIMITED_JOINTS) && l.frame < j);
        bool inner = i > 0 && i < LIMITED_JOINTS - 1;
        ok = ok && l.parent == parent && effector == (i == LIMITED_JOINTS - 1)
            && !(inner && (l.flags & LINK_POLE) != 0u) && frame_ok;
    }
    // A pole flag on a root is ignored, as the reference ignores it.
    for (uint i = uint(LIMITED_JOINTS); ok && i < j; i++) {
        ok = links[i].parent == FABRIK_ROOT
            && (links[i].flags & (LINK_EFFECTOR | LINK_HINGE | LINK_CONE)) == 0u;
    }
    return ok;
}
#elif !defined(JOINTS)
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
        outs[base + i] = FabrikOut(ITEM_POSITION(base + i), FABRIK_BAD_BATCH);
    }
}

#if !defined(JOINTS) && !defined(LIMITED_JOINTS)
// One work item through the general solver (or flagged when `ok` is false).
void fabrik_general(uint work, uint j, bool ok) {
    uint base = work * j;
    if (!ok) {
        fabrik_reject(work, j);
        return;
    }
    for (uint i = 0u; i < j; i++) {
        f_p[i] = ITEM_POSITION(base + i);
        f_t[i] = ITEM_TARGET(base + i);
    }
    uint iters = fabrik_solve(j, pc.params);
    for (uint i = 0u; i < j; i++) {
        outs[base + i] = FabrikOut(f_p[i], iters);
    }
}
#endif

void main() {
    uint j = pc.params.joints;
#if defined(JOINTS) || defined(LIMITED_JOINTS)
    uint first = gl_GlobalInvocationID.x * uint(FABRIK_WORKS);
    uint count = pc.dispatch.x;
    if (first >= count) {
        return;
    }
#ifdef JOINTS
    // The engine sends this variant only a table that the seam validated
    // and the CPU's `Topology::is_plain_chain` accepted (Fabrik::variant):
    // it is not read again here (per invocation, on lavapipe, that cost
    // 8 % of the kernel at JOINTS = 16).
    bool served = j == uint(JOINTS);
    uint stride = uint(JOINTS);
#else
    uint frame[LIMITED_JOINTS];
    bool served = fabrik_limited_table_ok(j, fc_kind, fc_lim, frame);
    uint stride = j;
#endif
    if (served) {
        // Past the chunk's end a slot repeats the last item; it is not written.
        vec3 cp[FABRIK_WORKS][FABRIK_CHAIN];
        vec3 te[FABRIK_WORKS];
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            uint base = min(first + uint(w), count - 1u) * stride;
            [[unroll]] for (int i = 0; i < FABRIK_CHAIN; i++) {
                cp[w][i] = ITEM_POSITION(base + uint(i));
#ifdef LIMITED_JOINTS
                if (fc_kind[i] != 0u) {
                    fc_r0[w][i] = ITEM_POSITION(base + frame[i]);
                    fc_h0[w][i] = ITEM_TARGET(base + frame[i]);
                }
#endif
            }
            te[w] = ITEM_TARGET(base + uint(FABRIK_CHAIN - 1));
        }
        uint iters[FABRIK_WORKS];
        fabrik_solve_chains(cp, te, pc.params, iters);
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            uint work = first + uint(w);
            if (work < count) {
                uint base = work * stride;
                [[unroll]] for (int i = 0; i < FABRIK_CHAIN; i++) {
                    outs[base + uint(i)] = FabrikOut(cp[w][i], iters[w]);
                }
#ifdef LIMITED_JOINTS
                // The frame rows are roots: copied through.
                for (uint i = uint(FABRIK_CHAIN); i < j; i++) {
                    outs[base + i] = FabrikOut(ITEM_POSITION(base + i), iters[w]);
                }
#endif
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
