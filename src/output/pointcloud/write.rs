//! The writers: a cloud as binary PLY, binary PCD and KITTI `.bin` bytes, as the lidar writes
//! each frame.

use super::point::{Point, Scalar, KITTI_BYTES, RECORD, RECORD_BYTES};

impl Scalar {
    /// The PLY type name rangesim writes.
    fn ply_name(self) -> &'static str {
        match self {
            Scalar::I8 => "char",
            Scalar::U8 => "uchar",
            Scalar::I16 => "short",
            Scalar::U16 => "ushort",
            Scalar::I32 => "int",
            Scalar::U32 => "uint",
            Scalar::I64 => "int64",
            Scalar::U64 => "uint64",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }

    /// The PCD `TYPE` letter.
    fn pcd_type(self) -> char {
        match self {
            Scalar::I8 | Scalar::I16 | Scalar::I32 | Scalar::I64 => 'I',
            Scalar::U8 | Scalar::U16 | Scalar::U32 | Scalar::U64 => 'U',
            Scalar::F32 | Scalar::F64 => 'F',
        }
    }
}

/// Appends one packed little-endian record in [`RECORD`] order.
fn push_record(out: &mut Vec<u8>, p: &Point) {
    for v in [p.x, p.y, p.z, p.intensity] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&p.ring.to_le_bytes());
    out.extend_from_slice(&p.time.to_le_bytes());
    out.push(p.ret);
    out.extend_from_slice(&p.label.to_le_bytes());
    out.extend_from_slice(&p.instance.to_le_bytes());
    for v in [p.velocity[0], p.velocity[1], p.velocity[2], p.radial_velocity] {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// The points as packed records ([`RECORD`] order, no header): the body of a PLY or PCD file,
/// and the bytes of a numpy array of [`super::point::numpy_dtype`].
pub fn records(points: &[Point]) -> Vec<u8> {
    let mut out = Vec::with_capacity(RECORD_BYTES * points.len());
    for p in points {
        push_record(&mut out, p);
    }
    out
}

/// Header followed by one record per point.
fn with_records(header: String, points: &[Point]) -> Vec<u8> {
    let mut out = header.into_bytes();
    out.extend(records(points));
    out
}

/// Encodes `points` in `format`.
pub fn encode(format: crate::product::CloudFormat, points: &[Point]) -> Vec<u8> {
    match format {
        crate::product::CloudFormat::Ply => encode_ply(points),
        crate::product::CloudFormat::Pcd => encode_pcd(points),
        crate::product::CloudFormat::Kitti => encode_kitti(points),
        crate::product::CloudFormat::SemanticKitti => encode_labels(points),
    }
}

/// Encodes `points` as a `binary_little_endian 1.0` PLY file with one `vertex` element.
pub fn encode_ply(points: &[Point]) -> Vec<u8> {
    let mut header = format!("ply\nformat binary_little_endian 1.0\nelement vertex {}\n", points.len());
    for (name, scalar) in RECORD {
        header += &format!("property {} {name}\n", scalar.ply_name());
    }
    header += "end_header\n";
    with_records(header, points)
}

/// Encodes `points` as an unorganized (`HEIGHT 1`) PCD v0.7 file with `DATA binary`.
pub fn encode_pcd(points: &[Point]) -> Vec<u8> {
    let n = points.len();
    let join = |f: &dyn Fn(&(&str, Scalar)) -> String| RECORD.iter().map(f).collect::<Vec<_>>().join(" ");
    let header = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {}\nSIZE {}\nTYPE {}\nCOUNT {}\n\
         WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n",
        join(&|(name, _)| name.to_string()),
        join(&|(_, s)| s.size().to_string()),
        join(&|(_, s)| s.pcd_type().to_string()),
        join(&|_| "1".to_string()),
    );
    with_records(header, points)
}

/// Encodes `points` as a KITTI velodyne `.bin`: `x y z intensity` as little-endian f32.
pub fn encode_kitti(points: &[Point]) -> Vec<u8> {
    let mut out = Vec::with_capacity(KITTI_BYTES * points.len());
    for p in points {
        for v in [p.x, p.y, p.z, p.intensity] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Encodes the points' labels as a SemanticKITTI `.label` file: one little-endian u32 per
/// point, in the order of the `.bin` beside it, the class in the low 16 bits and the instance
/// in the high 16.
pub fn encode_labels(points: &[Point]) -> Vec<u8> {
    points.iter().flat_map(|p| crate::scene::class::pack(p.label, p.instance).to_le_bytes()).collect()
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// A few points with extreme values in every member (the decoders' tests read them too).
    pub(crate) fn extremes() -> Vec<Point> {
        let p = |x, y, z, intensity, ring, time, ret, label, instance, velocity: [f32; 3], radial_velocity| Point {
            x,
            y,
            z,
            intensity,
            ring,
            time,
            ret,
            label,
            instance,
            velocity,
            radial_velocity,
        };
        vec![
            p(1.0, -2.0, 0.5, 0.25, 258, 1.0, 7, 0x0a0b, 0x0102, [2.0, -0.5, 0.0], -1.0),
            p(0.0, -0.0, f32::MAX, f32::MIN, 0, 0.0, 0, 0, 0, [0.0, -0.0, f32::MAX], 0.0),
            p(
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::MIN_POSITIVE / 8.0,
                u16::MAX,
                -1e-30,
                u8::MAX,
                u16::MAX,
                u16::MAX,
                [f32::NAN, f32::INFINITY, f32::NEG_INFINITY],
                f32::MIN_POSITIVE / 8.0,
            ),
            p(f32::from_bits(0x7fc0_1234), f32::EPSILON, -123.456, 1e30, 31, 0.099_999, 1, 1000, 7, [1e-3; 3], 3.5),
        ]
    }

    /// The header [`encode_ply`] writes for [`extremes`].
    pub(crate) const PLY_HEADER: &str = "ply\n\
        format binary_little_endian 1.0\n\
        element vertex 4\n\
        property float x\n\
        property float y\n\
        property float z\n\
        property float intensity\n\
        property ushort ring\n\
        property float time\n\
        property uchar return\n\
        property ushort label\n\
        property ushort instance\n\
        property float vx\n\
        property float vy\n\
        property float vz\n\
        property float radial_velocity\n\
        end_header\n";

    const PCD_HEADER: [&str; 11] = [
        "# .PCD v0.7 - Point Cloud Data file format",
        "VERSION 0.7",
        "FIELDS x y z intensity ring time return label instance vx vy vz radial_velocity",
        "SIZE 4 4 4 4 2 4 1 2 2 4 4 4 4",
        "TYPE F F F F U F U U U F F F F",
        "COUNT 1 1 1 1 1 1 1 1 1 1 1 1 1",
        "WIDTH 4",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        "POINTS 4",
        "DATA binary",
    ];

    #[test]
    fn record_layout_is_43_bytes() {
        assert_eq!(RECORD.iter().map(|(_, s)| s.size()).sum::<usize>(), RECORD_BYTES);
        let mut out = Vec::new();
        push_record(&mut out, &extremes()[0]);
        assert_eq!(out.len(), RECORD_BYTES);
    }

    #[test]
    fn ply_header_is_exact() {
        let bytes = encode_ply(&extremes());
        assert_eq!(&bytes[..PLY_HEADER.len()], PLY_HEADER.as_bytes());
        assert_eq!(bytes.len(), PLY_HEADER.len() + RECORD_BYTES * 4);
    }

    #[test]
    fn pcd_header_is_exact() {
        let bytes = encode_pcd(&extremes());
        let header = PCD_HEADER.join("\n") + "\n";
        let end = bytes.windows(12).position(|w| w == b"DATA binary\n").unwrap() + 12;
        assert_eq!(std::str::from_utf8(&bytes[..end]).unwrap(), header);
        assert_eq!(bytes.len(), header.len() + RECORD_BYTES * 4);
    }

    #[test]
    fn kitti_is_16_bytes_a_point() {
        assert_eq!(encode_kitti(&extremes()).len(), 16 * 4);
    }

    /// The first record of `[1.0, -2.0, 0.5, 0.25, 258, 1.0, 7, 0x0a0b, 0x0102, [2.0, -0.5,
    /// 0.0], -1.0]`, computed by hand: 1.0 = 0x3f80_0000, -2.0 = 0xc000_0000, 0.5 = 0x3f00_0000,
    /// 0.25 = 0x3e80_0000, 258 = 0x0102, 2.0 = 0x4000_0000, -0.5 = 0xbf00_0000, -1.0 =
    /// 0xbf80_0000, all little endian; its SemanticKITTI label is 0x0102_0a0b.
    #[test]
    fn ply_record_bytes_by_hand() {
        let bytes = encode_ply(&extremes());
        let record = &bytes[PLY_HEADER.len()..PLY_HEADER.len() + RECORD_BYTES];
        #[rustfmt::skip]
        let expected: [u8; 43] = [
            0x00, 0x00, 0x80, 0x3f, // x = 1.0
            0x00, 0x00, 0x00, 0xc0, // y = -2.0
            0x00, 0x00, 0x00, 0x3f, // z = 0.5
            0x00, 0x00, 0x80, 0x3e, // intensity = 0.25
            0x02, 0x01,             // ring = 258
            0x00, 0x00, 0x80, 0x3f, // time = 1.0
            0x07,                   // return = 7
            0x0b, 0x0a,             // label = 0x0a0b
            0x02, 0x01,             // instance = 0x0102
            0x00, 0x00, 0x00, 0x40, // vx = 2.0
            0x00, 0x00, 0x00, 0xbf, // vy = -0.5
            0x00, 0x00, 0x00, 0x00, // vz = 0.0
            0x00, 0x00, 0x80, 0xbf, // radial_velocity = -1.0
        ];
        assert_eq!(record, expected);
        // PCD uses the same record.
        let pcd = encode_pcd(&extremes());
        let start = pcd.len() - 4 * RECORD_BYTES;
        assert_eq!(&pcd[start..start + RECORD_BYTES], expected);
        assert_eq!(encode_labels(&extremes())[..4], [0x0b, 0x0a, 0x02, 0x01]);
    }

    /// The numpy dtype names the record's fields in order with their sizes.
    #[test]
    fn numpy_dtype_is_the_record() {
        let d = super::super::point::numpy_dtype();
        assert!(
            d.starts_with("[('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('intensity', '<f4'), ('ring', '<u2')"),
            "{d}"
        );
        assert!(d.ends_with("('vz', '<f4'), ('radial_velocity', '<f4')]"), "{d}");
        assert_eq!(d.matches("'<f4'").count() * 4 + d.matches("'<u2'").count() * 2 + 1, RECORD_BYTES);
    }
}
