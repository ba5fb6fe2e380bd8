// What the browser tools share (crosscheck.mjs, loadtest.mjs): a loopback server for the page,
// three.js's modules and the files a tool lets it fetch, and headless Chromium with WebGL
// through SwiftShader (playwright-core with Debian's chromium; CHROMIUM names another binary).

import { createServer } from 'node:http';
import { readFileSync, existsSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const three = path.join(here, 'node_modules', 'three') + '/';
const types = {
  '.js': 'text/javascript', '.glb': 'model/gltf-binary', '.png': 'image/png',
  '.json': 'application/json', '.html': 'text/html',
};

// The import map a page puts before its module script to `import 'three'` and its addons.
export const THREE_IMPORTMAP =
  '<script type="importmap">{"imports":{"three":"/three/build/three.module.js","three/addons/":"/three/examples/jsm/"}}</script>';

// Serves `page()` at `/`, three.js under `/three/`, and whatever file `resolve(urlPath)`
// returns (null: 404). Returns the server and its base URL.
export async function serve(page, resolve) {
  const server = createServer((req, res) => {
    const url = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    if (url === '/') {
      res.writeHead(200, { 'content-type': 'text/html' });
      return res.end(page());
    }
    let file = null;
    if (url.startsWith('/three/')) {
      const f = path.resolve(three, url.slice('/three/'.length));
      if (f.startsWith(three)) file = f;
    } else {
      file = resolve(url);
    }
    if (file && existsSync(file)) {
      res.writeHead(200, { 'content-type': types[path.extname(file)] ?? 'application/octet-stream' });
      return res.end(readFileSync(file));
    }
    res.writeHead(404);
    res.end();
  });
  await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
  return { server, base: `http://127.0.0.1:${server.address().port}` };
}

// Headless Chromium whose WebGL runs on the CPU (SwiftShader), as on a machine without a GPU.
export function launch() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
}
