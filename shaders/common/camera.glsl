// Mirrors croquis_reference::layout::CameraGpu.
#ifndef CROQUIS_CAMERA_GLSL
#define CROQUIS_CAMERA_GLSL

struct CameraGpu {
    mat4 view_proj;
    mat4 inv_view_proj;
    vec4 eye;
    vec4 forward;
    vec4 viewport;
};

#endif
