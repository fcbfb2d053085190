//! The pictures the CLI writes, in one visual style: what a tool did, in
//! the camera the strokes were drawn in, framed to the content (a small
//! inset shows where that content sits in the camera's frame), a legend
//! above the drawing so labels never cover it, and the same drawing as PNG
//! through resvg (`--png`).
//!
//! Items are given in camera pixels; [`Picture::svg`] maps them into the
//! framed drawing, keeping line widths and text sizes in output pixels so
//! a 30-pixel trail and a full-frame pose are equally legible.

use crate::svg::{Style, Svg};
use crate::{write_new, CliError};
use croquis_engine::kernels::project::project_point;
use croquis_engine::model::camera::Camera;
use croquis_engine::model::pose::Pose;
use croquis_engine::model::rig::Rig;
use croquis_engine::tools::loa::FrameLoa;
use glam::Vec2;
use std::path::Path;

/// What an item shows; each has one colour and width in every picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Paint {
    /// The character before the tool ran.
    Before,
    /// The character after (or the current frame).
    After,
    /// Ghosts and other frames.
    Ghost,
    /// The posed or selected bodyline.
    Bodyline,
    /// The stroke the user drew (line of action, trajectory).
    Stroke,
    /// A controller's trail before an edit.
    OldTrail,
    /// A controller's trail after an edit.
    NewTrail,
    /// Key lines of action (action surfaces).
    Key,
    /// Interpolated lines of action.
    Interpolated,
}

impl Paint {
    fn colour(self) -> &'static str {
        match self {
            Self::Before => "#c8c3b8",
            Self::After => "#3d405b",
            Self::Ghost => "#a9b4c2",
            Self::Bodyline => "#d62828",
            Self::Stroke => "#e07a5f",
            Self::OldTrail => "#9a958c",
            Self::NewTrail => "#2a9d8f",
            Self::Key => "#2f9e44",
            Self::Interpolated => "#b8c4b0",
        }
    }

    fn width(self) -> f32 {
        match self {
            Self::Before | Self::Ghost | Self::Interpolated | Self::OldTrail => 2.0,
            Self::After | Self::NewTrail | Self::Key => 3.0,
            Self::Bodyline | Self::Stroke => 3.5,
        }
    }
}

enum Item {
    Skeleton {
        parents: Vec<Option<usize>>,
        points: Vec<Vec2>,
        paint: Paint,
    },
    Line {
        points: Vec<Vec2>,
        paint: Paint,
        arrow: bool,
    },
    Dots {
        points: Vec<Vec2>,
        paint: Paint,
    },
    Label {
        at: Vec2,
        text: String,
    },
}

/// A picture being put together.
pub(crate) struct Picture {
    title: String,
    viewport: Vec2,
    items: Vec<Item>,
    legend: Vec<(Paint, String)>,
}

/// Longer side of the framed drawing, in output pixels.
const DRAWING: f32 = 960.0;
/// Text size of the title, legend and labels.
const TEXT: f32 = 15.0;
const BACKGROUND: &str = "#fbfaf7";
const INK: &str = "#3d405b";

impl Picture {
    /// An empty picture of what was seen through a camera of `viewport` pixels.
    pub(crate) fn new(title: &str, viewport: Vec2) -> Self {
        Self {
            title: title.into(),
            viewport,
            items: Vec::new(),
            legend: Vec::new(),
        }
    }

    /// A legend entry (once per paint and text).
    pub(crate) fn legend(&mut self, paint: Paint, text: &str) -> &mut Self {
        if !self.legend.iter().any(|(p, t)| *p == paint && t == text) {
            self.legend.push((paint, text.into()));
        }
        self
    }

    /// Bones and joints of projected controllers (`parents` as in the rig).
    pub(crate) fn skeleton(&mut self, parents: &[Option<usize>], points: &[Vec2], paint: Paint) {
        self.items.push(Item::Skeleton {
            parents: parents.to_vec(),
            points: points.to_vec(),
            paint,
        });
    }

    /// A polyline; with `arrow`, a head at its end gives its direction.
    pub(crate) fn line(&mut self, points: &[Vec2], paint: Paint, arrow: bool) {
        self.items.push(Item::Line {
            points: points.to_vec(),
            paint,
            arrow,
        });
    }

    /// Small marks at points (per-frame samples, targets).
    pub(crate) fn dots(&mut self, points: &[Vec2], paint: Paint) {
        self.items.push(Item::Dots {
            points: points.to_vec(),
            paint,
        });
    }

    /// A text label next to a point; dropped where it would cover an
    /// earlier label.
    pub(crate) fn label(&mut self, at: Vec2, text: &str) {
        self.items.push(Item::Label {
            at,
            text: text.into(),
        });
    }

    /// The content's bounds in camera pixels (labels excluded).
    fn bounds(&self) -> (Vec2, Vec2) {
        let mut lo = Vec2::splat(f32::INFINITY);
        let mut hi = Vec2::splat(f32::NEG_INFINITY);
        for item in &self.items {
            let points = match item {
                Item::Skeleton { points, .. }
                | Item::Line { points, .. }
                | Item::Dots { points, .. } => points,
                Item::Label { .. } => continue,
            };
            for p in points.iter().filter(|p| p.is_finite()) {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        if lo.x > hi.x || lo.y > hi.y {
            return (Vec2::ZERO, self.viewport.max(Vec2::ONE));
        }
        (lo, hi)
    }

    /// The picture as SVG.
    pub(crate) fn svg(&self) -> String {
        let (lo, hi) = self.bounds();
        let extent = (hi - lo).max(Vec2::splat(1.0));
        let scale = (DRAWING / extent.max_element()).clamp(0.05, 20.0);
        let margin = 32.0;
        let inset = Vec2::new(160.0, 160.0 * self.viewport.y / self.viewport.x.max(1.0))
            .min(Vec2::splat(160.0));
        let title_width = text_width(&self.title) * 1.1 + 2.0 * margin;
        let size_x = (extent.x * scale + 2.0 * margin)
            .max(560.0)
            .max(title_width);
        let legend_rows = self.legend_rows(size_x - inset.x - 3.0 * margin);
        // The title on its own line; the legend rows and the inset below.
        let below_title = 12.0 + TEXT * 1.8;
        let header =
            below_title + (TEXT * 1.8 * legend_rows.len() as f32 + 16.0).max(inset.y + TEXT + 12.0);
        let size = Vec2::new(size_x, extent.y * scale + 2.0 * margin + header);
        let origin = Vec2::new((size.x - extent.x * scale) / 2.0, header + margin);
        let map = |p: Vec2| origin + (p - lo) * scale;

        let mut svg = Svg::new(size.x, size.y);
        svg.background(BACKGROUND);
        svg.text(Vec2::new(margin, 12.0 + TEXT), &self.title, TEXT * 1.1, INK);
        for (row, entries) in legend_rows.iter().enumerate() {
            let y = 12.0 + TEXT + TEXT * 1.8 * (row + 1) as f32;
            let mut x = margin;
            for &(paint, ref text) in entries {
                svg.line(
                    Vec2::new(x, y - TEXT * 0.35),
                    Vec2::new(x + 22.0, y - TEXT * 0.35),
                    &Style::stroke(paint.colour(), paint.width()),
                );
                svg.text(Vec2::new(x + 28.0, y), text, TEXT, INK);
                x += 28.0 + text_width(text) + 18.0;
            }
        }
        self.draw_inset(
            &mut svg,
            Vec2::new(size.x - margin - inset.x, below_title),
            inset,
            lo,
            hi,
        );
        let mut placed: Vec<(Vec2, Vec2)> = Vec::new();
        for item in &self.items {
            match item {
                Item::Skeleton {
                    parents,
                    points,
                    paint,
                } => {
                    let pts: Vec<Vec2> = points.iter().map(|&p| map(p)).collect();
                    let bone = Style::stroke(paint.colour(), paint.width());
                    let radius = paint.width() + 1.0;
                    svg.skeleton(parents, &pts, &bone, &Style::fill(paint.colour()), radius);
                }
                Item::Line {
                    points,
                    paint,
                    arrow,
                } => {
                    let pts: Vec<Vec2> = points.iter().map(|&p| map(p)).collect();
                    let style = Style::stroke(paint.colour(), paint.width());
                    svg.polyline(&pts, &style);
                    if let (true, [.., a, b]) = (*arrow, pts.as_slice()) {
                        svg.arrow(*a, *b, 14.0, &style);
                    }
                }
                Item::Dots { points, paint } => {
                    for &p in points {
                        svg.circle(map(p), 2.5, &Style::fill(paint.colour()));
                    }
                }
                Item::Label { at, text } => {
                    let box_size = Vec2::new(text_width(text) * 0.9 + 6.0, TEXT * 0.8);
                    // Beside the point, kept inside the drawing.
                    let a = map(*at) + Vec2::new(7.0, -7.0);
                    let a = Vec2::new(a.x.min(size.x - box_size.x - 4.0).max(4.0), a.y);
                    let overlaps = placed.iter().any(|&(b, s)| {
                        a.x < b.x + s.x
                            && b.x < a.x + box_size.x
                            && a.y - box_size.y < b.y
                            && b.y - s.y < a.y
                    });
                    if a.is_finite() && !overlaps {
                        svg.text(a, text, TEXT * 0.8, INK);
                        placed.push((a, box_size));
                    }
                }
            }
        }
        svg.finish()
    }

    /// The camera's frame, small, with the drawn region marked in it.
    fn draw_inset(&self, svg: &mut Svg, at: Vec2, size: Vec2, lo: Vec2, hi: Vec2) {
        let k = size.x / self.viewport.x.max(1.0);
        let rect = |a: Vec2, b: Vec2| [a, Vec2::new(b.x, a.y), b, Vec2::new(a.x, b.y), a];
        svg.polyline(&rect(at, at + size), &Style::stroke(INK, 1.0));
        let (a, b) = (at + lo.max(Vec2::ZERO) * k, at + hi.min(self.viewport) * k);
        if a.x < b.x && a.y < b.y {
            svg.polyline(&rect(a, b), &Style::stroke(Paint::Bodyline.colour(), 1.5));
        }
        svg.text(
            at + Vec2::new(0.0, size.y + TEXT),
            &format!("camera {}×{}", self.viewport.x, self.viewport.y),
            TEXT * 0.75,
            INK,
        );
    }

    /// Legend entries wrapped into rows of at most `width` pixels.
    fn legend_rows(&self, width: f32) -> Vec<Vec<(Paint, String)>> {
        let mut rows: Vec<Vec<(Paint, String)>> = Vec::new();
        let mut used = f32::INFINITY;
        for (paint, text) in &self.legend {
            let w = 28.0 + text_width(text) + 18.0;
            if used + w > width {
                rows.push(Vec::new());
                used = 0.0;
            }
            if let Some(row) = rows.last_mut() {
                row.push((*paint, text.clone()));
            }
            used += w;
        }
        rows
    }

    /// Writes `path` (SVG) and, with `png`, the same drawing beside it as
    /// PNG; never over existing files.
    pub(crate) fn write(&self, path: &Path, png: bool) -> Result<(), CliError> {
        let svg = self.svg();
        write_new(path, &svg)?;
        if png {
            let png_path = path.with_extension("png");
            let bytes = rasterise(&svg)
                .map_err(|e| CliError::Usage(format!("{}: {e}", png_path.display())))?;
            croquis_engine::export::write_new(&png_path, &bytes)
                .map_err(|e| CliError::Io(png_path.display().to_string(), e))?;
        }
        Ok(())
    }
}

/// Text width estimate for sans-serif at [`TEXT`] size (layout only; on
/// the wide side, so estimated boxes do not meet where the text would).
fn text_width(text: &str) -> f32 {
    text.chars().count() as f32 * TEXT * 0.62
}

/// The SVG as PNG. Text uses the system's sans-serif fonts; where none is
/// installed, the drawing is rendered without its text.
pub(crate) fn rasterise(svg: &str) -> Result<Vec<u8>, String> {
    use resvg::{tiny_skia, usvg};
    let mut options = usvg::Options::default();
    let fonts = options.fontdb_mut();
    fonts.load_system_fonts();
    // fontdb maps `sans-serif` to Arial, which Linux rarely has: use the
    // first common sans family installed, else any installed family.
    let installed: Vec<String> = fonts
        .faces()
        .flat_map(|f| f.families.iter().map(|(name, _)| name.clone()))
        .collect();
    let sans = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans"]
        .iter()
        .find(|f| installed.iter().any(|i| i == *f))
        .map(|f| f.to_string())
        .or_else(|| installed.first().cloned());
    if let Some(family) = sans {
        fonts.set_sans_serif_family(family);
    }
    let tree = usvg::Tree::from_str(svg, &options).map_err(|e| format!("SVG: {e}"))?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| format!("cannot allocate a {}×{} image", size.width(), size.height()))?;
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| format!("PNG: {e}"))
}

/// Every frame's line of action (the report's figures 14/16): interpolated
/// lines thin, key lines thick on top.
pub(crate) fn lines_picture(title: &str, viewport: Vec2, frames: &[FrameLoa]) -> Picture {
    let mut p = Picture::new(title, viewport);
    p.legend(Paint::Key, "key line of action")
        .legend(Paint::Interpolated, "interpolated, one per frame");
    for is_key in [false, true] {
        for f in frames.iter().filter(|f| f.key == is_key) {
            let paint = if is_key {
                Paint::Key
            } else {
                Paint::Interpolated
            };
            p.line(&f.points, paint, is_key);
        }
    }
    p
}

/// Projects a pose's controllers to pixels of `camera`.
pub(crate) fn project(rig: &Rig, pose: &Pose, camera: &Camera) -> Vec<Vec2> {
    let cam = camera.to_gpu();
    pose.world_positions(rig)
        .iter()
        .map(|w| Vec2::from(project_point(&cam, *w).pixel))
        .collect()
}

/// One trajectory edit: the character at the current frame before (grey)
/// and after (colour), the controller's old trail, the stroke with its
/// samples, and the new trail.
pub(crate) struct EditPicture<'a> {
    /// Title line.
    pub title: &'a str,
    /// The rig.
    pub rig: &'a Rig,
    /// The camera the stroke was drawn in.
    pub camera: &'a Camera,
    /// The pose at the current frame before the edit.
    pub before: &'a Pose,
    /// The pose at the current frame after it (`None` for a layer).
    pub after: Option<&'a Pose>,
    /// The edited controller's trail before, in pixels.
    pub old: &'a [Vec2],
    /// The stroke's samples, in pixels.
    pub stroke: &'a [Vec2],
    /// The trail after.
    pub new: &'a [Vec2],
}

impl EditPicture<'_> {
    /// The picture.
    pub(crate) fn picture(&self) -> Picture {
        let mut p = Picture::new(self.title, self.camera.viewport);
        p.legend(Paint::Before, "before")
            .legend(Paint::OldTrail, "old trail")
            .legend(Paint::Stroke, "stroke (dots: its samples)")
            .legend(Paint::NewTrail, "new trail");
        let parents = self.rig.parents();
        p.skeleton(
            parents,
            &project(self.rig, self.before, self.camera),
            Paint::Before,
        );
        if let Some(after) = self.after {
            p.legend(Paint::After, "after");
            p.skeleton(
                parents,
                &project(self.rig, after, self.camera),
                Paint::After,
            );
        }
        p.line(self.old, Paint::OldTrail, true);
        p.line(self.stroke, Paint::Stroke, false);
        p.dots(self.stroke, Paint::Stroke);
        p.line(self.new, Paint::NewTrail, true);
        p
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn small_edit() -> Picture {
        let mut p = Picture::new("edit", Vec2::new(1280.0, 720.0));
        p.legend(Paint::OldTrail, "old trail")
            .legend(Paint::Stroke, "stroke");
        let old: Vec<Vec2> = (0..10)
            .map(|i| Vec2::new(600.0 + i as f32 * 3.0, 300.0))
            .collect();
        let new: Vec<Vec2> = old.iter().map(|q| *q + Vec2::new(0.0, -25.0)).collect();
        p.line(&old, Paint::OldTrail, false);
        p.line(&new, Paint::Stroke, true);
        p.label(old[0], "HandL");
        p.label(old[0] + Vec2::new(0.1, 0.1), "covered");
        p
    }

    /// A 27×25-pixel edit is drawn scaled up (20×, the most), not as a speck in a
    /// 1280×720 frame; overlapping labels are dropped.
    #[test]
    fn content_is_framed_and_labels_do_not_overlap() {
        let svg = small_edit().svg();
        let width: f32 = svg
            .split("width=\"")
            .nth(1)
            .and_then(|s| s.split('"').next())
            .and_then(|s| s.parse().ok())
            .expect("width");
        assert!(
            width >= 20.0 * 27.0,
            "framed to the content, scaled up: {width}"
        );
        assert!(svg.contains("HandL") && !svg.contains("covered"), "{svg}");
        assert!(svg.contains(Paint::Stroke.colour()) && svg.contains("camera 1280×720"));
    }

    #[test]
    fn lines_picture_draws_one_line_per_frame_and_keys_on_top() {
        let frames: Vec<FrameLoa> = (0..25)
            .map(|f| FrameLoa {
                frame: f as f32,
                key: f % 12 == 0,
                points: vec![Vec2::new(f as f32, 0.0), Vec2::new(f as f32, 10.0)],
            })
            .collect();
        let svg = lines_picture("lines", Vec2::new(1280.0, 720.0), &frames).svg();
        let key = svg.matches(Paint::Key.colour()).count();
        // 3 key lines, each drawn with its arrow (shaft and head), and the
        // legend swatch.
        assert_eq!(key, 3 * 3 + 1, "{svg}");
        let thin = svg.matches(Paint::Interpolated.colour()).count();
        assert_eq!(thin, 22 + 1, "22 interpolated lines and the legend swatch");
        let last_thin = svg.rfind(Paint::Interpolated.colour()).expect("thin");
        let drawn_keys = svg[last_thin..].matches(Paint::Key.colour()).count();
        assert_eq!(
            drawn_keys,
            3 * 3,
            "every key line is drawn after the last thin one"
        );
    }

    /// The PNG decodes to the SVG's size and shows the stroke's colour.
    #[test]
    fn png_has_the_svgs_size_and_colours() {
        let svg = small_edit().svg();
        let png = rasterise(&svg).expect("png");
        let image = resvg::tiny_skia::Pixmap::decode_png(&png).expect("decodes");
        let tree =
            resvg::usvg::Tree::from_str(&svg, &resvg::usvg::Options::default()).expect("svg");
        assert_eq!(image.width(), tree.size().to_int_size().width());
        let stroke = [0xe0u8, 0x7a, 0x5f];
        let hits = image
            .data()
            .chunks(4)
            .filter(|px| px[..3] == stroke)
            .count();
        assert!(hits > 100, "stroke pixels: {hits}");
    }
}
