//! A lidar point's file records: the PLY/PCD record's fields and sizes, the KITTI point's
//! size, and the scalar types headers name.

pub use crate::product::point::Point;

/// A scalar type as PLY and PCD headers name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

/// Bytes of one PLY/PCD record (no padding).
pub const RECORD_BYTES: usize = 43;

/// Bytes of one KITTI point.
pub const KITTI_BYTES: usize = 16;

/// The fields of the PLY/PCD record in file order (the table in the module doc).
pub(super) const RECORD: [(&str, Scalar); 13] = [
    ("x", Scalar::F32),
    ("y", Scalar::F32),
    ("z", Scalar::F32),
    ("intensity", Scalar::F32),
    ("ring", Scalar::U16),
    ("time", Scalar::F32),
    ("return", Scalar::U8),
    ("label", Scalar::U16),
    ("instance", Scalar::U16),
    ("vx", Scalar::F32),
    ("vy", Scalar::F32),
    ("vz", Scalar::F32),
    ("radial_velocity", Scalar::F32),
];

/// The record as a numpy structured dtype (`[('x', '<f4'), …]`): what the Python package
/// hands out and the PLY/PCD records decode to with `numpy.frombuffer`.
pub fn numpy_dtype() -> String {
    let code = |s: Scalar| match s {
        Scalar::I8 => "i1",
        Scalar::U8 => "u1",
        Scalar::I16 => "<i2",
        Scalar::U16 => "<u2",
        Scalar::I32 => "<i4",
        Scalar::U32 => "<u4",
        Scalar::I64 => "<i8",
        Scalar::U64 => "<u8",
        Scalar::F32 => "<f4",
        Scalar::F64 => "<f8",
    };
    let fields: Vec<String> = RECORD.iter().map(|(name, s)| format!("('{name}', '{}')", code(*s))).collect();
    format!("[{}]", fields.join(", "))
}

impl Scalar {
    pub(super) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }
}
