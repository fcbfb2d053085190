//! The batch ledger (`croquis-batch.jsonl` in the output folder): one line
//! per job event, so that `--resume` knows which outputs are complete and
//! from which inputs, and which files a killed run was writing.
//!
//! A job appends `{"job", "state": "writing", "files"}` before it writes
//! anything and `{"job", "state": "done", "digest", "files"}` after its
//! files are all in place (each written atomically). On resume, a job
//! whose last line is `done` with the same digest and whose files all
//! exist is skipped; files of a job left `writing` are the killed run's
//! own and are removed before the job runs again. A file at an output path
//! that the ledger never listed is the user's: the job fails rather than
//! overwrite it.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One ledger line.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// Job id.
    pub job: String,
    /// `writing` or `done`.
    pub state: State,
    /// Input digest ([`digest`]), on `done`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub digest: Option<String>,
    /// The job's files, relative to the output folder.
    pub files: Vec<PathBuf>,
}

/// A job's state in the ledger.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// Its files are being written.
    Writing,
    /// Its files are complete.
    Done,
}

/// The ledger of one output folder (and shard).
#[derive(Debug)]
pub struct Ledger {
    path: PathBuf,
    last: HashMap<String, Entry>,
}

impl Ledger {
    /// Opens (or starts) the ledger at `path`; unreadable lines (a line cut
    /// by a kill) are ignored.
    pub fn open(path: &Path) -> std::io::Result<Self> {
        let mut last = HashMap::new();
        match std::fs::read_to_string(path) {
            Ok(text) => {
                for entry in text
                    .lines()
                    .filter_map(|l| serde_json::from_str::<Entry>(l).ok())
                {
                    last.insert(entry.job.clone(), entry);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
        Ok(Self {
            path: path.to_path_buf(),
            last,
        })
    }

    /// The job's last entry.
    pub fn last(&self, job: &str) -> Option<&Entry> {
        self.last.get(job)
    }

    /// Appends entries and syncs them to disk (one sync for all).
    pub fn append_all(&mut self, entries: impl IntoIterator<Item = Entry>) -> std::io::Result<()> {
        let entries: Vec<Entry> = entries.into_iter().collect();
        if entries.is_empty() {
            return Ok(());
        }
        let mut text = String::new();
        for entry in &entries {
            text.push_str(&serde_json::to_string(entry).map_err(std::io::Error::other)?);
            text.push('\n');
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)?;
        file.write_all(text.as_bytes())?;
        file.sync_data()?;
        for entry in entries {
            self.last.insert(entry.job.clone(), entry);
        }
        Ok(())
    }
}

/// FNV-1a, 64 bits, as 16 hex digits: a digest to notice changed inputs
/// (not a defence against crafted collisions).
pub fn digest(parts: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in part.iter().chain(&(part.len() as u64).to_le_bytes()) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}
