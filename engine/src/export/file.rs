//! Writing outputs without ever losing a user's data.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a new file at `path`. An existing file is never
/// overwritten, a symbolic link at `path` never followed (even one that
/// points nowhere), and no half-written file is ever left at `path`: the bytes
/// go to a temporary file in the same folder, synced, then hard-linked to
/// `path` (which fails if `path` exists, unlike a rename) and the
/// temporary removed.
pub fn write_new(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    match path.symlink_metadata() {
        Ok(m) if m.file_type().is_symlink() => return Err(symbolic_link()),
        Ok(_) => return Err(std::io::ErrorKind::AlreadyExists.into()),
        Err(_) => {}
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

/// Creates the folders of `relative` below `root` that are missing. A
/// symbolic link on the way is refused, never followed: a link left inside
/// an output folder would send the files written below it anywhere.
pub fn create_folders_inside(root: &Path, relative: &Path) -> std::io::Result<()> {
    let mut at = root.to_path_buf();
    for part in relative.components() {
        let std::path::Component::Normal(name) = part else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("`{}` must be a plain relative path", relative.display()),
            ));
        };
        at.push(name);
        match at.symlink_metadata() {
            Ok(m) if m.file_type().is_symlink() => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "{} is a symbolic link: Croquis never writes through one",
                        at.display()
                    ),
                ))
            }
            Ok(_) => {}
            Err(_) => std::fs::create_dir(&at)?,
        }
    }
    Ok(())
}

fn symbolic_link() -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::AlreadyExists,
        "a symbolic link is there: Croquis never writes through one",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symbolic_links_are_never_written_through() {
        let dir = std::env::temp_dir().join(format!("croquis-file-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("out")).unwrap();
        let elsewhere = dir.join("elsewhere");
        std::fs::create_dir_all(&elsewhere).unwrap();
        std::os::unix::fs::symlink(&elsewhere, dir.join("out/sub")).unwrap();
        std::os::unix::fs::symlink(elsewhere.join("gone.bin"), dir.join("out/dangling.bin"))
            .unwrap();
        let refused = create_folders_inside(&dir.join("out"), Path::new("sub/deeper")).unwrap_err();
        assert!(refused.to_string().contains("symbolic link"), "{refused}");
        let refused = write_new(&dir.join("out/dangling.bin"), b"x").unwrap_err();
        assert!(refused.to_string().contains("symbolic link"), "{refused}");
        assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0);
        create_folders_inside(&dir.join("out"), Path::new("a/b")).unwrap();
        write_new(&dir.join("out/a/b/c.bin"), b"x").unwrap();
        assert_eq!(std::fs::read(dir.join("out/a/b/c.bin")).unwrap(), b"x");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
