//! The pictures the CLI writes: SVG drawings of what a tool did.

use crate::svg::{Style, Svg};
use croquis_engine::tools::loa::FrameLoa;
use glam::Vec2;

/// Colour of key curves in [`figure_svg`] (green, as in the report's
/// figures 14 and 16).
pub(crate) const SVG_KEY_COLOUR: &str = "#2fbf4a";
/// Colour of interpolated curves in [`figure_svg`].
pub(crate) const SVG_INTERPOLATED_COLOUR: &str = "#f2f2f2";

/// A picture like the report's figures 14/16: every frame's line of action
/// on a dark background, interpolated curves thin and light, key curves
/// thick and green on top. Screen coordinates are kept (y down), shifted
/// so the drawing starts at a small margin.
pub(crate) fn figure_svg(frames: &[FrameLoa]) -> String {
    let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for p in frames
        .iter()
        .flat_map(|f| &f.points)
        .filter(|p| p.is_finite())
    {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    if !(lo.x <= hi.x && lo.y <= hi.y) {
        (lo, hi) = (Vec2::ZERO, Vec2::ONE);
    }
    let margin = 0.05 * (hi - lo).max_element().max(1.0) + 20.0;
    let shift = margin - lo;
    let size = hi - lo + 2.0 * margin;
    let mut svg = Svg::new(size.x, size.y);
    svg.background("#1e1e1e");
    let thin = (0.002 * size.max_element()).max(1.0);
    let interpolated = Style::stroke(SVG_INTERPOLATED_COLOUR, thin);
    let key = Style::stroke(SVG_KEY_COLOUR, 2.5 * thin);
    for is_key in [false, true] {
        let style = if is_key { &key } else { &interpolated };
        for f in frames.iter().filter(|f| f.key == is_key) {
            let pts: Vec<Vec2> = f.points.iter().map(|p| *p + shift).collect();
            svg.polyline(&pts, style);
        }
    }
    let text = 12.0f32.max(0.02 * size.y);
    svg.text(Vec2::new(10.0, 10.0 + text), "key", text, SVG_KEY_COLOUR);
    svg.text(
        Vec2::new(10.0, 10.0 + 2.2 * text),
        "interpolated",
        text,
        SVG_INTERPOLATED_COLOUR,
    );
    svg.finish()
}

/// An SVG of one edit: the old trail (grey), the stroke (blue, with its
/// per-frame points) and the new trail (red), in pixels.
pub(crate) fn edit_svg(viewport: Vec2, old: &[Vec2], stroke: &[Vec2], new: &[Vec2]) -> String {
    let mut svg = Svg::new(viewport.x, viewport.y);
    svg.background("#ffffff");
    svg.polyline(old, &Style::stroke("#999999", 2.0));
    svg.polyline(stroke, &Style::stroke("#3366cc", 2.0));
    for &p in stroke {
        svg.circle(p, 2.0, &Style::fill("#3366cc"));
    }
    svg.polyline(new, &Style::stroke("#cc3333", 1.5));
    svg.text(Vec2::new(10.0, 20.0), "old trail", 14.0, "#999999");
    svg.text(Vec2::new(10.0, 38.0), "stroke", 14.0, "#3366cc");
    svg.text(Vec2::new(10.0, 56.0), "new trail", 14.0, "#cc3333");
    svg.finish()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_both_colours() {
        let frames = vec![
            FrameLoa {
                frame: 0.0,
                key: true,
                points: vec![Vec2::ZERO, Vec2::new(10.0, 5.0)],
            },
            FrameLoa {
                frame: 1.0,
                key: false,
                points: vec![Vec2::ONE, Vec2::new(11.0, 6.0)],
            },
        ];
        let svg = figure_svg(&frames);
        assert!(svg.starts_with("<svg"), "{svg}");
        assert!(svg.contains(SVG_KEY_COLOUR), "{svg}");
        assert!(svg.contains(SVG_INTERPOLATED_COLOUR), "{svg}");
        assert_eq!(svg.matches("<polyline").count(), 2, "{svg}");
    }

    #[test]
    fn figure_draws_one_line_per_frame_and_keys_in_green() {
        let frames: Vec<FrameLoa> = (0..25)
            .map(|f| FrameLoa {
                frame: f as f32,
                key: f % 12 == 0,
                points: vec![Vec2::new(f as f32, 0.0), Vec2::new(f as f32, 10.0)],
            })
            .collect();
        let svg = figure_svg(&frames);
        assert_eq!(
            svg.matches("<polyline").count(),
            25,
            "one polyline per frame"
        );
        assert_eq!(
            svg.matches(SVG_KEY_COLOUR).count(),
            3 + 1,
            "three key curves and the legend in the key colour"
        );
    }
}
