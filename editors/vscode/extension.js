// Starts `inspectlang lsp` for .insp files (see README.md in this folder).
"use strict";

const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("inspectlang");
  const serverOptions = {
    command: config.get("server.command") || "inspectlang",
    args: config.get("server.args") || ["lsp"],
    transport: TransportKind.stdio, // the client adds --stdio, which `inspectlang lsp` accepts
  };
  const clientOptions = {
    documentSelector: [
      { scheme: "file", language: "insp" },
      { scheme: "untitled", language: "insp" },
    ],
    initializationOptions: { library: config.get("library") || null },
    synchronize: {
      configurationSection: "inspectlang",
      // an edited library.toml re-checks the open programs
      fileEvents: vscode.workspace.createFileSystemWatcher("**/library.toml"),
    },
  };
  client = new LanguageClient("inspectlang", "inspectlang", serverOptions, clientOptions);
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
