"""Top-down ground truth of a Scene at 5 cm cells: floor, obstacles, traversable, footprints.

One code path for procedural houses and imported scans: everything is rasterised from the
labelled mesh (plus the room and door polygons of the description). Grid convention:
cell (row, col) covers world x in [ox + col*c, ox + (col+1)*c) and y in
[oy + row*c, oy + (row+1)*c); rows grow with +y. Grid origins are snapped to multiples of
the cell size, so any two grids of the same cell size differ by a whole number of cells
and a crop between them never resamples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from datagen.spec import SPEC
from datagen.world.categories import LABEL_CEILING, NUM_SEMANTIC
from datagen.world.scene import Scene

_SHIFT_BITS = 4  # cv2 sub-pixel precision: coordinates in 1/16 cell
_SHIFT = float(1 << _SHIFT_BITS)


@dataclass(frozen=True)
class TopDownConfig:
    """The numbers the top-down maps use (datagen.spec's, and the floor test's own)."""

    cell_size_m: float = SPEC.map.cell_size_m
    obstacle_min_height_m: float = SPEC.map.obstacle_min_height_m  # the mapper's band ...
    obstacle_max_height_m: float = SPEC.obstacle_max_height_m  # ... up to camera height + 0.01 m
    agent_radius_m: float = SPEC.agent.radius_m
    floor_max_height_m: float = 0.15  # an upward face lower than this is walkable floor
    floor_min_normal_z: float = 0.9  # ... if it is this close to horizontal
    margin_m: float = 0.5  # empty border around the scene in the grid

    def __post_init__(self) -> None:
        if self.cell_size_m <= 0:
            raise ValueError(f"cell_size_m must be > 0, got {self.cell_size_m}")
        if not 0 <= self.obstacle_min_height_m < self.obstacle_max_height_m:
            raise ValueError(
                "need 0 <= obstacle_min_height_m < obstacle_max_height_m, got "
                f"{self.obstacle_min_height_m}, {self.obstacle_max_height_m}"
            )
        if self.agent_radius_m < 0:
            raise ValueError(f"agent_radius_m must be >= 0, got {self.agent_radius_m}")
        if self.floor_max_height_m >= self.obstacle_min_height_m:
            raise ValueError("floor_max_height_m must lie below obstacle_min_height_m")
        if not 0 < self.floor_min_normal_z <= 1:
            raise ValueError(f"floor_min_normal_z must be in (0, 1], got {self.floor_min_normal_z}")
        if self.margin_m < 0:
            raise ValueError(f"margin_m must be >= 0, got {self.margin_m}")

    @property
    def agent_radius_cells(self) -> float:
        """Dilation radius in cells, measured between cell centres: half a cell is added so
        that the clearance from the agent's centre to an obstacle's edge is its radius."""
        return self.agent_radius_m / self.cell_size_m + 0.5


@dataclass(frozen=True)
class GridSpec:
    """A world-aligned raster: origin (lower-left corner of cell (0, 0)), shape, cell size."""

    origin_xy_m: tuple[float, float]
    shape: tuple[int, int]  # (rows along y, cols along x)
    cell_size_m: float

    @classmethod
    def covering(cls, min_xy_m, max_xy_m, cell_size_m: float, margin_m: float = 0.0) -> GridSpec:
        """The lattice-aligned grid that covers a box plus a margin."""
        lo = np.floor((np.asarray(min_xy_m, float) - margin_m) / cell_size_m).astype(int)
        hi = np.ceil((np.asarray(max_xy_m, float) + margin_m) / cell_size_m).astype(int)
        return cls(
            origin_xy_m=(float(lo[0] * cell_size_m), float(lo[1] * cell_size_m)),
            shape=(int(hi[1] - lo[1]), int(hi[0] - lo[0])),
            cell_size_m=cell_size_m,
        )

    def to_cell(self, xy_m) -> np.ndarray:
        """Continuous (col, row) coordinates of world points, in cells (cell centres at +0.5)."""
        xy = np.asarray(xy_m, dtype=float)
        return (xy - np.asarray(self.origin_xy_m)) / self.cell_size_m

    def cell_index(self, xy_m) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer indices of the cells containing world points."""
        cr = np.floor(self.to_cell(xy_m)).astype(int)
        return cr[..., 1], cr[..., 0]

    def offset_in(self, other: GridSpec) -> tuple[int, int]:
        """(rows, cols) from `other`'s origin to this grid's, in whole cells of the same
        size (both grids lattice-aligned): cell (r, c) here is (r + rows, c + cols) there."""
        c = self.cell_size_m
        return (int(round((self.origin_xy_m[1] - other.origin_xy_m[1]) / c)),
                int(round((self.origin_xy_m[0] - other.origin_xy_m[0]) / c)))

    def cell_center_m(self, row, col) -> np.ndarray:
        """World (x, y) of cell centres."""
        ox, oy = self.origin_xy_m
        c = self.cell_size_m
        return np.stack([ox + (np.asarray(col) + 0.5) * c, oy + (np.asarray(row) + 0.5) * c], -1)


@dataclass
class TopDownMaps:
    """Top-down ground truth of one scene (all arrays (rows, cols) on `grid`)."""

    grid: GridSpec
    floor: np.ndarray  # bool: walkable floor surface
    obstacle: np.ndarray  # bool: geometry inside the obstacle height band
    traversable: np.ndarray  # bool: where the agent's centre may be (one connected piece)
    island_cells: int  # free cells cut off from the main piece (dropped from traversable)
    semantic: np.ndarray  # (15, rows, cols) bool: footprint of each category, any height
    room_ids: np.ndarray  # int16: room index or -1
    door_ids: np.ndarray  # int16: door index or -1
    agent_radius_cells: float  # the dilation `traversable` was made with

    @property
    def free(self) -> np.ndarray:
        """Floor that is not an obstacle (the agent may not fit everywhere in it)."""
        return self.floor & ~self.obstacle


def disk_kernel(radius_cells: float) -> np.ndarray:
    """uint8 kernel of the cells whose centre lies within radius_cells of the centre cell."""
    r = int(math.floor(radius_cells))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return ((xx * xx + yy * yy) <= radius_cells * radius_cells).astype(np.uint8)


def _clip_polygons(poly: np.ndarray, z_plane: float, keep_above: bool) -> tuple[np.ndarray, np.ndarray]:
    """Sutherland-Hodgman clip of a batch of convex polygons against a horizontal plane.

    `poly` is (T, N, 3), each polygon padded by repeating its last vertex (zero-length edges
    are harmless to the algorithm). Returns (T', N', 3) in the same convention and the
    boolean mask of the input polygons that survive (the others vanish).
    """
    n = poly.shape[1]
    s = poly[..., 2] - z_plane
    if not keep_above:
        s = -s
    inside = s >= 0
    p, q = poly, np.roll(poly, -1, axis=1)
    sp, sq = s, np.roll(s, -1, axis=1)
    inp, inq = inside, np.roll(inside, -1, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(inp != inq, sp / (sp - sq), 0.0)
    crossing = p + t[..., None] * (q - p)
    # per edge: [crossing point if the edge crosses, q if q is inside]
    cand = np.stack([crossing, q], axis=2).reshape(len(poly), 2 * n, 3)
    valid = np.stack([inp != inq, inq], axis=2).reshape(len(poly), 2 * n)
    count = valid.sum(1)
    keep = count > 0
    cand, valid, count = cand[keep], valid[keep], count[keep]
    if len(cand) == 0:
        return np.zeros((0, 3, 3)), keep
    order = np.argsort(~valid, axis=1, kind="stable")
    cand = np.take_along_axis(cand, order[..., None], axis=1)
    m = int(count.max())
    cand = cand[:, :m]
    pad = np.arange(m)[None, :] >= count[:, None]
    last = cand[np.arange(len(cand)), count - 1]
    cand[pad] = np.broadcast_to(last[:, None, :], cand.shape)[pad]
    return cand, keep


def rasterize_triangles(
    triangles: np.ndarray,
    grid: GridSpec,
    z_min_m: float | None = None,
    z_max_m: float | None = None,
    outline: bool = True,
) -> np.ndarray:
    """Cells touched by the parts of (T, 3, 3) triangles between z_min_m and z_max_m.

    Each clipped triangle is projected to the floor plane and filled; with `outline` its
    edges are also drawn, so that vertical faces (walls, whose projection has no area)
    mark the cells they stand on.
    """
    mask = np.zeros(grid.shape, dtype=np.uint8)
    poly = np.asarray(triangles, dtype=float)
    if z_min_m is not None and len(poly):
        z = poly[..., 2]
        poly = poly[z.max(1) >= z_min_m]
        poly = _clip_polygons(poly, z_min_m, keep_above=True)[0]
    if z_max_m is not None and len(poly):
        z = poly[..., 2]
        poly = poly[z.min(1) <= z_max_m]
        poly = _clip_polygons(poly, z_max_m, keep_above=False)[0]
    if len(poly) == 0:
        return mask.astype(bool)
    # cv2 puts integer coordinates at pixel centres, so shift by half a cell.
    uv = (grid.to_cell(poly[..., :2]) - 0.5) * _SHIFT
    pts = np.round(uv).astype(np.int32)
    lo, hi = pts.min(1), pts.max(1)
    h, w = grid.shape
    on_grid = (hi[:, 0] >= -_SHIFT) & (hi[:, 1] >= -_SHIFT) & (lo[:, 0] <= w * _SHIFT) & (lo[:, 1] <= h * _SHIFT)
    pts = pts[on_grid]
    fill = pts
    if outline:
        cv2.polylines(mask, list(pts), True, 1, 1, cv2.LINE_8, _SHIFT_BITS)
        # polygons thinner than a cell are already covered by their outline
        ext = pts.max(1) - pts.min(1)
        fill = pts[(ext[:, 0] >= _SHIFT) & (ext[:, 1] >= _SHIFT)]
    # fillPoly on several contours XORs their overlaps, so fill one polygon at a time
    for p in fill:
        cv2.fillConvexPoly(mask, p, 1, cv2.LINE_8, _SHIFT_BITS)
    return mask.astype(bool)


def _fill_add(acc: np.ndarray, pts: np.ndarray, values: np.ndarray) -> None:
    """acc += value inside each polygon (cv2 only sets pixels, so fill a patch and add)."""
    h, w = acc.shape
    lo = np.floor(pts.min(1) / _SHIFT).astype(int) - 1
    hi = np.ceil(pts.max(1) / _SHIFT).astype(int) + 2
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w, h])
    for p, v, (c0, r0), (c1, r1) in zip(pts, values, lo, hi):
        if c1 <= c0 or r1 <= r0:
            continue
        patch = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
        off = np.array([c0, r0]) * int(_SHIFT)
        cv2.fillConvexPoly(patch, p - off, 1, cv2.LINE_8, _SHIFT_BITS)
        acc[r0:r1, c0:c1] += v * patch


def solid_interior(triangles: np.ndarray, normals: np.ndarray, grid: GridSpec, z_m: float) -> np.ndarray:
    """Cells whose vertical line at height z_m lies inside a closed solid.

    The winding number below z_m, counted along the vertical: every face below z_m whose
    normal points down is entered (+1) going up, every face whose normal points up is left
    (-1). Inside where the count is positive. Overlapping solids add up correctly, and open
    surfaces (a scan's single-sided floor) never make an inside. This fills the inside of
    walls and furniture whose surfaces the height band would only outline.
    """
    acc = np.zeros(grid.shape, dtype=np.int32)
    nz = np.asarray(normals)[:, 2]
    keep = (np.abs(nz) > 1e-3) & (triangles[..., 2].min(1) < z_m)
    tri, sign = triangles[keep], -np.sign(nz[keep]).astype(np.int32)
    if len(tri) == 0:
        return acc > 0
    # the part of each face below z_m; clipping keeps batch order per surviving polygon
    below = tri[..., 2].max(1) <= z_m
    parts = [(tri[below], sign[below])]
    straddle = ~below
    if straddle.any():
        clipped, kept = _clip_polygons(tri[straddle], z_m, keep_above=False)
        parts.append((clipped, sign[straddle][kept]))
    for poly, sg in parts:
        if len(poly) == 0:
            continue
        pts = np.round((grid.to_cell(poly[..., :2]) - 0.5) * _SHIFT).astype(np.int32)
        _fill_add(acc, pts, sg)
    return acc > 0


def rasterize_polygon(polygon_xy_m: np.ndarray, grid: GridSpec) -> np.ndarray:
    """Cells whose centre lies inside a (possibly concave) 2D polygon."""
    mask = np.zeros(grid.shape, dtype=np.uint8)
    pts = np.round((grid.to_cell(polygon_xy_m) - 0.5) * _SHIFT).astype(np.int32)
    cv2.fillPoly(mask, [pts], 1, cv2.LINE_8, _SHIFT_BITS)
    return mask.astype(bool)


def face_triangles(scene: Scene, faces: np.ndarray | None = None) -> np.ndarray:
    """(T, 3, 3) world coordinates of the selected faces (a boolean mask or indices)."""
    tri = np.asarray(scene.mesh.vertices)[np.asarray(scene.mesh.faces)]
    return tri if faces is None else tri[faces]


def object_footprint(scene: Scene, object_id: int, grid: GridSpec) -> np.ndarray:
    """Cells under any part of one object, at any height."""
    return rasterize_triangles(face_triangles(scene, scene.face_objects == object_id), grid)


def clear_of_obstacles(floor: np.ndarray, obstacle: np.ndarray, radius_cells: float) -> np.ndarray:
    """Floor cells at least the agent's radius from every obstacle and from the floor's edge
    (every piece: where the agent's centre may physically stand)."""
    blocked = (obstacle | ~floor).astype(np.uint8)
    grown = cv2.dilate(blocked, disk_kernel(radius_cells), borderValue=1)
    return grown == 0


def traversable_from(floor: np.ndarray, obstacle: np.ndarray, radius_cells: float) -> tuple[np.ndarray, int]:
    """`clear_of_obstacles` kept to its largest 8-connected piece (the agent's centre may
    pass between two cells that touch at a corner). Returns (traversable, cells in other
    pieces)."""
    free = clear_of_obstacles(floor, obstacle, radius_cells).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=8)
    if n <= 1:
        return np.zeros_like(floor, dtype=bool), 0
    areas = stats[1:, cv2.CC_STAT_AREA]
    main = 1 + int(np.argmax(areas))
    return labels == main, int(areas.sum() - areas.max())


def compute_topdown(scene: Scene, config: TopDownConfig | None = None, grid: GridSpec | None = None) -> TopDownMaps:
    """All top-down maps of a scene. The grid defaults to the scene's bounds plus the margin."""
    cfg = config or TopDownConfig()
    if grid is None:
        b = scene.bounds_m
        grid = GridSpec.covering(b[0, :2], b[1, :2], cfg.cell_size_m, cfg.margin_m)
    tri = face_triangles(scene)
    normals = np.asarray(scene.mesh.face_normals)
    labels = scene.face_labels

    zmax = tri[..., 2].max(1)
    zmin = tri[..., 2].min(1)
    is_floor = (normals[:, 2] >= cfg.floor_min_normal_z) & (zmax <= cfg.floor_max_height_m) & (zmin >= -cfg.floor_max_height_m)
    floor = rasterize_triangles(tri[is_floor], grid, outline=False)
    # The ceiling is never an obstacle, even where a scan's ceiling hangs low.
    band = labels != LABEL_CEILING
    obstacle = rasterize_triangles(tri[band], grid, cfg.obstacle_min_height_m, cfg.obstacle_max_height_m)
    obstacle |= solid_interior(tri[band], normals[band], grid, cfg.obstacle_min_height_m)
    traversable, islands = traversable_from(floor, obstacle, cfg.agent_radius_cells)

    semantic = np.zeros((NUM_SEMANTIC, *grid.shape), dtype=bool)
    for c in np.unique(labels[labels < NUM_SEMANTIC]):
        semantic[c] = rasterize_triangles(tri[labels == c], grid)

    room_ids = np.full(grid.shape, -1, dtype=np.int16)
    for i, room in enumerate(scene.rooms):
        room_ids[rasterize_polygon(room.polygon_xy_m, grid)] = i
    door_ids = np.full(grid.shape, -1, dtype=np.int16)
    for i, door in enumerate(scene.doors):
        door_ids[rasterize_polygon(door.polygon_xy_m, grid)] = i
    return TopDownMaps(grid, floor, obstacle, traversable, islands, semantic, room_ids, door_ids, cfg.agent_radius_cells)
