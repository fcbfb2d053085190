// Mirrors croquis_reference::layout::{ScoreParams, ScoreCandidate, ScoreItem,
// ScoreOut} and the reference twin cpu-reference/src/kernels/score.rs
// (kernel 3: multi-character / ghost bodyline scoring).
#ifndef CROQUIS_SCORE_GLSL
#define CROQUIS_SCORE_GLSL

#include "project.glsl"

const uint SCORE_SKIP = 0xFFFFFFFFu;
const float SCORE_NONE = 3.40282347e+38;
const uint SCORE_EMPTY = 1u;
const uint SCORE_BAD_CANDIDATE = 2u;

struct ScoreParams {
    mat4 view_proj;
    vec2 viewport;
    uint controllers;
    uint tile;
    uint candidate_count;
    uint pad[3];
};

struct ScoreCandidate {
    vec2 start;
    vec2 end;
    vec2 offset;
    uint pad[2];
};

struct ScoreItem {
    vec3 position;
    uint candidate;
};

struct ScoreOut {
    float score;
    float start_distance;
    float end_distance;
    uint candidate;
    uint start;
    uint end;
    uint flags;
    uint scored;
};

ScoreOut score_empty() {
    return ScoreOut(SCORE_NONE, SCORE_NONE, SCORE_NONE, SCORE_SKIP, SCORE_SKIP,
                    SCORE_SKIP, SCORE_EMPTY, 0u);
}

// The batch camera, as project_point reads it (view_proj and viewport).
CameraGpu score_camera(ScoreParams p) {
    return CameraGpu(p.view_proj, p.view_proj, vec4(0.0), vec4(0.0),
                     vec4(p.viewport, 0.0, 0.0));
}

// Squared pixel distance without contraction (reference: distance2).
float score_distance2(vec2 a, vec2 b) {
    precise float dx = a.x - b.x;
    precise float dy = a.y - b.y;
    precise float d = dx * dx + dy * dy;
    return d;
}

// The tie rule: lower score, then lower candidate index (reference: better).
bool score_better(ScoreOut a, ScoreOut b) {
    return a.score < b.score || (a.score == b.score && a.candidate < b.candidate);
}

#endif
