"""fnt: a shape-grammar compiler, from Python.

Load a ``.fnt`` rule file, look at its parameters, build a model with a preset and attr
values, and take the result as ``.glb`` bytes, a file, a shape tree or NumPy meshes::

    >>> import fnt
    >>> rules = fnt.load("rules/shadirvan.fnt")
    >>> [p.name for p in rules.params][:3]
    >>> model = rules.build("ottoman", set={"column_count": 6}, seed=1)
    >>> model.save("shadirvan.glb")
    >>> meshes = model.meshes()          # instances explicit: mesh + 4x4 transforms

The bytes are the same as ``fnt build`` writes for the same input, for any thread count.
Every failure raises :class:`FntError`, whose ``str()`` is the report ``fnt`` prints and
whose ``diagnostics`` hold each problem's code and place. ``Rules`` and ``Model`` are
immutable, safe to share between threads (a build releases the GIL) and picklable: a
pickle holds where the rules came from and the build's arguments, and unpickling loads
and builds again.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _fnt

__all__ = [
    "Diagnostic",
    "FntError",
    "Material",
    "Merged",
    "Mesh",
    "Model",
    "Param",
    "Part",
    "Preset",
    "Rules",
    "Stats",
    "TestResult",
    "WriteStats",
    "load",
    "loads",
]

__version__ = "0.1.0"

PathLike = Union[str, "os.PathLike[str]"]

#: The largest file a load reads (a rule file, an import, an asset), as ``--max-read-bytes``.
DEFAULT_MAX_READ_BYTES: int = _fnt.DEFAULT_MAX_READ_BYTES
#: The most threads a build may use.
MAX_THREADS: int = _fnt.MAX_THREADS


@dataclass(frozen=True)
class Diagnostic:
    """One problem: its code (``fnt::range``), severity, message and place.

    ``line`` and ``column`` are 1-based; ``span`` is the byte range ``(start, end)`` in
    ``file``. All four are ``None`` for a problem with no place in a source (a bad
    argument, an unreadable file).
    """

    code: str
    severity: str
    message: str
    file: Optional[str] = None
    line: Optional[int] = None
    column: Optional[int] = None
    end_line: Optional[int] = None
    end_column: Optional[int] = None
    span: Optional[Tuple[int, int]] = None
    label: Optional[str] = None
    help: Optional[str] = None

    @classmethod
    def _from_json(cls, d: Mapping[str, Any]) -> "Diagnostic":
        span = d.get("span")
        return cls(
            code=d["code"],
            severity=d["severity"],
            message=d["message"],
            file=d.get("file"),
            line=d.get("line"),
            column=d.get("column"),
            end_line=d.get("end_line"),
            end_column=d.get("end_column"),
            span=tuple(span) if span is not None else None,  # type: ignore[arg-type]
            label=d.get("label"),
            help=d.get("help"),
        )


def _diagnostics(text: str) -> List[Diagnostic]:
    return [Diagnostic._from_json(d) for d in json.loads(text)]


class FntError(ValueError):
    """A rule file, an argument or a build failed.

    ``str(error)`` is the report ``fnt`` prints (miette's, without colour); ``diagnostics``
    lists each problem, errors first.
    """

    diagnostics: List[Diagnostic]

    def __init__(self, report: str, diagnostics: Union[str, Sequence[Diagnostic]] = "[]") -> None:
        super().__init__(report)
        self.report = report
        if isinstance(diagnostics, str):
            self.diagnostics = _diagnostics(diagnostics)
        else:
            self.diagnostics = list(diagnostics)

    def __str__(self) -> str:
        return self.report

    def __reduce__(self) -> Any:
        return (FntError, (self.report, list(self.diagnostics)))


def _bad(message: str, code: str = "fnt::bad_value") -> FntError:
    try:
        _fnt.raise_error(code, message)
    except FntError as e:
        return e
    return FntError(message)


@dataclass(frozen=True)
class Param:
    """One attr of the parameter panel, in display order (``fnt params --json``)."""

    name: str
    #: ``"number"``, ``"boolean"`` or ``"string"`` (``None`` if the default cannot be computed).
    type: Optional[str]
    default: Union[float, bool, str, None]
    #: ``@Range(lo, hi)``.
    range: Optional[Tuple[float, float]]
    #: ``@Enum(...)`` values.
    choices: Optional[Tuple[Union[float, bool, str], ...]]
    description: Optional[str]
    #: ``@Group``; ``None`` for the general section.
    group: Optional[str]
    order: Optional[float]
    #: ``@Hidden``: left out of panels, still settable.
    hidden: bool


@dataclass(frozen=True)
class Preset:
    """A ``preset`` block: its name and the values it sets."""

    name: str
    set: Dict[str, Union[float, bool, str]]


@dataclass(frozen=True)
class TestResult:
    """The outcome of one ``test`` block."""

    name: str
    passed: bool
    failures: List[Diagnostic]
    #: The failures as ``fnt test`` prints them.
    report: str


@dataclass(frozen=True)
class Stats:
    """Counts of a model."""

    shapes: int
    terminals: int
    unique_meshes: int
    #: Triangles drawn, counting each instance.
    triangles: int
    vertices: int
    scene_nodes: int
    materials: int


@dataclass(frozen=True)
class WriteStats:
    """What :meth:`Model.save` wrote."""

    nodes: int
    meshes: int
    triangles: int
    unique_triangles: int
    bytes: int


@dataclass(frozen=True)
class Material:
    """A PBR metallic-roughness material (colours linear)."""

    name: str
    base_color: Tuple[float, float, float, float]
    metallic: float
    roughness: float
    emissive: Tuple[float, float, float]
    #: The procedural texture (``"marble2"``), if any.
    texture: Optional[str]
    #: The material uses an image file as its base colour.
    image: bool


@dataclass(frozen=True)
class Part:
    """A shape that draws something: its label or rule name and the rule's ``file:line``."""

    name: str
    source: Optional[str]
    labelled: bool


@dataclass(frozen=True)
class Mesh:
    """One distinct mesh with one material, and every place it is drawn.

    ``positions`` and ``normals`` are ``(n, 3) float32``, ``uvs`` ``(n, 2) float32``,
    ``indices`` ``(m, 3) uint32`` (counter-clockwise seen from outside), in the mesh's own
    frame (metres, y up). ``transforms`` is ``(k, 4, 4) float32``: instance ``i`` is drawn at
    ``transforms[i] @ [x, y, z, 1]``; ``parts`` is ``(k,) uint32``, each instance's index into
    :attr:`Model.parts`.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    material: Material
    transforms: np.ndarray
    parts: np.ndarray


@dataclass(frozen=True)
class Merged:
    """Every triangle of a model in world space, in one mesh.

    Arrays as in :class:`Mesh`; ``part_ids`` is ``(n,) uint32`` (each vertex's index into
    :attr:`Model.parts`), ``material_ids`` ``(m,) uint32`` (each triangle's index into
    :attr:`Model.materials`).
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    part_ids: np.ndarray
    material_ids: np.ndarray


def _path(value: Any, what: str) -> str:
    if isinstance(value, (str, os.PathLike)):
        p = os.fspath(value)
        if isinstance(p, str):
            if "\0" in p:
                raise _bad(f"{what}: a path cannot contain a NUL character", "fnt::io")
            return p
    raise TypeError(f"{what}: expected a str or os.PathLike path, got {type(value).__name__}")


def _count(value: Any, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{what}: expected an int, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise _bad(f"{what} must be from {lo} to {hi}, got {value}")
    return value


_U64 = 2**64 - 1


def load(
    path: PathLike,
    *,
    root: Optional[PathLike] = None,
    allow: Sequence[PathLike] = (),
    max_read_bytes: int = DEFAULT_MAX_READ_BYTES,
) -> "Rules":
    """Loads, checks and compiles a rule file.

    The file, its imports and its assets may read only inside ``root`` (default: the rule
    file's folder) and the ``allow`` folders, each file at most ``max_read_bytes``: the
    command line's ``--root``, ``--allow-read`` and ``--max-read-bytes``. Raises
    :class:`FntError` when the file cannot be read or has errors.
    """
    p = _path(path, "path")
    r = None if root is None else _path(root, "root")
    if isinstance(allow, (str, os.PathLike)):
        raise TypeError("allow: expected a sequence of paths, got a single path")
    a = [_path(x, "allow") for x in allow]
    n = _count(max_read_bytes, "max_read_bytes", 1, _U64)
    # Absolute now, so that a pickle loads the same file from any working directory.
    ab = os.path.abspath
    origin = ("file", ab(p), None if r is None else ab(r), [ab(x) for x in a], n)
    return Rules._wrap(_fnt.load(p, r, a, n), origin)


def loads(source: str, *, name: str = "<string>", base_dir: Optional[PathLike] = None) -> "Rules":
    """Loads, checks and compiles rule text.

    ``name`` is what diagnostics call the text; imports and assets resolve relative to
    ``base_dir`` (default: the current directory) and may read only inside it.
    """
    if not isinstance(source, str):
        raise TypeError(f"source: expected a str, got {type(source).__name__}")
    if not isinstance(name, str):
        raise TypeError(f"name: expected a str, got {type(name).__name__}")
    base = os.getcwd() if base_dir is None else _path(base_dir, "base_dir")
    return Rules._wrap(_fnt.loads(source, name, base), ("text", name, source, os.path.abspath(base)))


def _restore_rules(origin: Tuple[Any, ...]) -> "Rules":
    if origin[0] == "file":
        _, path, root, allow, max_bytes = origin
        return Rules._wrap(_fnt.load(path, root, list(allow), max_bytes), origin)
    _, name, text, base_dir = origin
    return Rules._wrap(_fnt.loads(text, name, base_dir), origin)


def _attr_value(name: str, v: Any) -> Union[bool, float, str]:
    if isinstance(v, bool) or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        return v
    if isinstance(v, np.generic) and isinstance(v.item(), (bool, int, float, str)):
        return v.item()  # type: ignore[no-any-return]
    raise TypeError(f"set[{name!r}]: expected a bool, int, float or str, got {type(v).__name__}")


class Rules:
    """A checked, compiled rule file. Make one with :func:`load` or :func:`loads`."""

    __slots__ = ("_r", "_origin")

    def __init__(self) -> None:
        raise TypeError("make Rules with fnt.load(path) or fnt.loads(text)")

    @classmethod
    def _wrap(cls, r: Any, origin: Tuple[Any, ...]) -> "Rules":
        self = object.__new__(cls)
        object.__setattr__(self, "_r", r)
        object.__setattr__(self, "_origin", origin)
        return self

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Rules are immutable")

    def __reduce__(self) -> Any:
        return (_restore_rules, (self._origin,))

    def __repr__(self) -> str:
        return f"<fnt.Rules {self._origin[1]!r}>"

    @property
    def params(self) -> List[Param]:
        """The root file's attrs in display order: name, type, default, range or choices,
        description, group (as ``fnt params --json``)."""
        out = []
        for p in json.loads(self._r.params_json()):
            rng = p["range"]
            ch = p["choices"]
            out.append(
                Param(
                    name=p["name"],
                    type=p["type"],
                    default=p["default"],
                    range=(rng[0], rng[1]) if rng is not None else None,
                    choices=tuple(ch) if ch is not None else None,
                    description=p["description"],
                    group=p["group"],
                    order=p["order"],
                    hidden=p["hidden"],
                )
            )
        return out

    @property
    def presets(self) -> List[Preset]:
        """The presets, in file order."""
        return [Preset(name=p["name"], set=dict(p["set"])) for p in json.loads(self._r.presets_json())]

    def check(self) -> List[Diagnostic]:
        """The warnings of loading and checking (errors already raised in :func:`load`)."""
        return _diagnostics(self._r.check_json())

    def test(self, filter: Optional[str] = None) -> List[TestResult]:
        """Runs the ``test`` blocks (those whose names contain ``filter``), as ``fnt test``."""
        if filter is not None and not isinstance(filter, str):
            raise TypeError(f"filter: expected a str, got {type(filter).__name__}")
        return [
            TestResult(name=t["name"], passed=t["passed"], failures=_diagnostics(json.dumps(t["failures"])), report=t["report"])
            for t in json.loads(self._r.test_json(filter))
        ]

    def build(
        self,
        preset: Optional[str] = None,
        *,
        set: Mapping[str, Union[bool, int, float, str]] = {},
        seed: int = 0,
        threads: int = 0,
        max_depth: int = _fnt.DEFAULT_MAX_DEPTH,
        max_shapes: int = _fnt.DEFAULT_MAX_SHAPES,
        max_steps: int = _fnt.DEFAULT_MAX_STEPS,
        max_memory: int = _fnt.DEFAULT_MAX_MEMORY,
        max_vertices: int = _fnt.DEFAULT_MAX_VERTICES,
    ) -> "Model":
        """Builds the model: ``fnt build --preset PRESET --set name=value --seed SEED``.

        ``set`` maps attr names to values of the attr's type (``bool``, a number, ``str``),
        checked against ``@Range`` and ``@Enum`` before any work: a wrong type raises
        :class:`TypeError`, an unknown name or a value out of range :class:`FntError`.
        ``threads`` (0: one per core) never changes the result. The limits are the command
        line's ``--max-depth``, ``--max-shapes``, ``--max-steps``, ``--max-memory`` (bytes)
        and ``--max-vertices``. The GIL is released while the model is built.
        """
        args = _build_args(preset, set, seed, threads, max_depth, max_shapes, max_steps, max_memory, max_vertices)
        return Model._wrap(self._r.build(*args), self, args)


def _build_args(preset: Any, set: Any, seed: Any, threads: Any, *limits: Any) -> Tuple[Any, ...]:
    if preset is not None and not isinstance(preset, str):
        raise TypeError(f"preset: expected a str or None, got {type(preset).__name__}")
    if not isinstance(set, Mapping):
        raise TypeError(f"set: expected a mapping of attr names to values, got {type(set).__name__}")
    pairs = []
    for k, v in set.items():
        if not isinstance(k, str):
            raise TypeError(f"set: attr names are str, got {type(k).__name__}")
        pairs.append((k, _attr_value(k, v)))
    seed = _count(seed, "seed", 0, _U64)
    threads = _count(threads, "threads", 0, MAX_THREADS)
    names = ("max_depth", "max_shapes", "max_steps", "max_memory", "max_vertices")
    highs = (2**32 - 1, 2**63 - 1, _U64, 2**63 - 1, 2**63 - 1)
    checked = tuple(_count(v, n, 1, h) for v, n, h in zip(limits, names, highs))
    return (preset, pairs, seed, threads) + checked


def _rebuild_model(rules: Rules, args: Tuple[Any, ...]) -> "Model":
    return Model._wrap(rules._r.build(*args), rules, args)


class Model:
    """A built model. Make one with :meth:`Rules.build`."""

    __slots__ = ("_m", "_rules", "_args")

    def __init__(self) -> None:
        raise TypeError("make a Model with Rules.build()")

    @classmethod
    def _wrap(cls, m: Any, rules: Rules, args: Tuple[Any, ...]) -> "Model":
        self = object.__new__(cls)
        object.__setattr__(self, "_m", m)
        object.__setattr__(self, "_rules", rules)
        object.__setattr__(self, "_args", args)
        return self

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a Model is immutable")

    def __reduce__(self) -> Any:
        return (_rebuild_model, (self._rules, self._args))

    def __repr__(self) -> str:
        s = self.stats
        return f"<fnt.Model {s.triangles} triangles, {s.unique_meshes} meshes>"

    @property
    def rules(self) -> Rules:
        """The rules the model was built from."""
        return self._rules

    def glb(self) -> bytes:
        """The ``.glb`` file's bytes: what ``fnt build -o FILE.glb`` writes."""
        return self._m.glb()  # type: ignore[no-any-return]

    def save(self, path: PathLike) -> WriteStats:
        """Writes the model as ``fnt build -o PATH``: ``.glb`` or ``.gltf`` (with its
        ``.bin`` beside it) by the extension, atomically, never over a rule file."""
        return WriteStats(**json.loads(self._m.save(_path(path, "path"))))

    @property
    def stats(self) -> Stats:
        """Counts: shapes, terminals, distinct meshes, triangles, vertices, nodes, materials."""
        return Stats(**json.loads(self._m.stats_json()))

    @property
    def warnings(self) -> List[Diagnostic]:
        """Warnings of the build (an empty model, say)."""
        return _diagnostics(self._m.warnings_json())

    @property
    def printed(self) -> List[str]:
        """What the rules' ``print(...)`` calls wrote, in order."""
        return self._m.printed()  # type: ignore[no-any-return]

    def tree(self) -> Dict[str, Any]:
        """The shape tree as ``fnt tree --json`` prints it: each node a dict with ``rule``,
        ``label``, ``terminal``, ``scope`` (world ``origin``, ``axes``, ``size``) and
        ``children``."""
        return json.loads(self._m.tree_json())  # type: ignore[no-any-return]

    @property
    def materials(self) -> List[Material]:
        """The materials, indexed by :attr:`Merged.material_ids`."""
        return [
            Material(
                name=m["name"],
                base_color=tuple(m["base_color"]),  # type: ignore[arg-type]
                metallic=m["metallic"],
                roughness=m["roughness"],
                emissive=tuple(m["emissive"]),  # type: ignore[arg-type]
                texture=m["texture"],
                image=m["image"],
            )
            for m in json.loads(self._m.materials_json())
        ]

    @property
    def parts(self) -> List[Part]:
        """The shapes that draw something, depth-first: what part ids index."""
        return [Part(**p) for p in json.loads(self._m.parts_json())]

    def meshes(self) -> List[Mesh]:
        """Each distinct (mesh, material) with the world transforms of its instances.

        The instancing that ``EXT_mesh_gpu_instancing`` carries in the ``.glb`` is explicit
        here: draw ``mesh`` once per row of ``transforms``.
        """
        mats = self.materials
        return [
            Mesh(
                positions=g["positions"],
                normals=g["normals"],
                uvs=g["uvs"],
                indices=g["indices"],
                material=mats[g["material"]],
                transforms=g["transforms"],
                parts=g["parts"],
            )
            for g in self._m.meshes()
        ]

    def merged(self) -> Merged:
        """Every triangle in world space in one mesh, each vertex with its part id."""
        return Merged(**self._m.merged())

