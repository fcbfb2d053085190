//! Link-only crate: Debian ships `libshaderc_combined.a` without glslang and
//! SPIRV-Tools, so whatever links shaderc statically also depends on this
//! crate, whose build script adds those static libraries to the link line.
