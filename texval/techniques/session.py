"""The session: one scene measured with one backend, and the work techniques share, made once.

A :class:`Session` holds the scene, every option group's config (compare)
or axes (sweep), the backend, the light selection, the output directory,
the progress callback and the cache switch. Lazily, and once each, it makes

* the GL context (one per process, :func:`texval.rasterized.gl.gl_context`)
  and each backend's renderer (:meth:`renderer`);
* the reference frame (:meth:`reference`) and raster frames (:meth:`raster`,
  memoised by backend, settings and lights), so techniques that score the
  same frame (shadow maps, specular maps, opacity maps) share it;
* resources techniques share (:meth:`resource`), such as the radiance
  reference of the three radiance techniques
  (:mod:`texval.techniques.radiance`).

The forward renderer's settings (:meth:`raster_settings`) are the
:class:`~texval.kit.options.Combined` of the option groups that declare
``RASTER = True``, in registry order (shadow map, then opacity map); a
backend with its own config (three.js) gets that config instead, built
from its own options and the shared fields (in a sweep or the bench, where
no backend config is given: :meth:`Session.backend_settings`).

Failures and refusals, per technique (:meth:`Session.guard`, which the
drivers wrap around each technique's work): a library that raises inside it
(Mitsuba, moderngl, flip-evaluator, OpenImageIO: a ``RuntimeError``,
``ValueError``, ``MemoryError`` or an exception class of the library's own)
becomes :class:`~texval.errors.TechniqueFailure`, one line naming the scene,
the technique and the step (the innermost :meth:`Session.step`: the
reference, a raster frame, opening a renderer, or what the technique names),
exit 1 on the command line; ``-v`` logs the traceback. texval's own errors
(:class:`~texval.errors.TexvalError`, bad input, exit 2) and
:class:`~texval.errors.Unsupported` pass through unchanged, and so does any
other exception of Python's own (a bug in texval keeps its traceback).
"""

from __future__ import annotations

import contextlib
import logging
import time

from texval.errors import TechniqueFailure, TexvalError, Unsupported

log = logging.getLogger("texval")


class Session:
    """See the module docstring.

    Parameters
    ----------
    scene : Scene
    backend : str
        A name of :data:`texval.rasterized.backends.BACKENDS`.
    configs : dict, optional
        Config class -> instance (compare); missing groups take their defaults.
    axes : dict, optional
        Config class -> {field: tuple of values or None} (sweep).
    backends : tuple of str, optional
        The sweep's backend axis.
    backend_config : object, optional
        The backend's own settings (three.js), when it has a config class.
    light : int, optional
        Only this light.
    out : Path, optional
        ``--out``.
    progress : callable(str), optional
    use_cache : bool
    scheduler : str, optional
        A Dask scheduler (sweep).
    """

    def __init__(self, scene, *, backend: str = "moderngl", configs=None, axes=None, backends=None, backend_config=None,
                 light=None, out=None, progress=None, use_cache: bool = True, scheduler=None, lights=None, ctx=None,
                 axis_texts=None):
        from texval.rasterized.backends import backend as backend_entry

        self.scene = scene
        self.backend = backend_entry(backend).name
        self.configs = dict(configs or {})
        self.axes_by_group = dict(axes or {})
        self.backends = tuple(backends) if backends is not None else (self.backend,)
        self.backend_config = backend_config
        self.light = light
        self.out = out
        self.progress = progress
        self.use_cache = use_cache
        self.scheduler = scheduler
        self._lights = lights
        self._stack = contextlib.ExitStack()
        self._ctx = ctx
        #: The sweep axes as the command line gave them: config class -> {field: text} (records such as ``bias_axis``).
        self.axis_texts = dict(axis_texts or {})
        self._renderers: dict = {}
        self._memo: dict = {}
        self.timing_ms: dict = {}
        #: What the reference renders besides V* (``render_reference``'s ``supersample``, ``depth_complexity``):
        #: techniques set it in their ``check``, before anything renders.
        self.reference_options: dict = {}
        #: The technique :meth:`guard` runs now, and the innermost :meth:`step` a failure left.
        self.technique: str | None = None
        self._failed_step: tuple | None = None  # (exception, step name)

    # -- lifetime -----------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Release every renderer and resource, then the GL context."""
        for r in reversed(list(self._renderers.values())):
            r.release()
        self._renderers.clear()
        for v in reversed(list(self._memo.values())):
            rel = getattr(v, "release", None)
            if callable(rel) and not isinstance(v, type):
                rel()
        self._memo.clear()
        self._stack.close()

    # -- failures -----------------------------------------------------------
    @contextlib.contextmanager
    def guard(self, technique: str, step: str):
        """Run a technique's ``step``; a library's exception becomes one :class:`~texval.errors.TechniqueFailure` line.

        See the module docstring. The step named is the innermost
        :meth:`step` the exception passed through, else ``step``.
        """
        outer, self.technique, self._failed_step = self.technique, technique, None
        try:
            yield
        except (TexvalError, Unsupported):
            raise
        except Exception as exc:
            if not is_library_error(exc):
                raise
            failed = self._failed_step
            where = failed[1] if failed is not None and failed[0] is exc else step
            log.debug("%s: %s: %s failed", self.scene.name, technique, where, exc_info=True)
            raise TechniqueFailure(self.scene.name, technique, where, describe_error(exc)) from None
        finally:
            self.technique, self._failed_step = outer, None

    @contextlib.contextmanager
    def step(self, name: str):
        """Name the step that runs inside (the innermost one is named when a library fails in it, :meth:`guard`)."""
        try:
            yield
        except BaseException as exc:
            if self._failed_step is None or self._failed_step[0] is not exc:  # the innermost step sees it first
                self._failed_step = (exc, name)
            raise

    # -- settings -----------------------------------------------------------
    def say(self, msg: str) -> None:
        (self.progress or (lambda m: log.info(m)))(msg)

    def config(self, cls):
        """The instance of option group ``cls`` (its defaults when not given)."""
        if cls not in self.configs:
            self.configs[cls] = cls()
        return self.configs[cls]

    def axes(self, cls) -> dict:
        """The sweep axes of option group ``cls``: field -> tuple of values, or None where not given."""
        return self.axes_by_group.get(cls, {})

    def entry(self, name: str | None = None):
        from texval.rasterized.backends import backend as backend_entry

        return backend_entry(name or self.backend)

    @property
    def lights(self) -> list[int]:
        """The delta lights to measure, the lights of the reference and raster frames (``--light`` checked).

        The first technique of the registry whose
        :meth:`~texval.techniques.base.TechniqueBase.select_lights` answers
        decides (the shadow map's: every delta light that casts shadows, or
        just ``--light``); none: no light.
        """
        if self._lights is None:
            from texval.techniques.registry import TECHNIQUES

            chosen = next((c for c in (t.select_lights(self.scene, self.light) for t in TECHNIQUES) if c is not None), [])
            self._lights = list(chosen)
        return self._lights

    def raster_groups(self) -> list:
        """The option groups the forward renderer reads (``RASTER = True``), in registry order."""
        from texval.techniques.registry import option_groups

        return [c for c in option_groups() if getattr(c, "RASTER", False)]

    def raster_settings(self, backend: str | None = None, **overrides):
        """The settings the backend's renderer takes (see module docstring), with ``overrides`` of fields."""
        from texval.kit.options import Combined

        entry = self.entry(backend)
        if entry.config is not None:
            if (backend is None or backend == self.backend) and self.backend_config is not None:
                cfg = self.backend_config
                return cfg.with_(**overrides) if overrides else cfg
            return self.backend_settings(entry.name, **overrides)
        combined = Combined(*(self.config(c) for c in self.raster_groups()))
        return combined.with_(**overrides) if overrides else combined

    def backend_settings(self, backend: str, **fields):
        """The own config of ``backend`` (sweeps, bench): its ``shared`` fields from the technique options of the same
        flag (:meth:`config` of each group), ``fields`` set, its defaults otherwise."""
        from texval.kit.options import options
        from texval.techniques.registry import option_groups

        cls = self.entry(backend).config_class()
        kw = {}
        for f, o in options(cls):
            if o.shared:
                for group in option_groups():
                    for g, og in options(group):
                        if og.flag == o.flag:
                            kw[f.name] = getattr(self.config(group), g.name)
        kw.update(fields)
        return cls(**kw)

    # -- renderers ----------------------------------------------------------
    def gl(self):
        """This session's GL context (made on first use)."""
        if self._ctx is None:
            from texval.rasterized.gl import gl_context

            self._ctx = self._stack.enter_context(gl_context())
        return self._ctx

    def renderer(self, backend: str | None = None):
        """The renderer of ``backend`` (default the session's), opened once."""
        name = backend or self.backend
        if name not in self._renderers:
            entry = self.entry(name)
            with self.step(f"opening {name}"):
                self._renderers[name] = entry.open(ctx=self.gl()) if entry.needs_gl else entry.open()
                if hasattr(self._renderers[name], "session") and entry.eager:
                    self._renderers[name].session  # noqa: B018 - start it now (a missing browser fails first)
        return self._renderers[name]

    def resource(self, key, make):
        """A shared object, made once by ``make()`` (released with the session if it has ``release``)."""
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    # -- frames -------------------------------------------------------------
    def reference(self, *, shaded: bool | None = None, lights=None, cached: bool = False, options: dict | None = None):
        """The reference frame (exact visibility of ``lights``, default :attr:`lights`), rendered once.

        ``shaded`` defaults to whether there is an ``--out`` (the shaded image
        is for the outputs only); a shaded frame serves an unshaded request.
        ``options`` (default :attr:`reference_options`) go to
        :func:`texval.reference.render_reference`. ``cached``: through the
        reference cache (sweeps; no options).
        """
        lights = tuple(self.lights if lights is None else lights)
        shaded = (self.out is not None) if shaded is None else shaded
        opts = dict(self.reference_options if options is None else options)
        okey = tuple(sorted(opts.items()))
        for sh in ((True, False) if not shaded else (True,)):
            if ("reference", lights, sh, okey, cached) in self._memo:
                return self._memo[("reference", lights, sh, okey, cached)]
        with self.step("reference"):
            if cached or set(opts) <= _CACHEABLE:
                # through the reference cache whenever the options are part of its key
                # (``--no-cache`` recomputes); a warm ``texval compare`` loads its reference
                from texval.reference.cache import cached_reference

                frame, _ = cached_reference(self.scene, lights=list(lights), shaded=shaded, spp=1, use_cache=self.use_cache,
                                            **opts)
            else:
                from texval.reference import render_reference

                frame = render_reference(self.scene, lights=list(lights), shaded=shaded, **opts)
        self._memo[("reference", lights, shaded, okey, cached)] = frame
        return frame

    def raster(self, settings=None, *, lights=None, backend: str | None = None, warm: bool = False):
        """A raster frame of ``backend`` with ``settings`` (default :meth:`raster_settings`), rendered once per key.

        ``warm``: render an untimed frame first, so that ``timing_ms`` leaves
        out the shaders' compilation.
        """
        name = backend or self.backend
        settings = self.raster_settings(name) if settings is None else settings
        lights = tuple(self.lights if lights is None else lights)
        key = ("raster", name, lights, _settings_key(settings), warm)
        if key not in self._memo:
            r = self.renderer(name)
            with self.step(f"{name} raster frame"):
                if warm and hasattr(r, "warm_up"):  # the renderer prepares its own timed frame
                    r.warm_up(self.scene, settings, lights=list(lights))
                elif warm:
                    r.render(self.scene, settings, lights=list(lights))
                self._memo[key] = r.render(self.scene, settings, lights=list(lights))
        return self._memo[key]

    def timed(self, key: str, fn):
        """Run ``fn()``; its wall time (ms) goes to :attr:`timing_ms` under ``key``."""
        t0 = time.perf_counter()
        out = fn()
        self.timing_ms[key] = (time.perf_counter() - t0) * 1e3
        return out


#: Exception classes of Python's own that libraries raise for their failures (Mitsuba's and OpenImageIO's
#: ``RuntimeError``, numpy's ``ValueError``); other built-in exceptions are texval's own bugs and keep their traceback.
LIBRARY_BUILTINS = (RuntimeError, ValueError, MemoryError)


def is_library_error(exc: BaseException) -> bool:
    """Whether ``exc`` is a library's failure (:data:`LIBRARY_BUILTINS`, or a class a library defines, ``moderngl.Error``)."""
    if isinstance(exc, LIBRARY_BUILTINS):
        return True
    root = type(exc).__module__.split(".")[0]
    return root not in ("builtins", "texval")


def describe_error(exc: BaseException) -> str:
    """``Library.Error: message`` on one line (``RuntimeError: ...`` for Python's own classes)."""
    mod = type(exc).__module__.split(".")[0].lstrip("_")
    name = type(exc).__qualname__ if mod == "builtins" else f"{mod}.{type(exc).__qualname__}"
    msg = " ".join(str(exc).split())
    return f"{name}: {msg}" if msg else f"{name} (no message)"


#: Reference options that :func:`texval.reference.cache.cached_reference` takes (and keys on).
_CACHEABLE = frozenset({"supersample", "depth_complexity", "reference_samples", "seed"})


def _settings_key(settings):
    d = settings.to_dict() if hasattr(settings, "to_dict") else settings
    return repr(sorted(d.items()))


def raster_settings(**fields):
    """The forward renderer's settings with ``fields`` set, the raster groups' defaults otherwise (scripts, tests)."""
    from texval.kit.options import Combined
    from texval.techniques.registry import option_groups

    return Combined(*(c() for c in option_groups() if getattr(c, "RASTER", False))).with_(**fields)
