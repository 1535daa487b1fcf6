//! Structured light against the device geometry: depth of flat walls and its 1/8-px
//! quantisation steps z²/(f·b)/8, the projector shadow band beside a box, the reported range,
//! reflectivity and range against validity, determinism of the speckle.

mod common;

use common::*;
use glam::Vec3;
use rangesim::cast::Backend;
use rangesim::pose::Pose;
use rangesim::sensor::structured_light::{SlFrame, StructuredLightConfig};

/// A wall facing the sensor (which looks along +x) at distance `x`, 40 m square.
fn wall(x: f32) -> [[Vec3; 3]; 2] {
    quad(Vec3::new(x, 0.0, 0.0), Vec3::new(0.0, 20.0, 0.0), Vec3::new(0.0, 0.0, 20.0))
}

/// The Kinect at a quarter of its resolution (160 × 120, f = 145 px) with a 4× baseline
/// (0.3 m), so that f·b = 43.5 px·m and disparities and depth steps are the device's.
fn kinect_small() -> StructuredLightConfig {
    let mut c = StructuredLightConfig::kinect_v1().scaled(160, 120);
    c.baseline_m *= 4.0;
    c.rescan_disparity_range();
    c
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Flat walls at 1, 2 and 3 m: the median depth is within 1 % of the truth and the depth values
/// are quantised: distinct values differ by the depth of a 1/8 px disparity step,
/// Δz = z²/(f·b)/8 (with the full-resolution Kinect: 2.9 mm at 1 m, 11.5 mm at 2 m).
#[test]
fn flat_walls_depth_and_quantisation() {
    let full = StructuredLightConfig::kinect_v1();
    assert!((1.0 / (full.fb() * 8.0) - 0.002874).abs() < 1e-5, "step at 1 m");
    assert!((4.0 / (full.fb() * 8.0) - 0.011494).abs() < 1e-5, "step at 2 m");
    let cfg = kinect_small();
    for (backend, z) in PATHS.iter().flat_map(|&b| [1.0f32, 2.0, 3.0].map(|z| (b, z))) {
        let w = world(wall(z).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let f = render_sl(&w, &cfg, Pose::IDENTITY, 1);
        let valid: Vec<f32> = f.depth.iter().zip(&f.valid).filter(|(_, v)| **v).map(|(d, _)| *d).collect();
        assert!(valid.len() > f.depth.len() / 2, "{backend:?} z {z}: only {} valid pixels", valid.len());
        let m = median(valid.clone());
        assert!((m - z).abs() < 0.01 * z, "{backend:?} z {z}: median {m}");
        // Every valid depth is 1/(d/fb + 1/z_ref) for a disparity d on the 1/8 px grid.
        for (&d, &disp) in f.depth.iter().zip(&f.disparity).filter(|(d, _)| d.is_finite()) {
            let q = disp * 8.0;
            assert!((q - q.round()).abs() < 1e-3, "disparity {disp} not on the 1/8 px grid");
            let want = 1.0 / (disp as f64 / cfg.fb() + 1.0 / cfg.reference_distance_m);
            assert!((d as f64 - want).abs() < 1e-5 * want, "depth {d} vs {want}");
        }
        // Adjacent disparity levels (1/8 px apart) are Δz = z²/(f·b)/8 apart in depth.
        let mut levels: Vec<(i64, f64)> = f
            .depth
            .iter()
            .zip(&f.disparity)
            .filter(|(d, _)| d.is_finite())
            .map(|(&d, &disp)| ((disp * 8.0).round() as i64, d as f64))
            .collect();
        levels.sort_by_key(|l| l.0);
        levels.dedup_by_key(|l| l.0);
        let mut adjacent = 0;
        for pair in levels.windows(2).filter(|p| p[1].0 - p[0].0 == 1) {
            let z_mid = 0.5 * (pair[0].1 + pair[1].1);
            let step = z_mid * z_mid / (cfg.fb() * 8.0);
            let gap = pair[0].1 - pair[1].1;
            assert!((gap / step - 1.0).abs() < 0.02, "{backend:?} z {z}: step {gap} vs {step}");
            adjacent += 1;
        }
        assert!(adjacent >= 1, "z {z}: no adjacent disparity levels to compare");
    }
}

/// A box face at 1 m in front of a wall at 2 m: the projector (to the right, optical +x)
/// cannot light a band of the wall just left of the box, f·b·(1/1 − 1/2) = 21.75 px wide.
/// Those pixels are invalid; there is no such band right of the box.
#[test]
fn projector_shadow_band_beside_a_box() {
    for backend in PATHS {
        shadow_band_beside_a_box(backend);
    }
}

fn shadow_band_beside_a_box(backend: Backend) {
    let cfg = kinect_small();
    // Box face spans optical x from −0.1 to +0.1 m at 1 m (body y from +0.1 to −0.1).
    let face = quad(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.1, 0.0), Vec3::new(0.0, 0.0, 0.3));
    let tris = [face, wall(2.0)].concat();
    let w = world(tris, vec![0, 0, 0, 0], vec![material("white", 0.8)], backend);
    let f = render_sl(&w, &cfg, Pose::IDENTITY, 1);
    // Under flood light (dense, large dots) the shadow is the only dark part of the wall.
    let mut flood_cfg = cfg.clone();
    flood_cfg.dot_density = 1.0;
    flood_cfg.dot_size_px = 4.0;
    let flood = render_sl(&w, &flood_cfg, Pose::IDENTITY, 1);
    let row = 60usize;
    let px = |x: usize| row * 160 + x;
    // The box's left edge (optical x = −0.1 at 1 m) is at column cx − fx·0.1 = 80 − 14.5 = 65.5.
    let left_edge = 65usize;
    let band = cfg.fb() * (1.0 - 0.5);
    let shadowed: Vec<usize> = (left_edge.saturating_sub(40)..left_edge).filter(|&x| flood.ir[px(x)] < 0.05).collect();
    assert!(
        (shadowed.len() as f64 - band).abs() <= 1.5,
        "{backend:?}: shadow band {} px wide ({shadowed:?}), expected {band:.1}",
        shadowed.len()
    );
    // Shadowed pixels have no depth; the right side of the box has no shadow.
    let invalid_left = (left_edge - band as usize..left_edge).filter(|&x| !f.valid[px(x)]).count();
    assert!(invalid_left as f64 >= band - 1.5, "{backend:?}: {invalid_left} invalid pixels left of the box");
    let right_edge = 94usize;
    let dark_right = (right_edge + 1..right_edge + 20).filter(|&x| flood.ir[px(x)] < 0.05).count();
    assert!(dark_right <= 1, "{backend:?}: no shadow on the projector's side: {dark_right}");
}

/// Outside the reported range (0.7–6 m) there is no valid depth: a wall at 8 m or 0.5 m is
/// invalid everywhere.
#[test]
fn out_of_range_walls_are_invalid() {
    let cfg = kinect_small();
    for (backend, z) in PATHS.iter().flat_map(|&b| [8.0f32, 0.5].map(|z| (b, z))) {
        let w = world(wall(z).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let f = render_sl(&w, &cfg, Pose::IDENTITY, 1);
        let valid = f.valid.iter().filter(|v| **v).count();
        assert!(valid < f.valid.len() / 100, "{backend:?} z {z}: {valid} valid pixels");
    }
}

/// A dark wall at 3.5 m yields more invalid pixels than a bright one at the same distance.
#[test]
fn dark_far_walls_lose_depth() {
    let cfg = kinect_small();
    for backend in PATHS {
        let invalid = |rho: f32| {
            let w = world(wall(3.5).to_vec(), vec![0, 0], vec![material("w", rho)], backend);
            render_sl(&w, &cfg, Pose::IDENTITY, 1).valid.iter().filter(|v| !**v).count()
        };
        let (bright, dark) = (invalid(0.9), invalid(0.03));
        assert!(dark > bright + 500, "{backend:?}: invalid pixels: dark {dark}, bright {bright}");
    }
}

/// The same seed gives identical images; another seed another speckle.
#[test]
fn speckle_is_seeded() {
    let cfg = kinect_small();
    for backend in PATHS {
        let w = world(wall(1.5).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let a = render_sl(&w, &cfg, Pose::IDENTITY, 3);
        let b = render_sl(&w, &cfg, Pose::IDENTITY, 3);
        let c = render_sl(&w, &cfg, Pose::IDENTITY, 4);
        assert_eq!(a.ir, b.ir);
        assert_eq!(
            a.depth.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            b.depth.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_ne!(a.ir, c.ir);
    }
}

/// Both paths (all WGSL; all native with the CPU cast) give the same depth on a box face in
/// front of a wall: bit for bit or within 0.1 mm, except at fewer than 1 pixel in 200 where a
/// near tie of two correlations, a few ULP apart, falls differently.
#[test]
fn paths_agree_on_a_box_and_wall() {
    let cfg = kinect_small();
    let face = quad(Vec3::new(1.2, 0.2, 0.0), Vec3::new(0.0, 0.2, 0.0), Vec3::new(0.0, 0.0, 0.2));
    let tris = [face, wall(2.5)].concat();
    let g =
        render_sl(&world(tris.clone(), vec![0; 4], vec![material("w", 0.7)], Backend::Gpu), &cfg, Pose::IDENTITY, 1);
    let c = render_sl(&world(tris, vec![0; 4], vec![material("w", 0.7)], Backend::Cpu), &cfg, Pose::IDENTITY, 1);
    let differ =
        g.depth.iter().zip(&c.depth).filter(|(a, b)| a.to_bits() != b.to_bits() && (*a - *b).abs() > 1e-4).count();
    assert!(differ < g.depth.len() / 200, "{differ} pixels differ");
}

/// Block matching as the definition reads, in f64 on the CPU: for each pixel, the normalised
/// cross-correlation of its zero-mean IR window with the reference window at every disparity;
/// the best, the runner-up at least 2 px away, the thresholds and the parabolic sub-pixel fit
/// on the 1/8 px grid. Returns the disparity (NaN where unmatched) per pixel.
fn direct_matching(cfg: &StructuredLightConfig, ir: &[f32], reference: &[f32]) -> Vec<f64> {
    let (w, h, hw) = (cfg.intrinsics.width as i32, cfg.intrinsics.height as i32, (cfg.window / 2) as i32);
    let at = |img: &[f32], x: i32, y: i32| img[(y * w + x) as usize] as f64;
    let window = |img: &[f32], x: i32, y: i32| -> Vec<f64> {
        (-hw..=hw).flat_map(|dy| (-hw..=hw).map(move |dx| (dx, dy))).map(|(dx, dy)| at(img, x + dx, y + dy)).collect()
    };
    let mut out = vec![f64::NAN; (w * h) as usize];
    for y in hw..h - hw {
        for x in hw..w - hw {
            let d_lo = cfg.disparity_min_px.max(x + hw - w + 1);
            let d_hi = cfg.disparity_max_px.min(x - hw);
            if d_lo > d_hi {
                continue;
            }
            let a = window(ir, x, y);
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            let a: Vec<f64> = a.iter().map(|v| v - mean).collect();
            let norm_a = a.iter().map(|v| v * v).sum::<f64>().sqrt();
            let c: Vec<f64> = (d_lo..=d_hi)
                .map(|d| {
                    let r = window(reference, x - d, y);
                    let mean_r = r.iter().sum::<f64>() / r.len() as f64;
                    let norm_r = r.iter().map(|v| (v - mean_r).powi(2)).sum::<f64>().sqrt();
                    a.iter().zip(&r).map(|(p, q)| p * q).sum::<f64>() / (norm_a * norm_r).max(1e-20)
                })
                .collect();
            let (k, best) = c.iter().enumerate().fold((0, -2.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
            let second = c.iter().enumerate().filter(|(j, _)| j.abs_diff(k) >= 2).fold(-2.0f64, |m, (_, &v)| m.max(v));
            if best < cfg.ncc_min || best - second < cfg.ncc_margin || k == 0 || k == c.len() - 1 {
                continue;
            }
            let (cm, cp) = (c[k - 1], c[k + 1]);
            let den = cm - 2.0 * best + cp;
            let off = if den < 0.0 { (0.5 * (cm - cp) / den).clamp(-0.5, 0.5) } else { 0.0 };
            let s = cfg.subpixel as f64;
            out[(y * w + x) as usize] = ((d_lo + k as i32) as f64 + off).mul_add(s, 0.0).round() / s;
        }
    }
    out
}

/// The shader's matching and its twin (window sums of products per disparity, then the search per pixel,
/// chunk by chunk of rows) against [`direct_matching`] on a scene of several depths: a box face,
/// a slanted board and a wall. Matching in chunks of 7 rows gives the same image.
#[test]
fn matching_equals_direct_ncc_in_any_chunking() {
    for backend in PATHS {
        matching_equals_direct_ncc(backend);
    }
}

fn matching_equals_direct_ncc(backend: Backend) {
    use rangesim::sensor::structured_light::StructuredLight;
    let cfg = kinect_small();
    let face = quad(Vec3::new(1.2, 0.25, 0.0), Vec3::new(0.0, 0.2, 0.0), Vec3::new(0.0, 0.0, 0.2));
    let board = quad(Vec3::new(1.8, -0.4, 0.0), Vec3::new(0.3, 0.25, 0.0), Vec3::new(0.0, 0.0, 0.4));
    let tris = [face, board, wall(2.6)].concat();
    let w = world(tris, vec![0; 6], vec![material("w", 0.7)], backend);
    let trajectory = rangesim::pose::Trajectory::default();
    let ctx = frame_ctx(&w, Pose::IDENTITY, &trajectory);
    let mut sl = StructuredLight::new(w.engine, cfg.clone()).expect("structured light");
    let f = sl.render(&ctx).expect("render");
    let reference = sl.reference_image(w.engine).expect("reference");
    sl.set_chunk_rows(7);
    let chunked = sl.render(&ctx).expect("render in chunks");
    let same = |a: f32, b: f32| a.to_bits() == b.to_bits();
    assert!(
        f.disparity.iter().zip(&chunked.disparity).all(|(a, b)| same(*a, *b)),
        "{backend:?}: chunking changes the result"
    );
    let want = direct_matching(&cfg, &f.ir, &reference);
    let (mut valid, mut agree, mut validity_differs) = (0, 0, 0);
    for (&got, &want) in f.disparity.iter().zip(&want) {
        match (got.is_nan(), want.is_nan()) {
            (false, false) => {
                valid += 1;
                agree += ((got as f64 - want).abs() < 1e-6) as usize;
            }
            (true, true) => {}
            _ => validity_differs += 1,
        }
    }
    let n = f.disparity.len();
    assert!(valid > n / 2, "{backend:?}: only {valid} of {n} pixels matched");
    // Sums in another order round differently: a near tie may flip a threshold or a 1/8 px step.
    assert!(validity_differs <= n / 500, "{backend:?}: {validity_differs} pixels differ in validity");
    assert!(agree >= valid - valid / 500, "{backend:?}: {agree} of {valid} disparities agree");
}

/// Bad input: each names the file, the key and what is allowed.
#[test]
fn bad_structured_light_parameters() {
    let cases = [
        ("baseline_m = 0", "sensor[0].baseline_m", "> 0 and ≤ 1"),
        ("window = 8", "sensor[0].window", "odd size from 3 to 31"),
        ("window = 1", "sensor[0].window", "allowed 3 to 31"),
        ("disparity_min_px = 10\ndisparity_max_px = 10", "sensor[0].disparity_max_px", "empty"),
        // The widest range the keys allow (its width overflows an i32).
        (
            "disparity_min_px = -2147483648\ndisparity_max_px = 2147483647",
            "sensor[0].disparity_max_px",
            "wider than 256",
        ),
        ("min_depth_m = 3\nmax_depth_m = 2", "sensor[0].max_depth_m", "min_depth_m"),
        ("preset = \"kinect_v2\"", "sensor[0].preset", "kinect_v1"),
        ("width = 8", "sensor[0].width", "16 to 4096"),
        ("dot_density = 0", "sensor[0].dot_density", "0.0001"),
        ("fx = 500\nhfov_deg = 60", "sensor[0].fx", "not both"),
        ("layers = 0", "sensor[0].layers", "1 to 3"),
        ("layers = 4", "sensor[0].layers", "1 to 3"),
    ];
    assert_bad_sensor_keys("structured_light", &cases);
}

/// Glass of transmission T = 0.9 (reflectivity 0.08, as the room's).
fn glass() -> rangesim::scene::Material {
    rangesim::scene::Material { transmission: 0.9, ..material("glass", 0.08) }
}

/// Valid depths of a frame.
fn valid_depths(f: &SlFrame) -> Vec<f32> {
    f.depth.iter().zip(&f.valid).filter(|(_, v)| **v).map(|(d, _)| *d).collect()
}

/// The share of `depths` within `k` depth steps Δz = z²/(f·b)/8 of `z`.
fn share_within(depths: &[f32], z: f64, k: f64, fb: f64) -> f64 {
    let step = z * z / (fb * 8.0);
    depths.iter().filter(|&&d| (d as f64 - z).abs() <= k * step).count() as f64 / depths.len().max(1) as f64
}

/// A glass pane (T = 0.9) at 1.5 m before a matte wall (ρ = 0.8) at 2.5 m, filling the view.
/// Near-infrared passes the glass: with the default layers the Kinect reads the wall. The depth
/// step there is Δz = z²/(f·b)/8 = 2.5²/43.5/8 = 18.0 mm (the full Kinect's too: f·b = 580 ·
/// 0.075 = 43.5 px·m); the matcher's sub-pixel fit spreads a bare wall over ±3 steps (measured
/// 70.9 % within one step, 99.97 % within three). Behind the pane: the median within 1 % of
/// 2.5 m, at least 99 % of the valid pixels within three steps (54 mm), and within 3 points of
/// the bare wall's share within one step. The IR signal (ambient subtracted, averaged over the
/// image) is T² = 0.81 of the bare wall's (the pattern crosses the pane on its way out, the
/// light back on its way in; the same surface points and pattern, so only the noise differs),
/// within 2 %. With `layers = 1` the path stops at the pane as before: median within 1 % of
/// 1.5 m (measured 1.5065), 99 % within three of its 6.5 mm steps.
#[test]
fn kinect_sees_through_a_glass_pane() {
    let cfg = kinect_small();
    let fb = cfg.fb();
    let pane = quad(Vec3::new(1.5, 0.0, 0.0), Vec3::new(0.0, 20.0, 0.0), Vec3::new(0.0, 0.0, 20.0));
    let tris = [pane, wall(2.5)].concat();
    let materials = vec![glass(), material("wall", 0.8)];
    let signal = |f: &SlFrame| f.ir.iter().map(|&v| v as f64 - cfg.ambient).sum::<f64>() / f.ir.len() as f64;
    for backend in PATHS {
        let w = world(tris.clone(), vec![0, 0, 1, 1], materials.clone(), backend);
        let f = render_sl(&w, &cfg, Pose::IDENTITY, 1);
        let bare = world(wall(2.5).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let b = render_sl(&bare, &cfg, Pose::IDENTITY, 1);
        let (d, db) = (valid_depths(&f), valid_depths(&b));
        let (one, three, one_bare) =
            (share_within(&d, 2.5, 1.0, fb), share_within(&d, 2.5, 3.0, fb), share_within(&db, 2.5, 1.0, fb));
        let ratio = signal(&f) / signal(&b);
        eprintln!(
            "{backend:?} through the pane: {} valid (bare {}), median {}, {:.2} % within one step (bare {:.2} %), {:.2} % within three; IR ratio {ratio:.4}",
            d.len(),
            db.len(),
            median(d.clone()),
            100.0 * one,
            100.0 * one_bare,
            100.0 * three
        );
        assert!(d.len() > f.depth.len() / 2, "{backend:?}: only {} valid pixels through the pane", d.len());
        assert!((median(d.clone()) - 2.5).abs() < 0.025, "{backend:?}: median {}", median(d.clone()));
        assert!(three >= 0.99, "{backend:?}: {:.2} % of the valid pixels read the wall", 100.0 * three);
        assert!((one - one_bare).abs() < 0.03, "{backend:?}: {one} within a step vs {one_bare} on the bare wall");
        assert!((ratio / 0.81 - 1.0).abs() < 0.02, "{backend:?}: IR ratio {ratio} vs T² = 0.81");
        let mut first = cfg.clone();
        first.layers = 1;
        let f = render_sl(&w, &first, Pose::IDENTITY, 1);
        let d = valid_depths(&f);
        let three = share_within(&d, 1.5, 3.0, fb);
        eprintln!(
            "{backend:?} layers = 1: {} valid, median {}, {:.2} % within three steps of 1.5 m",
            d.len(),
            median(d.clone()),
            100.0 * three
        );
        assert!(d.len() > f.depth.len() / 2, "{backend:?} layers = 1: only {} valid pixels on the pane", d.len());
        assert!((median(d.clone()) - 1.5).abs() < 0.015, "{backend:?} layers = 1: median {}", median(d.clone()));
        assert!(three >= 0.99, "{backend:?} layers = 1: {:.2} % of the valid pixels read the pane", 100.0 * three);
    }
}

/// Renders the Kinect of the room on `w` at `width` × `height`, matching `chunk_rows` rows at
/// a time.
fn render_room(w: &World, pose: Pose, width: u32, height: u32, chunk_rows: u32) -> SlFrame {
    use rangesim::sensor::structured_light::StructuredLight;
    let cfg = StructuredLightConfig::kinect_v1().scaled(width, height);
    let mut sl = StructuredLight::new(w.engine, cfg).expect("structured light");
    sl.set_chunk_rows(chunk_rows);
    let trajectory = rangesim::pose::Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &trajectory);
    ctx.seed = 1;
    sl.render(&ctx).expect("render")
}

/// Every structured-light pass against its twin, dispatch by dispatch, on the Kinect of
/// `scenes/depth_cameras.toml` (the room with noise textures, so the IR's albedo samples them)
/// at `width` × `height`, matched `chunk_rows` rows at a time. Exact, word for word, except the IR
/// image: its noise draws go through `log` and `cos`, which lavapipe and Rust's libm round a
/// few ULP apart (≤ 2e-7 on values of 0.02..2). The rays, the reference and its norms, the
/// window sums and the search are the shader's arithmetic in the shader's order, so they are
/// bit-exact (each pass runs on the device's inputs, so the IR's ULPs never reach matching).
fn twins_match_in_room(width: u32, height: u32, chunk_rows: u32) {
    let (scene, pose) = shipped_scene("depth_cameras.toml", "kinect");
    let (w, check) = checked_world_of(scene);
    let f = render_room(&w, pose, width, height, chunk_rows);
    report_twins(check);
    let valid = f.valid.iter().filter(|v| **v).count();
    assert!(valid > f.valid.len() / 8, "the Kinect sees the room: {valid} valid pixels");
    assert_twins(
        check,
        &[
            ("rangesim.structured_light.rays", 0.0, 0.0, 0),
            ("rangesim.projector.camera_layer", 0.0, 0.0, 0),
            ("rangesim.projector.shadow_rays", 0.0, 0.0, 0),
            ("rangesim.projector.shadow_layer", 0.0, 0.0, 0),
            ("rangesim.structured_light.ir", 2e-7, 1e-6, 0),
            ("rangesim.structured_light.reference", 0.0, 0.0, 0),
            ("rangesim.block_match.norms", 0.0, 0.0, 0),
            ("rangesim.block_match.correlate", 0.0, 0.0, 0),
            ("rangesim.block_match.match", 0.0, 0.0, 0),
        ],
    );
}

/// [`twins_match_in_room`] at 160 × 120 in chunks of 37 rows (chunks start mid-image, the last
/// is short).
#[test]
fn structured_light_twins_match_wgsl() {
    twins_match_in_room(160, 120, 37);
}

/// [`twins_match_in_room`] at half the device's size, 320 × 240, in the chunks the sensor
/// picks (the full 640 × 480 holds too, but checking copies every binding around every
/// dispatch: half a minute on lavapipe).
#[test]
fn structured_light_twins_match_wgsl_half_size() {
    twins_match_in_room(320, 240, u32::MAX);
}

/// Both paths render the room's Kinect at 640 × 480 alike. The IR images agree within 1e-5
/// except where the two casts (a few ULP apart) disagree on a ray grazing an edge or on a
/// shadow ray's visibility (measured 298 pixels of 307 200; allowed 1 in 500). Matching is
/// bit-exact on equal inputs, so the disparities, quantised to 1/8 px, differ only where those
/// ULPs tip a near tie: a threshold, the runner-up's margin or a 1/8 px rounding (measured 27
/// pixels differ in validity and 18 of 93 064 valid pixels in disparity; allowed 1 in 5000
/// and 1 in 2000).
#[test]
fn structured_light_paths_agree_in_room() {
    let (scene, pose) = shipped_scene("room.toml", "kinect");
    let frames: Vec<_> =
        PATHS.iter().map(|&b| render_room(&world_of(scene.clone(), b), pose, 640, 480, u32::MAX)).collect();
    let (g, c) = (&frames[0], &frames[1]);
    let n = g.ir.len();
    let ir_differ = g.ir.iter().zip(&c.ir).filter(|(a, b)| (*a - *b).abs() > 1e-5).count();
    assert!(ir_differ <= n / 500, "{ir_differ} of {n} IR pixels differ by more than 1e-5");
    let valid = g.valid.iter().filter(|v| **v).count();
    assert!(valid > n / 4, "only {valid} of {n} pixels valid");
    let validity = g.valid.iter().zip(&c.valid).filter(|(a, b)| a != b).count();
    assert!(validity <= n / 5000, "{validity} of {n} pixels differ in validity");
    let both = |a: &f32, b: &f32| !a.is_nan() && !b.is_nan();
    let disparity = g.disparity.iter().zip(&c.disparity).filter(|(a, b)| both(a, b) && a != b).count();
    assert!(disparity <= valid / 2000, "{disparity} of {valid} disparities differ");
    // Equal disparities give equal depths, bit for bit.
    for ((dg, dc), (pg, pc)) in g.depth.iter().zip(&c.depth).zip(g.disparity.iter().zip(&c.disparity)) {
        if pg.to_bits() == pc.to_bits() {
            assert!(
                dg.to_bits() == dc.to_bits() || (dg.is_nan() && dc.is_nan()),
                "depth {dg} vs {dc} at disparity {pg}"
            );
        }
    }
}

/// The IR image sees the albedo ρ·tex: without noise or ambient light, a wall with procedural
/// noise (2 cm cells, contrast 0.5) is, pixel by pixel, tex times the plain wall's IR, so the
/// ratio over the lit pixels has mean 1 and the texture's spread σ = 0.2144 (smoothstep value
/// noise on a lattice plane, as derived in the camera's texture test).
#[test]
fn ir_follows_the_texture() {
    let mut cfg = kinect_small();
    (cfg.ambient, cfg.read_noise, cfg.shot_k) = (0.0, 0.0, 0.0);
    for backend in PATHS {
        let ir = |m: rangesim::scene::Material| {
            let w = world(wall(1.5).to_vec(), vec![0, 0], vec![m], backend);
            render_sl(&w, &cfg, Pose::IDENTITY, 1).ir
        };
        let mut textured = material("wall", 0.8);
        textured.texture = rangesim::scene::texture::SurfaceTexture::Noise { scale_m: 0.02, contrast: 0.5 };
        let (plain, tex) = (ir(material("wall", 0.8)), ir(textured));
        let ratio: Vec<f64> =
            plain.iter().zip(&tex).filter(|(p, _)| **p > 0.05).map(|(&p, &t)| t as f64 / p as f64).collect();
        assert!(ratio.len() > 1000, "{backend:?}: {} lit pixels", ratio.len());
        let (m, s) = (mean(&ratio), std_dev(&ratio));
        eprintln!("{backend:?}: IR ratio over {} lit pixels: mean {m:.4}, σ {s:.4} (texture: 1, 0.2144)", ratio.len());
        assert!((m - 1.0).abs() < 0.03, "{backend:?}: mean ratio {m}");
        assert!((s / 0.2144 - 1.0).abs() < 0.15, "{backend:?}: σ of the ratio {s}");
    }
}
