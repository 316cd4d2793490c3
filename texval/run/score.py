"""``texval score``: grade images rendered elsewhere against the reference, as ``compare`` grades its rasterizers.

The inputs are :class:`~texval.techniques.base.ExternalInput` (an image
option, its key, its file). Each file is hashed first (SHA-256 and BLAKE2b,
recorded in the result's ``inputs`` with its name and size); the techniques
whose ``score_options`` name a given option check them
(:meth:`~texval.techniques.base.Technique.check_score`: sizes, channels,
values, keys) before the reference renders, then score them
(:meth:`~texval.techniques.base.Technique.score`) with the code ``compare``
uses. The result is ``compare``'s (:func:`texval.run.compare.assemble`) with
``backend`` :data:`~texval.techniques.base.EXTERNAL` and ``inputs``; with
``--out`` the same files, ``result.json`` and ``report.html`` are written
(:func:`texval.run.compare.write`). As in ``compare``
(:func:`texval.run.compare.run_techniques`), a technique that cannot grade
the scene reports ``unsupported`` entries and a note line, and a library's
failure is one line naming the scene, the technique and the step.
"""

from __future__ import annotations

from pathlib import Path

from texval.errors import OptionError, TexvalError


def parse_keyed(option: str, text: str) -> tuple[int, Path]:
    """``I=FILE`` of an option such as ``--visibility``: (I, FILE); anything else is an OptionError naming ``option``."""
    key, sep, file = text.partition("=")
    if not sep or not key.strip() or not file:
        raise OptionError(option, f"{text!r} is not I=FILE (the image of light I, e.g. 0=V0.exr)")
    try:
        k = int(key.strip())
    except ValueError:
        raise OptionError(option, f"{text!r}: {key.strip()!r} is not an integer index (I=FILE, e.g. 0=V0.exr)") from None
    return k, Path(file)


def input_record(inp) -> dict:
    """The result's record of one input: option, key, file name, the path as given, its size and digests."""
    from texval.kit.images import file_digests

    if not inp.path.is_file():
        raise TexvalError(f"{inp.where}: no such file: {inp.path}")
    try:
        digests = file_digests(inp.path)
    except OSError as exc:
        raise TexvalError(f"{inp.where}: cannot read {inp.path}: {exc.strerror or exc}") from None
    return {"option": inp.option, "key": inp.key, "file": inp.path.name, "path": str(inp.path), **digests}


def score(scene, inputs: list, *, out: Path | None = None, progress=None) -> dict:
    """Run ``texval score`` on a loaded scene and return the result dict (see the module docstring).

    Parameters
    ----------
    scene : Scene
    inputs : list of ExternalInput
    out : Path, optional
        As ``compare``'s ``--out``: afterwards it holds exactly this run's outputs.
    progress : callable(str), optional
    """
    from texval.kit.outputs import check_out_dir, prepare_out_dir
    from texval.run.compare import assemble, run_techniques, write
    from texval.techniques.base import EXTERNAL
    from texval.techniques.registry import TECHNIQUES
    from texval.techniques.session import Session

    records = [input_record(x) for x in inputs]
    claimed = {o for t in TECHNIQUES for o in t.score_options}
    for x in inputs:
        if x.option not in claimed:  # pragma: no cover - the command line offers only claimed options
            raise OptionError(x.option, "no technique grades this image")
    active = [t for t in TECHNIQUES if any(x.option in t.score_options for x in inputs)]
    if not active:
        raise OptionError("SCENE", "no image to score: give --visibility I=FILE")
    if out is not None:
        check_out_dir(out)
    with Session(scene, out=out, progress=progress) as s:
        for t in active:
            t.check_score(s, [x for x in inputs if x.option in t.score_options])
        if out is not None:
            out = prepare_out_dir(out)
        contributions = run_techniques(s, active, "score", inputs)
        result = assemble(s, contributions, [t for t in TECHNIQUES if t.always and t not in active])
        result["backend"] = EXTERNAL
        result["inputs"] = records
        if out is not None:
            write(out, s, result, contributions)
    return result
