//! Every shader parses and validates with naga, and every mirrored struct has the same size
//! and member offsets in WGSL (naga's layouter) and Rust (`size_of`, `offset_of!`). No GPU.

use std::mem::{offset_of, size_of};

use rangesim::gpu::layout::*;
use rangesim::gpu::shaders::{validate, SHADERS};

#[test]
fn every_shader_validates() {
    for s in SHADERS {
        if let Err(e) = validate(s.name) {
            panic!("{e}");
        }
    }
}

/// (size, [(member, offset)]) of WGSL struct `name` in shader `shader`.
fn wgsl_layout(shader: &str, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = validate(shader).expect("valid shader");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect();
                return (*span, m);
            }
        }
    }
    panic!("struct {name} not found in {shader}");
}

macro_rules! check {
    ($shader:expr, $wgsl:expr, $rust:ty, [$(($wname:expr, $field:ident)),* $(,)?]) => {{
        let (span, members) = wgsl_layout($shader, $wgsl);
        assert_eq!(span as usize, size_of::<$rust>(), "size of {} vs {}", $wgsl, stringify!($rust));
        $(
            let off = members.iter().find(|(n, _)| n == $wname).unwrap_or_else(|| panic!("{}.{} missing", $wgsl, $wname)).1;
            assert_eq!(off as usize, offset_of!($rust, $field), "offset of {}.{}", $wgsl, $wname);
        )*
    }};
}

#[test]
fn core_structs_match() {
    check!("raycast.wgsl", "Ray", GpuRay, [("origin", origin), ("tmin", tmin), ("dir", dir), ("tmax", tmax)]);
    check!(
        "raycast.wgsl",
        "Hit",
        GpuHit,
        [("t", t), ("prim", prim), ("u", u), ("v", v), ("normal", normal), ("material", material)]
    );
    check!(
        "raycast.wgsl",
        "CwNode",
        GpuCwNode,
        [
            ("p", p),
            ("e_imask", e),
            ("child_base", child_base_idx),
            ("prim_base", primitive_base_idx),
            ("child_meta", child_meta),
            ("x", child_min_x),
            ("y", child_min_y),
            ("z", child_min_z),
        ]
    );
    check!(
        "raycast.wgsl",
        "Triangle",
        GpuTriangle,
        [("v0", v0), ("material", material), ("v1", v1), ("object", object), ("v2", v2), ("prim", prim)]
    );
    check!(
        "raycast.wgsl",
        "CastParams",
        GpuCastParams,
        [("count", count), ("width", width), ("tile_width", tile_width)]
    );
    check!(
        "camera.wgsl",
        "Material",
        GpuMaterial,
        [
            ("reflectivity", reflectivity),
            ("specularity", specularity),
            ("specular_exponent", specular_exponent),
            ("transmission", transmission),
            ("acoustic_reflectivity", acoustic_reflectivity),
            ("acoustic_roughness", acoustic_roughness),
            ("texture", texture),
        ]
    );
    check!(
        "camera.wgsl",
        "Texture",
        GpuTexture,
        [
            ("kind", kind),
            ("width", width),
            ("height", height),
            ("offset", offset),
            ("wrap_s", wrap_s),
            ("wrap_t", wrap_t),
            ("scale", scale),
            ("contrast", contrast),
        ]
    );
}

#[test]
fn camera_structs_match() {
    check!(
        "camera.wgsl",
        "CameraParams",
        GpuCameraParams,
        [
            ("axis_x", axis_x),
            ("axis_y", axis_y),
            ("axis_z", axis_z),
            ("origin", origin),
            ("intrinsics", intrinsics),
            ("distortion", distortion),
            ("width", width),
            ("height", height),
            ("min_range", min_range),
            ("max_range", max_range),
            ("band", band),
        ]
    );
    check!(
        "camera.wgsl",
        "CameraPixel",
        GpuCameraPixel,
        [
            ("depth", depth),
            ("range", range),
            ("intensity", intensity),
            ("material", material),
            ("normal", normal),
            ("object", object),
        ]
    );
}

/// Byte sizes the packers and shaders rely on.
#[test]
fn byte_sizes() {
    assert_eq!(size_of::<GpuRay>(), 32);
    assert_eq!(size_of::<GpuHit>(), 32);
    assert_eq!(size_of::<GpuCwNode>(), 80);
    assert_eq!(size_of::<GpuTriangle>(), 48);
    assert_eq!(size_of::<GpuMaterial>(), 32);
    assert_eq!(size_of::<GpuTexture>(), 32);
}

#[test]
fn lidar_structs_match() {
    check!(
        "lidar.wgsl",
        "LidarBeam",
        GpuLidarBeam,
        [
            ("azimuth", azimuth),
            ("elevation", elevation),
            ("time", time),
            ("index", index),
            ("ring", ring),
            ("column", column),
        ]
    );
    check!("lidar.wgsl", "PoseSample", GpuPoseSample, [("rotation", rotation), ("position", position)]);
    check!(
        "lidar.wgsl",
        "LidarParams",
        GpuLidarParams,
        [
            ("beam_count", beam_count),
            ("subrays", subrays),
            ("layer", layer),
            ("layers", layers),
            ("pose_count", pose_count),
            ("ranging", ranging),
            ("returns", returns),
            ("seed", seed),
            ("frame", frame),
            ("sensor", sensor),
            ("pose_dt", pose_dt),
            ("divergence", divergence),
            ("min_range", min_range),
            ("max_range", max_range),
            ("resolution", resolution),
            ("range_noise", range_noise),
            ("min_separation", min_separation),
            ("threshold", threshold),
            ("extinction", extinction),
            ("modulation_hz", modulation_hz),
            ("modulation2_hz", modulation2_hz),
            ("phase_noise", phase_noise),
        ]
    );
    check!("lidar.wgsl", "LidarOut", GpuLidarOut, [("p0", p0), ("p1", p1), ("range", range), ("count", count)]);
}

#[test]
fn sonar_structs_match() {
    check!("sonar.wgsl", "Transducer", GpuTransducer, [("position", position), ("axis", axis), ("side", side)]);
    check!(
        "sonar.wgsl",
        "SonarParams",
        GpuSonarParams,
        [
            ("transducers", transducers),
            ("rays", rays),
            ("rx_first", rx_first),
            ("rx_count", rx_count),
            ("bins", bins),
            ("beam", beam),
            ("seed", seed),
            ("frame", frame),
            ("sensor", sensor),
            ("ka", ka),
            ("half_angle", half_angle),
            ("max_angle", max_angle),
            ("speed", speed),
            ("bin_m", bin_m),
            ("max_range", max_range),
            ("threshold", threshold),
            ("absorption_db_per_m", absorption_db_per_m),
            ("bounce", bounce),
            ("energy_norm", energy_norm),
            ("cos_max_angle", cos_max_angle),
        ]
    );
}

#[test]
fn structured_light_structs_match() {
    check!(
        "structured_light.wgsl",
        "SlParams",
        GpuSlParams,
        [
            ("axis_x", axis_x),
            ("axis_y", axis_y),
            ("axis_z", axis_z),
            ("origin", origin),
            ("projector", projector),
            ("intrinsics", intrinsics),
            ("width", width),
            ("height", height),
            ("seed", seed),
            ("frame", frame),
            ("sensor", sensor),
            ("fb", fb),
            ("ref_z", ref_z),
            ("gain", gain),
            ("ambient", ambient),
            ("read_noise", read_noise),
            ("shot_k", shot_k),
        ]
    );
}

#[test]
fn block_match_structs_match() {
    check!(
        "block_match.wgsl",
        "MatchParams",
        GpuMatchParams,
        [
            ("width", width),
            ("height", height),
            ("half_window", half_window),
            ("row0", row0),
            ("rows", rows),
            ("disp_min", disp_min),
            ("disp_max", disp_max),
            ("subpixel", subpixel),
            ("fb", fb),
            ("inv_ref_z", inv_ref_z),
            ("ncc_min", ncc_min),
            ("ncc_margin", ncc_margin),
            ("min_depth", min_depth),
            ("max_depth", max_depth),
            ("texture_min", texture_min),
        ]
    );
}

#[test]
fn projector_structs_match() {
    check!(
        "projector.wgsl",
        "ProjectorParams",
        GpuProjectorParams,
        [("projector", projector), ("pixels", pixels), ("layer", layer), ("layers", layers)]
    );
}

#[test]
fn light_striper_structs_match() {
    check!(
        "light_striper.wgsl",
        "StriperParams",
        GpuStriperParams,
        [
            ("axis_x", axis_x),
            ("axis_y", axis_y),
            ("axis_z", axis_z),
            ("origin", origin),
            ("projector", projector),
            ("plane", plane),
            ("body_x", body_x),
            ("body_y", body_y),
            ("body_z", body_z),
            ("intrinsics", intrinsics),
            ("width", width),
            ("height", height),
            ("seed", seed),
            ("frame", frame),
            ("sheet_sigma", sheet_sigma),
            ("gain", gain),
            ("ambient", ambient),
            ("read_noise", read_noise),
            ("threshold", threshold),
            ("sensor", sensor),
        ]
    );
    check!("light_striper.wgsl", "StripePoint", GpuStripePoint, [("point", point), ("row", row)]);
}

#[test]
fn ir_proximity_structs_match() {
    check!(
        "ir_proximity.wgsl",
        "IrParams",
        GpuIrParams,
        [
            ("transducers", transducers),
            ("rays", rays),
            ("seed", seed),
            ("frame", frame),
            ("sensor", sensor),
            ("curve_len", curve_len),
            ("tan_half", tan_half),
            ("inv_rays", inv_rays),
            ("p_ref", p_ref),
            ("min_signal", min_signal),
            ("noise_v", noise_v),
            ("no_return_v", no_return_v),
        ]
    );
    check!(
        "ir_proximity.wgsl",
        "IrTransducer",
        GpuIrTransducer,
        [("emitter", emitter), ("receiver", receiver), ("axis", axis), ("side", side), ("up", up)]
    );
    check!(
        "ir_proximity.wgsl",
        "IrReading",
        GpuIrReading,
        [("voltage", voltage), ("depth", depth), ("signal", signal), ("true_depth", true_depth)]
    );
}

#[test]
fn tof_structs_match() {
    check!(
        "tof.wgsl",
        "TofParams",
        GpuTofParams,
        [
            ("axis_x", axis_x),
            ("axis_y", axis_y),
            ("axis_z", axis_z),
            ("origin", origin),
            ("intrinsics", intrinsics),
            ("frequencies", frequencies),
            ("width", width),
            ("height", height),
            ("samples", samples),
            ("freq_count", freq_count),
            ("layer", layer),
            ("layers", layers),
            ("multipath_rays", multipath_rays),
            ("candidates", candidates),
            ("seed", seed),
            ("frame", frame),
            ("sensor", sensor),
            ("gain", gain),
            ("ambient", ambient),
            ("read_noise", read_noise),
            ("full_well", full_well),
            ("min_amplitude", min_amplitude),
            ("min_confidence", min_confidence),
            ("min_range", min_range),
            ("max_range", max_range),
        ]
    );
    check!(
        "tof.wgsl",
        "TofPixel",
        GpuTofPixel,
        [
            ("depth", depth),
            ("distance", distance),
            ("amplitude", amplitude),
            ("confidence", confidence),
            ("status", status)
        ]
    );
}

#[test]
fn stereo_structs_match() {
    check!(
        "stereo.wgsl",
        "StereoParams",
        GpuStereoParams,
        [
            ("axis_x", axis_x),
            ("axis_y", axis_y),
            ("axis_z", axis_z),
            ("origin", origin),
            ("projector", projector),
            ("intrinsics", intrinsics),
            ("width", width),
            ("height", height),
            ("camera", camera),
            ("projector_on", projector_on),
            ("seed", seed),
            ("frame", frame),
            ("sensor", sensor),
            ("ambient", ambient),
            ("gain", gain),
            ("read_noise", read_noise),
            ("shot_k", shot_k),
            ("lr_max", lr_max),
        ]
    );
}
