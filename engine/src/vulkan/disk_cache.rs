//! A `VkPipelineCache` kept on disk, so that lavapipe's shader JIT (tens
//! of seconds for the FABRIK variants) is paid on the first run only.
//!
//! File: `CRQPIPE1`, a little-endian `u32` byte length of the shader-name
//! list, the names built into the cache (one per line), then the Vulkan
//! blob. A file that is truncated, from another device or driver (its
//! `VkPipelineCacheHeaderVersionOne` does not match), or unreadable is
//! ignored and replaced on save: the cache is a speed-up, never a reason to
//! fail. Saved by rename from a temporary file, so a crash never leaves a
//! half-written cache.

use crate::vulkan::device::{CacheIdentity, Device};
use ash::vk;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

const MAGIC: &[u8; 8] = b"CRQPIPE1";
/// Larger files are not read (the Croquis shaders' cache is a few MB).
const MAX_FILE_BYTES: u64 = 512 << 20;

/// The device's pipeline cache and the file it is loaded from and saved to.
pub(crate) struct DiskCache {
    device: Arc<Device>,
    /// The Vulkan cache (null when it could not be created: pipelines are
    /// then built uncached).
    pub(crate) raw: vk::PipelineCache,
    path: Option<PathBuf>,
    /// Shader names the saved file holds, then those built since.
    known: Mutex<BTreeSet<String>>,
    loaded: Vec<String>,
}

/// The file name for `identity` inside `dir`.
fn file_for(dir: &Path, identity: &CacheIdentity) -> PathBuf {
    let uuid: String = identity.uuid.iter().map(|b| format!("{b:02x}")).collect();
    dir.join(format!(
        "pipelines-{:04x}-{:04x}-{uuid}.bin",
        identity.vendor_id, identity.device_id
    ))
}

/// The names and Vulkan blob of a saved file, if it is one for `identity`.
fn parse<'a>(bytes: &'a [u8], identity: &CacheIdentity) -> Option<(Vec<String>, &'a [u8])> {
    let rest = bytes.strip_prefix(MAGIC)?;
    let (len, rest) = rest.split_first_chunk::<4>()?;
    let len = usize::try_from(u32::from_le_bytes(*len)).ok()?;
    let (names, blob) = (rest.get(..len)?, rest.get(len..)?);
    // VkPipelineCacheHeaderVersionOne: size, version, vendor, device, uuid.
    let word = |at: usize| {
        blob.get(at..at + 4)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
    };
    let matches = word(4)? == 1
        && word(8)? == identity.vendor_id
        && word(12)? == identity.device_id
        && blob.get(16..32)? == identity.uuid;
    if !matches {
        return None;
    }
    let names = std::str::from_utf8(names).ok()?;
    Some((names.lines().map(str::to_string).collect(), blob))
}

impl DiskCache {
    /// The cache for `device`, loaded from `dir` when a usable file is
    /// there; `dir = None` keeps it in memory only.
    pub(crate) fn open(device: &Arc<Device>, dir: Option<&Path>) -> Self {
        let identity = device.info().cache_identity;
        let path = dir.map(|d| file_for(d, &identity));
        let bytes = path
            .as_deref()
            .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.len() <= MAX_FILE_BYTES))
            .and_then(|p| std::fs::read(p).ok())
            .unwrap_or_default();
        let (loaded, blob) = parse(&bytes, &identity).unwrap_or_default();
        let info = vk::PipelineCacheCreateInfo::default().initial_data(blob);
        // SAFETY: live device; the blob's header was checked against this
        // device, and implementations must accept (and may ignore) any
        // initial data of a matching header.
        let raw = unsafe { device.raw.create_pipeline_cache(&info, None) }.unwrap_or_default();
        Self {
            device: device.clone(),
            raw,
            path,
            known: Mutex::new(loaded.iter().cloned().collect()),
            loaded,
        }
    }

    /// Shader names the file held when opened.
    pub(crate) fn loaded(&self) -> &[String] {
        &self.loaded
    }

    /// Records that `name` is being built; returns whether it was unknown
    /// (a real compile, worth telling the user about).
    pub(crate) fn note_build(&self, name: &str) -> bool {
        self.known
            .lock()
            .map(|mut k| k.insert(name.to_string()))
            .unwrap_or(false)
    }

    /// Writes the cache to its file (when it has one and learnt shaders).
    fn save(&self) -> std::io::Result<()> {
        let (Some(path), Ok(known)) = (&self.path, self.known.lock()) else {
            return Ok(());
        };
        if known.iter().eq(self.loaded.iter()) || self.raw == vk::PipelineCache::null() {
            return Ok(());
        }
        // SAFETY: the cache is live; pipeline builds hold the pipeline
        // table's lock, and none runs during drop.
        let blob = unsafe { self.device.raw.get_pipeline_cache_data(self.raw) }
            .map_err(|e| std::io::Error::other(format!("vkGetPipelineCacheData: {e}")))?;
        let names = known.iter().cloned().collect::<Vec<_>>().join("\n");
        let mut bytes = Vec::with_capacity(12 + names.len() + blob.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&(names.len() as u32).to_le_bytes());
        bytes.extend_from_slice(names.as_bytes());
        bytes.extend_from_slice(&blob);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let temp = path.with_extension(format!("tmp{}", std::process::id()));
        std::fs::write(&temp, &bytes)?;
        std::fs::rename(&temp, path).inspect_err(|_| {
            let _ = std::fs::remove_file(&temp);
        })
    }
}

impl Drop for DiskCache {
    fn drop(&mut self) {
        if let Err(e) = self.save() {
            eprintln!("croquis: pipeline cache not saved: {e}");
        }
        // SAFETY: pipelines created with this cache do not reference it
        // after creation; a null handle is ignored.
        unsafe { self.device.raw.destroy_pipeline_cache(self.raw, None) };
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const ID: CacheIdentity = CacheIdentity {
        vendor_id: 0x10005,
        device_id: 7,
        uuid: [3; 16],
    };

    fn file(names: &str, id: &CacheIdentity) -> Vec<u8> {
        let mut blob = Vec::new();
        for w in [32u32, 1, id.vendor_id, id.device_id] {
            blob.extend_from_slice(&w.to_le_bytes());
        }
        blob.extend_from_slice(&id.uuid);
        blob.extend_from_slice(b"driver data");
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&(names.len() as u32).to_le_bytes());
        bytes.extend_from_slice(names.as_bytes());
        bytes.extend_from_slice(&blob);
        bytes
    }

    #[test]
    fn a_saved_file_for_this_device_is_read_back() {
        let bytes = file("fabrik\nproject", &ID);
        let (names, blob) = parse(&bytes, &ID).expect("parsed");
        assert_eq!(names, ["fabrik", "project"]);
        assert!(blob.ends_with(b"driver data"));
    }

    /// Another device's file, a truncated file, a wrong name length or a
    /// foreign file are ignored, never read past their end.
    #[test]
    fn unusable_files_are_ignored() {
        let other = CacheIdentity {
            uuid: [4; 16],
            ..ID
        };
        assert!(
            parse(&file("fabrik", &other), &ID).is_none(),
            "other device"
        );
        let bytes = file("fabrik", &ID);
        for cut in 0..bytes.len() - b"driver data".len() {
            assert!(parse(&bytes[..cut], &ID).is_none(), "truncated at {cut}");
        }
        let mut long = bytes.clone();
        long[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(parse(&long, &ID).is_none(), "name length past the end");
        assert!(parse(b"not a cache", &ID).is_none());
        assert_eq!(
            file_for(Path::new("/c"), &ID)
                .file_name()
                .and_then(|n| n.to_str()),
            Some("pipelines-10005-0007-03030303030303030303030303030303.bin")
        );
    }
}
