//! The block matcher on its own: a random texture and a copy shifted by a known sub-pixel
//! amount, for positive and negative (signed) disparity ranges, on both paths and pass by pass
//! against the twins; textureless images are invalid.

mod common;

use common::*;
use rangesim::engine::{Engine, TwinCheck};
use rangesim::sensor::shared::block_match::{BlockMatchConfig, BlockMatcher, MatchFrame};

const W: u32 = 120;
const H: u32 = 40;

/// A smooth random texture: bilinear interpolation of seeded uniform values on a 3 px grid,
/// at continuous pixel coordinates (x, y).
fn texture(x: f64, y: f64) -> f32 {
    let cell = |i: i64, j: i64| {
        let h = (i.wrapping_mul(73_856_093) ^ j.wrapping_mul(19_349_663)) as u64;
        let h = h.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40;
        (h as f64) / (1u64 << 24) as f64
    };
    let (u, v) = (x / 3.0, y / 3.0);
    let (i, j) = (u.floor() as i64, v.floor() as i64);
    let (fu, fv) = (u - i as f64, v - j as f64);
    let top = cell(i, j) * (1.0 - fu) + cell(i + 1, j) * fu;
    let bottom = cell(i, j + 1) * (1.0 - fu) + cell(i + 1, j + 1) * fu;
    (top * (1.0 - fv) + bottom * fv) as f32
}

/// The image at pixel centres, `value(x, y)` for each pixel (x + ½, y + ½).
fn image(value: impl Fn(f64, f64) -> f32) -> Vec<f32> {
    (0..W * H).map(|i| value((i % W) as f64 + 0.5, (i / W) as f64 + 0.5)).collect()
}

/// A matcher of 9 × 9 windows on the 1/8 px grid, z = 10 / d, disparities `disp_min..=disp_max`.
fn config(disp_min: i32, disp_max: i32, texture_min: f32) -> BlockMatchConfig {
    BlockMatchConfig {
        width: W,
        height: H,
        window: 9,
        subpixel: 8,
        disp_min,
        disp_max,
        ncc_min: 0.7,
        ncc_margin: 0.05,
        texture_min,
        fb: if disp_min < 0 { -10.0 } else { 10.0 },
        inv_ref_z: 0.0,
        min_depth: 0.01,
        max_depth: 1e3,
    }
}

/// Matches `img` against `reference` on `engine`, `chunk_rows` rows at a time.
fn run(engine: Engine, cfg: BlockMatchConfig, reference: &[f32], img: &[f32], chunk_rows: u32) -> MatchFrame {
    let mut m = BlockMatcher::new(engine, cfg).expect("matcher");
    m.set_chunk_rows(chunk_rows);
    let r = engine.storage_init("test.reference", bytemuck::cast_slice(reference));
    let i = engine.storage_init("test.image", bytemuck::cast_slice(img));
    m.set_reference(engine, &r).expect("reference");
    m.run(engine, &i).expect("match");
    m.read(engine).expect("read")
}

/// Pixels far enough from the border that every disparity of the range fits the image.
fn interior(cfg: &BlockMatchConfig) -> Vec<usize> {
    let hw = (cfg.window / 2) as i32;
    let (lo, hi) = (hw + cfg.disp_max.max(0), W as i32 - hw - 1 + cfg.disp_min.min(0));
    (0..(W * H) as usize)
        .filter(|&i| {
            let (x, y) = ((i as u32 % W) as i32, (i as u32 / W) as i32);
            x >= lo && x <= hi && y >= hw && y < H as i32 - hw
        })
        .collect()
}

/// The image is the reference shifted right by `shift` px (pixel x sees the reference at
/// x − shift), so every interior pixel matches at d = shift: on the 1/8 px grid the nearest
/// level is within 1/16 px, and the parabolic fit of the NCC peak adds its own bias (a few
/// hundredths of a pixel on a texture this smooth), so at least 98 % of the interior pixels
/// are valid and within 1/8 + 0.05 px of `shift`, and each valid depth is fb/d exactly (1/z =
/// d/fb, `inv_ref_z` = 0; fb is −10 for a negative range, so z > 0 either way).
fn shifted_texture_is_recovered(engine: Engine, shift: f64, disp_min: i32, disp_max: i32, chunk_rows: u32) {
    let cfg = config(disp_min, disp_max, 0.0);
    let reference = image(texture);
    let img = image(|x, y| texture(x - shift, y));
    let f = run(engine, cfg, &reference, &img, chunk_rows);
    let px = interior(&cfg);
    let good = px.iter().filter(|&&i| f.valid[i] && (f.disparity[i] as f64 - shift).abs() <= 0.125 + 0.05).count();
    let mut err: Vec<f64> =
        px.iter().filter(|&&i| f.valid[i]).map(|&i| (f.disparity[i] as f64 - shift).abs()).collect();
    err.sort_by(f64::total_cmp);
    eprintln!(
        "{} shift {shift}: {good} of {} interior pixels within 0.175 px; |error| median {:.4}, max {:.4}",
        engine.name(),
        px.len(),
        err[err.len() / 2],
        err[err.len() - 1]
    );
    assert!(good as f64 >= 0.98 * px.len() as f64, "shift {shift}: only {good} of {} pixels recovered", px.len());
    for i in 0..f.depth.len() {
        if f.valid[i] {
            let d = f.disparity[i];
            assert!(((d * 8.0).round() - d * 8.0).abs() < 1e-4, "disparity {d} off the 1/8 px grid");
            assert!(
                (f.depth[i] - cfg.fb / d).abs() <= 1e-6 * f.depth[i],
                "depth {} vs fb/d {}",
                f.depth[i],
                cfg.fb / d
            );
        }
    }
}

#[test]
fn positive_subpixel_shift_is_recovered() {
    for backend in PATHS {
        shifted_texture_is_recovered(engine(backend), 5.3, 0, 16, u32::MAX);
    }
}

/// A negative shift with a negative range (a right-to-left stereo match), in chunks of 7 rows.
#[test]
fn negative_subpixel_shift_is_recovered() {
    for backend in PATHS {
        shifted_texture_is_recovered(engine(backend), -4.6, -12, -1, 7);
    }
}

/// A constant image matches nothing. A texture of amplitude 0.02 on a grey level (values in
/// 0.5..0.52, so every window's σ is below 0.02 · 0.5 = 0.01) matches (NCC does not see the
/// scale) unless `texture_min` = 0.01 asks for more.
#[test]
fn textureless_images_are_invalid() {
    for backend in PATHS {
        let e = engine(backend);
        let flat = vec![0.5f32; (W * H) as usize];
        let f = run(e, config(0, 16, 0.01), &flat, &flat, u32::MAX);
        assert_eq!(f.valid.iter().filter(|v| **v).count(), 0, "{backend:?}: a constant image matched");
        let faint = |x: f64, y: f64| 0.5 + 0.02 * texture(x, y);
        let (reference, img) = (image(faint), image(|x, y| faint(x - 3.0, y)));
        let weak = run(e, config(0, 16, 0.01), &reference, &img, u32::MAX);
        let off = run(e, config(0, 16, 0.0), &reference, &img, u32::MAX);
        let (n_weak, n_off) = (weak.valid.iter().filter(|v| **v).count(), off.valid.iter().filter(|v| **v).count());
        eprintln!("{backend:?}: faint texture valid with texture_min 0.01: {n_weak}, with 0: {n_off}");
        assert_eq!(n_weak, 0, "{backend:?}: {n_weak} faint pixels passed texture_min");
        assert!(
            n_off as f64 > 0.9 * interior(&config(0, 16, 0.0)).len() as f64,
            "{backend:?}: {n_off} faint pixels matched"
        );
    }
}

/// Every matching pass against its twin on the shifted textures: bit-exact (the shader's
/// arithmetic in the shader's order).
#[test]
fn block_match_twins_match_wgsl() {
    let check: &'static TwinCheck = Box::leak(Box::default());
    let e = Engine::Checked(gpu(), check);
    let reference = image(texture);
    for (shift, lo, hi, tmin) in [(5.3, 0, 16, 0.0), (-4.6, -12, -1, 0.05)] {
        let img = image(|x, y| texture(x - shift, y));
        run(e, config(lo, hi, tmin), &reference, &img, 9);
    }
    report_twins(check);
    assert_twins(
        check,
        &[
            ("rangesim.block_match.norms", 0.0, 0.0, 0),
            ("rangesim.block_match.correlate", 0.0, 0.0, 0),
            ("rangesim.block_match.match", 0.0, 0.0, 0),
        ],
    );
}

/// Configs outside the documented ranges are refused, saying what is allowed.
#[test]
fn bad_block_match_configs() {
    let e = engine(rangesim::cast::Backend::Cpu);
    for (cfg, allowed) in [
        (BlockMatchConfig { window: 8, ..config(0, 16, 0.0) }, "odd size from 3 to 31"),
        (BlockMatchConfig { subpixel: 0, ..config(0, 16, 0.0) }, "1 to 64"),
        (config(4, 4, 0.0), "min < max"),
        (config(-200, 100, 0.0), "at most 255"),
    ] {
        match BlockMatcher::new(e, cfg) {
            Ok(_) => panic!("{cfg:?} accepted"),
            Err(err) => assert!(err.to_string().contains(allowed), "{err}"),
        }
    }
}
