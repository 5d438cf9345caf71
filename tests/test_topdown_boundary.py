"""The half-open cell rule of the top-down rasteriser (datagen/world/topdown.py), against an
independent rasteriser written here.

A cell [c, c + 1) x [r, r + 1) (in cells) owns the points x in [c, c + 1), as
GridSpec.cell_index and the mapper bin them. The reference marks a cell for an
axis-aligned box [u0, u1] x [v0, v1] when the open cell and the open box overlap with
positive area (analytic coverage > 0): cells floor(u0) .. ceil(u1) - 1. A box side on a
lattice line therefore marks the cell on the box's side only. A single vertical face marks
the cell behind it (against its outward normal) on a lattice line, else the cell its
points fall in. Boxes are placed in exact cell units (k + offset) and converted to metres
for the scene, so the reference never rounds.

The clearance the agent keeps from a face follows: with the dilation radius
r / c + 1/2 cells, the nearest traversable cell centre lies (floor(r/c - 1/2) + 3/2 + phi)
cells from the face, where phi in [0, 1) is the part of the face's cell in front of the
face (0 for a face on a lattice line): 0.225 m for the 0.18 m agent, on every side.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from datagen.world.categories import LABEL_WALL, semantic_index
from datagen.world.topdown import (
    GridSpec,
    TopDownConfig,
    compute_topdown,
    polygon_labels,
    rasterize_polygon,
    rasterize_triangles,
    solid_interior,
)

C = 0.05  # cell size (m)
R = 0.18  # agent radius (m)
ORG = -12  # grid origin, in cells from the world origin (on the lattice)
SHAPE = (110, 130)  # rows (y), cols (x): world cells ORG .. ORG + 130 along x
BAND = (0.25, 0.89)


def grid() -> GridSpec:
    return GridSpec((ORG * C, ORG * C), SHAPE, C)


def m(u: float) -> float:
    """World metres of a coordinate given in world cells."""
    return u * C


# --------------------------------------------------------------------------- the reference


def ref_box(u0, v0, u1, v1, shape=SHAPE) -> np.ndarray:
    """Cells (grid indices) whose open square overlaps the open box [u0, u1] x [v0, v1]
    (world cells) with positive area."""
    cols = np.arange(shape[1]) + ORG
    rows = np.arange(shape[0]) + ORG
    cover_x = np.clip(np.minimum(cols + 1, u1) - np.maximum(cols, u0), 0, None)
    cover_y = np.clip(np.minimum(rows + 1, v1) - np.maximum(rows, v0), 0, None)
    return np.outer(cover_y, cover_x) > 0


def ref_closed(u0, v0, u1, v1, shape=SHAPE) -> np.ndarray:
    """The old closed rule: cells floor(u0) .. floor(u1) (the box's +x/+y sides included)."""
    cols = np.arange(shape[1]) + ORG
    rows = np.arange(shape[0]) + ORG
    in_x = (cols >= math.floor(u0)) & (cols <= math.floor(u1))
    in_y = (rows >= math.floor(v0)) & (rows <= math.floor(v1))
    return np.outer(in_y, in_x)


def col(u: int) -> int:
    """Grid column of world cell u (rows likewise)."""
    return u - ORG


def first_free_m(line: np.ndarray, centres_m: np.ndarray, face_m: float, direction: int) -> float:
    """Distance from a face to the nearest traversable cell centre beyond it, along a line."""
    ahead = direction * (centres_m - face_m) > 0
    idx = np.flatnonzero(ahead & line)
    assert len(idx), "nothing traversable beyond the face"
    return float(np.min(direction * (centres_m[idx] - face_m)))


def expected_clearance_m(radius_m: float, phi: float) -> float:
    return (math.floor(radius_m / C - 0.5) + 1.5 + phi) * C


# --------------------------------------------------------------------------- scenes


def box_scene(scene_kit, boxes, floor=(-4, -4, 100, 80), z=(0.0, 2.5), label=LABEL_WALL):
    """A floor slab and axis-aligned boxes, all given in world cells."""
    kit = scene_kit()
    kit.floor(*(m(u) for u in floor))
    for b in boxes:
        kit.box(m(b[0]), m(b[1]), m(b[2]), m(b[3]), z[0], z[1], label)
    return kit.build()


def union(boxes) -> np.ndarray:
    out = np.zeros(SHAPE, bool)
    for b in boxes:
        out |= ref_box(*b)
    return out


LATTICE_BOXES = [
    [(20, 20, 22, 40)],  # a 10 cm wall along y
    [(20, 20, 40, 22)],  # ... along x
    [(20, 20, 21, 40), (30, 30, 31, 31)],  # one cell thick, one cell square
    [(-3, -2, 5, 7)],  # across the world origin
    [(20, 20, 30, 30), (30, 20, 40, 30)],  # two boxes sharing a face
    [(20, 20, 30, 30), (31, 20, 40, 30)],  # ... and one cell apart
]


@pytest.mark.parametrize("boxes", LATTICE_BOXES)
def test_lattice_boxes_mark_exactly_their_cells(scene_kit, boxes):
    g = grid()
    scene = box_scene(scene_kit, boxes)
    td = compute_topdown(scene, grid=g)
    expected = union(boxes)
    np.testing.assert_array_equal(td.obstacle, expected)
    np.testing.assert_array_equal(td.floor, ref_box(-4, -4, 100, 80))
    tri = np.asarray(scene.mesh.vertices)[np.asarray(scene.mesh.faces)]
    walls = scene.face_labels == LABEL_WALL
    # each path alone: the band outline, the solid interior, the footprint at any height
    inside = solid_interior(tri[walls], np.asarray(scene.mesh.face_normals)[walls], g, BAND[0])
    np.testing.assert_array_equal(inside, expected)
    np.testing.assert_array_equal(rasterize_triangles(tri[walls], g), expected)
    outline = rasterize_triangles(tri[walls], g, *BAND)
    assert not (outline & ~expected).any(), "a side marks a cell outside its box"
    # every box's side cells are there: the boundary ring of the box's cells
    for b in boxes:
        cells = ref_box(*b)
        ring = cells & ~np.pad(cells, 1)[2:, 1:-1] | cells & ~np.pad(cells, 1)[:-2, 1:-1]
        ring |= cells & ~np.pad(cells, 1)[1:-1, 2:] | cells & ~np.pad(cells, 1)[1:-1, :-2]
        assert outline[ring].all()


FACES = [  # (name, the face's ends in world cells (x, y), its cells as a box in world cells)
    ("-x face", [(20, 40), (20, 20)], (20, 20, 21, 40)),
    ("+x face", [(22, 20), (22, 40)], (21, 20, 22, 40)),
    ("-y face", [(20, 20), (22, 20)], (20, 20, 22, 21)),
    ("+y face", [(22, 40), (20, 40)], (20, 39, 22, 40)),
]


@pytest.mark.parametrize("name, ends, cells", FACES, ids=[f[0] for f in FACES])
def test_a_face_on_a_lattice_line_marks_one_cell_behind_it(name, ends, cells):
    """One vertical quad, wound so that its normal points away from the solid it would
    bound (as a box's sides are); it marks one column (row) of cells: the solid's."""
    (x0, y0), (x1, y1) = ends
    quad = np.array([[m(x0), m(y0), 0.0], [m(x1), m(y1), 0.0], [m(x1), m(y1), 2.0], [m(x0), m(y0), 2.0]])
    tri = quad[[[0, 1, 2], [0, 2, 3]]]
    normal = np.cross(tri[0, 1] - tri[0, 0], tri[0, 2] - tri[0, 0])
    toward = np.array([cells[0] + cells[2] - x0 - x1, cells[1] + cells[3] - y0 - y1], float)
    assert normal[:2] @ toward < 0, "test quad wound the wrong way"
    g = grid()
    for mask in (rasterize_triangles(tri, g, *BAND), rasterize_triangles(tri, g)):
        np.testing.assert_array_equal(mask, ref_box(*cells), err_msg=name)
    # turned round (normal flipped) it bounds the solid on the other side: the other cell
    flipped = rasterize_triangles(tri[:, ::-1], g, *BAND)
    a, b = ("x", 0) if x0 == x1 else ("y", 1)
    shift = np.array([1, 0, 1, 0]) if a == "x" else np.array([0, 1, 0, 1])
    sign = 1 if cells[b] < (x0 if a == "x" else y0) else -1
    np.testing.assert_array_equal(flipped, ref_box(*(np.array(cells) + sign * shift)), err_msg=name)


def test_faces_off_the_lattice_mark_the_cell_their_points_fall_in():
    """Off the lattice a face marks the cells the mapper bins its points into
    (GridSpec.cell_index), whichever way it faces."""
    g = grid()
    for x in (20.3, 21.97, 20.0004):
        quad = np.array([[m(x), m(20.5), 0.0], [m(x), m(30.5), 0.0], [m(x), m(30.5), 2.0], [m(x), m(20.5), 2.0]])
        for tri in (quad[[[0, 1, 2], [0, 2, 3]]], quad[[[0, 2, 1], [0, 3, 2]]]):
            mask = rasterize_triangles(tri, g, *BAND)
            _, c = g.cell_index(np.array([m(x), m(25.0)]))
            assert set(np.flatnonzero(mask.any(0))) == {int(c)}
            assert mask.sum() == 11  # rows 20 .. 30


def random_boxes(rng, n, lattice_share):
    """n boxes in world cells; each coordinate on the lattice with probability
    lattice_share, else at a random sub-cell offset at least 0.001 cell from it."""
    out = []
    for _ in range(n):
        k0 = np.array([rng.integers(-2, 80), rng.integers(-2, 60)])
        k1 = k0 + rng.integers(1, 20, size=2)
        coords = []
        for k in (k0[0], k0[1], k1[0], k1[1]):
            off = 0.0 if rng.random() < lattice_share else rng.uniform(0.001, 0.999)
            coords.append(float(k + off))
        u0, v0, u1, v1 = coords
        if u1 <= u0 or v1 <= v0:
            u1, v1 = max(u1, u0 + 0.5), max(v1, v0 + 0.5)
        out.append((u0, v0, u1, v1))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_random_boxes_match_the_reference(scene_kit, seed):
    rng = np.random.default_rng(seed)
    boxes = random_boxes(rng, 6, lattice_share=0.5)
    g = grid()
    td = compute_topdown(box_scene(scene_kit, boxes), grid=g)
    np.testing.assert_array_equal(td.obstacle, union(boxes))
    # furniture footprints at any height, through the semantic channel
    kit = scene_kit()
    kit.floor(m(-4), m(-4), m(100), m(80))
    for u0, v0, u1, v1 in boxes:
        kit.obj("chair", (m((u0 + u1) / 2), m((v0 + v1) / 2)), (m(u1 - u0), m(v1 - v0), 0.9))
    td = compute_topdown(kit.build(), grid=g)
    np.testing.assert_array_equal(td.semantic[semantic_index("chair")], union(boxes))


@pytest.mark.parametrize("seed", range(4))
def test_nothing_changes_for_faces_off_the_lattice(scene_kit, seed):
    """With every coordinate off the lattice the half-open and the old closed rule agree,
    and the rasteriser gives both."""
    rng = np.random.default_rng(100 + seed)
    boxes = random_boxes(rng, 6, lattice_share=0.0)
    closed = np.zeros(SHAPE, bool)
    for b in boxes:
        closed |= ref_closed(*b)
    np.testing.assert_array_equal(union(boxes), closed)
    td = compute_topdown(box_scene(scene_kit, boxes), grid=grid())
    np.testing.assert_array_equal(td.obstacle, closed)


# --------------------------------------------------------------------------- clearance


def wall_clearances(td, g, box):
    """Clearance (m) from the four faces of a box, along the lines through its middle."""
    u0, v0, u1, v1 = box
    r, c = g.cell_index(np.array([m((u0 + u1) / 2), m((v0 + v1) / 2)]))
    xs = g.cell_center_m(np.full(SHAPE[1], r), np.arange(SHAPE[1]))[:, 0]
    ys = g.cell_center_m(np.arange(SHAPE[0]), np.full(SHAPE[0], c))[:, 1]
    row, column = td.traversable[r, :], td.traversable[:, c]
    return {
        "-x": first_free_m(row, xs, m(u0), -1), "+x": first_free_m(row, xs, m(u1), +1),
        "-y": first_free_m(column, ys, m(v0), -1), "+y": first_free_m(column, ys, m(v1), +1),
    }


@pytest.mark.parametrize("radius_m", [R, 0.1, 0.25])
def test_clearance_from_a_lattice_wall_is_the_same_on_all_four_sides(scene_kit, radius_m):
    box = (40, 30, 42, 50)
    g = grid()
    td = compute_topdown(box_scene(scene_kit, [box]), TopDownConfig(agent_radius_m=radius_m), grid=g)
    got = wall_clearances(td, g, box)
    want = expected_clearance_m(radius_m, 0.0)
    for side, d in got.items():
        assert d == pytest.approx(want, abs=1e-9), f"{side}: {d:.3f} m from the face, want {want:.3f}"
    assert want >= radius_m and want - radius_m <= C
    if radius_m == R:
        assert want == pytest.approx(0.225)
    # and from the floor's edge (a lattice-aligned slab), the same on all four sides
    lo, hi = (-4, -4), (100, 80)
    r_mid, c_mid = g.cell_index(np.array([m(70), m(70)]))
    xs = g.cell_center_m(np.full(SHAPE[1], r_mid), np.arange(SHAPE[1]))[:, 0]
    ys = g.cell_center_m(np.arange(SHAPE[0]), np.full(SHAPE[0], c_mid))[:, 1]
    edge = {
        "-x": first_free_m(td.traversable[r_mid], xs, m(lo[0]), +1),
        "+x": first_free_m(td.traversable[r_mid], xs, m(hi[0]), -1),
        "-y": first_free_m(td.traversable[:, c_mid], ys, m(lo[1]), +1),
        "+y": first_free_m(td.traversable[:, c_mid], ys, m(hi[1]), -1),
    }
    for side, d in edge.items():
        assert d == pytest.approx(want, abs=1e-9), f"floor edge {side}: {d:.3f} m"


@pytest.mark.parametrize("seed", range(5))
def test_clearance_at_sub_cell_offsets(scene_kit, seed):
    """Each face keeps the lattice clearance plus the part of its cell in front of it; a
    box with the same offset on opposite sides keeps the same clearance on both."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.05, 0.95, size=2)
    box = (40 + f[0], 30 + f[1], 45 - f[0], 50 - f[1])
    g = grid()
    td = compute_topdown(box_scene(scene_kit, [box]), grid=g)
    got = wall_clearances(td, g, box)
    phi = {"-x": f[0], "+x": f[0], "-y": f[1], "+y": f[1]}  # the cell part in front of each face
    for side, d in got.items():
        assert d == pytest.approx(expected_clearance_m(R, phi[side]), abs=1e-9), side
    assert got["-x"] == pytest.approx(got["+x"], abs=1e-9) and got["-y"] == pytest.approx(got["+y"], abs=1e-9)
    # the agent's disc never reaches a face
    assert min(got.values()) >= R


def mirrored(boxes, lx, ly):
    """Boxes mirrored about the lattice lines x = lx and y = ly (world cells)."""
    return [(2 * lx - u1, 2 * ly - v1, 2 * lx - u0, 2 * ly - v0) for u0, v0, u1, v1 in boxes]


@pytest.mark.parametrize("seed", range(4))
def test_maps_mirror_with_the_scene(scene_kit, seed):
    """The half-open rule has no preferred side: a scene mirrored about lattice lines gives
    mirrored maps (floor, obstacle, traversable), boundary faces or not."""
    rng = np.random.default_rng(200 + seed)
    boxes = random_boxes(rng, 5, lattice_share=0.5)
    floor = (-4.0, -4.0, 100.0, 80.0)
    lx, ly = ORG + SHAPE[1] // 2, ORG + SHAPE[0] // 2  # the grid's centre lines
    g = grid()
    a = compute_topdown(box_scene(scene_kit, boxes, floor=floor), grid=g)
    b = compute_topdown(box_scene(scene_kit, mirrored(boxes, lx, ly), floor=mirrored([floor], lx, ly)[0]), grid=g)
    for name in ("floor", "obstacle", "traversable"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name)[::-1, ::-1], err_msg=name)


def test_maps_transpose_with_the_scene(scene_kit):
    """The same rule in x and y: swapping the axes of the scene transposes the maps."""
    boxes = [(20, 20, 22, 40), (30.5, 10, 31, 22.25), (50, 50, 53.75, 51)]
    swap = [(v0, u0, v1, u1) for u0, v0, u1, v1 in boxes]
    g = GridSpec((ORG * C, ORG * C), (120, 120), C)
    a = compute_topdown(box_scene(scene_kit, boxes, floor=(-4, -4, 100, 100)), grid=g)
    b = compute_topdown(box_scene(scene_kit, swap, floor=(-4, -4, 100, 100)), grid=g)
    for name in ("floor", "obstacle", "traversable"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name).T, err_msg=name)


# --------------------------------------------------------------------------- rooms and doors


def test_room_polygons_follow_the_half_open_rule():
    g = grid()
    rect = [(10, 10), (30, 10), (30, 25), (10, 25)]
    np.testing.assert_array_equal(rasterize_polygon(np.array(rect, float) * C, g), ref_box(10, 10, 30, 25))
    off = [(10.3, 10.5), (29.2, 10.5), (29.2, 25.0), (10.3, 25.0)]
    np.testing.assert_array_equal(rasterize_polygon(np.array(off, float) * C, g), ref_box(10.3, 10.5, 29.2, 25.0))
    # a concave L whose inner corner (the notch's +x / +y facing sides) lies on lattice lines,
    # wound either way
    ell = [(40, 10), (70, 10), (70, 25), (55, 25), (55, 45), (40, 45)]
    want = ref_box(40, 10, 70, 25) | ref_box(40, 25, 55, 45)
    for poly in (ell, ell[::-1]):
        np.testing.assert_array_equal(rasterize_polygon(np.array(poly, float) * C, g), want)
    ell_off = [(40.5, 10.25), (70.5, 10.25), (70.5, 25.75), (55.5, 25.75), (55.5, 45.5), (40.5, 45.5)]
    want = ref_box(40.5, 10.25, 70.5, 25.75) | ref_box(40.5, 25.75, 55.5, 45.5)
    np.testing.assert_array_equal(rasterize_polygon(np.array(ell_off, float) * C, g), want)
    # labels: later polygons win, a repeated closing vertex is harmless, the rest is -1
    labels = polygon_labels([np.array(rect, float) * C, np.array(rect + [rect[0]], float) * C + C], g)
    np.testing.assert_array_equal(labels == 1, ref_box(11, 11, 31, 26))
    np.testing.assert_array_equal(labels == 0, ref_box(10, 10, 30, 25) & ~ref_box(11, 11, 31, 26))
    assert (labels[~(ref_box(10, 10, 30, 25) | ref_box(11, 11, 31, 26))] == -1).all()


def test_rooms_and_doors_of_a_scene(scene_kit):
    kit = scene_kit()
    kit.floor(0.0, 0.0, m(60), m(40))
    kit.room([(m(2), m(2)), (m(30), m(2)), (m(30), m(38)), (m(2), m(38))], "kitchen")
    kit.room([(m(32), m(2)), (m(58), m(2)), (m(58), m(38)), (m(32), m(38))], "hall")
    kit.door([(m(30), m(10)), (m(32), m(10)), (m(32), m(20)), (m(30), m(20))])
    td = compute_topdown(kit.build(), grid=grid())
    np.testing.assert_array_equal(td.room_ids == 0, ref_box(2, 2, 30, 38))
    np.testing.assert_array_equal(td.room_ids == 1, ref_box(32, 2, 58, 38))
    np.testing.assert_array_equal(td.door_ids == 0, ref_box(30, 10, 32, 20))
    assert not ((td.room_ids >= 0) & (td.door_ids >= 0)).any()  # they only touch


def test_a_polygon_beyond_the_fixed_point_range_is_refused():
    g = grid()
    far = np.array([[[0.0, 0.0, 0.5], [4000.0, 0.0, 0.5], [0.0, 1.0, 0.5]]])  # 80,000 cells away
    with pytest.raises(ValueError, match="cells from the origin"):
        rasterize_triangles(far, g)
    with pytest.raises(ValueError, match="cells from the origin"):
        rasterize_polygon(far[0, :, :2], g)
