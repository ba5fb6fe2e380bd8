// End-to-end test of `fnt serve` in Debian's Chromium (playwright-core, no downloaded
// browser): the page builds the şadırvan, follows the panel, picks a column, shows a
// broken save's diagnostic while keeping the last good model, and saves a preset that the
// command line then builds. Screenshots go to target/serve-e2e/.
//
//   node tools/serve-e2e.mjs [path/to/fnt]
import { chromium } from 'playwright-core';
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const root = path.resolve(path.dirname(new URL(import.meta.url).pathname), '..');
const fnt = process.argv[2] || path.join(root, 'target/release/fnt');
const shots = path.join(root, 'target/serve-e2e');
fs.mkdirSync(shots, { recursive: true });
const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'fnt-e2e-'));
const file = path.join(dir, 'shadirvan.fnt');
fs.copyFileSync(path.join(root, 'rules/shadirvan.fnt'), file);
const original = fs.readFileSync(file, 'utf8');

function check(ok, what) {
  if (!ok) throw new Error('FAILED: ' + what);
  console.log('ok -', what);
}

const server = spawn(fnt, ['serve', file, '--port', '0'], { stdio: ['ignore', 'pipe', 'inherit'] });
const url = await new Promise((resolve, reject) => {
  let out = '';
  server.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/http:\/\/[\d.:]+\//);
    if (m) resolve(m[0]);
  });
  server.on('exit', (c) => reject(new Error('fnt serve exited with ' + c)));
  setTimeout(() => reject(new Error('no address printed')), 20000);
});
const browser = await chromium.launch({
  executablePath: '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'],
});
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 850 } });
  page.on('pageerror', (e) => console.log('page error:', e.message));
  await page.goto(url);
  const builds = () => page.evaluate(() => window.fnt.builds);
  const waitBuilds = async (n) => page.waitForFunction((n) => window.fnt.builds >= n && !window.fnt.building, n, { timeout: 60000, polling: 100 });
  // Small grey copy of the canvas, to compare pictures.
  const pixels = () => page.evaluate(() => {
    const c = document.createElement('canvas');
    c.width = 96; c.height = 64;
    const g = c.getContext('2d');
    g.drawImage(document.getElementById('canvas'), 0, 0, 96, 64);
    return Array.from(g.getImageData(0, 0, 96, 64).data);
  });
  // The canvas's own pixels too: headless page screenshots may not composite WebGL.
  const shot = async (name) => {
    await page.screenshot({ path: path.join(shots, name + '.png') });
    const url = await page.evaluate(() => document.getElementById('canvas').toDataURL('image/png'));
    fs.writeFileSync(path.join(shots, name + '-canvas.png'), Buffer.from(url.split(',')[1], 'base64'));
  };
  const diff = (a, b) => a.reduce((s, v, i) => s + Math.abs(v - b[i]), 0) / a.length;
  await waitBuilds(1).catch(async (e) => { await shot('0-failed'); console.log(await page.evaluate(() => JSON.stringify({ ...window.fnt, glb: null }))); throw e; });
  await shot('1-start');
  const nodes0 = await page.evaluate(() => window.fnt.nodes);
  const pix0 = await pixels();
  check(nodes0 > 0, `the default model is shown (${nodes0} nodes)`);

  let n = await builds();
  await page.selectOption('#attr-column_count', { label: '6' });
  await waitBuilds(n + 1);
  n = await builds();
  await page.selectOption('#attr-pool_shape', { label: 'circle' });
  await waitBuilds(n + 1);
  await shot('2-six-columns-round-pool');
  const nodes1 = await page.evaluate(() => window.fnt.nodes);
  const pix1 = await pixels();
  check(nodes1 < nodes0, `six columns have fewer nodes (${nodes1} < ${nodes0})`);
  check(diff(pix0, pix1) > 0.5, `the picture changed (mean pixel difference ${diff(pix0, pix1).toFixed(2)})`);
  const timings = await page.evaluate(() => window.fnt.timings);
  console.log('change → picture ms:', timings.map((t) => Math.round(t)).join(' '));

  // Click on a column: project one column's centre to the screen.
  const at = await page.evaluate(() => window.fntColumnOnScreen());
  check(at !== null, 'a column is on screen');
  await page.mouse.click(at.x, at.y);
  await page.waitForFunction(() => window.fnt.picked, null, { timeout: 10000, polling: 100 });
  const picked = await page.evaluate(() => window.fnt.picked);
  const pickText = await page.textContent('#pick');
  await shot('3-picked-column');
  const columnLine = original.split('\n').findIndex((l) => l.startsWith('Column -->')) + 1;
  check(picked.chain.includes('Column') && pickText.includes('Column'), `the pick shows Column (${picked.chain.join(' › ')})`);
  check(picked.line > 0 && pickText.includes(`shadirvan.fnt:${picked.line}`), `and its source line (${picked.source})`);
  const marked = await page.evaluate(() => { const m = document.getElementById('line-mark'); return m.hidden ? 0 : +m.dataset.line; });
  check(marked === picked.line, `the source pane marks line ${picked.line}`);

  // Break the source and save: the diagnostic at its line, the model kept.
  const before = await builds();
  const pixBefore = await pixels();
  const broken = original.replace('Column --> material(column_texture)', 'Column --> materal(column_texture)');
  await page.fill('#text', broken);
  await page.click('#save');
  await page.waitForSelector('#diagnostics li.error', { timeout: 20000 });
  await shot('4-broken-source');
  const diag = await page.textContent('#diagnostics li.error');
  check(diag.includes(`shadirvan.fnt:${columnLine}:`), `the diagnostic is at line ${columnLine}: ${diag.split('\n')[0]}`);
  check(await page.$(`#gutter span.err[data-line="${columnLine}"]`) !== null, 'the gutter marks the line');
  check(fs.readFileSync(file, 'utf8') === original, 'the file is unchanged');
  check((await builds()) === before && diff(pixBefore, await pixels()) < 0.01, 'the last good model is still shown');

  // Undo, then save the current parameters as a preset and build it from the CLI.
  await page.fill('#text', original);
  await page.click('#save');
  await page.waitForSelector('#diagnostics li.ok', { timeout: 20000 });
  await page.fill('#preset-name', 'e2e_six');
  n = await builds();
  await page.click('#save-preset');
  await waitBuilds(n + 1);
  await shot('5-saved-preset');
  const saved = fs.readFileSync(file, 'utf8');
  check(/preset e2e_six \{\n  pool_shape = "circle"\n  column_count = 6\n\}/.test(saved), 'the preset block is in the file');
  const glb = path.join(shots, 'e2e_six.glb');
  execFileSync(fnt, ['build', file, '--preset', 'e2e_six', '-o', glb, '--textures', 'none'], { stdio: 'inherit' });
  const json = fs.readFileSync(glb).toString('latin1');
  check((json.match(/"name":"Column"/g) || []).length === 6, 'the CLI builds the preset with six columns');
  console.log('all passed; screenshots in', shots);
} finally {
  await browser.close();
  server.kill();
  fs.rmSync(dir, { recursive: true, force: true });
}
