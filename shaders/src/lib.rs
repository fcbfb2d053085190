//! The compiled compute shaders and what naga reflected from them.
//!
//! `build.rs` compiles every `shaders/*.comp` to SPIR-V with shaderc,
//! validates the module with naga and records its bindings, workgroup size
//! and struct layouts, so descriptor layouts and the layout test come from
//! the shader itself rather than from hand-written tables.

/// One member of a reflected struct.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Member {
    /// GLSL member name.
    pub name: &'static str,
    /// Byte offset in the struct.
    pub offset: u32,
}

/// The row type of a storage buffer or the push-constant params struct.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StructLayout {
    /// GLSL type name.
    pub type_name: &'static str,
    /// Row size in bytes (the array stride for buffers).
    pub size: u32,
    /// Members in declaration order.
    pub members: &'static [Member],
}

/// A storage-buffer binding in descriptor set 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    /// Binding number.
    pub binding: u32,
    /// The row type of the buffer's runtime array.
    pub row: StructLayout,
}

/// The `#define` a shader variant was compiled with (declared in the
/// shader by a `// croquis:variants NAME=…` line).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    /// Macro name, e.g. `JOINTS`.
    pub define: &'static str,
    /// Its value.
    pub value: u32,
}

/// A compiled, validated compute shader.
#[derive(Clone, Copy, Debug)]
pub struct Shader {
    /// Table key: the file stem (`shaders/<name>.comp`) for the plain
    /// build, `<stem>@<DEFINE>=<value>` for a variant.
    pub name: &'static str,
    /// File stem of the source.
    pub stem: &'static str,
    /// The define of a variant build; `None` for the plain build.
    pub variant: Option<Variant>,
    /// Consecutive work items one invocation handles (1 for plain builds;
    /// see `// croquis:works_per_invocation` in `build.rs`).
    pub works_per_invocation: u32,
    /// Whether its buffers use the scalar block layout
    /// (`GL_EXT_scalar_block_layout`): a device runs it only with the
    /// `scalarBlockLayout` feature enabled.
    pub scalar_layout: bool,
    /// SPIR-V words.
    pub spirv: &'static [u32],
    /// `local_size_x/y/z`.
    pub workgroup_size: [u32; 3],
    /// Storage buffers, by binding number.
    pub bindings: &'static [Binding],
    /// Push-constant block size in bytes.
    pub push_constant_size: u32,
    /// Layout of the push-constant member named `params`.
    pub params: StructLayout,
}

include!(concat!(env!("OUT_DIR"), "/shaders.rs"));

/// The shader with this name, if the crate has one.
pub fn shader(name: &str) -> Option<&'static Shader> {
    SHADERS.iter().find(|s| s.name == name)
}

/// The variant of shader `stem` compiled with `#define {define} {value}`,
/// if the shader declares one.
pub fn shader_variant(stem: &str, define: &str, value: u32) -> Option<&'static Shader> {
    SHADERS.iter().find(|s| {
        s.stem == stem
            && s.variant
                .is_some_and(|v| v.define == define && v.value == value)
    })
}
