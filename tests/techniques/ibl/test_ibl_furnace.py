"""The furnace: a glossy sphere inside uniformly emitting walls of radiance 1, split sum against Mitsuba.

With a uniform environment the prefiltered cube is 1 everywhere, so the
split sum is the DFG table itself; the reference is Mitsuba's own GGX
(``roughconductor``) integrated by its ``direct`` integrator. They agree
within the reference's noise in every N.V bin at every roughness, and a DFG
table off by 1 % is caught.
"""

import numpy as np
import pytest

from texval.scenes import load_scene_file


def furnace(tmp_path, alpha: float, res: int = 40):
    walls = []
    for t, r in (("[0.0, -2.0, 0.0]", "[0.0, 0.0, 0.0]"), ("[0.0, 2.0, 0.0]", "[180.0, 0.0, 0.0]"),
                 ("[-2.0, 0.0, 0.0]", "[0.0, 0.0, -90.0]"), ("[2.0, 0.0, 0.0]", "[0.0, 0.0, 90.0]"),
                 ("[0.0, 0.0, -2.0]", "[90.0, 0.0, 0.0]"), ("[0.0, 0.0, 2.0]", "[-90.0, 0.0, 0.0]")):
        walls.append(f'[[objects]]\nshape = "plane"\nsize = [4.0, 4.0]\ntranslate = {t}\nrotate = {r}\nmaterial = "wall"\n')
    text = f'''format = 1
name = "furnace"
[camera]
position = [0.0, 0.0, 1.9]
look_at = [0.0, 0.0, 0.0]
fov_y = 40.0
resolution = [{res}, {res}]
[materials.wall]
type = "emissive"
radiance = [1.0, 1.0, 1.0]
[materials.ball]
type = "glossy"
albedo = [0.0, 0.0, 0.0]
specular = 1.0
roughness = {alpha}
{"".join(walls)}
[[objects]]
shape = "sphere"
radius = 0.6
subdivisions = 6
material = "ball"
'''
    p = tmp_path / f"furnace_{alpha}.toml"
    p.write_text(text)
    return load_scene_file(p)


def furnace_check(scene, dfg_scale: float = 1.0):
    """Per N.V bin: (mean split - reference, standard error of the bin's reference mean, pixels)."""
    from texval.rasterized.gl import gl_context
    from texval.rasterized.reflections import ReflectionRenderer
    from texval.reference.radiance import render_radiance
    from texval.reference.render import render_reference
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.ibl.evaluate import capture_faces, receiver_images
    from texval.techniques.ibl.lobe import dfg_table
    from texval.techniques.radiance import region
    from texval.techniques.reflection_map.config import ReflectionConfig

    k = len(scene.objects) - 1
    icfg, rcfg = IblConfig(samples=16), ReflectionConfig(cube_resolution=16)  # a uniform capture: any size is exact
    with gl_context() as ctx:
        r = ReflectionRenderer(ctx)
        try:
            gpos, gnrm, gid, _ = r.shadows.gbuffer(scene)
            faces, capture, _ = capture_faces(r, scene, k, rcfg)
            imgs = receiver_images(scene, k, faces, (gpos, gnrm, gid), icfg, rcfg, capture, dfg=dfg_table() * dfg_scale)
        finally:
            r.release()
    ref = render_radiance(scene, spp_per_pass=32, passes=32)
    ids = render_reference(scene, shaded=False).object_id
    mask = region(ids, gid, [k])
    rows = []
    for lo, hi in ((0.0, 0.3), (0.3, 0.6), (0.6, 0.85), (0.85, 1.01)):
        b = mask & (imgs.nv >= lo) & (imgs.nv < hi)
        if b.sum() < 10:
            continue
        d = float(np.mean(imgs.split[b] - ref.mean[b]))
        se = float(np.sqrt(np.sum(ref.var_of_mean[b]) / 3.0) / b.sum())
        rows.append((lo, d, se, int(b.sum()), float(np.mean(ref.mean[b]))))
    return rows, faces


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.02, 0.1, 0.3, 0.6, 1.0])
def test_furnace_split_sum_equals_reference(tmp_path, alpha):
    scene = furnace(tmp_path, alpha)
    rows, faces = furnace_check(scene)
    assert np.allclose(faces, 1.0)  # the capture sees the uniform walls only
    assert len(rows) >= 3
    for lo, d, se, n, mean in rows:
        # within the noise (5 standard errors of the bin mean) plus the table's interpolation (1e-3 relative)
        assert abs(d) <= 5 * se + 1e-3 * mean, (alpha, lo, d, se, n)
    bad, _ = furnace_check(scene, dfg_scale=1.01)
    assert any(abs(d) > 5 * se + 1e-3 * mean for _, d, se, _, mean in bad), bad
