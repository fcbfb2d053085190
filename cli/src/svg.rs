//! A minimal SVG writer (no dependency): polylines, lines, circles, text
//! and arrows, in pixel coordinates (origin top-left, y down, as screen
//! space is). The CLI uses it to draw poses, strokes and LOAs.
//!
//! Elements with a non-finite coordinate are skipped rather than written
//! as `NaN`, which would make the whole file invalid. Text and attribute
//! values are XML-escaped.

use glam::Vec2;
use std::fmt::Write;

/// How an element is painted.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Style {
    /// Stroke colour (any SVG colour, e.g. `#3366cc`), or `none`.
    pub stroke: String,
    /// Fill colour, or `none`.
    pub fill: String,
    /// Stroke width in pixels.
    pub width: f32,
}

impl Style {
    /// An outline of the given colour and width, unfilled.
    pub(crate) fn stroke(colour: &str, width: f32) -> Self {
        Self {
            stroke: colour.into(),
            fill: "none".into(),
            width,
        }
    }

    /// A filled shape without outline.
    pub(crate) fn fill(colour: &str) -> Self {
        Self {
            stroke: "none".into(),
            fill: colour.into(),
            width: 0.0,
        }
    }

    fn attrs(&self) -> String {
        format!(
            r#"stroke="{}" fill="{}" stroke-width="{}""#,
            escape(&self.stroke),
            escape(&self.fill),
            num(self.width)
        )
    }
}

/// An SVG document being written.
#[derive(Clone, Debug)]
pub(crate) struct Svg {
    width: f32,
    height: f32,
    body: String,
}

fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// A coordinate with at most 3 decimals, to keep files small.
fn num(v: f32) -> String {
    let s = format!("{:.3}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

fn finite(points: &[Vec2]) -> bool {
    points.iter().all(|p| p.is_finite())
}

impl Svg {
    /// An empty drawing of `width × height` pixels.
    pub(crate) fn new(width: f32, height: f32) -> Self {
        Self {
            width,
            height,
            body: String::new(),
        }
    }

    /// A filled background rectangle over the whole drawing.
    pub(crate) fn background(&mut self, colour: &str) {
        let _ = writeln!(
            self.body,
            r#"<rect width="100%" height="100%" fill="{}"/>"#,
            escape(colour)
        );
    }

    /// An open polyline through `points`.
    pub(crate) fn polyline(&mut self, points: &[Vec2], style: &Style) {
        if points.len() < 2 || !finite(points) {
            return;
        }
        let pts: Vec<String> = points
            .iter()
            .map(|p| format!("{},{}", num(p.x), num(p.y)))
            .collect();
        let _ = writeln!(
            self.body,
            r#"<polyline points="{}" {} stroke-linecap="round" stroke-linejoin="round"/>"#,
            pts.join(" "),
            style.attrs()
        );
    }

    /// A segment from `a` to `b`.
    pub(crate) fn line(&mut self, a: Vec2, b: Vec2, style: &Style) {
        self.polyline(&[a, b], style);
    }

    /// A circle.
    pub(crate) fn circle(&mut self, center: Vec2, radius: f32, style: &Style) {
        if !finite(&[center]) || !radius.is_finite() {
            return;
        }
        let _ = writeln!(
            self.body,
            r#"<circle cx="{}" cy="{}" r="{}" {}/>"#,
            num(center.x),
            num(center.y),
            num(radius),
            style.attrs()
        );
    }

    /// Text with its baseline starting at `pos`.
    pub(crate) fn text(&mut self, pos: Vec2, text: &str, size: f32, colour: &str) {
        if !finite(&[pos]) || !size.is_finite() {
            return;
        }
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}" font-size="{}" font-family="sans-serif" fill="{}">{}</text>"#,
            num(pos.x),
            num(pos.y),
            num(size),
            escape(colour),
            escape(text)
        );
    }

    /// A segment from `from` to `to` with an arrow head at `to`.
    pub(crate) fn arrow(&mut self, from: Vec2, to: Vec2, head: f32, style: &Style) {
        self.line(from, to, style);
        let dir = (to - from).normalize_or_zero();
        if dir == Vec2::ZERO {
            return;
        }
        let side = dir.perp() * 0.5 * head;
        let back = to - dir * head;
        self.polyline(&[back + side, to, back - side], style);
    }

    /// Bones (parent→child lines) and controller dots for projected
    /// positions; `parents` as in [`crate::model::rig::Rig::parents`].
    pub(crate) fn skeleton(
        &mut self,
        parents: &[Option<usize>],
        points: &[Vec2],
        bone: &Style,
        dot: &Style,
        radius: f32,
    ) {
        for (i, p) in parents.iter().enumerate() {
            if let (Some(&a), Some(&b)) = (p.and_then(|p| points.get(p)), points.get(i)) {
                self.line(a, b, bone);
            }
        }
        for &p in points {
            self.circle(p, radius, dot);
        }
    }

    /// The finished document.
    pub(crate) fn finish(&self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n{}</svg>\n",
            self.body,
            w = num(self.width),
            h = num(self.height)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_elements_and_escapes() {
        let mut svg = Svg::new(100.0, 50.0);
        svg.polyline(
            &[Vec2::ZERO, Vec2::new(10.5, 20.25)],
            &Style::stroke("#000", 2.0),
        );
        svg.circle(Vec2::new(5.0, 5.0), 3.0, &Style::fill("red"));
        svg.text(Vec2::new(1.0, 2.0), "a<b & \"c\"", 12.0, "blue");
        svg.arrow(
            Vec2::ZERO,
            Vec2::new(10.0, 0.0),
            4.0,
            &Style::stroke("green", 1.0),
        );
        svg.line(
            Vec2::ZERO,
            Vec2::new(f32::NAN, 0.0),
            &Style::stroke("#000", 1.0),
        );
        let out = svg.finish();
        assert!(out.starts_with("<svg"), "header");
        assert!(
            out.contains(r#"points="0,0 10.5,20.25""#),
            "polyline: {out}"
        );
        assert!(out.contains("a&lt;b &amp; &quot;c&quot;"), "escaped");
        assert!(!out.contains("NaN"), "non-finite skipped");
        assert_eq!(out.matches("<polyline").count(), 3, "arrow = line + head");
    }
}
