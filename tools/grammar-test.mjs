#!/usr/bin/env node
// Tests the TextMate grammar (editors/fnt.tmLanguage.json) with the tokenizer VS Code uses:
//
//     npm ci --prefix tools            # once
//     node tools/grammar-test.mjs      # from the repository root
//
// 1. Every `.fnt` file of the repository (rules/, examples/, tests/): every token that is not
//    whitespace has a scope of its own (no text left as bare `source.fnt`).
// 2. The files that parse (rules/, examples/, tests/snippets/syntax/valid/) have no token
//    scoped `invalid`.
// 3. Known words of rules/shadirvan.fnt get the scopes the highlighting relies on.
// 4. A 1 MB file tokenizes as an editor tokenizes it (tokenizeLine2, cold and then warm).
//    The time is printed next to that of a one-regex grammar on the same text (the
//    tokenizer's own cost on this machine); the check is only that the grammar is not more
//    than 10 times slower than that, so a catastrophic regex fails it whatever the load.
// 5. The copy in the VS Code extension is the same grammar (written by editors/sync-grammar.mjs).
// Exits 1 on any failure.

import { readFileSync, readdirSync, statSync } from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';

const require = createRequire(import.meta.url);
const vsctm = require('vscode-textmate');
const oniguruma = require('vscode-oniguruma');

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const grammarPath = path.join(root, 'editors', 'fnt.tmLanguage.json');

export async function loadGrammar(file = grammarPath) {
  const wasm = readFileSync(require.resolve('vscode-oniguruma/release/onig.wasm'));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async (scope) =>
      scope === "source.fnt" ? vsctm.parseRawGrammar(readFileSync(file, "utf8"), file) : null,
  });
  return registry.loadGrammar('source.fnt');
}

/// Tokens of a text: [{ line, text, scopes }], whitespace-only tokens left out.
export function tokenize(grammar, text) {
  const out = [];
  let stack = vsctm.INITIAL;
  text.split(/\r?\n/).forEach((line, n) => {
    const r = grammar.tokenizeLine(line, stack);
    for (const t of r.tokens) {
      const s = line.slice(t.startIndex, t.endIndex);
      out.push({ line: n + 1, col: t.startIndex + 1, text: s, scopes: t.scopes });
    }
    stack = r.ruleStack;
  });
  return out;
}

function fntFiles(dir) {
  const out = [];
  for (const name of readdirSync(dir).sort()) {
    const p = path.join(dir, name);
    if (statSync(p).isDirectory()) out.push(...fntFiles(p));
    else if (name.endsWith('.fnt')) out.push(p);
  }
  return out;
}

async function main() {
  const grammar = await loadGrammar();
  const failures = [];
  const files = ['rules', 'examples', 'tests'].flatMap((d) => fntFiles(path.join(root, d)));
  const parses = (f) => {
    const rel = path.relative(root, f);
    return rel.startsWith('rules') || rel.startsWith('examples') || rel.includes(path.join('syntax', 'valid'));
  };
  let tokens = 0;
  for (const f of files) {
    const rel = path.relative(root, f);
    for (const t of tokenize(grammar, readFileSync(f, 'utf8'))) {
      if (!t.text.trim()) continue;
      tokens++;
      if (t.scopes.length < 2) failures.push(`${rel}:${t.line}:${t.col}: \`${t.text}\` has no scope`);
      else if (parses(f) && t.scopes.some((s) => s.startsWith('invalid')))
        failures.push(`${rel}:${t.line}:${t.col}: \`${t.text}\` is scoped ${t.scopes.at(-1)}`);
    }
  }
  console.log(`${files.length} files, ${tokens} tokens classified`);

  const shad = tokenize(grammar, readFileSync(path.join(root, 'rules', 'shadirvan.fnt'), 'utf8'));
  const expect = [
    ['Fountain', 'entity.name.function.rule.fnt'],
    ['-->', 'keyword.operator.arrow.fnt'],
    ['extrude', 'support.function.operation.fnt'],
    ['radial', 'support.function.operation.fnt'],
    ['Group', 'storage.type.annotation.fnt'],
    ['attr', 'storage.type.fnt'],
    ['ground_shape', 'variable.other.constant.definition.fnt'],
    ['border', 'entity.other.attribute-name.selector.fnt'],
    ['NIL', 'constant.language.nil.fnt'],
    ['case', 'keyword.control.fnt'],
    ['expect', 'keyword.other.test.fnt'],
    ['0.72', 'constant.numeric.fnt'],
    ['Column', 'entity.name.type.rule.fnt'],
    ['sides', 'entity.name.function.fnt'],
  ];
  for (const [text, scope] of expect) {
    if (!shad.some((t) => t.text === text && t.scopes.includes(scope)))
      failures.push(`rules/shadirvan.fnt: no \`${text}\` scoped ${scope}`);
  }
  const codes = tokenize(grammar, readFileSync(path.join(root, 'tests', 'snippets', 'syntax', 'valid', 'tests_block.fnt'), 'utf8'));
  for (const code of ['fnt::budget_depth', 'fnt::render::input']) {
    if (!codes.some((t) => t.text === code && t.scopes.includes('constant.other.diagnostic-code.fnt')))
      failures.push(`tests_block.fnt: \`${code}\` is not one diagnostic-code token`);
  }
  const comment = shad.find((t) => t.text.startsWith('# The Ottoman'));
  if (!comment || !comment.scopes.includes('comment.line.number-sign.fnt'))
    failures.push('rules/shadirvan.fnt: the first line is not a comment');
  const str = shad.find((t) => t.text === 'octagon');
  if (!str || !str.scopes.includes('string.quoted.double.fnt')) failures.push('rules/shadirvan.fnt: "octagon" is not a string');
  const hash = shad.find((t) => t.text.includes('3d6e8a'));
  if (!hash || hash.scopes.some((s) => s.startsWith('comment'))) failures.push('rules/shadirvan.fnt: "#3d6e8a" is taken for a comment');

  // A 1 MB file: the şadırvan, repeated, tokenized as an editor does it: line by line with
  // `tokenizeLine2` (the binary tokens VS Code asks for), the first pass cold and then warm
  // (an editor is a long-running process: its regexes are compiled and its JIT is warm).
  const base = readFileSync(path.join(root, 'rules', 'shadirvan.fnt'), 'utf8');
  let big = '';
  while (big.length < 1 << 20) big += base;
  const lines = big.split(/\r?\n/);
  const pass = (g) => {
    let stack = vsctm.INITIAL;
    const t0 = performance.now();
    for (const line of lines) stack = g.tokenizeLine2(line, stack).ruleStack;
    return performance.now() - t0;
  };
  const baseline = await loadGrammar(path.join(root, 'tools', 'baseline.tmLanguage.json'));
  const cold = pass(grammar);
  const base_cold = pass(baseline);
  let [ms, base_ms] = [Infinity, Infinity];
  for (let i = 0; i < 3; i++) {
    ms = Math.min(ms, pass(grammar));
    base_ms = Math.min(base_ms, pass(baseline));
  }
  const n = tokenize(grammar, big).length;
  console.log(
    `1 MB file (${big.length} bytes, ${lines.length} lines, ${n} tokens): ${ms.toFixed(0)} ms warm ` +
      `(${cold.toFixed(0)} ms cold); a one-regex grammar takes ${base_ms.toFixed(0)} ms warm (${base_cold.toFixed(0)} ms cold)`,
  );
  if (ms > 10 * base_ms + 1000) failures.push(`a 1 MB file took ${ms.toFixed(0)} ms, over 10 × ${base_ms.toFixed(0)} ms`);

  const copy = path.join(root, 'editors', 'vscode', 'syntaxes', 'fnt.tmLanguage.json');
  if (readFileSync(copy, 'utf8') !== readFileSync(grammarPath, 'utf8'))
    failures.push(
      'editors/vscode/syntaxes/fnt.tmLanguage.json differs from editors/fnt.tmLanguage.json ' +
        '(edit the latter, then run `node editors/sync-grammar.mjs`)',
    );
  const pkg = JSON.parse(readFileSync(path.join(root, 'editors', 'vscode', 'package.json'), 'utf8'));
  JSON.parse(readFileSync(path.join(root, 'editors', 'vscode', 'language-configuration.json'), 'utf8'));
  if (pkg.contributes.grammars[0].path !== './syntaxes/fnt.tmLanguage.json') failures.push('package.json names another grammar');

  if (failures.length) {
    console.log(`FAIL: ${failures.length} problem(s)`);
    for (const f of failures.slice(0, 50)) console.log('  ' + f);
    process.exit(1);
  }
  console.log('grammar OK');
}

if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  main().catch((e) => {
    console.error(e);
    process.exit(2);
  });
}
