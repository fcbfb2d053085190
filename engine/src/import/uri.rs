//! The files a glTF's buffer and image URIs may name: only files inside
//! the glTF's own folder tree. A service that edits uploaded files must
//! not read a local file because an upload names it (and then hand its
//! bytes back inside the output), so an absolute path, a URI with a
//! scheme (`file:`, `http:`), a `..` segment and a symbolic link on the way
//! are refused; `data:` URIs carry their bytes and are read as before.

pub use crate::model::error::UriRefusal;
use std::path::{Component, Path, PathBuf};

/// Whether `uri` carries its bytes (`data:`) rather than naming a file.
pub fn is_data(uri: &str) -> bool {
    uri.starts_with("data:")
}

/// The file a relative `uri` names inside `folder`'s tree (checked on
/// disk for symbolic links, not for existence).
pub fn contained_file(folder: &Path, uri: &str) -> Result<PathBuf, UriRefusal> {
    if has_scheme(uri) {
        return Err(UriRefusal::Scheme);
    }
    let name = uri_unescape(uri).ok_or(UriRefusal::NotUtf8)?;
    let bytes = name.as_bytes();
    let drive = bytes.len() >= 2 && bytes[0].is_ascii_alphabetic() && bytes[1] == b':';
    if name.starts_with('/') || name.starts_with('\\') || drive {
        return Err(UriRefusal::Absolute);
    }
    if name.contains('\\') {
        return Err(UriRefusal::Backslash);
    }
    let relative = Path::new(&name);
    let mut at = folder.to_path_buf();
    for part in relative.components() {
        match part {
            Component::Normal(p) => at.push(p),
            Component::CurDir => {}
            Component::ParentDir => return Err(UriRefusal::ClimbsOut),
            Component::RootDir | Component::Prefix(_) => return Err(UriRefusal::Absolute),
        }
        if at
            .symlink_metadata()
            .is_ok_and(|m| m.file_type().is_symlink())
        {
            return Err(UriRefusal::SymbolicLink);
        }
    }
    Ok(at)
}

/// A URI scheme: letters, digits, `+`, `-` or `.` after a letter, then `:`
/// (RFC 3986), before any `/`. A one-letter "scheme" is a drive letter,
/// refused as absolute.
fn has_scheme(uri: &str) -> bool {
    let Some(colon) = uri.find(':') else {
        return false;
    };
    let scheme = &uri[..colon];
    scheme.len() > 1
        && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
        && scheme
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
}

/// Decodes `%XX` escapes of a relative URI (None unless UTF-8).
fn uri_unescape(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (bytes[i], hex) {
            (b'%', Some(v)) => {
                out.push(v);
                i += 3;
            }
            (b, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_relative_paths_inside_the_folder_pass() {
        let folder = std::env::temp_dir().join(format!("croquis-uri-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&folder);
        std::fs::create_dir_all(folder.join("sub")).unwrap();
        let cases = [
            ("a.bin", Ok(folder.join("a.bin"))),
            ("sub/a%20b.bin", Ok(folder.join("sub/a b.bin"))),
            ("./a.bin", Ok(folder.join("a.bin"))),
            ("/etc/passwd", Err(UriRefusal::Absolute)),
            ("%2Fetc%2Fpasswd", Err(UriRefusal::Absolute)),
            ("C:/secret.bin", Err(UriRefusal::Absolute)),
            ("file:///etc/passwd", Err(UriRefusal::Scheme)),
            ("FILE:a.bin", Err(UriRefusal::Scheme)),
            ("https://example.com/a.bin", Err(UriRefusal::Scheme)),
            ("../a.bin", Err(UriRefusal::ClimbsOut)),
            ("sub/../../a.bin", Err(UriRefusal::ClimbsOut)),
            ("sub/%2E%2E/a.bin", Err(UriRefusal::ClimbsOut)),
            ("sub\\..\\a.bin", Err(UriRefusal::Backslash)),
            ("%FF.bin", Err(UriRefusal::NotUtf8)),
        ];
        for (uri, want) in cases {
            assert_eq!(contained_file(&folder, uri), want, "{uri}");
        }
        std::os::unix::fs::symlink("/etc/hostname", folder.join("link.bin")).unwrap();
        std::os::unix::fs::symlink("/etc", folder.join("dir")).unwrap();
        assert_eq!(
            contained_file(&folder, "link.bin"),
            Err(UriRefusal::SymbolicLink)
        );
        assert_eq!(
            contained_file(&folder, "dir/hostname"),
            Err(UriRefusal::SymbolicLink)
        );
        std::fs::remove_dir_all(&folder).unwrap();
    }
}
