"""A small JSON-RPC client that drives `inspectlang lsp` as an editor would: a subprocess,
Content-Length framed messages on its stdin and stdout, answers matched by id."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

TIMEOUT = 30.0  # seconds to wait for any one answer (the machine may be busy)


class LspClient:
    def __init__(self, *args: str, cwd: str | os.PathLike | None = None):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "inspectlang", "lsp", *args], cwd=cwd, env=env,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.messages: queue.Queue = queue.Queue()
        self.pending: list[dict] = []  # read but not yet asked for
        self.next_id = 1
        threading.Thread(target=self._read, daemon=True).start()

    # --- the wire -----------------------------------------------------------------------

    def _read(self) -> None:
        stream = self.process.stdout
        while True:
            headers = {}
            while True:
                line = stream.readline()
                if not line:
                    self.messages.put(None)
                    return
                line = line.decode("ascii").strip()
                if not line:
                    break
                key, _, value = line.partition(":")
                headers[key.strip().lower()] = value.strip()
            body = stream.read(int(headers["content-length"]))
            self.messages.put(json.loads(body))

    def _send(self, message: dict) -> None:
        body = json.dumps({"jsonrpc": "2.0", **message}).encode("utf-8")
        self.process.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        self.process.stdin.flush()

    def _next(self, match) -> dict:
        for message in self.pending:
            if match(message):
                self.pending.remove(message)
                return message
        deadline = time.monotonic() + TIMEOUT
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no matching message in {TIMEOUT} s; got {self.pending}")
            try:
                message = self.messages.get(timeout=left)
            except queue.Empty:
                continue
            if message is None:
                stderr = self.process.stderr.read().decode(errors="replace")
                raise ConnectionError(f"the server closed its output; stderr:\n{stderr}")
            if match(message):
                return message
            self.pending.append(message)

    # --- what a test calls --------------------------------------------------------------

    def request(self, method: str, params: dict | None = None):
        """Send a request and return its result (an error answer fails the test)."""
        ident = self.next_id
        self.next_id += 1
        self._send({"id": ident, "method": method, "params": params or {}})
        answer = self._next(lambda m: m.get("id") == ident and "method" not in m)
        if "error" in answer:
            raise AssertionError(f"{method} failed: {answer['error']}")
        return answer.get("result")

    def notify(self, method: str, params: dict | None = None) -> None:
        self._send({"method": method, "params": params or {}})

    def notification(self, method: str, match=lambda params: True) -> dict:
        """The params of the next notification ``method`` that ``match`` accepts."""
        return self._next(lambda m: m.get("method") == method and "id" not in m
                          and match(m.get("params")))["params"]

    def diagnostics(self, uri: str, version: int | None = None) -> list[dict]:
        """The next diagnostics published for ``uri`` (for ``version`` when given)."""
        params = self.notification(
            "textDocument/publishDiagnostics",
            lambda p: p["uri"] == uri and (version is None or p.get("version") == version))
        return params["diagnostics"]

    def initialize(self, root: Path, options: dict | None = None) -> dict:
        result = self.request("initialize", {
            "processId": os.getpid(), "rootUri": root.as_uri(),
            "capabilities": {}, "initializationOptions": options})
        self.notify("initialized")
        return result

    def open(self, path: Path, text: str, version: int = 1) -> str:
        uri = path.as_uri()
        self.notify("textDocument/didOpen", {"textDocument": {
            "uri": uri, "languageId": "insp", "version": version, "text": text}})
        return uri

    def change(self, uri: str, text: str, version: int) -> None:
        self.notify("textDocument/didChange", {
            "textDocument": {"uri": uri, "version": version}, "contentChanges": [{"text": text}]})

    def close(self) -> int:
        """Shut the server down as an editor does; returns its exit code."""
        try:
            self.request("shutdown")
            self.notify("exit")
            return self.process.wait(timeout=TIMEOUT)
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.wait()
            for stream in (self.process.stdin, self.process.stdout, self.process.stderr):
                stream.close()
