"""``texval export``: the view another engine must render.

The matrices of ``view.json`` are checked against an independent expectation:
the reference's primary hits (Mitsuba's own rays through the pixel centres)
must project onto the pixel centres, for several library cameras.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.tolerances import EXPORT_PIXEL_CENTRE_TOL_PX, GLTF_POSITION_TOL_M


def _project(view, p):
    """Pixel coordinates (x right, y down, in pixels) of world points ``p`` (N, 3) under ``view``."""
    V = np.array(view["view_matrix"], np.float64)
    P = np.array(view["projection_matrix"], np.float64)
    h = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ (P @ V).T
    ndc = h[:, :3] / h[:, 3:4]
    w, hgt = view["resolution"]
    return (ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * hgt, ndc[:, 2]


@pytest.mark.parametrize("name", ["spot_cube", "grazing", "point_ring"])
def test_view_matrices_put_reference_hits_on_pixel_centres(name, scene, reference):
    from texval.scenes.export import view_description

    sc, ref = scene(name), reference(name)
    view = view_description(sc)
    assert view["resolution"] == [sc.camera.width, sc.camera.height]
    valid = ref.object_id >= 0
    assert valid.mean() > 0.3
    jj, ii = np.nonzero(valid)
    x, y, z = _project(view, ref.position[valid])
    err = np.hypot(x - (ii + 0.5), y - (jj + 0.5))
    print(f"{name}: largest distance from the pixel centre {err.max():.2e} px")
    assert err.max() < EXPORT_PIXEL_CENTRE_TOL_PX
    assert np.all((z > -1) & (z < 1))  # inside the clip range
    # row-major and world space: a world point in front of the camera has eye z < 0
    V = np.array(view["view_matrix"])
    eye = V @ np.append(sc.camera.look_at, 1.0)
    assert eye[2] < 0 and abs(eye[0]) < 1e-9 and abs(eye[1]) < 1e-9


def test_export_writes_glb_view_and_readme(tmp_path, scene):
    from texval.scenes import load_scene
    from texval.scenes.export import export_scene

    sc = scene("three_lights")
    files = export_scene(sc, tmp_path / "x")
    assert [f.name for f in files] == ["scene.glb", "view.json", "README.txt"]
    view = json.loads((tmp_path / "x" / "view.json").read_text())
    assert [l["type"] for l in view["lights"]] == [lt.type for lt in sc.lights]
    for d, lt in zip(view["lights"], sc.lights):
        if lt.type == "directional":
            np.testing.assert_allclose(d["direction"], lt.direction)
            np.testing.assert_allclose(d["irradiance"], lt.irradiance)
        else:
            np.testing.assert_allclose(d["position"], lt.position)
            np.testing.assert_allclose(d["intensity"], lt.intensity)
        if lt.type == "spot":
            assert d["cutoff_deg"] == lt.cutoff
    back = load_scene(str(tmp_path / "x" / "scene.glb"))
    assert back.camera.resolution == sc.camera.resolution
    for a, b in zip(sc.objects, back.objects):
        assert np.abs(a.mesh.vertices - b.mesh.vertices).max() <= GLTF_POSITION_TOL_M
    text = (tmp_path / "x" / "README.txt").read_text()
    assert f"{sc.camera.width} x {sc.camera.height}" in text and "--visibility 2=V2.exr" in text
