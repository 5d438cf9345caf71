"""Per-episode figures and MP4s of a navigation episode (like figures 5 and 7 of the paper).

Each step becomes one panel row: [RGB frame | semantic map with the agent's path, its
pose and the mid-term goal | predicted distance map for the goal category], with a title
bar on top and a small legend strip below. Pure numpy + OpenCV (a 240x240 map renders in
a few milliseconds), so the evaluator can record every step.

Map orientation: `local_map` rows grow with +y (world up), so every map panel is drawn
flipped vertically, with map row 0 at the BOTTOM of the panel and column 0 at the left.
Continuous (row, col) positions have cell centres at +0.5; headings are counter-clockwise
from +col (so 90 deg points up in the picture).

    from navigator.eval.figures import StepFrame, render_frame, write_mp4, episode_strip
    frames = [StepFrame(step=t, rgb=rgb, local_map=m, agent_rc=(r, c), heading_deg=h,
                        path_rc=path, goal_rc=goal, target_mapped=False, distance_m=dist,
                        goal_category="chair", title=f"Ours-CF  house 3  chair  step {t}")
              for ...]
    write_mp4(frames, Path("out/ep_0003.mp4"), fps=8)
    episode_strip(frames, Path("out/ep_0003_strip.png"), count=4)

The evaluator builds its frames from the navigator's step records instead:
`step_frame(nav.record, obs.rgb, trail)` (navigator/agent/record.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from datagen.world.categories import CATEGORY_COLORS_RGB, NUM_MAP_CHANNELS, SEMANTIC_CATEGORIES
from navigator.agent.record import StepRecord

# Colours (RGB).
UNEXPLORED_COLOR = (255, 255, 255)
EXPLORED_COLOR = (236, 232, 222)
OBSTACLE_COLOR = (110, 110, 110)
PATH_COLOR = (0, 0, 0)
AGENT_COLOR = (0, 0, 255)
AGENT_OUTLINE = (255, 255, 255)
GOAL_COLOR = (255, 0, 0)            # mid-term goal on the frontier: a ring with a cross
TARGET_GOAL_COLOR = (255, 215, 0)   # goal is the target itself: a filled star
HIGHLIGHT_COLOR = (0, 0, 0)         # outline around the goal category's cells
FAR_COLOR = (25, 25, 25)            # inf / NaN distance ("far / unknown")
BACKGROUND = (32, 32, 32)
PLACEHOLDER = (128, 128, 128)
TEXT_COLOR = (255, 255, 255)

DEFAULT_MAX_DISTANCE_M = 10.0
TITLE_H = 28
FOOTER_H = 24
GAP = 4
_FONT = cv2.FONT_HERSHEY_SIMPLEX
# Large furniture first, small objects last so that they stay visible on top.
_DRAW_ORDER = (6, 3, 1, 9, 7, 4, 8, 0, 2, 5, 10, 11, 12, 13, 14)
_SHIFT = 4  # sub-pixel bits for cv2 drawing
_ONE = 1 << _SHIFT


@dataclass(frozen=True)
class StepFrame:
    """One recorded step of an episode (see the module docstring for the map frame)."""

    step: int
    rgb: np.ndarray | None
    local_map: np.ndarray
    agent_rc: tuple[float, float]
    heading_deg: float
    path_rc: np.ndarray
    goal_rc: tuple[int, int] | None
    target_mapped: bool
    distance_m: np.ndarray | None
    goal_category: str
    title: str = ""

    def __post_init__(self) -> None:
        lm = np.asarray(self.local_map)
        if lm.ndim != 3:
            raise ValueError(f"local_map must be (17, S, S), got ndim {lm.ndim} (shape {lm.shape})")
        if lm.shape[0] != NUM_MAP_CHANNELS:
            raise ValueError(f"local_map must have {NUM_MAP_CHANNELS} channels, got shape {lm.shape}")
        if lm.shape[1] != lm.shape[2] or lm.shape[1] < 2:
            raise ValueError(f"local_map must be square (17, S, S) with S >= 2, got shape {lm.shape}")
        object.__setattr__(self, "local_map", lm if lm.dtype == bool else lm != 0)
        size = lm.shape[1]
        if self.rgb is not None:
            rgb = np.asarray(self.rgb)
            if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
                raise ValueError(f"rgb must be (H, W, 3) uint8 or None, got shape {rgb.shape}")
            if rgb.dtype != np.uint8:
                rgb = np.clip(rgb, 0, 255).astype(np.uint8)
            object.__setattr__(self, "rgb", rgb)
        agent = tuple(float(v) for v in np.asarray(self.agent_rc, dtype=float).reshape(-1))
        if len(agent) != 2 or not all(math.isfinite(v) for v in agent):
            raise ValueError(f"agent_rc must be two finite floats (row, col), got {self.agent_rc!r}")
        object.__setattr__(self, "agent_rc", agent)
        if not math.isfinite(float(self.heading_deg)):
            raise ValueError(f"heading_deg must be finite, got {self.heading_deg!r}")
        path = np.zeros((0, 2)) if self.path_rc is None else np.asarray(self.path_rc, dtype=float)
        if path.size == 0:
            path = np.zeros((0, 2))
        if path.ndim != 2 or path.shape[1] != 2:
            raise ValueError(f"path_rc must be (N, 2), got shape {path.shape}")
        object.__setattr__(self, "path_rc", path)
        if self.goal_rc is not None:
            goal = tuple(int(v) for v in np.asarray(self.goal_rc).reshape(-1))
            if len(goal) != 2:
                raise ValueError(f"goal_rc must be (row, col) or None, got {self.goal_rc!r}")
            object.__setattr__(self, "goal_rc", goal)
        if self.distance_m is not None:
            dist = np.asarray(self.distance_m, dtype=np.float32)
            if dist.shape != (size, size):
                raise ValueError(f"distance_m must be ({size}, {size}) like local_map, got shape {dist.shape}")
            object.__setattr__(self, "distance_m", dist)
        if self.goal_category not in SEMANTIC_CATEGORIES:
            raise ValueError(f"goal_category {self.goal_category!r} is not one of {list(SEMANTIC_CATEGORIES)}")


def step_frame(record: StepRecord, rgb: np.ndarray | None, trail_rc: Sequence[tuple[float, float]], title: str = "") -> StepFrame:
    """The frame of one navigator step: map, pose, goal and distance map from its record
    (copied: the record's arrays change with the next step), the RGB frame it saw, and the
    path so far in global map cells (`trail_rc`, ending at this step's position). Its
    `step` counts the steps taken, this one included."""
    r0, c0 = record.local_origin_rc
    path = np.asarray(trail_rc, np.float32) - np.array([r0, c0], np.float32)
    dist = record.goal_distance_m
    return StepFrame(
        step=record.step + 1, rgb=rgb, local_map=record.local_map.copy(), agent_rc=record.agent_rc,
        heading_deg=record.pose.heading_deg, path_rc=path, goal_rc=record.goal_local_rc, target_mapped=record.target_mapped,
        distance_m=None if dist is None else dist.copy(), goal_category=record.goal_category, title=title,
    )


def as_step_frame(frame: StepFrame | Mapping[str, Any]) -> StepFrame:
    """A `StepFrame` from itself or from a dict with the same keys."""
    if isinstance(frame, StepFrame):
        return frame
    if isinstance(frame, Mapping):
        return StepFrame(**frame)
    raise ValueError(f"frame must be a StepFrame or a dict, got {type(frame).__name__}")


@lru_cache(maxsize=1)
def _viridis_r_lut() -> np.ndarray:
    """(256, 3) uint8 RGB: index 0 = far (dark purple), 255 = near (yellow)."""
    bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(-1, 1), cv2.COLORMAP_VIRIDIS)
    return bgr[:, 0, ::-1].copy()


def _rgb_width(frame: StepFrame, panel_px: int) -> int:
    if frame.rgb is None:
        return panel_px * 4 // 3
    h, w = frame.rgb.shape[:2]
    return max(1, int(round(w * panel_px / h)))


def panel_boxes(frame: StepFrame, panel_px: int = 320) -> dict[str, tuple[int, int, int, int]]:
    """(x0, y0, x1, y1) pixel boxes of the "rgb", "map" and "distance" panels in `render_frame`."""
    frame = as_step_frame(frame)
    w_rgb = _rgb_width(frame, panel_px)
    y0, y1 = TITLE_H, TITLE_H + panel_px
    x_map = w_rgb + GAP
    x_dist = x_map + panel_px + GAP
    return {"rgb": (0, y0, w_rgb, y1), "map": (x_map, y0, x_map + panel_px, y1),
            "distance": (x_dist, y0, x_dist + panel_px, y1)}


def _to_px(rc: np.ndarray, size: int, scale: float) -> np.ndarray:
    """Continuous map (row, col) -> fixed-point panel (x, y), row 0 at the bottom."""
    rc = np.asarray(rc, dtype=float).reshape(-1, 2)
    xy = np.stack([rc[:, 1] * scale, (size - rc[:, 0]) * scale], axis=1)
    return np.round(xy * _ONE).astype(np.int32)


def _put_text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, max_w: int | None = None) -> int:
    """Draws text (shrunk to fit max_w); returns its width in pixels."""
    (w, _), _ = cv2.getTextSize(text, _FONT, scale, 1)
    if max_w is not None and w > max_w > 0:
        scale *= max_w / w
        (w, _), _ = cv2.getTextSize(text, _FONT, scale, 1)
    cv2.putText(img, text, org, _FONT, scale, TEXT_COLOR, 1, cv2.LINE_AA)
    return w


def _placeholder(h: int, w: int, text: str) -> np.ndarray:
    img = np.full((h, w, 3), PLACEHOLDER, dtype=np.uint8)
    (tw, th), _ = cv2.getTextSize(text, _FONT, 0.6, 1)
    _put_text(img, text, (max(2, (w - tw) // 2), (h + th) // 2), 0.6, w - 4)
    return img


def _draw_markers(img: np.ndarray, frame: StepFrame, size: int, scale: float) -> None:
    """Path polyline, goal marker and the agent's heading triangle, drawn in place."""
    pts = np.concatenate([frame.path_rc, np.asarray([frame.agent_rc])], axis=0)
    if len(pts) >= 2:
        cv2.polylines(img, [_to_px(pts, size, scale).reshape(-1, 1, 2)], False, PATH_COLOR,
                      max(2, img.shape[0] // 160), cv2.LINE_AA, _SHIFT)
    marker = max(5.0, img.shape[0] / 40)
    if frame.goal_rc is not None:
        gx, gy = _to_px(np.asarray(frame.goal_rc, dtype=float) + 0.5, size, scale)[0]
        if frame.target_mapped:
            ang = np.deg2rad(np.arange(10) * 36.0 - 90.0)
            rad = np.where(np.arange(10) % 2 == 0, marker * 1.4, marker * 0.6) * _ONE
            star = np.stack([gx + rad * np.cos(ang), gy + rad * np.sin(ang)], axis=1).astype(np.int32)
            cv2.fillPoly(img, [star], TARGET_GOAL_COLOR, cv2.LINE_AA, _SHIFT)
            cv2.polylines(img, [star], True, (0, 0, 0), 1, cv2.LINE_AA, _SHIFT)
        else:
            r = int(marker * _ONE)
            cv2.circle(img, (int(gx), int(gy)), r, (0, 0, 0), 4, cv2.LINE_AA, _SHIFT)
            cv2.circle(img, (int(gx), int(gy)), r, GOAL_COLOR, 2, cv2.LINE_AA, _SHIFT)
            for dx, dy in ((1, 1), (1, -1)):
                cv2.line(img, (int(gx - dx * r // 2), int(gy - dy * r // 2)),
                         (int(gx + dx * r // 2), int(gy + dy * r // 2)), GOAL_COLOR, 2, cv2.LINE_AA, _SHIFT)
    h = math.radians(frame.heading_deg)
    fwd = np.array([math.cos(h), -math.sin(h)])  # +row is up in the picture
    side = np.array([-fwd[1], fwd[0]])
    centre = _to_px(np.asarray([frame.agent_rc]), size, scale)[0].astype(float) / _ONE
    length = marker * 1.6
    tri = np.stack([centre + fwd * length, centre - fwd * length * 0.6 + side * length * 0.7,
                    centre - fwd * length * 0.6 - side * length * 0.7])
    tri = np.round(tri * _ONE).astype(np.int32)
    cv2.fillPoly(img, [tri], AGENT_COLOR, cv2.LINE_AA, _SHIFT)
    cv2.polylines(img, [tri], True, AGENT_OUTLINE, 1, cv2.LINE_AA, _SHIFT)


def render_map_panel(frame: StepFrame, panel_px: int = 320) -> np.ndarray:
    """(panel_px, panel_px, 3) uint8 semantic map, row 0 at the bottom, with path/agent/goal."""
    frame = as_step_frame(frame)
    lm = frame.local_map
    size = lm.shape[1]
    img = np.empty((size, size, 3), dtype=np.uint8)
    img[:] = UNEXPLORED_COLOR
    img[lm[1]] = EXPLORED_COLOR
    img[lm[0]] = OBSTACLE_COLOR
    goal_c = SEMANTIC_CATEGORIES.index(frame.goal_category)
    for c in (*[c for c in _DRAW_ORDER if c != goal_c], goal_c):
        img[lm[2 + c]] = CATEGORY_COLORS_RGB[c]
    img = cv2.resize(np.ascontiguousarray(img[::-1]), (panel_px, panel_px), interpolation=cv2.INTER_NEAREST)
    goal_mask = lm[2 + goal_c]
    if goal_mask.any():
        mask = cv2.resize(goal_mask[::-1].astype(np.uint8), (panel_px, panel_px), interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(img, contours, -1, HIGHLIGHT_COLOR, 2, cv2.LINE_8)
    _draw_markers(img, frame, size, panel_px / size)
    return img


def render_distance_panel(frame: StepFrame, panel_px: int = 320,
                          max_distance_m: float = DEFAULT_MAX_DISTANCE_M) -> np.ndarray:
    """(panel_px, panel_px, 3) uint8 distance map (viridis, near = yellow, inf/NaN = FAR_COLOR)."""
    frame = as_step_frame(frame)
    size = frame.local_map.shape[1]
    if frame.distance_m is None:
        return _placeholder(panel_px, panel_px, "no distance prediction")
    dist = frame.distance_m[::-1]
    finite = np.isfinite(dist)
    idx = np.round(255.0 * (1.0 - np.clip(np.where(finite, dist, 0.0), 0.0, max_distance_m) / max_distance_m))
    img = _viridis_r_lut()[idx.astype(np.uint8)]
    img[~finite] = FAR_COLOR
    img = cv2.resize(img, (panel_px, panel_px), interpolation=cv2.INTER_NEAREST)
    _draw_markers(img, frame, size, panel_px / size)
    return img


def _footer(width: int, boxes: dict[str, tuple[int, int, int, int]], frame: StepFrame, max_d: float) -> np.ndarray:
    img = np.full((FOOTER_H, width, 3), BACKGROUND, dtype=np.uint8)
    base = FOOTER_H - 7
    x0, _, x1, _ = boxes["rgb"]
    _put_text(img, f"step {frame.step}", (x0 + 4, base), 0.45, x1 - x0 - 8)
    x0, _, x1, _ = boxes["map"]
    color = tuple(int(v) for v in CATEGORY_COLORS_RGB[SEMANTIC_CATEGORIES.index(frame.goal_category)])
    cv2.rectangle(img, (x0 + 4, 6), (x0 + 16, FOOTER_H - 6), color, -1)
    kind = "target found" if frame.target_mapped else "frontier goal"
    _put_text(img, f"{frame.goal_category}  ({kind})", (x0 + 22, base), 0.42, x1 - x0 - 26)
    x0, _, x1, _ = boxes["distance"]
    x = x0 + 4 + _put_text(img, "0", (x0 + 4, base), 0.42) + 4
    right = f"{max_d:g}+ m"
    (w_right, _), _ = cv2.getTextSize(right, _FONT, 0.42, 1)
    (w_inf, _), _ = cv2.getTextSize("inf", _FONT, 0.42, 1)
    bar_end = x1 - 4 - w_inf - 20 - w_right - 4
    if bar_end > x + 8:
        ramp = np.linspace(255, 0, bar_end - x).astype(np.uint8)
        img[7:FOOTER_H - 7, x:bar_end] = _viridis_r_lut()[ramp][None]
        xr = bar_end + 4 + _put_text(img, right, (bar_end + 4, base), 0.42) + 4
        cv2.rectangle(img, (xr, 6), (xr + 10, FOOTER_H - 6), FAR_COLOR, -1)
        cv2.rectangle(img, (xr, 6), (xr + 10, FOOTER_H - 6), (200, 200, 200), 1)
        _put_text(img, "inf", (xr + 14, base), 0.42)
    return img


def render_frame(frame: StepFrame | Mapping[str, Any], panel_px: int = 320,
                 max_distance_m: float = DEFAULT_MAX_DISTANCE_M) -> np.ndarray:
    """(H, W, 3) uint8 RGB: title bar, [RGB | semantic map | distance map], legend strip.

    H = 28 + panel_px + 24 and W = rgb width + 2 * panel_px + 8, both padded to even for video.
    """
    frame = as_step_frame(frame)
    if panel_px < 16:
        raise ValueError(f"panel_px must be >= 16, got {panel_px}")
    if not max_distance_m > 0:
        raise ValueError(f"max_distance_m must be > 0, got {max_distance_m}")
    boxes = panel_boxes(frame, panel_px)
    width = boxes["distance"][2]
    height = TITLE_H + panel_px + FOOTER_H
    out = np.full((height + height % 2, width + width % 2, 3), BACKGROUND, dtype=np.uint8)
    x0, y0, x1, y1 = boxes["rgb"]
    if frame.rgb is None:
        out[y0:y1, x0:x1] = _placeholder(panel_px, x1 - x0, "no RGB")
    else:
        out[y0:y1, x0:x1] = cv2.resize(frame.rgb, (x1 - x0, panel_px), interpolation=cv2.INTER_AREA)
    x0, y0, x1, y1 = boxes["map"]
    out[y0:y1, x0:x1] = render_map_panel(frame, panel_px)
    x0, y0, x1, y1 = boxes["distance"]
    out[y0:y1, x0:x1] = render_distance_panel(frame, panel_px, max_distance_m)
    out[y1:y1 + FOOTER_H, :width] = _footer(width, boxes, frame, max_distance_m)
    _put_text(out, frame.title or f"step {frame.step}", (6, TITLE_H - 9), 0.55, width - 12)
    return out


def _fit(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Pads (background colour) or crops an image to exactly (height, width)."""
    out = np.full((height, width, 3), BACKGROUND, dtype=np.uint8)
    h, w = min(height, image.shape[0]), min(width, image.shape[1])
    out[:h, :w] = image[:h, :w]
    return out


def _check_frames(frames: Sequence[StepFrame | Mapping[str, Any]]) -> list[StepFrame]:
    if frames is None or len(frames) == 0:
        raise ValueError("frames must be a non-empty list of StepFrame")
    return [as_step_frame(f) for f in frames]


def write_mp4(frames: Sequence[StepFrame | Mapping[str, Any]], path: Path, fps: int = 8,
              panel_px: int = 320) -> Path:
    """Renders every frame and writes an MP4 (fourcc mp4v); returns the path."""
    steps = _check_frames(frames)
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    first = render_frame(steps[0], panel_px)
    height, width = first.shape[:2]
    codec = "mp4v"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), float(fps), (width, height))
    if not writer.isOpened():
        raise RuntimeError(f"cv2.VideoWriter could not open {path} with codec {codec!r} ({width}x{height})")
    try:
        for i, step in enumerate(steps):
            img = first if i == 0 else render_frame(step, panel_px)
            if img.shape[:2] != (height, width):
                img = _fit(img, height, width)
            writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    if not path.exists() or path.stat().st_size == 0:
        raise RuntimeError(f"cv2.VideoWriter wrote nothing to {path} with codec {codec!r}")
    return path


def save_png(image: np.ndarray, path: Path) -> Path:
    """Writes an (H, W, 3) uint8 RGB image as PNG (creating parent folders); returns the path."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3) uint8, got shape {image.shape} dtype {image.dtype}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise RuntimeError(f"cv2.imwrite failed to write {path}")
    return path


def strip_indices(n: int, count: int) -> list[int]:
    """min(count, n) evenly spaced indices into n frames, always ending with n - 1."""
    k = min(count, n)
    if k == 1:
        return [n - 1]
    return [int(i) for i in np.round(np.linspace(0, n - 1, k))]


def episode_strip(frames: Sequence[StepFrame | Mapping[str, Any]], path: Path, count: int = 4,
                  panel_px: int = 320) -> Path:
    """PNG of `count` evenly spaced steps (the last included) stacked vertically; returns the path."""
    steps = _check_frames(frames)
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    images = [render_frame(steps[i], panel_px) for i in strip_indices(len(steps), count)]
    height = max(img.shape[0] for img in images)
    width = max(img.shape[1] for img in images)
    return save_png(np.concatenate([_fit(img, height, width) for img in images], axis=0), path)
