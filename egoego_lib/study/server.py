"""A loopback-only local server for a study folder: serves the rater page and saves posted answers.

It binds to a loopback address only (127.0.0.0/8 or ::1; anything else is refused before a socket is
opened), serves only the ``rater/`` folder (never ``key.json``), answers ``GET api/status`` with the
study id (the page uses it to know it may save), answers only requests whose ``Host`` header names this
server (the bound address or ``localhost``, with its port: a DNS-rebinding page, whose requests carry its
own domain, gets 421), and accepts ``POST api/responses``: a response CSV
of at most ``max_bytes``, from a page of this server (``Origin`` must be this server or absent), which
is saved as ``responses/<rater>-<time>.csv`` after its header and rater ids are checked (the full
validation is the analysis's: it reports any bad row by file and line).
"""

from __future__ import annotations

import csv
import ipaddress
import json
import socket
import threading
import time
from functools import partial
from http import HTTPStatus
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from egoego_lib.atomic import atomic_write
from egoego_lib.study.analysis import RATER_ID
from egoego_lib.study.build import KEY_FILE, RATER_DIR, RESPONSES_DIR
from egoego_lib.study.design import CSV_COLUMNS, StudyError, StudyKey


def loopback_host(host: str) -> str:
    """``host`` if it is a loopback address (or ``localhost``), else :class:`StudyError`."""
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        if host != "localhost":
            raise StudyError(
                f"host {host!r}: the study server binds to a loopback address only (127.0.0.1)"
            ) from None
        address = ipaddress.ip_address(socket.gethostbyname(host))
    if not address.is_loopback:
        raise StudyError(
            f"host {host!r} is not a loopback address; the study server serves this machine only"
        )
    return str(address)


class _Handler(SimpleHTTPRequestHandler):
    server: StudyServer  # type: ignore[assignment]

    def log_message(self, format: str, *args: Any) -> None:
        if self.server.verbose:
            super().log_message(format, *args)

    def _json(self, status: HTTPStatus, payload: dict[str, Any]) -> None:
        body = json.dumps(payload).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _host_ok(self) -> bool:
        """The request's Host header names this server; else answer 421 (DNS rebinding defence)."""
        host = (self.headers.get("Host") or "").strip().lower()
        if host in self.server.allowed_hosts:
            return True
        self._json(HTTPStatus.MISDIRECTED_REQUEST, {"error": f"host {host!r} is not this server."})
        return False

    def do_GET(self) -> None:
        if not self._host_ok():
            return
        path = self.path.split("?", 1)[0]
        if path == "/api/status":
            key = self.server.key
            self._json(
                HTTPStatus.OK, {"study_id": key.study_id, "study": key.study, "questions": len(key.questions)}
            )
            return
        if any(part.startswith(".") for part in path.split("/")):
            self.send_error(HTTPStatus.NOT_FOUND)
            return
        super().do_GET()

    def do_HEAD(self) -> None:
        if not self._host_ok():
            return
        if any(part.startswith(".") for part in self.path.split("?", 1)[0].split("/")):
            self.send_error(HTTPStatus.NOT_FOUND)
            return
        super().do_HEAD()

    def do_POST(self) -> None:
        if not self._host_ok():
            return
        if self.path.split("?", 1)[0] != "/api/responses":
            self._json(HTTPStatus.NOT_FOUND, {"error": "unknown endpoint"})
            return
        origin = self.headers.get("Origin")
        if origin not in (None, self.server.origin):
            self._json(HTTPStatus.FORBIDDEN, {"error": f"origin {origin} may not post answers here."})
            return
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if not 0 < length <= self.server.max_bytes:
            self._json(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE, {"error": f"need 1..{self.server.max_bytes} bytes."}
            )
            return
        try:
            text = self.rfile.read(length).decode("utf-8")
            saved, rows = self.server.save(text)
        except (UnicodeDecodeError, StudyError) as e:
            self._json(HTTPStatus.BAD_REQUEST, {"error": str(e)})
            return
        self._json(HTTPStatus.OK, {"saved": saved, "rows": rows})


class StudyServer(ThreadingHTTPServer):
    """``with StudyServer(study_dir) as s: ... s.url ...`` (port 0 = any free port)."""

    daemon_threads = True

    def __init__(
        self,
        study_dir: str | Path,
        host: str = "127.0.0.1",
        port: int = 0,
        max_bytes: int = 1_000_000,
        verbose: bool = False,
    ) -> None:
        self.study_dir = Path(study_dir)
        self.key = StudyKey.load(self.study_dir / KEY_FILE)
        rater = self.study_dir / RATER_DIR
        if not (rater / "index.html").is_file():
            raise StudyError(f"{rater}: no index.html; build the study first (egoego study build --out DIR)")
        self.responses = self.study_dir / RESPONSES_DIR
        self.max_bytes, self.verbose = max_bytes, verbose
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        address = loopback_host(host)
        if ":" in address:
            self.address_family = socket.AF_INET6
        super().__init__((address, port), partial(_Handler, directory=str(rater)))

    @property
    def origin(self) -> str:
        host, port = self.server_address[:2]
        return f"http://[{host}]:{port}" if ":" in str(host) else f"http://{host}:{port}"

    @property
    def allowed_hosts(self) -> frozenset[str]:
        """``Host`` header values of requests meant for this server: its address or localhost, its port."""
        host, port = self.server_address[:2]
        literal = f"[{host}]" if ":" in str(host) else str(host)
        return frozenset({f"{literal}:{port}", f"localhost:{port}"})

    @property
    def url(self) -> str:
        return self.origin + "/index.html"

    def save(self, text: str) -> tuple[str, int]:
        """Check a posted CSV's header and rater id and save it; returns (file name, data rows)."""
        rows = [r for r in csv.reader(text.splitlines()) if any(f.strip() for f in r)]
        if not rows or [h.strip() for h in rows[0]] != list(CSV_COLUMNS):
            raise StudyError(f"not a response CSV: the header must be {','.join(CSV_COLUMNS)}.")
        raters = {r[0].strip() for r in rows[1:] if r}
        if len(raters) != 1 or not RATER_ID.match(next(iter(raters))):
            raise StudyError(f"one valid rater id per upload expected, got {sorted(raters)[:5]}.")
        rater = next(iter(raters))
        with self._lock:
            stamp = time.strftime("%Y%m%dT%H%M%S")
            k = 0
            while (path := self.responses / f"{rater}-{stamp}-{k}.csv").exists():
                k += 1
            with atomic_write(path) as f:
                f.write(text if text.endswith("\n") else text + "\n")
        return path.name, len(rows) - 1

    def start(self) -> StudyServer:
        """Serve in a background thread (for tests and notebooks)."""
        self._thread = threading.Thread(target=self.serve_forever, name="egoego-study-server", daemon=True)
        self._thread.start()
        return self

    def __enter__(self) -> StudyServer:
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()
        self.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5)
