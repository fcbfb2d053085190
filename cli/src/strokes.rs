//! Strokes given on the command line (`--stroke "x,y x,y ..."`) or in a
//! file (`--stroke-file S.json`), shared by `select` and `pose`.

use crate::CliError;
use glam::Vec2;
use std::path::Path;

/// Parses `x,y x,y ...` pixels.
pub(crate) fn parse_points(text: &str) -> Result<Vec<Vec2>, CliError> {
    text.split_whitespace()
        .map(|pair| {
            let (x, y) = pair
                .split_once(',')
                .ok_or_else(|| CliError::Usage(format!("stroke point `{pair}` is not `x,y`")))?;
            let num = |v: &str| {
                v.trim().parse::<f32>().map_err(|_| {
                    CliError::Usage(format!("stroke point `{pair}`: `{v}` is not a number"))
                })
            };
            Ok(Vec2::new(num(x)?, num(y)?))
        })
        .collect()
}

/// A stroke from a `--stroke-file`: `[[x, y], ...]` pixels.
pub(crate) fn stroke_file(path: &Path) -> Result<Vec<Vec2>, CliError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CliError::Io(name.clone(), e))?;
    let points: Vec<[f32; 2]> = serde_json::from_str(&text).map_err(|e| CliError::Json(name, e))?;
    Ok(points.into_iter().map(Vec2::from).collect())
}
