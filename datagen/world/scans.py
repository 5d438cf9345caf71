"""Import real scans (meshes with per-face category labels) as `Scene`s, one per floor.

Inputs:
- Matterport3D house_segmentations: `<house>.ply` (z up, metres; per-face `material_id`,
  `segment_id`, `category_id`) with `<house>.house` (categories, levels, regions, objects);
  the formats are described in `datagen.world.scans_mp3d`. `load_matterport`.
- A GLB / glTF / OBJ (or PLY) mesh with a JSON label sidecar. `load_labelled_mesh`.
`load_scan` picks the importer by suffix.

Label sidecar, by default `<mesh stem>.labels.json` next to the mesh:

    {
      "format": "distnav-scan-labels",   required, exactly this
      "version": 1,                        required
      "up_axis": "y",                      "y" or "z"; default "y" for .glb/.gltf (the
                                           glTF convention), required for .obj and .ply
      "units_per_meter": 1.0,              mesh units per metre (100 for centimetres); default 1
      "nodes": {                           either: a label per node or geometry name
        "Chair_01": "chair",               (node name first, then geometry name; OBJ
        "Table": {"label": "table",        `o` / `g` names); a node's faces form one
                  "instance": 3}           instance, nodes with the same "instance" one object
      },
      "face_labels": ["floor", null, ...], or: one label (or null) per triangle of a file
      "face_instances": [0, -1, ...]       holding one mesh, in file order; instance ids are
    }                                      optional (default: connected faces of one label)

Labels are source category names, mapped onto distnav labels through the mapping table
`datagen/mappings/category_map.tsv` (raw names first, then mpcat40 names; a sidecar label is
tried as both). A label the table does not know becomes LABEL_OTHER ("unlabelled obstacle"),
as do faces with no label at all (null, an unlisted node, MP3D category -1/0). Each scene's
meta counts both: `faces_unknown_category` with the floor's `unknown_categories` (MP3D ones
named "raw (mpcat40)"), and `faces_unlabelled`. A mesh without any label is a ValueError
(`ScanFormatError`) naming the file; so is malformed input, naming the file and field; a
missing file is a FileNotFoundError.

Frame: y-up sources are turned to z up by (x, y, z) -> (x, -z, y). Floors are split by the
MP3D level records where present (faces follow their object's region's level), otherwise
by the heights of large upward-facing areas (floor-labelled faces preferred) that lie more
than `min_floor_separation_m` apart; instances move whole. Each scene is shifted so that
its floor is at z = 0 (`meta["floor_height_m"]` keeps the original height). Every source
instance whose label is not floor, wall or ceiling becomes a `SceneObject` (axis-aligned
box from its faces, yaw 0), with `support_id` inferred from geometry; MP3D regions become
rooms (their S/V polygon, else their box), door objects also `Door`s. Scene names are the
mesh stem, with `_floor<k>` appended when there are several floors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from datagen.world.categories import LABEL_OTHER
from datagen.world.scan_scenes import (
    CategoryMap,
    LabelledMesh,
    ScanImportConfig,
    build_scenes,
    load_category_map,
    normalize_category_name,
)
from datagen.world.scans_mp3d import (
    House,
    PlyFaces,
    ScanFormatError,
    read_house,
    read_ply_faces,
    resolve_face_links,
)
from datagen.world.scans_sidecar import MESH_SUFFIXES, default_sidecar_path, load_labelled_mesh
from datagen.world.scene import Scene

__all__ = [
    "CategoryMap", "ScanFormatError", "ScanImportConfig", "default_sidecar_path",
    "load_category_map", "load_labelled_mesh", "load_matterport", "load_scan",
    "normalize_category_name",
]


def _matterport_labelled(
    ply: PlyFaces, house: House, cmap: CategoryMap, ply_path: Path
) -> LabelledMesh:
    links = resolve_face_links(ply, house, ply_path)
    n_cat = max(house.categories, default=-1) + 1
    # Per C record (plus a slot for -1): its distnav label, whether the table knew it, door.
    c_label = np.full(n_cat + 1, LABEL_OTHER, dtype=np.int16)
    c_known = np.zeros(n_cat + 1, dtype=bool)
    c_door = np.zeros(n_cat + 1, dtype=bool)
    for c in house.categories.values():
        label = cmap.lookup(c.raw_name, c.mpcat40_name)
        c_known[c.index] = label is not None
        c_label[c.index] = LABEL_OTHER if label is None else label
        names = (normalize_category_name(c.raw_name), normalize_category_name(c.mpcat40_name))
        c_door[c.index] = "door" in names
    cidx = links.face_category
    labelled = cidx >= 0
    if not labelled.any():
        raise ScanFormatError(
            f"{ply_path}: no labels: every face is unlabelled (category_id -1/0 and no "
            f"labelled object in {house.path})"
        )
    unknown = labelled & ~c_known[cidx]
    ocat = links.object_category
    return LabelledMesh(
        vertices=ply.vertices, faces=ply.faces, labels=c_label[cidx], instance=links.face_object,
        kinds=[house.categories[int(c)].raw_name if c >= 0 else "unlabelled" for c in ocat],
        instance_labels=c_label[ocat], instance_regions=links.object_region,
        instance_doors=c_door[ocat], unlabelled=~labelled,
        unknown_id=np.where(unknown, cidx, -1),  # the C index: names below, gaps unused
        unknown_names=[
            f"{house.categories[i].raw_name} ({house.categories[i].mpcat40_name})"
            if i in house.categories else "" for i in range(n_cat)
        ],
        face_level=links.face_level,
        level_floor_z={lv.index: lv.bbox_min_m[2] for lv in house.levels.values()},
        regions=list(house.regions.values()),
    )


def load_matterport(
    ply_path: str | Path, house_path: str | Path | None = None, *,
    category_map: CategoryMap | None = None, config: ScanImportConfig | None = None,
) -> list[Scene]:
    """One Scene per level of a Matterport3D house (`<house>.house` next to the PLY by default)."""
    ply_path = Path(ply_path)
    if not ply_path.is_file():
        raise FileNotFoundError(f"Matterport PLY not found: {ply_path}")
    house_path = Path(house_path) if house_path is not None else ply_path.with_suffix(".house")
    if not house_path.is_file():
        raise FileNotFoundError(
            f"{ply_path}: its category names come from the .house file, not found: {house_path}"
        )
    cmap = category_map if category_map is not None else load_category_map()
    lab = _matterport_labelled(read_ply_faces(ply_path), read_house(house_path), cmap, ply_path)
    meta = {"source_path": str(ply_path), "house_path": str(house_path), "category_map": cmap.path}
    return build_scenes(lab, ply_path.stem, "matterport", meta, config or ScanImportConfig())


def load_scan(
    path: str | Path, *,
    category_map: CategoryMap | None = None, config: ScanImportConfig | None = None,
) -> list[Scene]:
    """By suffix: .ply with a .house (or no sidecar), .house -> Matterport; else a sidecar."""
    path = Path(path)
    suffix = path.suffix.lower()
    kwargs = {"category_map": category_map, "config": config}
    if suffix == ".house":
        return load_matterport(path.with_suffix(".ply"), path, **kwargs)
    is_mp3d = path.with_suffix(".house").is_file() or not default_sidecar_path(path).is_file()
    if suffix == ".ply" and is_mp3d:
        return load_matterport(path, **kwargs)
    if suffix in MESH_SUFFIXES:
        return load_labelled_mesh(path, **kwargs)
    raise ScanFormatError(
        f"{path}: unsupported scan type {suffix!r}; expected .ply with .house (Matterport3D), "
        f"or .glb/.gltf/.obj/.ply with a {default_sidecar_path(path).name} sidecar"
    )

