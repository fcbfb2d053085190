//! Writing outputs without ever losing a user's data.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a new file at `path`. An existing file is never
/// overwritten and no half-written file is ever left at `path`: the bytes
/// go to a temporary file in the same folder, synced, then hard-linked to
/// `path` (which fails if `path` exists, unlike a rename) and the
/// temporary removed.
pub fn write_new(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if path.exists() {
        return Err(std::io::ErrorKind::AlreadyExists.into());
    }
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::hard_link(&tmp, path));
    let _ = std::fs::remove_file(&tmp);
    written
}
