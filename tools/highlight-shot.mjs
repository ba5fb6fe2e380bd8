#!/usr/bin/env node
// Renders a .fnt file highlighted by editors/fnt.tmLanguage.json (tokenized by
// vscode-textmate, as VS Code does) to a PNG, in headless Chromium:
//
//     npm ci --prefix tools     # once
//     node tools/highlight-shot.mjs [FILE [OUT.png [FIRST-LAST]]]
//
// Defaults: rules/shadirvan.fnt, docs/img/editors-highlight.png, lines 139-205. The colours
// follow VS Code's "Dark Modern" theme for the scopes the grammar uses.

import { writeFileSync, readFileSync, mkdtempSync, mkdirSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { loadGrammar, tokenize } from './grammar-test.mjs';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const file = process.argv[2] ?? path.join(root, 'rules', 'shadirvan.fnt');
const out = process.argv[3] ?? path.join(root, 'docs', 'img', 'editors-highlight.png');
const [first, last] = (process.argv[4] ?? '139-205').split('-').map(Number);

// Most specific scope prefix first.
const COLOURS = [
  ['comment', '#6a9955'],
  ['string', '#ce9178'],
  ['constant.character.escape', '#d7ba7d'],
  ['constant.numeric', '#b5cea8'],
  ['constant.language', '#569cd6'],
  ['storage', '#569cd6'],
  ['keyword.control', '#c586c0'],
  ['keyword.other', '#c586c0'],
  ['keyword.operator.arrow', '#c586c0'],
  ['keyword.operator', '#d4d4d4'],
  ['support.function.operation', '#dcdcaa'],
  ['entity.name.function.call', '#dcdcaa'],
  ['entity.name.function', '#4fc1ff'],
  ['entity.name.type', '#4ec9b0'],
  ['entity.name.namespace', '#4ec9b0'],
  ['entity.other.attribute-name', '#9cdcfe'],
  ['variable.other.constant', '#4fc1ff'],
  ['variable.parameter', '#9cdcfe'],
  ['variable', '#9cdcfe'],
  ['punctuation', '#d4d4d4'],
  ['invalid', '#f44747'],
];

function colour(scopes) {
  for (let i = scopes.length - 1; i > 0; i--) {
    const hit = COLOURS.find(([p]) => scopes[i].startsWith(p));
    if (hit) return hit[1];
  }
  return '#d4d4d4';
}

const esc = (s) => s.replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;');

const grammar = await loadGrammar();
const text = readFileSync(file, 'utf8');
const tokens = tokenize(grammar, text);
const lines = text.split(/\r?\n/);
let html = '';
for (let n = first; n <= Math.min(last, lines.length); n++) {
  const spans = tokens
    .filter((t) => t.line === n)
    .map((t) => `<span style="color:${colour(t.scopes)}">${esc(t.text)}</span>`)
    .join('');
  html += `<div><i>${n}</i>${spans || ' '}</div>`;
}
const page = `<!doctype html><meta charset="utf-8"><style>
body { margin: 0; background: #1f1f1f; }
pre { margin: 0; padding: 14px 18px; font: 13px/19px "DejaVu Sans Mono", monospace; color: #d4d4d4; white-space: pre; }
i { display: inline-block; width: 3.2em; margin-right: 1.2em; text-align: right; color: #6e7681; font-style: normal; }
h1 { margin: 0; padding: 8px 18px; font: 13px "DejaVu Sans", sans-serif; color: #cccccc; background: #181818; }
</style><h1>${esc(path.relative(root, file))}</h1><pre>${html}</pre>`;

const dir = mkdtempSync(path.join(os.tmpdir(), 'fnt-shot-'));
const pagePath = path.join(dir, 'page.html');
writeFileSync(pagePath, page);
const browser = await chromium.launch({
  executablePath: '/usr/bin/chromium',
  args: [
    '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
  ],
});
try {
  const ctx = await browser.newContext({ viewport: { width: 1320, height: 600 }, deviceScaleFactor: 1 });
  const p = await ctx.newPage();
  await p.goto('file://' + pagePath);
  mkdirSync(path.dirname(out), { recursive: true });
  await p.screenshot({ path: out, fullPage: true });
} finally {
  await browser.close();
}
console.log(`wrote ${path.relative(process.cwd(), out)} (lines ${first}-${last} of ${path.relative(root, file)})`);
