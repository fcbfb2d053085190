#version 450
// Kernel 3: one invocation = one tile of `params.tile` candidates (character
// × ghost × stroke piece), each of `params.controllers` rows. The invocation
// projects every controller with the ghost's screen offset, finds the rows
// nearest the piece's two ends, scores each candidate (sum of the two end
// distances, report §3.1) and reduces its tile to the best candidate with the
// tie rule (lower score, then lower candidate index). The host reduces the
// tiles' winners with the same rule (croquis_reference::kernels::score::best_of).
// The reduction stays inside the invocation, not across a workgroup, because
// the kernel contract gives each work item its own output row and the CPU
// twin (cpu-reference/src/kernels/score.rs) sees one work item at a time.
#include "kernel.glsl"
#include "score.glsl"

layout(local_size_x = WG_SIZE) in;

layout(std430, binding = 0) readonly buffer Table { ScoreCandidate candidates[]; };
layout(std430, binding = 1) readonly buffer Items { ScoreItem items[]; };
layout(std430, binding = 2) writeonly buffer Outs { ScoreOut outs[]; };
DECLARE_PUSH(ScoreParams)

void main() {
    WORK_INDEX(work)
    uint n = pc.params.controllers;
    uint tile = pc.params.tile;
    CameraGpu cam = score_camera(pc.params);
    ScoreOut best = score_empty();
    uint flags = 0u;
    uint scored = 0u;
    uint base = work * tile * n;
    for (uint t = 0u; t < tile; ++t) {
        uint first = base + t * n;
        uint index = items[first].candidate;
        if (index == SCORE_SKIP) {
            continue;
        }
        if (index >= pc.params.candidate_count) {
            flags |= SCORE_BAD_CANDIDATE;
            continue;
        }
        ScoreCandidate cand = candidates[index];
        float best_s = 0.0;
        float best_e = 0.0;
        uint row_s = SCORE_SKIP;
        uint row_e = SCORE_SKIP;
        for (uint r = 0u; r < n; ++r) {
            ScoreItem item = items[first + r];
            if (item.candidate == SCORE_SKIP) {
                continue;
            }
            ScreenPoint p = project_point(cam, item.position);
            if (p.flags != 0u) {
                continue;
            }
            precise vec2 px = p.pixel + cand.offset;
            float ds = score_distance2(px, cand.start);
            float de = score_distance2(px, cand.end);
            if (row_s == SCORE_SKIP || ds < best_s) {
                best_s = ds;
                row_s = r;
            }
            if (row_e == SCORE_SKIP || de < best_e) {
                best_e = de;
                row_e = r;
            }
        }
        if (row_s == SCORE_SKIP || row_e == SCORE_SKIP) {
            continue;
        }
        precise float sd = sqrt(best_s);
        precise float ed = sqrt(best_e);
        precise float total = sd + ed;
        ScoreOut s = ScoreOut(total, sd, ed, index, row_s, row_e, 0u, 1u);
        scored += 1u;
        if (scored == 1u || score_better(s, best)) {
            best = s;
        }
    }
    if (scored == 0u) {
        flags |= SCORE_EMPTY;
    }
    best.flags = flags;
    best.scored = scored;
    outs[work] = best;
}
