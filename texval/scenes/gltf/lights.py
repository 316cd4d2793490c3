"""glTF lights (``KHR_lights_punctual``) and the camera, and the command-line forms that pick a view."""

from __future__ import annotations

import math

import numpy as np

from texval.conventions import SPOT_BEAM_FRACTION, photometric_to_radiometric
from texval.errors import OptionError
from texval.scenes.geometry import fit_near_far
from texval.scenes.gltf.container import GltfDocument, count_of
from texval.scenes.model import Camera, DirectionalLight, PointLight, SpotLight
from texval.scenes.validate import is_int

__all__ = [
    "LightCameraReader",
    "parse_camera",
    "parse_view_resolution",
    "DEFAULT_VIEW_HEIGHT",
    "MAX_RESOLUTION",
    "SPOT_EQUAL_CONE_RTOL",
]

#: View height in pixels when neither the file nor the caller gives a resolution.
DEFAULT_VIEW_HEIGHT = 512
MAX_RESOLUTION = 8192
#: innerConeAngle within this fraction of outerConeAngle (float32 rounding of
#: either angle, 2^-23 relative, with room) counts as equal: a hard cone.
SPOT_EQUAL_CONE_RTOL = 1e-6
#: The keys of a KHR_lights_punctual light; any other is ignored with a warning.
_LIGHT_KEYS = ("name", "type", "color", "intensity", "range", "spot", "extensions", "extras")



def parse_camera(text):
    """``--camera NAME|INDEX``: an int when ``text`` is all digits, else the name."""
    if text is None or isinstance(text, int):
        return text
    s = str(text).strip()
    if not s:
        raise OptionError("--camera", "must name a camera or give its index, got an empty string")
    return int(s) if s.isdigit() else s


def parse_view_resolution(text) -> tuple[int, int] | None:
    """``--view-resolution W,H`` (or a pair of ints) to ``(W, H)``, each in 1..8192."""
    if text is None:
        return None
    if isinstance(text, str):
        parts = [p.strip() for p in text.replace("x", ",").split(",")]
        if len(parts) != 2 or not all(p.isdigit() for p in parts):
            raise OptionError("--view-resolution", f"must be W,H (two positive integers), got {text!r}")
        w, h = int(parts[0]), int(parts[1])
    else:
        try:
            w, h = text
        except (TypeError, ValueError):
            raise OptionError("--view-resolution", f"must be W,H (two positive integers), got {text!r}") from None
        if not (is_int(w) and is_int(h)):
            raise OptionError("--view-resolution", f"must be two integers, got {text!r}")
    if not (1 <= w <= MAX_RESOLUTION and 1 <= h <= MAX_RESOLUTION):
        raise OptionError("--view-resolution", f"each of W and H must be in 1..{MAX_RESOLUTION}, got {w},{h}")
    return int(w), int(h)



class LightCameraReader(GltfDocument):
    """Reads the placed lights and the camera (``camera_arg`` and ``view_resolution`` pick the view)."""

    camera_arg: int | str | None = None
    view_resolution: tuple[int, int] | None = None

    def light(self, li: int, ni: int, world: np.ndarray, verts: np.ndarray):
        lkey = f"extensions.KHR_lights_punctual.lights[{li}]"
        lt = self.table(self.doc["extensions"]["KHR_lights_punctual"]["lights"][li], lkey)
        self.require(lt, lkey, "type")
        t = self.choice(lt["type"], f"{lkey}.type", ("spot", "point", "directional"), "light type")
        nm = lt.get("name")
        who = f"{t} light {nm!r}" if isinstance(nm, str) and nm else f"{t} light {li}"
        unknown = sorted(k for k in lt if k not in _LIGHT_KEYS)
        if unknown:
            self.warn(lkey, f"{who}: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not part of "
                      "KHR_lights_punctual: ignored")
        lexts = self.table(lt.get("extensions", {}), f"{lkey}.extensions")
        if lexts:
            self.warn(f"{lkey}.extensions", f"{who}: light extensions are not read: {', '.join(sorted(lexts))}")
        if "spot" in lt and t != "spot":
            self.warn(f"{lkey}.spot", f"{who}: cone angles apply to spot lights only: ignored")
        color = self.numbers(lt.get("color", [1.0, 1.0, 1.0]), f"{lkey}.color", 3, 0.0, 1.0)
        intensity = self.number(lt.get("intensity", 1.0), f"{lkey}.intensity", 0.0)
        rgb = photometric_to_radiometric(color, intensity)
        nkey = f"nodes[{ni}]"
        casts = self.boolean(self.texval_extras(self.top("nodes")[ni], nkey).get("casts_shadows", True), f"{nkey}.extras.texval.casts_shadows")
        pos = world[:3, 3].copy()
        axis = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        alen = float(np.linalg.norm(axis))
        if t != "point" and not (alen > 0.0 and math.isfinite(alen)):
            self.fail(nkey, f"its world transform collapses the {t} light's direction (-z) to zero")
        if "range" in lt:
            self._range(lt, lkey, who, t, pos, verts, nkey)
        if t == "point":
            return PointLight(position=pos, intensity=rgb, casts_shadows=casts)
        axis = axis / alen
        if t == "directional":
            return DirectionalLight(direction=axis, irradiance=rgb, casts_shadows=casts)
        return self._spot(lt, lkey, who, pos, axis, rgb, casts)

    def _range(self, lt, lkey, who, t, pos, verts, nkey) -> None:
        """A light's ``range``: an error short of a vertex, else read as no range (with a warning)."""
        rng = self.number(lt["range"], f"{lkey}.range", 0.0, lo_open=True)
        if t == "directional":
            self.warn(f"{lkey}.range", f"{who}: range is not defined for directional lights: ignored")
        else:
            far = float(np.linalg.norm(verts - pos, axis=1).max())
            if rng < far:
                self.fail(
                    f"{lkey}.range",
                    f"is {rng:g} m, but the scene's geometry reaches {far:.6g} m from the light ({nkey}); "
                    f"format 1 lights have no range (inverse-square falloff everywhere): remove range or "
                    f"make it at least {far:.6g}",
                )
            window = max(0.0, 1.0 - (far / rng) ** 4)
            self.warn(
                f"{lkey}.range",
                f"{who}: range {rng:g} m covers the scene, and is read as no range: texval's lights fall off "
                f"as inverse square everywhere, where a renderer may fade toward the range "
                f"(KHR_lights_punctual's suggested window 1 - (d/range)^4 is {window:.3g} at the farthest "
                f"vertex, {far:.4g} m away)",
            )

    def _spot(self, lt, lkey, who, pos, axis, rgb, casts) -> SpotLight:
        """A spot light's cone: a hard cone at ``outerConeAngle``, ``innerConeAngle`` kept as a note."""
        if "spot" not in lt:
            self.fail(f"{lkey}.spot", "required key is missing (a spot light needs its cone angles)")
        sk = f"{lkey}.spot"
        spot = self.table(lt["spot"], sk)
        unknown = sorted(k for k in spot if k not in ("innerConeAngle", "outerConeAngle", "extensions", "extras"))
        if unknown:
            self.warn(sk, f"{who}: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not part of "
                      "KHR_lights_punctual's spot: ignored")
        outer = self.number(spot.get("outerConeAngle", math.pi / 4), f"{sk}.outerConeAngle", 0.0, math.pi / 2, lo_open=True)
        cutoff = math.degrees(outer)
        if not cutoff < 90.0:
            self.fail(f"{sk}.outerConeAngle", "must be below pi/2: format 1 spot cones have a half-angle under 90 degrees")
        # innerConeAngle < outerConeAngle by the letter of the specification; equal
        # (to float32 rounding) is what exporters write for a hard cone.
        equal_tol = SPOT_EQUAL_CONE_RTOL * outer
        inner = self.number(spot.get("innerConeAngle", 0.0), f"{sk}.innerConeAngle", 0.0, outer + equal_tol)
        if inner >= outer - equal_tol:
            self.warn(
                f"{sk}.innerConeAngle",
                f"{who}: innerConeAngle equals outerConeAngle ({cutoff:g} degrees), which exporters write "
                "for a hard-edged cone (three.js's penumbra 0): read as texval's hard cone",
            )
            inner = outer
        elif inner < outer * SPOT_BEAM_FRACTION:
            self.warn(
                f"{sk}.innerConeAngle",
                f"{who}: the smooth falloff from innerConeAngle ({math.degrees(inner):g} degrees) to outerConeAngle "
                f"({cutoff:g} degrees) is not modelled: approximated by a hard cone at {cutoff:g} degrees "
                "(full intensity inside, none outside)",
            )
        return SpotLight(
            position=pos, look_at=pos + axis, cutoff=cutoff, intensity=rgb, casts_shadows=casts,
            inner_cutoff=math.degrees(inner),
        )

    def camera(self, cam_nodes, worlds, bounds, skey) -> Camera:
        ci = self._camera_index(cam_nodes, skey)
        placed = [ni for c, ni in cam_nodes if c == ci]
        ckey = f"cameras[{ci}]"
        if not placed:
            self.fail(ckey, f"camera {ci} is not placed by any node of {skey}")
        if len(placed) > 1:
            self.warn(ckey, f"camera {ci} is placed by {len(placed)} nodes; using the first, nodes[{placed[0]}]")
        ni = placed[0]
        cam = self.item("cameras", ci)
        fov, znear, zfar, aspect = self._perspective(cam, ckey)
        pk = f"{ckey}.perspective"
        res = self._resolution(cam, ckey, pk, aspect)
        world = worlds[ni]
        pos = world[:3, 3].copy()
        fwd = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        up = world[:3, :3] @ np.array([0.0, 1.0, 0.0])
        nkey = f"nodes[{ni}]"
        fl, ul = float(np.linalg.norm(fwd)), float(np.linalg.norm(up))
        if not (fl > 0 and ul > 0) or np.linalg.norm(np.cross(fwd / fl, up / ul)) < 1e-9:
            self.fail(nkey, "its world transform leaves the camera no view direction (-z) and up (+y)")
        fwd, up = fwd / fl, up / ul
        near, far = fit_near_far(bounds, pos, fwd, znear, zfar)
        if not near < far:
            self.fail(f"{pk}.znear", f"must be less than the far distance fitted to the scene ({far:g}), got {near:g}")
        return Camera(position=pos, look_at=pos + fwd, up=up, fov_y=fov, resolution=res, near=near, far=far)

    def _camera_index(self, cam_nodes, skey) -> int:
        """The index of the camera: the first placed, or the one ``camera_arg`` names."""
        cameras = self.top("cameras")
        arg = self.camera_arg
        if arg is None:
            if not cam_nodes:
                where = f"{skey}.nodes" if cameras else "cameras"
                self.fail(where, f"no camera: no node of {skey} places one; add a camera node (or name one with --camera)")
            ci = cam_nodes[0][0]
        elif isinstance(arg, int):
            if not 0 <= arg < len(cameras):
                self.fail("cameras", f"camera {arg} does not exist (the file has {count_of(len(cameras), 'cameras')}{self._camera_list(cameras)})")
            ci = arg
        else:
            hits = [i for i, c in enumerate(cameras) if isinstance(c, dict) and c.get("name") == arg]
            if not hits:
                nodes = self.top("nodes")
                hits = sorted({c for c, ni in cam_nodes if nodes[ni].get("name") == arg})
            if not hits:
                self.fail("cameras", f"no camera named {arg!r} (the file has {count_of(len(cameras), 'cameras')}{self._camera_list(cameras)})")
            if len(hits) > 1:
                self.fail("cameras", f"{len(hits)} cameras are named {arg!r}: give the index instead")
            ci = hits[0]
        return ci

    def _perspective(self, cam: dict, ckey: str) -> tuple[float, float, float | None, float | None]:
        """``(fov_y degrees, znear, zfar or None, aspectRatio or None)`` of a perspective camera."""
        self.require(cam, ckey, "type")
        t = self.string(cam["type"], f"{ckey}.type")
        if t == "orthographic":
            self.fail(f"{ckey}.type", "orthographic cameras are not supported: format 1 cameras are perspective")
        self.choice(t, f"{ckey}.type", ("perspective", "orthographic"), "camera type")
        pk = f"{ckey}.perspective"
        self.require(cam, ckey, "perspective")
        p = self.table(cam["perspective"], pk)
        self.require(p, pk, "yfov", "znear")
        yfov = self.number(p["yfov"], f"{pk}.yfov", 0.0, lo_open=True)
        fov = math.degrees(yfov)
        if not 1.0 < fov < 179.0:
            self.fail(f"{pk}.yfov", f"must give a field of view in (1, 179) degrees, got {fov:g} degrees ({yfov:g} rad)")
        znear = self.number(p["znear"], f"{pk}.znear", 0.0, lo_open=True)
        zfar = self.number(p["zfar"], f"{pk}.zfar", 0.0, lo_open=True) if "zfar" in p else None
        if zfar is not None and not znear < zfar:
            self.fail(f"{pk}.zfar", f"must be greater than znear ({znear:g}), got {zfar:g}")
        aspect = self.number(p["aspectRatio"], f"{pk}.aspectRatio", 0.0, lo_open=True) if "aspectRatio" in p else None
        return fov, znear, zfar, aspect

    def _resolution(self, cam: dict, ckey: str, pk: str, aspect: float | None) -> tuple[int, int]:
        """The view resolution: the camera's ``extras.resolution``, the given one, or the default."""
        extras = cam.get("extras", {})
        res_key = f"{ckey}.extras.resolution"
        if isinstance(extras, dict) and "resolution" in extras:
            r = extras["resolution"]
            if not (isinstance(r, list) and len(r) == 2):
                self.fail(res_key, f"must be [width, height], got {self.tname(r)}")
            res = (self.integer(r[0], res_key, 1, MAX_RESOLUTION), self.integer(r[1], res_key, 1, MAX_RESOLUTION))
            if self.view_resolution is not None and tuple(self.view_resolution) != res:
                self.warn(res_key, f"the file's resolution {res[0]}x{res[1]} is used, not the given view resolution "
                          f"{self.view_resolution[0]}x{self.view_resolution[1]}")
            origin = res_key
        elif self.view_resolution is not None:
            res = tuple(self.view_resolution)
            origin = "the view resolution given (--view-resolution)"
        else:
            h = DEFAULT_VIEW_HEIGHT
            res = (max(1, min(MAX_RESOLUTION, int(round(h * (aspect or 1.0))))), h)
            origin = f"the default ({h} pixels high)"
        if aspect is not None and abs(res[0] - aspect * res[1]) > 0.5 + 1e-9:
            self.fail(
                f"{pk}.aspectRatio",
                f"is {aspect:g}, but the view resolution {res[0]}x{res[1]} ({origin}) has aspect {res[0] / res[1]:g}",
            )
        return res

    @staticmethod
    def _camera_list(cameras) -> str:
        if not cameras:
            return ""
        names = [f"{i} {c.get('name')!r}" if isinstance(c, dict) and isinstance(c.get("name"), str) else str(i) for i, c in enumerate(cameras)]
        return ": " + ", ".join(names)
