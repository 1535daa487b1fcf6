//! The ROS 2 messages a bag holds, as serde structs in field order (CDR is positional), and their
//! `.msg` definitions (ROS 2 Humble, comments left out) for the bag's `ros2msg` schemas.

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A message type: its ROS name and its own `.msg` text, with the types that text uses.
#[derive(Debug)]
pub struct MsgType {
    /// `pkg/msg/Name`.
    pub name: &'static str,
    /// The `.msg` definition, fields and constants.
    pub text: &'static str,
    /// Types the definition refers to.
    pub uses: &'static [&'static MsgType],
}

impl MsgType {
    /// The complete definition as rosbag2 stores it: this type's text, then each type it uses,
    /// directly or not, after a line of 80 `=` and a `MSG: pkg/Name` line.
    pub fn full_text(&self) -> String {
        let mut seen: Vec<&MsgType> = Vec::new();
        fn visit(t: &'static MsgType, seen: &mut Vec<&'static MsgType>) {
            for u in t.uses {
                if !seen.iter().any(|s| s.name == u.name) {
                    seen.push(u);
                    visit(u, seen);
                }
            }
        }
        let mut out = self.text.to_string();
        for u in self.uses {
            if !seen.iter().any(|s| s.name == u.name) {
                seen.push(u);
                visit(u, &mut seen);
            }
        }
        for t in seen {
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&t.name.replace("/msg/", "/"));
            out.push('\n');
            out.push_str(t.text);
        }
        out
    }
}

/// A message struct with its type.
pub trait RosMsg: Serialize + for<'de> Deserialize<'de> {
    /// Its type.
    const TYPE: &'static MsgType;
}

macro_rules! msg_type {
    ($id:ident, $name:literal, [$($use:ident),*], $text:literal) => {
        #[doc = concat!("`", $name, "`.")]
        pub static $id: MsgType = MsgType { name: $name, text: $text, uses: &[$(&$use),*] };
    };
}

msg_type!(TIME, "builtin_interfaces/msg/Time", [], "int32 sec\nuint32 nanosec\n");
msg_type!(HEADER, "std_msgs/msg/Header", [TIME], "builtin_interfaces/Time stamp\nstring frame_id\n");
msg_type!(VECTOR3, "geometry_msgs/msg/Vector3", [], "float64 x\nfloat64 y\nfloat64 z\n");
msg_type!(QUATERNION, "geometry_msgs/msg/Quaternion", [], "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n");
msg_type!(POINT, "geometry_msgs/msg/Point", [], "float64 x\nfloat64 y\nfloat64 z\n");
msg_type!(
    TRANSFORM,
    "geometry_msgs/msg/Transform",
    [VECTOR3, QUATERNION],
    "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
);
msg_type!(
    TRANSFORM_STAMPED,
    "geometry_msgs/msg/TransformStamped",
    [HEADER, TRANSFORM],
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
);
msg_type!(TF_MESSAGE, "tf2_msgs/msg/TFMessage", [TRANSFORM_STAMPED], "geometry_msgs/TransformStamped[] transforms\n");
msg_type!(
    POSE,
    "geometry_msgs/msg/Pose",
    [POINT, QUATERNION],
    "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
);
msg_type!(
    POSE_WITH_COVARIANCE,
    "geometry_msgs/msg/PoseWithCovariance",
    [POSE],
    "geometry_msgs/Pose pose\nfloat64[36] covariance\n"
);
msg_type!(TWIST, "geometry_msgs/msg/Twist", [VECTOR3], "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n");
msg_type!(
    TWIST_WITH_COVARIANCE,
    "geometry_msgs/msg/TwistWithCovariance",
    [TWIST],
    "geometry_msgs/Twist twist\nfloat64[36] covariance\n"
);
msg_type!(
    ODOMETRY,
    "nav_msgs/msg/Odometry",
    [HEADER, POSE_WITH_COVARIANCE, TWIST_WITH_COVARIANCE],
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
     geometry_msgs/TwistWithCovariance twist\n"
);
msg_type!(
    IMAGE,
    "sensor_msgs/msg/Image",
    [HEADER],
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\n\
     uint8[] data\n"
);
msg_type!(
    REGION_OF_INTEREST,
    "sensor_msgs/msg/RegionOfInterest",
    [],
    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
);
msg_type!(
    CAMERA_INFO,
    "sensor_msgs/msg/CameraInfo",
    [HEADER, REGION_OF_INTEREST],
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\n\
     float64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n"
);
msg_type!(
    POINT_FIELD,
    "sensor_msgs/msg/PointField",
    [],
    "uint8 INT8 = 1\nuint8 UINT8 = 2\nuint8 INT16 = 3\nuint8 UINT16 = 4\nuint8 INT32 = 5\nuint8 UINT32 = 6\n\
     uint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n"
);
msg_type!(
    POINT_CLOUD2,
    "sensor_msgs/msg/PointCloud2",
    [HEADER, POINT_FIELD],
    "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\n\
     uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n"
);
msg_type!(
    LASER_SCAN,
    "sensor_msgs/msg/LaserScan",
    [HEADER],
    "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n\
     float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\n\
     float32[] intensities\n"
);
msg_type!(
    RANGE,
    "sensor_msgs/msg/Range",
    [HEADER],
    "uint8 ULTRASOUND = 0\nuint8 INFRARED = 1\nstd_msgs/Header header\nuint8 radiation_type\n\
     float32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\n"
);

msg_type!(
    MAP_META_DATA,
    "nav_msgs/msg/MapMetaData",
    [TIME, POSE],
    "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n\
     geometry_msgs/Pose origin\n"
);
msg_type!(
    OCCUPANCY_GRID,
    "nav_msgs/msg/OccupancyGrid",
    [HEADER, MAP_META_DATA],
    "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n"
);

msg_type!(DURATION, "builtin_interfaces/msg/Duration", [], "int32 sec\nuint32 nanosec\n");
msg_type!(COLOR_RGBA, "std_msgs/msg/ColorRGBA", [], "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n");
msg_type!(
    COMPRESSED_IMAGE,
    "sensor_msgs/msg/CompressedImage",
    [HEADER],
    "std_msgs/Header header\nstring format\nuint8[] data\n"
);
msg_type!(UV_COORDINATE, "visualization_msgs/msg/UVCoordinate", [], "float32 u\nfloat32 v\n");
msg_type!(MESH_FILE, "visualization_msgs/msg/MeshFile", [], "string filename\nuint8[] data\n");
msg_type!(
    MARKER,
    "visualization_msgs/msg/Marker",
    [HEADER, POSE, VECTOR3, COLOR_RGBA, DURATION, POINT, COMPRESSED_IMAGE, UV_COORDINATE, MESH_FILE],
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\n\
     int32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n\
     int32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
     std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n\
     geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\n\
     bool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n\
     sensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\nstring text\n\
     string mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n"
);
msg_type!(MARKER_ARRAY, "visualization_msgs/msg/MarkerArray", [MARKER], "visualization_msgs/Marker[] markers\n");

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the Unix epoch.
    pub fn nanos(&self) -> u64 {
        self.sec as u64 * 1_000_000_000 + self.nanosec as u64
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3` (also `Point`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Transform` (also `Pose`: position, orientation).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Transform {
    /// Translation (Pose: position).
    pub translation: Vector3,
    /// Rotation (Pose: orientation).
    pub rotation: Quaternion,
}

impl From<&crate::pose::Pose> for Transform {
    fn from(p: &crate::pose::Pose) -> Transform {
        let (t, q) = (p.translation, p.rotation);
        Transform {
            translation: Vector3 { x: t.x, y: t.y, z: t.z },
            rotation: Quaternion { x: q.x, y: q.y, z: q.z, w: q.w },
        }
    }
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Child in parent coordinates.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// A fixed-size `float64[N]` beyond serde's 32-element arrays.
#[derive(Debug, Clone, Copy)]
pub struct Covariance(pub [f64; 36]);

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Covariance, D::Error> {
        struct Doubles;
        impl<'de> Visitor<'de> for Doubles {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 doubles")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> std::result::Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, v) in c.iter_mut().enumerate() {
                    *v = a.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, Doubles)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Transform,
    /// Row-major 6 × 6 covariance (x, y, z, rotation about x, y, z).
    pub covariance: Covariance,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
    /// Row-major 6 × 6 covariance.
    pub covariance: Covariance,
}

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and the pose's frame.
    pub header: Header,
    /// The body frame the twist is in.
    pub child_frame_id: String,
    /// Pose of the body.
    pub pose: PoseWithCovariance,
    /// Velocity of the body in `child_frame_id`.
    pub twist: TwistWithCovariance,
}

/// `nav_msgs/msg/MapMetaData`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MapMetaData {
    /// When the map was made.
    pub map_load_time: Time,
    /// Cell side, m.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// The pose of cell (0, 0)'s corner in the header's frame.
    pub origin: Transform,
}

/// `nav_msgs/msg/OccupancyGrid`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// Stamp and the map's frame.
    pub header: Header,
    /// Its placement.
    pub info: MapMetaData,
    /// Cells row by row from (0, 0): P(occupied) in per cent, −1 unknown.
    pub data: Vec<i8>,
}

/// `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Image {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `32FC1`, `16UC1`, `mono16`.
    pub encoding: String,
    /// 0: little-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels, row 0 first.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Left column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows (0: the whole image).
    pub height: u32,
    /// Columns (0: the whole image).
    pub width: u32,
    /// Whether the region is rectified.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`.
    pub distortion_model: String,
    /// k1, k2, p1, p2, k3.
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3 × 3.
    pub k: [f64; 9],
    /// Rectification, row-major 3 × 3.
    pub r: [f64; 9],
    /// Projection, row-major 3 × 4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `sensor_msgs/msg/PointField`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointField {
    /// Field name.
    pub name: String,
    /// Byte offset in the point.
    pub offset: u32,
    /// Type code (7 = FLOAT32, 4 = UINT16, 2 = UINT8).
    pub datatype: u8,
    /// Elements.
    pub count: u32,
}

/// `PointField` type code of a float32.
pub const FLOAT32: u8 = 7;
/// `PointField` type code of a uint16.
pub const UINT16: u8 = 4;
/// `PointField` type code of a uint8.
pub const UINT8: u8 = 2;

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PointCloud2 {
    /// Stamp and frame.
    pub header: Header,
    /// Rows (1: unordered).
    pub height: u32,
    /// Points per row.
    pub width: u32,
    /// Layout of a point.
    pub fields: Vec<PointField>,
    /// false: little-endian.
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row.
    pub row_step: u32,
    /// The points.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    /// No invalid points.
    pub is_dense: bool,
}

/// `sensor_msgs/msg/LaserScan`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LaserScan {
    /// Stamp (first beam) and frame.
    pub header: Header,
    /// First beam's angle, rad, counter-clockwise from x.
    pub angle_min: f32,
    /// Last beam's angle, rad.
    pub angle_max: f32,
    /// Step, rad.
    pub angle_increment: f32,
    /// Time between beams, s.
    pub time_increment: f32,
    /// Time between scans, s.
    pub scan_time: f32,
    /// Least reported range, m.
    pub range_min: f32,
    /// Greatest reported range, m.
    pub range_max: f32,
    /// Ranges, m (REP 117: +inf nothing in range, -inf too near, NaN invalid).
    pub ranges: Vec<f32>,
    /// Intensities.
    pub intensities: Vec<f32>,
}

/// `sensor_msgs/msg/Range`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Range {
    /// Stamp and the transducer's frame (x = axis).
    pub header: Header,
    /// 0 ultrasound, 1 infrared.
    pub radiation_type: u8,
    /// Full width of the main lobe, rad.
    pub field_of_view: f32,
    /// Least reported range, m.
    pub min_range: f32,
    /// Greatest reported range, m.
    pub max_range: f32,
    /// The reading, m (REP 117: +inf no echo).
    pub range: f32,
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    /// Red, 0..1.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

/// `sensor_msgs/msg/CompressedImage` (a marker's texture: empty here).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and frame.
    pub header: Header,
    /// `jpeg`, `png`…
    pub format: String,
    /// The encoded image.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct UvCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile` (an embedded mesh: empty here).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MeshFile {
    /// Its name.
    pub filename: String,
    /// Its bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker` (ROS 2 Humble's fields).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and frame of the pose.
    pub header: Header,
    /// Namespace.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// [`MARKER_CUBE`], [`MARKER_TEXT`]…
    pub kind: i32,
    /// [`MARKER_ADD`] or [`MARKER_DELETE_ALL`].
    pub action: i32,
    /// Pose (Transform's layout: position, orientation).
    pub pose: Transform,
    /// Size, m (text: the height in z).
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRgba,
    /// How long it stays (0: until replaced).
    pub lifetime: Time,
    /// Whether it follows its frame.
    pub frame_locked: bool,
    /// Points (line and list types).
    pub points: Vec<Vector3>,
    /// Per-point colours.
    pub colors: Vec<ColorRgba>,
    /// Texture URI.
    pub texture_resource: String,
    /// Embedded texture.
    pub texture: CompressedImage,
    /// Texture coordinates.
    pub uv_coordinates: Vec<UvCoordinate>,
    /// Text (text markers).
    pub text: String,
    /// Mesh URI.
    pub mesh_resource: String,
    /// Embedded mesh.
    pub mesh_file: MeshFile,
    /// Whether a mesh keeps its own materials.
    pub mesh_use_embedded_materials: bool,
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}

/// `Marker.type` of a box.
pub const MARKER_CUBE: i32 = 1;
/// `Marker.type` of a label facing the viewer.
pub const MARKER_TEXT: i32 = 9;
/// `Marker.action`: add or replace.
pub const MARKER_ADD: i32 = 0;
/// `Marker.action`: remove every marker of the namespace first.
pub const MARKER_DELETE_ALL: i32 = 3;

/// `Range.radiation_type` of a sonar.
pub const ULTRASOUND: u8 = 0;
/// `Range.radiation_type` of an infrared range sensor.
pub const INFRARED: u8 = 1;

macro_rules! ros_msg {
    ($($t:ty => $id:ident),*) => { $(impl RosMsg for $t { const TYPE: &'static MsgType = &$id; })* };
}
ros_msg!(
    TfMessage => TF_MESSAGE, Odometry => ODOMETRY, Image => IMAGE, CameraInfo => CAMERA_INFO,
    PointCloud2 => POINT_CLOUD2, LaserScan => LASER_SCAN, Range => RANGE, MarkerArray => MARKER_ARRAY,
    OccupancyGrid => OCCUPANCY_GRID
);

#[cfg(test)]
mod tests {
    use super::*;

    /// Encodes with the crate the bag uses.
    fn cdr<T: Serialize>(v: &T) -> Vec<u8> {
        cdr::serialize::<_, _, cdr::CdrLe>(v, cdr::Infinite).unwrap()
    }

    #[test]
    fn header_bytes_by_hand() {
        let h = Header { stamp: Time { sec: 3, nanosec: 500 }, frame_id: "ab".into() };
        // Encapsulation CDR_LE, then int32 sec, uint32 nanosec, uint32 length (with the NUL), "ab\0".
        assert_eq!(cdr(&h), [0, 1, 0, 0, 3, 0, 0, 0, 0xf4, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]);
    }

    #[test]
    fn doubles_align_to_eight_after_the_encapsulation_header() {
        let h = Header { stamp: Time { sec: 0, nanosec: 0 }, frame_id: "a".into() };
        let t = TransformStamped {
            header: h,
            child_frame_id: String::new(),
            transform: Transform {
                translation: Vector3 { x: 1.0, y: 0.0, z: 0.0 },
                rotation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
            },
        };
        let b = cdr(&t);
        // Body: 8 (stamp) + 4 + 2 ("a\0") = 14, child "" = 4 + 1 → 19, padded to 24 for x.
        assert_eq!(&b[4 + 24..4 + 32], &1.0f64.to_le_bytes());
        assert_eq!(b.len(), 4 + 24 + 7 * 8);
    }

    #[test]
    fn covariance_is_36_doubles_without_a_length() {
        let mut c = [0.0; 36];
        c[35] = 2.0;
        let b = cdr(&Covariance(c));
        assert_eq!(b.len(), 4 + 36 * 8);
        assert_eq!(&b[4 + 35 * 8..], &2.0f64.to_le_bytes());
        assert_eq!(cdr::deserialize::<Covariance>(&b).unwrap().0, c);
    }

    #[test]
    fn image_round_trip() {
        let m = Image {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "cam_optical".into() },
            height: 1,
            width: 3,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 6,
            data: vec![1, 2, 3, 4, 5, 6],
        };
        let back: Image = cdr::deserialize(&cdr(&m)).unwrap();
        assert_eq!((back.header.frame_id.as_str(), back.width, back.step), ("cam_optical", 3, 6));
        assert_eq!((back.encoding.as_str(), back.data), ("16UC1", vec![1, 2, 3, 4, 5, 6]));
    }

    #[test]
    fn full_text_appends_each_dependency_once() {
        let t = ODOMETRY.full_text();
        assert!(t.starts_with("std_msgs/Header header\n"), "{t}");
        for name in ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Quaternion"] {
            let sep = format!("{}\nMSG: {name}\n", "=".repeat(80));
            assert_eq!(t.matches(&sep).count(), 1, "{name} in\n{t}");
        }
        assert!(!t.contains("MSG: nav_msgs/Odometry"));
    }
}
