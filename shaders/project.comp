#version 450
// Batched projection: one invocation = one point seen by one table camera.
// Reference twin: cpu-reference/src/kernels/project.rs.
#include "kernel.glsl"
#include "project.glsl"

layout(local_size_x = WG_SIZE) in;

layout(std430, binding = 0) readonly buffer Table { CameraGpu cameras[]; };
layout(std430, binding = 1) readonly buffer Items { ProjectItem items[]; };
layout(std430, binding = 2) writeonly buffer Outs { ScreenPoint outs[]; };
DECLARE_PUSH(ProjectParams)

void main() {
    WORK_INDEX(work)
    ProjectItem item = items[work];
    if (item.camera >= pc.params.camera_count) {
        outs[work] = ScreenPoint(vec2(0.0), 0.0, SCREEN_BAD_CAMERA);
        return;
    }
    outs[work] = project_point(cameras[item.camera], item.position);
}
