"""SemExp-style semantic mapper: depth + semantics + pose -> the 17-channel top-down map.

    mapper = SemanticMapper(MapperConfig())
    mapper.reset(start_pose)
    mapper.update(obs.depth_m, obs.semantic, obs.pose)     # every step
    local = mapper.local_map                               # (17, 240, 240) bool

Channels (datagen.world.categories.MAP_CHANNELS): obstacle, explored, then the 15 categories.
Each valid depth pixel becomes a world point by the pinhole model (datagen/world/camera.py) and
the pose; points in the height band 0.25 m .. camera height + 0.01 m mark the obstacle
channel and, when labelled, their category's channel; every valid point marks explored
(its floor projection; a 5 x 5 closing fills the gaps between far floor samples of one
frame). Points go straight into cells, with no spatial-transformer warp. Beside the 17
channels the mapper keeps `tall`: the cells hit by a band point at or above
`tall_min_height_m` (0.8 m). Walls and tall furniture are tall, the things small objects
stand on (a tv stand, a table, a nightstand: at most 0.77 m in the world) are not; the
navigator uses it to tell a goal object's support from the wall behind it.

Map frame: aligned with the world axes (the agent knows its heading, as with a compass),
so a ground-truth map is a plain crop. The global map (480 x 480, 24 m) is placed on the
world's 5 cm lattice with the agent's start in its centre cell (240, 240); the local map
(240 x 240) is a window of it around the agent, re-centred on reset and every 25 steps,
and shifted to stay inside the global map. Cell convention as datagen.world.topdown.GridSpec:
(row, col), rows grow with +y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from datagen.spec import SPEC
from datagen.world.camera import CameraConfig, Pose, camera_to_world
from datagen.world.categories import NUM_MAP_CHANNELS, NUM_SEMANTIC
from datagen.world.topdown import GridSpec

OBSTACLE, EXPLORED = 0, 1  # channel indices; categories follow from channel 2


@dataclass(frozen=True)
class MapperConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    cell_size_m: float = SPEC.map.cell_size_m
    global_size_cells: int = SPEC.map.global_size_cells
    local_size_cells: int = SPEC.map.local_size_cells
    recenter_every_steps: int = SPEC.map.recenter_every_steps
    obstacle_min_height_m: float = SPEC.map.obstacle_min_height_m
    obstacle_above_camera_m: float = SPEC.map.obstacle_above_camera_m  # the band ends this far above the camera
    explored_closing_cells: int = 5
    tall_min_height_m: float = 0.8  # band points this high mark `tall` (see the module doc)

    def __post_init__(self) -> None:
        if self.cell_size_m <= 0:
            raise ValueError(f"cell_size_m must be > 0, got {self.cell_size_m}")
        if not 0 < self.local_size_cells <= self.global_size_cells:
            raise ValueError(
                f"need 0 < local_size_cells <= global_size_cells, got {self.local_size_cells}, {self.global_size_cells}"
            )
        if self.recenter_every_steps < 1:
            raise ValueError(f"recenter_every_steps must be >= 1, got {self.recenter_every_steps}")
        if not 0 <= self.obstacle_min_height_m < self.obstacle_max_height_m:
            raise ValueError("obstacle_min_height_m must lie below camera height + obstacle_above_camera_m")
        if not self.obstacle_min_height_m <= self.tall_min_height_m <= self.obstacle_max_height_m:
            raise ValueError(
                f"tall_min_height_m {self.tall_min_height_m} must lie in the band "
                f"{self.obstacle_min_height_m}..{self.obstacle_max_height_m} m"
            )
        if self.explored_closing_cells < 1:
            raise ValueError(f"explored_closing_cells must be >= 1, got {self.explored_closing_cells}")

    @property
    def obstacle_max_height_m(self) -> float:
        return self.camera.height_m + self.obstacle_above_camera_m

    @property
    def semantic_band_m(self) -> tuple[float, float]:
        """(low, high) metres above the floor: the band whose points mark obstacles and
        semantics (what a goal must reach into to be findable)."""
        return (self.obstacle_min_height_m, self.obstacle_max_height_m)


class SemanticMapper:
    def __init__(self, config: MapperConfig | None = None):
        self.config = config or MapperConfig()
        n = self.config.global_size_cells
        self.global_map = np.zeros((NUM_MAP_CHANNELS, n, n), dtype=bool)
        self.tall = np.zeros((n, n), dtype=bool)
        self.grid = GridSpec((0.0, 0.0), (n, n), self.config.cell_size_m)
        self.local_origin_rc = (0, 0)
        self.steps = 0
        # (r0, r1, c0, c1), inclusive: the box of the explored cells (mask_bbox of the
        # explored channel), kept as frames come in; None before any
        self.explored_box: tuple[int, int, int, int] | None = None
        k = self.config.explored_closing_cells
        self._close = np.ones((k, k), np.uint8)

    # -- frames -------------------------------------------------------------------------
    def reset(self, start_pose: Pose) -> None:
        """Clear the map and put the start pose in the centre cell of the global map."""
        cfg = self.config
        c = cfg.cell_size_m
        half = cfg.global_size_cells // 2
        col0 = math.floor(start_pose.x_m / c) - half
        row0 = math.floor(start_pose.y_m / c) - half
        grid = GridSpec((col0 * c, row0 * c), (cfg.global_size_cells,) * 2, c)
        # floor(x / c) and the grid's floor((x - origin) / c) can round apart on a lattice
        # line; shift by whole cells so that the grid itself puts the start in the centre
        r, q = grid.cell_index(np.array([start_pose.x_m, start_pose.y_m]))
        col0, row0 = col0 + int(q) - half, row0 + int(r) - half
        self.grid = GridSpec((col0 * c, row0 * c), (cfg.global_size_cells,) * 2, c)
        self.global_map[:] = False
        self.tall[:] = False
        self.explored_box = None
        self.steps = 0
        self.recenter(start_pose)

    def recenter(self, pose: Pose) -> None:
        """Move the local window so the agent is at its centre, inside the global map."""
        cfg = self.config
        r, c = self.agent_cell(pose)
        hi = cfg.global_size_cells - cfg.local_size_cells
        half = cfg.local_size_cells // 2
        self.local_origin_rc = (int(np.clip(r - half, 0, hi)), int(np.clip(c - half, 0, hi)))

    def agent_cell(self, pose: Pose) -> tuple[int, int]:
        """(row, col) of the global-map cell under the agent."""
        r, c = self.grid.cell_index(np.array([pose.x_m, pose.y_m]))
        return int(r), int(c)

    @property
    def global_extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the global map in world metres (set by reset)."""
        (ox, oy), (rows, cols), c = self.grid.origin_xy_m, self.grid.shape, self.config.cell_size_m
        return ox, ox + cols * c, oy, oy + rows * c

    def in_global_map(self, pose: Pose) -> bool:
        """Whether the agent's cell at `pose` lies inside the global map."""
        col, row = self.grid.to_cell(np.array([pose.x_m, pose.y_m]))  # floats: no int overflow far away
        rows, cols = self.grid.shape
        return bool(0 <= row < rows and 0 <= col < cols)

    def agent_rc(self, pose: Pose) -> tuple[float, float]:
        """Continuous (row, col) of the agent in the global map (cell centres at +0.5)."""
        cr = self.grid.to_cell(np.array([pose.x_m, pose.y_m]))
        return float(cr[1]), float(cr[0])

    def agent_local_rc(self, pose: Pose) -> np.ndarray:
        """Continuous (row, col) of the agent in the local map (cell centres at +0.5)."""
        r, c = self.agent_rc(pose)
        return np.array([r - self.local_origin_rc[0], c - self.local_origin_rc[1]])

    @property
    def local_map(self) -> np.ndarray:
        r0, c0 = self.local_origin_rc
        n = self.config.local_size_cells
        return self.global_map[:, r0 : r0 + n, c0 : c0 + n]

    @property
    def local_grid(self) -> GridSpec:
        c = self.config.cell_size_m
        ox, oy = self.grid.origin_xy_m
        r0, c0 = self.local_origin_rc
        n = self.config.local_size_cells
        return GridSpec((ox + c0 * c, oy + r0 * c), (n, n), c)

    def update(self, depth_m: np.ndarray, semantic: np.ndarray, pose: Pose) -> None:
        """Project one frame (rendered at the camera's map stride) into the global map, then
        count the step and re-centre the local window every `recenter_every_steps`."""
        self.project(depth_m, semantic, pose)
        self.steps += 1
        if self.steps % self.config.recenter_every_steps == 0:
            self.recenter(pose)

    def project(self, depth_m: np.ndarray, semantic: np.ndarray, pose: Pose) -> None:
        cfg = self.config
        cam = cfg.camera
        shape = np.shape(depth_m)
        fits = len(shape) == 2 and 0 < shape[1] <= cam.width_px and cam.width_px % shape[1] == 0
        stride = cam.width_px // shape[1] if fits else 0
        if not fits or shape != (cam.height_px // stride, cam.width_px // stride) or np.shape(semantic) != shape:
            raise ValueError(
                f"frame of shape depth {depth_m.shape}, semantic {semantic.shape} does not match "
                f"the camera's {cam.width_px} x {cam.height_px} at any stride"
            )
        valid = (depth_m >= cam.min_depth_m) & (depth_m <= cam.max_depth_m)
        pix = np.flatnonzero(valid)
        # the world points of the valid pixels only (depth_to_points, restricted)
        R, t = camera_to_world(pose, cam)
        pts = (cam.camera_rays(stride).reshape(-1, 3)[pix] * depth_m.reshape(-1)[pix, None]) @ R.T + t
        sem = semantic.reshape(-1)[pix]
        n = cfg.global_size_cells
        col = np.floor((pts[:, 0] - self.grid.origin_xy_m[0]) / cfg.cell_size_m).astype(np.int64)
        row = np.floor((pts[:, 1] - self.grid.origin_xy_m[1]) / cfg.cell_size_m).astype(np.int64)
        inside = (row >= 0) & (row < n) & (col >= 0) & (col < n)
        row, col, z, sem, pix = row[inside], col[inside], pts[inside, 2], sem[inside], pix[inside]
        # explored: this frame's floor projection, small gaps closed, OR-ed into the map;
        # on the frame's bounding box only (a step costs the same in any size of map)
        if len(row):
            r0, r1 = max(int(row.min()) - 3, 0), min(int(row.max()) + 4, n)
            c0, c1 = max(int(col.min()) - 3, 0), min(int(col.max()) + 4, n)
            frame = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
            frame[row - r0, col - c0] = 1
            frame = cv2.morphologyEx(frame, cv2.MORPH_CLOSE, self._close)
            self.global_map[EXPLORED, r0:r1, c0:c1] |= frame.astype(bool)
            x, y, w, h = cv2.boundingRect(frame)
            if w:
                box = (r0 + y, r0 + y + h - 1, c0 + x, c0 + x + w - 1)
                e = self.explored_box
                self.explored_box = box if e is None else (min(e[0], box[0]), max(e[1], box[1]), min(e[2], box[2]), max(e[3], box[3]))
        band = (z >= cfg.obstacle_min_height_m) & (z <= cfg.obstacle_max_height_m)
        brow, bcol, bpix, bz, bsem = row[band], col[band], pix[band], z[band], sem[band]
        if not (self.global_map.flags.c_contiguous and self.tall.flags.c_contiguous):
            raise RuntimeError("the mapper's global_map and tall must stay C-contiguous (written through flat views)")
        flat = self.global_map.reshape(-1)  # (channel, row, col) -> one index: no 3-D fancy indexing
        cell = brow * n + bcol
        flat[OBSTACLE * n * n + cell] = True
        self.tall.reshape(-1)[cell[bz >= cfg.tall_min_height_m]] = True
        # this frame's band points (global cells and flat pixel indices into the frame):
        # for callers that weigh evidence over frames (the navigator's votes)
        self.last_band = (brow, bcol, bpix)
        lab = (bsem >= 0) & (bsem < NUM_SEMANTIC)
        flat[(2 + bsem[lab].astype(np.int64)) * (n * n) + cell[lab]] = True
