//! The time-of-flight camera against the physics: distance and its noise on a plane, phase
//! wrapping and unwrapping, flying pixels at a depth edge, multipath in a concave corner,
//! glass before a wall, saturation and dark walls, both paths and the twins, bad input.

mod common;

use common::*;
use glam::Vec3;
use rangesim::cast::Backend;
use rangesim::pose::Pose;
use rangesim::scene::Material;
use rangesim::sensor::tof::{TofConfig, TofFrame, SPEED_OF_LIGHT};

/// A wall facing the sensor (which looks along +x) at distance `x`, 40 m square.
fn wall(x: f32) -> [[Vec3; 3]; 2] {
    quad(Vec3::new(x, 0.0, 0.0), Vec3::new(0.0, 20.0, 0.0), Vec3::new(0.0, 0.0, 20.0))
}

/// `cfg` at `width` × `height` with horizontal field of view `hfov_deg`, one sub-ray per
/// pixel and no multipath: every pixel sees along its centre ray.
fn narrow(cfg: TofConfig, width: u32, height: u32, hfov_deg: f64) -> TofConfig {
    let mut c = cfg.scaled(width, height);
    c.intrinsics.fx = width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
    c.intrinsics.fy = c.intrinsics.fx;
    c.subpixel_samples = 1;
    c.multipath_rays = 0;
    c
}

/// Optical (x, y) of pixel `i`'s centre on the plane z = 1.
fn optical(cfg: &TofConfig, i: usize) -> (f64, f64) {
    let (x, y) = ((i as u32 % cfg.intrinsics.width) as f64 + 0.5, (i as u32 / cfg.intrinsics.width) as f64 + 0.5);
    ((x - cfg.intrinsics.cx) / cfg.intrinsics.fx, (y - cfg.intrinsics.cy) / cfg.intrinsics.fy)
}

/// |(ox, oy, 1)| of pixel `i`: its centre ray's distance to the plane z = 1.
fn norm(cfg: &TofConfig, i: usize) -> f64 {
    let (ox, oy) = optical(cfg, i);
    (ox * ox + oy * oy + 1.0).sqrt()
}

fn valid_count(f: &TofFrame) -> usize {
    (0..f.status.len()).filter(|&i| f.valid(i)).count()
}

/// Renders `cfg` over a 0.8 wall at `x` m on `backend`.
fn render_wall(cfg: &TofConfig, x: f32, backend: Backend, seed: u64) -> TofFrame {
    let w = world(wall(x).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
    render_tof(&w, cfg, Pose::IDENTITY, seed)
}

/// A 0.8 wall at 2 m, single frequency (20 MHz), 64 × 48 px over 20°, one sub-ray per pixel.
/// Pixel i's centre ray meets the wall at r = 2·|(ox, oy, 1)| with incidence cosine 1/|…|, so
/// a = G·ρ·cos/r² (G = 20 000 e⁻: the gain over 1 ms) and B = 500 + a e⁻. The phase noise of
/// the taps is σ_φ = √(B + σ_r²)/(√2·a) and σ_d = c/(4π·20 MHz)·σ_φ = 1.19293 m/rad·σ_φ; at the
/// image centre a = 4000 e⁻, B = 4500 e⁻, σ_φ = √4900/(√2·4000) = 0.012374 rad, σ_d = 14.76 mm.
/// Measured: the mean of d − r is 0 within 1.2 mm (4.4 standard errors of 14.8/√3072 mm), the
/// depth is 2 m to the same, and the spread of (d − r)/σ_d(i) over the pixels is 1 within 5 %
/// (the standard error of a standard deviation over 3072 samples is 1.3 %).
#[test]
fn plane_distance_and_noise_single_frequency() {
    let cfg = narrow(TofConfig::generic(), 64, 48, 20.0);
    let centre = cfg.amplitude_e(0.8, 1.0, 2.0);
    assert!((centre - 4000.0).abs() < 1e-9);
    assert!((cfg.sigma_phase_rad(centre) - 0.012374).abs() < 1e-6, "{}", cfg.sigma_phase_rad(centre));
    assert!((cfg.sigma_distance_m(20e6, centre) - 0.014761).abs() < 1e-6);
    for backend in PATHS {
        let f = render_wall(&cfg, 2.0, backend, 7);
        let n = f.status.len();
        assert_eq!(valid_count(&f), n, "{backend:?}: every pixel sees the wall");
        let err: Vec<f64> = (0..n).map(|i| f.distance[i] as f64 - 2.0 * norm(&cfg, i)).collect();
        let z: Vec<f64> = (0..n)
            .map(|i| {
                let r = 2.0 * norm(&cfg, i);
                let a = cfg.amplitude_e(0.8, 1.0 / norm(&cfg, i), r);
                err[i] / cfg.sigma_distance_m(20e6, a)
            })
            .collect();
        let depth: Vec<f64> = f.depth.iter().map(|&d| d as f64 - 2.0).collect();
        eprintln!(
            "{backend:?}: mean error {:.3} mm, depth {:.3} mm, σ {:.2} mm, σ/σ_d {:.4}",
            mean(&err) * 1e3,
            mean(&depth) * 1e3,
            std_dev(&err) * 1e3,
            std_dev(&z)
        );
        assert!(mean(&err).abs() < 1.2e-3, "{backend:?}: mean distance error {} m", mean(&err));
        assert!(mean(&depth).abs() < 1.2e-3, "{backend:?}: mean depth error {} m", mean(&depth));
        assert!((std_dev(&z) - 1.0).abs() < 0.05, "{backend:?}: σ / σ_d = {}", std_dev(&z));
    }
}

/// The Kinect v2's three frequencies on the same wall: the unwrapped distances of the three
/// average with weights 1/σ_f² ∝ (a·f)², so the noise is σ = 1/√(Σ 1/σ_f²). At the image
/// centre σ_φ = 0.012374 rad at every frequency and σ_f = c/(4πf)·σ_φ = 18.46, 3.69 and
/// 2.46 mm at 16, 80 and 120 MHz: σ = 2.034 mm. Measured: mean 0 within 0.5 mm, spread of the
/// normalised errors 1 within 5 %, confidence above 0.9 everywhere.
#[test]
fn plane_noise_three_frequencies() {
    let cfg = narrow(TofConfig::kinect_v2(), 64, 48, 20.0);
    let sigma = |a: f64| {
        let s: f64 = cfg.frequencies_hz.iter().map(|&f| cfg.sigma_distance_m(f, a).powi(-2)).sum();
        s.powf(-0.5)
    };
    assert!((sigma(4000.0) - 2.034e-3).abs() < 2e-6, "{}", sigma(4000.0));
    for backend in PATHS {
        let f = render_wall(&cfg, 2.0, backend, 8);
        let n = f.status.len();
        assert_eq!(valid_count(&f), n, "{backend:?}");
        let err: Vec<f64> = (0..n).map(|i| f.distance[i] as f64 - 2.0 * norm(&cfg, i)).collect();
        let z: Vec<f64> =
            (0..n).map(|i| err[i] / sigma(cfg.amplitude_e(0.8, 1.0 / norm(&cfg, i), 2.0 * norm(&cfg, i)))).collect();
        eprintln!("{backend:?}: mean {:.3} mm, σ/σ_d {:.4}", mean(&err) * 1e3, std_dev(&z));
        assert!(mean(&err).abs() < 0.5e-3, "{backend:?}: mean error {} m", mean(&err));
        assert!((std_dev(&z) - 1.0).abs() < 0.05, "{backend:?}: σ / σ_d = {}", std_dev(&z));
        assert!(f.confidence.iter().all(|&c| c > 0.9), "{backend:?}: the frequencies agree");
    }
}

/// A wall at 9 m, beyond the 20 MHz ambiguity range c/(2f) = 7.4948 m: the single-frequency
/// camera reads r − 7.4948 m (1.505 m at the centre), in its valid range. With the Kinect v2's
/// 16, 80 and 120 MHz (together unambiguous to c/(2·8 MHz) = 18.74 m) the same wall unwraps
/// to the truth (the reported range raised to 12 m). At 9 m a = 20 000·0.8/81 = 198 e⁻, so
/// σ_φ = √(698 + 400)/(√2·198) = 0.118 rad: σ_d = 141 mm at 20 MHz and 19 mm for the three.
/// Measured: the means within 10 mm (4 standard errors) and 3 mm; every Kinect pixel within
/// 0.3 m of the truth (a wrong wrap count would be 1.25 m or more off).
#[test]
fn wrapping_and_unwrapping() {
    let ra = SPEED_OF_LIGHT / (2.0 * 20e6);
    assert!((ra - 7.4948).abs() < 1e-4);
    let single = narrow(TofConfig::generic(), 64, 48, 20.0);
    let mut kinect = narrow(TofConfig::kinect_v2(), 64, 48, 20.0);
    kinect.max_range_m = 12.0;
    assert!((kinect.unambiguous_range_m() - 18.737).abs() < 1e-3);
    assert_eq!(kinect.candidates(), 15);
    for backend in PATHS {
        let f = render_wall(&single, 9.0, backend, 3);
        let n = f.status.len();
        assert_eq!(valid_count(&f), n, "{backend:?}: the wrapped wall is inside the valid range");
        let err: Vec<f64> = (0..n).map(|i| f.distance[i] as f64 - (9.0 * norm(&single, i) - ra)).collect();
        eprintln!(
            "{backend:?}: 20 MHz at 9 m: centre reads {:.4} m, mean error {:.2} mm",
            f.distance[n / 2 + 32],
            mean(&err) * 1e3
        );
        assert!(mean(&err).abs() < 0.010, "{backend:?}: wrapped mean error {} m", mean(&err));
        let f = render_wall(&kinect, 9.0, backend, 3);
        assert_eq!(valid_count(&f), n, "{backend:?}");
        let err: Vec<f64> = (0..n).map(|i| f.distance[i] as f64 - 9.0 * norm(&kinect, i)).collect();
        let worst = err.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        eprintln!("{backend:?}: Kinect v2 at 9 m: mean error {:.2} mm, worst {:.1} mm", mean(&err) * 1e3, worst * 1e3);
        assert!(worst < 0.3, "{backend:?}: a pixel unwrapped to the wrong wrap ({worst} m off)");
        assert!(mean(&err).abs() < 0.003, "{backend:?}: unwrapped mean error {} m", mean(&err));
    }
}

/// A foreground board at 1 m whose edge falls on the centre of column 32 (u = 32.5) of a
/// 64 × 48, 60° camera (2 × 2 sub-rays, 20 MHz), in front of a wall at 2 m. Column 32's
/// sub-rays split 2 : 2, with amplitudes 1 : 1/4 (ρ·cos/r²); φ(1 m) = 4π·f·1/c = 0.8384 rad,
/// φ(2 m) = 1.6768 rad, and the sum (cos 0.8384 + ¼·cos 1.6768, sin 0.8384 + ¼·sin 1.6768) =
/// (0.6421, 0.9922) has phase 0.9966 rad: the pixel reads 0.9966·c/(4πf) = 1.189 m, between
/// the two (a flying pixel). Every other column reads 1 or 2 m.
#[test]
fn flying_pixels_at_a_step_edge() {
    let mut cfg = TofConfig::generic().scaled(64, 48);
    cfg.multipath_rays = 0;
    assert_eq!(cfg.subpixel_samples, 2);
    let edge_y = -(32.5 - cfg.intrinsics.cx) / cfg.intrinsics.fx;
    let half = (3.0 - edge_y) / 2.0;
    let board =
        quad(Vec3::new(1.0, (edge_y + half) as f32, 0.0), Vec3::new(0.0, half as f32, 0.0), Vec3::new(0.0, 0.0, 3.0));
    let tris = [board, wall(2.0)].concat();
    for backend in PATHS {
        let w = world(tris.clone(), vec![0; 4], vec![material("white", 0.8)], backend);
        let f = render_tof(&w, &cfg, Pose::IDENTITY, 1);
        let z = |i: usize| f.distance[i] as f64 / norm(&cfg, i);
        let mut edge = Vec::new();
        for i in 0..f.status.len() {
            let column = i as u32 % cfg.intrinsics.width;
            if column == 32 {
                edge.push(z(i));
                assert!(z(i) > 1.1 && z(i) < 1.9, "{backend:?}: edge pixel {i} reads {} m", z(i));
            } else {
                let want = if column < 32 { 1.0 } else { 2.0 };
                assert!((z(i) - want).abs() < 0.1, "{backend:?}: pixel {i} (column {column}) reads {} m", z(i));
            }
        }
        let rows = &edge[20..28];
        eprintln!("{backend:?}: edge column reads {:.4} m in the centre rows", mean(rows));
        assert!((mean(rows) - 1.189).abs() < 0.015, "{backend:?}: edge reads {} m", mean(rows));
    }
}

/// The phasor (electrons) the one-bounce light adds to the pixel that sees `p` on wall B, by
/// quadrature over wall A (the rendering equation written over A's area): q on A is lit by
/// the emitter where it is inside the camera's field of view (radiance ρ_q/π·E_q,
/// E_q ∝ cos θ_qc/|cq|²), p gathers L_q·cos θ_p·cos θ_q'/|pq|²
/// over dA and sends ρ_p/π of it back; the path is |cq| + |qp| + |pc|. With `gain` the
/// camera's G·t, in the units of the direct return G·t·ρ·cos/r².
fn corner_indirect(cfg: &TofConfig, p: [f64; 3], d: f64, half: f64, height: f64, rho: f64, f_hz: f64) -> (f64, f64) {
    let gain = cfg.gain * cfg.integration_ms;
    let n_a = [-std::f64::consts::FRAC_1_SQRT_2, -std::f64::consts::FRAC_1_SQRT_2, 0.0];
    let n_b = [-std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2, 0.0];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (ns, nz) = (400, 400);
    let (ds, dz) = (2.0 * half / ns as f64, height / nz as f64);
    let area = ds * std::f64::consts::SQRT_2 * dz;
    let rp = dot(p, p).sqrt();
    let (mut re, mut im) = (0.0, 0.0);
    for a in 0..ns {
        let s = (a as f64 + 0.5) * ds;
        for b in 0..nz {
            let q = [d - s, s, -height / 2.0 + (b as f64 + 0.5) * dz];
            // The optical frame is (−y, −z, x) of the body's.
            let (u, v) = (
                cfg.intrinsics.fx * -q[1] / q[0] + cfg.intrinsics.cx,
                cfg.intrinsics.fy * -q[2] / q[0] + cfg.intrinsics.cy,
            );
            if !(0.0..=cfg.intrinsics.width as f64).contains(&u) || !(0.0..=cfg.intrinsics.height as f64).contains(&v) {
                continue;
            }
            let rq = dot(q, q).sqrt();
            let cos_qc = -dot(n_a, q) / rq;
            let pq = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            let l = dot(pq, pq).sqrt();
            let (cos_p, cos_q) = (dot(n_b, pq) / l, -dot(n_a, pq) / l);
            if cos_p <= 0.0 || cos_q <= 0.0 || cos_qc <= 0.0 {
                continue;
            }
            let amp = gain * rho / std::f64::consts::PI * rho * cos_qc / (rq * rq) * cos_p * cos_q / (l * l) * area;
            let phi = 2.0 * std::f64::consts::TAU * f_hz * 0.5 * (rq + l + rp) / SPEED_OF_LIGHT;
            re += amp * phi.cos();
            im += amp * phi.sin();
        }
    }
    (re, im)
}

/// Two 0.8 walls, 1.9 m wide and 2 m tall, meeting at 90° in a vertical crease 2 m in front
/// of the camera (64 × 48, 60°, 20 MHz, one sub-ray per pixel; gain and full well ×100 so that
/// the tap noise, σ_d ≈ 1.6 mm a pixel, stays below the effect): each wall is lit by the
/// emitter and lights the other. For a point p near the crease the other wall fills half of
/// its hemisphere's cosine-weighted measure (view factor ½), so the light reaching p over one
/// bounce is up to ρ·½ = 0.4 of the direct light, over paths 0.2–0.5 m longer than 2|cp| (for
/// q 0.5 m along the other wall, |pq| + |cq| − |cp| = 0.5 + 1.684 − 2 = 0.18 m; for 1 m,
/// 0.47 m): the phasor sum moves a few centimetres too far at the crease and more away from it,
/// where the light from the far crease travels farther (Fuchs 2010; Jiménez et al. 2014).
/// With multipath off the image reads the truth (mean within 0.3 mm); with 64 samples per
/// pixel the mean error is positive (5 mm to 15 cm: 42.6 mm measured), and three columns of
/// wall B (36, 44, 52: 47.1, 53.9 and 43.2 mm too far by the quadrature of
/// [`corner_indirect`], the bounce light 0.29, 0.15 and 0.08 of the direct) read what the
/// quadrature predicts, averaged over their 48 rows, within 3 mm + 5 %: the Monte-Carlo error
/// of 64 samples a pixel over 48 pixels, and the bias that this noise puts on the phase of a
/// sum (measured 46.6, 51.2 and 41.1 mm).
#[test]
fn concave_corner_reads_too_far_with_multipath() {
    let (d, s) = (2.0f32, 0.95f32);
    let h = Vec3::new(0.0, 0.0, 1.0);
    let a = quad(Vec3::new(d - s, s, 0.0), Vec3::new(-s, s, 0.0), h);
    let b = quad(Vec3::new(d - s, -s, 0.0), Vec3::new(-s, -s, 0.0), h);
    let tris = [a, b].concat();
    let mut cfg = narrow(TofConfig::generic(), 64, 48, 60.0);
    cfg.gain *= 100.0;
    cfg.full_well *= 100.0;
    // Pixel i's centre ray u ∝ (1, −ox, −oy) meets the corner at t = D·|u| / (1 + |ox|).
    let truth = |cfg: &TofConfig, i: usize| d as f64 * norm(cfg, i) / (1.0 + optical(cfg, i).0.abs());
    for backend in PATHS {
        let w = world(tris.clone(), vec![0; 4], vec![material("wall", 0.8)], backend);
        let mut bias = Vec::new();
        for rays in [0, 64] {
            cfg.multipath_rays = rays;
            let f = render_tof(&w, &cfg, Pose::IDENTITY, 2);
            let err: Vec<f64> =
                (0..f.status.len()).filter(|&i| f.valid(i)).map(|i| f.distance[i] as f64 - truth(&cfg, i)).collect();
            assert!(err.len() > f.status.len() * 9 / 10, "{backend:?}: {} valid pixels", err.len());
            eprintln!("{backend:?}: multipath rays {rays}: mean error {:.2} mm", mean(&err) * 1e3);
            bias.push(mean(&err));
            if rays == 0 {
                continue;
            }
            for column in [36u32, 44, 52] {
                let (mut got, mut want, mut direct) = (Vec::new(), Vec::new(), Vec::new());
                for row in 0..48u32 {
                    let i = (row * cfg.intrinsics.width + column) as usize;
                    let (ox, oy) = optical(&cfg, i);
                    let t = truth(&cfg, i);
                    let u = [1.0 / norm(&cfg, i), -ox / norm(&cfg, i), -oy / norm(&cfg, i)];
                    let p = [u[0] * t, u[1] * t, u[2] * t];
                    let g = cfg.gain * cfg.integration_ms;
                    let cos = (u[0] - u[1]) * std::f64::consts::FRAC_1_SQRT_2;
                    let a_dir = g * 0.8 * cos / (t * t);
                    let phi = 2.0 * std::f64::consts::TAU * 20e6 * t / SPEED_OF_LIGHT;
                    let (re, im) = corner_indirect(&cfg, p, d as f64, s as f64, 2.0, 0.8, 20e6);
                    let sum = (a_dir * phi.cos() + re, a_dir * phi.sin() + im);
                    let ra = SPEED_OF_LIGHT / (2.0 * 20e6);
                    want.push(sum.1.atan2(sum.0).rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * ra - t);
                    got.push(f.distance[i] as f64 - t);
                    direct.push((re * re + im * im).sqrt() / a_dir);
                }
                let (got, want) = (mean(&got), mean(&want));
                eprintln!(
                    "{backend:?}: column {column}: reads {:.1} mm too far, the integral says {:.1} mm (indirect/direct {:.2})",
                    got * 1e3,
                    want * 1e3,
                    mean(&direct)
                );
                assert!((got - want).abs() < 3e-3 + 0.05 * want.abs(), "{backend:?}: column {column}: {got} vs {want}");
            }
        }
        assert!(bias[0].abs() < 0.3e-3, "{backend:?}: without multipath the corner reads {} m off", bias[0]);
        assert!(bias[1] > 5e-3 && bias[1] < 0.15, "{backend:?}: with multipath the corner reads {} m too far", bias[1]);
    }
}

/// A 1 cm glass pane (ρ = 0.04, T = 0.9) at 1.5 m before a 0.8 wall at 2.5 m (32 × 24 px over
/// 10°, 20 MHz): the camera ray continues through the pane. At the centre the pane returns
/// a_g = G·0.04/1.5² = 0.01778·G at φ_g = 4π·f·1.5/c = 1.2576 rad, the wall
/// a_w = G·0.8·0.9²/2.5² = 0.10368·G at φ_w = 2.0960 rad; their sum
/// (0.01778·cos φ_g + 0.10368·cos φ_w, … sin …) = (−0.04651, 0.10661) has phase 1.9823 rad:
/// the camera reads 1.9823·c/(4πf) = 2.365 m, the wall with a bias from the pane's phasor, not
/// 1.5 m. With one surface per ray (`layers` = 1) it reads the pane. The Kinect v2's 80 and
/// 120 MHz, which weigh most, are biased by 1–3 cm only: it reads the wall within 6 cm.
#[test]
fn glass_before_a_wall_reads_the_wall() {
    let pane = quad(Vec3::new(1.5, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.0, 0.0, 3.0));
    let tris = [pane, wall(2.5)].concat();
    let glass = Material { name: "glass".into(), reflectivity: 0.04, transmission: 0.9, ..Material::default() };
    let single = narrow(TofConfig::generic(), 32, 24, 10.0);
    let kinect = narrow(TofConfig::kinect_v2(), 32, 24, 10.0);
    for backend in PATHS {
        let w = world(tris.clone(), vec![0, 0, 1, 1], vec![glass.clone(), material("wall", 0.8)], backend);
        let depth = |cfg: &TofConfig| {
            let f = render_tof(&w, cfg, Pose::IDENTITY, 4);
            assert_eq!(valid_count(&f), f.status.len(), "{backend:?}");
            mean(&f.depth.iter().map(|&z| z as f64).collect::<Vec<_>>())
        };
        let through = depth(&single);
        let mut one_layer = single.clone();
        one_layer.layers = 1;
        let pane_only = depth(&one_layer);
        let k = depth(&kinect);
        eprintln!("{backend:?}: 20 MHz reads {through:.4} m ({pane_only:.4} m without continuing), Kinect v2 {k:.4} m");
        assert!((through - 2.365).abs() < 0.005, "{backend:?}: through the glass {through} m");
        assert!((pane_only - 1.5).abs() < 0.005, "{backend:?}: one layer reads the pane: {pane_only} m");
        assert!((k - 2.5).abs() < 0.06, "{backend:?}: Kinect v2 through the glass {k} m");
    }
}

/// Validity: a white wall at 0.3 m (a = 20 000/0.09 = 222 222 e⁻: the taps reach 2a + 500 e⁻,
/// beyond the 200 000 e⁻ full well) saturates every pixel; a 2 % wall at 6 m (a = 20 000·0.02/36
/// = 11 e⁻ < 100) is below the amplitude threshold; the Kinect v2 reports nothing beyond its
/// 4.5 m (a 0.8 wall at 5 m: out of range), and a white wall at 1 m is valid everywhere.
#[test]
fn saturation_dark_walls_and_range_are_invalid() {
    use rangesim::sensor::tof::twin::{LOW_AMPLITUDE, OUT_OF_RANGE, SATURATED};
    let single = narrow(TofConfig::generic(), 32, 24, 20.0);
    let kinect = narrow(TofConfig::kinect_v2(), 32, 24, 20.0);
    for backend in PATHS {
        let status_of = |cfg: &TofConfig, x: f32, rho: f32| {
            let w = world(wall(x).to_vec(), vec![0, 0], vec![material("wall", rho)], backend);
            render_tof(&w, cfg, Pose::IDENTITY, 5).status
        };
        assert!(status_of(&single, 0.3, 1.0).iter().all(|&s| s == SATURATED), "{backend:?}: saturated");
        assert!(status_of(&single, 6.0, 0.02).iter().all(|&s| s == LOW_AMPLITUDE), "{backend:?}: dark");
        assert!(status_of(&kinect, 5.0, 0.8).iter().all(|&s| s == OUT_OF_RANGE), "{backend:?}: beyond 4.5 m");
        assert!(status_of(&kinect, 1.0, 1.0).iter().all(|&s| s == 0), "{backend:?}: valid at 1 m");
    }
}

/// The same seed gives the same frame; another seed other noise.
#[test]
fn noise_is_seeded() {
    let cfg = TofConfig::kinect_v2().scaled(64, 53);
    for backend in PATHS {
        let a = render_wall(&cfg, 2.0, backend, 1);
        let b = render_wall(&cfg, 2.0, backend, 1);
        let c = render_wall(&cfg, 2.0, backend, 2);
        let bits = |f: &TofFrame| f.distance.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b), "{backend:?}");
        assert_ne!(bits(&a), bits(&c), "{backend:?}");
    }
}

/// Both paths (every pass in WGSL with the WGSL cast; every pass native with the CPU cast)
/// render the room through the Kinect v2 at 128 × 106 (2 × 2 sub-rays, glass layers, 4
/// multipath samples) alike: depths within 0.1 mm except where the two casts, a few ULP apart,
/// disagree on a ray grazing an edge, or the noise draws' ULPs tip a threshold (allowed 1 in
/// 100 pixels: measured in the commit's test output), and the same validity but for as many.
#[test]
fn paths_agree_in_the_room() {
    let (scene, pose) = shipped_scene("room.toml", "kinect");
    let cfg = TofConfig::kinect_v2().scaled(128, 106);
    let frames: Vec<TofFrame> = PATHS.iter().map(|&b| render_tof(&world_of(scene.clone(), b), &cfg, pose, 1)).collect();
    let (g, c) = (&frames[0], &frames[1]);
    let n = g.status.len();
    let valid = valid_count(g);
    assert!(valid > n / 2, "only {valid} of {n} pixels valid in the room");
    let status = g.status.iter().zip(&c.status).filter(|(a, b)| a != b).count();
    let depth = (0..n).filter(|&i| g.valid(i) && c.valid(i) && (g.depth[i] - c.depth[i]).abs() > 1e-4).count();
    eprintln!("{valid} of {n} valid; {status} differ in status, {depth} in depth by more than 0.1 mm");
    assert!(status <= n / 100, "{status} of {n} pixels differ in status");
    assert!(depth <= n / 100, "{depth} of {n} depths differ");
}

/// Every time-of-flight pass against its twin, dispatch by dispatch, in `scenes/depth_cameras.toml`
/// (the room with noise textures, which its albedo samples; Kinect v2 at
/// 80 × 66, 2 × 2 sub-rays, 3 layers through the glass, 4 multipath samples). Tolerances:
/// - `rays` (rays, state, acc, surface): exact; the shader's arithmetic in its order (the
///   sub-pixel position, the rotation, a division by the length).
/// - `accumulate`: the phasors go through the shared `sin_cos` (Cephes' polynomials written
///   out on both paths), whose multiply-adds lavapipe may fuse, a few ULP apart (|Δ| ≤ 1e-6 of
///   amplitudes up to ~1e4 e⁻, so 0.01 e⁻ + 1e-5 relative); the continued origins may go
///   through a multiply-add lavapipe fuses too.
///   Amplitudes below the smallest normal float are 0 on both paths, but a phasor component
///   (amplitude × cos or sin) of a faint glancing return off a glossy pane can still land
///   there, which lavapipe flushes: two words a dispatch allowed (one seen).
/// - `bounce_rays`: the directions go through `sqrt`, `cos` and `sin` (1e-6).
/// - `visibility_rays`: the shared `shadow_ray_to`; the directions through a length (1e-6).
/// - `resolve`: the noise draws go through `log`, `cos` and `sin` (both normals of a
///   Box–Muller pair), the multipath phasors through the shared `sin_cos`, the phase through
///   `atan2`: distances and depths within 1e-5 m relative,
///   amplitudes within 1e-5; a near tie may tip a status or a threshold: a few words allowed.
#[test]
fn tof_twins_match_wgsl() {
    let (scene, pose) = shipped_scene("depth_cameras.toml", "tof");
    let (w, check) = checked_world_of(scene);
    let cfg = TofConfig::kinect_v2().scaled(80, 66);
    let f = render_tof(&w, &cfg, pose, 1);
    let valid = valid_count(&f);
    assert!(valid > f.status.len() / 2, "the camera sees the room: {valid} valid pixels");
    report_twins(check);
    assert_twins(
        check,
        &[
            ("rangesim.tof.rays", 0.0, 0.0, 0),
            ("rangesim.tof.accumulate", 0.01, 1e-5, 2),
            ("rangesim.tof.bounce_rays", 1e-6, 1e-6, 0),
            ("rangesim.tof.visibility_rays", 1e-6, 1e-6, 0),
            ("rangesim.tof.resolve", 1e-4, 1e-5, 4),
        ],
    );
}

/// A capture writes the files `outputs()` names, the depth and amplitude as float images and
/// the millimetres and confidence as 16-bit ones (which the Python package maps to float32 and
/// uint16 arrays); the bag has the Kinect-style topics.
#[test]
fn capture_writes_its_outputs_and_topics() {
    use rangesim::sensor::plugin::SensorConfig;
    let cfg = TofConfig::generic().scaled(32, 24);
    let w = world(wall(2.0).to_vec(), vec![0, 0], vec![material("wall", 0.8)], Backend::Cpu);
    let mut tof = cfg.build(w.engine).expect("build");
    let trajectory = rangesim::pose::Trajectory::default();
    let mut ctx = frame_ctx(&w, Pose::IDENTITY, &trajectory);
    ctx.bag = true;
    let cap = tof.capture(&ctx).expect("capture");
    let mut got: Vec<String> = cap.products.iter().map(|p| p.file_suffix()).collect();
    let mut want = cfg.outputs();
    got.sort();
    want.sort();
    assert_eq!(got, want);
    use rangesim::product::Product;
    let kinds = |exr: bool| -> Vec<&str> {
        let mut k: Vec<&str> = cap
            .products
            .iter()
            .filter_map(|p| match p {
                Product::Exr { kind, .. } if exr => Some(kind.as_str()),
                Product::Png16 { kind, .. } if !exr => Some(kind.as_str()),
                _ => None,
            })
            .collect();
        k.sort();
        k
    };
    assert_eq!(kinds(true), ["amplitude", "depth", "flow", "velocity"]);
    assert_eq!(kinds(false), ["amplitude", "confidence", "depth_mm", "instance", "semantic"]);
    let messages = rangesim::bag::topics::messages("test", 0.0, &cap.topics);
    let topics: Vec<&str> = messages.iter().map(|m| m.topic.as_str()).collect();
    for t in ["/test/depth/image_raw", "/test/depth/camera_info", "/test/ir/image_raw", "/test/points"] {
        assert!(topics.contains(&t), "{t} missing from {topics:?}");
    }
    assert_eq!(cfg.frames("test")[0].0, "test_optical");
}

/// Bad input: each names the file, the key and what is allowed.
#[test]
fn bad_tof_parameters() {
    let cases = [
        ("preset = \"kinect_v3\"", "sensor[0].preset", "kinect_v2, generic"),
        ("frequencies_hz = []", "sensor[0].frequencies_hz", "allowed 1 to 4"),
        ("frequencies_hz = [1e6, 2e6, 3e6, 4e6, 5e6]", "sensor[0].frequencies_hz", "allowed 1 to 4"),
        ("frequencies_hz = [-20e6]", "sensor[0].frequencies_hz", "1000 to 2e9"),
        ("frequencies_hz = [80e6, 80000001]", "sensor[0].frequencies_hz", "at most 4096"),
        ("width = 8", "sensor[0].width", "16 to 4096"),
        ("height = 5000", "sensor[0].height", "16 to 4096"),
        ("fx = 500\nhfov_deg = 60", "sensor[0].fx", "not both"),
        ("subpixel_samples = 0", "sensor[0].subpixel_samples", "1 to 4"),
        ("multipath_rays = 65", "sensor[0].multipath_rays", "0 to 64"),
        ("layers = 4", "sensor[0].layers", "1 to 3"),
        ("min_confidence = 1.5", "sensor[0].min_confidence", "0 to 1"),
        ("min_range_m = 3\nmax_range_m = 2", "sensor[0].max_range_m", "min_range_m"),
        ("integration_ms = 0", "sensor[0].integration_ms", "0.001"),
    ];
    assert_bad_sensor_keys("tof", &cases);
}

/// A wall with procedural noise (2 cm cells, contrast 0.5) returns light by its albedo ρ·tex:
/// pixel by pixel the amplitude is tex times the plain wall's, so the ratio has mean 1 and the
/// spread of the texture, σ = 2c·(26/35)/√12 = 0.2144 for smoothstep value noise sampled on a
/// lattice plane (the camera's texture test derives it). Noise is made negligible (gain 1e9
/// e⁻/ms, no ambient or read noise), one sub-ray per pixel.
#[test]
fn amplitude_follows_the_texture() {
    let mut cfg = narrow(TofConfig::generic(), 96, 72, 60.0);
    (cfg.gain, cfg.ambient, cfg.read_noise, cfg.full_well) = (1e9, 0.0, 0.0, 1e15);
    for backend in PATHS {
        let amplitude = |m: Material| {
            let w = world(wall(2.0).to_vec(), vec![0, 0], vec![m], backend);
            render_tof(&w, &cfg, Pose::IDENTITY, 1).amplitude
        };
        let mut textured = material("wall", 0.8);
        textured.texture = rangesim::scene::texture::SurfaceTexture::Noise { scale_m: 0.02, contrast: 0.5 };
        let (plain, tex) = (amplitude(material("wall", 0.8)), amplitude(textured));
        let ratio: Vec<f64> = plain.iter().zip(&tex).map(|(&p, &t)| t as f64 / p as f64).collect();
        let (m, s) = (mean(&ratio), std_dev(&ratio));
        eprintln!("{backend:?}: amplitude ratio mean {m:.4}, σ {s:.4} (texture: 1, 0.2144)");
        assert!((m - 1.0).abs() < 0.03, "{backend:?}: mean ratio {m}");
        assert!((s / 0.2144 - 1.0).abs() < 0.15, "{backend:?}: σ of the ratio {s}");
    }
}
