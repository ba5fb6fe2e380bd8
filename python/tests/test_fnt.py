"""The fnt package: every API, its errors, threads, pickling, NumPy shapes and dtypes, and
the same .glb bytes as the command line (target/release/fnt, run from here)."""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import fnt

REPO = Path(__file__).resolve().parents[2]
SHADIRVAN = REPO / "rules" / "shadirvan.fnt"
CITY = REPO / "examples" / "city.fnt"
CLI = Path(os.environ.get("FNT_BIN", REPO / "target" / "release" / "fnt"))

BOXES = """\
@Description("how many boxes")
@Range(1, 8)
attr n = 3
@Group("Shape")
attr h = 2
@Enum("red", "blue")
attr paint = "red"
attr solid = true

preset tall { h = 6 }

@StartRule
Lot --> rect(n * 3, 4) extrude(h) split(x) { ~1: Box }*
Box --> case paint == "red": color("#ff0000") Cell else: color("#0000ff") Cell
Cell --> print("cell") X

test "boxes" { expect count(X) >= 1 }
test "never" { expect count(X) == 0 }
"""


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    if not CLI.exists():
        pytest.fail(f"{CLI} is missing: run `cargo build --release` first (or set FNT_BIN)")
    return subprocess.run([str(CLI), *args], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def boxes() -> fnt.Rules:
    return fnt.loads(BOXES, name="boxes.fnt")


# --- loading and the panel --------------------------------------------------------------


def test_load_lists_the_params_of_the_shadirvan():
    rules = fnt.load(SHADIRVAN)
    names = [p.name for p in rules.params]
    assert "column_count" in names
    cc = next(p for p in rules.params if p.name == "column_count")
    assert cc.type == "number" and cc.default == 8
    assert [p.name for p in rules.presets][:2] == ["fatih", "ayasofya"]


def test_params_carry_range_choices_description_and_group(boxes):
    by = {p.name: p for p in boxes.params}
    assert by["n"].range == (1.0, 8.0) and by["n"].description == "how many boxes"
    assert by["paint"].choices == ("red", "blue") and by["paint"].type == "string"
    assert by["h"].group == "Shape" and by["n"].group is None
    assert by["solid"].type == "boolean" and by["solid"].default is True
    assert boxes.presets == [fnt.Preset(name="tall", set={"h": 6})]


def test_params_match_fnt_params_json():
    import json

    out = cli("params", "--json", str(SHADIRVAN), cwd=REPO)
    assert out.returncode == 0, out.stderr
    want = json.loads(out.stdout)["attrs"]
    got = fnt.load(SHADIRVAN).params
    assert [a["name"] for a in want] == [p.name for p in got]
    assert [a["default"] for a in want] == [p.default for p in got]
    assert [a["range"] and tuple(a["range"]) for a in want] == [p.range for p in got]


def test_check_returns_warnings_and_test_runs_the_test_blocks(boxes):
    warnings = boxes.check()
    assert [(w.code, w.severity, w.line) for w in warnings] == [("fnt::unused_attr", "warning", 8)]
    results = {t.name: t for t in boxes.test()}
    assert results["boxes"].passed and results["boxes"].failures == []
    assert not results["never"].passed
    assert results["never"].failures[0].code == "fnt::test_failed"
    assert "never" not in {t.name for t in boxes.test(filter="box")}


def test_rule_errors_raise_fnt_error_with_the_report_and_diagnostics():
    with pytest.raises(fnt.FntError) as e:
        fnt.loads("attr a = 1\n@StartRule\nLot --> extrude(b)\n", name="bad.fnt")
    err = e.value
    assert isinstance(err, ValueError)
    d = err.diagnostics[0]
    assert d.severity == "error" and d.file == "bad.fnt" and d.line == 3
    assert d.code.startswith("fnt::") and d.span is not None and d.span[0] < d.span[1]
    assert "bad.fnt:3" in str(err) and d.message in str(err)
    assert "\x1b[" not in str(err)


def test_a_missing_file_and_a_path_outside_the_root_raise(tmp_path):
    with pytest.raises(fnt.FntError, match="missing.fnt"):
        fnt.load(tmp_path / "missing.fnt")
    (tmp_path / "inner").mkdir()
    (tmp_path / "outer.fnt").write_text(BOXES)
    with pytest.raises(fnt.FntError) as e:
        fnt.load(tmp_path / "outer.fnt", root=tmp_path / "inner")
    assert e.value.diagnostics and "outer.fnt" in str(e.value)
    # An import that climbs out of the rule file's folder is refused, as by the CLI.
    (tmp_path / "inner" / "climb.fnt").write_text('import "../outer.fnt" as o\n' + BOXES)
    with pytest.raises(fnt.FntError):
        fnt.load(tmp_path / "inner" / "climb.fnt")
    cl = cli("check", str(tmp_path / "inner" / "climb.fnt"), cwd=REPO)
    assert cl.returncode == 1


def test_loads_confines_reads_to_base_dir(tmp_path):
    (tmp_path / "secret.fnt").write_text(BOXES)
    inner = tmp_path / "inner"
    inner.mkdir()
    with pytest.raises(fnt.FntError):
        fnt.loads('import "../secret.fnt" as s\n' + BOXES, base_dir=inner)


@pytest.mark.parametrize("bad", [None, 3, object(), ["a.fnt"]])
def test_wrong_argument_types_raise_type_error(bad):
    with pytest.raises(TypeError):
        fnt.load(bad)  # type: ignore[arg-type]


def test_closed_file_objects_and_nul_paths_do_not_crash(tmp_path):
    f = open(tmp_path / "x.fnt", "w")
    f.close()
    with pytest.raises(TypeError):
        fnt.load(f)  # type: ignore[arg-type]
    with pytest.raises(fnt.FntError):
        fnt.load("a\0b.fnt")
    with pytest.raises(TypeError):
        fnt.loads(b"attr a = 1")  # type: ignore[arg-type]


# --- building ---------------------------------------------------------------------------


def test_build_stats_tree_and_printed(boxes):
    m = boxes.build(set={"n": 4})
    s = m.stats
    assert s.triangles > 0 and s.unique_meshes >= 1 and s.terminals >= 1
    t = m.tree()
    assert t["rule"] == "Lot" and t["children"] and set(t["scope"]) == {"origin", "axes", "size"}
    # One line a box (4 × 3 m split into 1 m boxes), each with its place.
    assert m.printed == ["boxes.fnt:15:10: cell"] * 12
    assert m.warnings == []


def test_set_values_are_checked_before_any_work(boxes):
    with pytest.raises(TypeError):
        boxes.build(set={"n": [1]})  # type: ignore[dict-item]
    with pytest.raises(TypeError):
        boxes.build(set={1: 2})  # type: ignore[dict-item]
    with pytest.raises(TypeError):
        boxes.build(set=[("n", 1)])  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        boxes.build(7)  # type: ignore[arg-type]
    with pytest.raises(fnt.FntError, match="within"):
        boxes.build(set={"n": 99})
    with pytest.raises(fnt.FntError) as e:
        boxes.build(set={"paint": "green"})
    assert e.value.diagnostics[0].code == "fnt::bad_value"
    with pytest.raises(fnt.FntError, match="expected a number"):
        boxes.build(set={"h": "tall"})
    with pytest.raises(fnt.FntError, match="expected a boolean"):
        boxes.build(set={"solid": 1})
    with pytest.raises(fnt.FntError, match="did you mean `h`"):
        boxes.build(set={"hh": 1})
    with pytest.raises(fnt.FntError):
        boxes.build("nope")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e300, 10**400])
def test_non_finite_and_huge_numbers_raise(boxes, value):
    with pytest.raises(fnt.FntError, match="finite"):
        boxes.build(set={"h": value})


@pytest.mark.parametrize(
    "kwargs",
    [
        {"seed": -1},
        {"seed": 2**64},
        {"threads": -1},
        {"threads": 100_000},
        {"max_shapes": 0},
        {"max_memory": 2**70},
        {"max_depth": 2**40},
    ],
)
def test_out_of_range_arguments_raise_fnt_error(boxes, kwargs):
    with pytest.raises(fnt.FntError):
        boxes.build(**kwargs)


def test_wrong_typed_arguments_raise_type_error(boxes):
    for kwargs in ({"seed": 1.5}, {"seed": True}, {"threads": "2"}, {"max_vertices": None}):
        with pytest.raises(TypeError):
            boxes.build(**kwargs)


def test_budgets_stop_a_runaway_build():
    rules = fnt.loads("@StartRule\nA --> rect(1, 1) B\nB --> split(x) { ~1: B | ~1: B }\n")
    with pytest.raises(fnt.FntError) as e:
        rules.build(max_shapes=1000)
    assert e.value.diagnostics


def test_preset_and_set_choose_the_values(boxes):
    assert max(_heights(boxes.build().tree())) == pytest.approx(2)
    assert max(_heights(boxes.build("tall").tree())) == pytest.approx(6)
    assert max(_heights(boxes.build("tall", set={"h": 3}).tree())) == pytest.approx(3)
    assert boxes.build(set={"n": 6}).stats.triangles > boxes.build(set={"n": 2}).stats.triangles


def _heights(node):
    yield node["scope"]["size"][1]
    for c in node["children"]:
        yield from _heights(c)


def test_an_empty_model_warns():
    m = fnt.loads("@StartRule\nLot --> X\n").build()
    assert m.stats.triangles == 0
    assert [w.code for w in m.warnings] == ["fnt::empty_model"]


# --- the same bytes as the command line -------------------------------------------------


@pytest.mark.parametrize("preset", [None, "fatih", "ayasofya", "edirne_selimiye"])
def test_glb_bytes_are_the_clis_for_shadirvan(tmp_path, preset):
    args = ["build", str(SHADIRVAN), "-o", str(tmp_path / "cli.glb"), "-q", "--no-cache", "--seed", "3"]
    if preset:
        args += ["--preset", preset]
    out = cli(*args, cwd=REPO)
    assert out.returncode == 0, out.stderr
    m = fnt.load(SHADIRVAN).build(preset, seed=3)
    want = (tmp_path / "cli.glb").read_bytes()
    assert m.glb() == want
    ws = m.save(tmp_path / "py.glb")
    assert (tmp_path / "py.glb").read_bytes() == want and ws.bytes == len(want)


def test_glb_bytes_are_the_clis_for_the_city_and_with_set(tmp_path):
    out = cli("build", str(CITY), "-o", str(tmp_path / "city.glb"), "-q", "--no-cache", cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert fnt.load(CITY).build().glb() == (tmp_path / "city.glb").read_bytes()
    out = cli("build", str(SHADIRVAN), "-o", str(tmp_path / "s.glb"), "-q", "--no-cache", "--set", "column_count=6", cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert fnt.load(SHADIRVAN).build(set={"column_count": 6}).glb() == (tmp_path / "s.glb").read_bytes()


def test_save_writes_gltf_by_extension_and_refuses_others(tmp_path, boxes):
    m = boxes.build()
    ws = m.save(tmp_path / "m.gltf")
    assert (tmp_path / "m.gltf").read_text().lstrip().startswith("{")
    assert any(p.name.endswith(".bin") for p in tmp_path.iterdir()) and ws.nodes >= 1
    with pytest.raises(fnt.FntError, match=r"\.glb or \.gltf"):
        m.save(tmp_path / "m.obj")
    assert not (tmp_path / "m.obj").exists()
    with pytest.raises(fnt.FntError):
        m.save(tmp_path / "no-such-dir" / "m.glb")


def test_save_never_overwrites_the_rule_file(tmp_path):
    src = tmp_path / "r.glb"
    src.write_text(BOXES)
    m = fnt.load(src).build()
    with pytest.raises(fnt.FntError, match="overwrite"):
        m.save(src)
    assert src.read_text() == BOXES


# --- NumPy meshes -----------------------------------------------------------------------


def test_meshes_are_numpy_arrays_with_instances():
    m = fnt.load(SHADIRVAN).build("fatih")
    meshes = m.meshes()
    assert meshes
    drawn = 0
    for g in meshes:
        n = len(g.positions)
        assert g.positions.dtype == np.float32 and g.positions.shape == (n, 3)
        assert g.normals.dtype == np.float32 and g.normals.shape == (n, 3)
        assert g.uvs.dtype == np.float32 and g.uvs.shape == (n, 2)
        assert g.indices.dtype == np.uint32 and g.indices.ndim == 2 and g.indices.shape[1] == 3
        assert int(g.indices.max()) < n
        k = len(g.transforms)
        assert g.transforms.dtype == np.float32 and g.transforms.shape == (k, 4, 4) and k >= 1
        assert np.allclose(g.transforms[:, 3, :], [0, 0, 0, 1], atol=1e-5)
        assert g.parts.dtype == np.uint32 and g.parts.shape == (k,)
        assert isinstance(g.material, fnt.Material)
        drawn += len(g.indices) * k
    assert drawn == m.stats.triangles
    assert max(len(g.transforms) for g in meshes) > 1  # the columns are instances


def test_merged_mesh_has_per_vertex_parts_and_matches_the_instances():
    m = fnt.load(CITY).build()
    merged = m.merged()
    n = len(merged.positions)
    assert merged.positions.shape == (n, 3) and merged.positions.dtype == np.float32
    assert merged.part_ids.shape == (n,) and merged.part_ids.dtype == np.uint32
    assert merged.indices.shape == (m.stats.triangles, 3) and merged.indices.dtype == np.uint32
    assert merged.material_ids.shape == (m.stats.triangles,)
    assert int(merged.part_ids.max()) < len(m.parts) and int(merged.material_ids.max()) < len(m.materials)
    assert np.isfinite(merged.positions).all()
    # The world positions are the instances' transforms applied to the meshes.
    g = m.meshes()[0]
    p = np.c_[g.positions, np.ones(len(g.positions), np.float32)] @ g.transforms[0].T
    first = merged.positions[merged.part_ids == g.parts[0]]
    assert np.allclose(first, p[:, :3], atol=1e-3)


# --- threads and pickling ---------------------------------------------------------------


def test_threads_never_change_the_bytes_and_builds_run_in_parallel():
    rules = fnt.load(SHADIRVAN)
    want = rules.build("fatih", threads=1).glb()
    assert rules.build("fatih", threads=4).glb() == want
    started = threading.Barrier(4, timeout=60)

    def one(_):
        started.wait()
        return rules.build("fatih").glb()

    with ThreadPoolExecutor(4) as pool:
        assert all(b == want for b in pool.map(one, range(4)))


def test_rules_and_models_pickle_by_source_and_arguments(boxes, tmp_path):
    r2 = pickle.loads(pickle.dumps(boxes))
    assert r2.params == boxes.params
    m = boxes.build("tall", set={"n": 5}, seed=9)
    m2 = pickle.loads(pickle.dumps(m))
    assert m2.glb() == m.glb() and m2.stats == m.stats
    rf = fnt.load(os.path.relpath(SHADIRVAN))
    here = os.getcwd()
    try:
        os.chdir(tmp_path)
        assert pickle.loads(pickle.dumps(rf)).presets == rf.presets
    finally:
        os.chdir(here)
    err = pytest.raises(fnt.FntError, boxes.build, set={"n": 99}).value
    e2 = pickle.loads(pickle.dumps(err))
    assert str(e2) == str(err) and e2.diagnostics == err.diagnostics


def test_objects_are_immutable(boxes):
    with pytest.raises(AttributeError):
        boxes.x = 1  # type: ignore[attr-defined]
    with pytest.raises(TypeError):
        fnt.Rules()
    with pytest.raises(TypeError):
        fnt.Model()


def test_the_package_ships_its_type_stubs():
    pkg = Path(fnt.__file__).parent
    assert (pkg / "py.typed").exists() and (pkg / "__init__.pyi").exists()
