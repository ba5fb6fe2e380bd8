// End-to-end test of `fnt serve` in Debian's Chromium (playwright-core, no downloaded
// browser), driven the way a user drives the page: it waits for the first picture, changes
// parameters with the panel's list and slider, clicks a column and sees its rule in the
// source pane, picks a preset, breaks the source (the diagnostic at its line, the last
// good model kept), saves the parameters as a preset that the command line then builds,
// edits the file on disk (the page reloads over server-sent events), and sees a warning
// only the build can give listed at its line. Screenshots of
// each step go to target/serve-e2e/.
//
// Every wait has a timeout and a watchdog ends the whole run, so it cannot hang; any
// failed check exits non-zero.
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
fs.rmSync(shots, { recursive: true, force: true });
fs.mkdirSync(shots, { recursive: true });
const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'fnt-e2e-'));
const file = path.join(dir, 'shadirvan.fnt');
fs.copyFileSync(path.join(root, 'rules/shadirvan.fnt'), file);
const original = fs.readFileSync(file, 'utf8');
// A machine under load builds slowly; nothing here should take longer than this.
const WAIT = 60000;

let server = null;
let browser = null;
function cleanUp() {
  if (server && server.exitCode === null) server.kill('SIGKILL');
  fs.rmSync(dir, { recursive: true, force: true });
}
const watchdog = setTimeout(() => {
  console.error('FAILED: the whole test took longer than 6 minutes');
  cleanUp();
  process.exit(1);
}, 6 * 60000);

function check(ok, what) {
  if (!ok) throw new Error('FAILED: ' + what);
  console.log('ok -', what);
}

let failed = false;
try {
  server = spawn(fnt, ['serve', file, '--port', '0'], { stdio: ['ignore', 'pipe', 'inherit'] });
  const url = await new Promise((resolve, reject) => {
    let out = '';
    server.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/http:\/\/[\d.:]+\//);
      if (m) resolve(m[0]);
    });
    server.on('exit', (c) => reject(new Error('fnt serve exited with ' + c)));
    setTimeout(() => reject(new Error('fnt serve printed no address in 20 s')), 20000);
  });
  // playwright-core gives the browser a fresh temporary profile (--user-data-dir) itself.
  browser = await chromium.launch({
    executablePath: '/usr/bin/chromium',
    timeout: WAIT,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      // WebGL without a GPU: SwiftShader through ANGLE (as tools/crosscheck.mjs).
      '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
  const page = await browser.newPage({ viewport: { width: 1500, height: 850 } });
  page.setDefaultTimeout(WAIT);
  const errors = [];
  page.on('pageerror', (e) => { errors.push(e.message); console.log('page error:', e.message); });
  await page.goto(url);

  const body = (key) => page.evaluate((k) => document.body.dataset[k], key);
  const frames = async () => +(await body('frames'));
  // Waits until the page shows a model newer than frame `n`, with no build in flight.
  const waitFrame = (n, what) => page
    .waitForFunction((n) => +document.body.dataset.frames > n && document.body.dataset.building === '0', n, { timeout: WAIT })
    .catch(async (e) => {
      await shot('failed');
      throw new Error(`FAILED: no new picture after ${what} (${e.message.split('\n')[0]}); status: ${await page.textContent('#status')}`);
    });
  const info = () => page.evaluate(() => ({ nodes: window.fnt.nodes, triangles: window.fnt.triangles }));
  // A small copy of the canvas, to compare pictures.
  const pixels = () => page.evaluate(() => {
    const c = document.createElement('canvas');
    c.width = 96; c.height = 64;
    const g = c.getContext('2d');
    g.drawImage(document.getElementById('canvas'), 0, 0, 96, 64);
    return Array.from(g.getImageData(0, 0, 96, 64).data);
  });
  const diff = (a, b) => a.reduce((s, v, i) => s + Math.abs(v - b[i]), 0) / a.length;
  let shotNo = 0;
  async function shot(name) {
    const stem = path.join(shots, `${++shotNo}-${name}`);
    await page.screenshot({ path: stem + '.png', timeout: WAIT });
    // The canvas's own pixels too, in case the page screenshot misses a WebGL frame.
    const data = await page.evaluate(() => document.getElementById('canvas').toDataURL('image/png'));
    fs.writeFileSync(stem + '-canvas.png', Buffer.from(data.split(',')[1], 'base64'));
  }
  const lineOf = (text, prefix) => text.split('\n').findIndex((l) => l.startsWith(prefix)) + 1;

  // 1. The first picture.
  await page.waitForSelector('body[data-ready="1"][data-building="0"]', { timeout: WAIT })
    .catch(async (e) => { await shot('failed'); throw new Error('FAILED: no first picture: ' + e.message.split('\n')[0]); });
  await shot('start');
  const start = await info();
  const pix0 = await pixels();
  check(start.nodes > 0 && start.triangles > 0, `the default model is shown (${start.nodes} nodes, ${start.triangles} triangles)`);
  check(await page.evaluate(() => window.fntCount('Column')) === 8, 'with its eight columns');
  const background = pix0.slice(0, 4);
  check(pix0.some((v, i) => Math.abs(v - background[i % 4]) > 30), 'the canvas is not blank');

  // 2. The panel's lists: column_count, pool_shape.
  let n = await frames();
  await page.selectOption('#attr-column_count', { label: '6' });
  await waitFrame(n, 'column_count = 6');
  n = await frames();
  await page.selectOption('#attr-pool_shape', { label: 'circle' });
  await waitFrame(n, 'pool_shape = circle');
  await shot('six-columns-round-pool');
  const six = await info();
  const pix1 = await pixels();
  check(six.nodes < start.nodes, `six columns have fewer nodes (${six.nodes} < ${start.nodes})`);
  check(await page.evaluate(() => window.fntCount('Column')) === 6, 'the view has six columns');
  check(diff(pix0, pix1) > 0.5, `the picture changed (mean pixel difference ${diff(pix0, pix1).toFixed(2)})`);
  // 3. Click on a column: the pick names it, and the source pane jumps to its rule.
  const columnLine = lineOf(original, 'Column -->');
  const at = await page.evaluate(() => window.fntColumnOnScreen());
  check(at !== null, 'a column is on screen');
  await page.mouse.click(at.x, at.y);
  await page.waitForFunction(() => window.fnt.picked, null, { timeout: 20000 })
    .catch(async () => { await shot('failed'); throw new Error(`FAILED: clicking at ${Math.round(at.x)},${Math.round(at.y)} picked nothing`); });
  const picked = await page.evaluate(() => window.fnt.picked);
  const pickText = await page.textContent('#pick');
  await shot('picked-column');
  check(picked.chain.includes('Column') && pickText.includes('Column'), `the pick shows Column (${picked.chain.join(' › ')})`);
  check(picked.line > 0 && pickText.includes(`shadirvan.fnt:${picked.line}`), `and its source line (${picked.source})`);
  const mark = await page.evaluate(() => {
    const m = document.getElementById('line-mark');
    const t = document.getElementById('text');
    return { hidden: m.hidden, line: +m.dataset.line, top: parseFloat(m.style.top), height: t.clientHeight };
  });
  check(!mark.hidden && mark.line === picked.line, `the source pane marks line ${picked.line}`);
  check(mark.top >= 0 && mark.top < mark.height, `and has scrolled it into view (${Math.round(mark.top)} px from the top)`);
  // The marked line is where a rule of the picked shape's chain made it (the line numbers
  // move when the file is edited or formatted; the rule names do not).
  const lineText = original.split('\n')[picked.line - 1] || '';
  const inChain = picked.chain.filter((r) => new RegExp(`\\b${r}\\b`).test(lineText));
  check(columnLine > 0 && inChain.length > 0, `line ${picked.line} is a rule of the pick's chain (${inChain.join(', ')}): ${lineText.trim()}`);

  // 4. A slider (size), after the pick: the camera stays where it was, as for a photo.
  n = await frames();
  await page.fill('#attr-size-slider', '12');
  await waitFrame(n, 'the size slider');
  await shot('size-12');
  check(await page.inputValue('#attr-size') === '12', 'the slider moves its number box');
  check(await page.evaluate(() => window.fnt.values.size) === 12, 'and sets the value');
  const pix2 = await pixels();
  check(diff(pix1, pix2) > 0.5, `a wider fountain is a different picture (${diff(pix1, pix2).toFixed(2)})`);
  const timings = await page.evaluate(() => window.fnt.timings);
  console.log('change → picture ms:', timings.map((t) => Math.round(t)).join(' '));

  // 5. A preset from the picker: its values in the panel, its model in the view.
  n = await frames();
  await page.selectOption('#preset', 'kursunlu');
  await waitFrame(n, 'the kursunlu preset');
  await shot('preset-kursunlu');
  const preset = await page.evaluate(() => window.fnt.params.presets.find((p) => p.name === 'kursunlu').set);
  check(await page.evaluate(() => Object.keys(window.fnt.values).length) === 0, 'picking a preset drops the panel changes');
  if (typeof preset.column_count === 'number') {
    check(await page.evaluate(() => window.fntCount('Column')) === preset.column_count, `the view has kursunlu's ${preset.column_count} columns`);
  }
  const kursunlu = await info();
  check(kursunlu.triangles !== six.triangles, `the model is rebuilt (${kursunlu.triangles} triangles)`);

  // 6. Break the source and save: the diagnostic at its line, the model kept.
  const before = await frames();
  const pixBefore = await pixels();
  const broken = original.replace('Column --> material(column_texture)', 'Column --> materal(column_texture)');
  check(broken !== original, 'the source can be broken');
  await page.fill('#text', broken);
  await page.click('#save');
  await page.waitForSelector('#diagnostics li.error', { timeout: WAIT });
  await shot('broken-source');
  const diag = await page.textContent('#diagnostics li.error');
  check(diag.includes(`shadirvan.fnt:${columnLine}:`), `the diagnostic is at line ${columnLine}: ${diag.split('\n')[0]}`);
  check(await page.$(`#gutter span.err[data-line="${columnLine}"]`) !== null, 'the gutter marks the line');
  check(await page.evaluate(() => +document.getElementById('line-mark').dataset.line) === columnLine, 'the source pane shows the line');
  check(fs.readFileSync(file, 'utf8') === original, 'the file is unchanged');
  check((await frames()) === before && diff(pixBefore, await pixels()) < 0.01, 'the last good model is still shown');

  // 7. Undo; from the defaults, six columns and a round pool saved as a preset, built by the CLI.
  await page.fill('#text', original);
  await page.click('#save');
  await page.waitForSelector('#diagnostics li.ok', { timeout: WAIT });
  n = await frames();
  await page.selectOption('#preset', '');
  await waitFrame(n, 'the defaults');
  n = await frames();
  await page.selectOption('#attr-column_count', { label: '6' });
  await waitFrame(n, 'column_count = 6');
  n = await frames();
  await page.selectOption('#attr-pool_shape', { label: 'circle' });
  await waitFrame(n, 'pool_shape = circle');
  await page.fill('#preset-name', 'e2e_six');
  n = await frames();
  await page.click('#save-preset');
  await waitFrame(n, 'save as preset');
  await page.waitForFunction(() => document.getElementById('preset').value === 'e2e_six', null, { timeout: WAIT });
  await shot('saved-preset');
  const saved = fs.readFileSync(file, 'utf8');
  check(/\npreset e2e_six \{\n  pool_shape = "circle"\n  column_count = 6\n\}\n$/.test(saved), 'the preset block is at the end of the file');
  check(await page.evaluate(() => document.getElementById('text').value.includes('preset e2e_six {')), 'and in the source pane');
  const glb = path.join(shots, 'e2e_six.glb');
  execFileSync(fnt, ['build', file, '--preset', 'e2e_six', '--instancing', 'never', '-o', glb, '--textures', 'none'], { stdio: 'inherit', timeout: WAIT });
  const json = fs.readFileSync(glb).toString('latin1');
  check((json.match(/"name":"Column"/g) || []).length === 6, 'the CLI builds the preset with six columns');

  // 8. Edit the file on disk, as in another editor: the page reloads and rebuilds.
  const version = +(await body('version'));
  n = await frames();
  const edited = saved.replace('preset e2e_six {\n  pool_shape = "circle"\n  column_count = 6', 'preset e2e_six {\n  pool_shape = "circle"\n  column_count = 4');
  check(edited !== saved, 'the preset can be edited');
  fs.writeFileSync(file, edited);
  await page.waitForFunction((v) => +document.body.dataset.version > v, version, { timeout: WAIT });
  await waitFrame(n, 'the edit on disk');
  await shot('edited-on-disk');
  check(await page.evaluate(() => document.getElementById('text').value.includes('  column_count = 4\n}')), 'the source pane shows the edit');
  check(await page.evaluate(() => window.fntCount('Column')) === 4, 'and the view has four columns');

  // 9. A warning only the build can see (a split that overflows with these values) is
  // listed with the text's diagnostics, at its line.
  const version2 = +(await body('version'));
  n = await frames();
  const overflowing = edited.replace('{ (base_h): ColumnBase |', '{ (base_h * 100): ColumnBase |');
  check(overflowing !== edited, 'the column split can be made to overflow');
  fs.writeFileSync(file, overflowing);
  await page.waitForFunction((v) => +document.body.dataset.version > v, version2, { timeout: WAIT });
  await waitFrame(n, 'the overflowing edit');
  await page.waitForSelector('#diagnostics li.warning[data-build="1"]', { timeout: WAIT });
  await shot('build-warning');
  const warned = await page.textContent('#diagnostics li.warning[data-build="1"]');
  check(warned.includes(`shadirvan.fnt:${columnLine}:`) && warned.includes('overflow'), `the build's warning is listed at line ${columnLine}: ${warned.split('\n')[0]}`);
  check(await page.$(`#gutter span.warn[data-line="${columnLine}"]`) !== null, 'the gutter marks its line');
  check(errors.length === 0, `no errors on the page (${errors.join('; ')})`);
  console.log('all passed; screenshots in', shots);
} catch (e) {
  failed = true;
  console.error(e.message);
} finally {
  clearTimeout(watchdog);
  if (browser) await Promise.race([browser.close(), new Promise((r) => setTimeout(r, 10000))]);
  cleanUp();
}
process.exit(failed ? 1 : 0);
