"""Draw procedural houses to PNG: semantic top-down map, and for one target the continuous
ground-truth distance and its bins (like figure 3 of the paper).

    distnav draw --split train --index 0 --target chair --out data/figures    # = python -m datagen.world.draw
    distnav draw --split val --count 4 --target bed       # houses 0..3 of val
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from datagen.stage_cli import save_config, stage_parser  # noqa: E402
from datagen.world.bins import DEFAULT_PARTITION_M, distance_to_bins, validate_partition  # noqa: E402
from datagen.world.categories import CATEGORY_COLORS_RGB, SEMANTIC_CATEGORIES, TARGET_CATEGORIES  # noqa: E402
from datagen.world.geodesic import distance_map, target_sources  # noqa: E402
from datagen.world.scene import Scene  # noqa: E402
from datagen.world.topdown import TopDownMaps  # noqa: E402

# Large furniture first, small objects last so that they stay visible on top.
_DRAW_ORDER = [6, 3, 1, 9, 7, 4, 8, 0, 2, 5, 10, 11, 12, 13, 14]


def semantic_rgb(topdown: TopDownMaps) -> np.ndarray:
    """(rows, cols, 3) uint8 picture: outside white, floor light, obstacles grey, categories."""
    img = np.full((*topdown.grid.shape, 3), 255, dtype=np.uint8)
    img[topdown.floor] = (236, 232, 222)
    img[topdown.obstacle] = (110, 110, 110)
    img[topdown.door_ids >= 0] = (190, 140, 90)
    for c in _DRAW_ORDER:
        img[topdown.semantic[c]] = CATEGORY_COLORS_RGB[c]
    return img


def _extent(topdown: TopDownMaps) -> list[float]:
    g = topdown.grid
    ox, oy = g.origin_xy_m
    return [ox, ox + g.shape[1] * g.cell_size_m, oy, oy + g.shape[0] * g.cell_size_m]


def draw_house(scene: Scene, topdown: TopDownMaps, target: str, path: Path, partition_m=DEFAULT_PARTITION_M) -> Path:
    """Writes a three-panel PNG and returns its path."""
    partition = validate_partition(partition_m)
    dist = distance_map(target_sources(scene, topdown, target), topdown)
    bins = distance_to_bins(dist, partition)
    ext = _extent(topdown)
    fig, axes = plt.subplots(1, 3, figsize=(18, 6.4), constrained_layout=True)

    ax = axes[0]
    ax.imshow(semantic_rgb(topdown), origin="lower", extent=ext, interpolation="nearest")
    for room in scene.rooms:
        cx, cy = room.polygon_xy_m.mean(0)
        ax.text(cx, cy, room.room_type.replace("_", " "), ha="center", va="center", fontsize=7, alpha=0.7)
    present = [c for c in range(len(SEMANTIC_CATEGORIES)) if topdown.semantic[c].any()]
    handles = [Patch(color=CATEGORY_COLORS_RGB[c] / 255, label=SEMANTIC_CATEGORIES[c]) for c in present]
    handles += [Patch(color=(0.43, 0.43, 0.43), label="obstacle"), Patch(color=(0.75, 0.55, 0.35), label="door")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0, -0.1), ncol=6, fontsize=7, frameon=False)
    ax.set_title(f"{scene.name}: semantic top-down ({len(scene.rooms)} rooms, {len(scene.objects)} objects)")

    ax = axes[1]
    finite = np.where(np.isfinite(dist), dist, np.nan)
    bg = np.where(topdown.floor, 0.85, 1.0)
    ax.imshow(bg, origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    im = ax.imshow(finite, origin="lower", extent=ext, cmap="viridis_r", interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.7, label="geodesic distance (m)")
    ax.contour(np.isfinite(dist) & (dist <= 0), levels=[0.5], colors="red", linewidths=0.8, origin="lower", extent=ext)
    ax.set_title(f"distance to nearest {target} (red: target cells, blank: inf)")

    ax = axes[2]
    n = len(partition)
    colors = plt.get_cmap("RdYlBu")(np.linspace(0, 1, n))
    shown = np.where(topdown.free | (dist == 0), bins.astype(float), np.nan)
    ax.imshow(bg, origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.imshow(shown, origin="lower", extent=ext, cmap=ListedColormap(colors), norm=BoundaryNorm(np.arange(n + 1) - 0.5, n), interpolation="nearest")
    lower = (0.0, *partition[:-1])
    labels = [f"[{lo:g}, {hi:g}) m" if math.isfinite(hi) else f"[{lo:g}, inf]" for lo, hi in zip(lower, partition)]
    ax.legend(handles=[Patch(color=colors[i], label=labels[i]) for i in range(n)], loc="upper left", bbox_to_anchor=(0, -0.1), ncol=n, fontsize=8, frameon=False)
    ax.set_title(f"distance bins for {target}, partition {list(partition)}")
    for ax in axes:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    from datagen.world.houses import SPLIT_SEEDS, generate_house_with_topdown, house_seed

    ap = stage_parser(__doc__, prog)
    ap.add_argument("--split", default="train", choices=list(SPLIT_SEEDS), help="procedural house split")
    ap.add_argument("--index", type=int, default=0, help="first house index in the split (an index, not a seed)")
    ap.add_argument("--count", type=int, default=1, help="how many consecutive houses")
    ap.add_argument("--target", default="chair", choices=list(TARGET_CATEGORIES), help="the target whose distance and bins are drawn")
    ap.add_argument("--out", type=str, default="data/figures", help="folder of the PNGs (and config.yaml)")
    args = ap.parse_args(argv)
    if args.count < 1:
        ap.error(f"--count must be >= 1, got {args.count}")
    out = Path(args.out)
    save_config(ap, args, out / "config.yaml")
    for i in range(args.index, args.index + args.count):
        seed = house_seed(args.split, i)
        scene, topdown = generate_house_with_topdown(seed)
        path = draw_house(scene, topdown, args.target, out / f"house_{args.split}_{i:04d}_{args.target.replace(' ', '_')}.png")
        print(f"{path}  ({len(scene.rooms)} rooms, {len(scene.objects)} objects, targets {sorted(scene.categories_present() & set(TARGET_CATEGORIES))})")


if __name__ == "__main__":
    main()
