"""The browser session of the Babylon.js backend: the three.js backend's loopback server and Chromium, another page.

Components (installed by ``setup.sh``, nothing downloaded at run time)
    * Babylon.js, the npm package ``babylonjs`` (the UMD build,
      ``node_modules/babylonjs/babylon.js``, one script tag), pinned exactly
      in ``package.json`` / ``package-lock.json`` and installed by ``npm ci``;
    * Debian's ``chromium`` through Playwright, WebGL 2 on SwiftShader, with
      the three.js backend's arguments
      (:data:`texval.rasterized.threejs.session.CHROMIUM_ARGS`).

The server is :mod:`texval.rasterized.threejs.session`'s (path and token
checked before a POST body is read, the body capped at the view's largest
read-back); it serves this package's ``page/`` and ``babylon.js`` under
``/babylon/``. A missing browser or a missing / stale ``babylonjs`` raises
:class:`texval.errors.EnvironmentMissing` (one line, exit 2).
"""

from __future__ import annotations

import atexit
import json
import os
import secrets
import shutil
import tempfile
import threading
import time
from pathlib import Path

from texval.errors import EnvironmentMissing
from texval.rasterized.threejs import session as _three

#: The pinned npm ``babylonjs`` version (``BABYLON.Engine.Version``).
BABYLON_VERSION = "9.31.0"
PAGE_DIR = Path(__file__).with_name("page")


def find_chromium(chromium=None) -> str:
    """The Chromium executable (see :func:`texval.rasterized.threejs.session.find_chromium`), the message naming Babylon."""
    try:
        return _three.find_chromium(chromium)
    except EnvironmentMissing as exc:
        raise EnvironmentMissing(str(exc).replace("the three.js backend", "the babylon backend")) from None


def find_babylon(node_modules=None) -> Path:
    """``node_modules/babylonjs`` of the pinned version, or :class:`EnvironmentMissing` naming ``npm ci``."""
    nm = Path(node_modules if node_modules is not None else os.environ.get("TEXVAL_NODE_MODULES", _three.REPO_ROOT / "node_modules"))
    pkg = nm / "babylonjs"
    where = nm.parent if nm.name == "node_modules" else nm
    if not (pkg / "babylon.js").is_file():
        raise EnvironmentMissing(f"the babylon backend needs Babylon.js: {pkg / 'babylon.js'} is missing; run `npm ci` in {where} (setup.sh does)")
    try:
        version = json.loads((pkg / "package.json").read_text())["version"]
    except (OSError, ValueError, KeyError) as exc:
        raise EnvironmentMissing(f"the babylon backend needs Babylon.js: {pkg / 'package.json'} is unreadable ({exc}); run `npm ci` in {where}") from exc
    if version != BABYLON_VERSION:
        raise EnvironmentMissing(f"node_modules is stale: babylonjs {version} is installed in {nm}, texval pins {BABYLON_VERSION}; run `npm ci` in {where}")
    return pkg


class BabylonSession(_three.ThreejsSession):
    """One headless Chromium page running Babylon.js (see module docstring); ``call``, ``put``, ``close`` as three's."""

    def __init__(self, *, chromium=None, node_modules=None):  # noqa: D107 - see the class docstring
        self.chromium = find_chromium(chromium)
        self.babylon_dir = find_babylon(node_modules)
        self.three_dir = self.babylon_dir  # the key shared_session compares
        self.token = secrets.token_hex(16)
        self.store = _three.ResultStore()
        self.console: list[str] = []
        self.startup_ms = 0.0
        self.info: dict = {}
        self._server = self._thread = self._pw = self._browser = self._page = None
        self._profile = None
        self.loaded_scene = None
        self._start()

    def _start(self):
        t0 = time.perf_counter()
        try:
            from playwright.sync_api import Error as PlaywrightError
        except ImportError as exc:  # pragma: no cover - pinned in uv.lock
            raise EnvironmentMissing(f"the babylon backend needs Playwright's Python package ({exc}); run `uv sync --frozen`") from exc
        self._PlaywrightError = PlaywrightError
        handler = _three.request_handler(self.store, self.token, PAGE_DIR, self.babylon_dir, lib_prefix="babylon")
        self._server = _three.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="texval-babylon-http", daemon=True)
        self._thread.start()
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}/"
        try:
            self._pw = _three.acquire_playwright()  # one Playwright per thread, shared with a three.js session
            self._profile = tempfile.mkdtemp(prefix="texval-chromium-")
            self._browser = self._pw.chromium.launch(executable_path=self.chromium, headless=True, args=list(_three.CHROMIUM_ARGS),
                                                     env={**os.environ, "HOME": self._profile})
            self._page = self._browser.new_page()
            self._page.on("console", self._on_console)
            self._page.on("pageerror", lambda exc: self.console.append(f"pageerror: {exc}"))
            self._page.set_default_timeout(_three.CALL_TIMEOUT_S * 1e3)
            self._page.goto(self.url)
            self._page.wait_for_function("() => window.texval && window.texval.ready === true", timeout=60_000)
            info = self._page.evaluate("(a) => window.texval.setup(a)", {"token": self.token})
        except PlaywrightError as exc:
            self.close()
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise EnvironmentMissing(f"the babylon backend could not start Chromium ({self.chromium}) with WebGL 2: {first}; check the Debian package chromium") from exc
        except BaseException:
            self.close()
            raise
        if not info.get("webgl2") or not info.get("float_targets"):
            self.close()
            raise EnvironmentMissing(f"Chromium ({self.chromium}) gave no WebGL 2 with float render targets ({info}); the babylon backend needs SwiftShader")
        if info.get("version") != BABYLON_VERSION:
            self.close()
            raise EnvironmentMissing(f"node_modules is stale: BABYLON.Engine.Version is {info.get('version')}, texval pins {BABYLON_VERSION}; run `npm ci`")
        from importlib.metadata import version

        info["browser"] = self._browser.version
        info["playwright"] = version("playwright")
        self.info = info
        self.startup_ms = (time.perf_counter() - t0) * 1e3


_SHARED: dict[int, BabylonSession] = {}


def shared_session(*, chromium=None, node_modules=None) -> BabylonSession:
    """This thread's one Babylon session, started on first use (a changed browser or node_modules replaces it)."""
    exe = find_chromium(chromium)
    pkg = find_babylon(node_modules)
    key = threading.get_ident()
    s = _SHARED.get(key)
    if s is not None and s.alive and s.chromium == exe and s.babylon_dir == pkg:
        return s
    if s is not None:
        s.close()
        _SHARED.pop(key, None)
    s = BabylonSession(chromium=exe, node_modules=pkg.parent)
    _SHARED[key] = s
    return s


def close_shared_session() -> None:
    s = _SHARED.pop(threading.get_ident(), None)
    if s is not None:
        s.close()


@atexit.register
def _close_all() -> None:
    for s in list(_SHARED.values()):
        s.close()
    _SHARED.clear()
