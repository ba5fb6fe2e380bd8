"""Type stubs of the fnt package (see fnt/__init__.py and docs/python.md)."""

import os
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_MAX_READ_BYTES: int
MAX_THREADS: int

PathLike = Union[str, os.PathLike[str]]
AttrValue = Union[bool, int, float, str]

@dataclass(frozen=True)
class Diagnostic:
    code: str
    severity: str
    message: str
    file: Optional[str] = ...
    line: Optional[int] = ...
    column: Optional[int] = ...
    end_line: Optional[int] = ...
    end_column: Optional[int] = ...
    span: Optional[Tuple[int, int]] = ...
    label: Optional[str] = ...
    help: Optional[str] = ...

class FntError(ValueError):
    report: str
    diagnostics: List[Diagnostic]
    def __init__(self, report: str, diagnostics: Union[str, Sequence[Diagnostic]] = ...) -> None: ...

@dataclass(frozen=True)
class Param:
    name: str
    type: Optional[str]
    default: Union[float, bool, str, None]
    range: Optional[Tuple[float, float]]
    choices: Optional[Tuple[Union[float, bool, str], ...]]
    description: Optional[str]
    group: Optional[str]
    order: Optional[float]
    hidden: bool

@dataclass(frozen=True)
class Preset:
    name: str
    set: Dict[str, Union[float, bool, str]]

@dataclass(frozen=True)
class TestResult:
    name: str
    passed: bool
    failures: List[Diagnostic]
    report: str

@dataclass(frozen=True)
class Stats:
    shapes: int
    terminals: int
    unique_meshes: int
    triangles: int
    vertices: int
    scene_nodes: int
    materials: int

@dataclass(frozen=True)
class WriteStats:
    nodes: int
    meshes: int
    triangles: int
    unique_triangles: int
    bytes: int

@dataclass(frozen=True)
class Material:
    name: str
    base_color: Tuple[float, float, float, float]
    metallic: float
    roughness: float
    emissive: Tuple[float, float, float]
    texture: Optional[str]
    image: bool

@dataclass(frozen=True)
class Part:
    name: str
    source: Optional[str]
    labelled: bool

@dataclass(frozen=True)
class Mesh:
    positions: npt.NDArray[np.float32]
    normals: npt.NDArray[np.float32]
    uvs: npt.NDArray[np.float32]
    indices: npt.NDArray[np.uint32]
    material: Material
    transforms: npt.NDArray[np.float32]
    parts: npt.NDArray[np.uint32]

@dataclass(frozen=True)
class Merged:
    positions: npt.NDArray[np.float32]
    normals: npt.NDArray[np.float32]
    uvs: npt.NDArray[np.float32]
    indices: npt.NDArray[np.uint32]
    part_ids: npt.NDArray[np.uint32]
    material_ids: npt.NDArray[np.uint32]

class Scope(TypedDict):
    origin: List[float]
    axes: List[List[float]]
    size: List[float]

class TreeNode(TypedDict, total=False):
    rule: str
    label: Optional[str]
    terminal: bool
    scope: Scope
    children: List["TreeNode"]

def load(
    path: PathLike,
    *,
    root: Optional[PathLike] = None,
    allow: Sequence[PathLike] = (),
    max_read_bytes: int = ...,
) -> Rules: ...
def loads(source: str, *, name: str = "<string>", base_dir: Optional[PathLike] = None) -> Rules: ...

class Rules:
    @property
    def params(self) -> List[Param]: ...
    @property
    def presets(self) -> List[Preset]: ...
    def check(self) -> List[Diagnostic]: ...
    def test(self, filter: Optional[str] = None) -> List[TestResult]: ...
    def build(
        self,
        preset: Optional[str] = None,
        *,
        set: Mapping[str, AttrValue] = ...,
        seed: int = 0,
        threads: int = 0,
        max_depth: int = ...,
        max_shapes: int = ...,
        max_steps: int = ...,
        max_memory: int = ...,
        max_vertices: int = ...,
    ) -> Model: ...
    def __reduce__(self) -> Any: ...

class Model:
    @property
    def rules(self) -> Rules: ...
    def glb(self) -> bytes: ...
    def save(self, path: PathLike) -> WriteStats: ...
    @property
    def stats(self) -> Stats: ...
    @property
    def warnings(self) -> List[Diagnostic]: ...
    @property
    def printed(self) -> List[str]: ...
    def tree(self) -> TreeNode: ...
    @property
    def materials(self) -> List[Material]: ...
    @property
    def parts(self) -> List[Part]: ...
    def meshes(self) -> List[Mesh]: ...
    def merged(self) -> Merged: ...
    def __reduce__(self) -> Any: ...
