//! The derivation: runs rules on shapes and grows the [`ShapeTree`]. An explicit
//! work stack (no recursion over the tree, so deep derivations cannot overflow the
//! stack); budgets on depth, shape count and vertices stop runaways with the rule
//! chain that caused them. This is the scheduler: it owns the work items, the nodes they
//! make, the shared budgets and the threads; running a rule's body is the interpreter
//! core's (`interp`) and the operations are in `ops`, which know
//! nothing of this file. Past the first levels the subtrees are independent, so they can
//! derive on several threads (see [`derive()`]).

use super::compile::Ruleset;
use super::expr;
use super::ir::*;
use super::occlusion::{self, Occluders};
use super::ops::{self, Frame, State};
use super::params::Params;
use super::tree::*;
use super::Value;
use crate::diag::Diagnostic;
use crate::geom::Polygon;
use crate::lang::codes::Code;
use crate::span::Span;
use glam::Vec3;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// Limits that stop a runaway derivation.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    /// Deepest tree allowed.
    pub max_depth: u32,
    /// Most nodes allowed.
    pub max_shapes: usize,
    /// Most user-function calls, all expressions of the derivation together.
    pub max_steps: u64,
    /// Most bytes the derivation may hold: nodes, polygons and labels (the mesher counts
    /// its meshes against the same figure). Prints are not held but streamed (see
    /// [`DeriveOptions::printer`]); all of them together may be at most a quarter of it.
    pub max_memory: usize,
}

use super::budget::fmt_bytes;
use super::budget::DEFAULT_MAX_MEMORY;

/// Pieces of work (see [`Budget::max_work`]) allowed per shape of `max_shapes`.
pub const WORK_PER_SHAPE: u64 = 8;

impl Budget {
    /// Most pieces of work the derivation may do, kept or not: every piece a split, repeat,
    /// `split(angle)`, comp, offset or `radial` lays out is one, and cutting a polygon for
    /// it one more per corner of the polygon. Shapes are counted when they are kept; this
    /// counts what is made and dropped too (a million wedges too thin to keep took seconds
    /// each, and nested copies of them hours, with no shape to count). It follows
    /// `max_shapes` ([`WORK_PER_SHAPE`] pieces per shape), so `--max-shapes` raises both.
    pub fn max_work(&self) -> u64 {
        (self.max_shapes as u64).saturating_mul(WORK_PER_SHAPE)
    }
}

impl Default for Budget {
    fn default() -> Budget {
        Budget {
            max_depth: 256,
            max_shapes: 2_000_000,
            max_steps: super::expr::DEFAULT_MAX_STEPS,
            max_memory: DEFAULT_MAX_MEMORY,
        }
    }
}

/// Everything a derivation needs besides the ruleset.
#[derive(Debug, Clone, Default)]
pub struct DeriveOptions {
    /// The random seed.
    pub seed: u64,
    /// Limits.
    pub budget: Budget,
    /// Start from this rule (with arguments) instead of the `@StartRule`.
    pub start: Option<(u32, Vec<Value>)>,
    /// Start on this shape instead of an empty scope at the origin.
    pub start_shape: Option<StartShape>,
    /// Threads deriving independent subtrees: 0 = the current rayon pool's size, 1 = only
    /// the calling thread; any other count builds a pool for the call. The tree is the
    /// same for every value.
    pub threads: usize,
    /// Where `print(…)` lines go as they are made, in the same order for any thread
    /// count; `None` keeps them in [`ShapeTree::printed`].
    pub printer: Option<Printer>,
    /// The tree is to be meshed: count the distinct meshes of its simple terminals
    /// (boxes, cylinders, spheres, arches) against the memory budget as they are made,
    /// so that a model of too many of them stops during the derive rather than after it
    /// (see `charge::simple_mesh_charge`).
    pub count_meshes: bool,
    /// Stop with `fnt::budget_time` once this instant has passed (checked every few
    /// thousand pieces of work and shapes, so a derivation that trips no other budget
    /// still ends near it). `None`: no time limit. A derivation that finishes in time is
    /// the same with or without it.
    pub deadline: Option<std::time::Instant>,
}

/// A hasher for keys that are already well-mixed 64-bit fingerprints.
#[derive(Default)]
struct Fingerprint(u64);

impl std::hash::Hasher for Fingerprint {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 << 8) | b as u64;
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = x;
    }
}

type Fingerprints = std::collections::HashSet<u64, std::hash::BuildHasherDefault<Fingerprint>>;

/// Interned looks by their key. foldhash, not SipHash: a key is 100 bytes and the city
/// interns one per window; the seed is still random, so crafted looks cannot collide.
type LookIds = HashMap<LookKey, u32, foldhash::fast::RandomState>;

/// The distinct simple meshes of a derivation so far, for [`DeriveOptions::count_meshes`].
#[derive(Default)]
struct MeshCount {
    seen: std::sync::Mutex<Fingerprints>,
    /// What the mesher will charge for them at least.
    bytes: AtomicUsize,
}

/// Receives the lines `print(…)` makes: those of the first, breadth-first phase at once,
/// then each subtree's in pending order, on one thread as they are made and on several
/// as each group of subtrees is stitched in. Lines are written, not held, so they do not
/// count against the memory budget; their total is capped (see [`Budget::max_memory`]),
/// the same on any thread count.
#[derive(Clone)]
pub struct Printer(pub std::sync::Arc<dyn Fn(&str) + Send + Sync>);

impl std::fmt::Debug for Printer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Printer")
    }
}

/// A shape to start a derivation on (a test's `start Rule on …`, centred at the origin, or
/// a GIS lot where it lies).
#[derive(Debug, Clone, PartialEq)]
pub enum StartShape {
    /// `box(w, h, d)`: a solid box standing on the origin.
    Box(Vec3),
    /// `rect(w, d)`: a footprint.
    Rect(f32, f32),
    /// `ngon(n, r)`: a regular footprint.
    Ngon(usize, f32),
    /// `circle(r)`: a round footprint.
    Circle(f32),
    /// `face(w, h)`: a vertical face in the scope's `(x, y)` plane facing +z, standing on
    /// the origin like a façade that `comp(f)` made.
    Face(f32, f32),
    /// A footprint in world `(x, z)` (a lot of `--lots`), kept where it lies: the scope is
    /// the world-aligned box around it.
    Polygon(Polygon),
}

/// A derived tree and the warnings met on the way.
#[derive(Debug, Clone)]
pub struct Derivation {
    /// The tree.
    pub tree: ShapeTree,
    /// Warnings (deduplicated by place).
    pub warnings: Vec<Diagnostic>,
}

/// How a derivation is shared out. Constants, never the thread count, so that every
/// thread count makes the same tree.
#[derive(Debug, Clone, Copy)]
struct Split {
    /// Pending work items at which the sequential first phase stops and the subtrees
    /// under them are derived independently.
    frontier: usize,
    /// Most subtree groups: past this many pending items, consecutive items are derived
    /// together by one deriver (a rule that splits into thousands of small pieces).
    max_groups: usize,
}

const SPLIT: Split = Split { frontier: 128, max_groups: 512 };

/// Nodes a subtree deriver's arena has room for before it grows: a whole chunk of
/// [`Nodes`] (1.8 MB, of which only what the group fills is touched). Groups are uneven
/// (a group of the city holds 1 400 nodes on average, some over 16 000), and growing a
/// smaller first chunk by doubling copied the large groups' nodes about twice. Only the
/// few groups derived ahead of the stitching are held at a time.
const GROUP_NODES: usize = 1 << 14;

/// Shapes a deriver takes from the shared shape budget at a time, so that the count is
/// not an atomic operation per shape.
const BUDGET_CHUNK: usize = 1024;

/// User-function calls a deriver takes from the shared step budget at a time.
const STEP_CHUNK: u64 = 1 << 16;

/// What a deriver takes from a shared budget with `left` remaining: a whole `chunk` while
/// the budget is large, a sixteenth of what is left near its end. Taking a whole chunk
/// there let the first subtree deriver reserve all of a small budget, so a second one
/// failed though the two together used a fraction of it: whether a model passed
/// `--max-steps 20000` depended on the thread count. With shrinking grants, what other
/// derivers hold unused when one runs dry is a small part of the budget.
fn grant(left: u64, chunk: u64) -> u64 {
    chunk.min((left / 16).max(1)).min(left)
}

/// Marks a label interned by a subtree deriver in its own table (mapped into the tree's
/// table when the subtree is stitched in).
const LOCAL: u32 = 1 << 31;

/// What every deriver of one derivation shares.
struct Shared {
    /// Shapes made or reserved so far (all derivers).
    shapes: AtomicUsize,
    /// User-function calls made or reserved so far (all derivers).
    steps: AtomicU64,
    /// Pieces of work done or reserved so far (all derivers), see [`Budget::max_work`].
    work: AtomicU64,
    /// Bytes held so far (all derivers), as last reported by each.
    bytes: AtomicUsize,
    /// The lowest index of a subtree group whose derivation failed (`usize::MAX` = none);
    /// groups after it stop early, since only the first error in order is reported.
    first_err: AtomicUsize,
    /// Bytes of `print(…)` lines made so far (all derivers), written or waiting to be.
    printed: AtomicUsize,
    /// Set when the tree is to be meshed.
    meshes: Option<MeshCount>,
}

/// Where a subtree deriver's roots are: the first-phase tree (read-only while subtrees
/// derive) and the pending items it continues.
struct Fork<'r> {
    base: &'r ShapeTree,
    roots: &'r [Work],
    /// The group's index in pending order.
    index: usize,
}

/// A derived group of subtrees, to be stitched into the main tree. Node `i < roots.len()`
/// is a copy of the `i`-th root; the geometry they held was copied into the first
/// entries of `polys`/`profiles`/`assets`, whose main-tree ids are in `seed_*`.
struct Sub {
    tree: ShapeTree,
    warnings: Vec<Diagnostic>,
    warned: HashMap<(u32, u32, Code), usize>,
    seed_polys: Vec<u32>,
    seed_profiles: Vec<u32>,
    seed_assets: Vec<u32>,
    /// Looks below this id are the main tree's.
    looks_base: u32,
    /// Highest local label symbol.
    local_labels: u32,
}

#[derive(Debug, Clone)]
struct Work {
    node: u32,
    rule: u32,
    args: Vec<Value>,
    hash: u64,
    /// The first pass's node this shape stands for ([`occlusion::Occluders::child_twin`]).
    twin: u32,
}

/// The derivation in progress.
pub struct Deriver<'r> {
    pub(super) rs: &'r Ruleset,
    pub(super) params: &'r Params,
    pub(super) tree: ShapeTree,
    /// Rule applications to run (a stack: the last pushed runs first).
    work: Vec<Work>,
    pub(super) budget: Budget,
    shared: &'r Shared,
    /// Arena length at which this deriver has used up the shapes it took from
    /// `shared.shapes` (so the hot path compares a length, as a plain limit would).
    limit: usize,
    /// User-function calls this deriver may still make before taking more from
    /// `shared.steps`.
    pub(super) steps_left: u64,
    /// Pieces of work this deriver may still do before taking more from `shared.work`.
    work_left: u64,
    /// When the derivation must stop (see [`DeriveOptions::deadline`]).
    deadline: Option<std::time::Instant>,
    /// Bytes of labels this deriver added (nodes and polygons are counted
    /// from the arena's lengths).
    pub(super) extra_bytes: usize,
    /// What this deriver last added to `shared.bytes`.
    reported_bytes: usize,
    warnings: Vec<Diagnostic>,
    warned: HashMap<(u32, u32, Code), usize>,
    pub(super) look_ids: LookIds,
    /// Set for a subtree deriver.
    fork: Option<Fork<'r>>,
    /// Where the main deriver writes prints (a subtree deriver keeps its own until it is
    /// stitched in).
    printer: Option<&'r Printer>,
    /// Fingerprints of the simple meshes this deriver has met (checked before the shared
    /// set, so most terminals take no lock).
    meshes_seen: Fingerprints,
    /// Highest local label symbol (subtree derivers).
    local_labels: u32,
    /// The node whose rule is running (its children are being made).
    pub(super) current: u32,
    /// The depth of `current` (read once per rule rather than once per child).
    current_depth: u16,
    hash: u64,
    rng: u64,
    /// The occluders of the first pass, in the second of a derivation with occlusion
    /// queries (in the first, or without queries, `None`: every query is false).
    pub(super) occluders: Option<&'r Occluders>,
    /// The first pass's node for the current shape (see [`Work::twin`]).
    pub(super) twin: u32,
    /// Split buffers to reuse, one set per split running at a time.
    pub(super) scratch: Vec<ops::split::Scratch<'r>>,
    /// What look operations with literal arguments made of which look, by the look and
    /// the operation's address (ids of this deriver's own looks: not shared with others).
    pub(super) look_memo: HashMap<(u32, usize), u32, foldhash::fast::RandomState>,
}

fn mix(mut x: u64) -> u64 {
    // splitmix64 finaliser
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Derives the shape tree.
///
/// The tree is grown breadth first until 128 work items are pending; the subtrees
/// under them are then derived depth first, on `opts.threads` threads each group of
/// them into an arena of its own, stitched into the tree in pending order. The result
/// does not depend on the thread count: not the arena, not the warnings (sorted by
/// place), not the prints (first phase, then each subtree in order), not the errors.
/// The shared budgets (shapes, steps, work, memory) are spent by the threads in an order
/// of their own, so where one runs out on several threads (and whether it does, within
/// what other threads took but did not use) depends on timing: such a derivation is run
/// again on one thread, whose answer (an error naming the same rule chain every time, or
/// a tree) is the one given. Prints the first run wrote are not written again.
pub fn derive(rs: &Ruleset, params: &Params, opts: &DeriveOptions) -> Result<Derivation, Vec<Diagnostic>> {
    let threads = match opts.threads {
        0 => rayon::current_num_threads(),
        n => n,
    };
    if threads <= 1 {
        return derive_split(rs, params, opts, SPLIT);
    }
    // Count what the first run writes, to skip as much of the second's.
    let written = std::sync::Arc::new(AtomicUsize::new(0));
    let first_opts = match &opts.printer {
        Some(p) => {
            let (p, n) = (p.clone(), written.clone());
            let printer = Printer(std::sync::Arc::new(move |l: &str| {
                n.fetch_add(1, Ordering::Relaxed);
                (p.0)(l)
            }));
            DeriveOptions { printer: Some(printer), ..opts.clone() }
        }
        None => opts.clone(),
    };
    match derive_split(rs, params, &first_opts, SPLIT) {
        Err(e) if e.iter().any(|d| timing_dependent(d.code)) => {
            let skip = written.load(Ordering::Relaxed);
            let printer = opts.printer.clone().map(|p| {
                let seen = AtomicUsize::new(0);
                Printer(std::sync::Arc::new(move |l: &str| {
                    if seen.fetch_add(1, Ordering::Relaxed) >= skip {
                        (p.0)(l)
                    }
                }))
            });
            derive_split(rs, params, &DeriveOptions { threads: 1, printer, ..opts.clone() }, SPLIT)
        }
        r => r,
    }
}

/// Whether an error of a derivation on several threads may name another shape, or not
/// happen, on one: those of the budgets the threads share.
fn timing_dependent(code: Code) -> bool {
    matches!(code, Code::BudgetShapes | Code::BudgetSteps | Code::BudgetWork | Code::BudgetMemory)
}

/// A ruleset with occlusion queries derives twice: first with every query false, for the
/// occluders (the closed shapes of that tree); then again, the queries answered against
/// them. Each pass has the whole budget (so the two may hold twice `max_memory`).
fn derive_split(
    rs: &Ruleset,
    params: &Params,
    opts: &DeriveOptions,
    split: Split,
) -> Result<Derivation, Vec<Diagnostic>> {
    if !rs.occlusion {
        return derive_pass(rs, params, opts, split, None);
    }
    let first_opts = DeriveOptions { printer: None, count_meshes: false, ..opts.clone() };
    let first = derive_pass(rs, params, &first_opts, split, None)?;
    let occluders = Occluders::new(first.tree, opts.budget.max_memory)
        .map_err(|m| vec![Diagnostic::global(Code::BudgetMemory, m)])?;
    derive_pass(rs, params, opts, split, Some(&occluders))
}

fn derive_pass(
    rs: &Ruleset,
    params: &Params,
    opts: &DeriveOptions,
    split: Split,
    occluders: Option<&Occluders>,
) -> Result<Derivation, Vec<Diagnostic>> {
    let (rule, args) = match &opts.start {
        Some((r, a)) => (*r, a.clone()),
        None => match rs.start {
            Some(r) => (r, Vec::new()),
            None => {
                return Err(vec![Diagnostic::global(Code::NoStart, "the rule file has no @StartRule")
                    .with_help("mark the rule to start from with @StartRule")])
            }
        },
    };
    let shared = Shared {
        shapes: AtomicUsize::new(1),
        steps: AtomicU64::new(0),
        work: AtomicU64::new(0),
        bytes: AtomicUsize::new(0),
        first_err: AtomicUsize::new(usize::MAX),
        printed: AtomicUsize::new(0),
        meshes: opts.count_meshes.then(MeshCount::default),
    };
    let tree = ShapeTree {
        symbols: rs.symbols.clone(),
        looks: vec![Look::default()],
        sources: Some(std::sync::Arc::new(rs.sources.clone())),
        ..ShapeTree::default()
    };
    let mut d = Deriver::new(rs, params, opts.budget, &shared, tree, LookIds::default(), None);
    d.printer = opts.printer.as_ref();
    d.deadline = opts.deadline;
    d.occluders = occluders;
    let twin = if occluders.is_some() { 0 } else { occlusion::NO_TWIN };
    d.root(rule, opts.start_shape.clone());
    // Phase 1: breadth first, until the frontier is wide enough to share out (or the
    // derivation is done).
    let mut queue = VecDeque::from([Work { node: 0, rule, args, hash: mix(opts.seed), twin }]);
    while let Some(w) = queue.pop_front() {
        d.run(w).map_err(|e| vec![e])?;
        queue.extend(d.work.drain(..));
        if queue.len() >= split.frontier {
            break;
        }
    }
    d.release();
    if !queue.is_empty() {
        let threads = match opts.threads {
            0 => rayon::current_num_threads(),
            n => n,
        };
        d.phase_two(queue.into(), threads, split).map_err(|e| vec![e])?;
    }
    Ok(d.finish())
}

impl<'r> Deriver<'r> {
    /// A deriver with nothing run yet, growing `tree`.
    fn new(
        rs: &'r Ruleset,
        params: &'r Params,
        budget: Budget,
        shared: &'r Shared,
        tree: ShapeTree,
        look_ids: LookIds,
        fork: Option<Fork<'r>>,
    ) -> Deriver<'r> {
        Deriver {
            rs,
            params,
            tree,
            work: Vec::new(),
            budget,
            shared,
            limit: 0,
            steps_left: 0,
            work_left: 0,
            deadline: None,
            extra_bytes: 0,
            reported_bytes: 0,
            warnings: Vec::new(),
            warned: HashMap::new(),
            look_ids,
            fork,
            printer: None,
            meshes_seen: Fingerprints::default(),
            local_labels: 0,
            current: 0,
            current_depth: 0,
            hash: 0,
            rng: 0,
            occluders: None,
            twin: occlusion::NO_TWIN,
            scratch: Vec::new(),
            look_memo: HashMap::default(),
        }
    }

    /// Makes the root node: the start rule on the start shape (an empty scope at the
    /// origin when none is given).
    fn root(&mut self, rule: u32, shape: Option<StartShape>) {
        let mut st = State { scope: Scope::default(), geom: Geom::None, look: 0, label: 0 };
        match shape {
            None => {}
            Some(StartShape::Box(size)) => {
                st.scope = Scope { origin: Vec3::new(-size.x * 0.5, 0.0, -size.z * 0.5), size, ..Scope::default() };
                st.geom = Geom::Cuboid;
            }
            Some(StartShape::Rect(w, d)) => ops::create::create(self, &mut st, Polygon::rect(w, d), false),
            Some(StartShape::Ngon(n, r)) => ops::create::create(self, &mut st, Polygon::regular(n, r), false),
            Some(StartShape::Circle(r)) => {
                let poly = Polygon::regular(ops::CIRCLE_SEGMENTS as usize, r);
                ops::create::create(self, &mut st, poly, true)
            }
            Some(StartShape::Face(w, h)) => {
                st.scope =
                    Scope { origin: Vec3::new(-w * 0.5, 0.0, 0.0), size: Vec3::new(w, h, 0.0), ..Scope::default() };
                st.geom = Geom::Poly { poly: FULL, plane: Plane::Xy, round: false };
            }
            // The empty start scope sits at the origin, so the footprint stays in place.
            Some(StartShape::Polygon(poly)) => ops::create::create(self, &mut st, poly, false),
        }
        let r = &self.rs.rules[rule as usize];
        self.tree.nodes.push(Node {
            name: r.sym,
            label: 0,
            look: 0,
            parent: u32::MAX,
            first_child: 0,
            child_count: 0,
            span: r.span,
            depth: 0,
            flags: flags::RULE,
            scope: st.scope,
            geom: st.geom,
        });
    }

    /// Phase 2: the subtrees under the pending items, depth first, one after the other
    /// in pending order. On several threads, groups of them derive into arenas of their
    /// own, stitched in pending order; on one, each goes straight into the tree, which
    /// lays it out exactly as stitching would.
    fn phase_two(&mut self, pending: Vec<Work>, threads: usize, split: Split) -> Result<(), Diagnostic> {
        if threads <= 1 || pending.len() <= 1 {
            for w in pending {
                self.work.push(w);
                while let Some(w) = self.work.pop() {
                    self.run(w)?;
                }
            }
            self.release();
            return Ok(());
        }
        let groups: Vec<&[Work]> = pending.chunks(pending.len().div_ceil(split.max_groups)).collect();
        crate::threads::in_pool(threads, || self.derive_and_stitch(&groups, threads))
    }

    /// The tree and its warnings, sorted by place (the order met depends on how the
    /// derivation was shared out), each counted once with how often it was met.
    fn finish(self) -> Derivation {
        let mut warnings = self.warnings;
        warnings.sort_by_key(warn_key);
        for w in warnings.iter_mut() {
            if let Some(&n) = self.warned.get(&warn_key(w)) {
                if n > 1 {
                    w.message = format!("{} ({n} times)", w.message);
                }
            }
        }
        Derivation { tree: self.tree, warnings }
    }
}

/// The place a warning is counted by.
fn warn_key(d: &Diagnostic) -> (u32, u32, Code) {
    d.span.map(|s| (s.file, s.start, d.code)).unwrap_or((0, 0, d.code))
}

/// The error a subtree deriver stops with when an earlier group already failed (never
/// reported: the earlier error is).
fn cancelled() -> Diagnostic {
    Diagnostic::global(Code::Cancelled, "stopped: an earlier subtree failed")
}

/// How the ids of a derived group map to the tree's.
struct Remap<'a> {
    roots: &'a [Work],
    /// Number of roots (the group's first nodes).
    k: u32,
    /// Tree id of the group's first new node.
    off: u32,
    poly_off: u32,
    seed_polys: Vec<u32>,
    profile_off: u32,
    seed_profiles: Vec<u32>,
    assets: Vec<u32>,
    looks_base: u32,
    looks: Vec<u32>,
    labels: Vec<u32>,
}

impl Remap<'_> {
    /// A group's node id as the tree's.
    #[inline(always)]
    fn id(&self, i: u32) -> u32 {
        if i < self.k {
            self.roots[i as usize].node
        } else {
            self.off + i - self.k
        }
    }

    /// Maps a node of the group to the tree's ids in place: only the fields that hold
    /// ids are written (the node is then copied as it is).
    #[inline(always)]
    fn fix(&self, n: &mut Node) {
        if n.parent != u32::MAX {
            n.parent = self.id(n.parent);
        }
        n.first_child = self.id(n.first_child);
        if n.look >= self.looks_base {
            n.look = self.looks[(n.look - self.looks_base) as usize];
        }
        if n.label & LOCAL != 0 {
            n.label = self.labels[(n.label & !LOCAL) as usize];
        }
        self.fix_geom(&mut n.geom);
    }

    /// Maps a geometry's polygon, profile and asset ids in place.
    #[inline(always)]
    fn fix_geom(&self, g: &mut Geom) {
        let (np, nq) = (self.seed_polys.len() as u32, self.seed_profiles.len() as u32);
        g.refs_mut(
            |p| *p = if *p < np { self.seed_polys[*p as usize] } else { self.poly_off + *p - np },
            |p| *p = if *p < nq { self.seed_profiles[*p as usize] } else { self.profile_off + *p - nq },
            |a| *a = self.assets[*a as usize],
        );
    }
}

/// A derived group, or the error it stopped with and the prints it made before it.
type GroupResult = Result<Sub, (Diagnostic, Vec<String>)>;

/// Locks a mutex, also one a panicking thread left poisoned (the panic is propagated by
/// the scope that ran it; what it guarded is not read after that).
fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// What the subtree derivers read: the first-phase tree and looks as they were when phase
/// two began (the main deriver's own grow as groups are stitched in meanwhile).
struct ForkCtx<'a> {
    rs: &'a Ruleset,
    params: &'a Params,
    budget: Budget,
    shared: &'a Shared,
    occluders: Option<&'a Occluders>,
    look_ids: &'a LookIds,
    base: &'a ShapeTree,
    deadline: Option<std::time::Instant>,
}

impl ForkCtx<'_> {
    /// Derives the subtrees under one group of pending items into a fresh arena. A failed
    /// group returns the prints it made before the error with it.
    fn derive_group<'s>(&'s self, index: usize, roots: &'s [Work]) -> GroupResult {
        if self.shared.first_err.load(Ordering::Relaxed) < index {
            return Err((cancelled(), Vec::new()));
        }
        let base = self.base;
        let mut tree =
            ShapeTree { nodes: Nodes::with_capacity(GROUP_NODES), looks: base.looks.clone(), ..ShapeTree::default() };
        let (mut seed_polys, mut seed_profiles, mut seed_assets) = (Vec::new(), Vec::new(), Vec::new());
        for w in roots {
            let mut n = base.nodes[w.node as usize];
            n.parent = u32::MAX;
            n.geom = n.geom.map_refs(
                |p| {
                    tree.polys.push(base.polys[p as usize].clone());
                    seed_polys.push(p);
                    (seed_polys.len() - 1) as u32
                },
                |p| {
                    tree.profiles.push(base.profiles[p as usize].clone());
                    seed_profiles.push(p);
                    (seed_profiles.len() - 1) as u32
                },
                |a| {
                    tree.assets.push(base.assets[a as usize].clone());
                    seed_assets.push(a);
                    (seed_assets.len() - 1) as u32
                },
            );
            tree.nodes.push(n);
        }
        let fork = Some(Fork { base, roots, index });
        let mut d = Deriver::new(self.rs, self.params, self.budget, self.shared, tree, self.look_ids.clone(), fork);
        d.occluders = self.occluders;
        d.deadline = self.deadline;
        let ran = (|| {
            for (i, w) in roots.iter().enumerate() {
                d.work.push(Work { node: i as u32, ..w.clone() });
                while let Some(w) = d.work.pop() {
                    d.run(w)?;
                }
            }
            // What the group holds stays held until the end: count it in full.
            d.charge_memory(d.tree.nodes[0].span)
        })();
        if let Err(e) = ran {
            return Err((e, std::mem::take(&mut d.tree.printed)));
        }
        d.release();
        Ok(Sub {
            tree: d.tree,
            warnings: d.warnings,
            warned: d.warned,
            seed_polys,
            seed_profiles,
            seed_assets,
            looks_base: base.looks.len() as u32,
            local_labels: d.local_labels,
        })
    }
}

/// The groups of phase two between being derived and being stitched in: each is stitched
/// once all groups before it are, by whichever worker finds it next.
struct Merge<'m, 'r> {
    /// Derived groups waiting for those before them, by index.
    ready: std::sync::Mutex<std::collections::BTreeMap<usize, GroupResult>>,
    /// The main deriver, with the groups before `next` stitched in.
    main: std::sync::Mutex<Stitcher<'m, 'r>>,
}

/// The main deriver while phase two stitches groups into it.
struct Stitcher<'m, 'r> {
    d: &'m mut Deriver<'r>,
    /// The index of the next group to stitch.
    next: usize,
    /// The first error in pending order, once met (later groups are then dropped).
    err: Option<Diagnostic>,
}

impl Merge<'_, '_> {
    /// Hands in a derived group and stitches what is ready, unless another worker is at
    /// it (then looks again once it has let go, since a group may have come in meanwhile).
    fn offer(&self, index: usize, r: GroupResult, groups: &[&[Work]]) {
        lock(&self.ready).insert(index, r);
        while let Ok(mut st) = self.main.try_lock() {
            st.drain(&self.ready, groups);
            let next = st.next;
            drop(st);
            if !lock(&self.ready).contains_key(&next) {
                break;
            }
        }
    }
}

impl Stitcher<'_, '_> {
    /// Stitches the ready groups that follow the stitched ones, in pending order. At the
    /// first failed group, writes the prints it made before its error (those of the groups
    /// before it were written as they were stitched) and keeps its error.
    fn drain(&mut self, ready: &std::sync::Mutex<std::collections::BTreeMap<usize, GroupResult>>, groups: &[&[Work]]) {
        loop {
            let Some(r) = lock(ready).remove(&self.next) else { return };
            let roots = groups[self.next];
            self.next += 1;
            if self.err.is_some() {
                continue;
            }
            match r {
                Ok(sub) => self.d.stitch(roots, sub),
                Err((e, printed)) => {
                    if let Some(p) = self.d.printer {
                        printed.iter().for_each(|l| (p.0)(l));
                    }
                    self.err = Some(e);
                }
            }
        }
    }
}

impl<'r> Deriver<'r> {
    /// Derives the groups of pending subtrees on `threads` workers, each taking the next
    /// group in pending order, and stitches each into the tree as soon as those before it
    /// are in, so that besides the tree only the few groups derived ahead of the
    /// stitching are held (not a second copy of the whole tree). The first error in
    /// pending order wins, after the prints one thread would have written before it:
    /// those of the groups before it, then its own up to the error.
    fn derive_and_stitch(&mut self, groups: &[&[Work]], threads: usize) -> Result<(), Diagnostic> {
        let t = &self.tree;
        let base = ShapeTree {
            nodes: t.nodes.clone(),
            polys: t.polys.clone(),
            profiles: t.profiles.clone(),
            assets: t.assets.clone(),
            looks: t.looks.clone(),
            symbols: t.symbols.clone(),
            ..ShapeTree::default()
        };
        let look_ids = self.look_ids.clone();
        let ctx = ForkCtx {
            rs: self.rs,
            params: self.params,
            budget: self.budget,
            shared: self.shared,
            occluders: self.occluders,
            look_ids: &look_ids,
            base: &base,
            deadline: self.deadline,
        };
        let taken = AtomicUsize::new(0);
        let merge = Merge {
            ready: std::sync::Mutex::new(std::collections::BTreeMap::new()),
            main: std::sync::Mutex::new(Stitcher { d: self, next: 0, err: None }),
        };
        let worker = || loop {
            let i = taken.fetch_add(1, Ordering::Relaxed);
            // Past a failed group nothing more is needed (all before it are taken).
            if i >= groups.len() || ctx.shared.first_err.load(Ordering::Relaxed) < i {
                break;
            }
            let r = ctx.derive_group(i, groups[i]);
            if r.is_err() {
                ctx.shared.first_err.fetch_min(i, Ordering::Relaxed);
            }
            merge.offer(i, r, groups);
        };
        rayon::scope(|s| {
            for _ in 1..threads {
                s.spawn(|_| worker());
            }
            worker();
        });
        let mut st = lock(&merge.main);
        st.drain(&merge.ready, groups);
        st.err.take().map_or(Ok(()), Err)
    }

    /// Stitches a derived group into the tree after the nodes already there: its roots'
    /// final state into the pending nodes, its nodes copied (each chunk of its arena freed
    /// once copied), its geometry, looks and labels mapped to the tree's ids, its warnings
    /// after the existing ones, its prints written (or kept) after the earlier ones.
    fn stitch(&mut self, roots: &[Work], mut sub: Sub) {
        let nodes = std::mem::take(&mut sub.tree.nodes);
        let map = self.remap(roots, &mut sub, self.tree.nodes.len() as u32);
        for (i, w) in roots.iter().enumerate() {
            let mut m = nodes[i];
            map.fix(&mut m);
            let dst = &mut self.tree.nodes[w.node as usize];
            dst.scope = m.scope;
            dst.geom = m.geom;
            dst.look = m.look;
            dst.label = m.label;
            dst.flags = m.flags;
            dst.first_child = m.first_child;
            dst.child_count = m.child_count;
        }
        let mut skip = roots.len();
        for chunk in nodes.into_chunks() {
            let from = skip.min(chunk.len());
            skip -= from;
            self.tree.nodes.extend_mapped(&chunk[from..], |n| map.fix(n));
        }
    }
    /// Moves a derived group's geometry, prints and warnings into the tree and returns how
    /// its ids map to the tree's, its new nodes going from `off` on.
    fn remap<'a>(&mut self, roots: &'a [Work], sub: &mut Sub, off: u32) -> Remap<'a> {
        let t = &mut sub.tree;
        let (np, nq) = (sub.seed_polys.len(), sub.seed_profiles.len());
        let map = Remap {
            roots,
            k: roots.len() as u32,
            off,
            poly_off: self.tree.polys.len() as u32,
            seed_polys: std::mem::take(&mut sub.seed_polys),
            profile_off: self.tree.profiles.len() as u32,
            seed_profiles: std::mem::take(&mut sub.seed_profiles),
            assets: std::mem::take(&mut t.assets)
                .into_iter()
                .enumerate()
                .map(|(i, a)| match sub.seed_assets.get(i) {
                    Some(&id) => id,
                    None => match self.tree.assets.iter().position(|p| *p == a) {
                        Some(id) => id as u32,
                        None => {
                            self.tree.assets.push(a);
                            (self.tree.assets.len() - 1) as u32
                        }
                    },
                })
                .collect(),
            looks_base: sub.looks_base,
            looks: t.looks[sub.looks_base as usize..].iter().map(|l| self.look_id(l.clone())).collect(),
            labels: (0..=sub.local_labels)
                .map(|i| if i == 0 { 0 } else { self.tree.symbols.intern(t.symbols.name(i)) })
                .collect(),
        };
        self.tree.polys.extend(std::mem::take(&mut t.polys).into_iter().skip(np));
        self.tree.profiles.extend(std::mem::take(&mut t.profiles).into_iter().skip(nq));
        let reports = std::mem::take(&mut t.reports);
        self.tree.reports.extend(reports.into_iter().map(|r| Reported { node: map.id(r.node), ..r }));
        self.write_prints(std::mem::take(&mut t.printed));
        for w in std::mem::take(&mut sub.warnings) {
            let key = warn_key(&w);
            let n = sub.warned.get(&key).copied().unwrap_or(1);
            match self.warned.entry(key) {
                std::collections::hash_map::Entry::Occupied(mut e) => *e.get_mut() += n,
                std::collections::hash_map::Entry::Vacant(e) => {
                    e.insert(n);
                    self.warnings.push(w);
                }
            }
        }
        map
    }

    /// Writes the prints of a group being stitched in, or keeps them.
    fn write_prints(&mut self, lines: Vec<String>) {
        match self.printer {
            Some(p) => lines.iter().for_each(|l| (p.0)(l)),
            None => self.tree.printed.extend(lines),
        }
    }

    /// A line `print(…)` made: written at once by the main deriver, kept by a subtree
    /// deriver until its group is stitched in. What waits is bounded by the cap on all
    /// prints, which is counted here for every line so that it fails alike on any thread
    /// count.
    pub(super) fn print_line(&mut self, line: String, span: Span) -> Result<(), Diagnostic> {
        let cap = self.budget.max_memory / 4;
        let n = line.len() + 1;
        if self.shared.printed.fetch_add(n, Ordering::Relaxed) + n > cap {
            return Err(Diagnostic::error(
                Code::BudgetMemory,
                span,
                format!("the prints add up to more than {}", fmt_bytes(cap)),
            )
            .with_label("while printing this")
            .with_help(format!(
                "rule chain: {}; prints may take a quarter of --max-memory; raise it if this is intended",
                self.chain(self.current)
            )));
        }
        match (self.fork.is_none(), self.printer) {
            (true, Some(p)) => (p.0)(&line),
            _ => self.tree.printed.push(line),
        }
        Ok(())
    }

    /// Interns a label: into the tree's table, or for a subtree deriver into its own
    /// (marked [`LOCAL`]).
    pub(super) fn intern_label(&mut self, name: &str, span: Span) -> Result<u32, Diagnostic> {
        let known = self.tree.symbols.len();
        let id = self.tree.symbols.intern(name);
        if self.tree.symbols.len() > known {
            // The name is held twice (table and map) besides the bookkeeping.
            self.note_bytes(2 * name.len() + 64, span)?;
        }
        if self.fork.is_none() || id == 0 {
            return Ok(id);
        }
        self.local_labels = self.local_labels.max(id);
        Ok(id | LOCAL)
    }

    /// Records a warning once per place.
    pub(super) fn warn(&mut self, d: Diagnostic) {
        let n = self.warned.entry(warn_key(&d)).or_insert(0);
        *n += 1;
        if *n == 1 {
            self.warnings.push(d);
        }
    }

    fn run(&mut self, w: Work) -> Result<(), Diagnostic> {
        let node = self.tree.nodes[w.node as usize];
        self.current = w.node;
        self.current_depth = node.depth;
        self.hash = w.hash;
        self.twin = w.twin;
        self.rng = mix(w.hash ^ 0x5EED);
        self.tree.nodes[w.node as usize].first_child = self.tree.nodes.len() as u32;
        let rule = &self.rs.rules[w.rule as usize];
        let mut st = State { scope: node.scope, geom: node.geom, look: node.look, label: node.label };
        let frame = Frame {
            args: &w.args,
            index: 0.0,
            count: 0.0,
            angle: 0.0,
            prev: node.scope,
            rule_sym: rule.sym,
            own: true,
        };
        let consumed = self.body(&rule.body, &mut st, frame)?;
        let n = &mut self.tree.nodes[w.node as usize];
        n.scope = st.scope;
        n.geom = st.geom;
        n.look = st.look;
        n.label = st.label;
        if !consumed {
            n.flags |= flags::TERMINAL;
            self.note_mesh(w.node)?;
        }
        Ok(())
    }

    /// Counts a terminal's mesh, if it is simple and new, against the memory budget.
    fn note_mesh(&mut self, id: u32) -> Result<(), Diagnostic> {
        let Some(count) = &self.shared.meshes else { return Ok(()) };
        let n = &self.tree.nodes[id as usize];
        if super::charge::simple_key(&n.geom).is_none() {
            return Ok(());
        }
        let uv = self.tree.looks[n.look as usize].uv_scale;
        let Some((fp, bytes)) = super::charge::simple_mesh_charge(&n.geom, n.scope.size, uv) else { return Ok(()) };
        if !self.meshes_seen.insert(fp) || !count.seen.lock().unwrap_or_else(|e| e.into_inner()).insert(fp) {
            return Ok(());
        }
        // Its fingerprint is held too (16 bytes, less than the node the mesher counts).
        let total = count.bytes.fetch_add(bytes + 16, Ordering::Relaxed) + bytes + 16;
        if total > self.budget.max_memory {
            return Err(Diagnostic::error(
                Code::BudgetMemory,
                n.span,
                format!("the model needs more than {} of memory (unique meshes)", fmt_bytes(self.budget.max_memory)),
            )
            .with_label("while making this shape")
            .with_help(format!(
                "rule chain: {}; shapes of many different sizes each need a mesh of their own; \
                 raise the limit with --max-memory if this is intended",
                self.chain(id)
            )));
        }
        Ok(())
    }

    /// Makes a child node of the current node from a shape state.
    pub(super) fn emit(&mut self, st: &State, target: Target, args: Vec<Value>, span: Span) -> Result<(), Diagnostic> {
        let parent = self.current;
        let id = self.tree.nodes.len() as u32;
        let pdepth = self.current_depth as u32;
        debug_assert_eq!(self.tree.nodes[parent as usize].depth, self.current_depth);
        if self.tree.nodes.len() >= self.limit {
            self.refill(span)?;
        }
        if pdepth + 1 > self.budget.max_depth {
            return Err(Diagnostic::error(
                Code::BudgetDepth,
                span,
                format!("the shape tree grew deeper than {} levels", self.budget.max_depth),
            )
            .with_label("recursing here")
            .with_help(format!(
                "rule chain: {}; a recursive rule needs a case that stops it (or raise --max-depth)",
                self.chain(parent)
            )));
        }
        if !fits_f32(&st.scope) {
            return Err(Diagnostic::error(
                Code::NonFinite,
                span,
                "this shape's position, size or area is beyond what a model can hold (±3.4e38 in f32)",
            )
            .with_label("made here")
            .with_help(format!(
                "rule chain: {}; a size or translation grew past the range of 32-bit floats",
                self.chain(parent)
            )));
        }
        let (name, fl) = match target {
            Target::Rule(r) => (self.rs.rules[r as usize].sym, flags::RULE),
            Target::Terminal(sym) => (sym, flags::TERMINAL),
        };
        let p = &mut self.tree.nodes[parent as usize];
        let ordinal = p.child_count;
        p.child_count += 1;
        debug_assert_eq!(p.first_child + ordinal, id, "children of a node are contiguous");
        self.tree.nodes.push(Node {
            name,
            label: st.label,
            look: st.look,
            parent,
            first_child: id + 1,
            child_count: 0,
            span,
            depth: (pdepth + 1) as u16,
            flags: fl,
            scope: st.scope,
            geom: st.geom,
        });
        match target {
            Target::Rule(r) => {
                let hash = mix(self.hash ^ mix(((ordinal as u64) << 32) | name as u64));
                let twin = self.occluders.map_or(occlusion::NO_TWIN, |o| o.child_twin(self.twin, ordinal, name));
                self.work.push(Work { node: id, rule: r, args, hash, twin });
            }
            Target::Terminal(_) => self.note_mesh(id)?,
        }
        Ok(())
    }

    /// Takes up to [`BUDGET_CHUNK`] more shapes from the shared budget; fails when it is
    /// spent. With one deriver at a time this fails exactly when the tree already holds
    /// `max_shapes` nodes.
    #[cold]
    fn refill(&mut self, span: Span) -> Result<(), Diagnostic> {
        if let Some(f) = &self.fork {
            if self.shared.first_err.load(Ordering::Relaxed) < f.index {
                return Err(cancelled());
            }
        }
        self.check_deadline(span)?;
        self.charge_memory(span)?;
        let max = self.budget.max_shapes;
        let g = |n: usize| grant((max - n) as u64, BUDGET_CHUNK as u64) as usize;
        let take = |n: usize| (n < max).then(|| n + g(n));
        match self.shared.shapes.fetch_update(Ordering::Relaxed, Ordering::Relaxed, take) {
            Ok(n) => {
                self.limit = self.tree.nodes.len() + g(n);
                Ok(())
            }
            Err(_) => Err(Diagnostic::error(
                Code::BudgetShapes,
                span,
                format!("the derivation made more than {} shapes", self.budget.max_shapes),
            )
            .with_label("while making this shape")
            .with_help(format!(
                "rule chain: {}; raise the limit with --max-shapes if this is intended",
                self.chain(self.current)
            ))),
        }
    }

    /// Gives the shapes and steps this deriver reserved but did not use back to the
    /// shared budgets.
    fn release(&mut self) {
        let unused = self.limit.saturating_sub(self.tree.nodes.len());
        self.shared.shapes.fetch_sub(unused, Ordering::Relaxed);
        self.limit = self.tree.nodes.len();
        self.shared.steps.fetch_sub(self.steps_left, Ordering::Relaxed);
        self.steps_left = 0;
        self.shared.work.fetch_sub(self.work_left, Ordering::Relaxed);
        self.work_left = 0;
    }

    /// Counts `n` pieces of work (see [`Budget::max_work`]) for the operation at `span`.
    #[inline]
    pub(super) fn work(&mut self, n: u64, span: Span) -> Result<(), Diagnostic> {
        if self.work_left >= n {
            self.work_left -= n;
            return Ok(());
        }
        self.refill_work(n, span)
    }

    /// Takes more pieces of work from the shared budget (and looks at the clock); fails
    /// when the budget is spent or the deadline has passed.
    #[cold]
    fn refill_work(&mut self, n: u64, span: Span) -> Result<(), Diagnostic> {
        if let Some(f) = &self.fork {
            if self.shared.first_err.load(Ordering::Relaxed) < f.index {
                return Err(cancelled());
            }
        }
        self.check_deadline(span)?;
        let max = self.budget.max_work();
        let want = n - self.work_left;
        let take =
            |done: u64| (done.saturating_add(want) <= max).then(|| done + want + grant(max - done - want, STEP_CHUNK));
        match self.shared.work.fetch_update(Ordering::Relaxed, Ordering::Relaxed, take) {
            Ok(done) => {
                // `want` covered what `work_left` lacked of `n`: what is left is the grant.
                self.work_left = grant(max - done - want, STEP_CHUNK);
                Ok(())
            }
            Err(_) => Err(Diagnostic::error(
                Code::BudgetWork,
                span,
                format!("the derivation made more than {max} pieces (kept or dropped)"),
            )
            .with_label("while laying out the pieces of this")
            .with_help(format!(
                "rule chain: {}; every piece a split, repeat, comp or radial makes counts, also one too \
                 small to keep (with a polygon's corners for cutting it), up to {WORK_PER_SHAPE} × --max-shapes; \
                 raise --max-shapes if this is intended",
                self.chain(self.current)
            ))),
        }
    }

    /// Fails once the derivation's deadline has passed.
    fn check_deadline(&self, span: Span) -> Result<(), Diagnostic> {
        match self.deadline {
            Some(t) if std::time::Instant::now() >= t => {
                Err(Diagnostic::error(Code::BudgetTime, span, "the derivation ran past its time limit")
                    .with_label("while deriving this")
                    .with_help(format!(
                        "rule chain: {}; a rule that makes millions of pieces (or copies of copies) takes long",
                        self.chain(self.current)
                    )))
            }
            _ => Ok(()),
        }
    }

    /// The bytes this deriver's arena holds: nodes, polygons (their points) and labels
    /// (prints are capped on their own). An estimate from lengths, cheap enough to take every [`BUDGET_CHUNK`]
    /// shapes.
    fn bytes_held(&self) -> usize {
        let t = &self.tree;
        let poly = std::mem::size_of::<crate::geom::Polygon>();
        t.nodes.len() * std::mem::size_of::<Node>() + t.polys.len() * poly + self.extra_bytes
    }

    /// Brings this deriver's share of the memory budget up to date; fails when all
    /// derivers together hold more than `max_memory`.
    #[cold]
    pub(super) fn charge_memory(&mut self, span: Span) -> Result<(), Diagnostic> {
        let now = self.bytes_held();
        let total = if now >= self.reported_bytes {
            self.shared.bytes.fetch_add(now - self.reported_bytes, Ordering::Relaxed) + now - self.reported_bytes
        } else {
            self.shared.bytes.fetch_sub(self.reported_bytes - now, Ordering::Relaxed) - (self.reported_bytes - now)
        };
        self.reported_bytes = now;
        if total > self.budget.max_memory {
            return Err(Diagnostic::error(
                Code::BudgetMemory,
                span,
                format!(
                    "the derivation needs more than {} of memory (shapes, polygons and labels)",
                    fmt_bytes(self.budget.max_memory)
                ),
            )
            .with_label("while making this shape")
            .with_help(format!(
                "rule chain: {}; raise the limit with --max-memory if this is intended",
                self.chain(self.current)
            )));
        }
        Ok(())
    }

    /// Counts `n` bytes of labels; checks the budget once they add up to
    /// 64 KiB since the last check (nodes check it every [`BUDGET_CHUNK`] shapes). Small,
    /// because a subtree deriver may make only a few shapes.
    pub(super) fn note_bytes(&mut self, n: usize, span: Span) -> Result<(), Diagnostic> {
        self.extra_bytes += n;
        if self.bytes_held() > self.reported_bytes + (64 << 10) {
            self.charge_memory(span)?;
        }
        Ok(())
    }

    /// Takes more user-function calls from the shared step budget.
    #[cold]
    pub(super) fn refill_steps(&mut self, call: &Expr, func: &str) -> Result<(), Diagnostic> {
        let max = self.budget.max_steps;
        let take = |n: u64| (n < max).then(|| n + grant(max - n, STEP_CHUNK));
        match self.shared.steps.fetch_update(Ordering::Relaxed, Ordering::Relaxed, take) {
            Ok(n) => {
                self.steps_left = grant(max - n, STEP_CHUNK);
                Ok(())
            }
            Err(_) => {
                let chain = format!("rule chain: {}; ", self.chain(self.current));
                Err(expr::steps_spent(call, func, max, &chain))
            }
        }
    }

    /// The chain of rule names from the root to a node, for budget messages (through
    /// the first-phase tree for a subtree deriver).
    fn chain(&self, mut id: u32) -> String {
        let Some(f) = &self.fork else { return self.tree.chain(id) };
        let mut names = Vec::new();
        loop {
            let n = &self.tree.nodes[id as usize];
            names.push(f.base.symbols.name(n.name).to_string());
            if n.parent == u32::MAX {
                break;
            }
            id = n.parent;
        }
        let mut up = f.base.nodes[f.roots[id as usize].node as usize].parent;
        while up != u32::MAX {
            let n = &f.base.nodes[up as usize];
            names.push(f.base.symbols.name(n.name).to_string());
            up = n.parent;
        }
        names.reverse();
        fold_chain(&names)
    }

    /// The next number of the current shape's random generator, in [0, 1).
    pub(super) fn next_rand(&mut self) -> f64 {
        self.rng = mix(self.rng);
        (self.rng >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// World-space bounds of the geometry under a node (its terminals' scopes), or of
/// its own scope when it has no terminals.
pub fn subtree_bounds(tree: &ShapeTree, id: u32) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut stack = vec![id];
    let mut any = false;
    while let Some(n) = stack.pop() {
        let node = &tree.nodes[n as usize];
        if node.is_terminal() && node.flags & flags::DELETED == 0 {
            let (a, b) = node.scope.world_bounds();
            lo = lo.min(a);
            hi = hi.max(b);
            any = true;
        }
        stack.extend(node.children());
    }
    if any {
        (lo, hi)
    } else {
        tree.nodes[id as usize].scope.world_bounds()
    }
}

/// True when a scope can be meshed in f32: its position, its size, and the areas of its
/// faces (the products of two sizes, which meshing computes) are finite.
fn fits_f32(s: &Scope) -> bool {
    let z = s.size.as_dvec3();
    let areas = [z.x * z.y, z.y * z.z, z.x * z.z];
    let far = (s.origin + s.size).is_finite();
    s.origin.is_finite()
        && s.size.is_finite()
        && s.rot.is_finite()
        && far
        && areas.iter().all(|a| a.abs() <= f32::MAX as f64)
}

#[cfg(test)]
mod tests {
    //! The shared-out derivation against one arena grown by a single deriver.
    use super::*;
    use crate::eval::report;

    /// Every output a derivation has, prints sorted (their order follows the arena's).
    fn outputs(d: &Derivation) -> (String, String, Vec<String>, Vec<String>, Vec<u8>) {
        let json = serde_json::to_string(&report::to_json(&d.tree)).expect("json");
        let warnings = d.warnings.iter().map(|w| format!("{}: {}", w.code, w.message)).collect();
        let mut printed = d.tree.printed.clone();
        printed.sort();
        let (scene, _) = crate::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
        let eopts = crate::export::ExportOptions::default().with_textures(crate::export::TextureMode::None);
        let glb = crate::export::to_glb_bytes(&scene, &eopts).expect("exports");
        (json, report::to_text(&d.tree), warnings, printed, glb)
    }

    fn check(c: &crate::driver::Compiled, ov: &super::super::Overrides, seed: u64, what: &str) {
        let p = c.params(ov).ok().expect("params");
        let run = |split: Split, threads| {
            let opts = DeriveOptions { seed, threads, ..Default::default() };
            derive_split(&c.ruleset, &p, &opts, split).unwrap_or_else(|e| panic!("{what}: {e:?}"))
        };
        let one_arena = outputs(&run(Split { frontier: usize::MAX, max_groups: 1 }, 1));
        for split in [SPLIT, Split { frontier: 1, max_groups: 3 }, Split { frontier: 2, max_groups: usize::MAX }] {
            for threads in [1, 2] {
                let got = outputs(&run(split, threads));
                assert!(got.0 == one_arena.0, "{what}: JSON differs ({split:?}, {threads} threads)");
                assert!(got.1 == one_arena.1, "{what}: text differs ({split:?}, {threads} threads)");
                assert_eq!(got.2, one_arena.2, "{what}: warnings differ ({split:?}, {threads} threads)");
                assert_eq!(got.3, one_arena.3, "{what}: prints differ ({split:?}, {threads} threads)");
                assert!(got.4 == one_arena.4, "{what}: .glb differs ({split:?}, {threads} threads)");
            }
        }
    }

    fn compile(src: &str) -> crate::driver::Compiled {
        crate::driver::compile_str("<split>", src, std::path::Path::new("."))
            .unwrap_or_else(|f| panic!("{:?}", f.diagnostics))
    }

    #[test]
    fn shared_out_derivations_match_one_arena() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for rel in [
            "examples/kiosk.fnt",
            "examples/minaret.fnt",
            "examples/temple.fnt",
            "rules/shadirvan.fnt",
            "examples/hidden_windows.fnt",
        ] {
            let c = crate::driver::compile_file(&root.join(rel)).ok().expect("compiles");
            check(&c, &Default::default(), 0, rel);
            for pr in &c.ruleset.presets {
                let ov = super::super::Overrides { preset: Some(pr.name.clone()), ..Default::default() };
                check(&c, &ov, 0, &format!("{rel} --preset {}", pr.name));
            }
        }
        let mixed = compile(
            "@StartRule
Lot --> rect(12, 12) split(x) { { 1: Row }* }
Row --> label(\"row\") split(z) { { 1: Cell }* }
Cell --> 25%: extrude(rand(1, 5)) color(\"#aa3322\") label(\"tall\") Tall
         25%: revolve(0.5, 0, 0.3, 0.5, 0.2, 1) material(\"stone\", 2) Urn
         25%: split(x) { 0.75: Left | ~1: Mid | 0.75: Right }
         else: print(\"cell\") label(\"odd\") color(\"#112233\") NIL
Left --> color(\"#00ff00\") extrude(1) comp(f) { top: Roof | side: Side }
Roof --> roof_pyramid(30)
",
        );
        for seed in [0, 1, 2] {
            check(&mixed, &Default::default(), seed, "mixed");
        }
        // Pending shapes that hold a revolve profile or an asset (copied into the
        // subtree's arena and mapped back).
        let dir = std::env::temp_dir().join(format!("fnt-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let kiosk = crate::driver::compile_file(&root.join("examples/kiosk.fnt")).ok().expect("compiles");
        let p = kiosk.params(&Default::default()).ok().expect("params");
        let d = derive(&kiosk.ruleset, &p, &DeriveOptions::default()).expect("derives");
        let (scene, _) = crate::mesher::mesh(&d.tree, &Default::default()).expect("meshes");
        let eopts = crate::export::ExportOptions::default().with_textures(crate::export::TextureMode::None);
        std::fs::write(dir.join("kiosk.glb"), crate::export::to_glb_bytes(&scene, &eopts).expect("exports"))
            .expect("writes");
        std::fs::write(
            dir.join("held.fnt"),
            "@StartRule
Lot --> rect(8, 2) split(x) { { 1: Slot }* }
Slot --> split(x) { 0.5: revolve(0.5, 0, 0.2, 1) Urn | 0.5: s(1, 1, 1) i(\"kiosk.glb\") Kiosk }
Urn --> color(\"#aabbcc\") [ t(0, 1, 0) s('0.5, '1, '0.5) i(\"kiosk.glb\") Top ] Done
Kiosk --> color(\"#ccbbaa\") Done
",
        )
        .expect("writes");
        let held = crate::driver::compile_file(&dir.join("held.fnt")).unwrap_or_else(|f| panic!("{:?}", f.diagnostics));
        check(&held, &Default::default(), 0, "revolve and assets");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_remembered_look_is_of_the_look_it_was_made_from() {
        // One `color` with a literal runs on three looks: stone, none, and green (which
        // ends as the same red look as none). Its remembered result must follow the look.
        let c = compile(
            "@StartRule
Lot --> rect(3, 1) split(x) { 1: material(\"stone\") Paint | 1: Paint | 1: color(\"#00ff00\") Paint }
Paint --> color(\"#ff0000\") Done
",
        );
        let p = c.params(&Default::default()).ok().expect("params");
        for threads in [1, 2] {
            let opts = DeriveOptions { threads, ..Default::default() };
            let d = derive_split(&c.ruleset, &p, &opts, Split { frontier: 1, max_groups: 3 }).expect("derives");
            let ids: Vec<u32> = d.tree.terminals().iter().map(|&t| d.tree.nodes[t as usize].look).collect();
            let looks: Vec<&Look> = ids.iter().map(|&i| &d.tree.looks[i as usize]).collect();
            assert_eq!(looks.len(), 3);
            assert!(looks.iter().all(|l| l.color == [1.0, 0.0, 0.0]), "{threads} threads: all red");
            assert!(looks[0].texture.is_some(), "{threads} threads: the stone stays under the red");
            assert!(looks[1].texture.is_none() && looks[2].texture.is_none());
            assert_eq!(ids[1], ids[2], "{threads} threads: equal looks share an id");
        }
    }

    #[test]
    fn the_city_shared_out_matches_one_arena() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let c = crate::driver::compile_file(&root.join("examples/city.fnt")).ok().expect("compiles");
        check(&c, &Default::default(), 0, "city");
    }
}
