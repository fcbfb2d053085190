//! Croquis's own JSON as input: a rig JSON (its rest pose as a clip keyed
//! at frame 0) or a clip written by `croquis trajectory --format json`
//! (`"format": "croquis-trajectory-clip"`, docs/trajectory.md), so that
//! edits chain: one command's output is the next one's input.

use super::ImportedScene;
use crate::model::clip::{Clip, RotationKey, RotationTrack};
use crate::model::error::ModelError;
use crate::model::rig::Rig;
use serde_json::Value;
use std::path::Path;

/// The `format` of a trajectory clip file.
pub const CLIP_FORMAT: &str = "croquis-trajectory-clip";

/// Frames per second given to a rig file's rest clip.
const REST_FRAME_RATE: f32 = 24.0;

/// Reads a rig JSON or a Croquis clip JSON file.
pub fn load(path: &Path) -> Result<ImportedScene, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text)
}

/// A clip file [`parse`] reads back: the rig and one clip (the form
/// `croquis pose` and `croquis surface` write; `croquis trajectory` adds
/// its edit records to the same keys).
pub fn clip_file(rig: &Rig, clip: &Clip) -> String {
    let rig: Value = serde_json::from_str(&rig.to_json()).unwrap_or(Value::Null);
    let file = serde_json::json!({"format": CLIP_FORMAT, "version": 1, "rig": rig, "clip": clip});
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

/// Parses either form (told apart by the clip file's `format` key).
pub fn parse(text: &str) -> Result<ImportedScene, ModelError> {
    let value: Value = serde_json::from_str(text).map_err(|e| ModelError::from_json(&e))?;
    if value.get("format").and_then(Value::as_str) != Some(CLIP_FORMAT) {
        let rig = Rig::from_json(text)?;
        let mut clip = Clip::new("rest", REST_FRAME_RATE, rig.len())?;
        // A rotation key per controller at frame 0: the clip has a frame
        // (a pose to draw on) and holds the rest pose everywhere.
        for c in 0..rig.len() {
            let key = RotationKey {
                frame: 0.0,
                value: rig.rest(c).rotation,
            };
            clip.track_mut(c).rotation = Some(RotationTrack::new(vec![key])?);
        }
        return Ok(ImportedScene::generated(rig, vec![clip]));
    }
    let content = |reason: &str| ModelError::InvalidKeys {
        reason: format!("{CLIP_FORMAT} file: {reason}"),
    };
    let rig_value = value.get("rig").ok_or_else(|| content("no `rig`"))?;
    let rig = Rig::from_json(&rig_value.to_string())?;
    let clip_value = match value.get("clip") {
        Some(c) if !c.is_null() => c,
        _ => {
            return Err(content(
                "it holds an additive layer, not a clip (write the edit with `--output clip`)",
            ))
        }
    };
    let clip: Clip =
        serde_json::from_value(clip_value.clone()).map_err(|e| ModelError::from_json(&e))?;
    if !(clip.frame_rate().is_finite() && clip.frame_rate() > 0.0) {
        return Err(content("the clip's frame rate is not positive"));
    }
    if clip.tracks.len() > rig.len() {
        return Err(ModelError::LengthMismatch {
            what: "clip tracks",
            expected: rig.len(),
            found: clip.tracks.len(),
        });
    }
    Ok(ImportedScene::generated(rig, vec![clip]))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const RIG: &str = r#"{"root": {"name": "hips", "children": [{"name": "knee", "rest": {"translation": [0, -1, 0]}}]}}"#;

    #[test]
    fn a_written_clip_file_reads_back() {
        let rig = Rig::from_json(RIG).expect("rig");
        let clip = parse(RIG).expect("rest").clips.remove(0);
        let back = parse(&clip_file(&rig, &clip)).expect("read back");
        assert_eq!(back.rig, rig);
        assert_eq!(back.clips, vec![clip]);
    }

    #[test]
    fn a_rig_file_is_its_rest_pose() {
        let scene = parse(RIG).expect("rig JSON");
        assert_eq!(scene.rig.names(), ["hips", "knee"]);
        assert_eq!(scene.clips.len(), 1, "one rest clip");
        assert_eq!(scene.clips[0].frame_range(), Some((0.0, 0.0)));
    }

    #[test]
    fn a_clip_file_round_trips_and_bad_ones_are_named() {
        let scene = parse(RIG).expect("rig JSON");
        let clip = serde_json::to_value(&scene.clips[0]).expect("clip");
        let rig: Value = serde_json::from_str(&scene.rig.to_json()).expect("rig");
        let file = serde_json::json!({"format": CLIP_FORMAT, "rig": rig, "clip": clip});
        let back = parse(&file.to_string()).expect("clip file");
        assert_eq!(back.clips[0], scene.clips[0], "same clip");
        let layer = serde_json::json!({"format": CLIP_FORMAT, "rig": rig, "clip": null});
        let e = parse(&layer.to_string()).expect_err("a layer file");
        assert!(e.to_string().contains("--output clip"), "{e}");
        assert!(parse("{").is_err(), "malformed");
    }
}
