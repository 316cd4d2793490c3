"""On-disk cache of radiance references (mean and variance of the mean).

Same place, key scheme and integrity rules as the visibility cache
(:mod:`texval.reference.cache`): entries under ``<cache root>/radiance``,
keyed by the scene's content, the passes and samples per pass, the texval,
Mitsuba and drjit versions and the variant; one ``.npz`` per entry with the
SHA-256 of its payload in its header, written to a temporary file and
renamed into place; a damaged entry is one warning, recomputed and
rewritten.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from texval.reference.cache import CorruptEntry, cache_root, cached_entry, read_entry, reference_key, write_entry

RADIANCE_CACHE_FORMAT = 1


def _path(scene, spp_per_pass: int, passes: int, seed0: int, kind: str = "radiance") -> Path:
    settings = {"kind": kind, "format": RADIANCE_CACHE_FORMAT, "spp_per_pass": int(spp_per_pass), "passes": int(passes), "seed0": int(seed0)}
    return cache_root() / "radiance" / f"{reference_key(scene, settings)}.npz"


def _save(path: Path, ref) -> None:
    arrays = {"mean": np.asarray(ref.mean, np.float32), "var_of_mean": np.asarray(ref.var_of_mean, np.float32)}
    header = {"format": RADIANCE_CACHE_FORMAT, "fields": {k: getattr(ref, k) for k in ("spp", "passes", "integrator", "note", "variant", "timing_ms")}}
    write_entry(path, arrays, header)


def _load(path: Path):
    from texval.reference.radiance import RadianceReference

    header, arrays = read_entry(path, RADIANCE_CACHE_FORMAT)
    try:
        return RadianceReference(mean=arrays["mean"], var_of_mean=arrays["var_of_mean"], **header["fields"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CorruptEntry(f"{path}: {exc}") from exc


def cached_radiance(scene, *, spp_per_pass: int, passes: int, seed0: int = 0, use_cache: bool = True):
    """The radiance reference of ``scene``, from the cache when possible.

    Parameters
    ----------
    scene : Scene
    spp_per_pass, passes : int
        See :func:`texval.reference.radiance.render_radiance`.
    seed0 : int
    use_cache : bool

    Returns
    -------
    reference : RadianceReference
    hit : bool
        Whether it came from the cache.
    """
    from texval.reference.radiance import render_radiance

    if not use_cache:
        return render_radiance(scene, spp_per_pass=spp_per_pass, passes=passes, seed0=seed0), False
    path = _path(scene, spp_per_pass, passes, seed0)
    return cached_entry(path, _load, lambda: render_radiance(scene, spp_per_pass=spp_per_pass, passes=passes, seed0=seed0),
                        _save, "radiance")


def cached_lit_surroundings(scene, *, spp_per_pass: int, passes: int, seed0: int = 0, use_cache: bool = True):
    """The lit-surroundings reference of ``scene`` (:func:`texval.reference.lit_surroundings.render_lit_surroundings`),
    from the cache when possible; returns ``(reference, hit)`` as :func:`cached_radiance`."""
    from texval.reference.lit_surroundings import render_lit_surroundings

    def render():
        return render_lit_surroundings(scene, spp_per_pass=spp_per_pass, passes=passes, seed0=seed0)

    if not use_cache:
        return render(), False
    return cached_entry(_path(scene, spp_per_pass, passes, seed0, "lit_surroundings"), _load, render, _save, "radiance")
