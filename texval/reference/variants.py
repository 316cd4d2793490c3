"""Choosing the Mitsuba variant, in one place.

Mitsuba is imported here, lazily, and never as a side effect of importing
texval. :func:`mitsuba` returns the module with a variant set:

1. ``llvm_ad_rgb`` (vectorised CPU) when a shared LLVM of version 16 or
   newer is installed (Debian: ``libllvm19``). LLVM 14 and 15 abort the
   process inside drjit (``Cannot select ... fminimum``), so texval looks for
   a usable ``libLLVM.so.N`` itself and pins it with ``DRJIT_LIBLLVM_PATH``
   before drjit is imported, instead of letting drjit pick an old one.
2. Otherwise ``scalar_rgb``, with a :class:`VariantWarning` that names the
   package to install.

``TEXVAL_VARIANT=scalar_rgb`` (or ``llvm_ad_rgb``) forces a variant; the
chosen variant is recorded in every result.

Compiled kernels are kept between processes in Dr.Jit's kernel cache,
whose folder :func:`mitsuba` sets (``DRJIT_CACHE_DIR``, read by Dr.Jit when
it starts) to :func:`kernel_cache_dir`: ``$DRJIT_CACHE_DIR`` if set, else
``drjit/`` under texval's default cache root (``$XDG_CACHE_HOME/texval`` or
``~/.cache/texval``). ``$TEXVAL_CACHE_DIR`` does not move it: a fresh
reference cache is a cold reference, not a cold compiler (a kernel is no
result; Dr.Jit keys each file by the kernel's code and its own version).
"""

from __future__ import annotations

import glob
import logging
import os
import re
import warnings

LLVM_PACKAGE = "libllvm19"
_LLVM_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/lib64")
_state: dict = {}


class VariantWarning(UserWarning):
    """The vectorised variant is unavailable and texval fell back to scalar_rgb."""


def find_llvm() -> str | None:
    """Path of the newest shared libLLVM of version >= 16, or None."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        p = os.environ["DRJIT_LIBLLVM_PATH"]
        return p if os.path.exists(p) else None
    best = None
    for d in _LLVM_DIRS:
        for p in glob.glob(os.path.join(d, "libLLVM*.so*")):
            m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(p))
            if m and int(m.group(1)) >= 16:
                if best is None or int(m.group(1)) > best[0]:
                    best = (int(m.group(1)), p)
    return best[1] if best else None


def kernel_cache_dir() -> str:
    """Folder of Dr.Jit's kernel cache (see the module docstring)."""
    if os.environ.get("DRJIT_CACHE_DIR"):
        return os.environ["DRJIT_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "texval", "drjit")


def mitsuba():
    """Import Mitsuba, set the variant once per process, and return the module."""
    if "mi" in _state:
        return _state["mi"]
    kdir = kernel_cache_dir()
    try:
        os.makedirs(kdir, exist_ok=True)
    except OSError as exc:  # Dr.Jit then warns once and compiles without a disk cache
        logging.getLogger(__name__).debug("kernel cache %s: %s", kdir, exc)
    os.environ["DRJIT_CACHE_DIR"] = kdir
    forced = os.environ.get("TEXVAL_VARIANT", "").strip()
    if forced and forced not in ("llvm_ad_rgb", "scalar_rgb"):
        from texval.errors import OptionError

        raise OptionError("TEXVAL_VARIANT", f"unknown variant {forced!r}; use llvm_ad_rgb or scalar_rgb")
    variant = "scalar_rgb"
    llvm = None if forced == "scalar_rgb" else find_llvm()
    if llvm:
        os.environ["DRJIT_LIBLLVM_PATH"] = llvm
        variant = "llvm_ad_rgb"
    elif forced == "llvm_ad_rgb":
        from texval.errors import EnvironmentMissing

        raise EnvironmentMissing(
            f"TEXVAL_VARIANT=llvm_ad_rgb but no libLLVM >= 16 was found; install the Debian package {LLVM_PACKAGE}"
        )
    import mitsuba as mi

    try:
        mi.set_variant(variant)
    except (ImportError, AttributeError, RuntimeError) as exc:
        if variant != "llvm_ad_rgb":
            raise
        warnings.warn(f"llvm_ad_rgb failed ({exc}); using scalar_rgb", VariantWarning, stacklevel=2)
        mi.set_variant("scalar_rgb")
        variant = "scalar_rgb"
    else:
        if variant == "scalar_rgb" and not forced:
            warnings.warn(
                f"no libLLVM >= 16 found: Mitsuba falls back to scalar_rgb (2-4x slower); "
                f"install the Debian package {LLVM_PACKAGE}",
                VariantWarning,
                stacklevel=2,
            )
    _state["mi"] = mi
    _state["variant"] = variant
    return mi


def variant() -> str:
    """The variant in use (sets it up if needed)."""
    mitsuba()
    return _state["variant"]


def expected_versions() -> dict:
    """Versions and the variant that :func:`mitsuba` would choose, without importing Mitsuba.

    Used for cache keys, so that a cache hit costs no Mitsuba start-up.
    """
    from importlib import metadata

    if "variant" in _state:
        variant_ = _state["variant"]
    else:
        forced = os.environ.get("TEXVAL_VARIANT", "").strip()
        # looked up once a process for each setting of the variables it reads (a folder scan and two metadata reads)
        key = (forced, os.environ.get("DRJIT_LIBLLVM_PATH"))
        if _state.get("expected_key") != key:
            _state["expected_key"], _state["expected_variant"] = key, forced or ("llvm_ad_rgb" if find_llvm() else "scalar_rgb")
        variant_ = _state["expected_variant"]
    if "installed" not in _state:
        _state["installed"] = (metadata.version("mitsuba"), metadata.version("drjit"))
    return {"mitsuba": _state["installed"][0], "drjit": _state["installed"][1], "variant": variant_}


def versions() -> dict:
    """Versions of mitsuba and drjit and the variant, for results and cache keys.

    When nothing in this process has needed Mitsuba (a ``texval compare``
    whose reference came from the cache), these are :func:`expected_versions`:
    the installed packages' versions and the variant :func:`mitsuba` would
    choose, so that a result costs no Mitsuba start-up.
    """
    if "mi" not in _state:
        return expected_versions()
    mi = mitsuba()
    import drjit as dr

    return {"mitsuba": mi.__version__, "drjit": dr.__version__, "variant": _state["variant"]}
