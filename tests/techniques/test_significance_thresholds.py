"""The z-tests of the radiance techniques and of the area lights at their exact thresholds.

A difference just below the threshold that the stated test implies (Student's
t with the stated degrees of freedom at the Šidák level, computed here with
scipy from the documented rule) flags no pixel, one just above flags every
pixel. A few per cent on either side tells apart one degree of freedom more or
less, the normal distribution instead of Student's, another alpha, a variance
taken for a standard error, and a missing or doubled variance floor.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

#: Either side of the threshold, relative. The nearest wrong rules: one degree of freedom more at 4 passes moves
#: the radiance threshold by a factor 2.08 (at 32 passes only by 1.006, so 4 passes is the case that tells),
#: and at 16 batches the area threshold by 1.026 (so 0.5 % there).
MARGIN = {"radiance": 0.02, "area": 0.005}


@pytest.mark.parametrize("passes", [4, 32])
def test_radiance_significance_threshold(passes):
    """significant_pixels: Student's t, passes - 1 dof, per channel at 1 - (1 - ALPHA)^(1 / (3 N))."""
    from texval.compare.noise import DEFAULT_EPS
    from texval.techniques.radiance import ALPHA, significant_pixels

    h, w = 20, 30
    n = h * w
    var = np.full((h, w, 3), 1e-4)
    mean = np.full((h, w, 3), 0.5)
    ref = SimpleNamespace(mean=mean, var_of_mean=var, passes=passes, spp=passes * 4)
    level = 1 - (1 - ALPHA) ** (1 / (3 * n))
    thr = stats.t.isf(level / 2, passes - 1) * np.sqrt(1e-4 + DEFAULT_EPS)
    mask = np.ones((h, w), bool)
    # alternate the sign: the test is two-sided; one channel off is enough to flag a pixel
    sign = np.where((np.arange(n).reshape(h, w) % 2) == 0, 1.0, -1.0)
    for factor, flagged in ((1 - MARGIN["radiance"], 0.0), (1 + MARGIN["radiance"], 1.0)):
        test = mean.copy()
        test[..., 1] += sign * factor * thr
        sig = significant_pixels(ref, test.astype(np.float32), mask)
        assert sig[mask].mean() == flagged, (passes, factor, sig[mask].mean())


@pytest.mark.parametrize("batches,samples", [(16, 256), (4, 8)])
def test_area_significance_threshold(batches, samples):
    """area_metrics' significant_share: t with batches - 1 dof at the Šidák level over the receivers, the
    variance floored by (1 / samples)^2 (module docstring)."""
    from texval.techniques.area_shadow.metrics import significant_share

    h, w = 20, 30
    rng = np.random.default_rng(5)
    v_ref = rng.uniform(0.2, 0.8, (h, w))
    se = rng.uniform(0.005, 0.02, (h, w))
    se[0, :] = 0.0  # every sample agreed: the floor alone decides
    mask = np.ones((h, w), bool)
    mask[-1, :5] = False  # not receivers: neither tested nor counted
    n = int(mask.sum())
    level = 1 - (1 - 0.01) ** (1 / n)
    thr = stats.t.isf(level / 2, batches - 1) * np.sqrt(se**2 + 1.0 / samples**2)
    sign = np.where(rng.uniform(size=(h, w)) < 0.5, 1.0, -1.0)
    for factor, flagged in ((1 - MARGIN["area"], 0.0), (1 + MARGIN["area"], 1.0)):
        v = v_ref + sign * factor * thr
        v[~mask] = 5.0  # off the receivers a wild value changes nothing
        share = significant_share(v_ref, se, batches, v, mask, alpha=0.01, samples=samples)
        assert share == flagged, (batches, samples, factor, share)
