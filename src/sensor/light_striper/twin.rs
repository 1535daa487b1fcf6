//! Twin of `src/sensor/light_striper/light_striper.wgsl`: camera rays, the camera image of the
//! light sheets with each pixel's detection score, per stripe and column (per crossing sheet and
//! row) the sub-pixel peak in the sheet's band triangulated with its plane, and the grid's
//! crossings.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_normal};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::light_striper::layout::{GpuStripePoint, GpuStriperParams};
use crate::sensor::shared::texture::{albedo, albedo_rgb, TextureData};
use crate::sensor::shared::twin::{normalize, v3, xyz};

/// The camera ray direction through image point (u, v), as `camera_dir`.
#[inline]
pub fn camera_dir(lsp: &GpuStriperParams, u: f32, v: f32) -> Vec3 {
    let f = lsp.intrinsics;
    normalize(xyz(lsp.axis_x) * ((u - f[2]) / f[0]) + xyz(lsp.axis_y) * ((v - f[3]) / f[1]) + xyz(lsp.axis_z))
}

/// `make_rays`: bindings (params, rays, …).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let lsp: GpuStriperParams = b[0].uniform();
    let count = (lsp.width * lsp.height) as usize;
    let o = [lsp.origin[0], lsp.origin[1], lsp.origin[2]];
    b[1].slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().for_each(|(i, r)| {
        let i = i as u32;
        let d = camera_dir(&lsp, (i % lsp.width) as f32 + 0.5, (i / lsp.width) as f32 + 0.5);
        *r = GpuRay::new(o, d.to_array(), 0.0, f32::INFINITY);
    });
}

/// `score`: brightness (monochrome), or the colour excess along the laser's colour over the
/// brightness.
#[inline]
pub fn score(lsp: &GpuStriperParams, c: Vec3) -> f32 {
    if lsp.rgb == 0 {
        return c.x;
    }
    c.dot(xyz(lsp.weights)) / (c.x + c.y + c.z + lsp.weights[3])
}

/// What `shade` reads besides the parameters.
struct ShadeInputs<'a> {
    planes: &'a [[f32; 4]],
    materials: &'a [GpuMaterial],
    tex: TextureData<'a>,
}

/// The pixel's colour (a monochrome camera: its brightness thrice) and score: the sheets
/// (Gaussian across each) on the lit surface and the ambient light, times the albedo, plus read
/// noise.
#[inline]
fn image_pixel(lsp: &GpuStriperParams, i: u32, ray: &GpuRay, h: &GpuHit, tp: [f32; 2], inp: &ShadeInputs) -> Vec4 {
    let mut clean = Vec3::ZERO;
    if h.prim != NO_HIT {
        let dir = v3(ray.dir);
        let p = v3(ray.origin) + dir * h.t;
        let mut signal = 0.0;
        if tp[1] > 0.0 {
            let n = v3(h.normal);
            let q = p - xyz(lsp.projector);
            let dist = q.length();
            let cos_cam = n.dot(dir).abs().max(0.05);
            let along = normalize(dir - n * dir.dot(n));
            let spread = lsp.sheet_sigma * dist;
            let pixel = h.t / lsp.intrinsics[1];
            let mut sheets = 0.0;
            for pl in &inp.planes[..(lsp.stripes + lsp.columns) as usize] {
                let off = p.dot(xyz(*pl)) - pl[3];
                let (na, nn) = (xyz(*pl).dot(along), xyz(*pl).dot(n));
                let cross_track = (1.0 - nn * nn - na * na).max(0.0);
                let footprint2 = pixel * pixel * (na * na / (cos_cam * cos_cam) + cross_track);
                let sigma = (spread * spread + 0.25 * footprint2).sqrt();
                sheets += (-0.5 * (off / sigma) * (off / sigma)).exp();
            }
            let cos_p = n.dot(q).abs() / dist;
            signal = lsp.gain * cos_p / (dist * dist) * sheets * (tp[0] * tp[1]);
        }
        clean = if lsp.rgb == 0 {
            Vec3::splat(albedo(&inp.tex, inp.materials, h, p) * (lsp.ambient * tp[0] + signal))
        } else {
            albedo_rgb(&inp.tex, inp.materials, h, p) * (Vec3::splat(lsp.ambient * tp[0]) + xyz(lsp.laser) * signal)
        };
    }
    let key = rng_key(lsp.seed, lsp.frame, lsp.sensor, i);
    let c = if lsp.rgb == 0 {
        Vec3::splat((clean.x + lsp.read_noise * rng_normal(key, 0)).max(0.0))
    } else {
        Vec3::new(
            (clean.x + lsp.read_noise * rng_normal(key, 0)).max(0.0),
            (clean.y + lsp.read_noise * rng_normal(key, 1)).max(0.0),
            (clean.z + lsp.read_noise * rng_normal(key, 2)).max(0.0),
        )
    };
    c.extend(score(lsp, c))
}

/// `shade`: bindings (params, rays, surface, materials, throughput, image, profile, planes,
/// crossings, textures, texels, prim_uv).
pub fn shade(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, surface, materials, throughput, image, _, planes, _, textures, texels, prim_uv] = b else {
        panic!("light-striper group has 12 bindings")
    };
    let lsp: GpuStriperParams = params.uniform();
    let count = (lsp.width * lsp.height) as usize;
    let (rays, surface, throughput) = (
        &rays.slice::<GpuRay>()[..count],
        &surface.slice::<GpuHit>()[..count],
        &throughput.slice::<[f32; 2]>()[..count],
    );
    let inp = ShadeInputs {
        planes: planes.slice(),
        materials: materials.slice(),
        tex: TextureData::from_bindings(textures, texels, prim_uv),
    };
    image.slice_mut::<[f32; 4]>()[..count].par_iter_mut().enumerate().for_each(|(i, out)| {
        *out = image_pixel(&lsp, i as u32, &rays[i], &surface[i], throughput[i], &inp).to_array();
    });
}

/// `band`: the pixels of image line `line` (rows of a column, or columns of a row when
/// `across`) where plane `pl` can appear for depths within the working range; (lo, hi)
/// inclusive, empty when lo > hi.
pub fn band(lsp: &GpuStriperParams, pl: [f32; 4], line: u32, across: bool) -> (i32, i32) {
    let f = lsp.intrinsics;
    let n = xyz(pl);
    let e = pl[3] - n.dot(xyz(lsp.origin));
    let (a, b, focal, centre, extent) = if across {
        let yo = (line as f32 + 0.5 - f[3]) / f[1];
        (n.dot(xyz(lsp.axis_y) * yo + xyz(lsp.axis_z)), n.dot(xyz(lsp.axis_x)), f[0], f[2], lsp.width)
    } else {
        let xo = (line as f32 + 0.5 - f[2]) / f[0];
        (n.dot(xyz(lsp.axis_x) * xo + xyz(lsp.axis_z)), n.dot(xyz(lsp.axis_y)), f[1], f[3], lsp.height)
    };
    if b.abs() < 1e-6 {
        return (1, 0);
    }
    let top = extent as f32 + 1.0;
    let v1 = (centre + focal * ((e / lsp.depth[0] - a) / b)).clamp(-1.0, top);
    let v2 = (centre + focal * ((e / lsp.depth[1] - a) / b)).clamp(-1.0, top);
    let lo = (v1.min(v2).floor() as i32).max(0);
    let hi = (v1.max(v2).floor() as i32).min(extent as i32 - 1);
    (lo, hi)
}

/// `triangulate`: the camera ray through (u, v) met with plane `pl` (body-frame point, range);
/// NaN where it meets the plane at less than the least angle.
#[inline]
fn triangulate(lsp: &GpuStriperParams, u: f32, v: f32, pl: [f32; 4]) -> [f32; 4] {
    let d = camera_dir(lsp, u, v);
    let denom = d.dot(xyz(pl));
    if denom.abs() < lsp.depth[2] {
        return [f32::NAN; 4];
    }
    let origin = xyz(lsp.origin);
    let t = (pl[3] - origin.dot(xyz(pl))) / denom;
    let p = origin + d * t - origin;
    [p.dot(xyz(lsp.body_x)), p.dot(xyz(lsp.body_y)), p.dot(xyz(lsp.body_z)), t]
}

/// `extract` for entry `e` (stripe × column, then crossing sheet × row).
fn extract_one(lsp: &GpuStriperParams, image: &[[f32; 4]], planes: &[[f32; 4]], e: u32) -> GpuStripePoint {
    let per_columns = lsp.stripes * lsp.width;
    let (across, sheet, line, extent) = if e >= per_columns {
        (true, lsp.stripes + (e - per_columns) / lsp.height, (e - per_columns) % lsp.height, lsp.width)
    } else {
        (false, e / lsp.width, e % lsp.width, lsp.height)
    };
    let line_score = |k: i32| {
        let i = if across { line * lsp.width + k as u32 } else { k as u32 * lsp.width + line };
        image[i as usize][3]
    };
    let pl = planes[sheet as usize];
    let (lo, hi) = band(lsp, pl, line, across);
    let mut out = GpuStripePoint::NONE;
    if lo > hi {
        return out;
    }
    let mut best = -1e30f32;
    let mut best_k = lo;
    for k in lo..=hi {
        let s = line_score(k);
        if s > best {
            best = s;
            best_k = k;
        }
    }
    let (mut bsum, mut bn) = (0.0f32, 0.0f32);
    for o in 5..=6 {
        if best_k - o >= 0 {
            bsum += line_score(best_k - o);
            bn += 1.0;
        }
        if best_k + o < extent as i32 {
            bsum += line_score(best_k + o);
            bn += 1.0;
        }
    }
    let background = bsum / bn.max(1.0);
    let contrast = best - background;
    out.pixel[2] = contrast;
    out.pixel[3] = background;
    if contrast < lsp.threshold {
        return out;
    }
    let mut lo = best_k;
    while lo > (best_k - 2).max(0) && line_score(lo - 1) <= line_score(lo) {
        lo -= 1;
    }
    let mut hi = best_k;
    while hi < (best_k + 2).min(extent as i32 - 1) && line_score(hi + 1) <= line_score(hi) {
        hi += 1;
    }
    let (mut sw, mut swk) = (0.0f32, 0.0f32);
    for k in lo..=hi {
        let v = (line_score(k) - background).max(0.0);
        sw += v;
        swk += v * (k as f32 + 0.5);
    }
    let at = swk / sw.max(1e-20);
    let (u, v) = if across { (at, line as f32 + 0.5) } else { (line as f32 + 0.5, at) };
    out.point = triangulate(lsp, u, v, pl);
    out.pixel[0] = u;
    out.pixel[1] = v;
    out.found = 1;
    out
}

/// `extract`: bindings (params, …, image, profile, planes, …).
pub fn extract(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, image, profile, planes, ..] = b else { panic!("light-striper group has 12 bindings") };
    let lsp: GpuStriperParams = params.uniform();
    let (image, planes) = (image.slice::<[f32; 4]>(), planes.slice::<[f32; 4]>());
    let count = (lsp.stripes * lsp.width + lsp.columns * lsp.height) as usize;
    profile.slice_mut::<GpuStripePoint>()[..count]
        .par_iter_mut()
        .enumerate()
        .for_each(|(e, p)| *p = extract_one(&lsp, image, planes, e as u32));
}

/// `local_line`: least-squares line through the found points of profile entries `base + i`
/// (i in lo..=hi, skipping those within 3 px of `at`), of pixel coordinate `of` against
/// i + 0.5 − at: (value at `at`, slope, points); points 0 when fewer than 4 or degenerate.
fn local_line(profile: &[GpuStripePoint], base: u32, lo: i32, hi: i32, at: f32, of: usize) -> [f32; 3] {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for i in lo..=hi {
        let x = i as f32 + 0.5 - at;
        let e = &profile[(base + i as u32) as usize];
        if x.abs() <= 3.0 || e.found == 0 {
            continue;
        }
        let y = e.pixel[of];
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let det = n * sxx - sx * sx;
    if n < 4.0 || det < 1e-3 {
        return [0.0; 3];
    }
    let slope = (n * sxy - sx * sy) / det;
    [(sy - slope * sx) / n, slope, n]
}

/// `cross` for stripe `k` and crossing sheet `j`: where j's curve meets k's (a guess from the
/// curves, then the meeting of lines fitted to each away from the guess).
fn cross_one(
    lsp: &GpuStriperParams,
    profile: &[GpuStripePoint],
    planes: &[[f32; 4]],
    k: u32,
    j: u32,
) -> GpuStripePoint {
    let stripe = |c: u32| &profile[(k * lsp.width + c) as usize];
    let known_at = |u: f32| {
        let c0 = (u - 0.5).floor() as i32;
        c0 >= 0 && c0 + 1 < lsp.width as i32 && stripe(c0 as u32).found == 1 && stripe(c0 as u32 + 1).found == 1
    };
    let row_at = |u: f32| {
        let c0 = (u - 0.5).floor() as u32;
        let (a, b) = (stripe(c0).pixel[1], stripe(c0 + 1).pixel[1]);
        a + (b - a) * (u - 0.5 - c0 as f32)
    };
    let base = lsp.stripes * lsp.width + j * lsp.height;
    let mut out = GpuStripePoint::NONE;
    let (mut have, mut prev, mut prev_u) = (false, 0.0f32, 0.0f32);
    let mut guess = None;
    for r in 0..lsp.height {
        let here = &profile[(base + r) as usize];
        let u = here.pixel[0];
        if here.found == 0 || !known_at(u) {
            have = false;
            continue;
        }
        let f = row_at(u) - (r as f32 + 0.5);
        if have && (f - prev).abs() < 2.0 && (prev <= 0.0) != (f <= 0.0) {
            let a = prev / (prev - f);
            guess = Some((prev_u + (u - prev_u) * a, r as f32 - 0.5 + a, here.pixel[2]));
            break;
        }
        have = true;
        prev = f;
        prev_u = u;
    }
    let Some((gu, gv, contrast)) = guess else { return out };
    let (c0, r0) = (gu.floor() as i32, gv.floor() as i32);
    let row = local_line(profile, k * lsp.width, (c0 - 10).max(0), (c0 + 10).min(lsp.width as i32 - 1), gu, 1);
    let col = local_line(profile, base, (r0 - 10).max(0), (r0 + 10).min(lsp.height as i32 - 1), gv, 0);
    let den = 1.0 - col[1] * row[1];
    if row[2] == 0.0 || col[2] == 0.0 || den.abs() < 1e-3 {
        return out;
    }
    let (a, g) = (row[0] - gv, col[0] - gu);
    let du = (g + col[1] * a) / den;
    let dv = a + row[1] * du;
    let (cu, cv) = (gu + du, gv + dv);
    let column = (cu.max(0.0) as u32).min(lsp.width - 1);
    out.point = triangulate(lsp, cu, cv, planes[k as usize]);
    out.pixel = [cu, cv, contrast.min(stripe(column).pixel[2]), 0.0];
    out.found = 1;
    out
}

/// `cross`: bindings (params, …, profile, planes, crossings, …).
pub fn cross(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, profile, planes, crossings, ..] = b else {
        panic!("light-striper group has 12 bindings")
    };
    let lsp: GpuStriperParams = params.uniform();
    let (profile, planes) = (profile.slice::<GpuStripePoint>(), planes.slice::<[f32; 4]>());
    let count = (lsp.stripes * lsp.columns) as usize;
    crossings.slice_mut::<GpuStripePoint>()[..count].par_iter_mut().enumerate().for_each(|(i, p)| {
        let i = i as u32;
        *p = cross_one(&lsp, profile, planes, i / lsp.columns, i % lsp.columns);
    });
}
