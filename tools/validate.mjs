#!/usr/bin/env node
// Runs the Khronos glTF validator on each file given:
//
//     npm ci --prefix tools            # once
//     node tools/validate.mjs FILE...  # .glb or .gltf
//
// Prints `OK  file  (N nodes, T triangles)` per valid file, followed by any infos and hints;
// for a file with errors or warnings, `FAIL` and every issue. External resources (.bin,
// .png) are read relative to the file. Exits 1 if any file has an error or a warning, 2 on
// bad usage or an unreadable file.

import { readFile } from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const SEVERITY = ['error', 'warning', 'info', 'hint'];
const MAX_PRINTED = 50;

/// The JSON part of a .glb or .gltf, for the node count (the report does not give it).
function jsonOf(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (bytes.length >= 20 && view.getUint32(0, true) === 0x46546c67 /* glTF */) {
    const length = view.getUint32(12, true);
    return JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + length)));
  }
  return JSON.parse(new TextDecoder().decode(bytes));
}

async function validate(file) {
  const bytes = new Uint8Array(await readFile(file));
  const dir = path.dirname(file);
  const report = await validator.validateBytes(bytes, {
    uri: file,
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: (uri) =>
      readFile(path.resolve(dir, decodeURIComponent(uri))).then((data) => new Uint8Array(data)),
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  let nodes = '?';
  try {
    nodes = (jsonOf(bytes).nodes ?? []).length;
  } catch {
    // the validator has already said what is wrong with the JSON
  }
  const triangles = report.info?.totalTriangleCount ?? 0;
  const bad = numErrors > 0 || numWarnings > 0;
  if (bad) {
    console.log(
      `FAIL  ${file}  (${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos, ${numHints} hints)`,
    );
  } else {
    console.log(`OK  ${file}  (${nodes} nodes, ${triangles} triangles)`);
  }
  for (const m of messages.slice(0, MAX_PRINTED)) {
    console.log(`  ${SEVERITY[m.severity] ?? m.severity}  ${m.code}  ${m.pointer ?? ''}  ${m.message}`);
  }
  if (messages.length > MAX_PRINTED) {
    console.log(`  … and ${messages.length - MAX_PRINTED} more`);
  }
  return bad;
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error('usage: node tools/validate.mjs FILE.glb|FILE.gltf...');
  process.exit(2);
}
let failed = false;
let unreadable = false;
for (const file of files) {
  try {
    failed = (await validate(file)) || failed;
  } catch (e) {
    console.log(`FAIL  ${file}  (${e.message ?? e})`);
    unreadable = true;
  }
}
process.exit(unreadable ? 2 : failed ? 1 : 0);
