// The fnt extension: the grammar and language configuration are declared in package.json;
// this starts `fnt lsp` (the path is the `fnt.server.path` setting) as the language server.
const vscode = require('vscode');
const { LanguageClient } = require('vscode-languageclient/node');

let client;

function activate(context) {
  const command = vscode.workspace.getConfiguration('fnt').get('server.path', 'fnt');
  const server = { command, args: ['lsp'] };
  client = new LanguageClient(
    'fnt',
    'fnt language server',
    { run: server, debug: server },
    { documentSelector: [{ scheme: 'file', language: 'fnt' }] },
  );
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
