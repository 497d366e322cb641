// Starts `fuzzydsl lsp` (or the command in the setting fuzzydsl.server.command) for .fz files.
const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const [command, ...args] = vscode.workspace
    .getConfiguration("fuzzydsl")
    .get("server.command", ["fuzzydsl", "lsp"]);
  const server = { command, args, transport: TransportKind.stdio };
  client = new LanguageClient(
    "fuzzydsl",
    "fuzzydsl language server",
    { run: server, debug: server },
    {
      documentSelector: [{ scheme: "file", language: "fz" }],
      synchronize: { fileEvents: vscode.workspace.createFileSystemWatcher("**/*.fz") },
    },
  );
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
