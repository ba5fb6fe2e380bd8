#!/usr/bin/env node
// Cross-checks `fnt render` against a real viewer: three.js (tools/node_modules/three) in
// headless Chromium (playwright-core with Debian's chromium). For each .glb given, fnt
// renders it with a transparent background and writes its camera and light as JSON;
// three.js loads the same file from a local HTTP server on 127.0.0.1 with that camera, a
// sun with shadows and an environment made of the same sky/ground gradient, and reads its
// pixels back. Then:
//   - the silhouettes (alpha) must overlap with IoU >= 0.95, and
//   - the mean colour of every material covering enough pixels must be close (each
//     channel within 0.12 of full scale, over pixels both renderers agree are that
//     material, away from edges).
// A file whose export is broken (wrong winding, a lost node, a wrong material factor)
// fails here even when fnt's own renderer would draw it consistently wrong.
//
//     node tools/crosscheck.mjs [--fnt target/release/fnt] [--out DIR] MODEL.glb...
//
// Prints one line per model and exits 1 if any fails, 2 on bad usage.

import { execFileSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { serve, launch, THREE_IMPORTMAP } from './headless.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const args = process.argv.slice(2);
let fnt = path.join(here, '..', 'target', 'release', 'fnt');
let out = null;
const models = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--fnt') fnt = args[++i];
  else if (args[i] === '--out') out = args[++i];
  else models.push(args[i]);
}
if (models.length === 0) {
  console.error('usage: node tools/crosscheck.mjs [--fnt BIN] [--out DIR] MODEL.glb...');
  process.exit(2);
}
out = out ?? mkdtempSync(path.join(tmpdir(), 'fnt-crosscheck-'));
mkdirSync(out, { recursive: true });
const WIDTH = 480, HEIGHT = 360;
const IOU_MIN = 0.95, COLOUR_TOL = 0.12, MIN_PIXELS = 400;

// Files the page may fetch besides three's modules: the models and fnt's images.
const outDir = path.resolve(out) + '/';
const { server, base } = await serve(page, (url) => {
  if (!url.startsWith('/out/')) return null;
  const file = path.resolve(outDir, url.slice('/out/'.length));
  return file.startsWith(outDir) ? file : null;
});
const browser = await launch();
let failed = 0;
try {
  const page = await browser.newPage({ viewport: { width: WIDTH, height: HEIGHT } });
  page.on('pageerror', (e) => console.error('page error:', e.message));
  await page.goto(base + '/');
  await page.waitForFunction(() => window.crosscheck !== undefined, null, { timeout: 60000 });
  for (const model of models) {
    const name = path.basename(model).replace(/\.(glb|gltf)$/, '');
    const glb = path.join(out, name + '.glb');
    writeFileSync(glb, readFileSync(model));
    execFileSync(fnt, ['render', glb, '-o', path.join(out, name + '.fnt.png'), '--size', `${WIDTH}x${HEIGHT}`,
      '--background', 'transparent', '--camera-json', path.join(out, name + '.camera.json')], { stdio: ['ignore', 'ignore', 'inherit'] });
    const r = await page.evaluate((n) => window.crosscheck(n), name);
    writeFileSync(path.join(out, name + '.three.png'), Buffer.from(r.threePng, 'base64'));
    const bad = [];
    if (!(r.iou >= IOU_MIN)) bad.push(`silhouette IoU ${r.iou.toFixed(3)} < ${IOU_MIN}`);
    const mats = r.materials.filter((m) => m.pixels >= MIN_PIXELS);
    if (mats.length === 0) bad.push('no material covers enough pixels to compare');
    for (const m of mats) {
      const d = Math.max(...m.fnt.map((c, k) => Math.abs(c - m.three[k])));
      if (d > COLOUR_TOL) bad.push(`material ${m.name}: mean colour fnt ${fmt(m.fnt)} vs three.js ${fmt(m.three)}`);
    }
    const summary = `IoU ${r.iou.toFixed(3)}, ${mats.length} materials compared, worst colour difference ${worst(mats).toFixed(3)}`;
    if (bad.length) {
      failed++;
      console.log(`FAIL ${model}  (${summary})\n  ${bad.join('\n  ')}\n  images in ${out}`);
    } else {
      console.log(`OK   ${model}  (${summary})`);
    }
  }
} finally {
  await browser.close();
  server.close();
}
process.exit(failed ? 1 : 0);

function fmt(c) {
  return '(' + c.map((x) => x.toFixed(2)).join(', ') + ')';
}
function worst(mats) {
  return Math.max(0, ...mats.map((m) => Math.max(...m.fnt.map((c, k) => Math.abs(c - m.three[k])))));
}

// The page: renders a model the way fnt's renderer lights it, and compares.
function page() {
  return `<!doctype html><html><body style="margin:0">
${THREE_IMPORTMAP}
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const W = ${WIDTH}, H = ${HEIGHT};

function sky(cam) {
  // The same gradient as fnt's Lights::env, on a sphere, for the PMREM environment.
  const g = new THREE.SphereGeometry(1, 64, 32);
  const p = g.attributes.position, col = [];
  const lerp = (a, b, t) => a.map((x, k) => x + (b[k] - x) * t);
  for (let i = 0; i < p.count; i++) {
    const y = p.getY(i);
    const c = y >= 0 ? lerp(cam.horizon, cam.zenith, Math.sqrt(y))
                     : lerp(cam.ground, cam.horizon.map((x) => x * 0.6), Math.max(0, 1 + y * 4));
    col.push(...c);
  }
  g.setAttribute('color', new THREE.Float32BufferAttribute(col, 3));
  const s = new THREE.Scene();
  s.add(new THREE.Mesh(g, new THREE.MeshBasicMaterial({ vertexColors: true, side: THREE.BackSide })));
  return s;
}

async function pixels(renderer) {
  const gl = renderer.getContext();
  const buf = new Uint8Array(W * H * 4);
  gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, buf);
  // readPixels starts at the bottom row.
  const out = new Uint8ClampedArray(W * H * 4);
  for (let y = 0; y < H; y++) out.set(buf.subarray((H - 1 - y) * W * 4, (H - y) * W * 4), y * W * 4);
  return out;
}

async function loadPng(url) {
  const img = new Image();
  img.src = url;
  await img.decode();
  const c = document.createElement('canvas');
  c.width = W; c.height = H;
  const x = c.getContext('2d');
  x.drawImage(img, 0, 0);
  return x.getImageData(0, 0, W, H).data;
}

window.crosscheck = async (name) => {
  const cam = await (await fetch('/out/' + name + '.camera.json')).json();
  const gltf = await new GLTFLoader().loadAsync('/out/' + name + '.glb');
  const camera = new THREE.PerspectiveCamera(cam.fov, W / H, cam.near, cam.far);
  camera.position.set(...cam.eye);
  camera.up.set(...cam.up);
  camera.lookAt(new THREE.Vector3(...cam.target));

  const make = (antialias) => {
    const r = new THREE.WebGLRenderer({ antialias, alpha: true, preserveDrawingBuffer: true });
    r.setSize(W, H);
    r.setPixelRatio(1);
    r.setClearColor(0x000000, 0);
    return r;
  };

  // Pass 1: lit, tone mapped, with shadows.
  const r1 = make(true);
  r1.toneMapping = THREE.NeutralToneMapping;
  r1.shadowMap.enabled = true;
  r1.shadowMap.type = THREE.PCFShadowMap;
  const scene = new THREE.Scene();
  const pmrem = new THREE.PMREMGenerator(r1);
  scene.environment = pmrem.fromScene(sky(cam), 0).texture;
  const sun = new THREE.DirectionalLight(new THREE.Color(...cam.sun.map((x) => x / Math.max(...cam.sun))), Math.max(...cam.sun));
  const lo = new THREE.Vector3(...cam.bounds[0]), hi = new THREE.Vector3(...cam.bounds[1]);
  const centre = lo.clone().add(hi).multiplyScalar(0.5), radius = hi.distanceTo(lo) / 2;
  sun.position.copy(centre).addScaledVector(new THREE.Vector3(...cam.sun_dir), radius * 2);
  sun.target.position.copy(centre);
  sun.castShadow = true;
  sun.shadow.mapSize.set(2048, 2048);
  Object.assign(sun.shadow.camera, { left: -radius, right: radius, top: radius, bottom: -radius, near: 0.01, far: radius * 4 });
  sun.shadow.bias = -0.0005;
  sun.shadow.normalBias = radius * 0.002;
  scene.add(sun, sun.target, gltf.scene);
  gltf.scene.traverse((o) => { if (o.isMesh) { o.castShadow = true; o.receiveShadow = true; } });
  r1.render(scene, camera);
  const lit = await pixels(r1);
  const threePng = r1.domElement.toDataURL('image/png').split(',')[1];

  // Pass 2: each material a flat id colour, no anti-aliasing, no colour management.
  THREE.ColorManagement.enabled = false;
  const r2 = make(false);
  r2.outputColorSpace = THREE.LinearSRGBColorSpace;
  const names = [];
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    const a = gltf.parser.associations.get(o.material);
    const id = (a && a.materials !== undefined ? a.materials : 65534) + 1;
    names[id] = o.material.name || 'material ' + (id - 1);
    o.material = new THREE.MeshBasicMaterial({ color: new THREE.Color((id & 255) / 255, (id >> 8) / 255, 0), side: o.material.side });
  });
  scene.environment = null;
  r2.render(scene, camera);
  const ids = await pixels(r2);
  THREE.ColorManagement.enabled = true;

  const mine = await loadPng('/out/' + name + '.fnt.png?' + Math.random());
  let inter = 0, union = 0;
  const sums = new Map();
  const idAt = (i) => ids[i * 4 + 3] > 0 ? ids[i * 4] + ids[i * 4 + 1] * 256 : 0;
  for (let y = 0; y < H; y++) for (let x = 0; x < W; x++) {
    const i = y * W + x;
    const a = mine[i * 4 + 3] > 127, b = lit[i * 4 + 3] > 127;
    if (a || b) union++;
    if (!(a && b)) continue;
    inter++;
    const id = idAt(i);
    if (id === 0 || x === 0 || y === 0 || x === W - 1 || y === H - 1) continue;
    // Away from edges: the four neighbours are the same material in three.js.
    if (idAt(i - 1) !== id || idAt(i + 1) !== id || idAt(i - W) !== id || idAt(i + W) !== id) continue;
    const s = sums.get(id) ?? { n: 0, f: [0, 0, 0], t: [0, 0, 0] };
    s.n++;
    for (let k = 0; k < 3; k++) { s.f[k] += mine[i * 4 + k] / 255; s.t[k] += lit[i * 4 + k] / 255; }
    sums.set(id, s);
  }
  const materials = [...sums.entries()].map(([id, s]) => ({
    name: names[id], pixels: s.n, fnt: s.f.map((v) => v / s.n), three: s.t.map((v) => v / s.n),
  }));
  for (const r of [r1, r2]) { r.dispose(); r.forceContextLoss(); }
  return { iou: union ? inter / union : 0, materials, threePng };
};
</script></body></html>`;
}
