"""Placing objects in one rectangular room: against walls, in corners, on surfaces.

`RoomPlacer` keeps the footprints already taken and the keep-out zones in front of doors,
and answers "where can this go" by seeded rejection sampling. Every placement is a
tendency: when nothing fits, the object is simply left out.
"""

from __future__ import annotations

import numpy as np

from datagen.world.furniture import KINDS, footprint_corners, sample_size, surface_heights_m, world_bbox
from datagen.world.scene import SceneObject

# Yaw that turns an object's back (-y local) to each wall: south, north, west, east.
WALL_YAW_DEG = {"S": 0.0, "N": 180.0, "W": -90.0, "E": 90.0}
OPPOSITE = {"S": "N", "N": "S", "W": "E", "E": "W"}


class RoomPlacer:
    """Placement state of one room; objects go into the house-wide `objects` list."""

    def __init__(self, room_id, rect_m, keepouts, objects: list[SceneObject], rng: np.random.Generator, attempts: int = 30,
                 caps: dict[str, int] | None = None):
        self.room_id = room_id
        # instances of a category still allowed in the house (shared by its rooms); None: no limit
        self.caps = caps
        self.x0, self.y0, self.x1, self.y1 = rect_m
        self.keepouts = list(keepouts)  # (xmin, ymin, xmax, ymax)
        self.taken: dict[int, tuple[float, float, float, float]] = {}
        self.on_surface: dict[int, list[tuple[float, float, float, float]]] = {}
        self.objects = objects
        self.rng = rng
        self.attempts = attempts

    # -- geometry helpers -------------------------------------------------------------
    def wall_span(self, side: str) -> tuple[float, float]:
        return (self.x0, self.x1) if side in "SN" else (self.y0, self.y1)

    def wall_pose(self, side: str, along_m: float, depth_m: float, gap_m: float = 0.0) -> tuple[float, float]:
        """Centre (x, y) of an object of depth_m whose back is gap_m off the given wall."""
        off = depth_m / 2 + gap_m
        return {
            "S": (along_m, self.y0 + off),
            "N": (along_m, self.y1 - off),
            "W": (self.x0 + off, along_m),
            "E": (self.x1 - off, along_m),
        }[side]

    def fits(self, pos_xy, yaw_deg, size_m, margin_m=0.05, ignore=(), keepouts=True) -> bool:
        c = footprint_corners(pos_xy, yaw_deg, size_m)
        lo, hi = c.min(0), c.max(0)
        if lo[0] < self.x0 - 1e-6 or lo[1] < self.y0 - 1e-6 or hi[0] > self.x1 + 1e-6 or hi[1] > self.y1 + 1e-6:
            return False
        boxes = [b for k, b in self.taken.items() if k not in ignore]
        if keepouts:
            boxes += self.keepouts
        for bx0, by0, bx1, by1 in boxes:
            if lo[0] < bx1 + margin_m and hi[0] > bx0 - margin_m and lo[1] < by1 + margin_m and hi[1] > by0 - margin_m:
                return False
        return True

    def allows(self, kind: str) -> bool:
        """Whether the house may hold one more object of this kind's category."""
        category = KINDS[kind].category
        return self.caps is None or category not in self.caps or self.caps[category] > 0

    # -- adding objects ---------------------------------------------------------------
    def add(self, kind, pos_xyz, yaw_deg, size_m, support_id=None, occupy=True) -> int:
        """Records an object (callers check `allows` first when the house has caps)."""
        oid = len(self.objects)
        category = KINDS[kind].category
        if self.caps is not None and category in self.caps:
            if self.caps[category] <= 0:
                raise RuntimeError(f"room {self.room_id}: no {category!r} left in the house's caps, adding {kind!r}")
            self.caps[category] -= 1
        lo, hi = world_bbox(pos_xyz, yaw_deg, size_m)
        self.objects.append(
            SceneObject(
                object_id=oid, kind=kind, category=KINDS[kind].category, room_id=self.room_id,
                position_m=tuple(float(v) for v in pos_xyz), yaw_deg=float(yaw_deg),
                size_m=tuple(float(v) for v in size_m), bbox_min_m=lo, bbox_max_m=hi, support_id=support_id,
            )
        )
        if occupy:
            self.taken[oid] = (lo[0], lo[1], hi[0], hi[1])
        return oid

    def against_wall(self, kind, side=None, along_m=None, size_m=None, gap_m=0.0, jitter_m=0.3) -> int | None:
        """An object with its back to a wall; along_m is a preferred position on that wall."""
        if not self.allows(kind):
            return None
        size = size_m or sample_size(kind, self.rng)
        for _ in range(self.attempts):
            s = side or str(self.rng.choice(list(WALL_YAW_DEG)))
            lo, hi = self.wall_span(s)
            if hi - lo < size[0]:
                continue
            if along_m is None:
                a = self.rng.uniform(lo + size[0] / 2, hi - size[0] / 2)
            else:
                a = float(np.clip(along_m + self.rng.normal(0, jitter_m), lo + size[0] / 2, hi - size[0] / 2))
            xy = self.wall_pose(s, a, size[1], gap_m)
            yaw = WALL_YAW_DEG[s]
            if self.fits(xy, yaw, size):
                return self.add(kind, (*xy, 0.0), yaw, size)
        return None

    def anywhere(self, kind, size_m=None, center_xy=None, spread_m=0.5, yaw_deg=None, margin_m=0.3, ignore=()) -> int | None:
        """An object free in the room (near center_xy if given), keeping a walkway around it."""
        if not self.allows(kind):
            return None
        size = size_m or sample_size(kind, self.rng)
        for _ in range(self.attempts):
            if center_xy is None:
                xy = (self.rng.uniform(self.x0, self.x1), self.rng.uniform(self.y0, self.y1))
            else:
                xy = tuple(np.asarray(center_xy) + self.rng.normal(0, spread_m, 2))
            yaw = float(self.rng.uniform(0, 360)) if yaw_deg is None else yaw_deg
            if self.fits(xy, yaw, size, margin_m, ignore=ignore):
                return self.add(kind, (*xy, 0.0), yaw, size)
        return None

    def in_corner(self, kind, size_m=None) -> int | None:
        if not self.allows(kind):
            return None
        size = size_m or sample_size(kind, self.rng)
        corners = [(self.x0, self.y0), (self.x1, self.y0), (self.x0, self.y1), (self.x1, self.y1)]
        for k in self.rng.permutation(4):
            cx, cy = corners[k]
            dx = size[0] / 2 + 0.05
            xy = (cx + dx if cx == self.x0 else cx - dx, cy + dx if cy == self.y0 else cy - dx)
            if self.fits(xy, 0.0, size):
                return self.add(kind, (*xy, 0.0), float(self.rng.uniform(0, 90)), size)
        return None

    def on_wall(self, kind, z_m, side=None, along_m=None) -> int | None:
        """A wall-mounted object (tv, clock); it takes no floor space."""
        if not self.allows(kind):
            return None
        size = sample_size(kind, self.rng)
        for _ in range(self.attempts):
            s = side or str(self.rng.choice(list(WALL_YAW_DEG)))
            lo, hi = self.wall_span(s)
            if hi - lo < size[0] + 0.2:
                continue
            a = self.rng.uniform(lo + size[0] / 2, hi - size[0] / 2) if along_m is None else float(
                np.clip(along_m + self.rng.normal(0, 0.2), lo + size[0] / 2, hi - size[0] / 2)
            )
            xy = self.wall_pose(s, a, size[1], 0.005)
            # not over a door opening, nor behind furniture that reaches up to it
            low = {k for k in self.taken if self.objects[k].bbox_max_m[2] < z_m - 0.05}
            if self.fits(xy, WALL_YAW_DEG[s], size, 0.05, ignore=low):
                return self.add(kind, (*xy, z_m), WALL_YAW_DEG[s], size, occupy=False)
        return None

    def on_top(self, support_id: int, kind: str, surface: int | None = None) -> int | None:
        """A small object standing on a surface of another object, recorded as its support."""
        if not self.allows(kind):
            return None
        sup = self.objects[support_id]
        heights = surface_heights_m(sup)
        if not heights:
            return None
        size = sample_size(kind, self.rng)
        spacing = sup.size_m[2] / max(len(heights), 1)
        taken = self.on_surface.setdefault(support_id, [])
        rot = np.deg2rad(sup.yaw_deg)
        c, s = np.cos(rot), np.sin(rot)
        for _ in range(self.attempts):
            k = int(self.rng.integers(len(heights))) if surface is None else surface
            if k < len(heights) - 1 and size[2] > spacing - 0.05:
                continue  # does not fit under the next shelf board
            hx, hy = sup.size_m[0] / 2 - size[0] / 2 - 0.02, sup.size_m[1] / 2 - size[1] / 2 - 0.02
            if hx <= 0 or hy <= 0:
                return None
            lx, ly = self.rng.uniform(-hx, hx), self.rng.uniform(-hy, hy)
            box = (lx - size[0] / 2, ly - size[1] / 2, lx + size[0] / 2, ly + size[1] / 2, k)
            if any(b[4] == k and box[0] < b[2] and box[2] > b[0] and box[1] < b[3] and box[3] > b[1] for b in taken):
                continue
            taken.append(box)
            x = sup.position_m[0] + c * lx - s * ly
            y = sup.position_m[1] + s * lx + c * ly
            # small things sit at any angle; screens face the room like their support
            spread = 2.0 if KINDS[kind].category == "tv" else 15.0
            yaw = sup.yaw_deg + float(self.rng.normal(0, spread))
            return self.add(kind, (x, y, heights[k]), yaw, size, support_id=support_id, occupy=False)
        return None

    def maybe_on_top(self, support_id, p_by_kind: dict[str, float], max_each: int = 3) -> None:
        """For each kind, with its probability, 1..max_each of it on the support."""
        for kind, p in p_by_kind.items():
            if self.rng.random() < p:
                for _ in range(int(self.rng.integers(1, max_each + 1))):
                    self.on_top(support_id, kind)
