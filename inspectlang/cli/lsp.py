"""`inspectlang lsp`: the language server for editors (stdio; needs the [lsp] extra)."""

from __future__ import annotations

from inspectlang.errors import UsageError


def register(sub) -> None:
    """Add `inspectlang lsp` to the CLI's subcommands."""
    parser = sub.add_parser(
        "lsp", help="run the .insp language server for editors (stdio)",
        description="Speak the Language Server Protocol on standard input and output: "
        "diagnostics (syntax errors and the checker's findings), formatting, hover (dry run and "
        "where the robot may be), go to definition and goal completion. A document is checked "
        "against the editor's inspectlang.library setting, else --library, else the nearest "
        "library.toml in its folder or above (docs/editors.md). Needs the [lsp] extra.")
    parser.add_argument("--stdio", action="store_true",
                        help="talk over standard input and output (the default and only transport; "
                        "accepted because editors pass it)")
    parser.add_argument("--library", "-l", metavar="PATH",
                        help="library.toml (or its folder) for documents the editor gives no setting for")
    parser.set_defaults(func=lsp_command)


def lsp_command(args) -> int:
    """`inspectlang lsp`: serve the language server on stdio (a UsageError when the [lsp] extra is
    missing)."""
    try:
        from inspectlang.lsp.server import serve
    except ImportError as err:
        raise UsageError(f"the language server needs pygls and lsprotocol ({err.name} is missing)",
                         hint="install the extra: pip install 'inspectlang[lsp]'") from None
    serve(args.library)
    return 0
