#!/usr/bin/env node
// Load test of a model as a user feels it: three.js's GLTFLoader (tools/node_modules/three)
// in headless Chromium (playwright-core with Debian's chromium, WebGL through SwiftShader)
// opens each .glb from a local HTTP server on 127.0.0.1 and draws it once. Reported per
// model, median over the runs: the time from asking for the file to the first frame drawn
// (fetch + parse + upload + one render, with gl.finish()), the part of it spent in the
// loader, draw calls, three.js objects, and the share of pixels the frame covers (so a
// file that loads fast because it draws nothing shows).
//
// Models are loaded in turn (A B A B ...), each run in a fresh page, so two files are
// compared under the same load. Used for the README's "first frame" rows:
//
//     fnt build examples/city.fnt -o /tmp/never.glb --instancing never
//     fnt build examples/city.fnt -o /tmp/auto.glb
//     node tools/loadtest.mjs [--runs 5] /tmp/never.glb /tmp/auto.glb
//
// Exits 1 if a model fails to load or draws nothing, 2 on bad usage.

import { existsSync, statSync } from 'node:fs';
import path from 'node:path';
import { serve, launch, THREE_IMPORTMAP } from './headless.mjs';

const args = process.argv.slice(2);
let runs = 5;
const models = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--runs') runs = Number(args[++i]);
  else models.push(path.resolve(args[i]));
}
if (models.length === 0 || !(runs >= 1) || models.some((m) => !existsSync(m))) {
  console.error('usage: node tools/loadtest.mjs [--runs N] MODEL.glb...');
  process.exit(2);
}
const WIDTH = 800, HEIGHT = 600;
const { server, base } = await serve(page, (url) => {
  const m = url.match(/^\/model\/(\d+)$/);
  return m ? models[Number(m[1])] ?? null : null;
});
const browser = await launch();
const results = models.map(() => []);
let failed = 0;
try {
  for (let r = 0; r < runs; r++) {
    for (let i = 0; i < models.length; i++) {
      const page = await browser.newPage({ viewport: { width: WIDTH, height: HEIGHT } });
      page.on('pageerror', (e) => console.error('page error:', e.message));
      await page.goto(base + '/');
      await page.waitForFunction(() => window.firstFrame !== undefined, null, { timeout: 60000 });
      try {
        results[i].push(await page.evaluate((n) => window.firstFrame(n), i));
      } catch (e) {
        console.error(`${models[i]}: ${e.message}`);
        results[i].push(null);
      }
      await page.close();
    }
  }
} finally {
  await browser.close();
  server.close();
}
const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};
for (let i = 0; i < models.length; i++) {
  const ok = results[i].filter((x) => x !== null);
  const bytes = statSync(models[i]).size;
  if (ok.length < results[i].length || ok.some((x) => x.covered <= 0.001)) {
    failed++;
    console.log(`FAIL ${models[i]}  (did not load, or drew nothing)`);
    continue;
  }
  const last = ok[ok.length - 1];
  console.log(`${models[i]}  ${(bytes / 1e6).toFixed(2)} MB: first frame ${median(ok.map((x) => x.total)).toFixed(0)} ms ` +
    `(loader ${median(ok.map((x) => x.load)).toFixed(0)} ms, frame ${median(ok.map((x) => x.frame)).toFixed(0)} ms), ` +
    `${last.calls} draw calls, ${last.objects} objects, ${last.triangles} triangles, ` +
    `${(100 * last.covered).toFixed(1)} % of pixels, ${runs} runs: ${ok.map((x) => x.total.toFixed(0)).join(' ')}`);
}
process.exit(failed ? 1 : 0);

function page() {
  return `<!doctype html><html><body style="margin:0">
${THREE_IMPORTMAP}
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const W = ${WIDTH}, H = ${HEIGHT};
window.firstFrame = async (i) => {
  const renderer = new THREE.WebGLRenderer({ antialias: false });
  renderer.setSize(W, H);
  renderer.setPixelRatio(1);
  renderer.setClearColor(0x000000, 1);
  document.body.appendChild(renderer.domElement);
  const gl = renderer.getContext();
  const t0 = performance.now();
  const gltf = await new GLTFLoader().loadAsync('/model/' + i);
  const t1 = performance.now();
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2));
  const sun = new THREE.DirectionalLight(0xffffff, 2);
  sun.position.set(1, 2, 1.5);
  scene.add(sun);
  scene.add(gltf.scene);
  // Frame the model (InstancedMesh bounds include every instance).
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const centre = box.getCenter(new THREE.Vector3());
  const radius = box.getSize(new THREE.Vector3()).length() / 2;
  const camera = new THREE.PerspectiveCamera(40, W / H, radius / 100, radius * 10);
  camera.position.copy(centre).add(new THREE.Vector3(1, 0.8, 1).normalize().multiplyScalar(radius * 2.2));
  camera.lookAt(centre);
  renderer.render(scene, camera);
  gl.finish();
  const px = new Uint8Array(W * H * 4);
  gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const t2 = performance.now();
  let covered = 0;
  for (let k = 0; k < px.length; k += 4) if (px[k] | px[k + 1] | px[k + 2]) covered++;
  let objects = 0;
  gltf.scene.traverse(() => objects++);
  return { total: t2 - t0, load: t1 - t0, frame: t2 - t1, calls: renderer.info.render.calls,
    triangles: renderer.info.render.triangles, objects, covered: covered / (W * H) };
};
</script></body></html>`;
}
