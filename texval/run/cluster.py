"""Running sweep units on a Dask cluster, for every technique.

Each worker process keeps one GL context, created on its first unit in the
thread that runs tasks and kept for the worker's life (an EGL context works
only on the thread that created it; run workers with ``--nthreads 1``), and
one :class:`~texval.techniques.session.Session` per scene on it, so that
renderers and frames are shared between the units of a sweep.
:class:`TexvalWorkerPlugin` pins the CPU thread pools of llvmpipe and drjit
to the worker's thread count before anything starts them. The scheduler and
the workers must be able to import texval.

What units need of the references (the techniques' ``payloads``) is
computed once on the client and scattered to the workers, each distinct
payload once; workers only render and score. Results (unit documents and
PNG bytes) come back to the client, which writes them, so workers need no
shared file system.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import threading

log = logging.getLogger(__name__)

_state = threading.local()
_stacks: list = []


def _session(scene, backends):
    """This thread's session for ``scene`` (one GL context per thread, made once)."""
    from texval.techniques.session import Session

    if getattr(_state, "ctx", None) is None:
        from texval.rasterized.gl import gl_context

        stack = contextlib.ExitStack()
        _state.ctx = stack.enter_context(gl_context())
        _stacks.append(stack)
        _state.sessions = {}
        _state.contexts_created = getattr(_state, "contexts_created", 0) + 1
    key = (id(scene), tuple(backends))
    if key not in _state.sessions:
        for old in _state.sessions.values():
            old.close()
        _state.sessions = {key: Session(scene, backends=backends, ctx=_state.ctx)}
    return _state.sessions[key]


@atexit.register
def _close():  # pragma: no cover - process exit
    for s in getattr(_state, "sessions", {}).values():
        s.close()
    while _stacks:
        _stacks.pop().close()


def unit_task(scene, technique: str, unit, payload, backends):
    """Dask task: one sweep unit of ``technique`` on this worker's session; returns (technique, key, UnitResult).

    A unit that turns out unsupported returns its :class:`~texval.errors.Unsupported` in the result's place
    (the client marks the technique unsupported, as for a unit run in-process), so the sweep goes on.
    """
    from texval.errors import Unsupported
    from texval.techniques.registry import technique as find

    s = _session(scene, backends)
    with s.guard(technique, f"unit {unit.key()}"):  # a library's failure: one line, back on the client
        try:
            return technique, unit.key(), find(technique).run_unit(s, unit, payload)
        except Unsupported as exc:
            return technique, unit.key(), exc


def worker_info():
    return {"pid": os.getpid(), "contexts": getattr(_state, "contexts_created", 0), "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS")}


try:  # distributed is a dependency, but keep the import error readable
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover
    WorkerPlugin = object


class TexvalWorkerPlugin(WorkerPlugin):
    """Pins llvmpipe's and drjit's thread pools to the worker's threads."""

    name = "texval"

    def setup(self, worker):
        n = str(max(1, int(getattr(worker.state, "nthreads", 1) if hasattr(worker, "state") else 1)))
        os.environ.setdefault("LP_NUM_THREADS", n)
        os.environ.setdefault("DRJIT_NUM_THREADS", n)


def run_on_cluster(address: str, scene, jobs, backends):
    """Submit ``jobs`` ((technique, unit, payload) each) to the scheduler at ``address``; yield (technique, key, result)."""
    from distributed import Client, as_completed

    from texval.errors import OptionError

    try:
        client = Client(address, timeout=20)
    except (OSError, TimeoutError) as exc:
        raise OptionError("--scheduler", f"cannot reach the Dask scheduler at {address}: {exc}") from exc
    with client:
        client.register_plugin(TexvalWorkerPlugin())
        scene_f = client.scatter(scene, broadcast=True)
        scattered = {}
        for _, _, p in jobs:
            if id(p) not in scattered:
                scattered[id(p)] = client.scatter(p, broadcast=True) if p is not None else None
        futures = [client.submit(unit_task, scene_f, name, u, scattered[id(p)], list(backends), pure=False) for name, u, p in jobs]
        for fut in as_completed(futures):
            yield fut.result()
