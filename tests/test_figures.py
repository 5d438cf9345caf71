"""Episode figures: panel layout, vertical flip, markers, inf colour, MP4 and strip output."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from datagen.world.categories import CATEGORY_COLORS_RGB, MAP_CHANNELS
from navigator.eval.figures import (
    AGENT_COLOR,
    FAR_COLOR,
    OBSTACLE_COLOR,
    TARGET_GOAL_COLOR,
    StepFrame,
    episode_strip,
    panel_boxes,
    render_frame,
    write_mp4,
)

S = 64
PX = 128  # 2 px per cell
CHAIR = MAP_CHANNELS.index("chair")


def _frame(**overrides) -> StepFrame:
    m = np.zeros((17, S, S), dtype=bool)
    m[1, 4:60, 4:60] = True          # explored
    m[0, 48:56, 8:16] = True         # obstacle block high in the map (top of the picture)
    m[CHAIR, 10:16, 44:50] = True    # chair blob low in the map (bottom right)
    dist = np.full((S, S), 3.0, dtype=np.float32)
    dist[:, :20] = np.inf            # left third unknown / far
    kw = dict(
        step=7,
        rgb=np.full((120, 160, 3), (10, 200, 30), dtype=np.uint8),
        local_map=m,
        agent_rc=(50.5, 40.5),       # high row -> near the top of the panel
        heading_deg=90.0,
        path_rc=np.array([[20.5, 30.5], [35.5, 35.5], [45.5, 40.5]]),
        goal_rc=(12, 30),
        target_mapped=False,
        distance_m=dist,
        goal_category="chair",
        title="Ours-CF  house 1100003  chair  step 7",
    )
    kw.update(overrides)
    return StepFrame(**kw)


def _has_color(region: np.ndarray, color) -> bool:
    return bool(np.all(region == np.asarray(color, dtype=np.uint8), axis=-1).any())


def _cell_px(box, r: float, c: float) -> tuple[int, int]:
    """Expected (x, y) image pixel of continuous map (r, c): row 0 at the bottom."""
    x0, y0, _, _ = box
    scale = PX / S
    return int(x0 + c * scale), int(y0 + (S - r) * scale)


def test_render_shape_and_layout():
    f = _frame()
    img = render_frame(f, panel_px=PX)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    boxes = panel_boxes(f, PX)
    assert boxes["rgb"][2] - boxes["rgb"][0] == round(160 * PX / 120)  # aspect kept
    assert img.shape[1] >= boxes["distance"][2] and img.shape[0] > boxes["map"][3]
    assert img.shape[0] % 2 == 0 and img.shape[1] % 2 == 0
    x0, y0, x1, y1 = boxes["rgb"]
    assert _has_color(img[y0 + 5:y1 - 5, x0 + 5:x1 - 5], (10, 200, 30))
    big = _frame(local_map=np.zeros((17, 240, 240), bool), distance_m=np.ones((240, 240), np.float32),
                 rgb=np.zeros((480, 640, 3), np.uint8), path_rc=np.random.rand(300, 2) * 240)
    wide = render_frame(big)
    assert wide.shape[1] >= round(640 * 320 / 480) + 2 * 320 and wide.shape[1] > img.shape[1]


def test_map_panel_flip_agent_obstacle_and_category():
    f = _frame()
    img = render_frame(f, panel_px=PX)
    box = panel_boxes(f, PX)["map"]
    ax, ay = _cell_px(box, 50.5, 40.5)
    assert ay < box[1] + PX // 3  # high row is near the top
    assert _has_color(img[ay - 3:ay + 4, ax - 3:ax + 4], AGENT_COLOR)
    # The agent colour is nowhere in the bottom half of the map panel.
    assert not _has_color(img[box[1] + PX // 2:box[3], box[0]:box[2]], AGENT_COLOR)
    # Obstacle block rows 48..56, cols 8..16 -> top-left of the panel, not bottom-left.
    ox, oy = _cell_px(box, 52.0, 12.0)
    assert _has_color(img[oy - 2:oy + 3, ox - 2:ox + 3], OBSTACLE_COLOR)
    fx, fy = _cell_px(box, 12.0, 12.0)  # mirrored position: explored floor, no obstacle
    assert not _has_color(img[fy - 4:fy + 5, fx - 4:fx + 5], OBSTACLE_COLOR)
    cx, cy = _cell_px(box, 13.0, 47.0)
    assert _has_color(img[cy - 1:cy + 2, cx - 1:cx + 2], CATEGORY_COLORS_RGB[0])


def test_goal_marker_changes_when_target_mapped():
    f = _frame(target_mapped=True)
    img = render_frame(f, panel_px=PX)
    box = panel_boxes(f, PX)["map"]
    gx, gy = _cell_px(box, 12.5, 30.5)
    assert _has_color(img[gy - 3:gy + 4, gx - 3:gx + 4], TARGET_GOAL_COLOR)
    plain = render_frame(replace(f, target_mapped=False), panel_px=PX)
    assert not _has_color(plain[box[1]:box[3], box[0]:box[2]], TARGET_GOAL_COLOR)


def test_distance_panel_inf_is_far_color_and_none_inputs_work():
    f = _frame()
    img = render_frame(f, panel_px=PX)
    x0, y0, x1, y1 = panel_boxes(f, PX)["distance"]
    px_per_cell = PX // S
    inf_region = img[y0 + 4:y1 - 4, x0 + 2:x0 + 18 * px_per_cell]
    assert np.all(inf_region.reshape(-1, 3) == FAR_COLOR, axis=1).mean() > 0.9
    finite_region = img[y0 + 4:y0 + 20, x1 - 20:x1 - 4]
    assert not _has_color(finite_region, FAR_COLOR)
    none = _frame(rgb=None, distance_m=None, goal_rc=None, path_rc=np.zeros((0, 2)), title="")
    out = render_frame(none, panel_px=PX)
    b = panel_boxes(none, PX)
    assert out.shape[0] == img.shape[0] and out.dtype == np.uint8
    x0, y0, x1, y1 = b["distance"]
    assert not _has_color(out[y0:y1, x0:x1], FAR_COLOR)  # placeholder, not an all-far map


def test_write_mp4_reads_back(tmp_path: Path):
    frames = [_frame(step=i, agent_rc=(30.5 + i, 30.5), heading_deg=30.0 * i) for i in range(5)]
    out = write_mp4(frames, tmp_path / "sub" / "ep.mp4", fps=8, panel_px=PX)
    assert out.exists()
    h, w = render_frame(frames[0], panel_px=PX).shape[:2]
    cap = cv2.VideoCapture(str(out))
    try:
        assert cap.isOpened()
        n = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            assert img.shape[:2] == (h, w)
            n += 1
    finally:
        cap.release()
    assert n == 5


def test_episode_strip_height(tmp_path: Path):
    frames = [_frame(step=i) for i in range(9)]
    h = render_frame(frames[0], panel_px=PX).shape[0]
    out = episode_strip(frames, tmp_path / "strip.png", count=4, panel_px=PX)
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] == 4 * h
    assert episode_strip(frames[:1], tmp_path / "one.png", count=4, panel_px=PX).exists()


def test_bad_input_raises_naming_field(tmp_path: Path):
    f = _frame()
    with pytest.raises(ValueError, match="local_map"):
        replace(f, local_map=np.zeros((S, S), bool))
    with pytest.raises(ValueError, match="local_map"):
        replace(f, local_map=np.zeros((16, S, S), bool))
    with pytest.raises(ValueError, match="distance_m"):
        replace(f, distance_m=np.zeros((S, S + 1), np.float32))
    with pytest.raises(ValueError, match="frames"):
        write_mp4([], tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="frames"):
        episode_strip([], tmp_path / "x.png")
    bad = dict(f.__dict__, local_map=np.zeros((17, S), bool))
    with pytest.raises(ValueError, match="local_map"):
        render_frame(bad)
