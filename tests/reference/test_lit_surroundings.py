"""The lit-surroundings reference (texval.reference.lit_surroundings) against Mitsuba's own integrators.

Two second methods, each exact where it is used:

* in a scene of delta lights and non-emissive surfaces, Mitsuba's ``path``
  integrator with ``max_depth`` 3 minus ``max_depth`` 2 is the one-bounce
  light of the surfaces the lights light, which is what the estimator
  computes there (nothing emits, so nothing else is in either);
* in a scene without lights (glossy_room), the estimator is its emission
  part alone, which is Mitsuba's ``direct`` integrator (the radiance
  reference image-based lighting uses there).

Planted bugs that made the first test fail: the shadow ray of the lit
surfaces left out (``transmittance`` replaced by 1); the BSDF at the lit
surface evaluated toward the camera instead of toward the receiver
(``si2.wi`` replaced by the first hit's).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import tolerances as tol

LIT = """format = 1
name = "lit_box"
[camera]
position = [0.0, 1.6, 3.2]
look_at = [0.0, 0.7, 0.0]
fov_y = 50.0
resolution = [48, 48]
[[lights]]
type = "point"
position = [1.2, 2.6, 1.0]
intensity = [14.0, 12.0, 10.0]
[materials.floor]
type = "diffuse"
albedo = [0.7, 0.6, 0.5]
[materials.wall]
type = "diffuse"
albedo = [0.3, 0.5, 0.8]
[materials.ball]
type = "glossy"
albedo = [0.5, 0.5, 0.5]
specular = 1.0
roughness = 0.25
[materials.rough]
type = "glossy"
albedo = [0.6, 0.3, 0.2]
specular = 0.4
roughness = 0.5
[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "floor"
[[objects]]
shape = "plane"
size = [6.0, 3.0]
translate = [0.0, 1.5, -1.5]
rotate = [90.0, 0.0, 0.0]
material = "wall"
[[objects]]
shape = "sphere"
radius = 0.45
subdivisions = 4
translate = [-0.35, 0.6, 0.0]
material = "ball"
[[objects]]
shape = "box"
size = [0.5, 0.9, 0.5]
translate = [0.55, 0.45, -0.3]
material = "rough"
"""


@pytest.fixture(scope="module")
def mi():
    from texval.reference.variants import mitsuba, variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("needs the llvm_ad_rgb variant (libllvm19)")
    return mitsuba()


def _path(mi, scene, depth, spp, passes, seed0):
    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.passes import mitsuba_passes

    def d(s):
        out = to_mitsuba_dict(mi, scene, scene.camera.position, spp=s, integrator={"type": "path", "max_depth": depth})
        out["sensor"]["sampler"] = {"type": "independent", "sample_count": int(s)}
        return out

    return mitsuba_passes(d, spp, passes, seed0)


def _agree(mean, var, other, other_var, dof):
    """(share of significantly different pixels, z of the image means' difference)."""
    from texval.compare.noise import significant_share

    share = significant_share(other, other_var + var, mean, dof=dof)
    diff = float(np.mean(mean) - np.mean(other))
    se = float(np.sqrt(np.sum(var + other_var))) / mean.size
    return share, abs(diff) / se


def test_lit_part_equals_path_depth_3_minus_depth_2(mi, tmp_path):
    """Delta light, non-emissive surfaces: the estimator equals path(3) - path(2), pixel by pixel (Sidak z-test)
    and in the image's mean (z below the tolerance), on a view where the box shadows the floor the ball sees."""
    from texval.reference.lit_surroundings import render_lit_surroundings
    from texval.scenes import load_scene

    p = tmp_path / "lit_box.toml"
    p.write_text(LIT)
    sc = load_scene(p)
    ref = render_lit_surroundings(sc, spp_per_pass=32, passes=8, seed0=0)
    m3, v3, _ = _path(mi, sc, 3, 32, 8, 100)
    m2, v2, _ = _path(mi, sc, 2, 32, 8, 200)
    assert ref.integrator == "texval_lit_surroundings" and ref.spp == 256
    share, z = _agree(np.asarray(ref.mean, np.float64), np.asarray(ref.var_of_mean, np.float64), m3 - m2, v3 + v2, dof=7)
    assert share <= tol.AREA_SIGNIFICANT_MAX, share
    assert z < tol.LIT_SURROUNDINGS_MEAN_Z, z
    assert np.mean(ref.mean) > 0.02  # the lit part is there (not a black image agreeing with noise)


def test_emission_part_equals_direct_without_lights(mi):
    """glossy_room (emissive walls, no light): the estimator is Mitsuba's ``direct`` integrator."""
    from texval.reference.lit_surroundings import render_lit_surroundings
    from texval.reference.radiance import render_radiance
    from texval.scenes import load_scene

    sc = load_scene("glossy_room")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(48, 48)))
    ours = render_lit_surroundings(sc, spp_per_pass=16, passes=8, seed0=0)
    direct = render_radiance(sc, spp_per_pass=16, passes=8, seed0=50)
    assert direct.integrator == "direct"
    share, z = _agree(np.asarray(ours.mean, np.float64), np.asarray(ours.var_of_mean, np.float64),
                      np.asarray(direct.mean, np.float64), np.asarray(direct.var_of_mean, np.float64), dof=7)
    assert share <= tol.AREA_SIGNIFICANT_MAX, share
    assert z < tol.LIT_SURROUNDINGS_MEAN_Z, z


def test_area_lights_and_opacity_maps_are_refused(mi):
    from texval.reference.lit_surroundings import LitSurroundings
    from texval.scenes import load_scene

    for name in ("area_cube", "fence"):
        with pytest.raises(ValueError, match=name):
            LitSurroundings(mi, load_scene(name))
