#!/usr/bin/env node
// The VS Code extension ships its own copy of the TextMate grammar (an extension can only
// package files inside its folder). editors/fnt.tmLanguage.json is the one to edit; this
// script writes the copy from it:
//
//     node editors/sync-grammar.mjs            # from anywhere; no dependencies
//
// The extension's `vscode:prepublish` runs it before `vsce package`, and the test
// `editors::the_extension_ships_the_grammar` (cargo test) fails when the two differ.

import { copyFileSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const editors = path.dirname(fileURLToPath(import.meta.url));
const source = path.join(editors, 'fnt.tmLanguage.json');
const copy = path.join(editors, 'vscode', 'syntaxes', 'fnt.tmLanguage.json');
copyFileSync(source, copy);
console.log(`wrote ${path.relative(process.cwd(), copy)} from ${path.relative(process.cwd(), source)}`);
