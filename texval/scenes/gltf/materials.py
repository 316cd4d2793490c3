"""glTF images, textures and materials, mapped onto format-1 materials (see :mod:`texval.scenes.gltf.read`)."""

from __future__ import annotations

import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from texval.conventions import GLTF_EMISSION_TO_RADIANCE
from texval.scenes.gltf.container import CLAMP_TO_EDGE, GltfDocument
from texval.scenes.images import read_image, read_texture
from texval.scenes.model import Material, Texture

__all__ = ["MaterialReader"]

_MIME_SUFFIX = {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp", "image/ktx2": ".ktx2"}


class MaterialReader(GltfDocument):
    """Reads ``images``, ``textures``, ``samplers`` and ``materials``."""

    def __init__(self, path: Path):
        super().__init__(path)
        self._image_files: dict[int, Path] = {}
        self._textures: dict = {}
        self._materials: dict[int | None, Material] = {}
        self._material_names: dict[int | None, str] = {}
        self._material_repeat: dict[int | None, bool] = {}
        self._tmp: tempfile.TemporaryDirectory | None = None

    # -- images and textures ---------------------------------------------------

    def image_file(self, ii: int, key: str) -> tuple[Path, Path]:
        """``(file to decode, file to record as Texture.path)`` of ``images[ii]``."""
        if ii in self._image_files:
            return self._image_files[ii]
        ikey = f"images[{ii}]"
        im = self.item("images", ii)
        mime = im.get("mimeType")
        if mime is not None:
            mime = self.string(mime, f"{ikey}.mimeType")
        if "uri" in im:
            data, ext = self.uri_bytes(im["uri"], f"{ikey}.uri", "image")
            if ext is not None:
                self._image_files[ii] = (ext, ext)
                return ext, ext
            if mime is None:
                mime = im["uri"][5:].split(";", 1)[0].split(",", 1)[0]
        elif "bufferView" in im:
            bvi = self.ref(im["bufferView"], f"{ikey}.bufferView", "bufferViews")
            buf, off, length, _ = self.buffer_view(bvi)
            data = buf[off : off + length]
            if mime is None:
                self.fail(f"{ikey}.mimeType", "required when the image is in a bufferView")
        else:
            self.fail(ikey, "has neither a uri nor a bufferView")
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="texval-gltf-")
        suffix = _MIME_SUFFIX.get(mime or "", ".img")
        tmp = Path(self._tmp.name) / f"image{ii}{suffix}"
        tmp.write_bytes(data)
        self._image_files[ii] = (tmp, self.path.resolve())
        return tmp, self.path.resolve()

    def texture_info(self, info, key: str) -> tuple[int, bool]:
        """``(images index, repeats)`` of a textureInfo; ``repeats``: its sampler does not clamp."""
        info = self.table(info, key)
        self.require(info, key, "index")
        ti = self.ref(info["index"], f"{key}.index", "textures")
        tc = self.integer(info.get("texCoord", 0), f"{key}.texCoord", 0)
        if tc != 0:
            self.fail(f"{key}.texCoord", f"only TEXCOORD_0 is supported, got texCoord {tc}")
        tkey = f"textures[{ti}]"
        tex = self.item("textures", ti)
        if "source" not in tex:
            exts = ", ".join(self.table(tex.get("extensions", {}), f"{tkey}.extensions")) or "none"
            self.fail(tkey, f"has no source image (texture extensions such as KHR_texture_basisu are not supported; this one uses: {exts})")
        ii = self.ref(tex["source"], f"{tkey}.source", "images")
        repeats = True
        if "sampler" in tex:
            si = self.ref(tex["sampler"], f"{tkey}.sampler", "samplers")
            s = self.item("samplers", si)
            ws = self.integer(s.get("wrapS", 10497), f"samplers[{si}].wrapS", 0)
            wt = self.integer(s.get("wrapT", 10497), f"samplers[{si}].wrapT", 0)
            repeats = not (ws == CLAMP_TO_EDGE and wt == CLAMP_TO_EDGE)
        return ii, repeats

    def color_texture(self, ii: int, key: str) -> np.ndarray:
        """Linear RGB (H, W, 3) float32 of an sRGB colour image, decoded like the TOML loader."""
        ck = ("color", ii)
        if ck not in self._textures:
            src, _ = self.image_file(ii, key)
            try:
                tex = read_texture(src, "color")
            except (OSError, ValueError) as e:
                self.fail(key, f"cannot read images[{ii}]: {e}")
            if not np.all(np.isfinite(tex.data)):
                self.fail(key, f"images[{ii}] holds NaN or infinite values")
            self._textures[ck] = np.asarray(tex.data, np.float32)
        return self._textures[ck]

    def raw_image(self, ii: int, key: str) -> np.ndarray:
        """All channels (H, W, C) float32 in [0, 1], undecoded (alpha, metallic, roughness)."""
        rk = ("raw", ii)
        if rk not in self._textures:
            src, _ = self.image_file(ii, key)
            try:
                data, _ = read_image(src)
            except (OSError, ValueError) as e:
                self.fail(key, f"cannot read images[{ii}]: {e}")
            if not np.all(np.isfinite(data)):
                self.fail(key, f"images[{ii}] holds NaN or infinite values")
            self._textures[rk] = np.asarray(data, np.float32)
        return self._textures[rk]

    def make_texture(self, ii: int, data: np.ndarray, kind: str) -> Texture:
        _, recorded = self.image_file(ii, "")
        return Texture(path=recorded, data=np.ascontiguousarray(data, dtype=np.float32), kind=kind)

    # -- materials ------------------------------------------------------------------

    def material_names(self) -> None:
        mats = self.top("materials")
        names = []
        for i, m in enumerate(mats):
            m = self.table(m, f"materials[{i}]")
            nm = m.get("name")
            names.append(nm if isinstance(nm, str) and nm else None)
        taken: set[str] = set()
        for i, nm in enumerate(names):
            if nm is not None and names.count(nm) == 1:
                self._material_names[i] = nm
                taken.add(nm)
        for i, nm in enumerate(names):
            if i not in self._material_names:
                cand, k = f"material_{i}", 0
                while cand in taken or cand in names:
                    k += 1
                    cand = f"material_{i}_{k}"
                self._material_names[i] = cand
                taken.add(cand)
        cand = "default"
        while cand in taken:
            cand = "_" + cand
        self._material_names[None] = cand

    def material(self, mi: int | None) -> Material:
        if mi not in self._materials:
            self._materials[mi] = self._build_material(mi)
        return self._materials[mi]

    def _build_material(self, mi: int | None) -> Material:
        name = self._material_names[mi]
        if mi is None:  # glTF's default material
            self._material_repeat[mi] = False
            return Material(name=name, type="glossy", albedo=np.ones(3), specular=np.array([1.0]), roughness=1.0)
        f = self._material_keys(mi)
        common = dict(name=name, **self._alpha(f))
        self._material_repeat[mi] = f.repeat
        if np.any(f.emf > 0.0):
            if np.any(f.bcf[:3] > 0.0):
                self.fail(
                    f"{f.key}.emissiveFactor",
                    f"the material emits light but its baseColorFactor [{', '.join(f'{x:g}' for x in f.bcf[:3])}] is not black: format 1's "
                    "emissive surfaces are unlit; make the base colour black or drop the emission",
                )
            radiance = self._color_value(f.emf * f.strength * GLTF_EMISSION_TO_RADIANCE, f.emt, f"{f.key}.emissiveTexture")
            return Material(type="emissive", radiance=radiance, **common)
        metallic, rough, m_map = self._metallic_roughness(f)
        pk = f.pk
        albedo = self._color_value(f.bcf[:3], f.bct, f"{pk}.baseColorTexture")
        if m_map is None and metallic == 0.0:
            return Material(type="diffuse", albedo=albedo, **common)
        if m_map is None and metallic == 1.0 and rough == 0.0:
            tint = np.asarray(albedo.data if isinstance(albedo, Texture) else albedo)
            if float(np.abs(tint - 1.0).max()) > 1.0 / 255.0:
                self.warn(
                    f"{pk}.baseColorFactor",
                    "a mirror (metallic 1, roughness 0) in format 1 reflects everything (reflectance 1): "
                    "its base-colour tint is dropped",
                )
            return Material(type="mirror", **common)
        if rough == 0.0:
            what = "a metallic map" if m_map is not None else f"metallic {metallic:g}"
            self.fail(
                f"{pk}.roughnessFactor",
                f"roughness 0 with {what} is a partial mirror, which format 1 cannot represent "
                "(glossy needs roughness > 0; mirror needs metallic 1)",
            )
        specular = self.make_texture(f.mrt, m_map, "data") if m_map is not None else np.array([metallic])
        return Material(type="glossy", albedo=albedo, specular=specular, roughness=rough * rough, **common)

    def _material_keys(self, mi: int) -> SimpleNamespace:
        """The checked keys of ``materials[mi]``: factors, texture images (or None), alpha mode."""
        key = f"materials[{mi}]"
        m = self.item("materials", mi)
        pk = f"{key}.pbrMetallicRoughness"
        pbr = self.table(m.get("pbrMetallicRoughness", {}), pk)
        repeat = False
        bcf = self.numbers(pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), f"{pk}.baseColorFactor", 4, 0.0, 1.0)
        metallic = self.number(pbr.get("metallicFactor", 1.0), f"{pk}.metallicFactor", 0.0, 1.0)
        rough = self.number(pbr.get("roughnessFactor", 1.0), f"{pk}.roughnessFactor", 0.0, 1.0)
        bct = mrt = emt = None
        if "baseColorTexture" in pbr:
            bct, r = self.texture_info(pbr["baseColorTexture"], f"{pk}.baseColorTexture")
            repeat |= r
        if "metallicRoughnessTexture" in pbr:
            mrt, r = self.texture_info(pbr["metallicRoughnessTexture"], f"{pk}.metallicRoughnessTexture")
            repeat |= r
        emf = self.numbers(m.get("emissiveFactor", [0.0, 0.0, 0.0]), f"{key}.emissiveFactor", 3, 0.0, 1.0)
        if "emissiveTexture" in m:
            emt, r = self.texture_info(m["emissiveTexture"], f"{key}.emissiveTexture")
            repeat |= r
        exts = self.table(m.get("extensions", {}), f"{key}.extensions")
        strength = 1.0
        if "KHR_materials_emissive_strength" in exts:
            ek = f"{key}.extensions.KHR_materials_emissive_strength"
            e = self.table(exts["KHR_materials_emissive_strength"], ek)
            strength = self.number(e.get("emissiveStrength", 1.0), f"{ek}.emissiveStrength", 0.0)
        if "normalTexture" in m:
            self.warn(f"{key}.normalTexture", "normal maps are not supported and are ignored (shading uses the vertex normals)")
        mode = self.choice(m.get("alphaMode", "OPAQUE"), f"{key}.alphaMode", ("OPAQUE", "MASK", "BLEND"), "alphaMode")
        cutoff = self.number(m.get("alphaCutoff", 0.5), f"{key}.alphaCutoff", 0.0)
        return SimpleNamespace(
            key=key, pk=pk, repeat=repeat, bcf=bcf, metallic=metallic, rough=rough, bct=bct, mrt=mrt, emt=emt,
            emf=emf, strength=strength, mode=mode, cutoff=cutoff,
        )

    def _alpha(self, f: SimpleNamespace) -> dict:
        """``opacity`` and ``alpha_cutoff`` of a material: base colour alpha factor x texture alpha (linear)."""
        alpha_map = None
        if f.bct is not None:
            raw = self.raw_image(f.bct, f"{f.pk}.baseColorTexture")
            if raw.shape[2] in (2, 4):
                alpha_map = raw[:, :, -1:] * np.float32(f.bcf[3])
        opacity = None
        alpha_cutoff = None
        if f.mode == "MASK":
            alpha_cutoff = f.cutoff
            if alpha_map is not None:
                opacity = self.make_texture(f.bct, alpha_map, "data")
            elif f.bcf[3] < 1.0:
                opacity = Texture(path=self.path.resolve(), data=np.full((1, 1, 1), f.bcf[3], np.float32), kind="data")
        elif f.mode == "BLEND":
            blends = f.bcf[3] < 1.0 or (alpha_map is not None and float(alpha_map.min()) < 1.0)
            if blends:
                self.fail(
                    f"{f.key}.alphaMode",
                    "BLEND (alpha blending) is not supported: texval renders opaque and alpha-tested surfaces; "
                    "use MASK with an alphaCutoff",
                )
        return dict(opacity=opacity, alpha_cutoff=alpha_cutoff)

    def _color_value(self, factor, ti, tkey):
        """The factor, or factor x texture as a colour texture (the factor alone for a white texture)."""
        if ti is None:
            return np.asarray(factor, np.float64)
        tex = self.color_texture(ti, tkey)
        if np.all(tex == 1.0):  # white: the texture only carries alpha; factor x 1 is the factor
            return np.asarray(factor, np.float64)
        return self.make_texture(ti, tex * np.asarray(factor, np.float32), "color")

    def _metallic_roughness(self, f: SimpleNamespace) -> tuple[float, float, np.ndarray | None]:
        """``(metallic, roughness, metallic map or None)`` from the factors and the texture (B: metallic, G: roughness)."""
        metallic, rough = f.metallic, f.rough
        m_map = None
        if f.mrt is not None:
            raw = self.raw_image(f.mrt, f"{f.pk}.metallicRoughnessTexture")
            g = raw[:, :, 1] if raw.shape[2] >= 3 else raw[:, :, 0]
            b = raw[:, :, 2] if raw.shape[2] >= 3 else raw[:, :, 0]
            if float(g.max() - g.min()) > 2.0 / 255.0 + 1e-6:
                self.fail(
                    f"{f.pk}.metallicRoughnessTexture",
                    f"its roughness (green channel) varies from {float(g.min()):.3g} to {float(g.max()):.3g}: "
                    "format 1's glossy roughness is one number per material",
                )
            rough = rough * float(g.mean())
            mvals = (metallic * b).astype(np.float32)
            if float(mvals.max()) == float(mvals.min()):
                metallic = float(mvals.flat[0])
            else:
                m_map = mvals[:, :, None]
        return metallic, rough, m_map
