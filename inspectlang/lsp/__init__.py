"""The .insp language server (`inspectlang lsp`): diagnostics, formatting, hover, go to
definition and goal completion for editors, over stdio (see docs/editors.md).

``analysis`` holds the editor-independent logic (plain data in, plain data out);
``server`` wires it to the Language Server Protocol with pygls (the ``[lsp]`` extra).
"""
