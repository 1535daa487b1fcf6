//! The scene's true walls in a scanner's plane: where its triangles cross a horizontal plane,
//! and the wall nearest to an extracted line.

use glam::{DVec2, Vec3};

/// The segments where `triangles` cross the plane z = `z` (world), one per triangle that has
/// vertices on both sides (a triangle lying in the plane is a floor, not a wall).
pub fn section(triangles: &[[Vec3; 3]], z: f64) -> Vec<[DVec2; 2]> {
    let mut out = Vec::new();
    for t in triangles {
        let v = t.map(|p| p.as_dvec3());
        let d = v.map(|p| p.z - z);
        let mut cut = Vec::with_capacity(2);
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            if (d[a] < 0.0) != (d[b] < 0.0) {
                let s = d[a] / (d[a] - d[b]);
                let p = v[a] + (v[b] - v[a]) * s;
                cut.push(DVec2::new(p.x, p.y));
            }
        }
        if cut.len() == 2 && cut[0].distance(cut[1]) > 1e-9 {
            out.push([cut[0], cut[1]]);
        }
    }
    out
}

/// Distance from `p` to the segment `s`.
fn to_segment(p: DVec2, s: &[DVec2; 2]) -> f64 {
    let d = s[1] - s[0];
    let t = ((p - s[0]).dot(d) / d.length_squared()).clamp(0.0, 1.0);
    p.distance(s[0] + d * t)
}

/// How a line found in a scan sits against the nearest true wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallError {
    /// Distance from the line's midpoint to the wall's line, m.
    pub distance_m: f64,
    /// Angle between the line and the wall, degrees (0..90).
    pub angle_deg: f64,
}

/// The error of the segment `a`–`b` (world) against the wall of `walls` nearest its midpoint,
/// or `None` without walls.
pub fn nearest_wall(walls: &[[DVec2; 2]], a: DVec2, b: DVec2) -> Option<WallError> {
    let m = (a + b) * 0.5;
    let w = walls.iter().min_by(|s, t| to_segment(m, s).total_cmp(&to_segment(m, t)))?;
    let (u, v) = ((b - a).normalize_or_zero(), (w[1] - w[0]).normalize());
    let normal = v.perp();
    let angle = u.perp_dot(v).abs().atan2(u.dot(v).abs()).to_degrees();
    Some(WallError { distance_m: (m - w[0]).dot(normal).abs(), angle_deg: angle })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vertical square wall x = 2 (two triangles, z 0..2) cut at z = 0.5 gives the segment
    /// x = 2, y 0..1; a line 1 cm off it and 1° turned reads 1 cm (at its midpoint) and 1°.
    #[test]
    fn section_and_nearest_wall() {
        let v = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
        let tris = [
            [v(2.0, 0.0, 0.0), v(2.0, 1.0, 0.0), v(2.0, 1.0, 2.0)],
            [v(2.0, 0.0, 0.0), v(2.0, 1.0, 2.0), v(2.0, 0.0, 2.0)],
        ];
        let floor = [v(0.0, 0.0, 0.5), v(1.0, 0.0, 0.5), v(0.0, 1.0, 0.5)];
        let walls = section(&[tris[0], tris[1], floor], 0.5);
        assert_eq!(walls.len(), 2, "{walls:?}");
        for w in &walls {
            assert!(w.iter().all(|p| (p.x - 2.0).abs() < 1e-6 && (-1e-6..=1.0 + 1e-6).contains(&p.y)), "{w:?}");
        }
        let half = 0.4 * 1f64.to_radians().tan();
        let e = nearest_wall(&walls, DVec2::new(1.99 - half, 0.1), DVec2::new(1.99 + half, 0.9)).unwrap();
        assert!((e.distance_m - 0.01).abs() < 1e-6, "{e:?}");
        assert!((e.angle_deg - 1.0).abs() < 1e-6, "{e:?}");
        assert!(nearest_wall(&[], DVec2::ZERO, DVec2::X).is_none());
    }
}
