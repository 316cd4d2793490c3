"""Image-based lighting: one ``ibl`` entry per glossy or diffuse receiver lit by its emissive surroundings.

Each receiver gets the probe capture of the reflection maps (``--probe``,
``--cube-resolution``, ``--reflection cube|box``; the receiver itself is left
out of its own capture), the split sum (prefiltered mip chain by GGX
importance sampling of format 1's lobe, ``--ibl-samples``, ``--ibl-lod``,
times the DFG table, which with format 1's Fresnel of 1 is the lobe's
directional albedo), the exact lobe integral over the capture
(``--ibl lobe``) and the diffuse irradiance (``--irradiance sh9|convolve``):
:mod:`.evaluate`. They are graded against the session's shared radiance
reference (Mitsuba's ``direct`` integrator: with emissive surfaces as the
only light, exactly the receivers' radiance from their surroundings, noise
aware, its spp chosen as for the radiance techniques, :mod:`texval.techniques.radiance`;
in lit scenes the reference of lit surroundings below, its spp chosen by the same rule),
and the error is split into parts: :mod:`.metrics`. ``--ibl-filtered on``
reads the prefiltering's samples from box-filtered mips of the capture
(filtered importance sampling, :func:`texval.techniques.ibl.cube.prefilter_dirs`).
``texval sweep`` crosses the capture's and the prefiltering's axes per
receiver and writes ``ibl.csv`` and ``ibl_nv.csv`` (:mod:`.sweep`,
schemas in :mod:`.rows`, report section in :mod:`.report`).

Where the line is drawn: the direct light of the scene's lights on a
receiver is the shading techniques' (``specular_map`` grades it);
image-based lighting grades what the receiver gets from its surroundings.
In a scene with point, spot or directional lights the capture draws the
surroundings lit by them with their shadow maps (as the lit mirror room's
capture), glossy surfaces shaded toward the capture point, and the
reference is :mod:`texval.reference.lit_surroundings`: one bounce, the
emissive surfaces plus the surfaces the lights light directly, without the
receiver's own direct light (entries add ``reference_integrator`` and
``reference_note``). Scenes with area lights have their receivers
``unsupported`` (the capture does not light the surroundings with area
lights), and so do lit scenes on backends other than moderngl (their
captures hold the emission only), ``--reflection sphere`` (a sphere map is
made for mirrors, not prefiltered), texture-mapped receivers, scenes with
opacity maps and backends other than moderngl, three.js and Babylon.js.
With ``--backend threejs`` the receivers of specular weight 1 are drawn by
three.js's ``PMREMGenerator`` and ``MeshStandardMaterial`` at metalness 1,
with ``--backend babylon`` by Babylon's ``ReflectionProbe``,
``HDRFiltering`` and ``PBRMaterial`` at metallic 1 (cube or box; the other
receivers ``unsupported``), graded beside texval's own images of its own
capture: :func:`texval.techniques.ibl.metrics.three_entry`,
:func:`texval.techniques.ibl.metrics.babylon_entry`.
"""

from __future__ import annotations

from texval.techniques.base import BenchCase, Contribution, TechniqueBase
from texval.techniques.ibl.config import IblConfig, requirement
from texval.techniques.radiance import RadianceConfig
from texval.techniques.reflection_map.config import ReflectionConfig


class ImageBasedLighting(TechniqueBase):
    name = "ibl"
    title = "Image-based lighting"
    result_key = "ibl"
    configs = (IblConfig, ReflectionConfig, RadianceConfig)
    entry_id = "object"
    entry_label = "object"
    sweep_csv = "ibl.csv"
    absent = "no glossy or diffuse receiver with emissive surroundings"
    bench_tolerances = {"radiance_mae": {"abs": 1e-3, "rel": 0.25}, "split_sum_error": {"abs": 1e-3, "rel": 0.25}}

    def variants(self) -> tuple:
        return tuple({"method": m} for m in ("cube", "box", "sphere"))

    def requires(self, method: str = "cube", **settings):
        return requirement(method)

    def applies(self, session) -> bool:
        from texval.techniques.ibl.evaluate import receivers

        scene = session.scene
        if session.config(IblConfig).mode == "off":
            return False
        emissive = any(scene.material_of(o).type == "emissive" for o in scene.objects)
        return emissive and bool(receivers(scene))

    def check(self, session) -> None:
        rcfg = session.config(ReflectionConfig)
        if rcfg.method == "box" and self.applies(session):
            from texval.rasterized.reflections import check_capture_in_box, default_capture, proxy_box
            from texval.techniques.ibl.evaluate import receivers

            box = proxy_box(session.scene, rcfg)
            for k in receivers(session.scene):
                c = rcfg.probe if rcfg.probe is not None else default_capture(session.scene, k)
                check_capture_in_box(c, box, probe_given=rcfg.probe is not None, mirror=k)

    def unsupported_reason(self, session) -> str | None:
        sup = session.entry().check(self.requires(method=session.config(ReflectionConfig).method))
        if not sup:
            return sup.reason
        return scene_reason(session.scene, session.backend)

    def unsupported_entries(self, session, reason: str) -> list:
        from texval.techniques.ibl.evaluate import receivers

        scene = session.scene
        return [{"object": k, "material": scene.material_of(scene.objects[k]).name, "status": "unsupported", "reason": reason}
                for k in receivers(scene)]

    def prepare(self, session) -> None:
        if self.unsupported_reason(session) is not None:
            return
        items = self._images(session)
        peer = self._peer(session)
        ref = session.reference(shaded=False)
        sh = reference_shared(session)
        for k, imgs in items.items():
            if imgs is None or isinstance(peer.get(k), str):
                continue
            test = imgs.lobe if session.config(IblConfig).mode == "lobe" else imgs.split
            if k in peer:
                test = peer[k]["image"]
            sh.register(f"{self.name}/{k}", test, self._mask(session, ref, k, peer))

    @staticmethod
    def _key(session) -> tuple:
        return (session.config(IblConfig), session.config(ReflectionConfig))

    def _ids(self, session):
        return session.resource(("ibl", "gbuffer", self._key(session)), lambda: None)[2]

    def _mask(self, session, ref, k: int, peer: dict):
        """The receiver's scored pixels: seen as ``k`` by the reference and texval's view (and by the backend's peer, if any)."""
        from texval.techniques.radiance import region

        mask = region(ref.object_id, self._ids(session), [k])
        if isinstance(peer.get(k), dict):
            mask = mask & region(ref.object_id, peer[k]["object_id"], [k])
        return mask

    def _peer(self, session) -> dict:
        """Per receiver: the session backend's own image-based lighting (three.js's or Babylon's ``render_ibl`` dict), or
        the reason it cannot draw the receiver's material; empty for a backend without a peer (moderngl)."""
        from texval.techniques.ibl.metrics import PEERS

        backend = session.backend
        if backend not in PEERS:
            return {}

        def make():
            import math

            from texval.techniques.ibl.evaluate import material_reason, receivers
            from texval.techniques.ibl.metrics import peer_material_reason

            scene, rcfg, icfg = session.scene, session.config(ReflectionConfig), session.config(IblConfig)
            r = session.renderer(backend)
            capture_why = r.reflection_unsupported(scene, rcfg) if backend == "babylon" else None  # e.g. box with a --probe
            out = {}
            for k in receivers(scene):
                mat = scene.material_of(scene.objects[k])
                why = capture_why or material_reason(mat) or peer_material_reason(mat, backend)
                if why is not None:
                    out[k] = why
                elif backend == "babylon":  # Babylon's HDRFiltering quality (samples per texel) is --ibl-samples
                    out[k] = r.render_ibl(scene, rcfg, k, math.sqrt(mat.roughness), icfg.samples)
                else:
                    out[k] = r.render_ibl(scene, rcfg, k, math.sqrt(mat.roughness))
            return out

        return session.resource(("ibl", "peer", backend, self._key(session)), make)

    def _images(self, session) -> dict:
        """Per receiver: its :class:`~texval.techniques.ibl.evaluate.ReceiverImages` (None: unsupported material)."""
        def make():
            from texval.rasterized.reflections import ReflectionRenderer, proxy_box
            from texval.techniques.ibl.evaluate import capture_faces, material_reason, receiver_images, receivers

            scene = session.scene
            icfg, rcfg = session.config(IblConfig), session.config(ReflectionConfig)
            r = ReflectionRenderer(session.gl())
            maps = ()
            try:
                if scene.lights:  # the capture's surroundings lit with their shadow maps, as the lit mirror room's
                    maps = r.shadow_maps(scene, session.raster_settings("moderngl"))[1]
                gpos, gnrm, gid, _ = r.shadows.gbuffer(scene)
                session.resource(("ibl", "gbuffer", self._key(session)), lambda: (gpos, gnrm, gid))
                box = proxy_box(scene, rcfg) if rcfg.method == "box" else None
                out = {}
                for k in receivers(scene):
                    if material_reason(scene.material_of(scene.objects[k])) is not None:
                        out[k] = None
                        continue
                    faces, capture, ms = capture_faces(r, scene, k, rcfg, maps, session.raster_settings("moderngl"))
                    imgs = receiver_images(scene, k, faces, (gpos, gnrm, gid), icfg, rcfg, capture, box)
                    imgs.timing_ms["capture"] = ms
                    out[k] = imgs
            finally:
                r.release_maps(maps)
                r.release()
            return out

        return session.resource(("ibl", "images", self._key(session)), make)

    def compare(self, session) -> Contribution:
        reason = self.unsupported_reason(session)
        if reason is not None:
            return self.unsupported(session, reason)
        from texval.techniques.ibl.evaluate import material_reason
        from texval.techniques.ibl.metrics import PEERS, ibl_entry, peer_entry_of

        scene = session.scene
        icfg, rcfg = session.config(IblConfig), session.config(ReflectionConfig)
        items = self._images(session)
        peer = self._peer(session)
        sh = reference_shared(session)
        rad = sh.reference()
        ref = session.reference(shaded=False)
        entries = []
        for k, imgs in items.items():
            mat = scene.material_of(scene.objects[k])
            why = material_reason(mat) if imgs is None else peer.get(k) if isinstance(peer.get(k), str) else None
            if why is not None:
                entries.append({"object": k, "material": mat.name, "status": "unsupported", "reason": why})
                continue
            mask = self._mask(session, ref, k, peer)
            if k in peer:
                entries.append(peer_entry_of(session.backend)(scene, k, imgs, peer[k], rad, mask, icfg, rcfg))
            else:
                entries.append(ibl_entry(scene, k, imgs, rad, mask, icfg, rcfg))
        who = f"{PEERS[session.backend]}, " if peer else ""
        session.say(f"ibl: {len(entries)} receiver(s), {who}{icfg.mode}, cube maps of {rcfg.cube_resolution} texels, "
                    f"{icfg.samples} samples, lod {icfg.lod}, irradiance {icfg.irradiance}")

        def write(d, result):
            from texval.kit.images import RADIANCE_ERROR_LABEL, error_heat, exposure, preview, with_colorbar, write_exr, write_png

            sh.write_reference(d, scene, result)
            ex = exposure(rad.mean, float64=True)
            attrs = {"scene": scene.name, "versions": result["versions"], "settings": result["settings"]}
            for k, imgs in items.items():
                if imgs is None:
                    continue
                for tag in ("split", "lobe"):
                    img = getattr(imgs, tag)
                    write_exr(d / f"ibl_{tag}_O{k}.exr", img, {**attrs, "image": f"ibl {tag} radiance of object {k}"})
                    write_png(d / f"ibl_{tag}_O{k}.png", preview(img, exposure=ex))
                if isinstance(peer.get(k), str):
                    continue
                mask = self._mask(session, ref, k, peer)
                test = imgs.split
                if k in peer:
                    test = peer[k]["image"]
                    b = session.backend
                    write_exr(d / f"ibl_{b}_O{k}.exr", test, {**attrs, "image": f"{PEERS[b]}: radiance of object {k}"})
                    write_png(d / f"ibl_{b}_O{k}.png", preview(test, exposure=ex))
                heat, vmax = error_heat(rad.mean, test, mask)
                write_png(d / f"ibl_error_O{k}.png", with_colorbar(heat, vmax, RADIANCE_ERROR_LABEL))

        settings = {**icfg.to_dict(), **rcfg.to_dict()}
        if scene.lights:
            from texval.rasterized.reflections import capture_lighting

            settings["lighting"] = capture_lighting(scene, session.raster_settings("moderngl"))
        return Contribution(entries={"ibl": entries}, settings={"ibl": settings},
                            timing_ms=sh.timing(), write=write)

    # -- sweep (texval.techniques.ibl.sweep) -------------------------------------------
    def check_sweep(self, session) -> None:
        from texval.techniques.ibl.sweep import check

        if self.unsupported_reason(session) is None:
            check(session, self.units(session))

    def units(self, session) -> list:
        from texval.techniques.ibl.sweep import units

        return units(self, session)

    def depends(self, session, unit) -> dict:
        from texval.techniques.ibl.sweep import depends

        return depends(session, unit)

    def payloads(self, session, units) -> dict:
        from texval.techniques.ibl.sweep import payloads

        return payloads(session, units)

    def run_unit(self, session, unit, payload):
        from texval.techniques.ibl.sweep import run_unit

        return run_unit(session, unit, payload)

    def sweep_files(self, session, units) -> list:
        return ["ibl.csv", "ibl_nv.csv", "images/ibl_index.json"] if units else []

    def write_outputs(self, session, store, units) -> None:
        from texval.techniques.ibl.sweep import write_outputs

        write_outputs(store, units)

    def sweep_section(self, out_dir, page) -> str:
        from texval.techniques.ibl.report import sweep_section

        return sweep_section(out_dir)

    # -- bench ---------------------------------------------------------------------
    def bench_cases(self) -> list:
        """The split sum on ``glossy_room`` (quick), on ``glossy_furnace`` (where it is exact) and on ``glossy_room_lit``
        (lit surroundings: the lit capture against the lit-surroundings reference), reference 128 spp."""
        cfg = {"mode": "split-sum", "samples": 32, "cube_resolution": 64}
        return [BenchCase(self.name, "glossy_room/ibl/split-sum/cube=64", "glossy_room", {"config": cfg, "reference_spp": 128},
                          quick=True),
                BenchCase(self.name, "glossy_furnace/ibl/split-sum/cube=64", "glossy_furnace",
                          {"config": cfg, "reference_spp": 128}),
                BenchCase(self.name, "glossy_room_lit/ibl/split-sum/cube=64", "glossy_room_lit",
                          {"config": cfg, "reference_spp": 128})]

    def bench_run(self, session, case, repeat: int) -> dict:
        """One case: the receivers' entries against the cached reference; the time is the split sum's (capture, prefilter, lookup)."""
        from texval.techniques.ibl.metrics import ibl_entry
        from texval.techniques.radiance import PASSES, check_spp, region

        scene = session.scene
        icfg, rcfg = session.config(IblConfig), session.config(ReflectionConfig)
        items = self._images(session)
        spp = check_spp(int(case.settings["reference_spp"]))
        rad, _ = cached_reference(scene)(scene, spp_per_pass=spp // PASSES, passes=PASSES, use_cache=session.use_cache)
        ref = session.reference(shaded=False)
        keep = ("object", "status", "receiver_pixels", "radiance_mae", "split_sum_error", "capture_error", "significant_share",
                "reference_noise")
        entries, ms = [], 0.0
        for k, imgs in items.items():
            if imgs is None:
                continue
            e = ibl_entry(scene, k, imgs, rad, region(ref.object_id, self._ids(session), [k]), icfg, rcfg)
            entries.append({kk: e[kk] for kk in keep if kk in e})
            ms += sum(imgs.timing_ms.get(x, 0.0) for x in ("capture", "prefilter", "lookup", "sh9"))
        return {"entries": entries, "raster_ms": ms, "technique_ms": ms}

    def compare_section(self, out, result) -> str:
        from texval.techniques.ibl.report import compare_section

        return compare_section(out, result)

    def summary_tables(self, result: dict) -> list:
        es = result.get("ibl") or []
        if not es:
            return []

        def f(x):
            return "-" if x is None else format(x, ".4g")

        rows = []
        for e in es:
            if e["status"] != "ok":
                rows.append([str(e["object"]), e.get("material", ""), f"unsupported: {e['reason']}", *[""] * 7])
                continue
            rows.append([str(e["object"]), e["material"], "ok", f(e["roughness"]), str(e["receiver_pixels"]),
                         *(f(e[p]) for p in ("radiance_mae", "split_sum_error", "capture_error", "lod_error", "irradiance_error"))])
        return [("image-based lighting", ["object", "material", "status", "alpha", "pixels", "radiance mae", "split sum",
                                          "capture", "lod", "irradiance"], rows)]


def scene_reason(scene, backend: str) -> str | None:
    """Why image-based lighting of ``scene`` is not measured on ``backend`` whatever its settings (None: it is)."""
    from texval.reference.transparency import has_opacity

    why = lit_reason(scene, backend)
    if why is None and has_opacity(scene):
        why = f"scene {scene.name!r} has opacity maps, which the probe capture does not apply"
    return why


def lit_reason(scene, backend: str) -> str | None:
    """Why image-based lighting of ``scene``'s lit surroundings is not measured on ``backend`` (None: it is, or no lights)."""
    from texval.scenes.model import is_area_light

    if not scene.lights:
        return None
    area = [i for i, lt in enumerate(scene.lights) if is_area_light(lt)]
    if area:
        return (f"scene {scene.name!r} has area light(s) {', '.join(map(str, area))}: image-based lighting of lit surroundings "
                "is measured with point, spot and directional lights only (the capture does not light the surroundings "
                "with area lights)")
    if backend != "moderngl":
        return (f"scene {scene.name!r} has {len(scene.lights)} light(s): image-based lighting of lit surroundings is measured "
                f"with --backend moderngl only (its capture draws the surroundings lit with shadow maps; the {backend} "
                "peer's capture holds the emission only)")
    return None


def cached_reference(scene):
    """The cached reference image-based lighting grades ``scene`` against: the shared radiance reference (Mitsuba's
    ``direct``) without lights, the reference of lit surroundings with them (``(scene, spp_per_pass=, passes=,
    use_cache=) -> (reference, hit)``)."""
    from texval.reference.radiance_cache import cached_lit_surroundings, cached_radiance

    return cached_lit_surroundings if scene.lights else cached_radiance


def reference_shared(session):
    """The session's reference for image-based lighting: the radiance techniques' shared one in scenes without lights
    (:func:`texval.techniques.radiance.shared`), its own in lit scenes (spp by the same rule, files ``ibl_reference*``)."""
    from texval.techniques.radiance import Shared, shared

    if not session.scene.lights:
        return shared(session)
    return session.resource("ibl_lit_reference",
                            lambda: Shared(session, cached=cached_reference(session.scene), stem="ibl_reference"))


TECHNIQUE = ImageBasedLighting()
