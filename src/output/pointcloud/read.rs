//! The readers: decoders of PLY, PCD and KITTI `.bin` files, ours and other tools', for the
//! tests and the Python package.

use std::path::Path;

use super::point::{Point, Scalar, KITTI_BYTES};
use crate::error::{Error, Result};

/// A decoded scalar, kept in its own kind so f32 values (NaN payloads included) stay bit-exact.
#[derive(Debug, Clone, Copy)]
enum Value {
    F32(f32),
    F64(f64),
    Int(i128),
}

/// Which [`Point`] member a file's field fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    X,
    Y,
    Z,
    Intensity,
    Ring,
    Time,
    Ret,
    Label,
    Instance,
    Vx,
    Vy,
    Vz,
    RadialVelocity,
}

impl Scalar {
    /// Parses a PLY type name (both the classic and the sized spellings).
    fn from_ply(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// Parses a PCD `TYPE` letter and `SIZE`.
    fn from_pcd(kind: &str, size: &str) -> Option<Scalar> {
        Some(match (kind, size) {
            ("I", "1") => Scalar::I8,
            ("I", "2") => Scalar::I16,
            ("I", "4") => Scalar::I32,
            ("I", "8") => Scalar::I64,
            ("U", "1") => Scalar::U8,
            ("U", "2") => Scalar::U16,
            ("U", "4") => Scalar::U32,
            ("U", "8") => Scalar::U64,
            ("F", "4") => Scalar::F32,
            ("F", "8") => Scalar::F64,
            _ => return None,
        })
    }

    /// Reads one value from the first `size()` bytes of `b` (the caller checked the length).
    fn read(self, b: &[u8], big_endian: bool) -> Value {
        macro_rules! get {
            ($t:ty) => {{
                const N: usize = std::mem::size_of::<$t>();
                let mut a = [0u8; N];
                a.copy_from_slice(&b[..N]);
                if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        match self {
            Scalar::I8 => Value::Int(get!(i8).into()),
            Scalar::U8 => Value::Int(get!(u8).into()),
            Scalar::I16 => Value::Int(get!(i16).into()),
            Scalar::U16 => Value::Int(get!(u16).into()),
            Scalar::I32 => Value::Int(get!(i32).into()),
            Scalar::U32 => Value::Int(get!(u32).into()),
            Scalar::I64 => Value::Int(get!(i64).into()),
            Scalar::U64 => Value::Int(get!(u64).into()),
            Scalar::F32 => Value::F32(get!(f32)),
            Scalar::F64 => Value::F64(get!(f64)),
        }
    }

    /// Parses one ASCII token of this type.
    fn parse(self, token: &str) -> Option<Value> {
        match self {
            Scalar::F32 => token.parse().ok().map(Value::F32),
            Scalar::F64 => token.parse().ok().map(Value::F64),
            _ => token.parse().ok().map(Value::Int),
        }
    }
}

impl Target {
    fn from_name(name: &str) -> Option<Target> {
        Some(match name {
            "x" => Target::X,
            "y" => Target::Y,
            "z" => Target::Z,
            "intensity" => Target::Intensity,
            "ring" => Target::Ring,
            "time" => Target::Time,
            "return" => Target::Ret,
            "label" => Target::Label,
            "instance" => Target::Instance,
            "vx" => Target::Vx,
            "vy" => Target::Vy,
            "vz" => Target::Vz,
            "radial_velocity" => Target::RadialVelocity,
            _ => return None,
        })
    }
}

impl Value {
    fn to_f32(self) -> f32 {
        match self {
            Value::F32(v) => v,
            Value::F64(v) => v as f32,
            Value::Int(v) => v as f32,
        }
    }

    /// The value as an integer in `0..=max`, if it is one (integral floats included).
    fn to_uint(self, max: u32) -> Option<u32> {
        let in_range = |v: f64| v.fract() == 0.0 && (0.0..=f64::from(max)).contains(&v);
        match self {
            Value::Int(v) => u32::try_from(v).ok().filter(|&v| v <= max),
            Value::F32(v) => in_range(v.into()).then_some(v as u32),
            Value::F64(v) => in_range(v).then_some(v as u32),
        }
    }

    fn show(self) -> String {
        match self {
            Value::F32(v) => v.to_string(),
            Value::F64(v) => v.to_string(),
            Value::Int(v) => v.to_string(),
        }
    }
}

/// Stores `value` into the member `target` of `point`; `Err` says why it does not fit.
fn assign(point: &mut Point, target: Target, value: Value) -> std::result::Result<(), String> {
    let narrow = |max: u32, name: &str| {
        value.to_uint(max).ok_or_else(|| format!("`{name}` value {} is not an integer in 0..={max}", value.show()))
    };
    match target {
        Target::X => point.x = value.to_f32(),
        Target::Y => point.y = value.to_f32(),
        Target::Z => point.z = value.to_f32(),
        Target::Intensity => point.intensity = value.to_f32(),
        Target::Time => point.time = value.to_f32(),
        Target::Ring => point.ring = narrow(u16::MAX.into(), "ring")? as u16,
        Target::Ret => point.ret = narrow(u8::MAX.into(), "return")? as u8,
        Target::Label => point.label = narrow(u16::MAX.into(), "label")? as u16,
        Target::Instance => point.instance = narrow(u16::MAX.into(), "instance")? as u16,
        Target::Vx => point.velocity[0] = value.to_f32(),
        Target::Vy => point.velocity[1] = value.to_f32(),
        Target::Vz => point.velocity[2] = value.to_f32(),
        Target::RadialVelocity => point.radial_velocity = value.to_f32(),
    }
    Ok(())
}

/// Checks that the fields a decoder found include `x`, `y` and `z`.
fn require_xyz(path: &Path, format: &str, targets: impl Iterator<Item = Option<Target>> + Clone) -> Result<()> {
    for (want, name) in [(Target::X, "x"), (Target::Y, "y"), (Target::Z, "z")] {
        if !targets.clone().any(|t| t == Some(want)) {
            return Err(Error::format(path, format!("{format} header has no `{name}` field")));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Header text
// ---------------------------------------------------------------------------------------------

/// The header line starting at `pos` (without `\n` or `\r\n`) and where the next one starts;
/// `None` when no newline follows.
fn next_line(bytes: &[u8], pos: usize) -> Option<(&[u8], usize)> {
    let len = bytes.get(pos..)?.iter().position(|&b| b == b'\n')?;
    let line = &bytes[pos..pos + len];
    Some((line.strip_suffix(b"\r").unwrap_or(line), pos + len + 1))
}

/// Reads header line `number` (1-based) at `pos` as text.
fn header_line<'a>(path: &Path, format: &str, bytes: &'a [u8], pos: usize, number: usize) -> Result<(&'a str, usize)> {
    let (line, next) = next_line(bytes, pos)
        .ok_or_else(|| Error::format(path, format!("{format} header is truncated (ends at line {number})")))?;
    let text = std::str::from_utf8(line)
        .map_err(|_| Error::format(path, format!("{format} header line {number} is not text")))?;
    Ok((text, next))
}

/// Parses a count from a header, naming the line on failure.
fn parse_count(path: &Path, format: &str, number: usize, token: Option<&str>) -> Result<usize> {
    token
        .and_then(|t| t.parse().ok())
        .ok_or_else(|| Error::format(path, format!("{format} header line {number}: expected a count")))
}

/// Checks that `n` records of `stride` bytes starting at `start` lie within `len` bytes.
fn check_length(path: &Path, format: &str, len: usize, start: usize, n: usize, stride: usize) -> Result<()> {
    let need = n.checked_mul(stride).and_then(|b| b.checked_add(start));
    match need {
        Some(need) if need <= len => Ok(()),
        _ => Err(Error::format(
            path,
            format!(
                "{format} data is truncated: {n} points of {stride} bytes need {} bytes after the header, the file has {}",
                n.saturating_mul(stride),
                len.saturating_sub(start)
            ),
        )),
    }
}

/// One field of a fixed-size record: where it is, its type and the member it fills.
struct Column {
    offset: usize,
    scalar: Scalar,
    target: Option<Target>,
}

/// Decodes `n` fixed-size records of `stride` bytes starting at `start`.
fn decode_records(
    path: &Path,
    bytes: &[u8],
    start: usize,
    n: usize,
    stride: usize,
    columns: &[Column],
    big_endian: bool,
) -> Result<Vec<Point>> {
    let mut points = Vec::with_capacity(n);
    for (i, record) in bytes[start..].chunks_exact(stride.max(1)).take(n).enumerate() {
        let mut p = Point::default();
        for c in columns {
            if let Some(target) = c.target {
                let value = c.scalar.read(&record[c.offset..], big_endian);
                assign(&mut p, target, value).map_err(|m| Error::format(path, format!("point {i}: {m}")))?;
            }
        }
        points.push(p);
    }
    Ok(points)
}

// ---------------------------------------------------------------------------------------------
// PLY
// ---------------------------------------------------------------------------------------------

/// A PLY property: a scalar, or a list with its count and item types.
enum PlyProperty {
    Scalar(Scalar),
    List(Scalar, Scalar),
}

/// A PLY element: name, count and properties (name, kind) in order.
struct PlyElement {
    name: String,
    count: usize,
    properties: Vec<(String, PlyProperty)>,
}

/// A parsed PLY header: byte order, elements and where the data starts.
struct PlyHeader {
    big_endian: bool,
    elements: Vec<PlyElement>,
    data_start: usize,
}

fn parse_ply_header(path: &Path, bytes: &[u8]) -> Result<PlyHeader> {
    if !(bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n")) {
        return Err(Error::format(path, "not a PLY file: it does not start with `ply`"));
    }
    let (mut pos, mut number) = (next_line(bytes, 0).map_or(0, |(_, next)| next), 1);
    let (mut big_endian, mut format_seen, mut elements) = (false, false, Vec::<PlyElement>::new());
    loop {
        number += 1;
        let (line, next) = header_line(path, "PLY", bytes, pos, number)?;
        pos = next;
        let bad = |what: String| Error::format(path, format!("PLY header line {number}: {what}"));
        let mut words = line.split_whitespace();
        match words.next() {
            Some("end_header") => break,
            Some("comment" | "obj_info") | None => {}
            Some("format") => {
                big_endian = match (words.next(), words.next()) {
                    (Some("binary_little_endian"), Some("1.0")) => false,
                    (Some("binary_big_endian"), Some("1.0")) => true,
                    (Some("ascii"), _) => return Err(bad("ASCII PLY is not supported; write it as binary".into())),
                    _ => return Err(bad(format!("unsupported format `{line}`"))),
                };
                format_seen = true;
            }
            Some("element") => {
                let name = words.next().ok_or_else(|| bad("element has no name".into()))?.to_string();
                let count = parse_count(path, "PLY", number, words.next())?;
                elements.push(PlyElement { name, count, properties: Vec::new() });
            }
            Some("property") => {
                let element = elements.last_mut().ok_or_else(|| bad("property before any element".into()))?;
                let scalar = |name: Option<&str>| {
                    let name = name.unwrap_or("");
                    Scalar::from_ply(name).ok_or_else(|| bad(format!("unknown property type `{name}`")))
                };
                let kind = match words.next() {
                    Some("list") => PlyProperty::List(scalar(words.next())?, scalar(words.next())?),
                    other => PlyProperty::Scalar(scalar(other)?),
                };
                let name = words.next().ok_or_else(|| bad("property has no name".into()))?;
                element.properties.push((name.to_string(), kind));
            }
            Some(other) => return Err(bad(format!("unexpected keyword `{other}`"))),
        }
    }
    if !format_seen {
        return Err(Error::format(path, "PLY header has no `format` line"));
    }
    Ok(PlyHeader { big_endian, elements, data_start: pos })
}

/// Skips the data of an element that is not `vertex`, returning where the next element starts.
fn skip_ply_element(path: &Path, bytes: &[u8], mut pos: usize, header: &PlyHeader, e: &PlyElement) -> Result<usize> {
    let truncated = || Error::format(path, format!("PLY data is truncated in element `{}`", e.name));
    let fixed: Option<usize> = e
        .properties
        .iter()
        .map(|(_, p)| match p {
            PlyProperty::Scalar(s) => Some(s.size()),
            PlyProperty::List(..) => None,
        })
        .sum();
    if let Some(stride) = fixed {
        // No lists: one bounds check (and no loop over a huge count of empty records).
        let end = e.count.checked_mul(stride).and_then(|b| b.checked_add(pos));
        return end.filter(|&end| end <= bytes.len()).ok_or_else(truncated);
    }
    // Every record holds at least one list count, so this loop ends within the file's length.
    for _ in 0..e.count {
        for (_, property) in &e.properties {
            let step = match property {
                PlyProperty::Scalar(s) => s.size(),
                PlyProperty::List(count, item) => {
                    let raw = bytes.get(pos..pos + count.size()).ok_or_else(truncated)?;
                    let n = count.read(raw, header.big_endian).to_uint(u32::MAX).ok_or_else(truncated)?;
                    (n as usize)
                        .checked_mul(item.size())
                        .and_then(|b| b.checked_add(count.size()))
                        .ok_or_else(truncated)?
                }
            };
            pos = pos.checked_add(step).filter(|&p| p <= bytes.len()).ok_or_else(truncated)?;
        }
    }
    Ok(pos)
}

/// Decodes the `vertex` element of a binary PLY file (little or big endian). Properties are
/// matched by name in header order; other elements and properties are skipped.
pub fn decode_ply(path: &Path, bytes: &[u8]) -> Result<Vec<Point>> {
    let header = parse_ply_header(path, bytes)?;
    let mut pos = header.data_start;
    for element in &header.elements {
        if element.name != "vertex" {
            pos = skip_ply_element(path, bytes, pos, &header, element)?;
            continue;
        }
        let mut columns = Vec::new();
        let mut stride = 0;
        for (name, property) in &element.properties {
            let PlyProperty::Scalar(scalar) = *property else {
                return Err(Error::format(path, format!("PLY vertex property `{name}` is a list; expected scalars")));
            };
            columns.push(Column { offset: stride, scalar, target: Target::from_name(name) });
            stride += scalar.size();
        }
        require_xyz(path, "PLY", columns.iter().map(|c| c.target))?;
        check_length(path, "PLY", bytes.len(), pos, element.count, stride)?;
        return decode_records(path, bytes, pos, element.count, stride, &columns, header.big_endian);
    }
    Err(Error::format(path, "PLY header has no `vertex` element"))
}

// ---------------------------------------------------------------------------------------------
// PCD
// ---------------------------------------------------------------------------------------------

/// One PCD field: name, type and how many values it holds.
struct PcdField {
    name: String,
    scalar: Scalar,
    count: usize,
}

/// A parsed PCD header.
struct PcdHeader {
    fields: Vec<PcdField>,
    points: usize,
    ascii: bool,
    data_start: usize,
}

fn parse_pcd_header(path: &Path, bytes: &[u8]) -> Result<PcdHeader> {
    let (mut pos, mut number) = (0, 0);
    let (mut names, mut sizes, mut types, mut counts) = (None, None, None, None);
    let (mut width, mut height, mut points) = (None, 1, None);
    let ascii = loop {
        number += 1;
        if next_line(bytes, pos).is_none() {
            return Err(Error::format(path, "not a PCD file: the header has no `DATA` line"));
        }
        let (line, next) = header_line(path, "PCD", bytes, pos, number)?;
        pos = next;
        let bad = |what: String| Error::format(path, format!("PCD header line {number}: {what}"));
        let mut words = line.split_whitespace();
        let key = words.next();
        let rest: Vec<&str> = words.collect();
        match key {
            None => {}
            Some(k) if k.starts_with('#') => {}
            Some("VERSION" | "VIEWPOINT") => {}
            Some("FIELDS") => names = Some(rest),
            Some("SIZE") => sizes = Some(rest),
            Some("TYPE") => types = Some(rest),
            Some("COUNT") => counts = Some(rest),
            Some("WIDTH") => width = Some(parse_count(path, "PCD", number, rest.first().copied())?),
            Some("HEIGHT") => height = parse_count(path, "PCD", number, rest.first().copied())?,
            Some("POINTS") => points = Some(parse_count(path, "PCD", number, rest.first().copied())?),
            Some("DATA") => match rest.first().copied() {
                Some("binary") => break false,
                Some("ascii") => break true,
                other => {
                    return Err(bad(format!("unsupported DATA `{}`; expected binary or ascii", other.unwrap_or(""))))
                }
            },
            Some(other) => return Err(bad(format!("not a PCD header: unexpected keyword `{other}`"))),
        }
    };

    let missing = |key: &str| Error::format(path, format!("PCD header has no `{key}` line"));
    let names = names.ok_or_else(|| missing("FIELDS"))?;
    let sizes = sizes.ok_or_else(|| missing("SIZE"))?;
    let types = types.ok_or_else(|| missing("TYPE"))?;
    let counts = counts.unwrap_or_else(|| vec!["1"; names.len()]);
    if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
        return Err(Error::format(
            path,
            format!(
                "PCD header lists {} FIELDS but {} SIZE, {} TYPE and {} COUNT entries",
                names.len(),
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    let mut fields = Vec::with_capacity(names.len());
    for (((name, size), kind), count) in names.iter().zip(&sizes).zip(&types).zip(&counts) {
        let scalar = Scalar::from_pcd(kind, size).ok_or_else(|| {
            Error::format(path, format!("PCD field `{name}` has unsupported TYPE {kind} with SIZE {size}"))
        })?;
        let count: usize = count
            .parse()
            .ok()
            .filter(|&c| c > 0)
            .ok_or_else(|| Error::format(path, format!("PCD field `{name}` has an invalid COUNT `{count}`")))?;
        if count != 1 && Target::from_name(name).is_some() {
            return Err(Error::format(path, format!("PCD field `{name}` has COUNT {count}; expected 1")));
        }
        fields.push(PcdField { name: name.to_string(), scalar, count });
    }
    require_xyz(path, "PCD", fields.iter().map(|f| Target::from_name(&f.name)))?;

    let from_size = width.and_then(|w| w.checked_mul(height));
    let points = match (points, from_size) {
        (Some(p), Some(wh)) if p != wh => {
            return Err(Error::format(path, format!("PCD header has POINTS {p} but WIDTH × HEIGHT = {wh}")));
        }
        (Some(p), _) | (None, Some(p)) => p,
        (None, None) => return Err(missing("POINTS")),
    };
    Ok(PcdHeader { fields, points, ascii, data_start: pos })
}

/// Decodes the ASCII body of a PCD file: one point a line, values in field order.
fn decode_pcd_ascii(path: &Path, header: &PcdHeader, bytes: &[u8]) -> Result<Vec<Point>> {
    let text = std::str::from_utf8(&bytes[header.data_start..])
        .map_err(|_| Error::format(path, "PCD ascii data is not text"))?;
    let values_per_point: usize = header.fields.iter().map(|f| f.count).sum();
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let mut points = Vec::with_capacity(header.points.min(text.len() / 2 + 1));
    for i in 0..header.points {
        let line = lines.next().ok_or_else(|| {
            Error::format(path, format!("PCD ascii data is truncated: {} points declared, {i} found", header.points))
        })?;
        let tokens: Vec<&str> = line.split_whitespace().collect();
        if tokens.len() != values_per_point {
            return Err(Error::format(
                path,
                format!("PCD point {i} has {} values; expected {values_per_point}", tokens.len()),
            ));
        }
        let mut p = Point::default();
        let mut tokens = tokens.into_iter();
        for field in &header.fields {
            for token in tokens.by_ref().take(field.count) {
                let Some(target) = Target::from_name(&field.name) else { continue };
                let value = field.scalar.parse(token).ok_or_else(|| {
                    Error::format(path, format!("PCD point {i}: `{}` value `{token}` is not a number", field.name))
                })?;
                assign(&mut p, target, value).map_err(|m| Error::format(path, format!("PCD point {i}: {m}")))?;
            }
        }
        points.push(p);
    }
    Ok(points)
}

/// Decodes a PCD file with `DATA binary` or `DATA ascii`. Fields are matched by name in header
/// order; unknown fields (any COUNT) are skipped. `binary_compressed` is not supported.
pub fn decode_pcd(path: &Path, bytes: &[u8]) -> Result<Vec<Point>> {
    let header = parse_pcd_header(path, bytes)?;
    if header.ascii {
        return decode_pcd_ascii(path, &header, bytes);
    }
    let mut columns = Vec::with_capacity(header.fields.len());
    let mut stride = 0usize;
    for f in &header.fields {
        columns.push(Column { offset: stride, scalar: f.scalar, target: Target::from_name(&f.name) });
        stride = f
            .count
            .checked_mul(f.scalar.size())
            .and_then(|b| b.checked_add(stride))
            .ok_or_else(|| Error::format(path, format!("PCD field `{}` is too large", f.name)))?;
    }
    check_length(path, "PCD", bytes.len(), header.data_start, header.points, stride)?;
    decode_records(path, bytes, header.data_start, header.points, stride, &columns, false)
}

// ---------------------------------------------------------------------------------------------
// KITTI
// ---------------------------------------------------------------------------------------------

/// Decodes a KITTI velodyne `.bin` (little-endian f32 `x y z intensity`); ring, time and return
/// are 0.
pub fn decode_kitti(path: &Path, bytes: &[u8]) -> Result<Vec<Point>> {
    if !bytes.len().is_multiple_of(KITTI_BYTES) {
        return Err(Error::format(
            path,
            format!("KITTI point cloud has {} bytes, not a multiple of {KITTI_BYTES} (4 × f32 a point)", bytes.len()),
        ));
    }
    let f = |b: &[u8], i: usize| f32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
    Ok(bytes
        .chunks_exact(KITTI_BYTES)
        .map(|b| Point { x: f(b, 0), y: f(b, 1), z: f(b, 2), intensity: f(b, 3), ..Point::default() })
        .collect())
}

/// Decodes a SemanticKITTI `.label` file (one little-endian u32 per point): each point's
/// (class, instance).
pub fn decode_labels(path: &Path, bytes: &[u8]) -> Result<Vec<(u16, u16)>> {
    if !bytes.len().is_multiple_of(4) {
        let why = format!("SemanticKITTI labels have {} bytes, not a multiple of 4 (one u32 a point)", bytes.len());
        return Err(Error::format(path, why));
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|b| crate::scene::class::unpack(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::pointcloud::write::tests::{extremes, PLY_HEADER};
    use crate::output::pointcloud::write::{encode_kitti, encode_pcd, encode_ply};

    /// Every member as bits, so NaN payloads and -0.0 compare exactly.
    fn bits(p: &Point) -> [u32; 13] {
        let [vx, vy, vz] = p.velocity.map(f32::to_bits);
        let f = |v: f32| v.to_bits();
        let (x, y, z, i, t, rv) = (f(p.x), f(p.y), f(p.z), f(p.intensity), f(p.time), f(p.radial_velocity));
        [x, y, z, i, p.ring.into(), t, p.ret.into(), p.label.into(), p.instance.into(), vx, vy, vz, rv]
    }

    fn all_bits(points: &[Point]) -> Vec<[u32; 13]> {
        points.iter().map(bits).collect()
    }

    fn path() -> &'static Path {
        Path::new("scan_000001.bin")
    }

    #[test]
    fn ply_round_trip_is_bit_exact() {
        let points = extremes();
        let back = decode_ply(path(), &encode_ply(&points)).unwrap();
        assert_eq!(all_bits(&back), all_bits(&points));
    }

    #[test]
    fn pcd_round_trip_is_bit_exact() {
        let points = extremes();
        let back = decode_pcd(path(), &encode_pcd(&points)).unwrap();
        assert_eq!(all_bits(&back), all_bits(&points));
    }

    #[test]
    fn kitti_round_trip_keeps_xyz_intensity_bit_exact() {
        let points = extremes();
        let back = decode_kitti(path(), &encode_kitti(&points)).unwrap();
        let expected: Vec<Point> = points
            .iter()
            .map(|p| Point { x: p.x, y: p.y, z: p.z, intensity: p.intensity, ..Point::default() })
            .collect();
        assert_eq!(all_bits(&back), all_bits(&expected));
    }

    #[test]
    fn empty_clouds_are_valid_files() {
        let ply = encode_ply(&[]);
        assert!(std::str::from_utf8(&ply).unwrap().contains("element vertex 0\n"));
        assert_eq!(ply.len(), PLY_HEADER.len()); // header only: "vertex 4" became "vertex 0"
        assert!(decode_ply(path(), &ply).unwrap().is_empty());
        let pcd = encode_pcd(&[]);
        let text = std::str::from_utf8(&pcd).unwrap();
        assert!(text.contains("WIDTH 0\n") && text.ends_with("POINTS 0\nDATA binary\n"), "{text}");
        assert!(decode_pcd(path(), &pcd).unwrap().is_empty());
        assert!(encode_kitti(&[]).is_empty());
        assert!(decode_kitti(path(), &[]).unwrap().is_empty());
    }

    fn err(r: Result<Vec<Point>>) -> String {
        let e = r.unwrap_err().to_string();
        assert!(e.contains("scan_000001.bin"), "error does not name the file: {e}");
        e
    }

    #[test]
    fn truncated_data_is_an_error() {
        let ply = encode_ply(&extremes());
        let e = err(decode_ply(path(), &ply[..ply.len() - 1]));
        assert!(e.contains("truncated"), "{e}");
        let pcd = encode_pcd(&extremes());
        let e = err(decode_pcd(path(), &pcd[..pcd.len() - 1]));
        assert!(e.contains("truncated"), "{e}");
        // A header cut short.
        let e = err(decode_ply(path(), &ply[..20]));
        assert!(e.contains("truncated"), "{e}");
        let e = err(decode_pcd(path(), &pcd[..30]));
        assert!(e.contains("DATA"), "{e}");
    }

    #[test]
    fn bad_magic_and_unsupported_headers_are_errors() {
        let e = err(decode_ply(path(), b"PLY\nformat binary_little_endian 1.0\nend_header\n"));
        assert!(e.contains("not a PLY file"), "{e}");
        let e = err(decode_ply(path(), b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nend_header\n"));
        assert!(e.contains("ASCII"), "{e}");
        let e = err(decode_ply(
            path(),
            b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty half x\nend_header\n\0\0",
        ));
        assert!(e.contains("line 4") && e.contains("`half`"), "{e}");
        let e = err(decode_ply(path(), b"ply\nformat binary_little_endian 1.0\nelement face 0\nend_header\n"));
        assert!(e.contains("vertex"), "{e}");
        let e = err(decode_pcd(path(), &[0x89, b'P', b'N', b'G', b'\n', 0xff, 0xfe, b'\n']));
        assert!(e.contains("not a PCD header") || e.contains("not text"), "{e}");
        let compressed = String::from_utf8(encode_pcd(&[])).unwrap().replace("DATA binary", "DATA binary_compressed");
        let e = err(decode_pcd(path(), compressed.as_bytes()));
        assert!(e.contains("binary_compressed"), "{e}");
        let no_x = "FIELDS y z\nSIZE 4 4\nTYPE F F\nPOINTS 0\nDATA ascii\n";
        let e = err(decode_pcd(path(), no_x.as_bytes()));
        assert!(e.contains("`x`"), "{e}");
    }

    #[test]
    fn elements_before_vertex_are_bounds_checked() {
        let huge = format!("ply\nformat binary_little_endian 1.0\nelement junk {}\nelement vertex 0\n", usize::MAX);
        let header = huge + "property float x\nproperty float y\nproperty float z\nend_header\n";
        assert!(decode_ply(path(), header.as_bytes()).unwrap().is_empty());
        let big = header.replace("element junk", "element junk 5\nproperty int a\nelement unused");
        let e = err(decode_ply(path(), big.as_bytes()));
        assert!(e.contains("truncated in element `junk`"), "{e}");
    }

    #[test]
    fn kitti_size_must_be_a_multiple_of_16() {
        let e = err(decode_kitti(path(), &[0u8; 17]));
        assert!(e.contains("17 bytes") && e.contains("multiple of 16"), "{e}");
    }

    #[test]
    fn hand_written_ascii_pcd_decodes() {
        // Field order differs from ours, `time` is missing (→ 0), `normal` (COUNT 3) and `_` are
        // skipped, `ring` is given as a float, `x` as a double.
        let text = "# .PCD v0.7 - written by hand\n\
                    VERSION .7\n\
                    FIELDS ring x y z normal _ intensity return\n\
                    SIZE 4 8 4 4 4 1 4 1\n\
                    TYPE F F F F F U F U\n\
                    COUNT 1 1 1 1 3 1 1 1\n\
                    WIDTH 3\n\
                    HEIGHT 1\n\
                    VIEWPOINT 0 0 0 1 0 0 0\n\
                    POINTS 3\n\
                    DATA ascii\n\
                    5 1.5 -2 0.25 0 0 1 0 12.5 0\n\
                    \n\
                    15 nan inf -inf 0.1 0.2 0.3 9 0 2\n\
                    0 -0 1e-3 3e38 1 1 1 1 -1 255\n";
        let points = decode_pcd(path(), text.as_bytes()).unwrap();
        let p = |x, y, z, intensity, ring, ret| Point { x, y, z, intensity, ring, time: 0.0, ret, ..Point::default() };
        let expected = [
            p(1.5, -2.0, 0.25, 12.5, 5, 0),
            p(f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, 15, 2),
            p(-0.0, 1e-3, 3e38, -1.0, 0, 255),
        ];
        assert_eq!(all_bits(&points), all_bits(&expected));

        let short = text.replace("POINTS 3", "POINTS 4").replace("WIDTH 3", "WIDTH 4");
        let e = err(decode_pcd(path(), short.as_bytes()));
        assert!(e.contains("truncated"), "{e}");
        let bad_ring = text.replace("\n5 1.5", "\n5.5 1.5");
        let e = err(decode_pcd(path(), bad_ring.as_bytes()));
        assert!(e.contains("point 0") && e.contains("ring"), "{e}");
    }

    #[test]
    fn binary_pcd_follows_the_header() {
        // Doubles for x y z, u8 intensity, an unknown i32 field, no ring/time/return/labels.
        let mut bytes =
            b"FIELDS tag x y z intensity\nSIZE 4 8 8 8 1\nTYPE I F F F U\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
                .to_vec();
        for (tag, x, y, z, i) in [(-1i32, 1.0f64, 2.0f64, -3.0f64, 200u8), (7, 0.5, 0.0, 1e10, 0)] {
            bytes.extend_from_slice(&tag.to_le_bytes());
            for v in [x, y, z] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            bytes.push(i);
        }
        let points = decode_pcd(path(), &bytes).unwrap();
        assert_eq!(
            points,
            [
                Point { x: 1.0, y: 2.0, z: -3.0, intensity: 200.0, ..Point::default() },
                Point { x: 0.5, y: 0.0, z: 1e10, intensity: 0.0, ..Point::default() },
            ]
        );
        let mismatch = String::from_utf8_lossy(&bytes).replace("WIDTH 2", "WIDTH 3");
        let e = err(decode_pcd(path(), mismatch.as_bytes()));
        assert!(e.contains("POINTS 2"), "{e}");
    }

    #[test]
    fn ply_follows_the_header() {
        // Big endian, a `face` element with a list before `vertex`, other types and order,
        // an unknown property, no `time`.
        let mut bytes = b"ply\r\nformat binary_big_endian 1.0\r\ncomment from another tool\r\n\
            element face 2\r\nproperty list uchar int vertex_indices\r\n\
            element vertex 2\r\nproperty uint ring\r\nproperty double x\r\nproperty double y\r\n\
            property double z\r\nproperty short extra\r\nproperty int return\r\nproperty uchar intensity\r\n\
            end_header\r\n"
            .to_vec();
        for face in [&[0i32, 1, 2][..], &[3, 4, 5, 6]] {
            bytes.push(face.len() as u8);
            for i in face {
                bytes.extend_from_slice(&i.to_be_bytes());
            }
        }
        for (ring, x, y, z, extra, ret, intensity) in
            [(3u32, 1.0f64, -1.0f64, 2.0f64, -5i16, 1i32, 9u8), (0, 0.0, 0.0, 0.0, 0, 0, 0)]
        {
            bytes.extend_from_slice(&ring.to_be_bytes());
            for v in [x, y, z] {
                bytes.extend_from_slice(&v.to_be_bytes());
            }
            bytes.extend_from_slice(&extra.to_be_bytes());
            bytes.extend_from_slice(&ret.to_be_bytes());
            bytes.push(intensity);
        }
        let points = decode_ply(path(), &bytes).unwrap();
        assert_eq!(
            points,
            [Point { x: 1.0, y: -1.0, z: 2.0, intensity: 9.0, ring: 3, ret: 1, ..Point::default() }, Point::default()]
        );
        // A `return` that does not fit a u8 is an error naming the point.
        let n = bytes.len();
        bytes[n - 5..n - 1].copy_from_slice(&300i32.to_be_bytes());
        let e = err(decode_ply(path(), &bytes));
        assert!(e.contains("point 1") && e.contains("300"), "{e}");
    }
}
