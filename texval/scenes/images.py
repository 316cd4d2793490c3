"""Image files: every channel undecoded (:func:`read_image`), or a scene texture (:func:`read_texture`).

OpenImageIO reads first (alpha left unassociated), Pillow is the fallback.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from texval.scenes.model import Texture

__all__ = ["read_image", "read_image_pillow", "read_texture"]


def _read_image(path: Path) -> tuple[np.ndarray, bool]:
    """``(data float32 (H, W, C), stored_in_8_bits)``; row 0 is the top."""
    try:
        import OpenImageIO as oiio
    except ImportError:  # pragma: no cover - OpenImageIO is a dependency
        oiio = None
    problem = ""
    if oiio is not None:
        config = oiio.ImageSpec()
        config.attribute("oiio:UnassociatedAlpha", 1)  # no premultiplying of PNG colours by alpha
        inp = oiio.ImageInput.open(str(path), config)
        if inp is not None:
            try:
                spec = inp.spec()
                is8 = spec.format.basetype in (oiio.UINT8, oiio.INT8)
                data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
                if data is None:
                    problem = inp.geterror()
            finally:
                inp.close()
            if data is not None:
                data = np.asarray(data, dtype=np.float32)
                if data.ndim == 2:
                    data = data[:, :, None]
                return data, bool(is8)
        else:
            problem = oiio.geterror()  # also clears OpenImageIO's pending error
    try:
        return read_image_pillow(path)
    except Exception as e:
        raise ValueError(f"{problem}; {e}" if problem else str(e)) from e


def read_image_pillow(path: Path) -> tuple[np.ndarray, bool]:
    """:func:`read_image` through Pillow."""
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        mode = im.mode
        if mode == "P":
            im = im.convert("RGBA" if "transparency" in im.info else "RGB")
        elif mode == "1":
            im = im.convert("L")
        elif mode not in ("L", "LA", "RGB", "RGBA", "F") and not mode.startswith("I"):
            im = im.convert("RGBA")
        mode = im.mode
        arr = np.asarray(im)
    if mode in ("L", "LA", "RGB", "RGBA"):
        data, is8 = arr.astype(np.float32) / 255.0, True
    elif mode.startswith("I;16"):
        data, is8 = arr.astype(np.float32) / 65535.0, False
    elif mode == "I":
        data, is8 = arr.astype(np.float32) / float(2**31 - 1), False
    else:  # "F"
        data, is8 = arr.astype(np.float32), False
    if data.ndim == 2:
        data = data[:, :, None]
    return data, is8


def read_image(path) -> tuple[np.ndarray, bool]:
    """All channels of an image, undecoded: ``(data, stored_in_8_bits)``.

    ``data`` is float32 (H, W, C), row 0 the top, integer formats scaled to
    [0, 1] and no colour decoding (the glTF reader takes its data channels,
    metallic, roughness and alpha, from here). Raises ``OSError`` /
    ``ValueError`` when the file cannot be read.
    """
    return _read_image(Path(path))


def read_texture(path, kind: str) -> Texture:
    """Read an image as a :class:`Texture`.

    ``kind == "color"`` (albedo, radiance): an image stored in 8 bits is
    decoded from sRGB; float images (EXR, HDR) and 16-bit images are taken as
    linear. The result has 3 channels: a grey image is repeated into RGB and
    an alpha channel is not part of a colour (use ``opacity``).
    ``kind == "data"`` (opacity, specular): linear, channel 0 only (C = 1).
    Raises ``OSError``/``ValueError`` when the file cannot be read.
    """
    path = Path(path)
    data, is8 = _read_image(path)
    if data.ndim != 3 or data.shape[0] < 1 or data.shape[1] < 1 or data.shape[2] < 1:
        raise ValueError(f"unexpected image shape {data.shape}")
    if kind == "data":
        out = data[:, :, :1]
    elif kind == "color":
        if data.shape[2] < 3:
            rgb = np.repeat(data[:, :, :1], 3, axis=2)
        else:
            rgb = data[:, :, :3]
        if is8:
            import colour

            rgb = colour.cctf_decoding(rgb.astype(np.float64), function="sRGB")
        out = rgb
    else:
        raise ValueError(f"unknown texture kind {kind!r}")
    return Texture(path=path, data=np.ascontiguousarray(out, dtype=np.float32), kind=kind)
