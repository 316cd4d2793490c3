"""Images, one of each: sRGB encoding, the exposure rule, previews, overlays, PNG and EXR, heat maps with colour bars.

EXR files hold linear float32 values (through OpenImageIO). Their headers
carry the scene name, the technique settings and the versions as string
attributes (``texval:scene``, ``texval:settings``, ``texval:versions``, JSON
text: OpenImageIO would store Python floats as float32, so exact parameters
travel as strings). PNG previews are encoded with the sRGB curve
(:func:`texval.conventions.encode_srgb`, the IEC 61966-2-1 formula in numpy:
importing colour-science for it cost about 2.8 s of start-up, because it
imports its plotting module and matplotlib). Every file is written atomically
(:mod:`texval.kit.io`).

Heat maps use matplotlib's ``magma`` and their colour bars matplotlib's Agg
canvas, both imported only when a heat map is drawn.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from texval.conventions import encode_srgb  # noqa: F401 (the one sRGB encoder, re-exported)
from texval.kit.io import atomic_write, atomic_writer, json_text, write_failure

#: Overlay colours (linear RGB before encoding): acne red, leaks blue.
ACNE_RGB = (1.0, 0.0, 0.0)
LEAK_RGB = (0.0, 0.25, 1.0)
#: Unit label of radiance error maps.
RADIANCE_ERROR_LABEL = "mean |error| of linear RGB, W/(m² sr)"
#: Heat maps show the pixels that are not scored in this grey (linear 0-1).
NOT_SCORED_GREY = 0.63
#: The exposure rule's percentile: a preview maps this percentile of the image to 1.
EXPOSURE_PERCENTILE = 99


def exposure(linear, *, float64: bool = False) -> float:
    """The exposure rule: the factor that maps the image's 99th percentile to 1 (1 when that percentile is 0).

    The factor is computed in the image's dtype, or in float64 with
    ``float64`` (the radiance techniques' previews always did; for a float32
    image the two differ in the last bit, which moves a few preview pixels
    by one level, so each caller keeps what it had).
    """
    p = np.percentile(np.nan_to_num(linear), EXPOSURE_PERCENTILE)
    if float64:
        p = float(p)
    return 1.0 / p if p > 0 else 1.0


def preview(linear: np.ndarray, *, exposure: float | None = None) -> np.ndarray:
    """8-bit sRGB preview of a linear image; ``exposure`` scales it first (default: :func:`exposure`)."""
    x = np.nan_to_num(np.asarray(linear, np.float64))
    if exposure is None:
        p = np.percentile(x, EXPOSURE_PERCENTILE) if x.size else 1.0
        exposure = 1.0 / p if p > 0 else 1.0
    return encode_srgb(x * exposure)


def overlay(base_linear: np.ndarray, acne: np.ndarray, leak: np.ndarray, *, exposure: float | None = None) -> np.ndarray:
    """8-bit overlay: the image in grey with acne pixels red and leaks blue.

    Parameters
    ----------
    base_linear : ndarray, shape (H, W, 3) or (H, W)
    acne, leak : ndarray, shape (H, W), bool
    """
    x = np.nan_to_num(np.asarray(base_linear, np.float64))
    if x.ndim == 3:
        x = x @ np.array([0.2126, 0.7152, 0.0722])
    grey = preview(x, exposure=exposure).astype(np.float64) * 0.6
    out = np.repeat(grey[..., None], 3, axis=2)
    for m, rgb in ((acne, ACNE_RGB), (leak, LEAK_RGB)):
        out[m] = np.array(rgb) * 255.0
    return out.astype(np.uint8)


def png_bytes(rgb8: np.ndarray, *, width: int | None = None, max_side: int | None = None, resample: str = "lanczos") -> bytes:
    """PNG encoding of an 8-bit image (H, W) or (H, W, 3); resized to ``width`` (aspect kept) or to fit ``max_side``."""
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(rgb8))
    filt = Image.LANCZOS if resample == "lanczos" else Image.NEAREST
    if width and im.size[0] != width:
        im = im.resize((width, max(1, round(im.size[1] * width / im.size[0]))), filt)
    if max_side and max(im.size) > max_side:
        s = max_side / max(im.size)
        im = im.resize((max(1, round(im.size[0] * s)), max(1, round(im.size[1] * s))), filt)
    buf = io.BytesIO()
    im.save(buf, format="PNG")
    return buf.getvalue()


def write_png(path, rgb8: np.ndarray) -> Path:
    """Write an 8-bit image (H, W) or (H, W, 3) as PNG, atomically."""
    from PIL import Image

    def write(tmp):
        Image.fromarray(np.ascontiguousarray(rgb8)).save(tmp, format="PNG")

    return atomic_writer(Path(path), write)


def write_exr(path, image: np.ndarray, attributes: dict | None = None, *, timestamp: bool = True) -> Path:
    """Write a linear float32 image (H, W) or (H, W, C) as EXR, atomically.

    A failed write raises :class:`~texval.errors.OutputError` naming ``path``
    and the system's cause (:func:`texval.kit.io.write_failure`: OpenImageIO
    itself says nothing on a full disk).

    Parameters
    ----------
    path : path-like
    image : ndarray, shape (H, W) or (H, W, C)
    attributes : dict, optional
        Header attributes ``texval:KEY``; values that are not strings are stored as JSON.
    timestamp : bool
        False: no ``DateTime`` attribute (OpenImageIO writes the time of writing otherwise), so the same image
        and attributes give the same bytes (a sweep unit's files are compared by their digests).
    """
    import OpenImageIO as oiio

    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    h, w, c = img.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    if c == 1:
        spec.channelnames = ("Y",)
    elif c == 3:
        spec.channelnames = ("R", "G", "B")
    spec.attribute("compression", "zip")
    if not timestamp:
        spec.attribute("DateTime", "")  # an empty DateTime: OpenImageIO writes none
    for k, v in (attributes or {}).items():
        spec.attribute(f"texval:{k}", v if isinstance(v, str) else json_text(v, where=f"{Path(path).name} header texval:{k}",
                                                                             sort_keys=True))

    def failed(tmp, what, out=None):
        # OpenImageIO's message is empty when the file system refuses a write (a full disk): ask the file system
        message = " ".join(f"{out.geterror() if out is not None else ''} {oiio.geterror()}".split())
        cause = write_failure(tmp, img.nbytes + (1 << 16))
        if cause is not None:
            raise OSError(cause.errno, cause.strerror or str(cause))
        raise OSError(f"OpenImageIO could not {what}" + (f" ({message})" if message else " and gave no reason"))

    def write(tmp):
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            failed(tmp, "create an EXR writer")
        if not out.open(str(tmp), spec):
            failed(tmp, "open the file", out)
        ok = out.write_image(np.ascontiguousarray(img))
        ok = bool(out.close()) and ok
        if not ok:
            failed(tmp, "write the image", out)

    # OpenImageIO picks the format from the suffix: the temporary name keeps ".exr"
    return atomic_writer(Path(path), write)


def exr_bytes(image: np.ndarray, attributes: dict | None = None) -> bytes:
    """The bytes of :func:`write_exr`'s file of ``image``, with no time in its header: the same image gives the same
    bytes (a sweep unit hands its files to the sweep as bytes, recorded by their digests)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="texval-exr-") as d:
        return write_exr(Path(d) / "image.exr", image, attributes, timestamp=False).read_bytes()


def write_flip_map(path, flip, mask, attributes: dict, what: str) -> Path:
    """The FLIP map a metric averaged, as a one-channel EXR (:func:`write_exr`): FLIP's value (0 to 1) on ``mask``,
    NaN elsewhere, so that the mean of its finite pixels is the metric (to float32 rounding).

    The header's ``texval:image`` is ``what`` (which metric) and ``texval:unit`` FLIP's unit.
    """
    f = np.where(np.asarray(mask, bool), np.asarray(flip, np.float64), np.nan)
    return write_exr(path, f, {**attributes, "image": f"{what}; NaN: pixels the metric does not average",
                               "unit": "FLIP, 0 (indistinguishable) to 1"})


def read_exr(path) -> tuple[np.ndarray, dict]:
    """Read an EXR written by :func:`write_exr`: (image (H, W, C) float32, texval attributes)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"cannot read {path}: {oiio.geterror()}")
    spec = inp.spec()
    img = inp.read_image(format=oiio.FLOAT)
    attrs = {a.name[len("texval:"):]: a.value for a in spec.extra_attribs if a.name.startswith("texval:")}
    inp.close()
    return np.asarray(img, np.float32), attrs


def error_scale(err: np.ndarray) -> float:
    """Top of a heat map's colour scale: the 99th percentile of the finite values (1 when there is none or it is 0)."""
    e = np.asarray(err, np.float64)
    finite = np.isfinite(e)
    vmax = float(np.percentile(e[finite], 99)) if finite.any() else 1.0
    return vmax if vmax > 0 else 1.0


def heat_rgb8(err: np.ndarray, vmax: float | None = None) -> np.ndarray:
    """An 8-bit heat map (magma) of a float image; NaN (pixels not scored) is grey, a colour magma does not use."""
    from matplotlib import colormaps

    e = np.asarray(err, np.float64)
    finite = np.isfinite(e)
    vmax = error_scale(e) if vmax is None else vmax
    vmax = vmax if vmax > 0 else 1.0
    rgb = colormaps["magma"](np.clip(np.nan_to_num(e) / vmax, 0, 1))[..., :3]
    rgb[~finite] = NOT_SCORED_GREY
    return (rgb * 255).astype(np.uint8)


def error_heat(ref_img, test_img, mask, vmax=None):
    """Heat map (RGB8) of the mean absolute error over the channels in ``mask`` (grey outside), and its scale.

    ``vmax`` None: the 99th percentile of the errors (1 when it is 0 or there are none).
    """
    err = np.where(mask, np.abs(np.nan_to_num(test_img) - ref_img).mean(axis=-1), np.nan)
    if vmax is None:
        fin = err[np.isfinite(err)]
        vmax = float(np.percentile(fin, 99)) if fin.size else 1.0
        vmax = vmax if vmax > 0 else 1.0
    return heat_rgb8(err, vmax=vmax), vmax


def colorbar_rgb8(width: int, vmax: float, label: str, *, vmin: float = 0.0, cmap: str = "magma",
                  height: int = 66) -> np.ndarray:
    """A horizontal colour bar with ticks and a unit label, as an 8-bit RGB strip (height, width, 3).

    Stacked under a heat map (:func:`with_colorbar`) it keeps the map's pixels
    untouched and tells a reader what its colours mean.
    """
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colorbar import ColorbarBase
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    margin = min(0.15, 40.0 / width)  # room for the end labels
    cax = fig.add_axes([margin, 0.62, 1 - 2 * margin, 0.26])
    bar = ColorbarBase(cax, cmap=colormaps[cmap], norm=Normalize(vmin=vmin, vmax=vmax), orientation="horizontal")
    if width >= 200:
        bar.set_ticks([vmin, (vmin + vmax) / 2, vmax])
        bar.set_ticklabels([f"{vmin:.3g}", f"{(vmin + vmax) / 2:.3g}", f"≥ {vmax:.3g}"])
    else:
        bar.set_ticks([vmin, vmax])
        bar.set_ticklabels([f"{vmin:.3g}", f"≥ {vmax:.3g}"])
    cax.tick_params(labelsize=8, length=2, pad=1)
    # about 6.5 px per character at 9 pt: smaller type where the bar is narrow
    fig.text(0.5, 0.04, label, ha="center", va="bottom", fontsize=max(5.0, min(9.0, 9.0 * width / (6.8 * len(label)))))
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3]
    return np.ascontiguousarray(rgb[:height, :width])


def with_colorbar(rgb8: np.ndarray, vmax: float, label: str, *, columns: tuple[int, int] | None = None,
                  vmin: float = 0.0, cmap: str = "magma") -> np.ndarray:
    """``rgb8`` (H, W, 3) with a colour bar strip below it, under ``columns`` (x0, x1) or the full width."""
    h, w = rgb8.shape[:2]
    x0, x1 = columns or (0, w)
    bar = colorbar_rgb8(x1 - x0, vmax, label, vmin=vmin, cmap=cmap)
    strip = np.full((bar.shape[0], w, 3), 255, np.uint8)
    strip[:, x0:x1] = bar
    return np.concatenate([rgb8, strip], axis=0)


def triptych_png(ref_img, test_img, mask, *, vmax=None, width: int = 768, float64: bool = False) -> bytes:
    """Reference | raster | heat map of |error| in ``mask`` (one exposure, :func:`exposure` of the reference),
    resized to ``width`` with the colour bar under the heat map: the sweep reports' unit image."""
    from PIL import Image

    ex = exposure(ref_img, float64=float64)
    heat, vmax = error_heat(ref_img, test_img, mask, vmax=vmax)
    im = Image.fromarray(np.concatenate([preview(ref_img, exposure=ex), preview(np.nan_to_num(test_img), exposure=ex), heat], axis=1))
    im = im.resize((width, max(1, round(im.size[1] * width / im.size[0]))), Image.LANCZOS)
    third = width // 3
    return png_bytes(with_colorbar(np.asarray(im), vmax, RADIANCE_ERROR_LABEL, columns=(2 * third, width)))


def write_text(path, text: str) -> Path:
    """A text file, atomically (for pages and notes)."""
    return atomic_write(path, text)


#: How ``texval score`` reads a 16-bit PNG: the stored integer q in 0..65535 is the linear value q / 65535 (no
#: sRGB or gamma curve is undone: the file holds the numbers themselves, not a picture of them).
PNG16_ENCODING = "linear: value = q / 65535 for the stored 16-bit integer q (no sRGB or gamma curve)"


def file_digests(path) -> dict:
    """``{"sha256": ..., "blake2b": ..., "bytes": n}`` of a file (the records of ``texval score``'s inputs)."""
    import hashlib

    sha, b2 = hashlib.sha256(), hashlib.blake2b()
    n = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            sha.update(block)
            b2.update(block)
            n += len(block)
    return {"sha256": sha.hexdigest(), "blake2b": b2.hexdigest(), "bytes": n}


def read_input_image(path, where: str, *, size: tuple[int, int], kind: str) -> np.ndarray:
    """An image rendered elsewhere, for ``texval score``, checked: float32 (H, W) for ``kind`` "scalar", (H, W, 3) for "rgb".

    Accepted files: OpenEXR (half or float channels, values as stored) and 16-bit PNG (:data:`PNG16_ENCODING`).
    A "scalar" image has one channel, or three or four whose first three are equal at every pixel (RGB(A) grey; the
    fourth, alpha, is ignored); an "rgb" image has three or four (alpha ignored).

    Parameters
    ----------
    path : path-like
    where : str
        How the error messages name the input (``option --visibility: 0=V0.exr``).
    size : (width, height)
        The view's resolution; another size is refused.
    kind : "scalar" or "rgb"

    Raises
    ------
    TexvalError
        One line naming ``where``: a missing or unreadable file, another format, an 8-bit PNG, another size or
        channel count, unequal channels of a grey image.
    """
    import OpenImageIO as oiio

    from texval.errors import TexvalError

    p = Path(path)
    if not p.is_file():
        raise TexvalError(f"{where}: no such file: {p}")
    suffix = p.suffix.lower()
    if suffix not in (".exr", ".png"):
        raise TexvalError(f"{where}: {p.name} is neither an OpenEXR (.exr) nor a 16-bit PNG (.png) file")
    inp = oiio.ImageInput.open(str(p))
    if inp is None:
        raise TexvalError(f"{where}: cannot read {p}: {' '.join(oiio.geterror().split())}")
    try:
        spec = inp.spec()
        fmt = str(spec.format)
        if suffix == ".png" and fmt != "uint16":
            raise TexvalError(f"{where}: {p.name} is a {fmt} PNG; texval score reads 16-bit PNGs ({PNG16_ENCODING}) "
                              "or float EXRs")
        if suffix == ".exr" and fmt not in ("half", "float"):
            raise TexvalError(f"{where}: {p.name} holds {fmt} channels; texval score reads half or float EXR channels")
        w, h, c = spec.width, spec.height, spec.nchannels
        if (w, h) != tuple(size):
            raise TexvalError(f"{where}: {p.name} is {w} x {h} pixels, but the view is {size[0]} x {size[1]}")
        allowed = (1, 3, 4) if kind == "scalar" else (3, 4)
        if c not in allowed:
            what = "one channel (or RGB/RGBA with equal R, G and B)" if kind == "scalar" else "RGB or RGBA channels"
            raise TexvalError(f"{where}: {p.name} has {c} channel(s) ({', '.join(spec.channelnames)}); it must have {what}")
        img = inp.read_image(format=oiio.FLOAT)
        if img is None:
            raise TexvalError(f"{where}: cannot read {p}: {' '.join(oiio.geterror().split())}")
    finally:
        inp.close()
    img = np.asarray(img, np.float32).reshape(h, w, c)
    if kind == "rgb":
        return np.ascontiguousarray(img[..., :3])
    if c >= 3:
        rgb = img[..., :3]
        differ = ~((rgb[..., 0] == rgb[..., 1]) & (rgb[..., 1] == rgb[..., 2])
                   | (np.isnan(rgb[..., 0]) & np.isnan(rgb[..., 1]) & np.isnan(rgb[..., 2])))
        if differ.any():
            j, i = np.argwhere(differ)[0]
            raise TexvalError(f"{where}: {p.name} has {c} channels whose R, G and B differ at {int(differ.sum())} pixel(s) "
                              f"(first at column {i}, row {j}); a visibility image has one value per pixel")
    return np.ascontiguousarray(img[..., 0])
