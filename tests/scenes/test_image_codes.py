"""Integer texture codes at both ends of their scale, as the scene loader reads them (``read_image``).

An 8-bit code q is q / 255 and a 16-bit code q / 65535: the largest code is
exactly 1, code 1 is one step above 0. Mid-scale cannot tell these from the
wrong scales (q / 256, q / 65536, a 16-bit code shifted to 8 bits), the ends
can. Files are written with OpenImageIO, the expectation is computed in
float64 here.
"""

from __future__ import annotations

import numpy as np
import pytest

CODES = {8: np.array([0, 1, 2, 127, 128, 254, 255]), 16: np.array([0, 1, 2, 255, 256, 32767, 32768, 65534, 65535])}


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_integer_png_codes_are_q_over_the_largest_code(tmp_path, bits, channels):
    import OpenImageIO as oiio

    from texval.scenes.loader import read_image

    q = CODES[bits]
    top = 2**bits - 1
    img = np.ascontiguousarray(np.repeat(np.tile(q, (3, 1))[..., None], channels, axis=2).astype(np.uint8 if bits == 8 else np.uint16))
    path = tmp_path / f"codes{bits}_{channels}.png"
    out = oiio.ImageOutput.create(str(path))
    spec = oiio.ImageSpec(len(q), 3, channels, oiio.UINT8 if bits == 8 else oiio.UINT16)
    spec.attribute("oiio:UnassociatedAlpha", 1)  # store the codes as given (no division by alpha)
    assert out.open(str(path), spec)
    assert out.write_image(img)
    out.close()
    data, is8 = read_image(path)
    assert is8 == (bits == 8) and data.shape == (3, len(q), channels) and data.dtype == np.float32
    for ch in range(channels):
        v = data[1, :, ch]
        assert v[-1] == 1.0 and v[0] == 0.0, (bits, ch, v)
        np.testing.assert_allclose(v, q / top, rtol=2**-23, atol=0)
        assert v[1] == pytest.approx(1 / top, rel=2**-23)
