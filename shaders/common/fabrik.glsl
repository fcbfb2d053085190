// Mirrors croquis_reference::layout::{FabrikParams, FabrikLink, FabrikJoint,
// FabrikOut} and the reference twin cpu-reference/src/kernels/fabrik.rs:
// same passes, same operation order, no contraction (`precise`), so the
// CPU and this shader agree to a few ulps.
#ifndef CROQUIS_FABRIK_GLSL
#define CROQUIS_FABRIK_GLSL

const uint FABRIK_ROOT = 0xffffffffu;
const uint LINK_EFFECTOR = 1u;
const uint LINK_POLE = 2u;
const uint LINK_HINGE = 4u;
const uint LINK_CONE = 8u;
const uint FABRIK_MAX_JOINTS = 32u;
const uint FABRIK_BAD_BATCH = 0xffffffffu;
const uint FABRIK_NONE = 0xffffffffu;
const float MIN_SEGMENT = 1e-12;

struct FabrikParams {
    uint joints;
    uint max_iterations;
    float tolerance;
    uint flags;
};

// FabrikParams.flags: fast mode (inversesqrt instead of sqrt + division).
const uint FABRIK_FAST = 1u;

struct FabrikLink {
    uint parent;
    uint flags;
    uint frame;
    float limit[4];
};

struct FabrikJoint {
    float position[3];
    float target[3];
};

struct FabrikOut {
    vec3 position;
    uint iterations;
};

// The table rows, copied in by the entry point before fabrik_topology.
uint f_link_parent[FABRIK_MAX_JOINTS];
uint f_link_flags[FABRIK_MAX_JOINTS];
uint f_link_frame[FABRIK_MAX_JOINTS];
vec4 f_link_limit[FABRIK_MAX_JOINTS];

// The batch's chain shape (derived by fabrik_topology).
uint f_parent[FABRIK_MAX_JOINTS];
uint f_pulls[FABRIK_MAX_JOINTS];
uint f_pole_child[FABRIK_MAX_JOINTS];
bool f_effector[FABRIK_MAX_JOINTS];
bool f_contributes[FABRIK_MAX_JOINTS];
bool f_simple;
uint f_limit_kind[FABRIK_MAX_JOINTS];

// One item's state.
vec3 f_p[FABRIK_MAX_JOINTS];
vec3 f_t[FABRIK_MAX_JOINTS];
vec3 f_acc[FABRIK_MAX_JOINTS];
float f_len[FABRIK_MAX_JOINTS];
// Limited joints' frames: rest direction, axis, input bone into the joint,
// and the frame turned as the last backward pass left the bone into the
// joint (where the forward pass finds it).
vec3 f_r[FABRIK_MAX_JOINTS];
vec3 f_h[FABRIK_MAX_JOINTS];
vec3 f_u[FABRIK_MAX_JOINTS];
vec3 f_fr[FABRIK_MAX_JOINTS];
vec3 f_fh[FABRIK_MAX_JOINTS];

// Fast mode for the item being solved (set from FabrikParams.flags).
bool f_fast;

float fabrik_length(vec3 v) {
    precise float l2 = v.x * v.x + v.y * v.y + v.z * v.z;
    return sqrt(l2);
}

// The point at distance d from q towards p (+Y when they coincide).
vec3 fabrik_toward(vec3 q, vec3 p, float d) {
    precise vec3 v = p - q;
    if (f_fast) {
        precise float l2 = v.x * v.x + v.y * v.y + v.z * v.z;
        if (l2 <= MIN_SEGMENT * MIN_SEGMENT) {
            return vec3(q.x + 0.0, q.y + d, q.z + 0.0);
        }
        precise float sf = d * inversesqrt(l2);
        precise vec3 rf = q + v * sf;
        return rf;
    }
    float len = fabrik_length(v);
    if (len <= MIN_SEGMENT) {
        return vec3(q.x + 0.0, q.y + d, q.z + 0.0);
    }
    precise float s = d / len;
    precise vec3 r = q + v * s;
    return r;
}

float fabrik_dot(vec3 a, vec3 b) {
    precise float r = a.x * b.x + a.y * b.y + a.z * b.z;
    return r;
}

vec3 fabrik_cross(vec3 a, vec3 b) {
    precise vec3 r = vec3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
    return r;
}

// v divided by its length len; fallback when too short for a direction.
vec3 fabrik_unit(vec3 v, float len, vec3 fallback) {
    bool bad = len <= MIN_SEGMENT;
    precise float s = 1.0 / (bad ? 1.0 : len);
    precise vec3 r = v * s;
    return bad ? fallback : r;
}

// A limited joint's orthonormal frame (rest r, axis h) from its frame row.
void fabrik_frame_basis(vec3 r0, vec3 h0, out vec3 r, out vec3 h) {
    r = fabrik_unit(r0, sqrt(fabrik_dot(r0, r0)), vec3(0.0, 1.0, 0.0));
    float k0 = fabrik_dot(h0, r);
    precise vec3 hr = h0 - r * k0;
    bool mostly_x = 0.25 <= r.x * r.x;
    vec3 across = fabrik_cross(r, mostly_x ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0));
    across = fabrik_unit(across, sqrt(fabrik_dot(across, across)), vec3(0.0, 0.0, 1.0));
    h = fabrik_unit(hr, sqrt(fabrik_dot(hr, hr)), across);
}

// x turned by the minimal rotation w = u x v, c = u . v (inv: 1 / (1 + c)).
vec3 fabrik_turn_apply(vec3 w, float c, float inv, bool ok, vec3 x) {
    precise float k = fabrik_dot(w, x) * inv;
    vec3 wx = fabrik_cross(w, x);
    precise vec3 t = x * c + wx + w * k;
    return ok ? t : x;
}

// The frame (r, h) turned by the minimal rotation taking unit u onto unit
// v (left as it is when v is nearly -u, where that rotation is undefined).
void fabrik_turn_frame(vec3 u, vec3 v, inout vec3 r, inout vec3 h) {
    vec3 w = fabrik_cross(u, v);
    float c = fabrik_dot(u, v);
    precise float den = 1.0 + c;
    bool ok = den > 1e-6;
    precise float inv = 1.0 / (ok ? den : 1.0);
    r = fabrik_turn_apply(w, c, inv, ok, r);
    h = fabrik_turn_apply(w, c, inv, ok, h);
}

// Unit direction d brought onto a hinge's arc (lim: cos min, sin min,
// cos max, sin max about axis h from rest r).
vec3 fabrik_hinge(vec3 d, vec3 r, vec3 h, vec4 lim) {
    vec3 b = fabrik_cross(h, r);
    float x = fabrik_dot(d, r);
    float y = fabrik_dot(d, b);
    precise float n2 = x * x + y * y;
    bool tiny = n2 <= MIN_SEGMENT;
    x = tiny ? 1.0 : x;
    y = tiny ? 0.0 : y;
    precise float s1 = y * lim.x - x * lim.y;
    precise float s2 = x * lim.w - y * lim.z;
    precise float width = lim.w * lim.x - lim.z * lim.y;
    bool in1 = 0.0 <= s1;
    bool in2 = 0.0 <= s2;
    bool inside = width < 0.0 ? (in1 || in2) : (in1 && in2);
    precise float dmax = x * lim.z + y * lim.w;
    precise float dmin = x * lim.x + y * lim.y;
    bool use_min = dmax <= dmin;
    precise float inv = 1.0 / sqrt(x * x + y * y);
    precise float ic = x * inv;
    precise float is = y * inv;
    float c = inside ? ic : (use_min ? lim.x : lim.z);
    float s = inside ? is : (use_min ? lim.y : lim.w);
    precise vec3 e = r * c + b * s;
    return e;
}

// Unit direction d brought within the cone about r (lim.x, lim.y: cosine
// and sine of its angle), towards h when d is straight against r.
vec3 fabrik_cone(vec3 d, vec3 r, vec3 h, vec4 lim) {
    float k = fabrik_dot(d, r);
    bool inside = lim.x <= k;
    precise vec3 q = d - r * k;
    q = fabrik_unit(q, sqrt(fabrik_dot(q, q)), h);
    precise vec3 e = r * lim.x + q * lim.y;
    return inside ? d : e;
}

// Unit direction d of a bone brought inside its limit (kind, lim) in the
// frame (r, h), made unit again (a frame turned near a half turn is not
// quite orthonormal; the bone keeps its length whatever the frame).
vec3 fabrik_bone_dir(uint kind, vec4 lim, vec3 d, vec3 r, vec3 h) {
    vec3 e = kind == LINK_HINGE ? fabrik_hinge(d, r, h, lim) : fabrik_cone(d, r, h, lim);
    return fabrik_unit(e, sqrt(fabrik_dot(e, e)), r);
}

// Cosine and sine of the roll about the unit bone v into a hinge (axis h)
// that brings unit direction d into the hinge's plane, the smaller of the
// two, within +-twist (twist: 1 - cos, sin); none when d or h is along v.
// The twin of hinge_roll in the reference (its comment has the algebra).
vec2 fabrik_hinge_roll(vec3 d, vec3 v, vec3 h, vec2 twist) {
    precise float a = fabrik_dot(h, v) * fabrik_dot(v, d);
    precise float b = fabrik_dot(h, d) - a;
    float c = fabrik_dot(fabrik_cross(v, h), d);
    precise float rho2 = b * b + c * c;
    bool along = rho2 <= MIN_SEGMENT;
    precise float inv = 1.0 / sqrt(along ? 1.0 : rho2);
    precise float cp = b * inv;
    precise float sp = c * inv;
    precise float q = 0.0 - a * inv;
    float cd = q <= -1.0 ? -1.0 : (1.0 <= q ? 1.0 : q);
    precise float sd2 = 1.0 - cd * cd;
    float sd = sqrt(sd2 <= 0.0 ? 0.0 : sd2);
    precise float c1 = cp * cd + sp * sd;
    precise float s1 = sp * cd - cp * sd;
    precise float c2 = cp * cd - sp * sd;
    precise float s2 = sp * cd + cp * sd;
    bool first = c2 <= c1;
    float cf = first ? c1 : c2;
    float sf = first ? s1 : s2;
    precise float cw = 1.0 - twist.x;
    precise float nsw = 0.0 - twist.y;
    float sw = 0.0 > sf ? nsw : twist.y;
    bool past = cw > cf;
    cf = past ? cw : cf;
    sf = past ? sw : sf;
    return along ? vec2(1.0, 0.0) : vec2(cf, sf);
}

// x rolled about unit v by the angle of cosine c and sine s.
vec3 fabrik_rolled(vec3 x, vec3 v, float c, float s) {
    vec3 vx = fabrik_cross(v, x);
    precise float k = fabrik_dot(v, x) * (1.0 - c);
    precise vec3 r = x * c + vx * s + v * k;
    return r;
}

// A hinge's frame (r, h) rolled about the bone v into it as
// fabrik_hinge_roll picks for direction d.
void fabrik_roll_frame(vec3 d, vec3 v, vec2 twist, inout vec3 r, inout vec3 h) {
    vec2 cs = fabrik_hinge_roll(d, v, h, twist);
    r = fabrik_rolled(r, v, cs.x, cs.y);
    h = fabrik_rolled(h, v, cs.x, cs.y);
}

// The twist a hinge of kind `kind` may take from its parent's limit (kind
// pkind, lim plim): zero unless the parent is a cone with a twist.
vec2 fabrik_twist_of(uint kind, uint pkind, vec4 plim) {
    return kind == LINK_HINGE && pkind == LINK_CONE ? plim.zw : vec2(0.0);
}

// Backward pass: the direction from a limited joint at pk to its child at
// c (+Y when c is on pk).
vec3 fabrik_child_dir(vec3 pk, vec3 c) {
    precise vec3 v = c - pk;
    return fabrik_unit(v, sqrt(fabrik_dot(v, v)), vec3(0.0, 1.0, 0.0));
}

// Backward pass: where the child of a limited joint at pk goes, at the
// bone's length len in its direction d brought inside the limit.
vec3 fabrik_limit_child_at(vec3 pk, vec3 d, float len, uint kind, vec4 lim, vec3 r, vec3 h) {
    vec3 e = fabrik_bone_dir(kind, lim, d, r, h);
    precise vec3 placed = pk + e * len;
    return placed;
}

// Forward pass: where a limited joint at pk goes, pulled by its placed
// child at c: at the bone's length from c, the bone's direction brought
// inside the limit (-Y when they coincide).
vec3 fabrik_limit_parent_at(vec3 pk, vec3 c, float len, uint kind, vec4 lim, vec3 r, vec3 h) {
    precise vec3 v = c - pk;
    vec3 d = fabrik_unit(v, sqrt(fabrik_dot(v, v)), vec3(0.0, -1.0, 0.0));
    vec3 e = fabrik_bone_dir(kind, lim, d, r, h);
    precise vec3 placed = c - e * len;
    return placed;
}

// The frame of limited joint k turned with the bone into k as it stands,
// and that bone's unit direction v (the input's for a root).
void fabrik_limit_frame(uint k, out vec3 r, out vec3 h, out vec3 v) {
    r = f_r[k];
    h = f_h[k];
    v = f_u[k];
    uint p = f_parent[k];
    if (p != FABRIK_NONE) {
        precise vec3 into = f_p[k] - f_p[p];
        v = fabrik_unit(into, sqrt(fabrik_dot(into, into)), f_u[k]);
        fabrik_turn_frame(f_u[k], v, r, h);
    }
}

// Backward pass: the child at c of limited joint k (bone of length len),
// a hinge's frame rolled within its cone parent's twist; keeps the frame
// for the next forward pass.
vec3 fabrik_limit_child(uint k, vec3 c, float len) {
    vec3 v;
    fabrik_limit_frame(k, f_fr[k], f_fh[k], v);
    vec3 d = fabrik_child_dir(f_p[k], c);
    uint p = f_parent[k];
    if (p != FABRIK_NONE) {
        vec2 twist = fabrik_twist_of(f_limit_kind[k], f_limit_kind[p], f_link_limit[p]);
        if (twist != vec2(0.0)) {
            fabrik_roll_frame(d, v, twist, f_fr[k], f_fh[k]);
        }
    }
    return fabrik_limit_child_at(f_p[k], d, len, f_limit_kind[k], f_link_limit[k], f_fr[k], f_fh[k]);
}

// Forward pass: limited joint k pulled by its placed child at c, in the
// frame the last backward pass left (neither k nor its parent has moved).
vec3 fabrik_limit_parent(uint k, vec3 c, float len) {
    return fabrik_limit_parent_at(f_p[k], c, len, f_limit_kind[k], f_link_limit[k], f_fr[k], f_fh[k]);
}

bool fabrik_pole_flag(uint i) {
    return i < FABRIK_MAX_JOINTS && (f_link_flags[i] & LINK_POLE) != 0u;
}

// The twin of limit_problem in the reference: every limit well formed.
bool fabrik_limits_ok(uint j, uint children[FABRIK_MAX_JOINTS], uint last_child[FABRIK_MAX_JOINTS]) {
    for (uint i = 0u; i < j; i++) {
        uint kind = f_link_flags[i] & (LINK_HINGE | LINK_CONE);
        f_limit_kind[i] = kind;
        if (kind == 0u) {
            continue;
        }
        vec4 lim = f_link_limit[i];
        precise float n1 = lim.x * lim.x + lim.y * lim.y;
        precise float n2 = lim.z * lim.z + lim.w * lim.w;
        // A cone's twist: 1 - cos and sin of 0 to 180 degrees.
        precise float tc = 1.0 - lim.z;
        precise float n3 = tc * tc + lim.w * lim.w;
        bool second = kind == LINK_HINGE ? abs(n2 - 1.0) <= 1e-3 : abs(n3 - 1.0) <= 1e-3 && lim.w >= 0.0;
        bool unit = abs(n1 - 1.0) <= 1e-3 && second;
        uint f = f_link_frame[i];
        bool frame_ok = f < j && f != i && f_link_parent[f] == FABRIK_ROOT
            && f_link_flags[f] == 0u && children[f] == 0u;
        uint lp = f_link_parent[i];
        bool pole = fabrik_pole_flag(i) || (lp != FABRIK_ROOT && fabrik_pole_flag(lp))
            || (last_child[i] != FABRIK_NONE && fabrik_pole_flag(last_child[i]));
        if (kind == (LINK_HINGE | LINK_CONE) || !unit || !frame_ok || children[i] != 1u || pole) {
            return false;
        }
    }
    return true;
}

bool fabrik_converged(uint j, float tol2) {
    bool ok = true;
    for (uint i = 0u; i < j; i++) {
        if (f_effector[i]) {
            precise vec3 d = f_p[i] - f_t[i];
            precise float d2 = d.x * d.x + d.y * d.y + d.z * d.z;
            ok = ok && (d2 <= tol2);
        }
    }
    return ok;
}

// Turns joint k about the line parent -> child onto its pole's half-plane.
void fabrik_bend_plane(uint k) {
    uint p = f_parent[k];
    uint c = f_pole_child[k];
    precise vec3 a = f_p[c] - f_p[p];
    precise float a2 = a.x * a.x + a.y * a.y + a.z * a.z;
    precise vec3 u = f_p[k] - f_p[p];
    precise vec3 v = f_t[k] - f_p[p];
    bool good_axis = a2 > MIN_SEGMENT * MIN_SEGMENT;
    precise float a2s = good_axis ? a2 : 1.0;
    precise float ku = (u.x * a.x + u.y * a.y + u.z * a.z) / a2s;
    precise float kv = (v.x * a.x + v.y * a.y + v.z * a.z) / a2s;
    precise vec3 up = u - a * ku;
    precise vec3 vp = v - a * kv;
    float lu = fabrik_length(up);
    float lv = fabrik_length(vp);
    if (good_axis && lu > MIN_SEGMENT && lv > MIN_SEGMENT) {
        precise float s = lu / lv;
        precise vec3 r = f_p[p] + a * ku + vp * s;
        f_p[k] = r;
    }
}

// Derives the shape from f_link_*[0..j) (1 <= j <= FABRIK_MAX_JOINTS);
// false when the batch is malformed.
bool fabrik_topology(uint j) {
    if (f_link_parent[0] != FABRIK_ROOT) {
        return false;
    }
    uint children[FABRIK_MAX_JOINTS];
    uint last_child[FABRIK_MAX_JOINTS];
    f_simple = j >= 2u;
    for (uint i = 0u; i < j; i++) {
        children[i] = 0u;
        last_child[i] = FABRIK_NONE;
        f_pulls[i] = 0u;
        f_pole_child[i] = FABRIK_NONE;
        f_contributes[i] = false;
    }
    for (uint i = 0u; i < j; i++) {
        uint lp = f_link_parent[i];
        f_parent[i] = FABRIK_NONE;
        if (lp != FABRIK_ROOT) {
            if (lp >= i) {
                return false;
            }
            f_parent[i] = lp;
            children[lp] += 1u;
            last_child[lp] = i;
        }
        f_effector[i] = (f_link_flags[i] & LINK_EFFECTOR) != 0u;
        f_simple = f_simple && (i == 0u || f_parent[i] == i - 1u)
            && (f_effector[i] == (i == j - 1u));
    }
    for (uint n = j; n > 0u; n--) {
        uint i = n - 1u;
        f_contributes[i] = f_contributes[i] || f_effector[i];
        uint p = f_parent[i];
        if (f_contributes[i] && p != FABRIK_NONE) {
            f_contributes[p] = true;
            f_pulls[p] += 1u;
        }
    }
    for (uint i = 0u; i < j; i++) {
        if ((f_link_flags[i] & LINK_POLE) != 0u && f_parent[i] != FABRIK_NONE && children[i] == 1u) {
            f_pole_child[i] = last_child[i];
        }
    }
    return fabrik_limits_ok(j, children, last_child);
}

// Solves the item in f_p / f_t; returns the iterations it ran.
uint fabrik_solve(uint j, FabrikParams params) {
    f_fast = (params.flags & FABRIK_FAST) != 0u;
    precise float reach = 0.0;
    for (uint i = 1u; i < j; i++) {
        uint p = f_parent[i];
        if (p != FABRIK_NONE) {
            f_len[i] = fabrik_length(f_p[i] - f_p[p]);
            reach = reach + f_len[i];
        }
    }
    precise float tol = params.tolerance * reach;
    precise float tol2 = tol * tol;
    for (uint k = 0u; k < j; k++) {
        if (f_limit_kind[k] != 0u) {
            uint f = f_link_frame[k];
            fabrik_frame_basis(f_p[f], f_t[f], f_r[k], f_h[k]);
            uint p = f_parent[k];
            f_u[k] = vec3(0.0, 1.0, 0.0);
            if (p != FABRIK_NONE) {
                precise vec3 into = f_p[k] - f_p[p];
                f_u[k] = fabrik_unit(into, f_len[k], vec3(0.0, 1.0, 0.0));
            }
            vec3 v;
            fabrik_limit_frame(k, f_fr[k], f_fh[k], v);
        }
    }

    if (f_simple) {
        uint e = j - 1u;
        precise vec3 d = f_t[e] - f_p[0];
        float dist = fabrik_length(d);
        if (dist > reach) {
            precise float s = 1.0 / dist;
            precise vec3 u = d * s;
            for (uint i = 1u; i < j; i++) {
                precise vec3 r = f_p[i - 1u] + u * f_len[i];
                f_p[i] = r;
            }
            return 0u;
        }
    }

    uint iters = 0u;
    bool running = !fabrik_converged(j, tol2);
    for (uint it = 0u; it < params.max_iterations; it++) {
        if (!running) {
            break;
        }
        for (uint i = 0u; i < j; i++) {
            f_acc[i] = vec3(0.0);
        }
        for (uint n = j - 1u; n > 0u; n--) {
            uint i = n;
            uint p = f_parent[i];
            if (p == FABRIK_NONE) {
                continue;
            }
            if (f_effector[i]) {
                f_p[i] = f_t[i];
            } else if (f_pulls[i] > 0u) {
                precise vec3 q = f_acc[i] / float(f_pulls[i]);
                f_p[i] = q;
            }
            if (f_contributes[i] && f_parent[p] != FABRIK_NONE) {
                vec3 c = f_limit_kind[p] != 0u ? fabrik_limit_parent(p, f_p[i], f_len[i])
                                               : fabrik_toward(f_p[i], f_p[p], f_len[i]);
                precise vec3 s = f_acc[p] + c;
                f_acc[p] = s;
            }
        }
        for (uint i = 1u; i < j; i++) {
            uint p = f_parent[i];
            if (p == FABRIK_NONE) {
                continue;
            }
            vec3 c;
            if (f_limit_kind[p] != 0u) {
                c = fabrik_limit_child(p, f_p[i], f_len[i]);
            } else {
                c = fabrik_toward(f_p[p], f_p[i], f_len[i]);
            }
            f_p[i] = c;
            if (f_pole_child[p] == i) {
                fabrik_bend_plane(p);
            }
        }
        iters += 1u;
        running = !fabrik_converged(j, tol2);
    }
    return iters;
}

#if defined(JOINTS) || defined(LIMITED_JOINTS)
// The plain simple chain (joint i's parent is i - 1, one effector at the
// end, no bend plane) with its joint count fixed at compile time (JOINTS,
// or LIMITED_JOINTS for such a chain with limits on some joints),
// WORKS_PER_INVOCATION chains at once: the same passes as fabrik_solve,
// every loop unrolled so the state lives in registers (lavapipe moves
// dynamically indexed arrays to memory), branch-free but for the limit
// kinds (uniform: the table's), the chains interleaved so that their
// square root → division chains overlap, and a converged chain frozen by
// a select. Reference twin: the `SimpleChain`
// block kernel of cpu-reference/src/kernels/fabrik.rs (the table-driven
// one with limits). Needs GL_EXT_control_flow_attributes (enabled by the
// entry point).
#define FABRIK_WORKS WORKS_PER_INVOCATION
#ifdef JOINTS
#define FABRIK_CHAIN JOINTS
#else
#define FABRIK_CHAIN LIMITED_JOINTS
#endif

// The point at distance d from q towards p (+Y when they coincide), with
// selects for the unrolled variants. The scale of a coincident pair is
// inf or NaN and never selected, so it needs no guard of its own.
vec3 fabrik_toward_sel(vec3 q, vec3 p, float d) {
    precise vec3 v = p - q;
    if (f_fast) {
        precise float l2 = v.x * v.x + v.y * v.y + v.z * v.z;
        bool tiny = l2 <= MIN_SEGMENT * MIN_SEGMENT;
        precise float sf = d * inversesqrt(l2);
        precise vec3 rf = q + (tiny ? vec3(0.0, d, 0.0) : v * sf);
        return rf;
    }
    float len = fabrik_length(v);
    bool bad = len <= MIN_SEGMENT;
    precise float s = d / len;
    precise vec3 r = q + (bad ? vec3(0.0, d, 0.0) : v * s);
    return r;
}

#ifdef LIMITED_JOINTS
// The chain's limits (per joint, from the table, the same for every
// chain) and, per chain, each limited joint's frame row (rest r0, axis
// h0): set by the entry point before fabrik_solve_chains.
uint fc_kind[FABRIK_CHAIN];
vec4 fc_lim[FABRIK_CHAIN];
vec3 fc_r0[FABRIK_WORKS][FABRIK_CHAIN];
vec3 fc_h0[FABRIK_WORKS][FABRIK_CHAIN];
// Per limited joint: its frame, the input direction of the bone into it,
// and the frame turned as that bone stands (kept for the forward pass).
vec3 fc_r[FABRIK_WORKS][FABRIK_CHAIN];
vec3 fc_h[FABRIK_WORKS][FABRIK_CHAIN];
vec3 fc_u[FABRIK_WORKS][FABRIK_CHAIN];
vec3 fc_tr[FABRIK_WORKS][FABRIK_CHAIN];
vec3 fc_th[FABRIK_WORKS][FABRIK_CHAIN];

// Limited joint k of chain w: its frame turned with the bone into it
// (from joint k - 1 at q to k at p), and that bone's unit direction v.
void fabrik_chain_frame(int w, int k, vec3 q, vec3 p, out vec3 v) {
    fc_tr[w][k] = fc_r[w][k];
    fc_th[w][k] = fc_h[w][k];
    v = fc_u[w][k];
    if (k > 0) {
        precise vec3 into = p - q;
        v = fabrik_unit(into, sqrt(fabrik_dot(into, into)), fc_u[w][k]);
        fabrik_turn_frame(fc_u[w][k], v, fc_tr[w][k], fc_th[w][k]);
    }
}
#endif

#ifdef LIMITED_JOINTS
// Sets up limited joint k of chain w as the chain starts: k at p, its
// parent at q, the bone between them of length len. Per joint, not per
// chain: a function that takes the chains' arrays copies them in and out
// on lavapipe.
void fabrik_chain_limit_init(int w, int k, vec3 q, vec3 p, float len) {
    fabrik_frame_basis(fc_r0[w][k], fc_h0[w][k], fc_r[w][k], fc_h[w][k]);
    if (k > 0) {
        precise vec3 into = p - q;
        fc_u[w][k] = fabrik_unit(into, len, vec3(0.0, 1.0, 0.0));
    }
    vec3 v;
    fabrik_chain_frame(w, k, q, p, v);
}

#endif
// Forward pass: where joint k of chain w goes, pulled by its placed child
// at c (bone of length len), from where it is at p.
vec3 fabrik_chain_parent(int w, int k, vec3 p, vec3 c, float len) {
#ifdef LIMITED_JOINTS
    if (fc_kind[k] != 0u) {
        return fabrik_limit_parent_at(p, c, len, fc_kind[k], fc_lim[k], fc_tr[w][k], fc_th[w][k]);
    }
#endif
    return fabrik_toward_sel(c, p, len);
}

// Backward pass: where the child at c of joint k of chain w goes, k at p
// placed (its parent at q; bone of length len).
vec3 fabrik_chain_child(int w, int k, vec3 q, vec3 p, vec3 c, float len) {
#ifdef LIMITED_JOINTS
    if (fc_kind[k] != 0u) {
        vec3 v;
        fabrik_chain_frame(w, k, q, p, v);
        vec3 d = fabrik_child_dir(p, c);
        if (k > 0) {
            vec2 twist = fabrik_twist_of(fc_kind[k], fc_kind[k - 1], fc_lim[k - 1]);
            if (twist != vec2(0.0)) {
                fabrik_roll_frame(d, v, twist, fc_tr[w][k], fc_th[w][k]);
            }
        }
        return fabrik_limit_child_at(p, d, len, fc_kind[k], fc_lim[k], fc_tr[w][k], fc_th[w][k]);
    }
#endif
    return fabrik_toward_sel(p, c, len);
}

// Solves the chains held in cp (positions, in place) with effector
// targets te; writes the iterations each ran.
void fabrik_solve_chains(inout vec3 cp[FABRIK_WORKS][FABRIK_CHAIN], vec3 te[FABRIK_WORKS],
                         FabrikParams params, out uint iters[FABRIK_WORKS]) {
    f_fast = (params.flags & FABRIK_FAST) != 0u;
    float cl[FABRIK_WORKS][FABRIK_CHAIN];
    float tol2[FABRIK_WORKS];
    bool running[FABRIK_WORKS];
    [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
        cl[w][0] = 0.0;
        precise float reach = 0.0;
        [[unroll]] for (int i = 1; i < FABRIK_CHAIN; i++) {
            cl[w][i] = fabrik_length(cp[w][i] - cp[w][i - 1]);
            reach = reach + cl[w][i];
        }
        precise float tol = params.tolerance * reach;
        precise float t2 = tol * tol;
        tol2[w] = t2;
#ifdef LIMITED_JOINTS
        [[unroll]] for (int k = 0; k < FABRIK_CHAIN - 1; k++) {
            if (fc_kind[k] != 0u) {
                fabrik_chain_limit_init(w, k, cp[w][max(k - 1, 0)], cp[w][k], cl[w][k]);
            }
        }
        // Limited chains are not simple chains: no straight shortcut.
        bool bent = true;
#else
        // Unreachable: laid straight from the root towards the target.
        precise vec3 d = te[w] - cp[w][0];
        float dist = fabrik_length(d);
        bool straight = dist > reach;
        precise float s = 1.0 / (straight ? dist : 1.0);
        precise vec3 u = d * s;
        [[unroll]] for (int i = 1; i < FABRIK_CHAIN; i++) {
            precise vec3 r = cp[w][i - 1] + u * cl[w][i];
            cp[w][i] = straight ? r : cp[w][i];
        }
        bool bent = !straight;
#endif
        precise vec3 m = cp[w][FABRIK_CHAIN - 1] - te[w];
        precise float m2 = m.x * m.x + m.y * m.y + m.z * m.z;
        running[w] = bent && !(m2 <= t2);
        iters[w] = 0u;
    }
    for (uint it = 0u; it < params.max_iterations; it++) {
        bool any_running = false;
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            any_running = any_running || running[w];
        }
        if (!any_running) {
            break;
        }
        // The forward pass proposes positions beside the chain's; the
        // backward pass keeps a stopped chain's joints with one select per
        // joint instead of one per joint and pass.
        vec3 fwd[FABRIK_WORKS][FABRIK_CHAIN];
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            fwd[w][FABRIK_CHAIN - 1] = te[w];
        }
        [[unroll]] for (int i = FABRIK_CHAIN - 1; i >= 2; i--) {
            [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
                fwd[w][i - 1] = fabrik_chain_parent(w, i - 1, cp[w][i - 1], fwd[w][i], cl[w][i]);
            }
        }
        [[unroll]] for (int i = 1; i < FABRIK_CHAIN; i++) {
            [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
                vec3 q = cp[w][max(i - 2, 0)];
                vec3 r = fabrik_chain_child(w, i - 1, q, cp[w][i - 1], fwd[w][i], cl[w][i]);
                cp[w][i] = running[w] ? r : cp[w][i];
            }
        }
        [[unroll]] for (int w = 0; w < FABRIK_WORKS; w++) {
            iters[w] += running[w] ? 1u : 0u;
            precise vec3 e = cp[w][FABRIK_CHAIN - 1] - te[w];
            precise float e2 = e.x * e.x + e.y * e.y + e.z * e.z;
            running[w] = running[w] && !(e2 <= tol2[w]);
        }
    }
}
#endif

#endif
