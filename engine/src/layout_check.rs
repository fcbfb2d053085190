//! Proof that each Rust Pod batch type and the shader's std430 struct agree:
//! same size, same members at the same offsets, in the same order.

use croquis_reference::kernel::Kernel;
use croquis_reference::layout::FieldLayout;
use croquis_shaders::{Shader, StructLayout};

/// Compares one reflected struct with a Rust type; the first difference.
pub fn compare<T: FieldLayout>(rust_name: &str, reflected: &StructLayout) -> Result<(), String> {
    let size = size_of::<T>() as u32;
    if reflected.size != size {
        return Err(format!(
            "{rust_name} is {size} bytes, GLSL {} is {} bytes",
            reflected.type_name, reflected.size
        ));
    }
    let rust: Vec<(&str, u32)> = T::FIELDS.iter().map(|&(n, o)| (n, o as u32)).collect();
    let glsl: Vec<(&str, u32)> = reflected
        .members
        .iter()
        .map(|m| (m.name, m.offset))
        .collect();
    if rust != glsl {
        return Err(format!(
            "{rust_name} fields {rust:?} differ from GLSL {} members {glsl:?}",
            reflected.type_name
        ));
    }
    Ok(())
}

/// Checks the table, item, output and params types of `K` against `shader`.
pub fn check_kernel_layout<K: Kernel>(shader: &Shader) -> Result<(), String> {
    let row = |binding: u32| {
        shader
            .bindings
            .iter()
            .find(|b| b.binding == binding)
            .map(|b| b.row)
            .ok_or(format!("{} has no binding {binding}", shader.name))
    };
    compare::<K::Table>(std::any::type_name::<K::Table>(), &row(0)?)?;
    compare::<K::Item>(std::any::type_name::<K::Item>(), &row(1)?)?;
    compare::<K::Out>(std::any::type_name::<K::Out>(), &row(2)?)?;
    compare::<K::Params>(std::any::type_name::<K::Params>(), &shader.params)
}
