"""The ``texval`` command line.

The options of ``compare`` and ``sweep`` are generated from the configs of
the registered techniques and backends (:mod:`texval.kit.options`): each
config field that declares an option becomes one, with its flag, help and
default; a sweep axis becomes a list option. The command functions get an
``inspect.Signature`` made of those parameters, which typer reads like a
hand-written one.

Heavy modules (mitsuba, OpenGL, colour, OpenImageIO) are imported inside the
commands, so ``texval --help`` stays instant. Errors caused by input or the
environment print one line, ``texval: error: ...``, and exit with code 2 (bad
input or options) or 3 (the environment: an output that cannot be written, a
missing system component); results go to standard output (``--json``, strict
JSON), progress and logs to standard error.

The command sets ``OPENBLAS_NUM_THREADS=1`` unless it is already set
(before numpy is imported, which reads it once); importing texval as a
library changes no environment. texval's matrix products are thin, (N, 3)
by (3, 3), so a second BLAS thread buys nothing, and on a machine whose
cores are busy it waits for one: transforming a sphere of 164 k vertices
took 0.2 to 0.6 s with OpenBLAS's threads and 0.02 s with one. The
products are the same, bit for bit.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import inspect  # noqa: E402
import logging  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Optional  # noqa: E402

import typer  # noqa: E402

from texval.errors import ENVIRONMENT_ERRNOS, EnvironmentFailure, OptionError, TexvalError  # noqa: E402

app = typer.Typer(
    name="texval",
    help="Validate real-time texture-mapping techniques (shadow maps, reflection maps) against Mitsuba 3 ground truth.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _print_version(value: bool) -> None:
    if value:
        from texval import __version__

        typer.echo(f"texval {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True, help="Print texval's version and exit."),
) -> None:
    """Validate real-time texture-mapping techniques (shadow maps, reflection maps) against Mitsuba 3 ground truth."""


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True, highlight=False, soft_wrap=True)


def _progress(msg: str) -> None:
    """A progress line on standard error (plain text: rich costs start-up and is for the tables and bars)."""
    _line(f"texval: {msg}")


def _line(text: str) -> None:
    """``text`` as one line on standard error, as it is (no markup, no emoji codes, no rich import)."""
    sys.stderr.write(f"{text}\n")
    sys.stderr.flush()


def _setup_logging(verbose: int) -> None:
    """Warnings to standard error; debug logging from ``-vv`` (``-v`` shows every setting, :func:`_print_summary`)."""
    logging.basicConfig(
        level=logging.DEBUG if verbose >= 2 else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )


# -- generated options ----------------------------------------------------------------------

_KINDS = {float: float, int: int, str: str, "on/off": str}


def _groups():
    """The option groups: every technique's configs (registry order), then every backend's own config."""
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import option_groups

    return option_groups(), [(b.name, b.config_class()) for b in BACKENDS.values() if b.config is not None]


def _panel_titles() -> dict:
    """Config class -> the title of the first technique (registry order) or backend that lists it."""
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import TECHNIQUES

    titles: dict = {}
    for t in TECHNIQUES:
        for c in t.configs:
            titles.setdefault(c, t.title)
    for b in BACKENDS.values():
        if b.config is not None:
            titles.setdefault(b.config_class(), b.title)
    return titles


def _param(dest: str, default, kind, flag: str, help: str, panel: str | None = None) -> inspect.Parameter:
    t = _KINDS.get(kind, str)
    annotation = Optional[t] if default is None else t
    return inspect.Parameter(dest, inspect.Parameter.KEYWORD_ONLY,
                             default=typer.Option(default, flag, help=help, rich_help_panel=panel), annotation=annotation)


def _generated(mode: str):
    """(parameters, {dest: (class, field, option)}) of the configs' options for ``compare`` or ``sweep``, each in
    its help panel (:func:`texval.kit.options.panel`)."""
    from texval.kit.options import cli_default, options, panel

    groups, backend_groups = _groups()
    titles = _panel_titles()
    params, where = [], {}
    for cls in [*groups, *(c for _, c in backend_groups)]:
        for f, o in options(cls):
            if o.shared:
                continue
            p = panel(cls, o, titles[cls])
            if mode == "compare" and o.compare:
                params.append(_param(o.dest, cli_default(f, o), o.kind, o.flag, o.help, p))
            elif mode == "sweep" and o.sweep == "axis":
                params.append(_param(o.dest, o.sweep_default, str, o.flag, o.sweep_help or o.help, p))
            elif mode == "sweep" and o.sweep == "single":
                params.append(_param(o.dest, None, o.kind, o.flag, o.sweep_help or o.help, p))
            else:
                continue
            where[o.dest] = (cls, f, o)
    return params, where


#: The help panel of the options that set where and how results are written.
OUTPUT = "Output"
#: typer's panel of the options without one (scene, backend, light, camera).
GENERAL = "Options"


class PanelCommand(typer.core.TyperCommand):
    """A command whose plain help lists its options in sections, one per ``rich_help_panel``.

    The app renders help without rich (``rich_markup_mode=None``: no markup
    read in the help texts, nothing more to import), where typer ignores the
    panels; this lists the general options first, then the panels in the
    order of their first option (the registry's order for the generated
    ones), then :data:`OUTPUT`.
    """

    def format_options(self, ctx, formatter) -> None:
        args, panels = [], {GENERAL: []}
        for param in self.get_params(ctx):
            rv = param.get_help_record(ctx)
            if rv is None:
                continue
            if param.param_type_name == "argument":
                args.append(rv)
            else:
                panels.setdefault(getattr(param, "rich_help_panel", None) or GENERAL, []).append(rv)
        if OUTPUT in panels:
            panels[OUTPUT] = panels.pop(OUTPUT)
        if args:
            with formatter.section("Arguments"):
                formatter.write_dl(args)
        for title, rows in panels.items():
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)


def _command(name: str, fn, head: list, tail: list, mode: str, doc: str):
    """Register ``fn(**values)`` as command ``name`` with the generated options between ``head`` and ``tail``."""
    params, where = _generated(mode)

    def command(**kw):
        return fn(kw, where)

    command.__signature__ = inspect.Signature([*head, *params, *tail])
    command.__doc__ = doc
    command.__name__ = f"{name}_cmd"
    app.command(name, cls=PanelCommand)(command)
    return command


def _backends() -> list[str]:
    from texval.rasterized.backends import BACKENDS

    return list(BACKENDS)


def _arg(name, default, help):
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=typer.Argument(default, help=help), annotation=str)


def _opt(name, default, flags, help, annotation, panel=None, **kw):
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY,
                             default=typer.Option(default, *flags, help=help, rich_help_panel=panel, **kw), annotation=annotation)


SCENE_HELP = "Library scene name or path to a scene file (TOML, .gltf or .glb)."
CAMERA = _opt("camera", None, ["--camera"], "glTF scenes: the camera, NAME or INDEX (default: the first).", Optional[str])
VIEW = _opt("view_resolution", None, ["--view-resolution"], "glTF scenes without extras.resolution: W,H (default 512 high).", Optional[str])
VERBOSE_HELP = "-v: every setting in the settings table, not only those that differ from their defaults; -vv: also debug logging to standard error."
VERBOSE = _opt("verbose", 0, ["--verbose", "-v"], VERBOSE_HELP, int, OUTPUT, count=True, show_default=False)


def _values(cls, kw, where) -> dict:
    """The command line's values of ``cls``'s fields (by field name)."""
    return {f.name: kw[d] for d, (c, f, _) in where.items() if c is cls}


def _given(cls, kw, where) -> set:
    from texval.kit.options import is_given

    return {f.name for d, (c, f, o) in where.items() if c is cls and is_given(f, o, kw[d])}


def _compare(kw, where) -> None:
    verbose = kw.pop("verbose")
    _setup_logging(verbose)
    from texval.kit.options import check_requires, config_kwargs, options
    from texval.rasterized.backends import BACKENDS, backend
    from texval.run.compare import compare
    from texval.scenes import load_scene

    groups, backend_groups = _groups()
    entry = backend(kw["backend"])
    own = entry.config_class()
    for name, cls in backend_groups:  # a backend's own options apply to it alone
        if cls is not own:
            for f, o in options(cls):
                if not o.shared and f.name in _given(cls, kw, where):
                    raise OptionError(o.flag, f"applies only to --backend {name}, not {entry.name}")
    if own is not None:  # the forward renderer's options the backend does not share are refused with it
        shared_flags = {o.flag for _, o in options(own) if o.shared}
        own_flags = [o.flag for _, o in options(own) if not o.shared]
        hint = os.path.commonprefix(own_flags) + "*" if len(own_flags) > 1 else ", ".join(own_flags)
        for cls in groups:
            if getattr(cls, "RASTER", False):
                for f, o in options(cls):
                    if o.flag not in shared_flags and f.name in _given(cls, kw, where):
                        raise OptionError(o.flag, f"does not apply to --backend {entry.name}; use its {hint} options")
    configs = {}
    for cls in groups:
        values = _values(cls, kw, where)
        check_requires(cls, values)
        configs[cls] = cls(**config_kwargs(cls, values))

    def backend_config():
        """The backend's config: its own options, and its shared fields from the technique options of the same flag."""
        kw_ = config_kwargs(own, _values(own, kw, where))
        for f, o in options(own):
            if o.shared:
                for cls, cfg in configs.items():
                    for g, og in options(cls):
                        if og.flag == o.flag:
                            kw_[f.name] = getattr(cfg, g.name)
        return own(**kw_)

    bc = backend_config() if own is not None else None
    sc = load_scene(kw["scene"], camera=kw["camera"], view_resolution=kw["view_resolution"])
    for cls in groups:  # settings a scene file sets when the option is not given (a glTF alphaCutoff)
        if hasattr(configs[cls], "for_scene"):
            configs[cls] = configs[cls].for_scene(sc, _given(cls, kw, where))
    if own is not None:
        bc = backend_config()
    result = compare(sc, backend=entry.name, configs=configs, backend_config=bc, light=kw["light"],
                     out=Path(kw["out"]) if kw["out"] is not None else None, progress=_progress)
    if kw["json"]:
        _print_json(result)
    else:
        _print_summary(result, every_setting=verbose >= 1)
    del BACKENDS


_command(
    "compare", _compare,
    [_arg("scene", ..., SCENE_HELP),
     _opt("backend", "moderngl", ["--backend"], f"Rasterizer: {', '.join(_backends())}.", str),
     _opt("light", None, ["--light"], "Only light I (0-based, file order).", Optional[int])],
    [CAMERA, VIEW,
     _opt("out", None, ["--out"], "Also write images and result.json to DIR.", Optional[Path], OUTPUT),
     _opt("json", False, ["--json"], "Print the result JSON on standard output (every setting).", bool, OUTPUT),
     VERBOSE],
    "compare",
    "Render SCENE with the reference and one rasterizer; measure its shadows, reflections and textured techniques.",
)


def _sweep(kw, where) -> None:
    _setup_logging(kw.pop("verbose"))
    from texval.kit.axes import parse_axis
    from texval.kit.options import check_axis_values, parse_axes
    from texval.kit.outputs import check_out_dir, prepare_out_dir
    from texval.rasterized.backends import BACKENDS
    from texval.run.sweep import sweep
    from texval.scenes import load_scene
    from texval.techniques.registry import TECHNIQUES
    from texval.techniques.session import Session

    groups, backend_groups = _groups()
    backends = tuple(parse_axis("--backend", kw["backend"], str, tuple(b for b, e in BACKENDS.items() if e.sweep)))
    _check_sweep_backend_options(groups, backend_groups, backends, kw, where)
    # a backend's own axes (its config's fields marked sweep axes) join the sweep when it is on the backend axis
    mine = [*groups, *(c for name, c in backend_groups if name in backends)]
    axes, texts = {}, {}
    for cls in mine:
        texts[cls] = {k: v for k, v in _values(cls, kw, where).items() if v is not None}
        axes[cls] = parse_axes(cls, _values(cls, kw, where))
    for cls in mine:
        check_axis_values(cls, axes[cls])
    out = Path(kw["out"])
    check_out_dir(out, "--out")  # before anything renders or prints progress
    sc = load_scene(kw["scene"], camera=kw["camera"], view_resolution=kw["view_resolution"])
    session = Session(sc, backends=backends, axes=axes, axis_texts=texts, light=kw["light"], use_cache=not kw["no_cache"],
                      scheduler=kw["scheduler"], backend=backends[0])
    with session:
        session.lights  # noqa: B018 - validates --light, refuses area lights: before any work
        for t in TECHNIQUES:  # a bad axis for this scene (a probe outside the proxy box) fails before anything renders
            if hasattr(t, "check_sweep"):
                t.check_sweep(session)
        prepare_out_dir(out, "--out")
        if kw["quiet"]:  # no rich import: a rerun whose units are all on disk is mostly start-up
            sweep(session, out, progress=lambda d, t, m: None)
        else:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.description}"),
                          console=_stderr_console()) as bar:
                task = bar.add_task("", total=None)

                def tick(done, total, msg):
                    bar.update(task, completed=done, total=total, description=msg)

                sweep(session, out, progress=tick)
    for t in TECHNIQUES:
        if hasattr(t, "sweep_summary") and (out / "summary.json").exists():
            for line in t.sweep_summary(out):
                _line(line)
    for t in TECHNIQUES:
        if t.sweep_csv and t.sweep_csv != "sweep.csv" and (out / t.sweep_csv).exists():
            _progress(f"wrote {out / t.sweep_csv}")
    _progress(f"wrote {out / 'sweep.csv'}, summary.json, report.html")


def _sweep_given(cls, kw, where) -> list:
    """The sweep options of ``cls`` given on the command line (their value is not the sweep default)."""
    return [o for d, (c, f, o) in where.items() if c is cls and kw[d] is not None and kw[d] != o.sweep_default]


def _check_sweep_backend_options(groups, backend_groups, backends, kw, where) -> None:
    """A backend's own axes apply to it alone; with only backends that have their own config on the axis, the
    forward renderer's options they do not share are refused (as in ``compare``)."""
    from texval.kit.options import options
    from texval.rasterized.backends import BACKENDS

    for name, cls in backend_groups:
        if name not in backends:
            for o in _sweep_given(cls, kw, where):
                raise OptionError(o.flag, f"applies only to --backend {name}, which is not on the sweep's backend axis ({', '.join(backends)})")
    own = [BACKENDS[b].config_class() for b in backends]
    if all(c is not None for c in own):
        shared_flags = {o.flag for c in own for _, o in options(c) if o.shared}
        for cls in groups:
            if getattr(cls, "RASTER", False):
                for o in _sweep_given(cls, kw, where):
                    if o.flag not in shared_flags:
                        raise OptionError(o.flag, f"does not apply to --backend {', '.join(backends)}; use its own options "
                                                  "(texval sweep --help)")


_command(
    "sweep", _sweep,
    [_arg("scene", ..., SCENE_HELP),
     _opt("out", ..., ["--out"], "Directory for sweep.csv, summary.json and report.html.", Path, OUTPUT)],
    [_opt("backend", "moderngl", ["--backend"], "Backend axis.", str),
     _opt("light", None, ["--light"], "Only light I (0-based).", Optional[int]),
     _opt("scheduler", None, ["--scheduler"], "A running Dask scheduler, e.g. tcp://10.0.0.5:8786.", Optional[str]),
     CAMERA, VIEW,
     _opt("no_cache", False, ["--no-cache"], "Recompute the reference instead of using the cache.", bool),
     _opt("quiet", False, ["--quiet"], "No progress bar.", bool, OUTPUT),
     _opt("verbose", 0, ["--verbose", "-v"], "-vv: debug logging to standard error.", int, OUTPUT, count=True, show_default=False)],
    "sweep",
    "Measure SCENE over the cross product of the axes; resumable.",
)


@app.command("scenes")
def scenes_cmd(
    scene: Optional[str] = typer.Argument(None, help="With --format: the scene to write (library name, TOML or glTF file)."),
    out: Optional[Path] = typer.Argument(None, help="With --format: the file to write (OUT.glb)."),
    format_: Optional[str] = typer.Option(None, "--format", help="Write SCENE to OUT in this format: gltf (binary .glb)."),
    camera: Optional[str] = typer.Option(None, "--camera", help="glTF scenes: the camera, NAME or INDEX (default: the first)."),
    view_resolution: Optional[str] = typer.Option(None, "--view-resolution", help="glTF scenes without extras.resolution: W,H."),
) -> None:
    """List the scene library (names work wherever a scene is expected), or write SCENE as glTF: --format gltf SCENE OUT.glb."""
    from texval.scenes import library_names, load_scene

    if format_ is None and scene is None and out is None:
        for name in library_names():
            sc = load_scene(name)
            kinds = ",".join(lt.type for lt in sc.lights) or "-"
            typer.echo(f"{name:<20} {kinds:<24} {sc.description}")
        return
    if format_ != "gltf":
        raise OptionError("--format", f"must be gltf (with SCENE and OUT.glb), got {format_!r}" if format_ else "is needed to write SCENE OUT: --format gltf")
    if scene is None or out is None:
        raise OptionError("--format", "needs SCENE and OUT.glb")
    if out.suffix.lower() != ".glb":
        raise OptionError("OUT", f"must end in .glb (binary glTF), got {out}")
    from texval.scenes.gltf import write_glb

    sc = load_scene(scene, camera=camera, view_resolution=view_resolution)
    write_glb(sc, out)
    ntri = sum(len(o.mesh.faces) for o in sc.objects)
    _stderr_console().print(f"texval: wrote {out} ({len(sc.objects)} objects, {ntri} triangles, {len(sc.lights)} lights)", markup=False)


@app.command("export")
def export_cmd(
    scene: str = typer.Argument(..., help=SCENE_HELP),
    directory: Path = typer.Argument(..., help="Where to write scene.glb, view.json and README.txt (created if needed)."),
    camera: Optional[str] = typer.Option(None, "--camera", help="glTF scenes: the camera, NAME or INDEX (default: the first)."),
    view_resolution: Optional[str] = typer.Option(None, "--view-resolution", help="glTF scenes without extras.resolution: W,H."),
) -> None:
    """Write what another engine needs to render SCENE's view for texval score: scene.glb, view.json, README.txt."""
    from texval.kit.outputs import check_out_dir
    from texval.scenes import load_scene
    from texval.scenes.export import export_scene

    check_out_dir(directory, "DIR")
    sc = load_scene(scene, camera=camera, view_resolution=view_resolution)
    files = export_scene(sc, directory)
    _progress(f"wrote {', '.join(str(f) for f in files)}")


@app.command("score", cls=PanelCommand)
def score_cmd(
    scene: str = typer.Argument(..., help=SCENE_HELP),
    visibility: Optional[list[str]] = typer.Option(None, "--visibility", help="I=FILE: light I's shadow factor V (1 = lit) at "
                                                   "the pixel centres, a float EXR or a 16-bit PNG (value/65535); repeatable."),
    shaded: Optional[Path] = typer.Option(None, "--shaded", help="The engine's shaded image (linear RGB, float EXR): shown, not scored."),
    camera: Optional[str] = typer.Option(None, "--camera", help="glTF scenes: the camera, NAME or INDEX (default: the first)."),
    view_resolution: Optional[str] = typer.Option(None, "--view-resolution", help="glTF scenes without extras.resolution: W,H."),
    json_: bool = typer.Option(False, "--json", help="Print the result JSON on standard output (every setting).",
                               rich_help_panel=OUTPUT),
    out: Optional[Path] = typer.Option(None, "--out", help="Also write images, result.json and report.html to DIR.",
                                       rich_help_panel=OUTPUT),
    verbose: int = typer.Option(0, "--verbose", "-v", count=True, show_default=False, help=VERBOSE_HELP, rich_help_panel=OUTPUT),
) -> None:
    """Grade images rendered elsewhere (texval export's view) against the reference, with compare's metrics and outputs."""
    _setup_logging(verbose)
    from texval.run.score import parse_keyed, score
    from texval.scenes import load_scene
    from texval.techniques.base import ExternalInput

    inputs = []
    for text in visibility or []:
        key, path = parse_keyed("--visibility", text)
        inputs.append(ExternalInput("--visibility", key, path, text))
    if not inputs:
        raise OptionError("--visibility", "give at least one image: --visibility I=FILE (light I's V, 1 = lit)")
    if shaded is not None:
        inputs.append(ExternalInput("--shaded", None, shaded, str(shaded)))
    sc = load_scene(scene, camera=camera, view_resolution=view_resolution)
    result = score(sc, inputs, out=out, progress=_progress)
    if json_:
        _print_json(result)
    else:
        _print_summary(result, every_setting=verbose >= 1)


@app.command("techniques")
def techniques_cmd() -> None:
    """Print which backend supports which technique, light type, method and filter, with the reason where not."""
    from texval.run.listing import support_lines

    for line in support_lines():
        typer.echo(line.rstrip())


@app.command("engines")
def engines_cmd(
    scenes: list[str] = typer.Argument(None, help="Library scenes or scene files (default: spot_cube, directional_cube, point_ring)."),
    out: Path = typer.Option(..., "--out", help="Directory of engines.csv, engines.html and the runs' results."),
    texels: int = typer.Option(2048, "--texels", help="Shadow-map texels of the best-settings sweep (a side)."),
    size: Optional[int] = typer.Option(None, "--size", help="View width in pixels (height keeps the aspect); default the scene's."),
) -> None:
    """Grade moderngl, pyrender, three.js and Babylon.js per scene and light: best swept settings and out-of-the-box defaults."""
    from texval.kit.outputs import check_out_dir
    from texval.run.engines import engines

    check_out_dir(out, "--out")
    res = engines(scenes or ["spot_cube", "directional_cube", "point_ring"], out, texels=texels, size=size, progress=_progress)
    typer.echo(f"texval: wrote {', '.join(res['files'])} ({res['computed']} runs computed)")


@app.command("report")
def report_cmd(directory: Path = typer.Argument(..., help="A sweep's output directory.")) -> None:
    """Rebuild DIR/report.html from the sweep's CSV, summary and images."""
    from texval.kit.outputs import check_in_dir
    from texval.run.report import build_report

    path = build_report(check_in_dir(directory, "DIR"))
    typer.echo(str(path))


@app.command("bench")
def bench_cmd(
    quick: bool = typer.Option(False, "--quick", help="Only the small subset that CI runs on every submission."),
    update_baseline: bool = typer.Option(False, "--update-baseline", help="Write the measured cases into the baseline."),
    baseline: Path = typer.Option(Path("benchmarks/baseline.json"), "--baseline", help="The baseline file."),
    out: Path = typer.Option(Path("bench-results.json"), "--out", help="Where to write this run's results (JSON)."),
    repeat: int = typer.Option(3, "--repeat", help="Timed repetitions per case (medians are kept)."),
    case: Optional[str] = typer.Option(None, "--case", help="Only cases whose name contains this text."),
    verbose: int = typer.Option(0, "--verbose", "-v", count=True, show_default=False, help="-vv: debug logging to standard error."),
) -> None:
    """Regression benchmark: error metrics and time ratios of every technique against benchmarks/baseline.json."""
    _setup_logging(verbose)
    from rich.console import Console
    from rich.table import Table

    from texval.run import bench

    if repeat < 1:
        raise OptionError("--repeat", f"must be at least 1, got {repeat}")
    from texval.kit.outputs import check_out_file

    check_out_file(out, "--out")
    if update_baseline:
        check_out_file(baseline, "--baseline")
    cases = bench.select(quick, case)
    con = _stderr_console()
    say = lambda m: con.print(f"texval: {m}", markup=False)  # noqa: E731
    base = None if update_baseline and not baseline.exists() else bench.load_baseline(baseline)
    doc = bench.run_suite(cases, repeat=repeat, progress=say)
    if base and not update_baseline:
        doc = bench.confirm_time_regressions(doc, base, cases, repeat=repeat, progress=say)
    bench.write_json(out, doc)
    problems = bench.compare_to_baseline(doc, base) if base else []
    knobs = ", ".join(f"{k} {v:g}" for k, v in doc.items() if k.startswith("default_") and isinstance(v, (int, float)))
    t = Table(title=f"texval bench ({'quick' if quick else 'full'}), {knobs}", title_justify="left")
    for col in ("case", "entry", "metrics", "raster ms", "ref ms", "ratio", "baseline ratio"):
        t.add_column(col)
    for row in bench.rows(doc, base):
        t.add_row(*row)
    Console(width=200).print(t)
    if update_baseline:
        bench.write_json(baseline, bench.merge_baseline(base, doc))
        typer.echo(f"baseline updated: {baseline} ({len(doc['results'])} case(s) measured)")
        return
    for m in bench.missing_cases(doc, base):
        sys.stderr.write(f"texval: note: {m} is not in the baseline\n")
    if problems:
        for m in problems:
            sys.stderr.write(f"texval: regression: {m}\n")
        raise typer.Exit(1)
    typer.echo(f"no regression against {baseline}")


def _print_json(result: dict) -> None:
    """``--json``: the result as strict JSON on standard output."""
    from texval.kit.io import json_text

    sys.stdout.write(json_text(result, where="standard output (--json)", indent=2) + "\n")


def _print_summary(result: dict, *, every_setting: bool = False) -> None:
    """The settings that differ from their defaults (every setting with ``every_setting``, ``-v``), the
    techniques' tables of a result (tables of one title merged), then the timings."""
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from texval.run.report import setting_rows, value_text
    from texval.techniques.registry import TECHNIQUES

    c = Console(width=140)
    rows = setting_rows(result, every=every_setting)
    head = f"{result['scene']} - {result['backend']} - "
    if rows:  # the title on its own line: rich would wrap it to the narrow table's width
        c.print(head + ("every setting" if every_setting else "settings that differ from their defaults (-v: every setting)"),
                markup=False)
        tab = Table()
        for col in ("setting", "default", "value"):
            tab.add_column(col)
        for k, d, v in rows:
            tab.add_row(Text(k), Text(value_text(d)), Text(value_text(v)))  # values are text, not rich markup
        c.print(tab)
    else:
        c.print(head + "every setting at its default (-v: every setting)", markup=False)
    tables: dict = {}
    for t in TECHNIQUES:
        for title, cols, rows in t.summary_tables(result):
            tables.setdefault((title, tuple(cols)), []).extend(rows)
    for (title, cols), rows in tables.items():
        tab = Table(title=title, title_justify="left")
        for col in cols:
            tab.add_column(col)
        for r in rows:
            tab.add_row(*r)
        c.print(tab)
    tm = result["timing_ms"]
    c.print("timing (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in tm.items()) + f"; variant {result['versions']['variant']}")


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the app and turns expected errors into one line and their exit code.

    0: done; 1: ``bench`` found a regression, or a library failed inside a technique
    (:class:`~texval.errors.TechniqueFailure`); 2: bad input or options
    (:class:`~texval.errors.TexvalError`); 3: the environment
    (:class:`~texval.errors.EnvironmentFailure`, or an :class:`OSError`
    with one of :data:`texval.errors.ENVIRONMENT_ERRNOS`); 130: interrupted.
    """
    from click.exceptions import ClickException  # typer's own parser (typer is built on click)

    try:
        rv = app(args=argv, prog_name="texval", standalone_mode=False)
        if isinstance(rv, int) and not isinstance(rv, bool):
            return rv  # typer.Exit(code) comes back as the return value here
    except TexvalError as exc:
        sys.stderr.write(f"texval: error: {exc}\n")
        return exc.exit_code
    except OSError as exc:
        if exc.errno not in ENVIRONMENT_ERRNOS:
            raise
        # a write that did not go through texval.kit.io: the same one line as an OutputError
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"texval: error: {where}{exc.strerror or exc}\n")
        return EnvironmentFailure.exit_code
    except typer.Exit as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except typer.Abort:
        sys.stderr.write("texval: aborted\n")
        return 130
    except ClickException as exc:
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            sys.stdout.write(ctx.get_help() + "\n")
            return 0
        msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        sys.stderr.write(f"texval: error: {' '.join(msg.split())}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("texval: interrupted\n")
        return 130
    return 0


def entry() -> None:  # pragma: no cover - console script
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    entry()
