"""Scan import: the tests write small labelled meshes (MP3D PLY + .house, GLB, OBJ), read them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from datagen.world.categories import (
    LABEL_CEILING,
    LABEL_FLOOR,
    LABEL_NAMES,
    LABEL_OTHER,
    LABEL_WALL,
    label_index,
)
from datagen.world.scans import (
    ScanFormatError,
    ScanImportConfig,
    load_category_map,
    load_labelled_mesh,
    load_matterport,
    load_scan,
    normalize_category_name,
)
from datagen.world.scene import Scene

# ---------------------------------------------------------------- writers


def box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box: 8 vertices, 12 outward-facing triangles."""
    mesh = trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


class Parts:
    """Boxes with per-face (material_id, segment_id, category_id), merged into one mesh."""

    def __init__(self) -> None:
        self.verts, self.faces, self.props = [], [], []
        self.n = 0

    def add(self, lo, hi, material: int, segment: int, category: int) -> None:
        v, f = box(lo, hi)
        self.verts.append(v)
        self.faces.append(f + self.n)
        self.props.append(np.tile([material, segment, category], (len(f), 1)))
        self.n += len(v)

    def arrays(self):
        return np.concatenate(self.verts), np.concatenate(self.faces), np.concatenate(self.props)


def write_ply(path: Path, verts, faces, props, binary: bool) -> None:
    names = ("material_id", "segment_id", "category_id") if props is not None else ()
    head = [
        "ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
        f"element vertex {len(verts)}", *[f"property float {a}" for a in "xyz"],
        f"element face {len(faces)}", "property list uchar int vertex_indices",
        *[f"property int {n}" for n in names], "end_header",
    ]
    header = ("\n".join(head) + "\n").encode("ascii")
    if binary:
        dtype = [("n", "u1"), ("v", "<i4", (3,))] + [(n, "<i4") for n in names]
        rec = np.zeros(len(faces), dtype=dtype)
        rec["n"], rec["v"] = 3, faces
        for i, n in enumerate(names):
            rec[n] = props[:, i]
        path.write_bytes(header + verts.astype("<f4").tobytes() + rec.tobytes())
    else:
        lines = [" ".join(f"{x:.6f}" for x in v) for v in verts]
        for i, f in enumerate(faces):
            extra = " ".join(str(int(x)) for x in props[i]) if names else ""
            lines.append(f"3 {f[0]} {f[1]} {f[2]} {extra}".rstrip())
        path.write_bytes(header + ("\n".join(lines) + "\n").encode("ascii"))


# House categories: C index, category_mapping_index (what the PLY's category_id holds; it
# differs from the C index on purpose), raw name ('#' = space), mpcat40 index and name.
CATEGORIES = [
    (0, 1, "wall", 1, "wall"),
    (1, 2, "floor", 2, "floor"),
    (2, 5, "refrigerator", 37, "appliances"),
    (3, 7, "sectional#couch", 10, "sofa"),
    (4, 9, "dining#table", 5, "table"),
    (5, 11, "cup", 39, "objects"),
    (6, 13, "frobnicator", 99, "gizmo"),
    (7, 15, "door", 4, "door"),
    (8, 17, "kitchen#cabinet", 7, "cabinet"),
    (9, 19, "chair", 3, "chair"),
]
MAPPING = {c[0]: c[1] for c in CATEGORIES}
ZERO5 = "0 0 0 0 0"


def house_text(levels, regions, objects, segments, surfaces=()) -> str:
    """levels (idx, zlo, zhi); regions (idx, level, letter, lo, hi); objects (idx, region, cat)."""
    out = ["ASCII 1.1", f"H test house 0 0 0 0 {len(segments)} {len(objects)} {len(CATEGORIES)} "
           f"{len(regions)} 0 {len(levels)} {ZERO5} -1 -1 -1 20 20 10 {ZERO5}"]
    for idx, zlo, zhi in levels:
        out.append(f"L {idx} 1 - 0 0 {zlo} -1 -1 {zlo} 20 20 {zhi} {ZERO5}")
    for idx, level, letter, lo, hi in regions:
        bbox = " ".join(map(str, (*lo, *hi)))
        out.append(f"R {idx} {level} 0 0 {letter} 0 0 0 {bbox} 2.5 0 0 0 0")
    for s_idx, region, poly in surfaces:
        out.append(f"S {s_idx} {region} 0 - 0 0 0 0 0 1 0 0 0 1 1 1 {ZERO5}")
        for k, (x, y) in enumerate(poly):
            out.append(f"V {k} {s_idx} - {x} {y} 0 0 0 1 0 0 0")
    for c in CATEGORIES:
        out.append(f"C {c[0]} {c[1]} {c[2]} {c[3]} {c[4]} {ZERO5}")
    for idx, region, cat in objects:
        out.append(f"O {idx} {region} {cat} 0 0 0 1 0 0 0 1 0 0.5 0.5 0.5 0 0 0 0 0 0 0 0")
    for s_idx, (seg_id, obj) in enumerate(segments):
        out.append(f"E {s_idx} {obj} {seg_id} 1.0 0 0 0 0 0 0 1 1 1 {ZERO5}")
    return "\n".join(out) + "\n"


def furnished_floor(
    parts: Parts, objects: list, z0: float, region: int, with_fridge: bool
) -> dict[str, int]:
    """A 6 x 4 m floor at height z0 with wall, table + cup, sofa, fridge, door, gizmo, cabinet."""
    def add(lo, hi, cat, region_=region):
        obj = len(objects)
        objects.append((obj, region_, cat))
        # material_id = 100 + object (an E record links it), segment_id = the object.
        parts.add(np.add(lo, [0, 0, z0]), np.add(hi, [0, 0, z0]), 100 + obj, obj, MAPPING[cat])
        return obj

    ids = {
        "floor": add([0, 0, -0.1], [6, 4, 0], 1),
        "wall": add([0, 3.9, 0], [6, 4, 2.5], 0),
        "table": add([0.5, 0.5, 0], [1.7, 1.3, 0.75], 4),
        "cup": add([1.0, 0.8, 0.75], [1.08, 0.88, 0.85], 5),
        "sofa": add([3.5, 0.5, 0], [5.5, 1.4, 0.8], 3, region + 1),
        "door": add([3.0, 3.9, 0], [3.9, 3.95, 2.0], 7, region + 1),
        "gizmo": add([5.0, 3.0, 0], [5.2, 3.2, 0.2], 6, region + 1),
        "cabinet": add([0, 2.0, 0], [0.6, 3.0, 0.9], 8),
    }
    if with_fridge:
        ids["fridge"] = add([0, 3.2, 0], [0.7, 3.9, 1.8], 2)
    return ids


def write_single_level(tmp_path: Path, binary: bool, floor_z: float = 1.2):
    parts, objects = Parts(), []
    ids = furnished_floor(parts, objects, floor_z, region=0, with_fridge=True)
    # The sofa's faces lose their segment_id: only its E record (material_id) links them.
    parts.props[ids["sofa"]][:, 1] = -1
    # Unlabelled debris: no segment, no object, category -1.
    parts.add([2.0, 2.0, floor_z], [2.1, 2.1, floor_z + 0.1], -1, -1, -1)
    verts, faces, props = parts.arrays()
    ply = tmp_path / "house1.ply"
    write_ply(ply, verts, faces, props, binary)
    regions = [(0, 0, "k", (0, 0, floor_z), (3, 4, floor_z + 2.5)),
               (1, 0, "l", (3, 0, floor_z), (6, 4, floor_z + 2.5))]
    # Region 1's floor polygon through S/V records, written clockwise.
    surfaces = [(0, 1, [(3, 0), (3, 4), (6, 4), (6, 0)])]
    segments = [(100 + o[0], o[0]) for o in objects]
    ply.with_suffix(".house").write_text(
        house_text([(0, floor_z - 0.1, floor_z + 2.6)], regions, objects, segments, surfaces)
    )
    return ply, ids


def faces_of(scene: Scene, object_id: int) -> np.ndarray:
    return scene.face_labels[scene.face_objects == object_id]


def obj_by_kind(scene: Scene, kind: str):
    found = [o for o in scene.objects if o.kind == kind]
    assert len(found) == 1, (kind, [o.kind for o in scene.objects])
    return found[0]


# ---------------------------------------------------------------- Matterport


@pytest.mark.parametrize("binary", [False, True])
def test_matterport_labels_map_raw_first_then_mpcat40(tmp_path, binary):
    ply, _ = write_single_level(tmp_path, binary)
    scenes = load_matterport(ply)
    assert len(scenes) == 1
    s = scenes[0]
    assert s.source == "matterport" and s.name == "house1"
    expect = {
        "refrigerator": "refrigerator",  # raw label wins over mpcat40 "appliances"
        "sectional couch": "couch",  # raw unknown, mpcat40 "sofa" -> couch
        "dining table": "dining-table",
        "cup": "cup",  # mpcat40 "objects", raw label wins
        "frobnicator": "other",  # in neither table
        "door": "other",
        "kitchen cabinet": "other",  # known: mpcat40 cabinet -> other
    }
    for kind, label in expect.items():
        o = obj_by_kind(s, kind)
        labels = faces_of(s, o.object_id)
        assert len(labels) == 12 and set(labels.tolist()) == {label_index(label)}, kind
        assert o.category == (label if label != "other" else None)
    # Floor and wall are structure: labelled, but no objects.
    assert {o.kind for o in s.objects}.isdisjoint({"floor", "wall"})
    structure = s.face_labels[s.face_objects == -1]
    assert (structure == LABEL_FLOOR).sum() == 12 and (structure == LABEL_WALL).sum() == 12
    assert s.meta["faces_unknown_category"] == 12
    assert s.meta["unknown_categories"] == ["frobnicator (gizmo)"]
    assert s.meta["faces_unlabelled"] == 12 and (structure == LABEL_OTHER).sum() == 12
    assert len(s.face_labels) == len(s.mesh.faces) == 12 * 10


def test_ascii_and_binary_ply_import_identically(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, _ = write_single_level(tmp_path / "a", binary=False)
    b, _ = write_single_level(tmp_path / "b", binary=True)
    sa, sb = load_matterport(a)[0], load_matterport(b)[0]
    np.testing.assert_array_equal(sa.face_labels, sb.face_labels)
    np.testing.assert_array_equal(sa.face_objects, sb.face_objects)
    np.testing.assert_allclose(sa.mesh.vertices, sb.mesh.vertices, atol=1e-5)


def test_matterport_floor_shift_bboxes_support_rooms_doors(tmp_path):
    ply, _ = write_single_level(tmp_path, binary=True, floor_z=1.2)
    s = load_matterport(ply)[0]
    assert s.meta["floor_height_m"] == pytest.approx(1.2, abs=1e-5)
    assert s.meta["level_index"] == 0
    floor_top = s.mesh.triangles_center[s.face_labels == LABEL_FLOOR][:, 2].max()
    assert floor_top == pytest.approx(0.0, abs=1e-5)
    table, cup = obj_by_kind(s, "dining table"), obj_by_kind(s, "cup")
    np.testing.assert_allclose(cup.bbox_min_m, (1.0, 0.8, 0.75), atol=1e-5)
    np.testing.assert_allclose(cup.bbox_max_m, (1.08, 0.88, 0.85), atol=1e-5)
    np.testing.assert_allclose(table.bbox_max_m, (1.7, 1.3, 0.75), atol=1e-5)
    np.testing.assert_allclose(cup.position_m, (1.04, 0.84, 0.75), atol=1e-5)
    assert cup.support_id == table.object_id
    assert table.support_id is None and obj_by_kind(s, "refrigerator").support_id is None
    # Rooms from the R records: a bbox rectangle, and a polygon from S/V (made counter-clockwise).
    assert [r.room_type for r in s.rooms] == ["kitchen", "living room"]
    assert s.rooms[0].area_m2 == pytest.approx(12.0) and s.rooms[1].area_m2 == pytest.approx(12.0)
    x, y = s.rooms[1].polygon_xy_m.T
    assert np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) > 0
    assert table.room_id == 0 and obj_by_kind(s, "sectional couch").room_id == 1
    # The door: from the mpcat40 "door" object, polygon = its box footprint.
    assert len(s.doors) == 1
    d = s.doors[0]
    assert d.kind == "door" and d.width_m == pytest.approx(0.9, abs=1e-5)
    assert d.center_xy_m == pytest.approx((3.45, 3.925), abs=1e-5)
    assert d.room_ids == (1, -1)  # probed 0.3 m either side: room 1, then outside the house


def two_level_house(tmp_path: Path, with_levels: bool) -> Path:
    parts, objects = Parts(), []
    furnished_floor(parts, objects, 0.0, region=0, with_fridge=True)
    furnished_floor(parts, objects, 3.0, region=2, with_fridge=False)
    chair = len(objects)
    objects.append((chair, 2, 9))
    parts.add([2.0, 2.0, 3.0], [2.5, 2.5, 3.9], 100 + chair, chair, MAPPING[9])
    verts, faces, props = parts.arrays()
    ply = tmp_path / "two.ply"
    write_ply(ply, verts, faces, props, binary=True)
    lv = (lambda k: k) if with_levels else (lambda k: -1)
    regions = [(0, lv(0), "k", (0, 0, 0), (3, 4, 2.5)), (1, lv(0), "l", (3, 0, 0), (6, 4, 2.5)),
               (2, lv(1), "b", (0, 0, 3), (3, 4, 5.5)), (3, lv(1), "o", (3, 0, 3), (6, 4, 5.5))]
    levels = [(0, -0.1, 2.6), (1, 2.9, 5.6)] if with_levels else []
    ply.with_suffix(".house").write_text(
        house_text(levels, regions, objects, [(100 + o[0], o[0]) for o in objects])
    )
    return ply


@pytest.mark.parametrize("with_levels", [True, False])
def test_two_level_house_splits_into_two_floors_at_z0(tmp_path, with_levels):
    scenes = load_matterport(two_level_house(tmp_path, with_levels))
    assert len(scenes) == 2
    assert [s.name for s in scenes] == ["two_floor0", "two_floor1"]
    for k, s in enumerate(scenes):
        assert s.meta["floor_index"] == k and s.meta["num_floors"] == 2
        assert s.meta["floor_height_m"] == pytest.approx(3.0 * k, abs=1e-5)
        assert s.meta["level_index"] == (k if with_levels else None)
        floor_z = s.mesh.triangles_center[s.face_labels == LABEL_FLOOR][:, 2]
        assert floor_z.max() == pytest.approx(0.0, abs=1e-5)
        assert s.mesh.bounds[1, 2] <= 2.6 + 1e-5  # nothing of the other floor
        assert obj_by_kind(s, "cup").support_id == obj_by_kind(s, "dining table").object_id
        types = ["kitchen", "living room"] if k == 0 else ["bedroom", "office"]
        assert [r.room_type for r in s.rooms] == types
    assert "refrigerator" in {o.category for o in scenes[0].objects}
    assert "refrigerator" not in {o.category for o in scenes[1].objects}
    assert [o.category for o in scenes[1].objects].count("chair") == 1
    assert "chair" not in scenes[0].categories_present()


def test_matterport_errors_name_the_file(tmp_path):
    ply, _ = write_single_level(tmp_path, binary=False)
    house = ply.with_suffix(".house")
    # A PLY without any face labels.
    bare = tmp_path / "bare.ply"
    v, f = box([0, 0, 0], [1, 1, 1])
    write_ply(bare, v, f, None, binary=False)
    bare.with_suffix(".house").write_text(house.read_text())
    with pytest.raises(ValueError, match="bare.ply.*no labels"):
        load_matterport(bare)
    # Every face unlabelled.
    none = tmp_path / "none.ply"
    write_ply(none, v, f, np.tile([-1, -1, -1], (len(f), 1)), binary=True)
    none.with_suffix(".house").write_text(house.read_text())
    with pytest.raises(ScanFormatError, match="none.ply.*no labels"):
        load_matterport(none)
    # Missing files.
    with pytest.raises(FileNotFoundError, match="nothere.ply"):
        load_matterport(tmp_path / "nothere.ply")
    with pytest.raises(FileNotFoundError, match="other.house"):
        load_matterport(ply, tmp_path / "other.house")
    # A malformed record, a non-integer field, a dangling reference.
    lines = house.read_text().splitlines()
    r_line = next(i for i, line in enumerate(lines) if line.startswith("R "))
    for bad_line, pattern in [
        ("R 0 0 0 0 k 0 0", r"bad.house:\d+: malformed 'R' record"),
        (lines[r_line].replace("R 0 0", "R zero 0", 1), r"bad.house:\d+: field 'region_index'"),
        (lines[r_line].replace("R 0 0", "R 0 7", 1), r"bad.house: region 0 has level_index 7"),
    ]:
        bad = tmp_path / "bad.house"
        bad.write_text("\n".join(lines[:r_line] + [bad_line] + lines[r_line + 1:]) + "\n")
        with pytest.raises(ScanFormatError, match=pattern):
            load_matterport(ply, bad)
    (tmp_path / "hdr.house").write_text("hello\n")
    with pytest.raises(ScanFormatError, match="hdr.house:1"):
        load_matterport(ply, tmp_path / "hdr.house")


# ---------------------------------------------------------------- GLB / OBJ with sidecars


def sidecar(path: Path, **fields) -> None:
    doc = {"format": "distnav-scan-labels", "version": 1, **fields}
    path.write_text(json.dumps(doc))


def y_up_box(scene: trimesh.Scene, name: str, lo_zup, hi_zup) -> None:
    """Add a box given in z-up coordinates to a y-up glTF scene (z-up x, y, z = y-up x, z, -y)."""
    v, f = box(lo_zup, hi_zup)
    v_yup = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)
    mesh = trimesh.Trimesh(v_yup, f, process=False)
    scene.add_geometry(mesh, node_name=name, geom_name=name + "_mesh")


def obj_text(parts: list[tuple[str | None, np.ndarray, np.ndarray]]) -> str:
    """An OBJ file: per part an optional `o name`, its vertices and 1-based faces."""
    lines, n = [], 0
    for name, v, f in parts:
        lines += [f"o {name}"] if name else []
        lines += [f"v {x} {y} {z}" for x, y, z in v]
        lines += [f"f {a + n + 1} {b + n + 1} {c + n + 1}" for a, b, c in f]
        n += len(v)
    return "\n".join(lines) + "\n"


def test_glb_y_up_with_node_sidecar(tmp_path):
    sc = trimesh.Scene()
    y_up_box(sc, "Floor", [0, 0, -0.1], [5, 4, 0])
    y_up_box(sc, "Chair_1", [1, 1, 0], [1.5, 1.5, 1.0])  # 1 m tall
    y_up_box(sc, "Table", [3, 1, 0], [4, 2, 0.7])
    y_up_box(sc, "Mug", [3.4, 1.4, 0.7], [3.5, 1.5, 0.8])
    y_up_box(sc, "Thing", [0, 3, 0], [0.3, 3.3, 0.3])
    y_up_box(sc, "Unlisted", [4, 3, 0], [4.2, 3.2, 0.2])
    y_up_box(sc, "Lamp_a", [2, 3, 0], [2.1, 3.1, 1.5])
    y_up_box(sc, "Lamp_b", [2, 3, 1.5], [2.3, 3.3, 1.7])
    glb = tmp_path / "flat.glb"
    sc.export(glb)
    sidecar(tmp_path / "flat.labels.json", up_axis="y", nodes={
        "Floor": "floor", "Chair_1": "armchair", "Table": "dining table", "Mug": "mug",
        "Thing": "whatsit", "Lamp_a": {"label": "lighting", "instance": 7},
        "Lamp_b": {"label": "lighting", "instance": 7}, "Ghost": "chair",
    })
    s = load_scan(glb)[0]
    assert s.source == "labelled-mesh"
    chair = next(o for o in s.objects if o.category == "chair")
    assert chair.kind == "armchair"
    np.testing.assert_allclose(chair.size_m, (0.5, 0.5, 1.0), atol=1e-5)  # height along z
    np.testing.assert_allclose(chair.bbox_min_m, (1, 1, 0), atol=1e-5)
    mug = next(o for o in s.objects if o.category == "cup")
    assert mug.support_id == next(o.object_id for o in s.objects if o.category == "dining-table")
    lamp = [o for o in s.objects if o.kind == "lighting"]
    assert len(lamp) == 1 and len(faces_of(s, lamp[0].object_id)) == 24  # two nodes, one instance
    assert s.meta["faces_unknown_category"] == 12 and s.meta["unknown_categories"] == ["whatsit"]
    assert s.meta["faces_unlabelled"] == 12  # the unlisted node
    assert s.meta["sidecar_names_unmatched"] == ["Ghost"]
    assert s.meta["floor_height_m"] == pytest.approx(0.0, abs=1e-6)
    assert (s.face_labels == LABEL_FLOOR).sum() == 12


def test_glb_two_floors_by_height_histogram(tmp_path):
    sc = trimesh.Scene()
    for k, z in enumerate((0.0, 3.2)):
        y_up_box(sc, f"floor{k}", [0, 0, z - 0.2], [6, 5, z])
        y_up_box(sc, f"ceiling{k}", [0, 0, z + 2.6], [6, 5, z + 2.7])
        y_up_box(sc, f"bed{k}", [1, 1, z], [3, 2.6, z + 0.5])
        y_up_box(sc, f"book{k}", [1.5, 1.5, z + 0.5], [1.7, 1.8, z + 0.55])
        y_up_box(sc, f"shelf{k}", [5, 0, z + 1.9], [5.5, 2, z + 2.0])  # high, small area
    glb = tmp_path / "tower.glb"
    sc.export(glb)
    nodes = {f"{kind}{k}": kind for k in range(2) for kind in ("floor", "ceiling", "bed", "book")}
    nodes.update({"shelf0": "shelving", "shelf1": "shelving"})
    sidecar(tmp_path / "tower.labels.json", nodes=nodes)  # up_axis defaults to "y" for GLB
    scenes = load_labelled_mesh(glb)
    assert len(scenes) == 2
    for k, s in enumerate(scenes):
        assert s.meta["floor_height_m"] == pytest.approx(3.2 * k, abs=1e-5)
        assert s.mesh.bounds[0, 2] == pytest.approx(-0.2, abs=1e-5)
        assert s.mesh.bounds[1, 2] == pytest.approx(2.7, abs=1e-5)
        assert (s.face_labels == LABEL_CEILING).sum() == 12
        bed = next(o for o in s.objects if o.category == "bed")
        book = next(o for o in s.objects if o.category == "book")
        assert book.support_id == bed.object_id and bed.support_id is None
        shelf = obj_by_kind(s, "shelving")
        assert shelf.category is None and shelf.support_id is None  # nothing under it


def test_obj_face_labels_centimetres_z_up(tmp_path):
    # One mesh, z up, in centimetres: a floor quad (2 triangles), two separate chairs
    # (label "chair", no instance ids: one object per connected part) and a cup.
    v_floor = np.array([[0, 0, 0], [400, 0, 0], [400, 300, 0], [0, 300, 0]], float)
    parts = [(None, v_floor, np.array([[0, 1, 2], [0, 2, 3]]))]
    for lo, hi in [([50, 50, 0], [100, 100, 90]), ([200, 50, 0], [250, 100, 90]),
                   ([300, 200, 0], [308, 208, 10])]:
        parts.append((None, *box(lo, hi)))
    obj = tmp_path / "room.obj"
    obj.write_text(obj_text(parts))
    labels = ["floor"] * 2 + ["chair"] * 24 + ["coffee cup"] * 12
    sidecar(tmp_path / "room.labels.json", up_axis="z", units_per_meter=100, face_labels=labels)
    s = load_scan(obj)[0]
    expected = [label_index("cup" if x == "coffee cup" else x) for x in labels]
    np.testing.assert_array_equal(s.face_labels, expected)
    chairs = s.objects_of("chair")
    assert len(chairs) == 2
    np.testing.assert_allclose(chairs[0].bbox_max_m[2], 0.9, atol=1e-6)
    np.testing.assert_allclose(s.objects_of("cup")[0].size_m, (0.08, 0.08, 0.1), atol=1e-6)
    assert s.meta["units_per_meter"] == 100 and s.meta["faces_unknown_category"] == 0
    # Explicit instance ids merge the two chairs into one object.
    inst = [-1, -1] + [0] * 24 + [1] * 12
    sidecar(tmp_path / "room.labels.json", up_axis="z", units_per_meter=100, face_labels=labels,
            face_instances=inst)
    s2 = load_labelled_mesh(obj)[0]
    assert len(s2.objects_of("chair")) == 1 and len(s2.objects) == 2


def test_obj_node_labels_and_sidecar_errors(tmp_path):
    obj = tmp_path / "g.obj"
    obj.write_text(obj_text([("ground", *box([0, 0, 0], [4, 4, 0.1])),
                             ("plant_pot", *box([1, 1, 0.1], [1.5, 1.5, 1.0]))]))
    side = tmp_path / "g.labels.json"
    sidecar(side, up_axis="z", nodes={"ground": "floor", "plant_pot": "potted plant"})
    s = load_labelled_mesh(obj)[0]
    plant = s.objects_of("potted plant")[0]
    assert plant.kind == "potted plant" and len(faces_of(s, plant.object_id)) == 12
    assert (s.face_labels == LABEL_FLOOR).sum() == 12
    # Errors: each names the file and the field.
    cases = [
        (dict(up_axis="z", units_per_meter="abc", nodes={"ground": "floor"}), "units_per_meter"),
        (dict(up_axis="x", nodes={"ground": "floor"}), "up_axis"),
        (dict(nodes={"ground": "floor"}), "up_axis.*required"),  # no default for OBJ
        (dict(up_axis="z", nodes={"ground": 5}), "nodes.ground"),
        (dict(up_axis="z", nodes={"ground": {"label": "floor", "instance": "a"}}),
         "nodes.ground.instance"),
        (dict(up_axis="z", face_labels=["floor"] * 3), "'face_labels' has 3 entries"),
        (dict(up_axis="z"), "exactly one of"),
        (dict(up_axis="z", nodes={"nothing": "chair"}), "no labels"),
    ]
    for fields, pattern in cases:
        sidecar(side, **fields)
        with pytest.raises(ScanFormatError, match=f"g.labels.json.*{pattern}"):
            load_labelled_mesh(obj)
    side.write_text(json.dumps({"format": "other", "version": 1}))
    with pytest.raises(ScanFormatError, match="'format'"):
        load_labelled_mesh(obj)
    side.write_text("{not json")
    with pytest.raises(ScanFormatError, match="g.labels.json.*JSON"):
        load_labelled_mesh(obj)


def test_face_count_mismatch_and_missing_sidecar(tmp_path):
    obj = tmp_path / "one.obj"
    obj.write_text(obj_text([(None, *box([0, 0, 0], [1, 1, 1]))]))
    with pytest.raises(ValueError, match="one.obj: no labels.*one.labels.json"):
        load_labelled_mesh(obj)
    side = tmp_path / "one.labels.json"
    sidecar(side, up_axis="z", face_labels=["chair"] * 11)
    with pytest.raises(ScanFormatError, match="'face_labels' has 11 entries.*12 triangles"):
        load_labelled_mesh(obj)
    sidecar(side, up_axis="z", face_labels=["chair"] * 12, face_instances=[0] * 5)
    with pytest.raises(ScanFormatError, match="'face_instances' has 5 entries"):
        load_labelled_mesh(obj)
    sidecar(side, up_axis="z", face_labels=[None] * 12)
    with pytest.raises(ValueError, match="one.labels.json: no labels"):
        load_labelled_mesh(obj)
    with pytest.raises(FileNotFoundError, match="elsewhere.json"):
        load_labelled_mesh(obj, tmp_path / "elsewhere.json")
    with pytest.raises(ValueError, match="unsupported scan type '.stl'"):
        load_scan(tmp_path / "x.stl")


# ---------------------------------------------------------------- mapping table and config


def test_shipped_category_map():
    cmap = load_category_map()
    assert cmap.lookup("refrigerator", "appliances") == label_index("refrigerator")
    assert cmap.lookup("Stove", "appliances") == label_index("oven")
    assert cmap.lookup("microwave", "appliances") == LABEL_OTHER
    assert cmap.lookup("loveseat#", "sofa") == label_index("couch")
    assert cmap.lookup("l-shaped thing", "sofa") == label_index("couch")
    assert cmap.lookup(None, "tv_monitor") == label_index("tv")
    assert cmap.lookup("xyz", "plant") == label_index("potted plant")
    assert cmap.lookup("xyz", "table") == label_index("dining-table")
    assert cmap.lookup("xyz", "cushion") == LABEL_OTHER
    assert cmap.lookup("xyz", "wall") == LABEL_WALL
    assert cmap.lookup("xyz", "unknown-class") is None
    for name in ("book", "clock", "vase", "cup", "bottle", "toilet", "bed", "chair", "sink"):
        assert LABEL_NAMES[cmap.lookup(name, "objects")] == name
    assert normalize_category_name("  TV_Monitor ") == "tv monitor"
    assert normalize_category_name("tv#monitor") == "tv monitor"


def test_category_map_file_errors(tmp_path):
    p = tmp_path / "map.tsv"
    p.write_text("source\tname\tdistnav_label\nraw\tchair\tchair\nraw\tthrone\tseat\n")
    with pytest.raises(ScanFormatError, match=r"map.tsv:3: field 'distnav_label'"):
        load_category_map(p)
    p.write_text("source\tname\tdistnav_label\nnyu\tchair\tchair\n")
    with pytest.raises(ScanFormatError, match=r"map.tsv:2: field 'source'"):
        load_category_map(p)
    p.write_text("# only a comment\nraw\tchair\tchair\n")
    with pytest.raises(ScanFormatError, match=r"map.tsv:2: expected the header"):
        load_category_map(p)
    p.write_text("source\tname\tdistnav_label\nraw\tchair\tchair\nraw\tCHAIR\tcouch\n")
    with pytest.raises(ScanFormatError, match="mapped twice"):
        load_category_map(p)
    p.write_text("source\tname\tdistnav_label\nraw\twidget\tbottle\n")
    assert load_category_map(p).lookup("Widget") == label_index("bottle")


def test_custom_map_and_config(tmp_path):
    ply, _ = write_single_level(tmp_path, binary=True)
    p = tmp_path / "map.tsv"
    p.write_text("source\tname\tdistnav_label\nraw\tfrobnicator\tvase\nmpcat40\tfloor\tfloor\n")
    s = load_matterport(ply, category_map=load_category_map(p))[0]
    assert obj_by_kind(s, "frobnicator").category == "vase"
    assert s.meta["faces_unknown_category"] == 12 * 7  # everything but floor and the gizmo
    with pytest.raises(ValueError, match="support_tolerance_m"):
        ScanImportConfig(support_tolerance_m=0.0)
    with pytest.raises(ValueError, match="min_floor_separation_m"):
        ScanImportConfig(min_floor_separation_m=float("nan"))
    # Objects based below support_min_base_m stand on the floor: the cup (0.75 m) then too.
    cfg = ScanImportConfig(support_min_base_m=1.0)
    assert obj_by_kind(load_matterport(ply, config=cfg)[0], "cup").support_id is None
