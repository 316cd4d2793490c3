"""Running sweep units on a Dask cluster.

Each worker process keeps one GL context, created on its first unit in the
thread that runs tasks and kept for the worker's life (an EGL context works
only on the thread that created it; run workers with ``--nthreads 1``).
:class:`TexvalWorkerPlugin` pins the CPU thread pools of llvmpipe and drjit
to the worker's thread count before anything starts them. The scheduler and
the workers must be able to import texval.

The reference is computed once on the client (or read from its cache) and
scattered to the workers; workers only rasterize. Results (rows, summary,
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


def _renderer(backend: str = "moderngl"):
    """This thread's renderer of ``backend``, created once."""
    if backend == "pyrender":
        r = getattr(_state, "pyrender", None)
        if r is None:
            from texval.rasterized.pyrender_backend import PyrenderRenderer

            r = _state.pyrender = PyrenderRenderer()
            _stacks.append(contextlib.ExitStack())
            _stacks[-1].callback(r.release)
        return r
    r = getattr(_state, "renderer", None)
    if r is None:
        from texval.rasterized.gl import gl_context
        from texval.rasterized.shadows import ShadowRenderer

        stack = contextlib.ExitStack()
        ctx = stack.enter_context(gl_context())
        r = ShadowRenderer(ctx)
        stack.callback(r.release)
        _stacks.append(stack)
        _state.renderer = r
        _state.contexts_created = getattr(_state, "contexts_created", 0) + 1
    return r


@atexit.register
def _close():  # pragma: no cover - process exit
    while _stacks:
        _stacks.pop().close()


def unit_task(scene, unit, biases, ref):
    """Dask task: one sweep unit on this worker's renderer."""
    from texval.compare.sweep import run_unit

    result = run_unit(scene, unit, biases, ref, _renderer(unit.backend))
    result["worker_pid"] = os.getpid()
    return result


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


def run_on_cluster(address: str, scene, units, biases, refs: dict):
    """Submit ``units`` to the scheduler at ``address``; yield results as they finish."""
    from distributed import Client, as_completed

    from texval.errors import OptionError

    try:
        client = Client(address, timeout=20)
    except (OSError, TimeoutError) as exc:
        raise OptionError("--scheduler", f"cannot reach the Dask scheduler at {address}: {exc}") from exc
    with client:
        client.register_plugin(TexvalWorkerPlugin())
        scene_f = client.scatter(scene, broadcast=True)
        ref_f = {k: client.scatter(v, broadcast=True) for k, v in refs.items()}
        futures = [client.submit(unit_task, scene_f, u, list(biases), ref_f[u.light], pure=False) for u in units]
        for fut in as_completed(futures):
            yield fut.result()
