// The fountain editor page of `fnt serve`: a parameter panel built from /api/params, a
// three.js view of /api/model.glb, the rule source with its diagnostics, and the photo
// workflow of the paper's user study. `window.fnt` exposes the page's state for tests.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { RoomEnvironment } from 'three/addons/environments/RoomEnvironment.js';

const $ = (id) => document.getElementById(id);
const LINE_PX = 16;
const clientId = Math.random().toString(36).slice(2, 10);

// Everything the page knows; tests read it through window.fnt.
const state = {
  file: '',
  params: null,        // /api/params
  values: {},          // attr name -> value the user chose (overrides over the preset)
  preset: '',
  seed: 0,
  version: -1,         // source version shown in the editor
  modelVersion: -1,    // source version the model was built from
  nodes: 0,            // glTF nodes of the shown model (X-Fnt-Nodes)
  triangles: 0,        // triangles of the shown model (X-Fnt-Triangles)
  objects: 0,          // three.js objects of the shown model
  builds: 0,           // models shown so far
  building: false,
  error: null,         // last build or save error message
  diagnostics: [],
  // Warnings of the last build (they depend on the parameters): shown after the text's.
  buildWarnings: [],
  picked: null,        // {name, source, line}
  timings: [],         // ms from a change to the new picture
  glb: null,           // bytes of the shown model
};
window.fnt = state;

// The same state as attributes of <body>, for tests to wait on without polling scripts:
// data-ready once the first model is on screen, data-frames counting the models shown,
// data-building while a build is in flight, data-version of the source in the editor.
function publish() {
  const b = document.body.dataset;
  b.ready = state.builds > 0 ? '1' : '0';
  b.frames = String(state.builds);
  b.building = state.building ? '1' : '0';
  b.version = String(state.version);
  b.modelVersion = String(state.modelVersion);
  b.nodes = String(state.nodes);
  b.triangles = String(state.triangles);
}

// ---------------------------------------------------------------- the view

const canvas = $('canvas');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, alpha: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
renderer.toneMapping = THREE.ACESFilmicToneMapping;
const scene = new THREE.Scene();
const background = new THREE.Color(0xdfe3e6);
scene.background = background;
// A room-like environment map: metals (bronze finials, lead domes) reflect something.
// Prefiltering it takes milliseconds on a GPU but half a minute in a software renderer
// (headless Chromium's SwiftShader, a machine without a GPU), which would freeze the page
// before its first picture; there a sky light stands in for it.
const gl = renderer.getContext();
const glInfo = gl.getExtension('WEBGL_debug_renderer_info');
state.gpu = String(gl.getParameter(glInfo ? glInfo.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
state.softwareGl = /swiftshader|llvmpipe|softpipe|software/i.test(state.gpu);
if (state.softwareGl) {
  scene.add(new THREE.HemisphereLight(0xe8eef2, 0x8a8272, 1.6));
} else {
  const pmrem = new THREE.PMREMGenerator(renderer);
  scene.environment = pmrem.fromScene(new RoomEnvironment(), 0.04).texture;
  pmrem.dispose();
}
const sun = new THREE.DirectionalLight(0xffffff, 1.2);
sun.position.set(8, 14, 6);
scene.add(sun);
// The ground grid: 1 m squares, a thicker line every 5 m.
const grid = new THREE.GridHelper(60, 60, 0x8a9399, 0xb4bcc1);
scene.add(grid);
const grid5 = new THREE.GridHelper(60, 12, 0x6d777d, 0x6d777d);
grid5.position.y = 0.001;
scene.add(grid5);

const camera = new THREE.PerspectiveCamera(45, 1, 0.05, 2000);
camera.position.set(14, 8, 14);
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 2, 0);
controls.enableDamping = false;
controls.addEventListener('change', () => { showCamera(); render(); });

let model = null;
let framed = false;
const loader = new GLTFLoader();

function resize() {
  const r = $('view').getBoundingClientRect();
  renderer.setSize(r.width, r.height, false);
  camera.aspect = r.width / Math.max(1, r.height);
  camera.updateProjectionMatrix();
  render();
}
window.addEventListener('resize', resize);

function render() {
  renderer.render(scene, camera);
}

function frame(obj) {
  const box = new THREE.Box3().setFromObject(obj);
  if (box.isEmpty()) return;
  const size = box.getSize(new THREE.Vector3());
  const centre = box.getCenter(new THREE.Vector3());
  const r = Math.max(size.x, size.y, size.z);
  controls.target.copy(centre);
  camera.position.set(centre.x + r * 1.1, centre.y + r * 0.55, centre.z + r * 1.1);
  controls.update();
}

function showModel(gltf, bytes, info, t0) {
  if (model) {
    scene.remove(model);
    model.traverse((o) => { if (o.geometry) o.geometry.dispose(); });
  }
  model = gltf.scene;
  scene.add(model);
  let objects = 0;
  model.traverse(() => objects++);
  state.objects = objects;
  state.nodes = info.nodes;
  state.triangles = info.triangles;
  state.modelVersion = info.version;
  state.glb = bytes;
  state.builds++;
  if (!framed) { frame(model); framed = true; }
  hover.clear();
  pick(null);
  render();
  state.timings.push(performance.now() - t0);
  publish();
  status(`${info.nodes} nodes, ${info.triangles} triangles · built in ${info.ms} ms, shown in ${Math.round(performance.now() - t0)} ms`);
}

// ---------------------------------------------------------------- building

let inflight = null;
let pending = false;

function query(extra = {}) {
  const p = new URLSearchParams();
  if (state.preset) p.set('preset', state.preset);
  p.set('seed', String(state.seed));
  // Generated textures cost a second per build; the live view uses their average colours
  // unless asked (docs/serve.md has the figures).
  p.set('textures', $('textures').checked ? 'embedded' : 'none');
  for (const [k, v] of Object.entries(state.values)) p.set(k, String(v));
  for (const [k, v] of Object.entries(extra)) p.set(k, String(v));
  return p;
}

// Rebuilds with the current values; a newer change aborts the request in flight, so the
// picture always catches up with the last change and never shows an older one after it.
async function rebuild() {
  if (inflight) inflight.abort();
  const ctrl = new AbortController();
  inflight = ctrl;
  state.building = true;
  publish();
  const t0 = performance.now();
  const q = query({ client: clientId });
  try {
    const res = await fetch('/api/model.glb?' + q, { signal: ctrl.signal });
    if (!res.ok) {
      const body = await res.json().catch(() => ({}));
      if (res.status === 409 && /superseded/.test(body.error || '')) return;
      throw new Error(body.error || res.statusText);
    }
    const bytes = await res.arrayBuffer();
    const info = {
      nodes: +res.headers.get('x-fnt-nodes'),
      triangles: +res.headers.get('x-fnt-triangles'),
      ms: res.headers.get('x-fnt-build-ms'),
      version: +res.headers.get('x-fnt-version'),
    };
    const warned = res.headers.get('x-fnt-warnings');
    const gltf = await loader.parseAsync(bytes, '');
    if (ctrl !== inflight) return;
    state.error = null;
    state.buildWarnings = warned ? JSON.parse(decodeURIComponent(warned)) : [];
    renderDiagnostics();
    showModel(gltf, bytes, info, t0);
  } catch (e) {
    if (e.name === 'AbortError') return;
    state.error = String(e.message || e);
    status(state.error, true);
  } finally {
    if (ctrl === inflight) { inflight = null; state.building = false; publish(); }
  }
}

let timer = null;
function scheduleRebuild() {
  clearTimeout(timer);
  timer = setTimeout(rebuild, 15);
}

function status(text, err = false) {
  const s = $('status');
  s.textContent = text;
  s.classList.toggle('err', err);
}

// ---------------------------------------------------------------- the parameter panel

function presetValue(name) {
  const p = state.params.presets.find((p) => p.name === state.preset);
  return p && name in p.set ? p.set[name] : undefined;
}

// What an attr is when the user has not touched it: the preset's value if it sets a
// constant, else the default.
function baseValue(a) {
  const v = presetValue(a.name);
  if (v !== undefined && (typeof v !== 'string' || a.type === 'string')) return v;
  return a.default;
}

function currentValue(a) {
  return a.name in state.values ? state.values[a.name] : baseValue(a);
}

// @Group sections, @Hidden attrs left out. The server sends the attrs in display order
// (@Order, sections where their first attr falls: src/serve/panel.rs, as `fnt params`).
function groups(attrs) {
  const out = new Map();
  for (const a of attrs.filter((a) => !a.hidden)) {
    const g = a.group || 'General';
    if (!out.has(g)) out.set(g, []);
    out.get(g).push(a);
  }
  return out;
}

function buildPanel() {
  const sel = $('preset');
  sel.replaceChildren(new Option('(defaults)', ''));
  for (const p of state.params.presets) sel.add(new Option(p.name, p.name));
  sel.value = state.params.presets.some((p) => p.name === state.preset) ? state.preset : '';
  state.preset = sel.value;
  for (const k of Object.keys(state.values)) {
    if (!state.params.attrs.some((a) => a.name === k && !a.hidden)) delete state.values[k];
  }
  const box = $('attrs');
  box.replaceChildren();
  for (const [g, attrs] of groups(state.params.attrs)) {
    const fs = document.createElement('fieldset');
    const lg = document.createElement('legend');
    lg.textContent = g;
    fs.append(lg);
    for (const a of attrs) fs.append(attrControl(a));
    box.append(fs);
  }
}

function attrControl(a) {
  const wrap = document.createElement('div');
  wrap.className = 'attr';
  wrap.dataset.attr = a.name;
  const row = document.createElement('div');
  row.className = 'row';
  const label = document.createElement('label');
  label.textContent = a.name;
  label.title = a.description || a.name;
  const id = 'attr-' + a.name;
  label.htmlFor = id;
  row.append(label);
  let set; // shows a value in the control(s)
  const change = (v) => {
    state.values[a.name] = v;
    wrap.classList.toggle('changed', true);
    scheduleRebuild();
  };
  if (a.enum) {
    const s = document.createElement('select');
    s.id = id;
    a.enum.forEach((v, i) => s.add(new Option(String(v), String(i))));
    s.onchange = () => change(a.enum[+s.value]);
    set = (v) => { s.value = String(a.enum.findIndex((x) => x === v)); };
    row.append(s);
  } else if (a.type === 'boolean') {
    const c = document.createElement('input');
    c.type = 'checkbox';
    c.id = id;
    c.onchange = () => change(c.checked);
    set = (v) => { c.checked = !!v; };
    row.append(c);
  } else if (a.type === 'number') {
    const n = document.createElement('input');
    n.type = 'number';
    n.id = id;
    n.step = 'any';
    if (a.range) {
      const r = document.createElement('input');
      r.type = 'range';
      r.id = id + '-slider';
      r.min = a.range[0];
      r.max = a.range[1];
      const whole = Number.isInteger(a.range[0]) && Number.isInteger(a.range[1]) && Number.isInteger(a.default);
      r.step = whole ? 1 : (a.range[1] - a.range[0]) / 200;
      n.min = a.range[0];
      n.max = a.range[1];
      r.oninput = () => { n.value = r.value; change(+r.value); };
      n.onchange = () => {
        if (n.value === '' || !Number.isFinite(+n.value)) return;
        r.value = n.value;
        change(+n.value);
      };
      set = (v) => { r.value = v; n.value = v; };
      row.append(r);
    } else {
      n.onchange = () => { if (n.value !== '' && Number.isFinite(+n.value)) change(+n.value); };
      set = (v) => { n.value = v; };
    }
    row.append(n);
  } else {
    const t = document.createElement('input');
    t.id = id;
    t.onchange = () => change(t.value);
    set = (v) => { t.value = v ?? ''; };
    row.append(t);
  }
  const reset = document.createElement('button');
  reset.className = 'reset';
  reset.textContent = '↺';
  reset.title = 'reset to ' + (state.preset ? 'the preset' : 'the default');
  reset.onclick = () => {
    delete state.values[a.name];
    wrap.classList.remove('changed');
    set(baseValue(a));
    scheduleRebuild();
  };
  row.append(reset);
  wrap.append(row);
  if (a.description) {
    const p = document.createElement('p');
    p.className = 'help';
    p.textContent = a.description;
    wrap.append(p);
  }
  set(currentValue(a));
  wrap.classList.toggle('changed', a.name in state.values);
  wrap.refresh = () => { set(currentValue(a)); wrap.classList.toggle('changed', a.name in state.values); };
  return wrap;
}

$('preset').onchange = () => {
  state.preset = $('preset').value;
  state.values = {};
  for (const w of document.querySelectorAll('.attr')) w.refresh();
  scheduleRebuild();
};
$('textures').onchange = () => scheduleRebuild();
$('seed').onchange = () => {
  const v = Math.max(0, Math.floor(+$('seed').value || 0));
  $('seed').value = v;
  state.seed = v;
  scheduleRebuild();
};

async function loadParams() {
  const res = await fetch('/api/params');
  if (!res.ok) return false;
  state.params = await res.json();
  state.file = state.params.file;
  $('file').textContent = state.file;
  document.title = state.file + ' — fnt serve';
  buildPanel();
  return true;
}

// ---------------------------------------------------------------- the source pane

const text = $('text');
const gutter = $('gutter');
let editorDirty = false;

function lineCount() {
  return text.value.split('\n').length;
}

// The text's diagnostics, then the last build's warnings.
function allDiagnostics() {
  return state.diagnostics.concat(state.buildWarnings.map((d) => ({ ...d, build: true })));
}

function renderGutter() {
  const marks = new Map();
  for (const d of allDiagnostics()) {
    if (d.line && (d.file === state.file || !d.file)) {
      if (marks.get(d.line) !== 'err') marks.set(d.line, d.severity === 'error' ? 'err' : 'warn');
    }
  }
  const n = lineCount();
  const parts = [];
  for (let i = 1; i <= n; i++) {
    const m = marks.get(i);
    parts.push(m ? `<span class="${m}" data-line="${i}">${i}</span>` : String(i));
  }
  gutter.innerHTML = parts.join('\n') + '\n';
  gutter.scrollTop = text.scrollTop;
}

function renderDiagnostics() {
  const ul = $('diagnostics');
  ul.replaceChildren();
  const all = allDiagnostics();
  if (!all.length) {
    const li = document.createElement('li');
    li.className = 'ok';
    li.textContent = 'no problems';
    ul.append(li);
  }
  for (const d of all) {
    const li = document.createElement('li');
    li.className = d.severity;
    li.dataset.line = d.line ?? '';
    if (d.build) li.dataset.build = '1';
    const where = d.line ? `${d.file}:${d.line}:${d.column}` : (d.file || state.file);
    const when = d.build ? ' (building with these values)' : '';
    li.textContent = `${where} ${d.severity}${when}: ${d.message}` + (d.help ? `\n  help: ${d.help}` : '');
    if (d.line) li.onclick = () => markLine(d.line, true);
    ul.append(li);
  }
  renderGutter();
}

// Highlights a source line (and scrolls to it when asked).
function markLine(line, scroll) {
  const mark = $('line-mark');
  if (!line) { mark.hidden = true; return; }
  if (scroll) {
    const want = (line - 1) * LINE_PX - text.clientHeight / 3;
    text.scrollTop = Math.max(0, want);
  }
  mark.dataset.line = line;
  mark.style.top = `${4 + (line - 1) * LINE_PX - text.scrollTop}px`;
  mark.hidden = false;
}

text.addEventListener('scroll', () => {
  gutter.scrollTop = text.scrollTop;
  const m = $('line-mark');
  if (!m.hidden) markLine(+m.dataset.line, false);
});
text.addEventListener('input', () => {
  editorDirty = true;
  $('dirty').textContent = 'not saved';
  renderGutter();
});
text.addEventListener('keydown', (e) => {
  if ((e.ctrlKey || e.metaKey) && e.key === 's') { e.preventDefault(); saveSource(); }
});
$('save').onclick = () => saveSource();

async function saveSource() {
  const res = await fetch('/api/source', {
    method: 'PUT',
    headers: { 'X-Fnt': '1', 'If-Match': String(state.version), 'Content-Type': 'text/plain; charset=utf-8' },
    body: text.value,
  });
  const body = await res.json().catch(() => ({}));
  if (res.ok) {
    editorDirty = false;
    $('dirty').textContent = '';
    // The server's change event brings the new version, params and model.
    await refresh();
  } else {
    state.error = body.error || res.statusText;
    state.diagnostics = body.diagnostics || [];
    renderDiagnostics();
    // Show the first error where it is, as an editor does.
    const first = state.diagnostics.find((d) => d.severity === 'error' && d.line && (d.file === state.file || !d.file));
    if (first) markLine(first.line, true);
    status(`not saved: ${state.error}`, true);
  }
}

// Which rule's lines the pointer is over in the source pane.
function ruleAt(line) {
  return (state.params?.rules || []).find((r) => line >= r.line && line <= r.end_line);
}

text.addEventListener('mousemove', (e) => {
  const r = text.getBoundingClientRect();
  const line = Math.floor((e.clientY - r.top - 4 + text.scrollTop) / LINE_PX) + 1;
  const rule = ruleAt(line);
  hover.show(rule ? rule.name : null);
});
text.addEventListener('mouseleave', () => hover.show(null));

// ---------------------------------------------------------------- picking and hovering

const highlight = new THREE.MeshStandardMaterial({ color: 0xffa726, emissive: 0x803000, roughness: 0.5 });
const pickMat = new THREE.MeshStandardMaterial({ color: 0x3fa9f5, emissive: 0x0a3a66, roughness: 0.5 });

function sourceOf(obj) {
  for (let o = obj; o; o = o.parent) {
    if (o.userData && o.userData.source) return { obj: o, source: o.userData.source };
  }
  return null;
}

// The three.js node of a glTF node: GLTFLoader turns a node with a mesh of several
// primitives into a Group, and names the meshes after the node.
function meshesOf(obj) {
  const out = [];
  obj.traverse((o) => { if (o.isMesh) out.push(o); });
  return out;
}

function paint(meshes, mat) {
  for (const m of meshes) {
    if (!m.userData.ownMaterial) m.userData.ownMaterial = m.material;
    m.material = mat;
  }
}
function unpaint(meshes) {
  for (const m of meshes) {
    if (m.userData.ownMaterial) { m.material = m.userData.ownMaterial; delete m.userData.ownMaterial; }
  }
}

const hover = {
  rule: null,
  meshes: [],
  clear() { this.rule = null; this.meshes = []; },
  show(rule) {
    if (rule === this.rule) return;
    unpaint(this.meshes);
    this.rule = rule;
    this.meshes = [];
    if (rule && model) {
      model.traverse((o) => {
        if (o.isMesh) {
          const s = sourceOf(o);
          if (s && s.obj.name.replace(/_\d+$/, '') === rule) this.meshes.push(o);
        }
      });
      paint(this.meshes, highlight);
    }
    state.hovered = { rule, meshes: this.meshes.length };
    render();
  },
};

let picked = [];
function pick(obj) {
  unpaint(picked);
  picked = [];
  const box = $('pick');
  if (!obj) {
    state.picked = null;
    box.hidden = true;
    markLine(null);
    render();
    return;
  }
  const s = sourceOf(obj);
  const name = (s ? s.obj.name : obj.name) || '(unnamed)';
  const source = s ? s.source : '';
  const line = +(source.match(/:(\d+)$/) || [])[1] || null;
  const rule = line ? ruleAt(line) : null;
  const chain = [];
  for (let o = s ? s.obj : obj; o && o !== model; o = o.parent) if (o.userData && o.userData.source && o.name) chain.unshift(o.name.replace(/_\d+$/, ''));
  state.picked = { name, source, line, rule: rule ? rule.name : null, chain };
  picked = meshesOf(s ? s.obj : obj);
  paint(picked, pickMat);
  box.replaceChildren();
  const b = document.createElement('b');
  b.textContent = name;
  box.append(b, document.createElement('br'));
  box.append(`rule ${rule ? rule.name : '?'} · ${source || 'no source'}`, document.createElement('br'));
  const path = document.createElement('span');
  path.className = 'help';
  path.textContent = chain.join(' › ');
  box.append(path);
  box.hidden = false;
  if (line) markLine(line, true);
  render();
}

const raycaster = new THREE.Raycaster();
let downAt = null;
canvas.addEventListener('pointerdown', (e) => { downAt = [e.clientX, e.clientY]; });
canvas.addEventListener('pointerup', (e) => {
  if (!downAt || Math.hypot(e.clientX - downAt[0], e.clientY - downAt[1]) > 4 || !model) return;
  const r = canvas.getBoundingClientRect();
  const p = new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(p, camera);
  const hit = raycaster.intersectObject(model, true)[0];
  pick(hit ? hit.object : null);
});

// ---------------------------------------------------------------- photo and camera

const photo = $('photo');
function setPhoto(file) {
  if (!file || !file.type.startsWith('image/')) return;
  if (photo.src.startsWith('blob:')) URL.revokeObjectURL(photo.src);
  photo.src = URL.createObjectURL(file);
  photo.hidden = false;
  photoLayer();
  $('photo-panel').open = true;
}
function photoLayer() {
  const over = $('photo-over').checked;
  photo.style.opacity = $('photo-opacity').value;
  photo.classList.toggle('over', over);
  // Behind the model, the photo shows through a transparent background.
  scene.background = photo.hidden || over ? background : null;
  grid.visible = grid5.visible = photo.hidden;
  render();
}
$('photo-opacity').oninput = photoLayer;
$('photo-over').onchange = photoLayer;
$('photo-file').onchange = (e) => setPhoto(e.target.files[0]);
$('photo-clear').onclick = () => { photo.hidden = true; photo.removeAttribute('src'); photoLayer(); };
const view = $('view');
view.addEventListener('dragover', (e) => { e.preventDefault(); view.classList.add('dropping'); });
view.addEventListener('dragleave', () => view.classList.remove('dropping'));
view.addEventListener('drop', (e) => {
  e.preventDefault();
  view.classList.remove('dropping');
  setPhoto(e.dataTransfer.files[0]);
});

// The camera as a photographer would measure it: eye height, horizontal distance from
// the point looked at, direction around it, and the vertical field of view.
function showCamera() {
  const t = controls.target;
  const d = new THREE.Vector3().subVectors(camera.position, t);
  const set = (id, v) => { if (document.activeElement !== $(id)) $(id).value = (+v).toFixed(id === 'cam-azimuth' || id === 'cam-fov' ? 0 : 2); };
  set('cam-height', camera.position.y);
  set('cam-distance', Math.hypot(d.x, d.z));
  set('cam-azimuth', THREE.MathUtils.radToDeg(Math.atan2(d.x, d.z)));
  set('cam-target', t.y);
  set('cam-fov', camera.fov);
}
function applyCamera() {
  const h = +$('cam-height').value, dist = Math.max(0.1, +$('cam-distance').value);
  const az = THREE.MathUtils.degToRad(+$('cam-azimuth').value), ty = +$('cam-target').value;
  const fov = Math.min(120, Math.max(5, +$('cam-fov').value || 45));
  if (![h, dist, az, ty].every(Number.isFinite)) return;
  controls.target.set(controls.target.x, ty, controls.target.z);
  camera.position.set(controls.target.x + dist * Math.sin(az), h, controls.target.z + dist * Math.cos(az));
  camera.fov = fov;
  camera.updateProjectionMatrix();
  controls.update();
}
for (const id of ['cam-height', 'cam-distance', 'cam-azimuth', 'cam-target', 'cam-fov']) $(id).onchange = applyCamera;

// ---------------------------------------------------------------- downloads and presets

function download(name, blob) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
const stem = () => state.file.replace(/\.fnt$/, '') || 'model';
$('dl-glb').onclick = () => { if (state.glb) download(`${stem()}.glb`, new Blob([state.glb], { type: 'model/gltf-binary' })); };
$('dl-png').onclick = () => { render(); canvas.toBlob((b) => download(`${stem()}.png`, b), 'image/png'); };

function presetName() {
  const n = $('preset-name').value.trim();
  if (!n) { status('type a preset name first', true); $('preset-name').focus(); }
  return n;
}
$('dl-preset').onclick = async () => {
  const n = presetName();
  if (!n) return;
  const q = query({ name: n });
  q.delete('seed');
  q.delete('textures');
  const res = await fetch('/api/preset.fnt?' + q);
  if (res.ok) download(`${n}.fnt`, await res.blob());
  else status((await res.json()).error, true);
};
$('save-preset').onclick = async () => {
  const n = presetName();
  if (!n) return;
  if (editorDirty) { status('save or undo the source edits first', true); return; }
  const q = query({ name: n });
  q.delete('seed');
  q.delete('textures');
  const res = await fetch('/api/preset?' + q, { method: 'POST', headers: { 'X-Fnt': '1', 'If-Match': String(state.version) } });
  const body = await res.json().catch(() => ({}));
  if (!res.ok) { status(`preset not saved: ${body.error}`, true); return; }
  state.preset = n;
  state.values = {};
  await refresh();
  status(`saved preset ${n}`);
};

// ---------------------------------------------------------------- live reload

// Brings the page up to the server's version of the file: source, diagnostics, panel
// and model. A broken file keeps the last good model and panel.
async function refresh() {
  const [src, diag] = await Promise.all([fetch('/api/source').then((r) => r.json()), fetch('/api/diagnostics').then((r) => r.json())]);
  state.diagnostics = diag.diagnostics;
  if (!editorDirty && src.text !== text.value) {
    const top = text.scrollTop;
    text.value = src.text;
    text.scrollTop = top;
  }
  state.version = src.version;
  publish();
  renderDiagnostics();
  if (diag.ok) {
    if (await loadParams()) await rebuild();
  } else {
    const e = state.diagnostics.find((d) => d.severity === 'error');
    status(`the file has errors${e && e.line ? ' at line ' + e.line : ''}; showing the last good model`, true);
  }
}

function listen() {
  const es = new EventSource('/api/events');
  es.addEventListener('source', (e) => { if (+e.data !== state.version) refresh(); });
}

// ---------------------------------------------------------------- start

resize();
showCamera();
refresh().then(listen);

// For tests and scripts: the screen position of a column that a click there would pick
// (its centre is in view and nothing is in front of it), or null.
window.fntColumnOnScreen = () => {
  if (!model) return null;
  const r = canvas.getBoundingClientRect();
  const cols = [];
  model.traverse((o) => { if (o.userData?.source && o.name.replace(/_\d+$/, '') === 'Column') cols.push(o); });
  for (const col of cols) {
    const c = new THREE.Box3().setFromObject(col).getCenter(new THREE.Vector3()).project(camera);
    if (!(Math.abs(c.x) < 0.95 && Math.abs(c.y) < 0.95 && c.z < 1)) continue;
    raycaster.setFromCamera(new THREE.Vector2(c.x, c.y), camera);
    const hit = raycaster.intersectObject(model, true)[0];
    let o = hit?.object;
    while (o && o !== col) o = o.parent;
    if (o) return { x: r.left + (c.x + 1) / 2 * r.width, y: r.top + (1 - c.y) / 2 * r.height };
  }
  return null;
};

// For tests and scripts: how many parts of the shown model a rule made.
window.fntCount = (rule) => {
  let n = 0;
  model?.traverse((o) => { if (o.userData?.source && o.name.replace(/_\d+$/, '') === rule) n++; });
  return n;
};
