"""What a glTF file may ask for that the renderer does not draw, said in one warning line per
kind, naming where (never dropped without a word): points and lines, primitives without
positions, vertex colours, a partial last triangle, alpha modes, samplers other
than the renderer's one (GpuScene: REPEAT both ways, linear filtering, no mipmaps), textures on
primitives without the UV set they read, base colours above 1, material properties the
Lambertian shading does not use (metallic/roughness, normal and occlusion maps, material
extensions), nodes whose matrix overrides their TRS, and animation channels that are not
played (morph weights, targets that are no node: animation.py keeps a NotDrawn of its own,
since it reads after the meshes' is warned)."""

from __future__ import annotations

from ..core.messages import warn

#: the material extension whose data is read (Material.emissive_strength): never named
EMISSIVE_STRENGTH = "KHR_materials_emissive_strength"

REPEAT = 10497
WRAP_NAMES = {33071: "CLAMP_TO_EDGE", 33648: "MIRRORED_REPEAT", REPEAT: "REPEAT"}
NEAREST_FILTERS = (9728, 9984, 9986)  # NEAREST, NEAREST_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR

VERTEX_COLOURS, ALPHA, SAMPLER, NO_UVS = "vertex colours", "alpha", "sampler", "no uvs"
NOT_TRIANGLES, NO_POSITIONS = "not triangles", "no positions"
SKIN_ANIMATION = "skin animation"
MORPH_WEIGHTS, NO_TARGET = "morph weights animated", "no target node"
MATRIX_AND_TRS = "matrix and trs"
PARTIAL_TRIANGLE = "partial triangle"
BRIGHT_BASE = "base colour above 1"
MESSAGES = {
    BRIGHT_BASE: "baseColorFactor components above 1 (glTF keeps them in [0, 1]) are drawn as "
                 "1: {where}",
    SKIN_ANIMATION: "skinned meshes are drawn at the file's pose: animations do not move them: "
                    "{where}",
    MORPH_WEIGHTS: "animated morph-target weights are not played (morph targets stay at their "
                   "default weights): skipped: {where}",
    NO_TARGET: "animation channels without a target node (e.g. KHR_animation_pointer) are "
               "skipped: {where}",
    MATRIX_AND_TRS: "nodes that give both a matrix and translation/rotation/scale (glTF allows "
                    "one or the other) are placed by their matrix, the rest ignored: {where}",
    PARTIAL_TRIANGLE: "TRIANGLES primitives whose index or vertex count is not a multiple of "
                      "3 are drawn without the 1 or 2 left over: {where}",
    NOT_TRIANGLES: "only triangles (TRIANGLES, strips, fans) are drawn; skipped: {where}",
    NO_POSITIONS: "primitives without a POSITION attribute are skipped: {where}",
    NO_UVS: "a texture is sampled at uv (0, 0) all over where its primitive lacks the UV set it "
            "reads: {where}",
    VERTEX_COLOURS: "vertex colours are not drawn, only the material's base colour: {where}",
    ALPHA: "alpha (alphaMode MASK or BLEND, or one glTF does not define) is not drawn, the "
           "material is rendered opaque: {where}",
    SAMPLER: "textures are sampled with REPEAT wrapping and linear filtering, not as asked by "
             "{where}",
}
#: places named per kind: the warning stays one line however many a file has
NAMED_PER_KIND = 6
#: characters of a material's name in the warning (a long name must not fill the line)
NAME_CHARS = 40


class NotDrawn:
    """Kind → the places of one file that ask for it; `warn` says each kind in one line."""

    def __init__(self, file_name: str):
        self.file_name = file_name
        self.places: dict[str, list[str]] = {}
        #: the material properties a material sets that are not shaded → the materials
        self.unshaded: dict[tuple[str, ...], list[str]] = {}

    def note(self, kind: str, where: str):
        places = self.places.setdefault(kind, [])
        if where not in places:
            places.append(where)

    def sampler(self, index: int, sampler: dict):
        """Note glTF samplers[index] when it asks for other wrapping or filtering."""
        asks = [f"{axis} {WRAP_NAMES.get(sampler[axis], repr(sampler[axis]))}"
                for axis in ("wrapS", "wrapT") if sampler.get(axis, REPEAT) != REPEAT]
        asks += [f"{key} NEAREST" for key in ("magFilter", "minFilter")
                 if sampler.get(key) in NEAREST_FILTERS]
        if asks:
            self.note(SAMPLER, f"samplers[{index}] ({', '.join(asks)})")

    def material(self, index: int, mat: dict, pbr: dict, factor: list):
        """Note what glTF materials[index] (`mat`, its pbrMetallicRoughness `pbr` and checked
        baseColorFactor `factor`) sets that is not drawn as written."""
        name = str(mat.get("name") or f"material{index}")
        name = name if len(name) <= NAME_CHARS else name[:NAME_CHARS - 1] + "…"
        if any(c > 1 for c in factor):
            self.note(BRIGHT_BASE, f"materials[{index}] {name!r} "
                                   f"({', '.join(f'{c:g}' for c in factor)})")
        ignored = unshaded(mat, pbr)
        if ignored:
            self.unshaded.setdefault(tuple(ignored), []).append(f"materials[{index}] {name!r}")

    def warn(self):
        for kind, places in self.places.items():
            warn(f"{self.file_name}: {MESSAGES[kind].format(where=_listed(places))}")
        if self.unshaded:  # one line for every material: grouped by what each sets
            groups = "; ".join(f"{', '.join(ignored)} of {_listed(materials)}"
                               for ignored, materials in self.unshaded.items())
            warn(f"{self.file_name}: material properties ignored (wgpu_il shades "
                 f"Lambertian diffuse: base colour and emission only): {groups}")


def _listed(places: list[str]) -> str:
    more = len(places) - NAMED_PER_KIND
    return ", ".join(places[:NAMED_PER_KIND]) + (f" and {more} more" if more > 0 else "")


def unshaded(mat: dict, pbr: dict) -> list[str]:
    """What material `mat` sets that Lambertian shading ignores, for the one warning.
    metallic/roughness only where the file makes the material a metal it authored: a
    metallicFactor above 0 (glTF's default is 1) together with a metallicRoughnessTexture,
    a metallicFactor below 1 or a roughnessFactor below 1. A material at glTF's defaults
    (metallic 1, roughness 1, no texture) is not named, whether the file leaves them unset
    (trimesh's and converters' files, which mean a diffuse material) or writes them out
    (pygltflib writes its defaults): a warning for every such file would be noise hiding
    the files that do ask for a metal, and a fully rough metal is the one diffuse shading
    comes closest to. (Blender writes only what differs from the defaults: its metal is
    an unset metallicFactor with a roughnessFactor below 1, named.) Roughness alone on a
    dielectric (metallicFactor 0) is not named either: what diffuse shading loses there,
    the few-percent specular lobe, it loses for every dielectric whatever its roughness."""
    def number(key):
        value = pbr.get(key, 1.0)
        return float(value) if isinstance(value, (int, float)) else 1.0

    metallic, rough = number("metallicFactor"), number("roughnessFactor")
    texture = isinstance(pbr.get("metallicRoughnessTexture"), dict)
    ignored = ["metallic/roughness"] if metallic > 0 and (texture or metallic < 1
                                                          or rough < 1) else []
    ignored += [key for key in ("normalTexture", "occlusionTexture") if key in mat]
    ignored += sorted(str(key) for key in (mat.get("extensions") or {})
                      if key != EMISSIVE_STRENGTH)
    return ignored
