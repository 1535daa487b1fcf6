//! `rangesim map`: the room's true occupancy map as `map_server` files (a P5 PGM and its YAML), read back by hand.
//!
//! The room (`scenes/room.toml`, built by `examples/make_scenes.rs`): interior x 0..6,
//! y 0..4 with walls 0.1 m thick outside it (x −0.1..0 and 6..6.1, y −0.1..0 and 4..4.1), a
//! doorway in the east wall at y 1.55..2.45 (z 0..2.1) into a corridor x 6.1..10.1,
//! y 1.25..2.75 with walls 0.1 m thick and its east end at x 10.1..10.2; a 1 cm glass
//! partition at x 4.8 (x 4.795..4.805, y 1.2..2.8, z 0.03..2.0); nothing stands near
//! (1.0, 3.0) (the dining set reaches x 1.5 at most, the sofa y 0.97). The band 0.2..0.6 m
//! cuts every wall, and the floor (top z = 0) and ceiling (z ≥ 2.7) stay out of it.

mod common;

use std::path::Path;
use std::process::{Command, Output};

/// Runs `rangesim map scenes/room.toml args…` from the crate root.
fn map(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["map", "scenes/room.toml"])
        .args(args)
        .output()
        .expect("the rangesim binary runs")
}

/// A map read back: the image (row 0 at the greatest y) and the YAML's resolution and origin.
struct Map {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
    resolution: f64,
    origin: [f64; 2],
}

impl Map {
    /// Reads `dir`/map.pgm (P5: "P5\n<w> <h>\n255\n" and the bytes) and `dir`/map.yaml.
    fn read(dir: &Path) -> Map {
        let (width, height, pixels) = common::read_pgm(&dir.join("map.pgm"));

        let yaml = std::fs::read_to_string(dir.join("map.yaml")).expect("map.yaml");
        let value = |key: &str| {
            let line = yaml.lines().find_map(|l| l.strip_prefix(key)).unwrap_or_else(|| panic!("{key} in\n{yaml}"));
            line.trim().to_string()
        };
        assert_eq!(value("image:"), "map.pgm");
        assert_eq!(value("mode:"), "trinary");
        let resolution: f64 = value("resolution:").parse().unwrap();
        let origin: Vec<f64> =
            value("origin:").trim_matches(['[', ']']).split(',').map(|v| v.trim().parse().unwrap()).collect();
        assert_eq!(origin.len(), 3);
        Map { width, height, pixels, resolution, origin: [origin[0], origin[1]] }
    }

    /// The pixel of world point (x, y): column i = ⌊(x − x0)/res⌋, row height − 1 − j with
    /// j = ⌊(y − y0)/res⌋ (the image's first row is the greatest y).
    fn at(&self, x: f64, y: f64) -> u8 {
        let i = ((x - self.origin[0]) / self.resolution).floor();
        let j = ((y - self.origin[1]) / self.resolution).floor();
        assert!(
            i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height,
            "({x}, {y}) off the map"
        );
        self.pixels[(self.height - 1 - j as usize) * self.width + i as usize]
    }

    /// Asserts each point's pixel: 0 (occupied) or 254 (free).
    fn expect(&self, value: u8, points: &[(f64, f64)]) {
        for &(x, y) in points {
            assert_eq!(self.at(x, y), value, "pixel at ({x}, {y})");
        }
    }
}

/// The grid from the band's bounds at 5 cm: the walls' x −0.1..10.2 and y −0.1..4.1 (f32:
/// 10.3 / 0.05 = 205.99999 → 206 and 4.2 / 0.05 = 83.99999 → 84 cells) one cell more each
/// side: 208 × 86 cells from (−0.15, −0.15). Only 0 and 254 occur. The partition's faces
/// x 4.795 and 4.805 lie inside the two cells beside x = 4.8 (−0.15 + 99·0.05), so (4.8, 2.0)
/// is occupied whichever way rounding puts 4.8; (1.0, 3.0), the doorway's middle (6.05, 2.0)
/// (0.45 m from its jambs) and the corridor's middle (8.0, 2.0) are free.
#[test]
fn room_map_from_the_band() {
    let dir = tempfile::tempdir().unwrap();
    let out = map(&["--band", "0.2", "0.6", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("208 x 86 cells"), "{stdout}");
    let m = Map::read(dir.path());
    assert_eq!((m.width, m.height), (208, 86));
    assert_eq!(m.resolution, 0.05);
    assert!((m.origin[0] + 0.15).abs() < 1e-6 && (m.origin[1] + 0.15).abs() < 1e-6, "{:?}", m.origin);
    assert!(m.pixels.iter().all(|&p| p == 0 || p == 254), "only occupied and free");
    m.expect(0, &[(4.8, 2.0)]);
    m.expect(254, &[(1.0, 3.0), (6.05, 2.0), (8.0, 2.0)]);
}

/// A grid of 11 × 5 m from (−0.525, −0.525) at 5 cm: 220 × 100 cells whose boundaries
/// (−0.525 + k·0.05 = …, −0.125, −0.075, −0.025, 0.025, …) are 2.5 cm from every face of the
/// room's walls (all at multiples of 0.05 m), so each face lies in the middle of its cells.
/// Occupied: the west wall's faces x = 0 and −0.1 at y = 2; the south wall's y = 0 at x = 3;
/// the north wall's y = 4 at x = 1 (the window starts at z 0.9, above the band); the east
/// wall's x = 6 at y = 1 and x = 6.1 at y = 3; the corridor's walls y = 1.25 and 2.75 at
/// x = 8 and its end x = 10.1 at y = 2. Free: (−0.05, 2), inside the west wall's slab, where
/// no face crosses (a map of surfaces); the doorway (6.05, 2); the room at (1, 3); outside
/// at (−0.4, −0.4).
#[test]
fn room_walls_on_an_offset_grid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = map(&["--band", "0.2", "0.6", "--size", "11", "5", "--origin", "-0.525", "-0.525", "--out", d]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = Map::read(dir.path());
    assert_eq!((m.width, m.height), (220, 100));
    assert_eq!(m.origin, [-0.525, -0.525]);
    assert!(m.pixels.iter().all(|&p| p == 0 || p == 254), "only occupied and free");
    let walls = [(0.0, 2.0), (-0.1, 2.0), (3.0, 0.0), (1.0, 4.0), (6.0, 1.0), (6.1, 3.0), (8.0, 1.25), (8.0, 2.75)];
    m.expect(0, &walls);
    m.expect(0, &[(10.1, 2.0)]);
    m.expect(254, &[(-0.05, 2.0), (6.05, 2.0), (1.0, 3.0), (-0.4, -0.4)]);
}

/// `--band 1 0.5` (z_max_m below z_min_m) fails with exit code 1, names `z_max_m`, and writes
/// nothing.
#[test]
fn inverted_band_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("map");
    let out = map(&["--band", "1", "0.5", "--out", target.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("z_max_m") && !stderr.contains("panicked"), "{stderr}");
    assert!(!target.exists(), "no output for a refused grid");
}
