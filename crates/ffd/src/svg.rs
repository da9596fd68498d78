//! A small SVG writer and an orthographic 3-D view, for the pictures `ffd` draws.

use std::fmt::Write;

use ffkin::Vec3;

/// An SVG document being written.
pub struct Svg {
    body: String,
    width: f64,
    height: f64,
}

/// Escapes text for XML.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Svg {
    /// An empty document of `width` × `height` pixels with a white background.
    pub fn new(width: f64, height: f64) -> Self {
        let mut s = Self {
            body: String::new(),
            width,
            height,
        };
        s.rect(0.0, 0.0, width, height, "white", "none");
        s
    }

    /// A rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, stroke: &str) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{x:.2}" y="{y:.2}" width="{w:.2}" height="{h:.2}" fill="{fill}" stroke="{stroke}"/>"#
        );
    }

    /// A line segment.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), stroke: &str, width: f64, dash: bool) {
        let dash = if dash {
            r#" stroke-dasharray="4 3""#
        } else {
            ""
        };
        let _ = writeln!(
            self.body,
            r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{stroke}" stroke-width="{width}"{dash}/>"#,
            a.0, a.1, b.0, b.1
        );
    }

    /// An arrow from `a` to `b` with a small head.
    pub fn arrow(&mut self, a: (f64, f64), b: (f64, f64), stroke: &str, width: f64) {
        self.line(a, b, stroke, width, false);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len > 1e-9 {
            let (ux, uy) = (dx / len, dy / len);
            let head = 8.0f64.min(len * 0.4);
            for side in [-1.0, 1.0] {
                let p = (
                    b.0 - head * ux + side * 0.5 * head * uy,
                    b.1 - head * uy - side * 0.5 * head * ux,
                );
                self.line(b, p, stroke, width, false);
            }
        }
    }

    /// A closed polygon.
    pub fn polygon(&mut self, points: &[(f64, f64)], fill: &str, opacity: f64, stroke: &str) {
        let mut pts = String::new();
        for (x, y) in points {
            let _ = write!(pts, "{x:.2},{y:.2} ");
        }
        let _ = writeln!(
            self.body,
            r#"<polygon points="{}" fill="{fill}" fill-opacity="{opacity}" stroke="{stroke}" stroke-width="1"/>"#,
            pts.trim_end()
        );
    }

    /// An open polyline.
    pub fn polyline(&mut self, points: &[(f64, f64)], stroke: &str, width: f64, dash: bool) {
        let mut pts = String::new();
        for (x, y) in points {
            let _ = write!(pts, "{x:.2},{y:.2} ");
        }
        let dash = if dash {
            r#" stroke-dasharray="4 3""#
        } else {
            ""
        };
        let _ = writeln!(
            self.body,
            r#"<polyline points="{}" fill="none" stroke="{stroke}" stroke-width="{width}"{dash}/>"#,
            pts.trim_end()
        );
    }

    /// A filled circle.
    pub fn circle(&mut self, c: (f64, f64), r: f64, fill: &str, stroke: &str) {
        let _ = writeln!(
            self.body,
            r#"<circle cx="{:.2}" cy="{:.2}" r="{r}" fill="{fill}" stroke="{stroke}"/>"#,
            c.0, c.1
        );
    }

    /// Text at a point; `anchor` is `start`, `middle` or `end`.
    pub fn text(&mut self, at: (f64, f64), size: f64, anchor: &str, fill: &str, text: &str) {
        let _ = writeln!(
            self.body,
            r#"<text x="{:.2}" y="{:.2}" font-family="sans-serif" font-size="{size}" text-anchor="{anchor}" fill="{fill}">{}</text>"#,
            at.0,
            at.1,
            escape(text)
        );
    }

    /// Clips what follows to a rectangle until [`Svg::end_clip`].
    pub fn begin_clip(&mut self, id: &str, x: f64, y: f64, w: f64, h: f64) {
        let _ = writeln!(
            self.body,
            r#"<clipPath id="{id}"><rect x="{x:.2}" y="{y:.2}" width="{w:.2}" height="{h:.2}"/></clipPath><g clip-path="url(#{id})">"#
        );
    }

    /// Ends a [`Svg::begin_clip`].
    pub fn end_clip(&mut self) {
        self.body.push_str("</g>\n");
    }

    /// Places a finished document (of [`Svg::finish`]) at (x, y), scaled to `width` ×
    /// `height` (its own aspect kept).
    pub fn nest(&mut self, document: &str, x: f64, y: f64, width: f64, height: f64) {
        let body = document
            .lines()
            .filter(|l| !l.starts_with("<?xml"))
            .collect::<Vec<_>>()
            .join("\n");
        let body = body.replacen(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=",
            &format!(r#"<svg x="{x:.1}" y="{y:.1}" data-width="#),
            1,
        );
        // The nested document's own size becomes data; the panel's size is what shows.
        let body = body.replacen(" height=", " data-height=", 1).replacen(
            " viewBox=",
            &format!(r#" width="{width:.1}" height="{height:.1}" viewBox="#),
            1,
        );
        self.body.push_str(&body);
        self.body.push('\n');
    }

    /// The finished document.
    pub fn finish(self) -> String {
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">
{body}</svg>
"#,
            w = self.width,
            h = self.height,
            body = self.body
        )
    }
}

/// An orthographic view of 3-D points onto a panel of the picture.
pub struct View {
    right: Vec3,
    up: Vec3,
    toward_viewer: Vec3,
    scale: f64,
    center_px: (f64, f64),
    center_3d: Vec3,
}

impl View {
    /// Looking from azimuth `azimuth_deg` (about `vertical`, from `reference`, which must not
    /// be parallel to it) and elevation `elevation_deg` above the plane normal to `vertical`,
    /// which points up on the page; `points` fit a square of `size_px` centred at `center_px`.
    pub fn fit(
        points: &[Vec3],
        vertical: &Vec3,
        reference: &Vec3,
        (azimuth_deg, elevation_deg): (f64, f64),
        center_px: (f64, f64),
        size_px: f64,
    ) -> Self {
        let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let v = vertical.normalize();
        let e1 = (reference - v * v.dot(reference)).normalize();
        let e2 = v.cross(&e1);
        let toward_viewer = (e1 * az.cos() + e2 * az.sin()) * el.cos() + v * el.sin();
        let right = v.cross(&toward_viewer).normalize();
        let up = toward_viewer.cross(&right);
        let center_3d = if points.is_empty() {
            Vec3::zeros()
        } else {
            points.iter().sum::<Vec3>() / points.len() as f64
        };
        let extent = points
            .iter()
            .map(|p| {
                let d = p - center_3d;
                d.dot(&right).abs().max(d.dot(&up).abs())
            })
            .fold(1e-9, f64::max);
        Self {
            right,
            up,
            toward_viewer,
            scale: 0.5 * size_px / extent,
            center_px,
            center_3d,
        }
    }

    /// The pixel position of a point.
    pub fn px(&self, p: &Vec3) -> (f64, f64) {
        let d = p - self.center_3d;
        (
            self.center_px.0 + self.scale * d.dot(&self.right),
            self.center_px.1 - self.scale * d.dot(&self.up),
        )
    }

    /// Distance toward the viewer (larger is nearer), for painter's ordering.
    pub fn depth(&self, p: &Vec3) -> f64 {
        p.dot(&self.toward_viewer)
    }
}
