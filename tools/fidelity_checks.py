#!/usr/bin/env python3
"""Measures, for every preset of rules/shadirvan.fnt, the parts that decide whether a
şadırvan reads as itself, on the model `fnt build` writes (no third-party modules):

  - the eave's corners against the columns: equal to the column count, or dividing it
    (a four-sided eave over eight columns still puts a corner over every other column);
  - the frieze's sides (SubDome) against the arcade's (the column count);
  - where the visible arch curve leaves the pier: its height above the capital's top
    (the intrados walked up from the springing until it leaves every Pier box) and the
    curve's angle from the vertical there (0 when the arch springs tangent to the pier);
  - the arch zone's height against the shaft's (an arcade should not stand taller than
    the shafts carrying it);
  - shaft slenderness, height : diameter of the shaft alone (base and capital excluded),
    at least 1 : 7.5 unless the preset says why in a `# shaft:` comment in its block.

    python3 tools/fidelity_checks.py [--fnt PATH] [--rules FILE] [--preset NAME ...] [--set K=V ...]

Builds each preset with `--instancing never` into a temporary folder, prints one row per
preset and exits 1 when a check fails. Part names are the glTF node names, which fnt takes
from the rule (or label) that made each shape; mesh vertices are in the node's own frame,
in metres, so a box's mesh spans its scope."""

import argparse
import json
import math
import os
import re
import struct
import subprocess
import sys
import tempfile

SLENDER = 7.5  # shaft height : diameter, at least
SPRING_TOL = 0.10  # metres above the capital's top where the arch curve may leave the pier
INSIDE = 1e-3  # a point this far inside every face of a pier box is hidden by it

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
FORMATS = {5126: "f", 5125: "I", 5123: "H", 5121: "B"}


def read_glb(path):
    """The JSON chunk and the binary chunk of a .glb."""
    data = open(path, "rb").read()
    magic, _, length = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67:
        raise SystemExit(f"{path}: not a .glb")
    offset, doc, blob = 12, None, b""
    while offset < length:
        size, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8 : offset + 8 + size]
        if kind == 0x4E4F534A:
            doc = json.loads(chunk)
        else:
            blob = chunk
        offset += 8 + size
    return doc, blob


def accessor(doc, blob, index):
    """An accessor's elements, as tuples."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    n = COMPONENTS[acc["type"]]
    fmt = FORMATS[acc["componentType"]]
    item = struct.calcsize("<" + fmt) * n
    stride = view.get("byteStride") or item
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return [struct.unpack_from("<" + fmt * n, blob, start + i * stride) for i in range(acc["count"])]


def quat_matrix(q):
    x, y, z, w = q
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


class Frame:
    """An affine transform: rows of a 3×3 matrix and a translation."""

    def __init__(self, m=None, t=(0.0, 0.0, 0.0)):
        self.m = m or [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        self.t = list(t)

    @staticmethod
    def of_node(node):
        if "matrix" in node:
            c = node["matrix"]  # column-major
            return Frame([[c[0], c[4], c[8]], [c[1], c[5], c[9]], [c[2], c[6], c[10]]], (c[12], c[13], c[14]))
        r = quat_matrix(node.get("rotation", [0, 0, 0, 1]))
        s = node.get("scale", [1, 1, 1])
        return Frame([[r[i][j] * s[j] for j in range(3)] for i in range(3)], node.get("translation", [0, 0, 0]))

    def then(self, child):
        """This frame applied after `child` (parent × child)."""
        m = [[sum(self.m[i][k] * child.m[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        return Frame(m, self.apply(child.t))

    def apply(self, p):
        return [sum(self.m[i][k] * p[k] for k in range(3)) + self.t[i] for i in range(3)]

    def inverse(self):
        a = self.m
        det = (
            a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
        )
        cof = [[0.0] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(3):
                r = [k for k in range(3) if k != i]
                c = [k for k in range(3) if k != j]
                minor = a[r[0]][c[0]] * a[r[1]][c[1]] - a[r[0]][c[1]] * a[r[1]][c[0]]
                cof[j][i] = (-1) ** (i + j) * minor / det
        inv = Frame(cof)
        inv.t = [-v for v in inv.apply(self.t)]
        return inv


class Part:
    """A glTF node with a mesh: its name, its ancestors' names, its frame, its local vertices."""

    def __init__(self, name, ancestors, frame, vertices):
        self.name, self.ancestors, self.frame, self.local = name, ancestors, frame, vertices
        self.lo = [min(v[i] for v in vertices) for i in range(3)]
        self.hi = [max(v[i] for v in vertices) for i in range(3)]

    def world(self):
        return [self.frame.apply(v) for v in self.local]

    def under(self, name):
        return self.name == name or name in self.ancestors


def load_parts(path):
    doc, blob = read_glb(path)
    parts = []

    def visit(i, parent, ancestors):
        node = doc["nodes"][i]
        frame = parent.then(Frame.of_node(node))
        name = node.get("name", "").split()[0] if node.get("name") else ""
        if "mesh" in node:
            verts = []
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                verts += accessor(doc, blob, prim["attributes"]["POSITION"])
            parts.append(Part(name, ancestors, frame, verts))
        for c in node.get("children", []):
            visit(c, frame, ancestors + [name])

    for root in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        visit(root, Frame(), [])
    return parts


def outer_corners(parts, name):
    """Corners of the outermost ring of the vertices of a part (and the parts it is made
    of) about the fountain's axis (the middle of their box): the distinct directions of
    the vertices farthest out."""
    pts = [p for part in parts if part.under(name) for p in part.world()]
    if not pts:
        return 0
    cx = (min(p[0] for p in pts) + max(p[0] for p in pts)) / 2
    cz = (min(p[2] for p in pts) + max(p[2] for p in pts)) / 2
    r = [math.hypot(p[0] - cx, p[2] - cz) for p in pts]
    far = max(r)
    angles = sorted(math.degrees(math.atan2(p[2] - cz, p[0] - cx)) % 360 for p, d in zip(pts, r) if d > far - 1e-3)
    gaps = [b - a for a, b in zip(angles, angles[1:])] + [angles[0] + 360 - angles[-1]]
    return sum(1 for g in gaps if g > 0.5)


def inside_box(part, p):
    q = part.frame.inverse().apply(p)
    return all(part.lo[i] + INSIDE < q[i] < part.hi[i] - INSIDE for i in range(3))


def arch_springing(parts):
    """The worst (highest) point at which an arch's visible intrados leaves its piers, in
    metres above the arch's springing, and the intrados's angle from the vertical there."""
    piers = [p for p in parts if p.under("Pier")]
    worst = (0.0, 0.0)
    for arch in (p for p in parts if p.name == "Arch"):
        sx, sy, sz = arch.hi[0] - arch.lo[0], arch.hi[1] - arch.lo[1], arch.hi[2] - arch.lo[2]
        front = {(round(v[0], 5), round(v[1], 5)) for v in arch.local if abs(v[2] - arch.lo[2]) < 1e-5}
        curve = sorted((x, y) for x, y in front if y < arch.hi[1] - 1e-4)
        for half in (curve, [(arch.lo[0] + arch.hi[0] - x, y) for x, y in reversed(curve)]):
            half = [q for q in half if q[0] <= arch.lo[0] + sx / 2 + 1e-6]
            half.sort(key=lambda q: q[1])
            world = lambda q: arch.frame.apply((q[0], q[1], arch.lo[2] + sz / 2))
            hidden = lambda q: any(inside_box(pier, world(q)) for pier in piers)
            leave, angle = None, 0.0
            for a, b in zip(half, half[1:]):
                if hidden(b):
                    continue
                lo, hi = 0.0, 1.0  # bisect for where the segment a-b comes out
                if not hidden(a):
                    hi = 0.0
                for _ in range(30):
                    mid = (lo + hi) / 2
                    q = (a[0] + mid * (b[0] - a[0]), a[1] + mid * (b[1] - a[1]))
                    lo, hi = (mid, hi) if hidden(q) else (lo, mid)
                leave = a[1] + hi * (b[1] - a[1]) - arch.lo[1]
                angle = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1]))
                break
            if leave is None:
                leave = sy  # hidden all the way up
            worst = max(worst, (leave, angle))
    return worst


def measure(parts):
    columns = sum(1 for p in parts if p.name in ("Round", "Octagon") and p.under("Shaft") and not p.under("ColumnRing"))
    row = {"columns": columns}
    if columns == 0:
        return row
    row["eave"] = outer_corners(parts, "Eave")
    row["frieze"] = outer_corners(parts, "SubDome")
    shafts = [p for p in parts if p.name in ("Round", "Octagon") and p.under("Shaft") and not p.under("ColumnRing")]
    row["slender"] = min((s.hi[1] - s.lo[1]) / (s.hi[0] - s.lo[0]) for s in shafts)
    shaft_h = max(s.hi[1] - s.lo[1] for s in shafts)
    arches = [p for p in parts if p.name == "Arch"]
    if arches:
        row["spring"], row["kink"] = arch_springing(parts)
        row["arch_zone"] = max(a.hi[1] - a.lo[1] for a in arches) / shaft_h
    return row


def shaft_reasons(rules):
    """Presets whose block carries a `# shaft:` comment saying why their shafts are stouter."""
    reasons, current = {}, None
    for line in open(rules, encoding="utf-8"):
        m = re.match(r"\s*preset\s+(\w+)\s*\{", line)
        if m:
            current = m.group(1)
        elif current and line.strip().startswith("}"):
            current = None
        elif current:
            m = re.match(r"\s*#\s*shaft:\s*(.*)", line)
            if m:
                reasons[current] = m.group(1).strip()
    return reasons


def presets(rules):
    return [m.group(1) for line in open(rules, encoding="utf-8") if (m := re.match(r"preset\s+(\w+)\s*\{", line))]


def check(name, row, reasons):
    """The failures of one preset's row."""
    bad = []
    n = row["columns"]
    if n == 0:
        return bad
    if row["eave"] == 0 or n % row["eave"] != 0:
        bad.append(f"eave has {row['eave']} corners over {n} columns")
    if row["frieze"] != n:
        bad.append(f"frieze has {row['frieze']} sides under a {n}-sided arcade")
    if row["slender"] < SLENDER and name not in reasons:
        bad.append(f"shaft 1:{row['slender']:.1f}, stouter than 1:{SLENDER}")
    if "spring" in row and row["spring"] > SPRING_TOL:
        bad.append(f"arch curve leaves the pier {row['spring']:.2f} m above the capital")
    if "arch_zone" in row and row["arch_zone"] > 1.0:
        bad.append(f"arch zone {row['arch_zone']:.2f} of the shaft")
    return bad


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("--fnt", default=os.environ.get("FNT", os.path.join(here, "target/release/fnt")))
    ap.add_argument("--rules", default=os.path.join(here, "rules/shadirvan.fnt"))
    ap.add_argument("--preset", action="append", help="only these presets (repeatable)")
    ap.add_argument("--set", action="append", default=[], help="an attr for every build, K=V (repeatable)")
    args = ap.parse_args()
    reasons = shaft_reasons(args.rules)
    names = args.preset or presets(args.rules)
    failed = 0
    print(f"{'preset':16} {'cols':>4} {'eave':>4} {'frieze':>6} {'shaft':>7} {'spring':>7} {'kink':>5} {'arch:shaft':>10}  result")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            out = os.path.join(tmp, name + ".glb")
            cmd = [args.fnt, "build", args.rules, "--preset", name, "--instancing", "never", "--textures", "none", "-o", out]
            for s in args.set:
                cmd += ["--set", s]
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode != 0:
                sys.exit(f"{name}: fnt build failed\n{done.stderr}")
            row = measure(load_parts(out))
            bad = check(name, row, reasons)
            failed += bool(bad)
            cell = lambda k, f: (f % row[k]) if k in row else "-"
            verdict = "; ".join(bad) if bad else "ok"
            if not bad and row["columns"] and row["slender"] < SLENDER:
                verdict = f"ok (shaft: {reasons[name]})"
            print(
                f"{name:16} {row['columns']:>4} {cell('eave', '%d'):>4} {cell('frieze', '%d'):>6} "
                f"{cell('slender', '1:%.1f'):>7} {cell('spring', '%.2f'):>7} {cell('kink', '%.0f'):>5} "
                f"{cell('arch_zone', '%.2f'):>10}  {verdict}"
            )
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
