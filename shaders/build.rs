//! Compiles `shaders/*.comp` with shaderc, validates and reflects them with
//! naga, and writes `OUT_DIR/shaders.rs` (a deterministic table, sorted by
//! name). Any compile or validation error fails the build with the shader's
//! own message.
//!
//! A shader may declare compile-time variants with a line
//! `// croquis:variants NAME=v,a..=b,… [NAME2=…]` (unsigned values):
//! besides its plain entry it is then compiled once per name and value
//! with `#define NAME v`, as entries named `<stem>@NAME=v` (so a kernel can
//! pick, say, a fully unrolled shader for its joint count, or another
//! for a limited chain of that count). A line
//! `// croquis:works_per_invocation N` makes each variant invocation handle
//! `N` consecutive work items (compiled with `#define WORKS_PER_INVOCATION N`,
//! recorded in the table so the engine dispatches `N` times fewer
//! invocations); the plain build always handles one.

extern crate croquis_glslang_link;

use naga::{AddressSpace, Module, TypeInner};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    if let Err(e) = run() {
        eprintln!("{e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let dir = PathBuf::from(env("CARGO_MANIFEST_DIR")?);
    println!("cargo:rerun-if-changed={}", dir.join("common").display());
    let mut comps: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| format!("reading {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "comp"))
        .collect();
    comps.sort();
    let compiler = shaderc::Compiler::new().map_err(|e| format!("shaderc: {e}"))?;
    let mut table = String::from(
        "/// Every compiled shader, sorted by name.\npub static SHADERS: &[Shader] = &[\n",
    );
    for path in &comps {
        println!("cargo:rerun-if-changed={}", path.display());
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .ok_or("bad shader name")?;
        let source =
            std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let works = works_per_invocation(&source).map_err(|e| format!("{stem}.comp: {e}"))?;
        let mut builds = vec![(stem.to_string(), None)];
        for (define, values) in variants(&source).map_err(|e| format!("{stem}.comp: {e}"))? {
            for v in values {
                builds.push((format!("{stem}@{define}={v}"), Some((define.clone(), v))));
            }
        }
        for (name, define) in &builds {
            // Only variant builds take several works per invocation.
            let works = if define.is_some() { works } else { 1 };
            let words = compile(
                &compiler,
                path,
                &source,
                &dir.join("common"),
                define.as_ref(),
                works,
            )?;
            let (module, scalar_layout) = validate(&words, name, &source)?;
            let build = Build {
                name,
                stem,
                variant: define.as_ref().map(|(d, v)| (d.as_str(), *v)),
                works,
                scalar_layout,
            };
            write_entry(&mut table, &build, &words, &module)?;
        }
    }
    table.push_str("];\n");
    let out = PathBuf::from(env("OUT_DIR")?).join("shaders.rs");
    std::fs::write(&out, table).map_err(|e| format!("writing {}: {e}", out.display()))
}

fn env(key: &str) -> Result<String, String> {
    std::env::var(key).map_err(|_| format!("{key} is not set"))
}

/// The `NAME=v,a..=b` groups of a shader's `// croquis:variants` line
/// (none without one).
fn variants(source: &str) -> Result<Vec<(String, Vec<u32>)>, String> {
    let Some(spec) = source
        .lines()
        .find_map(|l| l.trim().strip_prefix("// croquis:variants "))
    else {
        return Ok(Vec::new());
    };
    let mut groups: Vec<(String, Vec<u32>)> = Vec::new();
    for group in spec.split_whitespace() {
        let (define, list) = group
            .split_once('=')
            .ok_or(format!("variants `{group}`: expected NAME=values"))?;
        if groups.iter().any(|(d, _)| d == define) {
            return Err(format!("variants: `{define}` named twice"));
        }
        let bad = |v: &str| format!("variants `{group}`: `{v}` is not a value or a..=b range");
        let mut values = Vec::new();
        for item in list.split(',') {
            match item.split_once("..=") {
                Some((a, b)) => {
                    let a: u32 = a.parse().map_err(|_| bad(item))?;
                    let b: u32 = b.parse().map_err(|_| bad(item))?;
                    values.extend(a..=b);
                }
                None => values.push(item.parse().map_err(|_| bad(item))?),
            }
        }
        values.sort_unstable();
        values.dedup();
        groups.push((define.to_string(), values));
    }
    Ok(groups)
}

/// The `// croquis:works_per_invocation N` line of a shader (1 without).
fn works_per_invocation(source: &str) -> Result<u32, String> {
    match source
        .lines()
        .find_map(|l| l.trim().strip_prefix("// croquis:works_per_invocation "))
    {
        None => Ok(1),
        Some(n) => match n.trim().parse() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(format!(
                "works_per_invocation `{n}` is not a positive integer"
            )),
        },
    }
}

fn compile(
    compiler: &shaderc::Compiler,
    path: &Path,
    source: &str,
    include_dir: &Path,
    define: Option<&(String, u32)>,
    works: u32,
) -> Result<Vec<u32>, String> {
    let mut options =
        shaderc::CompileOptions::new().map_err(|e| format!("shaderc options: {e}"))?;
    if let Some((name, value)) = define {
        options.add_macro_definition(name, Some(&value.to_string()));
        options.add_macro_definition("WORKS_PER_INVOCATION", Some(&works.to_string()));
    }
    // SPIR-V 1.3: glslang emits OpCopyLogical for 1.4+, which naga cannot read.
    options.set_target_env(
        shaderc::TargetEnv::Vulkan,
        shaderc::EnvVersion::Vulkan1_1 as u32,
    );
    options.set_optimization_level(shaderc::OptimizationLevel::Zero);
    let include_dir = include_dir.to_path_buf();
    options.set_include_callback(move |name, _, _, _| {
        let p = include_dir.join(name);
        println!("cargo:rerun-if-changed={}", p.display());
        let content = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(shaderc::ResolvedInclude {
            resolved_name: p.display().to_string(),
            content,
        })
    });
    let file = path.display().to_string();
    let artifact = compiler
        .compile_into_spirv(
            source,
            shaderc::ShaderKind::Compute,
            &file,
            "main",
            Some(&options),
        )
        .map_err(|e| match define {
            Some((name, value)) => format!("shader compile failed ({name}={value}):\n{e}"),
            None => format!("shader compile failed:\n{e}"),
        })?;
    Ok(artifact.as_binary().to_vec())
}

/// naga-validates the module. A source that declares
/// `GL_EXT_scalar_block_layout` may lay its buffers out beyond naga's
/// std430 rules (a `vec3` at offset 12): then every check but the struct
/// layouts runs, the layout test compares each row with its Rust type, and
/// the module is marked as needing the `scalarBlockLayout` feature (`true`).
fn validate(words: &[u32], name: &str, source: &str) -> Result<(Module, bool), String> {
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    let module = naga::front::spv::parse_u8_slice(&bytes, &naga::front::spv::Options::default())
        .map_err(|e| format!("{name}.comp: naga could not read the SPIR-V: {e}"))?;
    let check = |flags| {
        naga::valid::Validator::new(flags, naga::valid::Capabilities::all())
            .validate(&module)
            .map(|_| ())
            .map_err(|e| format!("{name}.comp: naga validation failed: {e:?}"))
    };
    let strict = check(naga::valid::ValidationFlags::all());
    let scalar = match strict {
        Ok(()) => false,
        Err(e) if !source.contains("GL_EXT_scalar_block_layout") => return Err(e),
        Err(_) => {
            check(
                naga::valid::ValidationFlags::all() - naga::valid::ValidationFlags::STRUCT_LAYOUTS,
            )?;
            true
        }
    };
    Ok((module, scalar))
}

/// The layout of a struct type as Rust source for a `StructLayout`.
fn struct_layout(
    module: &Module,
    ty: naga::Handle<naga::Type>,
    size: u32,
) -> Result<String, String> {
    let t = &module.types[ty];
    let TypeInner::Struct { members, .. } = &t.inner else {
        return Err(format!("expected a struct, found {:?}", t.inner));
    };
    let mut s = format!(
        "StructLayout {{ type_name: {:?}, size: {size}, members: &[",
        t.name.as_deref().unwrap_or("")
    );
    for m in members {
        let _ = write!(
            s,
            "Member {{ name: {:?}, offset: {} }}, ",
            m.name.as_deref().unwrap_or(""),
            m.offset
        );
    }
    s.push_str("] }");
    Ok(s)
}

/// What one table entry records besides the module.
struct Build<'a> {
    name: &'a str,
    stem: &'a str,
    variant: Option<(&'a str, u32)>,
    works: u32,
    scalar_layout: bool,
}

fn write_entry(
    out: &mut String,
    build: &Build,
    words: &[u32],
    module: &Module,
) -> Result<(), String> {
    let &Build {
        name,
        stem,
        variant,
        works,
        scalar_layout,
    } = build;
    let entry = module
        .entry_points
        .first()
        .ok_or(format!("{name}.comp has no entry point"))?;
    let mut bindings = Vec::new();
    let mut push = None;
    for (_, var) in module.global_variables.iter() {
        match var.space {
            AddressSpace::Storage { .. } => {
                let binding = var
                    .binding
                    .as_ref()
                    .ok_or(format!("{name}: storage buffer without binding"))?;
                let row = buffer_row(module, var.ty)
                    .map_err(|e| format!("{name}: binding {}: {e}", binding.binding))?;
                bindings.push((binding.binding, row));
            }
            AddressSpace::Immediate => push = Some(var.ty),
            _ => {}
        }
    }
    bindings.sort_by_key(|b| b.0);
    let push_ty = push.ok_or(format!("{name}.comp has no push-constant block"))?;
    let (push_size, params) =
        push_params(module, push_ty).map_err(|e| format!("{name}: push constants: {e}"))?;
    let _ = writeln!(
        out,
        "    Shader {{\n        name: {name:?},\n        stem: {stem:?},"
    );
    match variant {
        Some((define, value)) => {
            let _ = writeln!(
                out,
                "        variant: Some(Variant {{ define: {define:?}, value: {value} }}),"
            );
        }
        None => out.push_str("        variant: None,\n"),
    }
    let _ = writeln!(out, "        works_per_invocation: {works},");
    let _ = writeln!(out, "        scalar_layout: {scalar_layout},");
    let _ = write!(out, "        spirv: &[");
    for (i, w) in words.iter().enumerate() {
        if i % 8 == 0 {
            out.push_str("\n            ");
        }
        let _ = write!(out, "{w:#010x}, ");
    }
    let _ = writeln!(
        out,
        "\n        ],\n        workgroup_size: {:?},",
        entry.workgroup_size
    );
    out.push_str("        bindings: &[\n");
    for (binding, row) in bindings {
        let _ = writeln!(
            out,
            "            Binding {{ binding: {binding}, row: {row} }},"
        );
    }
    let _ = writeln!(
        out,
        "        ],\n        push_constant_size: {push_size},\n        params: {params},\n    }},"
    );
    Ok(())
}

/// A storage block `{ Row rows[]; }`: the layout of `Row`.
fn buffer_row(module: &Module, block: naga::Handle<naga::Type>) -> Result<String, String> {
    let TypeInner::Struct { members, .. } = &module.types[block].inner else {
        return Err("storage buffer is not a block".into());
    };
    let [member] = members.as_slice() else {
        return Err("storage block must hold exactly one runtime array".into());
    };
    match module.types[member.ty].inner {
        TypeInner::Array { base, stride, .. } => struct_layout(module, base, stride),
        ref other => Err(format!("storage block member is {other:?}, not an array")),
    }
}

/// The push-constant block `{ uvec4 dispatch; Params params; }`.
fn push_params(module: &Module, block: naga::Handle<naga::Type>) -> Result<(u32, String), String> {
    let TypeInner::Struct { members, span } = &module.types[block].inner else {
        return Err("not a block".into());
    };
    let params = members
        .iter()
        .find(|m| m.name.as_deref() == Some("params"))
        .ok_or("no member named `params`")?;
    if params.offset != 16 {
        return Err(format!(
            "`params` must follow a uvec4 header at offset 16, found {}",
            params.offset
        ));
    }
    let size = module.types[params.ty].inner.size(module.to_ctx());
    Ok((*span, struct_layout(module, params.ty, size)?))
}
