//! `fnt._fnt`: the extension module under the `fnt` Python package. It is a thin layer
//! over the library's facade ([`fnt::api`]): rules and models as Python objects, the
//! geometry as NumPy arrays, everything else as JSON text that `fnt/__init__.py` turns
//! into typed Python objects. Every failure raises `fnt.FntError` with the miette report
//! and the diagnostics; the GIL is released while rules load and models build.

use fnt::api::{self, BuildRequest, Failure, Origin, ReadOptions, Rules};
use fnt::eval::{Budget, Value};
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyString};
use std::path::PathBuf;
use std::sync::Arc;

/// `fnt.FntError(report, diagnostics)`, made from the package so that it is the class
/// users catch.
fn fnt_error(py: Python<'_>, report: String, diagnostics: String) -> PyErr {
    let made = py.import("fnt").and_then(|m| m.getattr("FntError")).and_then(|cls| cls.call1((report, diagnostics)));
    match made {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

fn failure(py: Python<'_>, f: &Failure) -> PyErr {
    let diags: Vec<serde_json::Value> = f.diagnostics.iter().map(|d| api::diagnostic_json(d, &f.sources)).collect();
    fnt_error(py, api::report(f), serde_json::Value::Array(diags).to_string())
}

fn diagnostics_json(diags: &[fnt::diag::Diagnostic], sources: &fnt::span::SourceMap) -> String {
    serde_json::Value::Array(diags.iter().map(|d| api::diagnostic_json(d, sources)).collect()).to_string()
}

/// Compiled rules (`fnt.Rules` wraps this).
#[pyclass(frozen, module = "fnt._fnt", name = "Rules")]
struct PyRules {
    rules: Arc<Rules>,
}

/// A built model (`fnt.Model` wraps this).
#[pyclass(frozen, module = "fnt._fnt", name = "Model")]
struct PyModel {
    model: Arc<api::Model>,
}

#[pyfunction]
#[pyo3(signature = (path, root, allow, max_read_bytes))]
fn load(
    py: Python<'_>,
    path: PathBuf,
    root: Option<PathBuf>,
    allow: Vec<PathBuf>,
    max_read_bytes: u64,
) -> PyResult<PyRules> {
    let read = ReadOptions { root, allow, max_bytes: max_read_bytes };
    let r = py.detach(|| Rules::load(&path, read));
    r.map(|rules| PyRules { rules: Arc::new(rules) }).map_err(|f| failure(py, &f))
}

#[pyfunction]
fn loads(py: Python<'_>, source: &str, name: &str, base_dir: PathBuf) -> PyResult<PyRules> {
    let r = py.detach(|| Rules::from_str(name, source, &base_dir));
    r.map(|rules| PyRules { rules: Arc::new(rules) }).map_err(|f| failure(py, &f))
}

/// Raises `fnt.FntError` for a problem the package finds in its arguments (a negative
/// seed, say), reported as the library reports its own: `code` names a row of the table
/// of codes.
#[pyfunction]
fn raise_error(py: Python<'_>, code: &str, message: &str) -> PyResult<()> {
    let code = fnt::lang::codes::Code::from_name(code).unwrap_or(fnt::lang::codes::Code::BadValue);
    Err(failure(py, &Failure::global(fnt::diag::Diagnostic::global(code, message))))
}

/// A Python value for `set`: a bool, a number (int or float) or a str.
fn attr_value(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(v.extract::<bool>()?));
    }
    if v.is_instance_of::<PyInt>() || v.is_instance_of::<PyFloat>() {
        // An int too large for a float is out of any range: the facade says so.
        return Ok(Value::Num(v.extract::<f64>().unwrap_or(f64::INFINITY)));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::Str(Arc::from(v.extract::<String>()?.as_str())));
    }
    let ty = v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    Err(PyTypeError::new_err(format!("set[{name:?}]: expected a bool, int, float or str, got {ty}")))
}

#[pymethods]
impl PyRules {
    fn params_json(&self) -> String {
        let params: Vec<serde_json::Value> = self
            .rules
            .params()
            .into_iter()
            .map(|p| {
                serde_json::json!({
                    "name": p.name, "type": p.type_name, "default": p.default, "range": p.range,
                    "choices": p.choices, "description": p.description, "group": p.group,
                    "order": p.order, "hidden": p.hidden,
                })
            })
            .collect();
        serde_json::Value::Array(params).to_string()
    }

    fn presets_json(&self) -> String {
        let presets: Vec<serde_json::Value> = self
            .rules
            .presets()
            .into_iter()
            .map(|p| serde_json::json!({"name": p.name, "set": serde_json::Map::from_iter(p.set)}))
            .collect();
        serde_json::Value::Array(presets).to_string()
    }

    fn check_json(&self) -> String {
        diagnostics_json(&self.rules.check(), self.rules.sources())
    }

    #[pyo3(signature = (filter=None))]
    fn test_json(&self, py: Python<'_>, filter: Option<&str>) -> String {
        let results = py.detach(|| self.rules.run_tests(filter));
        let sources = self.rules.sources();
        let out: Vec<serde_json::Value> = results
            .iter()
            .map(|t| {
                let failures: Vec<serde_json::Value> =
                    t.failures.iter().map(|d| api::diagnostic_json(d, sources)).collect();
                let report: String = t
                    .failures
                    .iter()
                    .map(|d| fnt::diag::render(d, sources, fnt::diag::Style::Plain))
                    .collect();
                serde_json::json!({"name": t.name, "passed": t.failures.is_empty(), "failures": failures, "report": report})
            })
            .collect();
        serde_json::Value::Array(out).to_string()
    }

    /// The arguments to load these rules again: `("file", path, root, allow, max_bytes)`
    /// or `("text", name, text, base_dir)`.
    fn origin<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = match self.rules.origin() {
            Origin::File { path, read } => {
                ("file", path.clone(), read.root.clone(), read.allow.clone(), read.max_bytes).into_pyobject(py)?
            }
            Origin::Text { name, text, base_dir } => {
                ("text", name.clone(), text.clone(), base_dir.clone()).into_pyobject(py)?
            }
        };
        Ok(t.into_any())
    }

    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (preset, set, seed, threads, max_depth, max_shapes, max_steps, max_memory, max_vertices))]
    fn build(
        &self,
        py: Python<'_>,
        preset: Option<String>,
        set: Vec<(String, Bound<'_, PyAny>)>,
        seed: u64,
        threads: usize,
        max_depth: u32,
        max_shapes: usize,
        max_steps: u64,
        max_memory: usize,
        max_vertices: usize,
    ) -> PyResult<PyModel> {
        let set = set.iter().map(|(k, v)| Ok((k.clone(), attr_value(k, v)?))).collect::<PyResult<Vec<_>>>()?;
        let req = BuildRequest {
            preset,
            set,
            seed,
            threads,
            budget: Budget { max_depth, max_shapes, max_steps, max_memory },
            max_vertices,
            ..BuildRequest::default()
        };
        let rules = self.rules.clone();
        // Checked with the GIL held (cheap), so a bad value raises before any work.
        rules.resolve(&req).map_err(|f| failure(py, &f))?;
        let built = py.detach(move || rules.build(&req));
        built.map(|m| PyModel { model: Arc::new(m) }).map_err(|f| failure(py, &f))
    }
}

/// An array of `rows × cols` values of `T`.
fn array<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = v.len().checked_div(cols).unwrap_or(0);
    Ok(v.into_pyarray(py).reshape([rows, cols])?.into_any())
}

fn flat3(v: &[glam::Vec3]) -> Vec<f32> {
    v.iter().flat_map(|p| p.to_array()).collect()
}

#[pymethods]
impl PyModel {
    fn glb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let model = self.model.clone();
        let bytes = py.detach(move || model.glb_bytes()).map_err(|f| failure(py, &f))?;
        Ok(PyBytes::new(py, &bytes))
    }

    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<String> {
        let model = self.model.clone();
        let ws = py.detach(move || model.save(&path)).map_err(|f| failure(py, &f))?;
        Ok(serde_json::json!({
            "nodes": ws.nodes, "meshes": ws.meshes, "triangles": ws.triangles,
            "unique_triangles": ws.unique_triangles, "bytes": ws.bytes,
        })
        .to_string())
    }

    fn stats_json(&self) -> String {
        let s = self.model.stats();
        serde_json::json!({
            "shapes": s.shapes, "terminals": s.terminals, "unique_meshes": s.unique_meshes,
            "triangles": s.triangles, "vertices": s.vertices, "scene_nodes": s.scene_nodes,
            "materials": s.materials,
        })
        .to_string()
    }

    fn tree_json(&self, py: Python<'_>) -> String {
        let model = self.model.clone();
        py.detach(move || model.tree_json().to_string())
    }

    fn warnings_json(&self) -> String {
        diagnostics_json(self.model.warnings(), self.model.rules().sources())
    }

    fn printed(&self) -> Vec<String> {
        self.model.printed().to_vec()
    }

    fn materials_json(&self) -> String {
        let mats: Vec<serde_json::Value> = self
            .model
            .materials()
            .iter()
            .map(|m| {
                serde_json::json!({
                    "name": m.name, "base_color": m.base_color, "metallic": m.metallic,
                    "roughness": m.roughness, "emissive": m.emissive,
                    "texture": m.texture.map(|(k, v)| format!("{}{v}", k.name())),
                    "image": m.image.is_some(),
                })
            })
            .collect();
        serde_json::Value::Array(mats).to_string()
    }

    fn parts_json(&self) -> String {
        let parts: Vec<serde_json::Value> = self
            .model
            .parts()
            .into_iter()
            .map(|p| serde_json::json!({"name": p.name, "source": p.source, "labelled": p.labelled}))
            .collect();
        serde_json::Value::Array(parts).to_string()
    }

    /// One dict per distinct (mesh, material): positions, normals, uvs, indices, material,
    /// transforms (instances × 4 × 4, row-major), parts (one per instance).
    fn meshes<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let mut out = Vec::new();
        for g in self.model.meshes() {
            let d = PyDict::new(py);
            d.set_item("positions", array(py, flat3(&g.mesh.positions), 3)?)?;
            d.set_item("normals", array(py, flat3(&g.mesh.normals), 3)?)?;
            d.set_item("uvs", array(py, g.mesh.uvs.iter().flat_map(|u| u.to_array()).collect(), 2)?)?;
            d.set_item("indices", array(py, g.mesh.indices.clone(), 3)?)?;
            d.set_item("material", g.material)?;
            let tf: Vec<f32> = g.transforms.iter().flat_map(|m| m.transpose().to_cols_array()).collect();
            let k = g.transforms.len();
            d.set_item("transforms", tf.into_pyarray(py).reshape([k, 4, 4])?)?;
            d.set_item("parts", g.parts.into_pyarray(py))?;
            out.push(d);
        }
        Ok(out)
    }

    /// Every triangle in world space: positions, normals, uvs, indices, part_ids (per
    /// vertex) and material_ids (per triangle).
    fn merged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let model = self.model.clone();
        let m = py.detach(move || model.merged());
        let d = PyDict::new(py);
        d.set_item("positions", array(py, m.positions, 3)?)?;
        d.set_item("normals", array(py, m.normals, 3)?)?;
        d.set_item("uvs", array(py, m.uvs, 2)?)?;
        d.set_item("indices", array(py, m.indices, 3)?)?;
        d.set_item("part_ids", m.part_ids.into_pyarray(py))?;
        d.set_item("material_ids", m.material_ids.into_pyarray(py))?;
        Ok(d)
    }
}

/// The extension module.
#[pymodule]
fn _fnt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRules>()?;
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(loads, m)?)?;
    m.add_function(wrap_pyfunction!(raise_error, m)?)?;
    m.add("DEFAULT_MAX_READ_BYTES", fnt::fs::DEFAULT_MAX_READ_BYTES)?;
    m.add("MAX_THREADS", api::MAX_THREADS)?;
    // The command line's defaults, so that `Rules.build()` is `fnt build`.
    let (b, req) = (Budget::default(), BuildRequest::default());
    m.add("DEFAULT_MAX_DEPTH", b.max_depth)?;
    m.add("DEFAULT_MAX_SHAPES", b.max_shapes)?;
    m.add("DEFAULT_MAX_STEPS", b.max_steps)?;
    m.add("DEFAULT_MAX_MEMORY", b.max_memory)?;
    m.add("DEFAULT_MAX_VERTICES", req.max_vertices)?;
    Ok(())
}
