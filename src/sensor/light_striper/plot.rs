//! The light striper's `profile.png`: each stripe's height above the fitted floor against its
//! lateral position, coloured by the verdict's segments.
//!
//! One panel per stripe, stacked top to bottom (stripe 0 on top) under a legend; every panel
//! shares the same axes, so a box on two stripes stands at the same height in both. x is the
//! lateral position −(body y), m, so the picture's right is the camera image's right; y is the
//! height above the floor, m. The floor (h = 0) is a pale green line; points are discs in their
//! segment's colour (flat green, obstacle orange, hole blue), neighbours joined unless the
//! height jumps by `JOIN_MAX_M` (2 cm) or more; a gap is a grey bar on the floor line between the
//! points that bound it (to the panel's edge where the stripe leaves the image); obstacles and
//! holes carry their median height in cm.

use glam::DVec3;

use crate::output::plot::{self, legend_layout, Canvas, Entry, Mark, GLYPH_PX};
use crate::product::ImageRgb8;
use crate::sensor::light_striper::verdict::{Class, Segment, Verdict};

/// Width of the plot, px.
pub(crate) const WIDTH_PX: u32 = 900;
/// Height of the legend band above the panels, px.
pub(crate) const LEGEND_PX: u32 = 64;
/// Height of one stripe's panel, its title row included, px.
pub(crate) const PANEL_PX: u32 = 288;
/// Height of the band under the panels with the lateral axis's title, px.
pub(crate) const FOOTER_PX: u32 = 40;
/// The plot box in a panel (left, top, right, bottom edges), px from the panel's top-left
/// corner; the title row is above it, the tick labels below.
pub(crate) const BOX_PX: [f64; 4] = [110.0, 38.0, 800.0, 243.0];
/// Radius of a point's disc, px.
pub(crate) const POINT_RADIUS_PX: f64 = 2.0;
/// Thickness of the floor line, px (odd: centred on h = 0).
pub(crate) const FLOOR_LINE_PX: u32 = 3;
/// Height of a gap's bar on the floor line, px (odd: centred on h = 0).
pub(crate) const GAP_BAR_PX: u32 = 7;
/// Neighbouring points whose heights differ by this much or more are not joined, m.
pub(crate) const JOIN_MAX_M: f64 = 0.02;
/// Text scale of titles, labels and ticks (16-px glyphs).
const TEXT_SCALE: u32 = 2;

/// Colour of flat points.
pub(crate) const FLAT: [u8; 3] = [0, 150, 60];
/// Colour of obstacle points and labels.
pub(crate) const OBSTACLE: [u8; 3] = [220, 80, 0];
/// Colour of hole points and labels.
pub(crate) const HOLE: [u8; 3] = [0, 90, 200];
/// Colour of points without a floor.
pub(crate) const UNKNOWN: [u8; 3] = [0, 0, 0];
/// Colour of gap bars (and of points a gap absorbed).
pub(crate) const GAP: [u8; 3] = [150, 150, 150];
/// Colour of the floor line: paler than flat points, which lie on it.
pub(crate) const FLOOR: [u8; 3] = [120, 205, 140];
/// Colour of grid lines.
pub(crate) const GRID: [u8; 3] = [225, 225, 225];
/// Colour of axes and words.
const INK: [u8; 3] = [0, 0, 0];
/// Background.
const PAPER: [u8; 3] = [255, 255, 255];

/// The colour points of a segment of `class` are drawn in.
pub(crate) fn class_colour(class: Class) -> [u8; 3] {
    match class {
        Class::Flat => FLAT,
        Class::Obstacle => OBSTACLE,
        Class::Hole => HOLE,
        Class::Gap => GAP,
        Class::Unknown => UNKNOWN,
    }
}

/// Top row of stripe `k`'s panel in the whole plot, px.
pub(crate) fn panel_top(k: usize) -> u32 {
    LEGEND_PX + k as u32 * PANEL_PX
}

/// The world box (low and high corners) every panel shows: the lateral positions of all
/// stripes' points with 5 % of their span each side ((−1, 1) m without points), and their
/// heights and the floor (0) with 15 % of that span (at least 2 cm) above and below.
pub(crate) fn view(points: &[Vec<DVec3>], verdict: &Verdict) -> ([f64; 2], [f64; 2]) {
    let lateral = points.iter().flatten().filter(|p| p.is_finite()).map(|p| -p.y);
    let (x0, x1) = lateral.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let (x0, x1) = if x0 < x1 {
        (x0, x1)
    } else if x0 == x1 {
        (x0 - 1.0, x0 + 1.0)
    } else {
        (-1.0, 1.0)
    };
    let heights = verdict.heights.iter().flatten().copied().filter(|h| h.is_finite());
    let (h0, h1) = heights.fold((0.0f64, 0.0f64), |(a, b), h| (a.min(h), b.max(h)));
    let (dx, dh) = (0.05 * (x1 - x0), (0.15 * (h1 - h0)).max(0.02));
    ([x0 - dx, h0 - dh], [x1 + dx, h1 + dh])
}

/// The profile plot of a frame's stripes (`points[k][c]`, body frame) and their `verdict`,
/// `pitches_deg[k]` each sheet's pitch for the panel titles. Layout: 900 px wide, a 64-px
/// legend band, one 288-px panel per stripe (a title row over a plot box of columns 110..800
/// and rows 38..243, tick labels below it), a 40-px footer with the lateral axis's title. A
/// panel says "no floor plane fitted" and shows nothing else when the verdict has no floor, and
/// "no stripe seen" over its axes when the stripe has no points.
pub fn profile_plot(points: &[Vec<DVec3>], verdict: &Verdict, pitches_deg: &[f64]) -> ImageRgb8 {
    let (lo, hi) = view(points, verdict);
    let height = LEGEND_PX + points.len() as u32 * PANEL_PX + FOOTER_PX;
    let mut c = Canvas::new(WIDTH_PX, height, PAPER, [0.0; 2], 1.0);
    let entries: [Entry; 5] = [
        (Some(Mark::Dot(FLAT)), "flat"),
        (Some(Mark::Dot(OBSTACLE)), "obstacle"),
        (Some(Mark::Dot(HOLE)), "hole"),
        (Some(Mark::Swatch(GAP)), "gap (no stripe)"),
        (Some(Mark::Line(FLOOR)), "floor"),
    ];
    let (places, _) = legend_layout(&entries, BOX_PX[0] as u32, WIDTH_PX, TEXT_SCALE);
    c.legend(&entries, &places, 8, TEXT_SCALE);
    c.text(10, 38, "height above the fitted floor, m", INK, TEXT_SCALE);
    for (k, row) in points.iter().enumerate() {
        let panel = Panel { stripe: k, row, verdict, lo, hi, pitch_deg: pitches_deg.get(k).copied() };
        c.blit(&panel.draw(), 0, panel_top(k) as i64);
    }
    let [l, _, r, _] = BOX_PX;
    let footer = panel_top(points.len()) as i64 + 12;
    let x_title = if points.is_empty() { "no stripes" } else { "lateral position, m (right +)" };
    c.text((l + r) as i64 / 2 - Canvas::text_width(x_title, TEXT_SCALE) as i64 / 2, footer, x_title, INK, TEXT_SCALE);
    c.into_image()
}

/// One stripe's panel.
struct Panel<'a> {
    stripe: usize,
    row: &'a [DVec3],
    verdict: &'a Verdict,
    /// The world box every panel shows.
    lo: [f64; 2],
    hi: [f64; 2],
    pitch_deg: Option<f64>,
}

impl Panel<'_> {
    /// The panel: title, then (with a floor) grid, floor line, gap bars, points and their
    /// joins, height labels and axes.
    fn draw(&self) -> ImageRgb8 {
        let (lo, hi) = (self.lo, self.hi);
        let [l, t, r, _] = BOX_PX;
        let mut c = Canvas::fit(WIDTH_PX, PANEL_PX, PAPER, BOX_PX, lo, hi);
        let title = match self.pitch_deg {
            Some(p) => format!("stripe {}  (pitch {}°)", self.stripe, degrees(p)),
            None => format!("stripe {}", self.stripe),
        };
        c.text(l as i64, 10, &title, INK, TEXT_SCALE);
        let (Some(heights), Some(of), Some(_)) =
            (self.verdict.heights.get(self.stripe), self.verdict.segment_of.get(self.stripe), self.verdict.floor)
        else {
            c.text(l as i64 + 20, t as i64 + 20, "no floor plane fitted", INK, TEXT_SCALE);
            return c.into_image();
        };
        let (xt, xstep) = plot::ticks(lo[0], hi[0], 10);
        let (ht, hstep) = plot::ticks(lo[1], hi[1], 5);
        for &x in &xt {
            c.line([x, lo[1]], [x, hi[1]], GRID, 1);
        }
        for &h in &ht {
            c.line([lo[0], h], [hi[0], h], GRID, 1);
        }
        let floor_row = c.to_px([lo[0], 0.0])[1].round() as i64;
        c.fill(l as i64, floor_row - (FLOOR_LINE_PX / 2) as i64, (r - l) as u32, FLOOR_LINE_PX, FLOOR);
        c.text(r as i64 + 8, floor_row - 8, "floor", FLOOR, TEXT_SCALE);
        self.gap_bars(&mut c, floor_row);
        self.points(&mut c, heights, of);
        self.labels(&mut c);
        axes(&mut c, &xt, xstep, &ht, hstep);
        if !self.row.iter().any(|p| p.is_finite()) {
            c.text(l as i64 + 20, t as i64 + 20, "no stripe seen", INK, TEXT_SCALE);
        }
        c.into_image()
    }

    /// The segments of this panel's stripe.
    fn segments(&self) -> impl Iterator<Item = &Segment> {
        self.verdict.segments.iter().filter(move |s| s.stripe as usize == self.stripe)
    }

    /// A grey bar on the floor line over each gap: from the lateral position of the point
    /// before it to that of the point after it, to the panel's edge where a side has none.
    fn gap_bars(&self, c: &mut Canvas, floor_row: i64) {
        let [l, _, r, _] = BOX_PX;
        for s in self.segments().filter(|s| s.class == Class::Gap) {
            // Lateral = −y: the greater y is the left end.
            let left = if s.y_max_m.is_finite() { c.to_px([-s.y_max_m, 0.0])[0] } else { l };
            let right = if s.y_min_m.is_finite() { c.to_px([-s.y_min_m, 0.0])[0] } else { r };
            let (x0, x1) = (left.min(right).max(l).round() as i64, left.max(right).min(r).round() as i64);
            c.fill(x0, floor_row - (GAP_BAR_PX / 2) as i64, (x1 - x0).max(1) as u32, GAP_BAR_PX, GAP);
        }
    }

    /// The points as discs in their segment's colour, neighbours joined below [`JOIN_MAX_M`].
    fn points(&self, c: &mut Canvas, heights: &[f64], of: &[u32]) {
        let colour = |i: usize| {
            let s = of.get(i).and_then(|&s| self.verdict.segments.get(s as usize));
            s.map_or(UNKNOWN, |s| class_colour(s.class))
        };
        let at = |i: usize| {
            let (p, h) = (self.row[i], heights.get(i).copied().unwrap_or(f64::NAN));
            (p.is_finite() && h.is_finite()).then_some([-p.y, h])
        };
        for i in 1..self.row.len() {
            if let (Some(a), Some(b)) = (at(i - 1), at(i)) {
                if (a[1] - b[1]).abs() < JOIN_MAX_M {
                    c.line(a, b, colour(i - 1), 1);
                }
            }
        }
        for i in 0..self.row.len() {
            if let Some(p) = at(i) {
                c.disc(p, POINT_RADIUS_PX, colour(i));
            }
        }
    }

    /// Each obstacle's and hole's median height in cm ("+10.0 cm"), centred over it, above an
    /// obstacle's top and below a hole's bottom, kept inside the plot box.
    fn labels(&self, c: &mut Canvas) {
        let [l, t, r, b] = BOX_PX;
        let glyph = (GLYPH_PX * TEXT_SCALE) as f64;
        for s in self.segments().filter(|s| matches!(s.class, Class::Obstacle | Class::Hole)) {
            if !s.height_m.is_finite() {
                continue;
            }
            let label = format!("{:+.1} cm", 100.0 * s.height_m);
            let w = Canvas::text_width(&label, TEXT_SCALE) as f64;
            let centre = c.to_px([-0.5 * (s.y_min_m + s.y_max_m), s.peak_m]);
            let row = if s.class == Class::Obstacle { centre[1] - 6.0 - glyph } else { centre[1] + 6.0 };
            let x = (centre[0] - w / 2.0).clamp(l + 2.0, r - w - 2.0);
            let y = row.clamp(t + 2.0, b - glyph - 2.0);
            c.text(x.round() as i64, y.round() as i64, &label, class_colour(s.class), TEXT_SCALE);
        }
    }
}

/// The plot box's axes, ticks and tick labels over the white margins.
fn axes(c: &mut Canvas, xt: &[f64], xstep: f64, ht: &[f64], hstep: f64) {
    let [l, t, r, b] = BOX_PX;
    c.fill(l as i64, b as i64, (r - l) as u32 + 1, 1, INK);
    c.fill(l as i64, t as i64, 1, (b - t) as u32, INK);
    for &x in xt {
        let px = c.to_px([x, 0.0])[0].round() as i64;
        let label = plot::tick_label(x, xstep);
        c.fill(px, b as i64, 1, 6, INK);
        c.text(px - Canvas::text_width(&label, TEXT_SCALE) as i64 / 2, b as i64 + 10, &label, INK, TEXT_SCALE);
    }
    for &h in ht {
        let py = c.to_px([0.0, h])[1].round() as i64;
        let label = plot::tick_label(h, hstep);
        c.fill(l as i64 - 6, py, 6, 1, INK);
        c.text(l as i64 - 10 - Canvas::text_width(&label, TEXT_SCALE) as i64, py - 8, &label, INK, TEXT_SCALE);
    }
}

/// A pitch for a title: one decimal, none when it is whole ("30", "22.5").
fn degrees(p: f64) -> String {
    let s = format!("{p:.1}");
    s.strip_suffix(".0").map_or_else(|| s.clone(), str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::light_striper::verdict::{judge, VerdictParams};

    /// Two stripes of 101 columns over a level floor 0.8 m below the camera (body z = −0.8),
    /// column c at body y = 0.5 − 0.01 c (lateral −0.5..0.5 m), through sheets pitched 25° and
    /// 35° from a projector 0.1 m up: stripe 0 crosses a 10 cm box at columns 60..=70 (lateral
    /// 0.1..0.2), stripe 1 sees nothing at columns 20..=30 (lateral −0.3..−0.2) and 95..=100
    /// (to the image's right edge). Noise-free, so the heights are exact.
    fn two_stripes() -> (Vec<Vec<DVec3>>, Verdict) {
        let hit = |pitch: f64, c: usize, z: f64| {
            let a = pitch.to_radians();
            DVec3::new((0.1 - z) / a.tan(), 0.5 - 0.01 * c as f64, z)
        };
        let stripe0 = (0..=100).map(|c| hit(25.0, c, if (60..=70).contains(&c) { -0.7 } else { -0.8 })).collect();
        let stripe1 = (0..=100)
            .map(|c| if (20..=30).contains(&c) || c >= 95 { DVec3::NAN } else { hit(35.0, c, -0.8) })
            .collect();
        let points = vec![stripe0, stripe1];
        let normals = [25f64, 35.0].map(|p| DVec3::new(p.to_radians().sin(), 0.0, p.to_radians().cos()));
        let verdict = judge(&points, &normals, DVec3::Z, &VerdictParams::default(), 1).expect("valid");
        (points, verdict)
    }

    /// The pixel (column `x`, row `y`) of `img`.
    fn px(img: &ImageRgb8, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y * img.width + x) as usize;
        [img.data[i], img.data[i + 1], img.data[i + 2]]
    }

    /// [`two_stripes`] plotted: the view is lateral −0.55..0.55 (5 %) and height −0.02..0.12
    /// (15 % of 0.1 m is under 2 cm), shown in each panel's box of columns 110..800 and rows
    /// 38..243 from the panel's top (64 + 288 k). So lateral x is column 110 + (x + 0.55) / 1.1
    /// · 690 and height h is row 64 + 288 k + 38 + (0.12 − h) / 0.14 · 205: the floor h = 0 is
    /// row 277.7 (stripe 0) and 565.7 (stripe 1), the box top h = 0.1 row 131.3 in stripe 0;
    /// lateral 0.15 (the box's middle) is column 549.1, −0.25 (inside stripe 1's gap) column
    /// 298.2 and 0.5 (stripe 1's edge gap) column 768.6.
    #[test]
    fn points_floor_and_gaps_sit_where_they_should() {
        let (points, verdict) = two_stripes();
        let img = profile_plot(&points, &verdict, &[25.0, 35.0]);
        assert_eq!((img.width, img.height), (WIDTH_PX, LEGEND_PX + 2 * PANEL_PX + FOOTER_PX));
        assert_eq!((panel_top(0), panel_top(1)), (64, 352));
        // Stripe 0: the box's point at its height, the floor line under it, flat points elsewhere.
        assert_eq!(px(&img, 549, 131), OBSTACLE, "box top at the row of h = 0.1");
        assert_eq!(px(&img, 549, 278), FLOOR, "floor line at the row of h = 0");
        assert_ne!(px(&img, 549, 274), FLOOR);
        assert_ne!(px(&img, 549, 282), FLOOR);
        assert_eq!(px(&img, 298, 278), FLAT, "a flat point on the floor line");
        assert!((480..620).any(|x| (105..127).any(|y| px(&img, x, y) == OBSTACLE)), "\"+10.0 cm\" above the box");
        // Stripe 1: grey bars over the gap and to the right edge, 7 px tall on the floor line.
        for (x, what) in [(298, "inner gap"), (769, "edge gap")] {
            assert_eq!(px(&img, x, 566), GAP, "{what} on the floor line");
            assert_eq!(px(&img, x, 563), GAP, "{what}: 7 px tall");
            assert_ne!(px(&img, x, 571), GAP, "{what}: not taller");
        }
        assert_ne!(px(&img, 549, 566), GAP, "no gap under stripe 1's floor points");
        assert!((800..900).any(|x| (270..286).any(|y| px(&img, x, y) == FLOOR)), "\"floor\" in the right margin");
    }

    /// Without a floor a panel shows its title and "no floor plane fitted" only: none of the
    /// plot's colours below the legend.
    #[test]
    fn no_floor_draws_no_profile() {
        let (points, mut verdict) = two_stripes();
        verdict.floor = None;
        let img = profile_plot(&points, &verdict, &[25.0, 35.0]);
        let colours = [FLAT, OBSTACLE, HOLE, GAP, FLOOR, GRID];
        for y in LEGEND_PX..img.height {
            for x in 0..img.width {
                assert!(!colours.contains(&px(&img, x, y)), "pixel ({x}, {y})");
            }
        }
        assert!((64..100).any(|y| (110..300).any(|x| px(&img, x, y) == INK)), "a title");
        assert!((100..140).any(|y| (130..500).any(|x| px(&img, x, y) == INK)), "the message");
    }
}
