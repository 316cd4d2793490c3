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
from its own options and the shared fields.
"""

from __future__ import annotations

import contextlib
import logging
import time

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
        """The lights to measure: every light that casts shadows, or just ``--light`` (checked)."""
        if self._lights is None:
            from texval.compare.run import select_lights

            self._lights = select_lights(self.scene, self.light)
        return self._lights

    def raster_groups(self) -> list:
        """The option groups the forward renderer reads (``RASTER = True``), in registry order."""
        from texval.techniques.registry import option_groups

        return [c for c in option_groups() if getattr(c, "RASTER", False)]

    def raster_settings(self, backend: str | None = None, **overrides):
        """The settings the backend's renderer takes (see module docstring), with ``overrides`` of fields."""
        from texval.kit.options import Combined

        entry = self.entry(backend)
        if entry.config is not None and (backend is None or backend == self.backend) and self.backend_config is not None:
            cfg = self.backend_config
            return cfg.with_(**overrides) if overrides else cfg
        combined = Combined(*(self.config(c) for c in self.raster_groups()))
        return combined.with_(**overrides) if overrides else combined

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
            if warm:
                r.render(self.scene, settings, lights=list(lights))
            self._memo[key] = r.render(self.scene, settings, lights=list(lights))
        return self._memo[key]

    def timed(self, key: str, fn):
        """Run ``fn()``; its wall time (ms) goes to :attr:`timing_ms` under ``key``."""
        t0 = time.perf_counter()
        out = fn()
        self.timing_ms[key] = (time.perf_counter() - t0) * 1e3
        return out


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
