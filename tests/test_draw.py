"""Figures: the draw command writes a readable three-panel PNG of a house."""

from __future__ import annotations

import cv2
import numpy as np
import yaml

from datagen.world.categories import CATEGORY_COLORS_RGB, semantic_index
from datagen.world.draw import main as draw_main
from datagen.world.draw import semantic_rgb
from datagen.world.houses import generate_house_with_topdown


def test_draw_command_writes_png(tmp_path, capsys):
    draw_main(["--world", "small", "--split", "val", "--index", "2", "--target", "bed", "--out", str(tmp_path)])
    path = tmp_path / "house_small_val_0002_bed.png"
    assert path.exists()
    img = cv2.imread(str(path))
    assert img is not None and img.shape[1] > 2 * img.shape[0]  # three panels side by side
    assert img.std() > 10  # not a blank canvas
    assert str(path) in capsys.readouterr().out
    # the resolved settings beside the PNGs, readable as --config
    saved = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert saved == {"world": "small", "split": "val", "index": 2, "count": 1, "target": "bed", "overview": False, "out": str(tmp_path)}


def test_semantic_picture_colours_each_category():
    scene, td = generate_house_with_topdown(3)
    img = semantic_rgb(td)
    for name in scene.categories_present() & {"bed", "toilet", "couch"}:
        c = semantic_index(name)
        # the category's colour appears on (most of) its footprint; small things may cover parts
        on = np.all(img[td.semantic[c]] == CATEGORY_COLORS_RGB[c], axis=1).mean()
        assert on > 0.5, name
