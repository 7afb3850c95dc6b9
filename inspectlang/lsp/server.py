"""The Language Server Protocol side of `inspectlang lsp`: pygls handlers over :mod:`analysis`.

Each handler converts positions between the editor's units (UTF-16 by default)
and code points, asks :mod:`inspectlang.lsp.analysis`, and converts the answer
to lsprotocol types. Which library checks a document is described in
docs/editors.md: the ``inspectlang.library`` setting (initialization options or
``workspace/didChangeConfiguration``), else ``lsp --library``, else the nearest
library.toml above the document.
"""

from __future__ import annotations

from pathlib import Path

from lsprotocol import types
from pygls.lsp.server import LanguageServer
from pygls.workspace.position_codec import ServerTextPosition

from inspectlang import __version__
from inspectlang.lsp import analysis

_SEVERITY = {analysis.ERROR: types.DiagnosticSeverity.Error,
             analysis.WARNING: types.DiagnosticSeverity.Warning}
_KIND = {"goal": types.CompletionItemKind.EnumMember, "procedure": types.CompletionItemKind.Function,
         "const": types.CompletionItemKind.Constant, "keyword": types.CompletionItemKind.Keyword}


class InspServer(LanguageServer):
    """A pygls server that remembers the library setting and the libraries it loaded."""

    def __init__(self, library: str | None = None):
        super().__init__("inspectlang", __version__,
                         text_document_sync_kind=types.TextDocumentSyncKind.Full)
        self.default_library = library  # `inspectlang lsp --library`
        self.setting: str | None = None  # the editor's inspectlang.library
        self.libraries = analysis.LibraryCache()

    def library_for(self, document):
        """The Library (or the error loading it) for ``document``; None when there is none."""
        root = self.workspace.root_path
        path = analysis.find_library(document.path, self.setting or self.default_library, root)
        return None if path is None else self.libraries.get(path)

    def lines(self, document) -> list[str]:
        """The document's lines."""
        return document.source.split("\n")

    def to_client(self, document, span: analysis.Span, lines=None) -> types.Range:
        """``span`` as an LSP Range in the client's position units."""
        lines = lines if lines is not None else self.lines(document)
        codec = self.workspace.position_codec
        start = codec.position_to_client_units(lines, ServerTextPosition(span.line, span.column))
        end = codec.position_to_client_units(lines, ServerTextPosition(span.end_line, span.end_column))
        return types.Range(start=start, end=end)

    def from_client(self, document, position: types.Position) -> tuple[int, int]:
        """The client's ``position`` as a 0-based (line, column) in characters."""
        lines = self.lines(document)
        at = self.workspace.position_codec.position_from_client_units(
            lines, types.Position(line=position.line, character=position.character))
        return at.line, at.character

    def publish(self, uri: str) -> None:
        """Check the document at ``uri`` and send its diagnostics."""
        document = self.workspace.get_text_document(uri)
        text = document.source
        findings = analysis.diagnose(text, self.library_for(document), filename=document.path)
        lines = self.lines(document)
        diagnostics = [
            types.Diagnostic(range=self.to_client(document, f.span, lines), message=f.message,
                             severity=_SEVERITY[f.severity], code=f.code, source="inspectlang")
            for f in findings]
        self.text_document_publish_diagnostics(types.PublishDiagnosticsParams(
            uri=uri, diagnostics=diagnostics, version=document.version))


def _library_setting(settings) -> str | None:
    """``inspectlang.library`` from initialization options or configuration settings."""
    if not isinstance(settings, dict):
        return None
    inner = settings.get("inspectlang", settings)
    value = inner.get("library") if isinstance(inner, dict) else None
    return str(value) if value else None


def create_server(library: str | None = None) -> InspServer:
    """A server with every feature registered (``library``: the ``--library`` default)."""
    server = InspServer(library)

    @server.feature(types.INITIALIZE)
    def initialize(ls: InspServer, params: types.InitializeParams):
        ls.setting = _library_setting(params.initialization_options)

    @server.feature(types.WORKSPACE_DID_CHANGE_CONFIGURATION)
    def did_change_configuration(ls: InspServer, params: types.DidChangeConfigurationParams):
        ls.setting = _library_setting(params.settings)
        for uri in list(ls.workspace.text_documents):
            ls.publish(uri)

    @server.feature(types.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: InspServer, params: types.DidOpenTextDocumentParams):
        ls.publish(params.text_document.uri)

    @server.feature(types.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: InspServer, params: types.DidChangeTextDocumentParams):
        ls.publish(params.text_document.uri)

    @server.feature(types.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls: InspServer, params: types.DidSaveTextDocumentParams):
        for uri in list(ls.workspace.text_documents):  # a saved library.toml re-checks them all
            ls.publish(uri)

    @server.feature(types.WORKSPACE_DID_CHANGE_WATCHED_FILES)
    def did_change_watched_files(ls: InspServer, params: types.DidChangeWatchedFilesParams):
        for uri in list(ls.workspace.text_documents):  # the editor watches library.toml files
            ls.publish(uri)

    @server.feature(types.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: InspServer, params: types.DidCloseTextDocumentParams):
        ls.text_document_publish_diagnostics(
            types.PublishDiagnosticsParams(uri=params.text_document.uri, diagnostics=[]))

    @server.feature(types.TEXT_DOCUMENT_FORMATTING)
    def formatting(ls: InspServer, params: types.DocumentFormattingParams):
        document = ls.workspace.get_text_document(params.text_document.uri)
        new = analysis.format_buffer(document.source)
        if new is None or new == document.source:
            return []
        lines = ls.lines(document)
        end = analysis.Span(0, 0, len(lines) - 1, len(lines[-1]))
        return [types.TextEdit(range=ls.to_client(document, end, lines), new_text=new)]

    @server.feature(types.TEXT_DOCUMENT_HOVER)
    def hover(ls: InspServer, params: types.HoverParams):
        document = ls.workspace.get_text_document(params.text_document.uri)
        line, column = ls.from_client(document, params.position)
        text = analysis.hover(document.source, line, column, ls.library_for(document))
        if text is None:
            return None
        return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown, value=text))

    @server.feature(types.TEXT_DOCUMENT_DEFINITION)
    def definition(ls: InspServer, params: types.DefinitionParams):
        document = ls.workspace.get_text_document(params.text_document.uri)
        line, column = ls.from_client(document, params.position)
        span = analysis.definition(document.source, line, column)
        if span is None:
            return None
        return types.Location(uri=params.text_document.uri, range=ls.to_client(document, span))

    @server.feature(types.TEXT_DOCUMENT_COMPLETION,
                    types.CompletionOptions(trigger_characters=["(", ","]))
    def completion(ls: InspServer, params: types.CompletionParams):
        document = ls.workspace.get_text_document(params.text_document.uri)
        line, column = ls.from_client(document, params.position)
        items = analysis.completions(document.source, line, column, ls.library_for(document))
        return types.CompletionList(is_incomplete=False, items=[
            types.CompletionItem(label=item.label, kind=_KIND[item.kind], detail=item.detail,
                                 insert_text=item.insert, sort_text=f"{i:05d}")
            for i, item in enumerate(items)])

    return server


def serve(library: str | None = None) -> None:
    """Run the server on standard input and output until the editor shuts it down."""
    if library is not None:
        library = str(Path(library).resolve())
    create_server(library).start_io()
