#!/usr/bin/env python3
"""Writes the small assets the examples and tests insert (run from anywhere; no packages):

- kiosk.glb: a textured box (material "plaster", its base colour a checker PNG held in a
  bufferView) under a pyramid roof (material "copper": metallic, an emissive glow), y up.
- kiosk.obj + kiosk.mtl + checker.png: the same two parts and materials as OBJ, z up
  (as Blender-style exports are), for i("kiosk.obj", "z_up").
"""
import json, os, struct, zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def png(w, h, pixel):
    raw = b"".join(b"\0" + b"".join(bytes(pixel(x, y)) for x in range(w)) for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


CHECKER = png(16, 16, lambda x, y: (230, 200, 150) if (x // 4 + y // 4) % 2 else (150, 60, 40))

# The box: 6 faces of 4 vertices (position, normal, uv), y up, x and z in [-0.5, 0.5].
box_p, box_n, box_t, box_i = [], [], [], []
for axis in range(3):
    for sign in (-1, 1):
        n = [0, 0, 0]; n[axis] = sign
        u_ax, v_ax = [a for a in range(3) if a != axis]
        corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
        base = len(box_p)
        for cu, cv in corners:
            p = [0.0, 0.0, 0.0]
            p[axis] = 0.5 * sign; p[u_ax] = 0.5 * cu; p[v_ax] = 0.5 * cv
            p[1] += 0.5  # stand on y = 0
            box_p.append(p); box_n.append(n); box_t.append([(cu + 1) / 2, (1 - cv) / 2])
        a, b, c, d = base, base + 1, base + 2, base + 3
        # Counter-clockwise seen from outside.
        u = [0, 0, 0]; u[u_ax] = 1
        v = [0, 0, 0]; v[v_ax] = 1
        cross = [u[1]*v[2]-u[2]*v[1], u[2]*v[0]-u[0]*v[2], u[0]*v[1]-u[1]*v[0]]
        box_i += [a, b, c, a, c, d] if cross[axis] * sign > 0 else [a, c, b, a, d, c]

# The roof: a pyramid over the box, flat-shaded (its own vertices per face).
apex = [0.0, 1.6, 0.0]
ring = [[-0.6, 1.0, -0.6], [0.6, 1.0, -0.6], [0.6, 1.0, 0.6], [-0.6, 1.0, 0.6]]
roof_p, roof_n, roof_i = [], [], []
for k in range(4):
    a, b = ring[(k + 1) % 4], ring[k]
    e1 = [b[i] - a[i] for i in range(3)]; e2 = [apex[i] - a[i] for i in range(3)]
    nx = [e1[1]*e2[2]-e1[2]*e2[1], e1[2]*e2[0]-e1[0]*e2[2], e1[0]*e2[1]-e1[1]*e2[0]]
    l = sum(c * c for c in nx) ** 0.5
    nx = [c / l for c in nx]
    base = len(roof_p)
    roof_p += [a, b, apex]; roof_n += [nx] * 3; roof_i += [base, base + 1, base + 2]


def write_glb(path):
    blob = bytearray()
    views, accessors = [], []
    def add(data, target=None):
        while len(blob) % 4: blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), **({"target": target} if target else {})})
        blob.extend(data)
        return len(views) - 1
    def acc(values, kind, comp=5126):
        flat = [c for v in values for c in (v if isinstance(v, list) else [v])]
        fmt = "<%d%s" % (len(flat), "f" if comp == 5126 else "H")
        view = add(struct.pack(fmt, *flat), 34963 if comp != 5126 else 34962)
        a = {"bufferView": view, "componentType": comp, "count": len(values), "type": kind}
        if kind == "VEC3" and comp == 5126:
            a["min"] = [min(v[i] for v in values) for i in range(3)]
            a["max"] = [max(v[i] for v in values) for i in range(3)]
        accessors.append(a)
        return len(accessors) - 1
    prims = [
        {"attributes": {"POSITION": acc(box_p, "VEC3"), "NORMAL": acc(box_n, "VEC3"), "TEXCOORD_0": acc(box_t, "VEC2")},
         "indices": acc(box_i, "SCALAR", 5123), "material": 0},
        {"attributes": {"POSITION": acc(roof_p, "VEC3"), "NORMAL": acc(roof_n, "VEC3")},
         "indices": acc(roof_i, "SCALAR", 5123), "material": 1},
    ]
    image_view = add(CHECKER)
    while len(blob) % 4: blob.append(0)
    doc = {
        "asset": {"version": "2.0", "generator": "examples/assets/make_assets.py"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "name": "kiosk"}],
        "meshes": [{"primitives": prims}],
        "materials": [
            {"name": "plaster", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.9}},
            {"name": "copper", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.6, 0.45, 1.0], "metallicFactor": 0.8, "roughnessFactor": 0.35},
             "emissiveFactor": [0.05, 0.1, 0.08]},
        ],
        "textures": [{"source": 0}],
        "images": [{"bufferView": image_view, "mimeType": "image/png", "name": "checker"}],
        "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    while len(js) % 4: js += b" "
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(blob))
    out += struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + bytes(blob)
    open(path, "wb").write(out)


def write_obj(stem):
    zup = lambda p: (p[0], -p[2], p[1])  # y up → z up
    lines = ["# made by examples/assets/make_assets.py", f"mtllib {stem}.mtl"]
    for p in box_p + roof_p:
        lines.append("v %g %g %g" % zup(p))
    for t in box_t:
        lines.append("vt %g %g" % (t[0], 1 - t[1]))  # OBJ's v points up
    for n in box_n:
        lines.append("vn %g %g %g" % zup(n))
    lines += ["o box", "usemtl plaster"]
    for k in range(0, len(box_i), 3):
        lines.append("f " + " ".join("%d/%d/%d" % (i + 1, i + 1, i + 1) for i in box_i[k:k + 3]))
    lines += ["o roof", "usemtl copper"]
    off = len(box_p)
    for k in range(0, len(roof_i), 3):
        lines.append("f " + " ".join(str(off + i + 1) for i in roof_i[k:k + 3]))
    open(os.path.join(HERE, stem + ".obj"), "w").write("\n".join(lines) + "\n")
    open(os.path.join(HERE, stem + ".mtl"), "w").write(
        "newmtl plaster\nKd 1 1 1\nNs 10\nmap_Kd checker.png\n\n"
        "newmtl copper\nKd 0.2 0.6 0.45\nNs 420\nPm 0.8\nKe 0.05 0.1 0.08\n")
    open(os.path.join(HERE, "checker.png"), "wb").write(CHECKER)


write_glb(os.path.join(HERE, "kiosk.glb"))
write_obj("kiosk")
