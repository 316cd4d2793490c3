"""The browser session of the three.js backend: a loopback server, headless Chromium and one page.

Components (all installed by ``setup.sh``, nothing downloaded at run time)
    * three.js r187, the npm package ``three`` 0.187.0, pinned in the
      repository's ``package.json`` / ``package-lock.json`` and installed by
      ``npm ci`` into ``node_modules/`` at the repository root;
    * Debian's ``chromium``, found on ``PATH`` (``shutil.which("chromium")``)
      and launched by Playwright's Python package through
      ``executable_path`` (Playwright's own browser download, ``playwright
      install``, is never used);
    * WebGL 2 through SwiftShader (:data:`CHROMIUM_ARGS`), so no GPU is
      needed.

``TEXVAL_CHROMIUM`` and ``TEXVAL_NODE_MODULES`` (or the ``chromium`` and
``node_modules`` arguments) override where the browser and the node modules
are looked for. A missing browser or missing/stale node modules raise
:class:`texval.errors.EnvironmentMissing` naming the Debian package or
``npm ci`` (one line, exit 2 on the command line).

Serving
    A :class:`http.server.ThreadingHTTPServer` on an ephemeral port of
    127.0.0.1, in a daemon thread, serves only (a) the page's folder
    (``texval/rasterized/threejs/page/``), (b) ``node_modules/three/build/``
    under ``/three/`` (the page's import map points ``three`` at
    ``/three/three.module.js``) and (c) this session's in-memory blobs:
    ``GET /blob/<token>/<name>`` hands inputs (geometry, textures, as raw
    little-endian float32 / uint32 bytes) to the page, and ``POST
    /result/<token>/<name>`` takes its read-backs (raw float32). The token
    is random per session; anything else is a 404. A POST's path and token
    are checked, and its ``Content-Length`` against the cap (the loaded
    view's largest read-back, :func:`readback_cap`; 1 MiB before a scene is
    loaded), before any of its body is read: a refusal (404, 411, 413)
    closes the connection with the body unread. No file outside those two
    folders can be read, nothing can be written to disk.

Lifetime
    One browser and one page per process (:func:`shared_session`), reused
    for every render: Playwright's sync API allows one running instance per
    thread, and :attr:`ThreejsSession.startup_ms` (server, browser launch,
    page load and WebGL set-up) is paid once and reported apart from frame
    times. The shared session closes at interpreter exit, or with
    :func:`close_shared_session`; a session made directly is a context
    manager.
"""

from __future__ import annotations

import atexit
import json
import logging
import os
import secrets
import shutil
import tempfile
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np

from texval.errors import EnvironmentMissing, TexvalError

log = logging.getLogger(__name__)

#: The pinned three.js (npm) version; ``THREE.REVISION`` of it.
THREE_VERSION = "0.187.0"
THREE_REVISION = "187"
#: Where the page's files are.
PAGE_DIR = Path(__file__).with_name("page")
#: The repository root (package.json, package-lock.json, node_modules/).
REPO_ROOT = Path(__file__).resolve().parents[3]
#: Chromium arguments. WebGL 2 on SwiftShader (no GPU); no background
#: networking, component updates, sync or first-run work (on a machine with
#: no network but the package registries: those connections are refused).
#: Playwright adds ``--headless``, ``--no-sandbox`` (it runs as root here)
#: and a new empty ``--user-data-dir`` of its own.
CHROMIUM_ARGS = (
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
    "--disable-dev-shm-usage",
)
#: Seconds a page call may take before it is abandoned.
CALL_TIMEOUT_S = 600.0


def find_chromium(chromium: str | os.PathLike | None = None) -> str:
    """Path of the Chromium executable, or :class:`EnvironmentMissing` naming the Debian package."""
    cand = chromium if chromium is not None else os.environ.get("TEXVAL_CHROMIUM")
    if cand is None:
        found = shutil.which("chromium")
        if found is None:
            raise EnvironmentMissing("the three.js backend needs Chromium: `chromium` is not on PATH; install the Debian package chromium (setup.sh does)")
        return found
    p = Path(cand)
    if not p.is_file() or not os.access(p, os.X_OK):
        found = shutil.which(str(cand))
        if found is None:
            raise EnvironmentMissing(f"the three.js backend needs Chromium: {cand} is not an executable; install the Debian package chromium (setup.sh does)")
        return found
    return str(p)


def find_three(node_modules: str | os.PathLike | None = None) -> Path:
    """``node_modules/three/build`` of the pinned three.js, or :class:`EnvironmentMissing` naming ``npm ci``."""
    nm = Path(node_modules if node_modules is not None else os.environ.get("TEXVAL_NODE_MODULES", REPO_ROOT / "node_modules"))
    build = nm / "three" / "build"
    where = nm.parent if nm.name == "node_modules" else nm
    if not (build / "three.module.js").is_file() or not (build / "three.core.js").is_file():
        raise EnvironmentMissing(f"the three.js backend needs three.js: {build / 'three.module.js'} is missing; run `npm ci` in {where} (setup.sh does)")
    try:
        version = json.loads((nm / "three" / "package.json").read_text())["version"]
    except (OSError, ValueError, KeyError) as exc:
        raise EnvironmentMissing(f"the three.js backend needs three.js: {nm / 'three' / 'package.json'} is unreadable ({exc}); run `npm ci` in {where}") from exc
    if version != THREE_VERSION:
        raise EnvironmentMissing(f"node_modules is stale: three {version} is installed in {nm}, texval pins {THREE_VERSION}; run `npm ci` in {where}")
    return build


#: The most float32 arrays of one view's size (RGBA) that one read-back posts: the G-buffer's position, normal and
#: triangle passes.
MAX_READBACK_ARRAYS = 3
#: The POST cap before a scene is loaded (the page posts nothing then), bytes.
DEFAULT_MAX_BODY = 1 << 20


def readback_cap(width: int, height: int) -> int:
    """Bytes of the largest read-back of a ``width`` x ``height`` view (:data:`MAX_READBACK_ARRAYS` RGBA float32 images)."""
    return MAX_READBACK_ARRAYS * 4 * 4 * int(width) * int(height)


class ResultStore:
    """In-memory blobs for the page (inputs) and from it (results), guarded by a lock.

    ``max_body`` caps a POST body (bytes): the server refuses a larger
    ``Content-Length`` without reading it. :meth:`ThreejsSession.call` sets
    it to :func:`readback_cap` of the view a ``loadScene`` loads.
    """

    def __init__(self):
        self.lock = threading.Lock()
        self.blobs: dict[str, bytes] = {}
        self.results: dict[str, bytes] = {}
        self.max_body = DEFAULT_MAX_BODY


def request_handler(store: ResultStore, token: str, page_dir: Path, lib_dir: Path, lib_prefix: str = "three"):
    """The request handler: the page's folder, ``lib_dir``'s ``.js`` files under ``/<lib_prefix>/``, the token's blobs.

    POST: the path and token are checked, then ``Content-Length`` against
    ``store.max_body``, before one byte of the body is read; a refused
    request closes the connection (its unread body is never consumed).
    """
    files = {"/": page_dir / "index.html", "/index.html": page_dir / "index.html"}
    for p in page_dir.iterdir():
        if p.is_file():
            files[f"/{p.name}"] = p
    for p in lib_dir.iterdir():
        if p.is_file() and p.suffix == ".js":
            files[f"/{lib_prefix}/{p.name}"] = p
    types = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8"}

    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, fmt, *args):  # quiet: the page's requests are not progress
            log.debug("three.js server: " + fmt, *args)

        def _send(self, code, body=b"", ctype="application/octet-stream", close=False):
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            if close:
                self.send_header("Connection", "close")
                self.close_connection = True
            self.end_headers()
            if body and self.command != "HEAD":
                self.wfile.write(body)

        def do_GET(self):
            path = self.path.split("?", 1)[0]
            if path.startswith(f"/blob/{token}/"):
                with store.lock:
                    body = store.blobs.get(path[len(f"/blob/{token}/"):])
                return self._send(HTTPStatus.OK, body) if body is not None else self._send(HTTPStatus.NOT_FOUND)
            if path == "/favicon.ico":
                return self._send(HTTPStatus.NO_CONTENT)
            f = files.get(path)
            if f is None:
                return self._send(HTTPStatus.NOT_FOUND)
            return self._send(HTTPStatus.OK, f.read_bytes(), types.get(f.suffix, "application/octet-stream"))

        def do_POST(self):
            path = self.path.split("?", 1)[0]
            prefix = f"/result/{token}/"
            name = path[len(prefix):]
            if not path.startswith(prefix) or not name or "/" in name:  # before the body: a stranger's upload is never read
                return self._send(HTTPStatus.NOT_FOUND, close=True)
            try:
                n = int(self.headers.get("Content-Length", ""))
            except ValueError:
                return self._send(HTTPStatus.LENGTH_REQUIRED, close=True)
            with store.lock:
                cap = store.max_body
            if n < 0:
                return self._send(HTTPStatus.BAD_REQUEST, close=True)
            if n > cap:
                return self._send(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, close=True)
            body = self.rfile.read(n)
            if len(body) != n:
                return self._send(HTTPStatus.BAD_REQUEST, close=True)
            with store.lock:
                store.results[name] = body
            return self._send(HTTPStatus.OK)

    return Handler


#: Playwright's sync API allows one running instance per thread: sessions of several page backends (three.js,
#: Babylon.js) in one thread share it, counted; the last to close stops it.
_PLAYWRIGHT: dict[int, list] = {}


def acquire_playwright():
    """This thread's running sync Playwright (started on first use), counted until :func:`release_playwright`."""
    from playwright.sync_api import sync_playwright

    key = threading.get_ident()
    entry = _PLAYWRIGHT.get(key)
    if entry is None:
        entry = _PLAYWRIGHT[key] = [sync_playwright().start(), 0]
    entry[1] += 1
    return entry[0]


def release_playwright(pw) -> None:
    """One user of ``pw`` is done; stop it when it was the last."""
    for key, entry in list(_PLAYWRIGHT.items()):
        if entry[0] is pw:
            entry[1] -= 1
            if entry[1] > 0:
                return
            del _PLAYWRIGHT[key]
            break
    pw.stop()


class ThreejsSession:
    """One headless Chromium page running three.js, served from 127.0.0.1 (see module docstring).

    Parameters
    ----------
    chromium : path, optional
        The browser executable (default ``$TEXVAL_CHROMIUM`` or ``chromium``
        on ``PATH``).
    node_modules : path, optional
        The ``node_modules`` folder holding ``three`` (default
        ``$TEXVAL_NODE_MODULES`` or the repository's).

    Attributes
    ----------
    startup_ms : float
        Server start, browser launch, page load and WebGL set-up.
    info : dict
        ``revision`` (``THREE.REVISION``), ``gl_renderer``, ``gl_version``,
        ``max_texture_size``, ``float_targets``, ``browser`` (version),
        ``playwright`` (version).
    console : list of str
        Warnings and errors the page logged (three.js's ``warn`` included).
    """

    def __init__(self, *, chromium=None, node_modules=None):
        self.chromium = find_chromium(chromium)
        self.three_dir = find_three(node_modules)
        self.token = secrets.token_hex(16)
        self.store = ResultStore()
        self.console: list[str] = []
        self.startup_ms = 0.0
        self.info: dict = {}
        self._server = self._thread = self._pw = self._browser = self._page = None
        self._profile = None
        #: weak reference to the scene the page holds (set by the renderer)
        self.loaded_scene = None
        self._start()

    # -- life cycle ------------------------------------------------------------
    def _start(self):
        t0 = time.perf_counter()
        try:
            from playwright.sync_api import Error as PlaywrightError
            from playwright.sync_api import sync_playwright
        except ImportError as exc:  # pragma: no cover - pinned in uv.lock
            raise EnvironmentMissing(f"the three.js backend needs Playwright's Python package ({exc}); run `uv sync --frozen` (setup.sh does)") from exc
        self._PlaywrightError = PlaywrightError
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), request_handler(self.store, self.token, PAGE_DIR, self.three_dir))
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="texval-threejs-http", daemon=True)
        self._thread.start()
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}/"
        try:
            self._pw = acquire_playwright()
            self._profile = tempfile.mkdtemp(prefix="texval-chromium-")
            self._browser = self._pw.chromium.launch(executable_path=self.chromium, headless=True, args=list(CHROMIUM_ARGS), env={**os.environ, "HOME": self._profile})
            self._page = self._browser.new_page()
            self._page.on("console", self._on_console)
            self._page.on("pageerror", lambda exc: self.console.append(f"pageerror: {exc}"))
            self._page.set_default_timeout(CALL_TIMEOUT_S * 1e3)
            self._page.goto(self.url)
            self._page.wait_for_function("() => window.texval && window.texval.ready === true", timeout=60_000)
            info = self._page.evaluate("(a) => window.texval.setup(a)", {"token": self.token})
        except PlaywrightError as exc:
            self.close()
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise EnvironmentMissing(f"the three.js backend could not start Chromium ({self.chromium}) with WebGL 2: {first}; check the Debian package chromium") from exc
        except BaseException:
            self.close()
            raise
        if not info.get("webgl2") or not info.get("float_targets"):
            self.close()
            raise EnvironmentMissing(f"Chromium ({self.chromium}) gave no WebGL 2 with float render targets ({info}); the three.js backend needs SwiftShader (Debian package chromium)")
        if info.get("revision") != THREE_REVISION:
            self.close()
            raise EnvironmentMissing(f"node_modules is stale: THREE.REVISION is {info.get('revision')}, texval pins r{THREE_REVISION}; run `npm ci`")
        from importlib.metadata import version

        info["browser"] = self._browser.version
        info["playwright"] = version("playwright")
        self.info = info
        self.startup_ms = (time.perf_counter() - t0) * 1e3

    def _on_console(self, msg):
        if msg.type in ("warning", "error"):
            self.console.append(f"{msg.type}: {msg.text}")
            log.debug("three.js page %s: %s", msg.type, msg.text)

    def close(self) -> None:
        """Close the page, the browser, Playwright and the server (idempotent)."""
        for step in (
            lambda: self._browser.close() if self._browser is not None else None,
            lambda: release_playwright(self._pw) if self._pw is not None else None,
        ):
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - closing must go on; logged, not hidden
                log.debug("three.js session close: %s", exc)
        self._browser = self._pw = self._page = None
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None
        if self._profile is not None:
            shutil.rmtree(self._profile, ignore_errors=True)
            self._profile = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    @property
    def alive(self) -> bool:
        return self._page is not None

    # -- calls -----------------------------------------------------------------
    def put(self, name: str, array: np.ndarray) -> None:
        """Make ``array``'s bytes (C order, as they are) available to the page as ``name``."""
        with self.store.lock:
            self.store.blobs[name] = np.ascontiguousarray(array).tobytes()

    def clear_blobs(self) -> None:
        with self.store.lock:
            self.store.blobs.clear()

    def call(self, fn: str, arg=None) -> tuple[dict, dict]:
        """Run ``window.texval[fn](arg)`` in the page.

        Returns
        -------
        reply : dict
            The function's JSON reply.
        arrays : dict of str -> ndarray (float32, flat)
            The read-backs it posted (split by its ``manifest``).
        """
        if self._page is None:
            raise TexvalError("the three.js session is closed")
        if fn == "loadScene" and isinstance(arg, dict) and "width" in arg:
            with self.store.lock:  # the largest read-back of this view is the most a POST may carry
                self.store.max_body = readback_cap(arg["width"], arg["height"])
        try:
            reply = self._page.evaluate(f"(a) => window.texval.{fn}(a)", arg)
        except self._PlaywrightError as exc:
            msg = " ".join(str(exc).split())
            raise TexvalError(f"three.js page: {fn} failed: {msg[:500]}") from exc
        arrays = {}
        if isinstance(reply, dict) and "manifest" in reply:
            with self.store.lock:
                body = self.store.results.pop(fn, None)
            if body is None:
                raise TexvalError(f"three.js page: {fn} posted no result")
            flat = np.frombuffer(body, np.float32)
            for m in reply["manifest"]:
                arrays[m["name"]] = flat[m["offset"]: m["offset"] + m["length"]]
        return reply, arrays


_SHARED: dict[int, ThreejsSession] = {}


def shared_session(*, chromium=None, node_modules=None) -> ThreejsSession:
    """This thread's one session, started on first use (see Lifetime).

    The browser and node modules are looked up on every call (so a changed
    ``TEXVAL_CHROMIUM`` / ``TEXVAL_NODE_MODULES`` is honoured, and a missing
    one raises :class:`EnvironmentMissing`); a session for other paths is
    closed and replaced.
    """
    exe = find_chromium(chromium)
    build = find_three(node_modules)
    key = threading.get_ident()
    s = _SHARED.get(key)
    if s is not None and s.alive and s.chromium == exe and s.three_dir == build:
        return s
    if s is not None:
        s.close()
        _SHARED.pop(key, None)
    s = ThreejsSession(chromium=exe, node_modules=build.parent.parent)
    _SHARED[key] = s
    return s


def close_shared_session() -> None:
    """Close this thread's shared session, if any."""
    s = _SHARED.pop(threading.get_ident(), None)
    if s is not None:
        s.close()


@atexit.register
def _close_all() -> None:
    for s in list(_SHARED.values()):
        s.close()
    _SHARED.clear()
