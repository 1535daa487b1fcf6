//! `rangesim._rangesim`: the simulator as a Python module (pyo3). A [`Scene`] loads and checks a
//! scene file and builds its rig once; `render(i)` captures frame `i` into numpy arrays with the
//! GIL released, the same products the CLI writes as files. [`cast`] is the ray-cast core on
//! arrays; [`match_run`] and [`icp`] are scan matching. `rangesim/__init__.py` is the Python face (dtype conversion, docs).

use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

use glam::{DQuat, DVec3};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rangesim::accel::Accel;
use rangesim::cast::{Backend, Caster, Layout, Query};
use rangesim::config::RunConfig;
use rangesim::engine::Engine;
use rangesim::error::Error;
use rangesim::gpu::Gpu;
use rangesim::layout::GpuRay;
use rangesim::output::pointcloud::{self, Point};
use rangesim::pose::{Pose, Trajectory, Twist};
use rangesim::product::table::Values;
use rangesim::product::{CloudFormat, Product, Table};
use rangesim::render::{self, RenderOptions};
use rangesim::rig::{FrameAt, Rig, RigFrame};
use rangesim::scene::motion::Motion;

/// A rangesim error as the Python exception of its kind, carrying the CLI's message.
fn py_err(e: Error) -> PyErr {
    let msg = e.to_string();
    match &e {
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        Error::Io { .. } => PyOSError::new_err(msg),
        Error::Format { .. } | Error::Config { .. } | Error::EmptyScene(_) | Error::Argument(_) => {
            PyValueError::new_err(msg)
        }
        _ => PyRuntimeError::new_err(msg),
    }
}

fn backend(name: &str) -> PyResult<Backend> {
    match name {
        "auto" => Ok(Backend::Auto),
        "cpu" => Ok(Backend::Cpu),
        "gpu" => Ok(Backend::Gpu),
        _ => Err(PyValueError::new_err(format!("backend {name:?}: expected \"auto\", \"cpu\" or \"gpu\""))),
    }
}

/// The process's device, opened once: `None` when there is no adapter (or only a software one).
static DEVICE: OnceLock<Result<Gpu, String>> = OnceLock::new();

/// The device `backend` runs on, as `render` picks it: none for `cpu`; for `auto` a real GPU
/// only; `gpu` fails without an adapter.
fn device(backend: Backend) -> PyResult<Option<&'static Gpu>> {
    if backend == Backend::Cpu {
        return Ok(None);
    }
    let gpu = DEVICE.get_or_init(|| Gpu::new().map_err(|e| e.to_string()));
    match (backend, gpu) {
        (Backend::Gpu, Ok(g)) => Ok(Some(g)),
        (Backend::Gpu, Err(e)) => Err(PyRuntimeError::new_err(e.clone())),
        (_, Ok(g)) if !g.is_software() => Ok(Some(g)),
        _ => Ok(None),
    }
}

/// JSON → Python objects (through the `json` module: the parameters are small).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

fn f32_array<'py>(py: Python<'py>, data: Vec<f32>, shape: Vec<usize>) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, data).reshape(shape)?.into_any())
}

/// Points as a numpy structured array with the PLY files' record.
fn points<'py>(py: Python<'py>, pts: &[Point]) -> PyResult<Bound<'py, PyAny>> {
    let np = py.import("numpy")?;
    let fields = py.eval(&std::ffi::CString::new(pointcloud::numpy_dtype())?, None, None)?;
    let dtype = np.call_method1("dtype", (fields,))?;
    let buf = pyo3::types::PyByteArray::new(py, &pointcloud::records(pts));
    np.call_method1("frombuffer", (buf, dtype))
}

/// A table as `{column: array}` named as the CSV's header: integers as int64, reals as float64
/// (empty fields NaN), words as numpy strings.
fn table_dict<'py>(py: Python<'py>, table: &Table) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let np = py.import("numpy")?;
    for c in &table.columns {
        match &c.values {
            Values::Int(v) => out.set_item(c.name, PyArray1::from_vec(py, v.clone()))?,
            Values::Fixed(_, v) => out.set_item(c.name, PyArray1::from_vec(py, v.clone()))?,
            Values::Text(v) => out.set_item(c.name, np.call_method1("array", (v.clone(),))?)?,
        }
    }
    Ok(out)
}

/// A table's columns as float64 arrays named by the header without its unit suffix
/// (`voltage_v` → `voltage`), the `index` column left out.
fn table_columns(table: &Table) -> Vec<(String, Vec<f64>)> {
    let name = |h: &str| ["_v", "_m", "_s"].iter().find_map(|u| h.strip_suffix(u)).unwrap_or(h).to_string();
    table.columns.iter().filter(|c| c.name != "index").map(|c| (name(c.name), c.values.to_f64())).collect()
}

/// A sensor's frame products as `{product: array}`: float images (EXR) as float32 H×W (or
/// H×W×C), 16-bit images as uint16 (`valid` as bool), points as a structured array, the sonar's
/// per-transducer JSON as Python objects, the light striper's tables (profile, segments, floor,
/// crossings) as `{column: array}`, an IR proximity
/// sensor's readings table as one float64 array per column. Previews (8-bit PNGs)
/// and the other encodings of the points (PCD, KITTI) are left out; where a float and a 16-bit
/// file share a name (`intensity`), the float one is kept.
fn products<'py>(py: Python<'py>, mut list: Vec<Product>) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    list.sort_by_key(|p| !matches!(p, Product::Exr { .. }));
    for p in list {
        match p {
            Product::Exr { kind, image } => {
                let (h, w, c) = (image.height as usize, image.width as usize, image.channels as usize);
                let shape = if c == 1 { vec![h, w] } else { vec![h, w, c] };
                out.set_item(kind, f32_array(py, image.data, shape)?)?;
            }
            Product::Png16 { kind, image } => {
                if out.contains(&kind)? {
                    continue;
                }
                let shape = [image.height as usize, image.width as usize];
                if kind == "valid" {
                    let v: Vec<bool> = image.data.iter().map(|&v| v != 0).collect();
                    out.set_item(kind, PyArray1::from_vec(py, v).reshape(shape)?)?;
                } else {
                    out.set_item(kind, PyArray1::from_vec(py, image.data).reshape(shape)?)?;
                }
            }
            Product::PngRgb { .. } => {}
            Product::Pgm { kind, image } => {
                let shape = [image.height as usize, image.width as usize];
                out.set_item(kind, PyArray1::from_vec(py, image.data).reshape(shape)?)?;
            }
            Product::Text { .. } => {}
            Product::Cloud { format: CloudFormat::Ply, points: pts } => out.set_item("points", points(py, &pts)?)?,
            Product::Cloud { .. } => {}
            Product::Json { kind, value } => out.set_item(kind, json_to_py(py, &value)?)?,
            Product::Table { kind, table }
                if ["profile", "segments", "floor", "crossings"].contains(&kind.as_str()) =>
            {
                out.set_item(kind, table_dict(py, &table)?)?
            }
            Product::Table { kind, table } if kind == "readings" => {
                for (name, column) in table_columns(&table) {
                    out.set_item(name, PyArray1::from_vec(py, column))?;
                }
            }
            Product::Table { .. } => {}
        }
    }
    Ok(out)
}

/// What `render` and `render_at` need besides the configuration: the rig, built once, and
/// the path `render_at` has made so far.
struct Inner {
    rig: Rig<'static>,
    /// `render_at`'s rig path: the poses given so far.
    drive: Trajectory,
    /// Frames `render_at` has captured since the path began.
    driven: u32,
    /// Whether the sensors' state is `render_at`'s (else `render`'s).
    driving: bool,
    /// Objects placed for the next call: (name, pose, twist).
    placements: Vec<(String, Pose, Twist)>,
    /// The live server `serve` started: each frame's bag messages go to it.
    live: Option<rangesim::serve::Live>,
}

impl Inner {
    /// Starts every sensor afresh and `render_at`'s path anew.
    fn restart(&mut self) {
        self.rig.reset();
        self.drive = Trajectory::default();
        self.driven = 0;
    }

    /// Hands the sensors' state to `render_at` (`driving`) or to `render`: a switch restarts.
    fn hand_to(&mut self, driving: bool) {
        if self.driving != driving {
            self.restart();
            self.driving = driving;
        }
    }

    /// Sends the frame's messages (taken out of it) to the live server, when one runs.
    fn publish(&self, frame: &mut RigFrame) -> Result<(), Error> {
        self.live.as_ref().map_or(Ok(()), |l| l.publish(std::mem::take(&mut frame.messages)))
    }

    /// Places the objects `set_object_pose` named, at their poses from time `t` on.
    fn place(&mut self, t: f64) -> Result<(), Error> {
        for (name, pose, twist) in std::mem::take(&mut self.placements) {
            let path = Trajectory { keyframes: vec![(t, pose)], then: twist };
            self.rig.set_object_motion(&name, Motion::Path(path))?;
        }
        Ok(())
    }
}

/// A scene file, loaded and validated, with its rig ready to render.
#[pyclass(module = "rangesim._rangesim")]
struct Scene {
    cfg: RunConfig,
    seed: u64,
    backend: Backend,
    engine: Engine<'static>,
    inner: Mutex<Inner>,
}

impl Scene {
    /// Builds the rig of the configuration `load` gives.
    fn build(
        py: Python<'_>,
        backend: &str,
        seed: Option<u64>,
        load: impl FnOnce() -> Result<RunConfig, Error> + Send,
    ) -> PyResult<Scene> {
        let backend = self::backend(backend)?;
        let gpu = device(backend)?;
        let engine = Engine::new(gpu);
        let (cfg, rig) = py
            .detach(|| {
                let cfg = load()?;
                cfg.check_sensors(false)?;
                let scene = render::load_scene(&cfg)?;
                let rig = Rig::placeable(engine, &cfg, scene, backend)?.without_previews();
                Ok((cfg, rig))
            })
            .map_err(py_err)?;
        let seed = seed.unwrap_or(cfg.seed);
        let inner =
            Inner { rig, drive: Trajectory::default(), driven: 0, driving: false, placements: Vec::new(), live: None };
        Ok(Scene { cfg, seed, backend, engine, inner: Mutex::new(inner) })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn check_frame(&self, i: i64) -> PyResult<u32> {
        if i < 0 || i >= self.cfg.frames as i64 {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "frame {i} is not in 0..{} (the scene's [run] frames)",
                self.cfg.frames
            )));
        }
        Ok(i as u32)
    }

    /// The rig indices of the sensors `names` (all for `None`); an unknown name is an error
    /// that lists the rig's.
    fn sensor_indices(&self, names: Option<Vec<String>>) -> PyResult<Option<Vec<usize>>> {
        let Some(names) = names else { return Ok(None) };
        let all: Vec<&str> = self.cfg.sensors.iter().map(|s| s.name.as_str()).collect();
        names
            .iter()
            .map(|n| {
                all.iter().position(|a| a == n).ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "sensors: no sensor {n:?} in the rig; its sensors: {}",
                        all.join(", ")
                    ))
                })
            })
            .collect::<PyResult<Vec<_>>>()
            .map(Some)
    }

    /// A captured frame as `{sensor: {product: array}}` (the sensors `only` names, or all),
    /// with `objects` where the scene has any.
    fn frame_dict<'py>(
        &self,
        py: Python<'py>,
        frame: RigFrame,
        only: Option<&[usize]>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut by_sensor: Vec<Vec<Product>> = self.cfg.sensors.iter().map(|_| Vec::new()).collect();
        for (k, p) in frame.products {
            by_sensor[k].push(p);
        }
        let out = PyDict::new(py);
        for (k, (spec, list)) in self.cfg.sensors.iter().zip(by_sensor).enumerate() {
            if only.is_none_or(|o| o.contains(&k)) {
                out.set_item(&spec.name, products(py, list)?)?;
            }
        }
        // With [[object]] entries: the frame's objects (objects/<frame>.json) as a dict.
        if let Some(objects) = &frame.objects {
            out.set_item("objects", json_to_py(py, objects)?)?;
        }
        Ok(out)
    }

    fn render_frame<'py>(&self, py: Python<'py>, i: u32) -> PyResult<Bound<'py, PyDict>> {
        let frame = py
            .detach(|| {
                let mut inner = self.lock();
                inner.hand_to(false);
                inner.place(self.cfg.frame_time(i))?;
                inner.rig.warm_up(&self.cfg, i, self.seed)?;
                let live = inner.live.is_some();
                let mut frame = inner.rig.capture(&self.cfg, i, self.seed, live)?;
                inner.publish(&mut frame)?;
                Ok(frame)
            })
            .map_err(py_err)?;
        self.frame_dict(py, frame, None)
    }
}

/// A float64 vector of `n` numbers from any array-like, or a ValueError naming `what`.
fn numbers(py: Python<'_>, obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let a = py.import("numpy")?.call_method1("asarray", (obj, "float64"));
    let v: Option<Vec<f64>> = a.ok().and_then(|a| a.call_method0("ravel").ok()).and_then(|a| a.extract().ok());
    match v {
        Some(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(PyValueError::new_err(format!("{what}: expected {n} finite numbers"))),
    }
}

/// A rotation from an x y z w quaternion: within 1e-12 of unit length it is taken as it is
/// (so that the poses `Scene.poses` gives come back bit for bit), within 1 % normalised.
fn quaternion(q: &[f64], what: &str) -> PyResult<DQuat> {
    let q = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
    match (q.length() - 1.0).abs() {
        e if e <= 1e-12 => Ok(q),
        e if e <= 0.01 => Ok(q.normalize()),
        _ => Err(PyValueError::new_err(format!(
            "{what}: the quaternion (x y z w) has length {:.4}; expected a unit quaternion",
            q.length()
        ))),
    }
}

/// A pose from a 4 × 4 homogeneous matrix, a 7-vector `tx ty tz qx qy qz qw` (a row of
/// `Scene.poses`) or a pair (translation, quaternion x y z w).
fn pose_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Pose> {
    let expected = "expected a 4 × 4 matrix, tx ty tz qx qy qz qw, or (translation, quaternion x y z w)";
    if obj.is_instance_of::<pyo3::types::PyTuple>() || obj.is_instance_of::<PyList>() {
        if obj.len()? == 2 {
            let t = numbers(py, &obj.get_item(0)?, 3, &format!("{what}: the translation"))?;
            let q = numbers(py, &obj.get_item(1)?, 4, &format!("{what}: the quaternion"))?;
            return Ok(Pose { translation: DVec3::from_slice(&t), rotation: quaternion(&q, what)? });
        }
    }
    let a = py
        .import("numpy")?
        .call_method1("asarray", (obj, "float64"))
        .map_err(|_| PyValueError::new_err(format!("{what}: {expected}")))?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    match shape.as_slice() {
        [7] => {
            let v = numbers(py, &a, 7, what)?;
            Ok(Pose { translation: DVec3::from_slice(&v[..3]), rotation: quaternion(&v[3..], what)? })
        }
        [4, 4] => {
            let m = numbers(py, &a, 16, what)?;
            let row = |r: usize| DVec3::new(m[4 * r], m[4 * r + 1], m[4 * r + 2]);
            let r = glam::DMat3::from_cols(row(0), row(1), row(2)).transpose();
            let bottom = [m[12], m[13], m[14], m[15]];
            let orthonormal =
                (r.transpose() * r - glam::DMat3::IDENTITY).to_cols_array().iter().all(|e| e.abs() < 1e-6);
            if bottom != [0.0, 0.0, 0.0, 1.0] || !orthonormal || r.determinant() <= 0.0 {
                return Err(PyValueError::new_err(format!(
                    "{what}: the 4 × 4 matrix must be a rigid transform (a rotation, a translation, bottom row 0 0 0 1)"
                )));
            }
            Ok(Pose { translation: DVec3::new(m[3], m[7], m[11]), rotation: DQuat::from_mat3(&r).normalize() })
        }
        _ => Err(PyValueError::new_err(format!("{what}: {expected}; got shape {shape:?}"))),
    }
}

/// A twist from (linear m/s, angular rad/s), both world-frame 3-vectors, or a 6-vector.
fn twist_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Twist> {
    let pair = (obj.is_instance_of::<pyo3::types::PyTuple>() || obj.is_instance_of::<PyList>()) && obj.len()? == 2;
    let v = if pair {
        let mut v = numbers(py, &obj.get_item(0)?, 3, &format!("{what}: the linear velocity"))?;
        v.extend(numbers(py, &obj.get_item(1)?, 3, &format!("{what}: the angular velocity"))?);
        v
    } else {
        numbers(py, obj, 6, &format!("{what} (vx vy vz wx wy wz, or (linear, angular))"))?
    };
    Ok(Twist { linear: DVec3::from_slice(&v[..3]), angular: DVec3::from_slice(&v[3..]) })
}

#[pymethods]
impl Scene {
    #[new]
    #[pyo3(signature = (path, backend = "auto", seed = None))]
    fn new(py: Python<'_>, path: PathBuf, backend: &str, seed: Option<u64>) -> PyResult<Scene> {
        Scene::build(py, backend, seed, || rangesim::config::load(&path))
    }

    /// A scene from TOML text in the scene file's schema; relative paths resolve against
    /// `base` (default: the working directory).
    #[staticmethod]
    #[pyo3(signature = (text, base = None, backend = "auto", seed = None))]
    fn from_toml(
        py: Python<'_>,
        text: &str,
        base: Option<PathBuf>,
        backend: &str,
        seed: Option<u64>,
    ) -> PyResult<Scene> {
        let base = base.unwrap_or_else(|| PathBuf::from("."));
        Scene::build(py, backend, seed, || rangesim::config::from_str(text, std::path::Path::new("<string>"), &base))
    }

    /// A scene from a dict in the scene file's schema (tables as dicts, arrays of tables as
    /// lists of dicts; numpy values and paths are taken as numbers, lists and strings);
    /// relative paths resolve against `base` (default: the working directory).
    #[staticmethod]
    #[pyo3(signature = (d, base = None, backend = "auto", seed = None))]
    fn from_dict(
        py: Python<'_>,
        d: &Bound<'_, PyDict>,
        base: Option<PathBuf>,
        backend: &str,
        seed: Option<u64>,
    ) -> PyResult<Scene> {
        let base = base.unwrap_or_else(|| PathBuf::from("."));
        let origin = std::path::Path::new("<dict>");
        let plain = py.eval(c"lambda o: o.tolist() if hasattr(o, 'tolist') else str(o)", None, None)?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("default", plain)?;
        let json: String = py.import("json")?.call_method("dumps", (d,), Some(&kwargs))?.extract()?;
        let value: serde_json::Value =
            serde_json::from_str(&json).map_err(|e| PyValueError::new_err(format!("<dict>: {e}")))?;
        Scene::build(py, backend, seed, || rangesim::config::from_json(&value, origin, &base))
    }

    /// The scene's name (its output folder).
    #[getter]
    fn name(&self) -> String {
        self.cfg.name.clone()
    }

    /// Frames in the run (`[run] frames`).
    #[getter]
    fn frames(&self) -> u32 {
        self.cfg.frames
    }

    /// Frames per second (`[trajectory] rate_hz`): `render_at` steps 1 / rate_hz s by default.
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.cfg.rate_hz
    }

    /// The run's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// Where the passes run: "cpu" (native) or "gpu" (WGSL), and the cast backend.
    #[getter]
    fn backend(&self) -> (String, String) {
        let rig = self.lock();
        (self.engine.name().to_string(), rig.rig.caster.backend_name().to_string())
    }

    /// Each sensor as the manifest lists it: name, kind, mount, parameters, derived values and
    /// files.
    #[getter]
    fn sensors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for s in &self.cfg.sensors {
            list.append(json_to_py(py, &render::sensor_json(s))?)?;
        }
        Ok(list)
    }

    /// Frame times, s (N).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, (0..self.cfg.frames).map(|i| self.cfg.frame_time(i)).collect())
    }

    /// Rig poses per frame, N × 7: tx ty tz qx qy qz qw (TUM order, as poses.txt without t).
    #[getter]
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut data = Vec::with_capacity(self.cfg.frames as usize * 7);
        for i in 0..self.cfg.frames {
            let p = self.cfg.trajectory.pose_at(self.cfg.frame_time(i));
            data.extend([p.translation.x, p.translation.y, p.translation.z]);
            data.extend(p.quat_xyzw());
        }
        Ok(PyArray1::from_vec(py, data).reshape([self.cfg.frames as usize, 7])?.into_any())
    }

    /// Rig twists per frame, N × 6: vx vy vz wx wy wz (world frame, m/s and rad/s), as the
    /// ground-truth odometry gives them.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut data = Vec::with_capacity(self.cfg.frames as usize * 6);
        for i in 0..self.cfg.frames {
            let w = self.cfg.trajectory.twist_at(self.cfg.frame_time(i));
            data.extend(w.linear.to_array());
            data.extend(w.angular.to_array());
        }
        Ok(PyArray1::from_vec(py, data).reshape([self.cfg.frames as usize, 6])?.into_any())
    }

    /// Captures frame `i`: `{sensor: {product: array}}`.
    fn render<'py>(&self, py: Python<'py>, i: i64) -> PyResult<Bound<'py, PyDict>> {
        let i = self.check_frame(i)?;
        self.render_frame(py, i)
    }

    /// Captures the next frame of a path the caller builds: the rig at `pose` at `time`.
    #[pyo3(signature = (pose, time = None, sensors = None, velocity = None))]
    fn render_at<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        time: Option<f64>,
        sensors: Option<Vec<String>>,
        velocity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let pose = pose_arg(py, pose, "pose")?;
        let then = velocity.map(|v| twist_arg(py, v, "velocity")).transpose()?;
        let only = self.sensor_indices(sensors)?;
        let frame = py.detach(|| {
            let mut inner = self.lock();
            inner.hand_to(true);
            let t = match (time, inner.drive.keyframes.last()) {
                (Some(t), _) => t,
                (None, Some(&(last, _))) => last + 1.0 / self.cfg.rate_hz,
                (None, None) => self.cfg.frame_time(0),
            };
            let (kept, then_before) = (inner.drive.keyframes.len(), inner.drive.then);
            inner.drive.step(t, pose, then).map_err(|m| Error::Argument(format!("render_at: {m}")))?;
            let result = inner.place(t).and_then(|()| {
                let Inner { rig, drive, driven, live, .. } = &mut *inner;
                let at = FrameAt { index: *driven, time_s: t, trajectory: drive };
                rig.capture_at(&self.cfg, &at, self.seed, live.is_some(), only.as_deref())
            });
            let result = result.and_then(|mut frame| inner.publish(&mut frame).map(|()| frame));
            match result {
                Ok(frame) => {
                    inner.driven += 1;
                    Ok(frame)
                }
                Err(e) => {
                    inner.drive.keyframes.truncate(kept);
                    inner.drive.then = then_before;
                    Err(e)
                }
            }
        });
        self.frame_dict(py, frame.map_err(py_err)?, only.as_deref())
    }

    /// Places object `name` at `pose` for the next call, moving on at `velocity` (default:
    /// at rest there).
    #[pyo3(signature = (name, pose, velocity = None))]
    fn set_object_pose(
        &self,
        py: Python<'_>,
        name: &str,
        pose: &Bound<'_, PyAny>,
        velocity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let pose = pose_arg(py, pose, "pose")?;
        let twist = velocity.map(|v| twist_arg(py, v, "velocity")).transpose()?.unwrap_or(Twist::ZERO);
        let mut inner = self.lock();
        inner.rig.object(name).map_err(py_err)?;
        inner.placements.retain(|(n, _, _)| n != name);
        inner.placements.push((name.to_string(), pose, twist));
        Ok(())
    }

    /// Streams every frame `render` and `render_at` capture from now on over the Foxglove
    /// WebSocket protocol on `host`:`port` (0: a free one), as `rangesim serve` does; returns
    /// the port. The rig's `/tf_static` goes out at once.
    #[pyo3(signature = (host = "127.0.0.1", port = rangesim::serve::DEFAULT_PORT))]
    fn serve(&self, py: Python<'_>, host: &str, port: u16) -> PyResult<u16> {
        self.cfg.check_sensors(true).map_err(py_err)?;
        let name = format!("rangesim {}", self.cfg.name);
        let live = py.detach(|| rangesim::serve::Live::start(host, port, &name)).map_err(py_err)?;
        live.publish(vec![rangesim::rig::tf_static(&self.cfg, self.cfg.frame_time(0))]).map_err(py_err)?;
        let port = live.port();
        self.lock().live = Some(live);
        Ok(port)
    }

    /// Stops the server `serve` started (its clients are disconnected).
    fn stop_serving(&self, py: Python<'_>) {
        let live = self.lock().live.take();
        py.detach(|| drop(live));
    }

    /// Starts `render_at`'s path anew: its next call is frame 0, every sensor afresh.
    fn reset(&self) {
        self.lock().restart();
    }

    /// Casts rays against the scene as last placed: origins and unit directions float32 N × 3
    /// (world frame). Returns distances (float32, +inf for a miss) and the instance ids hit
    /// (uint16, 0 for a miss).
    #[pyo3(signature = (origins, directions, query = "closest"))]
    fn cast<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'py, f32>,
        directions: PyReadonlyArray2<'py, f32>,
        query: &str,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<u16>>)> {
        let query = self::query(query)?;
        let rays = rays(&origins, &directions)?;
        let gpu = self.engine.gpu();
        let (t, instance) = py
            .detach(|| {
                let inner = self.lock();
                let mut hits = Vec::new();
                inner.rig.caster.cast_host_into(gpu, &rays, query, Layout::Linear, &mut hits)?;
                let instance =
                    hits.iter().map(|h| if h.t.is_finite() { inner.rig.instance_of(h.prim) } else { 0 }).collect();
                Ok::<_, Error>((hits.iter().map(|h| h.t).collect(), instance))
            })
            .map_err(py_err)?;
        Ok((PyArray1::from_vec(py, t), PyArray1::from_vec(py, instance)))
    }

    /// Renders every frame to files as `rangesim render` does: `out_dir/<scene>/`.
    #[pyo3(signature = (out_dir, bag = false, frames = None))]
    fn write(&self, py: Python<'_>, out_dir: PathBuf, bag: bool, frames: Option<u32>) -> PyResult<PathBuf> {
        let opts = RenderOptions { frames, seed: Some(self.seed), bag, ..RenderOptions::new(out_dir, self.backend) };
        let s = py.detach(|| render::render_on(self.engine, &self.cfg, &opts)).map_err(py_err)?;
        Ok(s.dir)
    }

    fn __len__(&self) -> usize {
        self.cfg.frames as usize
    }

    fn __iter__(slf: Py<Scene>) -> Frames {
        Frames { scene: slf, next: 0 }
    }

    fn __repr__(&self) -> String {
        format!("Scene({:?}, frames={}, sensors={})", self.cfg.path, self.cfg.frames, self.cfg.sensors.len())
    }
}

/// `for i, frame in scene`.
#[pyclass(module = "rangesim._rangesim")]
struct Frames {
    scene: Py<Scene>,
    next: u32,
}

#[pymethods]
impl Frames {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&mut self, py: Python<'py>) -> PyResult<Option<(u32, Bound<'py, PyDict>)>> {
        let scene = self.scene.bind(py).borrow();
        if self.next >= scene.cfg.frames {
            return Ok(None);
        }
        let i = self.next;
        self.next += 1;
        Ok(Some((i, scene.render_frame(py, i)?)))
    }
}

fn query(name: &str) -> PyResult<Query> {
    match name {
        "closest" => Ok(Query::Closest),
        "any" => Ok(Query::Any),
        _ => Err(PyValueError::new_err(format!("query {name:?}: expected \"closest\" or \"any\""))),
    }
}

/// Rays from float32 N × 3 origins and unit directions.
fn rays(origins: &PyReadonlyArray2<'_, f32>, directions: &PyReadonlyArray2<'_, f32>) -> PyResult<Vec<GpuRay>> {
    let (o, d) = (origins.as_array(), directions.as_array());
    for (name, shape) in [("origins", o.shape()), ("directions", d.shape())] {
        if shape[1] != 3 {
            return Err(PyValueError::new_err(format!("{name} must be N × 3, got {shape:?}")));
        }
    }
    if o.shape()[0] != d.shape()[0] {
        return Err(PyValueError::new_err(format!(
            "origins ({}) and directions ({}) must have one row per ray",
            o.shape()[0],
            d.shape()[0]
        )));
    }
    Ok(o.outer_iter()
        .zip(d.outer_iter())
        .map(|(o, d)| GpuRay::new([o[0], o[1], o[2]], [d[0], d[1], d[2]], 0.0, f32::INFINITY))
        .collect())
}

/// Casts rays against a triangle mesh: float32 vertices (V × 3), uint32 faces (F × 3), float32
/// origins and unit directions (N × 3). Returns distances (float32, +inf for a miss) and triangle
/// indices (int64, −1 for a miss).
#[pyfunction]
#[pyo3(signature = (vertices, faces, origins, directions, query = "closest", backend = "auto"))]
fn cast<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    origins: PyReadonlyArray2<'py, f32>,
    directions: PyReadonlyArray2<'py, f32>,
    query: &str,
    backend: &str,
) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<i64>>)> {
    let query = self::query(query)?;
    let backend = self::backend(backend)?;
    let (v, f) = (vertices.as_array(), faces.as_array());
    for (name, shape) in [("vertices", v.shape()), ("faces", f.shape())] {
        if shape[1] != 3 {
            return Err(PyValueError::new_err(format!("{name} must be N × 3, got {shape:?}")));
        }
    }
    let rays = rays(&origins, &directions)?;
    if f.shape()[0] == 0 {
        return Err(PyValueError::new_err("faces: the mesh has no triangles"));
    }
    let n = v.shape()[0];
    let vert = |i: u32| glam::Vec3::new(v[[i as usize, 0]], v[[i as usize, 1]], v[[i as usize, 2]]);
    let mut triangles = Vec::with_capacity(f.shape()[0]);
    for (k, row) in f.outer_iter().enumerate() {
        if let Some(&bad) = row.iter().find(|&&i| i as usize >= n) {
            return Err(PyValueError::new_err(format!("faces[{k}] names vertex {bad}, but there are {n} vertices")));
        }
        triangles.push([vert(row[0]), vert(row[1]), vert(row[2])]);
    }
    let gpu = device(backend)?;
    let hits = py
        .detach(|| {
            let accel = std::sync::Arc::new(Accel::build_triangles(&triangles)?);
            let zeros = vec![0u32; triangles.len()];
            let caster = Caster::with_materials(gpu, accel, &zeros, &zeros, backend)?;
            let mut hits = Vec::new();
            caster.cast_host_into(gpu, &rays, query, Layout::Linear, &mut hits)?;
            Ok::<_, Error>(hits)
        })
        .map_err(py_err)?;
    let t = hits.iter().map(|h| h.t).collect();
    let prim = hits.iter().map(|h| if h.t.is_finite() { h.prim as i64 } else { -1 }).collect();
    Ok((PyArray1::from_vec(py, t), PyArray1::from_vec(py, prim)))
}

/// A trajectory as float64 N × 8 rows `t x y z qx qy qz qw` (TUM's columns).
fn tum_array<'py>(py: Python<'py>, t: &rangesim::matching::trajectory::Trajectory) -> PyResult<Bound<'py, PyAny>> {
    let mut data = Vec::with_capacity(t.poses.len() * 8);
    for (s, p) in t.stamps.iter().zip(&t.poses) {
        let (_, q, x) = p.to_scale_rotation_translation();
        data.extend_from_slice(&[*s, x.x, x.y, x.z, q.x, q.y, q.z, q.w]);
    }
    Ok(PyArray1::from_vec(py, data).reshape(vec![t.poses.len(), 8])?.into_any())
}

fn metric(name: &str) -> PyResult<rangesim::matching::icp::Metric> {
    use rangesim::matching::icp::Metric;
    match name {
        "point_to_plane" => Ok(Metric::PointToPlane),
        "point_to_point" => Ok(Metric::PointToPoint),
        _ => Err(PyValueError::new_err(format!("metric {name:?}: expected \"point_to_plane\" or \"point_to_point\""))),
    }
}

/// Matches a finished run's lidar scans by ICP as `rangesim match` does, and writes
/// `run_dir/match/`. Returns a dict: `metrics` (metrics.json), `truth`, `icp` and `odometry`
/// (None without one) as float64 N × 8 TUM rows, and `fitness` (float64 per frame).
#[pyfunction]
#[pyo3(name = "match_run", signature = (run_dir, lidar, odometry = None, mode = "scan_to_map", metric = "point_to_plane", voxel = None, backend = "auto", scene = None))]
#[allow(clippy::too_many_arguments)]
fn match_run<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    lidar: String,
    odometry: Option<String>,
    mode: &str,
    metric: &str,
    voxel: Option<f64>,
    backend: &str,
    scene: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    use rangesim::matching::{track::Mode, MatchOptions};
    let mode = match mode {
        "scan_to_map" => Mode::ScanToMap,
        "scan_to_scan" => Mode::ScanToScan,
        _ => return Err(PyValueError::new_err(format!("mode {mode:?}: expected \"scan_to_map\" or \"scan_to_scan\""))),
    };
    let opts = MatchOptions {
        lidar,
        odometry,
        mode,
        metric: self::metric(metric)?,
        voxel_m: voxel,
        scene,
        ..Default::default()
    };
    let gpu = device(self::backend(backend)?)?;
    let r = py.detach(|| rangesim::matching::match_run(Engine::new(gpu), &run_dir, &opts)).map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("metrics", json_to_py(py, &r.metrics)?)?;
    d.set_item("truth", tum_array(py, &r.truth)?)?;
    d.set_item("icp", tum_array(py, &r.icp)?)?;
    d.set_item("odometry", r.odometry.as_ref().map(|o| tum_array(py, o)).transpose()?)?;
    d.set_item("fitness", PyArray1::from_vec(py, r.steps.iter().map(|s| s.fitness).collect()))?;
    Ok(d)
}

/// Registers float64 N × 3 `source` points onto `target` by ICP from the 4 × 4 `init`.
/// Returns a dict: `transformation` (4 × 4), `fitness`, `inlier_rmse`, `iterations`; a match
/// that fails raises RuntimeError with the reason.
#[pyfunction]
#[pyo3(signature = (source, target, init, max_correspondence, metric = "point_to_point", planar = false, max_iterations = 30, normal_radius = 0.5, normal_max_nn = 30))]
#[allow(clippy::too_many_arguments)]
fn icp<'py>(
    py: Python<'py>,
    source: PyReadonlyArray2<'py, f64>,
    target: PyReadonlyArray2<'py, f64>,
    init: PyReadonlyArray2<'py, f64>,
    max_correspondence: f64,
    metric: &str,
    planar: bool,
    max_iterations: u32,
    normal_radius: f64,
    normal_max_nn: usize,
) -> PyResult<Bound<'py, PyDict>> {
    use rangesim::matching::icp::{self as m, IcpParams};
    let cloud = |name: &str, a: &PyReadonlyArray2<'py, f64>| -> PyResult<Vec<glam::DVec3>> {
        let a = a.as_array();
        if a.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!("{name} must be N × 3, got {:?}", a.shape())));
        }
        Ok(a.outer_iter().map(|r| glam::DVec3::new(r[0], r[1], r[2])).collect())
    };
    let (src, tgt) = (cloud("source", &source)?, cloud("target", &target)?);
    let i = init.as_array();
    if i.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!("init must be 4 × 4, got {:?}", i.shape())));
    }
    let col = |c: usize| glam::DVec3::new(i[[0, c]], i[[1, c]], i[[2, c]]);
    let init = glam::DAffine3::from_cols(col(0), col(1), col(2), col(3));
    let params = IcpParams {
        metric: self::metric(metric)?,
        planar,
        max_correspondence_m: max_correspondence,
        max_iterations,
        normal_radius_m: normal_radius,
        normal_max_nn,
        ..IcpParams::default()
    };
    let result = py.detach(|| {
        params.check()?;
        let t = m::Target::new(&tgt, &params)?;
        Ok::<_, Error>(m::align(&t, &src, init, &params))
    });
    let r = result.map_err(py_err)?.map_err(|f| PyRuntimeError::new_err(f.to_string()))?;
    let mut rows = Vec::with_capacity(16);
    let cols = [r.pose.matrix3.x_axis, r.pose.matrix3.y_axis, r.pose.matrix3.z_axis, r.pose.translation];
    for row in 0..3 {
        rows.extend(cols.iter().map(|c| c[row]));
    }
    rows.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let d = PyDict::new(py);
    d.set_item("transformation", PyArray1::from_vec(py, rows).reshape(vec![4, 4])?)?;
    d.set_item("fitness", r.fitness)?;
    d.set_item("inlier_rmse", r.inlier_rmse)?;
    d.set_item("iterations", r.iterations)?;
    Ok(d)
}

#[pymodule]
fn _rangesim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<Frames>()?;
    m.add_function(wrap_pyfunction!(cast, m)?)?;
    m.add_function(wrap_pyfunction!(match_run, m)?)?;
    m.add_function(wrap_pyfunction!(icp, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
