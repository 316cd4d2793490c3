"""Shared fixtures: one GL context per test session (EGL contexts are
per-thread and costly), cached scenes and cached reference frames."""

from __future__ import annotations

import functools
import os
import tempfile

import pytest


def pytest_configure(config):
    # keep the test run's reference and scene caches out of the user's ~/.cache
    os.environ.setdefault("TEXVAL_CACHE_DIR", tempfile.mkdtemp(prefix="texval-test-cache-"))


#: The session's GL context once the ``gl_ctx`` fixture has made it (see :func:`_gl_session_context_current_again`).
_SESSION_GL = []


@pytest.fixture(scope="session")
def gl_ctx():
    from texval.rasterized.gl import gl_context

    with gl_context() as ctx:
        _SESSION_GL.append(ctx)
        yield ctx
        _SESSION_GL.clear()


GL_NO_ERROR = "GL_NO_ERROR"


@pytest.fixture(autouse=True)
def _gl_session_context_current_again():
    """After every test, the session's GL context (if made) is the thread's current one again.

    Command-line tests make and release GL contexts of their own on this thread and may leave another context
    current; moderngl draws into whatever context is current, so the next test (or module fixture) that uses the
    session's context would draw elsewhere. ``Context.__enter__`` makes it current (it is never exited: nothing
    is put back).
    """
    yield
    if _SESSION_GL:
        _SESSION_GL[0].__enter__()


@pytest.fixture(autouse=True)
def _gl_clean_before(request):
    """A test that uses the session's GL context starts with no pending GL error."""
    if "gl_ctx" in request.fixturenames:
        err = request.getfixturevalue("gl_ctx").error
        if err != GL_NO_ERROR:
            pytest.fail(f"GL error {err} pending before this test (left by a fixture or an earlier test)")
    yield


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    """A test that uses the session's GL context fails when it leaves a GL error (glGetError, by name)."""
    result = yield
    ctx = getattr(item, "funcargs", {}).get("gl_ctx")
    if ctx is not None:
        err = ctx.error
        if err != GL_NO_ERROR:
            pytest.fail(f"the test left GL error {err}")
    return result


@pytest.fixture(scope="session")
def renderer(gl_ctx):
    from texval.rasterized.shadows import ShadowRenderer

    r = ShadowRenderer(gl_ctx)
    yield r
    r.release()


@functools.lru_cache(maxsize=None)
def library_scene(name: str):
    from texval.scenes import load_scene

    return load_scene(name)


@functools.lru_cache(maxsize=None)
def reference_frame(name: str):
    """The pixel-centre reference: V*, receivers, geometry (no sub-pixel grid, no caster counts: they cost
    16x the visibility; tests of the fractional keys take :func:`graded_reference_frame`)."""
    from texval.reference import render_reference

    return render_reference(library_scene(name), shaded=False, supersample=0, depth_complexity=False)


@functools.lru_cache(maxsize=None)
def graded_reference_frame(name: str):
    """The reference as ``texval compare`` makes it: with V*_ss (4 x 4) and the caster counts."""
    from texval.reference import render_reference
    from texval.reference.supersample import DEFAULT_SUPERSAMPLE

    return render_reference(library_scene(name), shaded=False, supersample=DEFAULT_SUPERSAMPLE, depth_complexity=True)


@pytest.fixture(scope="session")
def scene():
    return library_scene


@pytest.fixture(scope="session")
def reference():
    return reference_frame


@pytest.fixture(scope="session")
def graded_reference():
    return graded_reference_frame
