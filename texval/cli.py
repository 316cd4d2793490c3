"""The ``texval`` command line.

Heavy modules (mitsuba, OpenGL, colour, OpenImageIO) are imported inside the
commands, so ``texval --help`` stays instant. Errors caused by input or the
environment print one line, ``texval: error: ...``, and exit with code 2;
results go to standard output (``--json``), progress and logs to standard
error.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import Optional

import typer

from texval.errors import TexvalError

app = typer.Typer(
    name="texval",
    help="Validate real-time texture-mapping techniques (shadow maps, reflection maps) against Mitsuba 3 ground truth.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True, highlight=False)


def _setup_logging(verbose: bool) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )


@app.command("scenes")
def scenes_cmd() -> None:
    """List the scene library (names work wherever a scene is expected)."""
    from texval.scenes import library_names, load_scene

    for name in library_names():
        sc = load_scene(name)
        kinds = ",".join(lt.type for lt in sc.lights) or "-"
        typer.echo(f"{name:<20} {kinds:<24} {sc.description}")


@app.command("compare")
def compare_cmd(
    scene: str = typer.Argument(..., help="Library scene name or path to a scene TOML file."),
    backend: str = typer.Option("moderngl", "--backend", help="Rasterizer: moderngl or pyrender."),
    light: Optional[int] = typer.Option(None, "--light", help="Only light I (0-based, file order)."),
    resolution: int = typer.Option(2048, "--resolution", help="Square shadow-map resolution in texels."),
    bias: Optional[float] = typer.Option(None, "--bias", help="Constant bias, metres of light-space depth (default 0.02)."),
    slope_bias: float = typer.Option(0.0, "--slope-bias", help="Slope-scaled bias: the factor of glPolygonOffset(S, 0)."),
    normal_offset: float = typer.Option(0.0, "--normal-offset", help="Receiver offset along its normal, in texels."),
    filter_: str = typer.Option("none", "--filter", help="none, pcf3, pcf5, hw or depth-bilinear."),
    depth_format: Optional[str] = typer.Option(None, "--depth-format", help="d24 (default) or d32f."),
    out: Optional[Path] = typer.Option(None, "--out", help="Also write images and result.json to DIR."),
    json_: bool = typer.Option(False, "--json", help="Print the result JSON on standard output."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug logging to standard error."),
) -> None:
    """Render SCENE with the reference and one rasterizer and measure its shadows."""
    _setup_logging(verbose)
    from texval.compare.run import compare
    from texval.rasterized.config import DEFAULT_BIAS, DEFAULT_DEPTH_FORMAT, ShadowMapConfig
    from texval.scenes import load_scene

    config = ShadowMapConfig(
        resolution=resolution,
        bias=DEFAULT_BIAS if bias is None else bias,
        slope_bias=slope_bias,
        normal_offset=normal_offset,
        filter=filter_,
        depth_format=depth_format or DEFAULT_DEPTH_FORMAT,
    )
    sc = load_scene(scene)
    con = _stderr_console()
    result = compare(sc, backend=backend, config=config, light=light, out=out, progress=lambda m: con.print(f"texval: {m}", markup=False))
    if json_:
        sys.stdout.write(json.dumps(result, indent=2) + "\n")
    else:
        _print_summary(result)


def _print_summary(result: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{result['scene']} - {result['backend']} - {result['settings']}", title_justify="left")
    for col in ("light", "type", "status", "receivers", "texel_world", "acne_rate", "leak_rate", "boundary_error_px"):
        t.add_column(col)
    for e in result["lights"]:
        if e["status"] != "ok":
            t.add_row(str(e["index"]), e["type"], f"unsupported: {e['reason']}", "", "", "", "", "")
            continue
        t.add_row(
            str(e["index"]), e["type"], "ok", str(e["receiver_pixels"]), f"{e['texel_world']:.3g}",
            f"{e['acne_rate']:.5f}", f"{e['leak_rate']:.5f}", f"{e['boundary_error_px']:.3f}",
        )
    c = Console()
    c.print(t)
    tm = result["timing_ms"]
    c.print(f"reference {tm['reference']:.1f} ms, raster frame {tm['raster']:.1f} ms, variant {result['versions']['variant']}")


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the app and turns expected errors into one line and exit code 2."""
    try:
        app(args=argv, prog_name="texval", standalone_mode=False)
    except TexvalError as exc:
        sys.stderr.write(f"texval: error: {exc}\n")
        return 2
    except typer.Exit as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except typer.Abort:
        sys.stderr.write("texval: aborted\n")
        return 130
    except typer.TyperException as exc:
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
