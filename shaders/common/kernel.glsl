// Shared by every kernel: the push-constant header and the work index.
// Mirrors croquis-engine's dispatch header: dispatch.x = work items in this
// chunk; the engine binds each chunk's buffer ranges, so indices start at 0.
#ifndef CROQUIS_KERNEL_GLSL
#define CROQUIS_KERNEL_GLSL

#define WG_SIZE 64

// Declares the push-constant block `pc` with the kernel's params struct.
#define DECLARE_PUSH(PARAMS) \
    layout(push_constant) uniform Push { uvec4 dispatch; PARAMS params; } pc;

// The invocation's work item; returns from main when past the chunk's end.
#define WORK_INDEX(work) \
    uint work = gl_GlobalInvocationID.x; \
    if (work >= pc.dispatch.x) { return; }

#endif
