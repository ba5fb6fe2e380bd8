//! The library's one path through the pipeline, for every program that drives it (the
//! Python package first): load with a read policy → check → resolve the attr values →
//! derive → mesh → export. [`Rules`] is a checked, compiled rule file; [`Rules::build`]
//! makes a [`Model`], which writes the same `.glb` bytes as `fnt build` for the same
//! input, and hands its meshes, tree and statistics over as data.
//!
//! Every step returns a [`Failure`] (diagnostics with the sources they point into) rather
//! than printing; [`report`] renders one as the command line does, without colour.

use crate::diag::{self, Diagnostic, Style};
use crate::driver::{self, Compiled};
use crate::eval::{self, Budget, DeriveOptions, Overrides, Params, ShapeTree, Value};
use crate::export::{self, ExportOptions, WriteStats};
use crate::geom::Mesh;
use crate::lang::codes::Code;
use crate::mesher::{self, MeshOptions, MeshStats};
use crate::scene::{MaterialDef, Scene};
use glam::Mat4;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use crate::driver::Failure;
pub use crate::fs::ReadOptions;

/// Where a [`Rules`] came from: enough to load it again (in another process, say).
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// A rule file read under a read policy.
    File {
        /// The rule file.
        path: PathBuf,
        /// What it, its imports and its assets may read.
        read: ReadOptions,
    },
    /// Rule text; imports and assets resolve relative to `base_dir`.
    Text {
        /// The name diagnostics give the text.
        name: String,
        /// The rule text.
        text: String,
        /// The folder imports and assets are read from (and confined to).
        base_dir: PathBuf,
    },
}

/// A checked, compiled rule file. Cheap to clone and safe to share between threads.
#[derive(Clone)]
pub struct Rules {
    compiled: Arc<Compiled>,
    origin: Origin,
}

/// One attr of the parameter panel (what `fnt params --json` lists).
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// The attr's name.
    pub name: String,
    /// `number`, `boolean` or `string`; `None` when the default cannot be computed.
    pub type_name: Option<String>,
    /// The default value (JSON), `null` when it cannot be computed.
    pub default: serde_json::Value,
    /// `@Range(lo, hi)`.
    pub range: Option<(f64, f64)>,
    /// `@Enum(…)` values (JSON).
    pub choices: Option<Vec<serde_json::Value>>,
    /// `@Description`.
    pub description: Option<String>,
    /// `@Group`, `None` for the general section.
    pub group: Option<String>,
    /// `@Order`.
    pub order: Option<f64>,
    /// `@Hidden`: not shown in panels, still settable.
    pub hidden: bool,
}

/// A preset block: its name and the values it sets (JSON; an expression as its text).
#[derive(Debug, Clone, PartialEq)]
pub struct Preset {
    /// The preset's name.
    pub name: String,
    /// Attr name and value, in the block's order.
    pub set: Vec<(String, serde_json::Value)>,
}

/// The outcome of one `test` block.
#[derive(Debug, Clone)]
pub struct TestOutcome {
    /// The test's name.
    pub name: String,
    /// A diagnostic per failed expect; empty when the test passed.
    pub failures: Vec<Diagnostic>,
}

/// What to build: a preset, attr values, the seed, the threads and the limits. The
/// default is what `fnt build FILE` does.
#[derive(Debug, Clone)]
pub struct BuildRequest {
    /// Start from this preset.
    pub preset: Option<String>,
    /// Typed attr values (checked against the attr's type, `@Range` and `@Enum`).
    pub set: Vec<(String, Value)>,
    /// Attr values as text, as `--set name=value` gives them.
    pub set_text: Vec<(String, String)>,
    /// The random seed.
    pub seed: u64,
    /// Threads deriving, meshing and writing (0: one per core); the output is the same for any.
    pub threads: usize,
    /// The derivation's limits.
    pub budget: Budget,
    /// Most vertices the model may have.
    pub max_vertices: usize,
    /// How the model is written (textures, instancing, merging).
    pub export: ExportOptions,
}

impl Default for BuildRequest {
    fn default() -> BuildRequest {
        BuildRequest {
            preset: None,
            set: Vec::new(),
            set_text: Vec::new(),
            seed: 0,
            threads: 0,
            budget: Budget::default(),
            max_vertices: MeshOptions::default().max_vertices,
            export: ExportOptions::default(),
        }
    }
}

/// The most threads a build may ask for (as `--threads`).
pub const MAX_THREADS: usize = 256;

/// A built model: the scene, the shape tree it came from and what the build said.
pub struct Model {
    rules: Rules,
    scene: Scene,
    stats: MeshStats,
    tree: ShapeTree,
    warnings: Vec<Diagnostic>,
    export: ExportOptions,
}

/// Counts of a built model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelStats {
    /// Nodes of the shape tree.
    pub shapes: usize,
    /// Terminal shapes that became geometry.
    pub terminals: usize,
    /// Distinct meshes.
    pub unique_meshes: usize,
    /// Triangles, counting every instance.
    pub triangles: usize,
    /// Vertices, counting every instance.
    pub vertices: usize,
    /// Nodes of the scene.
    pub scene_nodes: usize,
    /// Distinct materials.
    pub materials: usize,
}

/// A node of the scene that draws something: its name (label or rule) and the
/// `file:line` of the rule that made it. [`MeshGroup::parts`] and [`Merged::part_ids`]
/// index the model's list of them ([`Model::parts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The shape's label, or its rule's name.
    pub name: String,
    /// `file:line` of the rule that made the shape.
    pub source: Option<String>,
    /// The shape was labelled.
    pub labelled: bool,
}

/// One distinct (mesh, material) pair and every place it is drawn.
pub struct MeshGroup<'m> {
    /// The mesh, in its own frame.
    pub mesh: &'m Mesh,
    /// Index into [`Model::materials`].
    pub material: u32,
    /// World transform of each instance (column-major, as glTF).
    pub transforms: Vec<Mat4>,
    /// The part each instance is (an index into [`Model::parts`]).
    pub parts: Vec<u32>,
}

/// All geometry in world space in one mesh, with the part of every vertex.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Merged {
    /// Vertex positions, three floats each.
    pub positions: Vec<f32>,
    /// Unit normals, three floats each.
    pub normals: Vec<f32>,
    /// Texture coordinates, two floats each.
    pub uvs: Vec<f32>,
    /// Triangles, three vertex indices each.
    pub indices: Vec<u32>,
    /// The part of each vertex (an index into [`Model::parts`]).
    pub part_ids: Vec<u32>,
    /// The material of each triangle (an index into [`Model::materials`]).
    pub material_ids: Vec<u32>,
}

/// A failure's report as the command line prints it, without colour: every diagnostic
/// rendered by miette, one after another.
pub fn report(failure: &Failure) -> String {
    failure.diagnostics.iter().map(|d| diag::render(d, &failure.sources, Style::Plain)).collect()
}

/// One diagnostic as JSON (`fnt check --format json`, plus its byte span `[start, end]`).
pub fn diagnostic_json(d: &Diagnostic, sources: &crate::span::SourceMap) -> serde_json::Value {
    let mut v = diag::to_json(d, sources);
    if let Some(obj) = v.as_object_mut() {
        let span = d.span.filter(|s| sources.get(s.file).is_some()).map(|s| [s.start, s.end]);
        obj.insert("span".into(), serde_json::json!(span));
    }
    v
}

impl Rules {
    /// Loads, checks and compiles a rule file; it, its imports and its assets may read only
    /// what `read` allows (by default the rule file's folder), as the command line.
    pub fn load(path: &Path, read: ReadOptions) -> Result<Rules, Failure> {
        let compiled = driver::compile_file_with(path, &read)?;
        Ok(Rules { compiled: Arc::new(compiled), origin: Origin::File { path: path.to_path_buf(), read } })
    }

    /// Loads, checks and compiles rule text named `name`; imports and assets resolve
    /// relative to `base_dir` and may read only inside it.
    pub fn from_str(name: &str, text: &str, base_dir: &Path) -> Result<Rules, Failure> {
        let compiled = driver::compile_str(name, text, base_dir)?;
        let origin = Origin::Text { name: name.to_string(), text: text.to_string(), base_dir: base_dir.to_path_buf() };
        Ok(Rules { compiled: Arc::new(compiled), origin })
    }

    /// Loads the rules again from where they came from.
    pub fn from_origin(origin: &Origin) -> Result<Rules, Failure> {
        match origin {
            Origin::File { path, read } => Rules::load(path, read.clone()),
            Origin::Text { name, text, base_dir } => Rules::from_str(name, text, base_dir),
        }
    }

    /// Where the rules came from.
    pub fn origin(&self) -> &Origin {
        &self.origin
    }

    /// The compiled rules, for what this facade does not cover.
    pub fn compiled(&self) -> &Compiled {
        &self.compiled
    }

    /// The parameter panel: the root file's attrs in display order.
    pub fn params(&self) -> Vec<Param> {
        let panel = crate::serve::panel::to_json(&self.compiled);
        let attrs = panel.get("attrs").and_then(|a| a.as_array()).cloned().unwrap_or_default();
        attrs.iter().map(param_of_json).collect()
    }

    /// The presets, in file order.
    pub fn presets(&self) -> Vec<Preset> {
        let panel = crate::serve::panel::to_json(&self.compiled);
        let presets = panel.get("presets").and_then(|a| a.as_array()).cloned().unwrap_or_default();
        presets
            .iter()
            .map(|p| Preset {
                name: p.get("name").and_then(|n| n.as_str()).unwrap_or_default().to_string(),
                set: p
                    .get("set")
                    .and_then(|s| s.as_object())
                    .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
                    .unwrap_or_default(),
            })
            .collect()
    }

    /// The warnings of loading and checking (errors make [`Rules::load`] fail instead).
    pub fn check(&self) -> Vec<Diagnostic> {
        self.compiled.warnings.clone()
    }

    /// The sources diagnostics point into.
    pub fn sources(&self) -> &crate::span::SourceMap {
        &self.compiled.program.sources
    }

    /// Runs the `test` blocks whose names contain `filter` (all of them for `None`).
    pub fn run_tests(&self, filter: Option<&str>) -> Vec<TestOutcome> {
        crate::testing::run_tests(&self.compiled.ruleset, filter)
            .into_iter()
            .map(|r| TestOutcome { name: r.name, failures: r.failures })
            .collect()
    }

    /// The attr values a request asks for, checked: unknown names, values of the wrong
    /// type, non-finite numbers and values outside `@Range` or `@Enum` fail here, before
    /// any derivation.
    pub fn resolve(&self, req: &BuildRequest) -> Result<Params, Failure> {
        if req.threads > MAX_THREADS {
            let d = Diagnostic::global(
                Code::BadValue,
                format!("threads must be from 0 to {MAX_THREADS}, got {}", req.threads),
            );
            return Err(self.compiled.fail(vec![d]));
        }
        let mut ov = Overrides { preset: req.preset.clone(), sets: req.set_text.clone(), values: Vec::new() };
        if !req.set.is_empty() {
            // The types the preset (or the file) gives each attr.
            let base = Overrides { preset: req.preset.clone(), ..Overrides::default() };
            let defaults = self.compiled.params(&base)?;
            let mut errors = Vec::new();
            for (name, v) in &req.set {
                match typed_value(&self.compiled.ruleset, &defaults, name, v) {
                    Ok(iv) => ov.values.push(iv),
                    Err(d) => errors.push(d),
                }
            }
            if !errors.is_empty() {
                return Err(self.compiled.fail(errors));
            }
        }
        self.compiled.params(&ov)
    }

    /// Builds the model: resolve → derive → mesh, as `fnt build` does.
    pub fn build(&self, req: &BuildRequest) -> Result<Model, Failure> {
        export::check_texture_size(&req.export).map_err(|d| self.compiled.fail(vec![d]))?;
        let params = self.resolve(req)?;
        let opts = DeriveOptions {
            seed: req.seed,
            budget: req.budget,
            threads: req.threads,
            count_meshes: true,
            ..DeriveOptions::default()
        };
        let d = self.compiled.derive(&params, &opts)?;
        let mopts = MeshOptions {
            max_vertices: req.max_vertices,
            max_memory: req.budget.max_memory,
            threads: req.threads,
            ..MeshOptions::default()
        };
        let (scene, stats) = mesher::mesh(&d.tree, &mopts).map_err(|e| self.compiled.fail(vec![e]))?;
        let mut warnings = d.warnings;
        if stats.triangles == 0 {
            warnings.push(self.compiled.empty_model_warning(&[&d.tree]));
        }
        let export = ExportOptions { threads: req.threads, ..req.export.clone() };
        Ok(Model { rules: self.clone(), scene, stats, tree: d.tree, warnings, export })
    }
}

fn param_of_json(a: &serde_json::Value) -> Param {
    let s = |k: &str| a.get(k).and_then(|v| v.as_str()).map(str::to_string);
    let range = a.get("range").and_then(|r| r.as_array()).and_then(|r| match r.as_slice() {
        [lo, hi] => Some((lo.as_f64()?, hi.as_f64()?)),
        _ => None,
    });
    Param {
        name: s("name").unwrap_or_default(),
        type_name: s("type"),
        default: a.get("default").cloned().unwrap_or(serde_json::Value::Null),
        range,
        choices: a.get("enum").and_then(|e| e.as_array()).cloned(),
        description: s("description"),
        group: s("group"),
        order: a.get("order").and_then(|o| o.as_f64()),
        hidden: a.get("hidden").and_then(|h| h.as_bool()).unwrap_or(false),
    }
}

/// Checks a typed value's name, type and magnitude (its `@Range` and `@Enum` are checked
/// by [`eval::resolve`]).
fn typed_value(rs: &eval::Ruleset, defaults: &Params, name: &str, v: &Value) -> Result<(u32, Value), Diagnostic> {
    let Some(i) = rs.attr_index(name) else {
        let near = crate::diag::nearest(name, rs.attrs.iter().map(|a| a.name.as_str()), 3);
        let help =
            near.map(|n| format!("did you mean `{n}`?")).unwrap_or_else(|| "`Rules.params` lists the attrs".into());
        return Err(Diagnostic::global(Code::UnknownAttr, format!("set: unknown attr `{name}`")).with_help(help));
    };
    let want = defaults.attrs[i].type_name();
    if v.type_name() != want {
        return Err(Diagnostic::global(
            Code::BadValue,
            format!("set {name}: expected a {want}, got a {} ({v})", v.type_name()),
        ));
    }
    if let Value::Num(n) = v {
        // A model holds f32: a larger value would become infinite in it.
        if !n.is_finite() || !(*n as f32).is_finite() {
            return Err(Diagnostic::global(
                Code::BadValue,
                format!("set {name}: {n} is not a finite number a model can hold (±3.4e38)"),
            ));
        }
    }
    let index = u32::try_from(i).map_err(|_| Diagnostic::global(Code::BadValue, "too many attrs"))?;
    Ok((index, v.clone()))
}

impl Model {
    /// The rules the model was built from.
    pub fn rules(&self) -> &Rules {
        &self.rules
    }

    /// The scene (nodes, meshes, materials) as the exporter writes it.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The shape tree.
    pub fn tree(&self) -> &ShapeTree {
        &self.tree
    }

    /// The tree as `fnt tree --json` prints it (world-space scopes).
    pub fn tree_json(&self) -> serde_json::Value {
        eval::report::to_json(&self.tree)
    }

    /// Warnings of the derivation and the meshing.
    pub fn warnings(&self) -> &[Diagnostic] {
        &self.warnings
    }

    /// What `print(…)` wrote, in order.
    pub fn printed(&self) -> &[String] {
        &self.tree.printed
    }

    /// Counts of the model.
    pub fn stats(&self) -> ModelStats {
        ModelStats {
            shapes: self.tree.nodes.len(),
            terminals: self.stats.terminals,
            unique_meshes: self.stats.unique_meshes,
            triangles: self.stats.triangles,
            vertices: self.stats.vertices,
            scene_nodes: self.scene.nodes.len(),
            materials: self.scene.materials.len(),
        }
    }

    /// The `.glb` bytes: what `fnt build -o FILE.glb` writes.
    pub fn glb_bytes(&self) -> Result<Vec<u8>, Failure> {
        export::to_glb_bytes(&self.scene, &self.export).map_err(|d| self.rules.compiled.fail(vec![d]))
    }

    /// Writes the model as `fnt build -o path` does: `.glb` or `.gltf` by the extension,
    /// atomically, never over one of the rule files it came from.
    pub fn save(&self, path: &Path) -> Result<WriteStats, Failure> {
        let fail = |d: Diagnostic| self.rules.compiled.fail(vec![d]);
        export::check_output(path, &self.export).map_err(fail)?;
        if let Ok(target) = std::fs::canonicalize(path) {
            let files = self.rules.compiled.program.sources.files();
            if let Some(f) = files.iter().find(|f| f.path.as_deref() == Some(target.as_path())) {
                let msg =
                    format!("the output `{}` is the rule file `{}`, which it would overwrite", path.display(), f.name);
                return Err(fail(Diagnostic::global(export::OUTPUT_CODE, msg).with_help("choose another output name")));
            }
        }
        export::write(&self.scene, path, &self.export).map_err(fail)
    }

    /// The materials, indexed by [`MeshGroup::material`] and [`Merged::material_ids`].
    pub fn materials(&self) -> &[MaterialDef] {
        &self.scene.materials
    }

    /// The scene nodes that draw something, in depth-first order from the roots: the parts
    /// that [`MeshGroup::parts`] and [`Merged::part_ids`] index.
    pub fn parts(&self) -> Vec<Part> {
        self.drawn()
            .into_iter()
            .map(|(id, _)| {
                let n = &self.scene.nodes[id as usize];
                Part {
                    name: self.scene.name(n).to_string(),
                    source: self.scene.source(n).map(str::to_string),
                    labelled: n.labelled,
                }
            })
            .collect()
    }

    /// Every node that draws a mesh with its world transform, depth-first from the roots
    /// (children in order): the order of [`Model::parts`].
    fn drawn(&self) -> Vec<(u32, Mat4)> {
        let sc = &self.scene;
        let mut out = Vec::new();
        let mut stack: Vec<(u32, Mat4)> = sc.roots.iter().rev().map(|&r| (r, Mat4::IDENTITY)).collect();
        // A scene is a forest; the bound keeps a malformed one from looping.
        let mut budget = sc.nodes.len();
        while let Some((id, parent)) = stack.pop() {
            let Some(n) = sc.nodes.get(id as usize) else { continue };
            if budget == 0 {
                break;
            }
            budget -= 1;
            let world = parent * Mat4::from_scale_rotation_translation(n.scale, n.rotation.normalize(), n.translation);
            if n.mesh.is_some_and(|(m, _)| sc.meshes.get(m as usize).is_some_and(|m| !m.is_empty())) {
                out.push((id, world));
            }
            stack.extend(sc.children(n).iter().rev().map(|&c| (c, world)));
        }
        out
    }

    /// The distinct (mesh, material) pairs in order of first use, each with the world
    /// transforms and parts of its instances: the instancing made explicit.
    pub fn meshes(&self) -> Vec<MeshGroup<'_>> {
        let mut groups: Vec<MeshGroup<'_>> = Vec::new();
        let mut index: HashMap<(u32, u32), usize> = HashMap::new();
        for (part, (id, world)) in self.drawn().into_iter().enumerate() {
            let Some((m, mat)) = self.scene.nodes[id as usize].mesh else { continue };
            let Some(mesh) = self.scene.meshes.get(m as usize) else { continue };
            let g = *index.entry((m, mat)).or_insert_with(|| {
                groups.push(MeshGroup { mesh, material: mat, transforms: Vec::new(), parts: Vec::new() });
                groups.len() - 1
            });
            groups[g].transforms.push(world);
            groups[g].parts.push(part as u32);
        }
        groups
    }

    /// All geometry in world space as one mesh, with each vertex's part and each
    /// triangle's material (the mesher already bounded the vertex count).
    pub fn merged(&self) -> Merged {
        let mut out = Merged::default();
        for g in self.meshes() {
            let m = g.mesh;
            for (&world, &part) in g.transforms.iter().zip(&g.parts) {
                let base = (out.positions.len() / 3) as u32;
                let normal = Mat4::from_mat3(glam::Mat3::from_mat4(world).inverse().transpose());
                for p in &m.positions {
                    out.positions.extend_from_slice(&world.transform_point3(*p).to_array());
                }
                for n in &m.normals {
                    out.normals.extend_from_slice(&normal.transform_vector3(*n).normalize_or_zero().to_array());
                }
                for uv in &m.uvs {
                    out.uvs.extend_from_slice(&uv.to_array());
                }
                out.indices.extend(m.indices.iter().map(|&i| base + i));
                out.part_ids.extend(std::iter::repeat_n(part, m.positions.len()));
                out.material_ids.extend(std::iter::repeat_n(g.material, m.indices.len() / 3));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOXES: &str = "attr n = 3\n@Range(0.5, 4)\nattr h = 2\nattr kind = \"a\"\n\
        preset tall { h = 4 }\n\
        @StartRule\nLot --> rect(10, 10) extrude(h) split(x) { ~1: Part }*\n\
        Part --> color(\"#ff0000\")\n\
        test \"has parts\" { expect count(Part) >= 1 }\n";

    fn rules() -> Rules {
        Rules::from_str("boxes.fnt", BOXES, Path::new(".")).map_err(|f| report(&f)).expect("the test rules compile")
    }

    #[test]
    fn params_and_presets_are_the_panels() {
        let r = rules();
        let p = r.params();
        assert_eq!(p.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["n", "h", "kind"]);
        assert_eq!(p[1].range, Some((0.5, 4.0)));
        assert_eq!(p[0].type_name.as_deref(), Some("number"));
        assert_eq!(r.presets(), vec![Preset { name: "tall".into(), set: vec![("h".into(), serde_json::json!(4.0))] }]);
        assert!(r.run_tests(None).iter().all(|t| t.failures.is_empty()));
    }

    #[test]
    fn typed_values_are_checked_before_the_derive() {
        let r = rules();
        let bad = |name: &str, v: Value| {
            let req = BuildRequest { set: vec![(name.into(), v)], ..BuildRequest::default() };
            report(&r.build(&req).err().expect("the value is refused"))
        };
        assert!(bad("h", Value::Num(9.0)).contains("within"), "{}", bad("h", Value::Num(9.0)));
        assert!(bad("h", Value::Num(f64::NAN)).contains("not a finite number"));
        assert!(bad("n", Value::Num(1e300)).contains("±3.4e38"));
        assert!(bad("kind", Value::Bool(true)).contains("expected a string"));
        assert!(bad("hh", Value::Num(1.0)).contains("did you mean `h`?"));
        let req = BuildRequest { threads: 100_000, ..BuildRequest::default() };
        assert!(report(&r.build(&req).err().expect("too many threads")).contains("threads"));
    }

    #[test]
    fn instances_and_merged_mesh_agree_with_the_stats() {
        let r = rules();
        let m = r.build(&BuildRequest { set: vec![("h".into(), Value::Num(3.0))], ..BuildRequest::default() });
        let m = m.map_err(|f| report(&f)).expect("the rules build");
        let st = m.stats();
        let groups = m.meshes();
        let tris: usize = groups.iter().map(|g| g.mesh.triangle_count() * g.transforms.len()).sum();
        assert_eq!(tris, st.triangles);
        let merged = m.merged();
        assert_eq!(merged.indices.len() / 3, st.triangles);
        assert_eq!(merged.part_ids.len() * 3, merged.positions.len());
        assert_eq!(m.parts().len(), groups.iter().map(|g| g.parts.len()).sum::<usize>());
        // Every vertex is inside the 10 x 10 x 3 lot.
        assert!(merged.positions.chunks(3).all(|p| p[1] >= -1e-4 && p[1] <= 3.0001));
    }

    #[test]
    fn glb_bytes_do_not_depend_on_threads_and_save_matches_them() {
        let r = rules();
        let one = r.build(&BuildRequest { threads: 1, ..BuildRequest::default() }).map_err(|f| report(&f));
        let four = r.build(&BuildRequest { threads: 4, ..BuildRequest::default() }).map_err(|f| report(&f));
        let (one, four) = (one.expect("builds"), four.expect("builds"));
        let a = one.glb_bytes().map_err(|f| report(&f)).expect("glb");
        assert_eq!(a, four.glb_bytes().map_err(|f| report(&f)).expect("glb"));
        let dir = std::env::temp_dir().join(format!("fnt-api-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("m.glb");
        one.save(&path).map_err(|f| report(&f)).expect("saved");
        assert_eq!(std::fs::read(&path).expect("written"), a);
        assert!(report(&one.save(&dir.join("m.obj")).expect_err("refused")).contains(".glb or .gltf"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_path_outside_the_root_fails_with_a_report() {
        let dir = std::env::temp_dir().join(format!("fnt-api-root-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("inner")).expect("temp dir");
        std::fs::write(dir.join("outer.fnt"), BOXES).expect("written");
        let read = ReadOptions { root: Some(dir.join("inner")), ..ReadOptions::default() };
        let f = Rules::load(&dir.join("outer.fnt"), read).err().expect("outside the root");
        assert!(!f.diagnostics.is_empty());
        assert!(report(&f).contains("outer.fnt"), "{}", report(&f));
        let r = Rules::load(&dir.join("outer.fnt"), ReadOptions::default()).map_err(|f| report(&f)).expect("loads");
        assert_eq!(Rules::from_origin(r.origin()).map(|r| r.params().len()).ok(), Some(3));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
