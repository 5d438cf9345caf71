"""Readers for the Matterport3D house_segmentations pair: `<house>.house` and `<house>.ply`.

This module only parses; the mapping onto distnav labels, the floor split and the `Scene`
assembly live in `datagen.world.scans`.

`.house` (ASCII, first line "ASCII 1.1", one record per line, fields separated by spaces;
layout as in Matterport3D's data_organization and habitat-sim's Mp3dSemanticScene):

    L level_index #regions label  px py pz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
    R region_index level_index 0 0 label  px py pz  xlo ylo zlo xhi yhi zhi  height  0 0 0 0
    S surface_index region_index 0 label  px py pz  nx ny nz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
    V vertex_index surface_index label  px py pz  nx ny nz  0 0 0
    C category_index category_mapping_index category_mapping_name mpcat40_index mpcat40_name 0 ...
    O object_index region_index category_index  px py pz  a0x a0y a0z  a1x a1y a1z  r0 r1 r2 0 ...
    E segment_index object_index id area  px py pz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0

Category names spell spaces as '#'. Other records (H, P, I) are not needed and skipped.

`.ply` (z up, metres): the face element carries, besides `vertex_indices`,
`material_id` (the segment: matches the `id` column of an E line), `segment_id` (the object
instance: an O line's object_index) and `category_id` (the `index` column of MP3D's
category_mapping.tsv, i.e. a C line's category_mapping_index, *not* its category_index;
-1 and 0 mean unlabelled). trimesh keeps these per-face properties only in
`mesh.metadata['_ply_raw']` (a dict of (F, 1) arrays for ASCII files, a structured array
for binary ones); both are read here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

# Region label letters (data_organization; the same table as habitat-sim's).
REGION_TYPES: dict[str, str] = {
    "a": "bathroom", "b": "bedroom", "c": "closet", "d": "dining room",
    "e": "entryway/foyer/lobby", "f": "familyroom/lounge", "g": "garage", "h": "hallway",
    "i": "library", "j": "laundryroom/mudroom", "k": "kitchen", "l": "living room",
    "m": "meetingroom/conferenceroom", "n": "lounge", "o": "office",
    "p": "porch/terrace/deck", "r": "rec/game", "s": "stairs", "t": "toilet",
    "u": "utilityroom/toolroom", "v": "tv", "w": "workout/gym/exercise", "x": "outdoor",
    "y": "balcony", "z": "other room", "B": "bar", "C": "classroom", "D": "dining booth",
    "S": "spa/sauna", "Z": "junk", "-": "no label",
}

# Minimum field counts of the records we read (the trailing zeros are not required).
_MIN_FIELDS = {"L": 13, "R": 16, "S": 17, "V": 10, "C": 6, "O": 4, "E": 4}


class ScanFormatError(ValueError):
    """A scan or label file that cannot be read; the message names the file and field."""


@dataclass(frozen=True)
class HouseCategory:
    index: int
    mapping_index: int  # index column of category_mapping.tsv; the PLY's category_id
    raw_name: str
    mpcat40_index: int
    mpcat40_name: str


@dataclass(frozen=True)
class HouseLevel:
    index: int
    bbox_min_m: tuple[float, float, float]
    bbox_max_m: tuple[float, float, float]


@dataclass
class HouseRegion:
    index: int
    level_index: int  # -1: none
    label: str  # one letter, see REGION_TYPES
    bbox_min_m: tuple[float, float, float]
    bbox_max_m: tuple[float, float, float]
    polygon_xy_m: np.ndarray | None = None  # from its S/V records, counter-clockwise

    @property
    def room_type(self) -> str:
        return REGION_TYPES.get(self.label, "unknown")


@dataclass(frozen=True)
class HouseObject:
    index: int
    region_index: int  # -1: none
    category_index: int  # index into House.categories, -1: unlabelled


@dataclass
class House:
    path: Path
    categories: dict[int, HouseCategory] = field(default_factory=dict)
    levels: dict[int, HouseLevel] = field(default_factory=dict)
    regions: dict[int, HouseRegion] = field(default_factory=dict)
    objects: dict[int, HouseObject] = field(default_factory=dict)
    segment_to_object: dict[int, int] = field(default_factory=dict)  # E id -> object index


def _field(path: Path, lineno: int, kind: str, name: str, token: str, cast: type):
    try:
        return cast(token)
    except ValueError:
        raise ScanFormatError(
            f"{path}:{lineno}: field {name!r} of the {kind!r} record must be "
            f"{'an integer' if cast is int else 'a number'}, got {token!r}"
        ) from None


def read_house(path: str | Path) -> House:
    """Parse the L, R, S, V, C, O, E records of a .house file (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Matterport .house file not found: {path}")
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    if not lines or not lines[0].startswith("ASCII"):
        raise ScanFormatError(f"{path}:1: not a .house file (expected the header 'ASCII 1.1')")
    house = House(path=path)
    surface_region: dict[int, int] = {}
    surface_vertices: dict[int, list[tuple[float, float]]] = {}
    for lineno, line in enumerate(lines[1:], start=2):
        tok = line.split()
        if not tok or tok[0] not in _MIN_FIELDS:
            continue
        kind = tok[0]
        if len(tok) < _MIN_FIELDS[kind]:
            raise ScanFormatError(
                f"{path}:{lineno}: malformed {kind!r} record: expected at least "
                f"{_MIN_FIELDS[kind]} fields, got {len(tok)}"
            )

        def num(i: int, name: str, cast: type = float):
            return _field(path, lineno, kind, name, tok[i], cast)  # noqa: B023 (called in this iteration only)

        def box(i: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
            names = ("xlo", "ylo", "zlo", "xhi", "yhi", "zhi")
            vals = [num(i + k, names[k]) for k in range(6)]
            return tuple(vals[:3]), tuple(vals[3:])

        if kind == "L":
            lo, hi = box(7)
            idx = num(1, "level_index", int)
            house.levels[idx] = HouseLevel(idx, lo, hi)
        elif kind == "R":
            lo, hi = box(9)
            idx = num(1, "region_index", int)
            house.regions[idx] = HouseRegion(idx, num(2, "level_index", int), tok[5], lo, hi)
        elif kind == "S":
            surface_region[num(1, "surface_index", int)] = num(2, "region_index", int)
        elif kind == "V":
            surface_vertices.setdefault(num(2, "surface_index", int), []).append(
                (num(4, "px"), num(5, "py"))
            )
        elif kind == "C":
            idx = num(1, "category_index", int)
            house.categories[idx] = HouseCategory(
                idx, num(2, "category_mapping_index", int), tok[3].replace("#", " "),
                num(4, "mpcat40_index", int), tok[5].replace("#", " "),
            )
        elif kind == "O":
            idx = num(1, "object_index", int)
            house.objects[idx] = HouseObject(
                idx, num(2, "region_index", int), num(3, "category_index", int)
            )
        elif kind == "E":
            house.segment_to_object[num(3, "id", int)] = num(2, "object_index", int)
    _check_links(house)
    for surface, verts in surface_vertices.items():
        region = house.regions.get(surface_region.get(surface, -1))
        if region is None or region.polygon_xy_m is not None or len(verts) < 3:
            continue
        poly = np.asarray(verts, dtype=float)
        x, y = poly[:, 0], poly[:, 1]
        if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:  # clockwise
            poly = poly[::-1].copy()
        region.polygon_xy_m = poly
    return house


def _check_links(house: House) -> None:
    """Every back reference must point at a record that exists (or be -1)."""
    for r in house.regions.values():
        if r.level_index != -1 and r.level_index not in house.levels:
            raise ScanFormatError(
                f"{house.path}: region {r.index} has level_index {r.level_index}, "
                "which has no L record"
            )
    for o in house.objects.values():
        if o.category_index != -1 and o.category_index not in house.categories:
            raise ScanFormatError(
                f"{house.path}: object {o.index} has category_index {o.category_index}, "
                "which has no C record"
            )
        if o.region_index != -1 and o.region_index not in house.regions:
            raise ScanFormatError(
                f"{house.path}: object {o.index} has region_index {o.region_index}, "
                "which has no R record"
            )


@dataclass
class PlyFaces:
    """A PLY mesh in file order plus its per-face integer properties (None where absent)."""

    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64
    properties: dict[str, np.ndarray | None]


MP3D_FACE_PROPERTIES = ("material_id", "segment_id", "category_id")


def read_ply_faces(path: str | Path, names: tuple[str, ...] = MP3D_FACE_PROPERTIES) -> PlyFaces:
    """Load a PLY with trimesh (face order kept) and the named per-face properties."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"PLY file not found: {path}")
    try:
        # process=False: merging vertices or dropping degenerate faces would break the
        # one-to-one relation between faces and their property values.
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise ScanFormatError(f"{path}: cannot be read as a PLY mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ScanFormatError(f"{path}: the PLY holds no triangle faces")
    if "_ply_raw" not in mesh.metadata:
        # trimesh keeps custom face properties only there; fail loudly if that changes.
        raise ScanFormatError(
            f"{path}: trimesh {trimesh.__version__} did not keep the PLY elements "
            "(metadata['_ply_raw']), so the per-face labels cannot be read"
        )
    raw = mesh.metadata["_ply_raw"].get("face", {}).get("data")
    props: dict[str, np.ndarray | None] = {}
    for name in names:
        present = raw is not None and (
            name in raw if isinstance(raw, dict) else name in (raw.dtype.names or ())
        )
        if not present:
            props[name] = None
            continue
        values = np.asarray(raw[name]).reshape(-1)
        if len(values) != len(mesh.faces):
            raise ScanFormatError(
                f"{path}: face property {name!r} has {len(values)} values for "
                f"{len(mesh.faces)} faces (only triangle faces are supported)"
            )
        props[name] = values.astype(np.int64)
    return PlyFaces(
        np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64), props
    )


@dataclass
class FaceLinks:
    """The house records behind every face, resolved from the PLY face properties."""

    face_object: np.ndarray  # (F,) O index, -1: none
    face_category: np.ndarray  # (F,) C index, -1: unlabelled
    object_category: np.ndarray  # (n_obj,) C index, -1 (O index space, gaps -1)
    object_region: np.ndarray  # (n_obj,) R index, -1
    face_level: np.ndarray  # (F,) L index through object -> region, -1


def _lookup_sorted(keys: np.ndarray, values: np.ndarray, query: np.ndarray) -> np.ndarray:
    """values[keys == q] for each query, -1 where the key is absent (keys sorted)."""
    if len(keys) == 0:
        return np.full(len(query), -1, dtype=np.int64)
    pos = np.clip(np.searchsorted(keys, query), 0, len(keys) - 1)
    return np.where(keys[pos] == query, values[pos], -1)


def _lookup_dict(table: dict[int, int], query: np.ndarray) -> np.ndarray:
    keys = np.array(sorted(table), dtype=np.int64)
    return _lookup_sorted(keys, np.array([table[k] for k in keys], dtype=np.int64), query)


def resolve_face_links(ply: PlyFaces, house: House, ply_path: Path) -> FaceLinks:
    """Object, category and level of every face (see the module docstring for the fields)."""
    mat, seg, cat = (ply.properties.get(k) for k in ("material_id", "segment_id", "category_id"))
    if mat is None and seg is None and cat is None:
        raise ScanFormatError(
            f"{ply_path}: no labels: its face element has none of the Matterport properties "
            "material_id, segment_id, category_id"
        )
    n_faces = len(ply.faces)
    n_obj = max(house.objects, default=-1) + 1
    exists = np.zeros(n_obj + 1, dtype=bool)  # the extra slot answers index -1
    exists[list(house.objects)] = True

    def valid(o: np.ndarray) -> np.ndarray:
        return np.where((o >= 0) & (o < n_obj) & exists[np.clip(o, -1, n_obj)], o, -1)

    # segment_id is the O index; the E records (keyed by material_id) fill in the faces
    # whose segment_id is missing or dangling.
    obj = valid(seg) if seg is not None else np.full(n_faces, -1, dtype=np.int64)
    if mat is not None and house.segment_to_object:
        obj = np.where(obj >= 0, obj, valid(_lookup_dict(house.segment_to_object, mat)))
    obj_cat = np.full(n_obj + 1, -1, dtype=np.int64)
    obj_region = np.full(n_obj + 1, -1, dtype=np.int64)
    for o in house.objects.values():
        obj_cat[o.index], obj_region[o.index] = o.category_index, o.region_index
    # category_id is a category_mapping_index (0 and -1: unlabelled); faces without one
    # take their object's category.
    cidx = np.full(n_faces, -1, dtype=np.int64)
    if cat is not None:
        by_mapping = {c.mapping_index: c.index for c in house.categories.values()}
        cidx = np.where(cat > 0, _lookup_dict(by_mapping, cat), -1)
    cidx = np.where(cidx >= 0, cidx, obj_cat[obj])
    # An object without a category (O category -1) takes its faces' most common one.
    for i in np.nonzero(obj_cat[:n_obj] < 0)[0]:
        mine = cidx[(obj == i) & (cidx >= 0)]
        if len(mine):
            obj_cat[i] = np.bincount(mine).argmax()
    level_of_region = {r.index: r.level_index for r in house.regions.values()}
    obj_level = np.array([level_of_region.get(int(r), -1) for r in obj_region], dtype=np.int64)
    return FaceLinks(obj, cidx, obj_cat[:n_obj], obj_region[:n_obj], obj_level[obj])
