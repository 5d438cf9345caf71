"""Draw procedural houses to PNG: semantic top-down map, and for one target the continuous
ground-truth distance and its bins; or several houses in one figure, rooms coloured by
type and the target objects marked (like figure 3 of the paper).

    distnav draw --split train --index 0 --target chair --out data/figures    # = python -m datagen.world.draw
    distnav draw --split val --count 4 --target bed       # houses 0..3 of val, one three-panel PNG each
    distnav draw --world small --split test --count 4 --overview    # one PNG of houses 0..3, side by side

Houses come from a named world (--world, datagen/world/worlds.py). The overview draws every
house at the same scale, so that the worlds' sizes compare at a glance.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import cv2  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from datagen.stage_cli import save_config, stage_parser  # noqa: E402
from datagen.world.bins import DEFAULT_PARTITION_M, distance_to_bins, validate_partition  # noqa: E402
from datagen.world.categories import CATEGORY_COLORS_RGB, SEMANTIC_CATEGORIES, TARGET_CATEGORIES  # noqa: E402
from datagen.world.geodesic import distance_map, target_sources  # noqa: E402
from datagen.world.scene import Scene  # noqa: E402
from datagen.world.stats import outline_kind  # noqa: E402
from datagen.world.topdown import TopDownMaps  # noqa: E402
from datagen.world.worlds import DEFAULT_WORLD, WORLDS, unknown_world, world_config  # noqa: E402

# Large furniture first, small objects last so that they stay visible on top.
_DRAW_ORDER = [6, 3, 1, 9, 7, 4, 8, 0, 2, 5, 10, 11, 12, 13, 14]
# Pale room colours (RGB), so that the target categories' strong ones stand out on them;
# a room type not named here takes one of _SPARE_ROOM_RGB by its sorted place.
ROOM_COLORS_RGB: dict[str, tuple[int, int, int]] = {
    "living_room": (250, 228, 196), "family_room": (250, 214, 170), "dining_room": (246, 238, 170),
    "kitchen": (214, 236, 180), "bedroom": (196, 220, 244), "bathroom": (184, 236, 232), "toilet": (170, 222, 214),
    "closet": (222, 210, 236), "corridor": (226, 226, 226), "hallway": (214, 214, 214), "entryway": (236, 222, 214),
    "office": (244, 206, 214), "laundry": (206, 230, 206),
}
_SPARE_ROOM_RGB = [(240, 200, 240), (200, 240, 200), (240, 240, 200), (200, 200, 240), (230, 210, 190), (190, 230, 230)]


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
    return save_map_figure(fig, axes, path, dpi=110)


def save_map_figure(fig, axes, path: Path, dpi: int) -> Path:
    """Label the axes of top-down panels in metres, equal aspect, and write the PNG."""
    for ax in axes:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def room_colors(room_types) -> dict[str, tuple[int, int, int]]:
    """A colour per room type: ROOM_COLORS_RGB's, the others a spare one each (by sorted name)."""
    types = set(room_types)
    spare = sorted(types - set(ROOM_COLORS_RGB))
    return {**{t: ROOM_COLORS_RGB[t] for t in types & set(ROOM_COLORS_RGB)},
            **{t: _SPARE_ROOM_RGB[i % len(_SPARE_ROOM_RGB)] for i, t in enumerate(spare)}}


def rooms_rgb(scene: Scene, topdown: TopDownMaps, targets=TARGET_CATEGORIES) -> np.ndarray:
    """(rows, cols, 3) uint8 picture: rooms coloured by type, walls dark, furniture grey,
    doors brown, the `targets`' footprints in their category colours; outside white."""
    colors = room_colors(r.room_type for r in scene.rooms)
    img = np.full((*topdown.grid.shape, 3), 255, dtype=np.uint8)
    img[topdown.floor] = (236, 232, 222)
    for room in scene.rooms:
        img[topdown.room_ids == room.room_id] = colors[room.room_type]
    img[topdown.obstacle] = (150, 150, 150)  # furniture (and clutter) inside the rooms ...
    core = cv2.erode((topdown.room_ids >= 0).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    img[topdown.obstacle & ~core] = (70, 70, 70)  # ... the walls around them (a room's rim included)
    img[topdown.door_ids >= 0] = (190, 140, 90)
    for c in _DRAW_ORDER:
        if SEMANTIC_CATEGORIES[c] in targets:
            img[topdown.semantic[c]] = CATEGORY_COLORS_RGB[c]
    return img


def draw_houses(houses: list[tuple[Scene, TopDownMaps]], path: Path, targets=TARGET_CATEGORIES, columns: int = 3,
                title: str = "") -> Path:
    """Writes one PNG of several houses at the same scale (rooms coloured by type, each
    object of the `targets` marked at its centre) and returns its path."""
    if not houses:
        raise ValueError("draw_houses: no house to draw")
    bad = sorted(set(targets) - set(SEMANTIC_CATEGORIES))
    if bad:
        raise ValueError(f"draw_houses: unknown categories {bad}; expected some of {list(SEMANTIC_CATEGORIES)}")
    cols = min(columns, len(houses))
    rows = math.ceil(len(houses) / cols)
    span = np.max([s.bounds_m[1, :2] - s.bounds_m[0, :2] for s, _ in houses], axis=0) + 1.0  # one scale for all
    panel = 4.8 * span / span.max()
    fig, axes = plt.subplots(rows, cols, figsize=(cols * panel[0] + 0.4, rows * panel[1] + 1.6), squeeze=False, constrained_layout=True)
    types, shown = set(), set()
    for ax, (scene, td) in zip(axes.flat, houses):
        ax.imshow(rooms_rgb(scene, td, targets), origin="lower", extent=_extent(td), interpolation="nearest")
        for o in scene.objects:
            if o.category in targets:
                rgb = CATEGORY_COLORS_RGB[SEMANTIC_CATEGORIES.index(o.category)] / 255
                ax.plot(o.position_m[0], o.position_m[1], "o", ms=5, mfc=rgb, mec="black", mew=0.6)
                shown.add(o.category)
        types |= {r.room_type for r in scene.rooms}
        centre = scene.bounds_m[:, :2].mean(0)
        ax.set_xlim(centre[0] - span[0] / 2, centre[0] + span[0] / 2)
        ax.set_ylim(centre[1] - span[1] / 2, centre[1] + span[1] / 2)
        area = sum(r.area_m2 for r in scene.rooms)
        ax.set_title(f"{scene.name}: {len(scene.rooms)} rooms, {area:.0f} m$^2$, {outline_kind(scene)}", fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(houses):]:
        ax.axis("off")
    colors = room_colors(types)
    handles = [Patch(color=np.array(colors[t]) / 255, label=t.replace("_", " ")) for t in sorted(types)]
    handles += [Line2D([], [], ls="", marker="o", mfc=CATEGORY_COLORS_RGB[SEMANTIC_CATEGORIES.index(c)] / 255, mec="black",
                       label=c) for c in SEMANTIC_CATEGORIES if c in shown]
    handles += [Patch(color=(0.27, 0.27, 0.27), label="wall"), Patch(color=(0.59, 0.59, 0.59), label="furniture"),
                Patch(color=(0.75, 0.55, 0.35), label="door")]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(8, len(handles)), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    from datagen.world.houses import SPLIT_SEEDS, generate_house_with_topdown, house_seed

    ap = stage_parser(__doc__, prog)
    ap.add_argument("--world", type=str, default=DEFAULT_WORLD, help=f"the named world of the houses (datagen/world/worlds.py), one of {list(WORLDS)}")
    ap.add_argument("--split", default="train", choices=list(SPLIT_SEEDS), help="procedural house split")
    ap.add_argument("--index", type=int, default=0, help="first house index in the split (an index, not a seed)")
    ap.add_argument("--count", type=int, default=1, help="how many consecutive houses")
    ap.add_argument("--target", default="chair", choices=list(TARGET_CATEGORIES), help="the target whose distance and bins are drawn")
    ap.add_argument("--overview", action="store_true",
                    help="one PNG of all --count houses at one scale (rooms by type, target objects marked) instead of "
                         "a three-panel PNG per house")
    ap.add_argument("--out", type=str, default="data/figures", help="folder of the PNGs (and config.yaml)")
    args = ap.parse_args(argv)
    if args.world not in WORLDS:
        ap.error(f"--world: {unknown_world(args.world)}")
    if args.count < 1:
        ap.error(f"--count must be >= 1, got {args.count}")
    try:
        seeds = [house_seed(args.split, i) for i in range(args.index, args.index + args.count)]
    except ValueError as e:
        ap.error(str(e))
    out, cfg = Path(args.out), world_config(args.world)
    save_config(ap, args, out / "config.yaml")
    prefix = f"house_{args.world}"  # house_<world>_<split>_<index>_<target>.png
    houses = []
    for i, seed in zip(range(args.index, args.index + args.count), seeds):
        scene, topdown = generate_house_with_topdown(seed, cfg)
        about = f"({len(scene.rooms)} rooms, {len(scene.objects)} objects, targets {sorted(scene.categories_present() & set(TARGET_CATEGORIES))})"
        if args.overview:
            houses.append((scene, topdown))
            print(f"{scene.name}  {about}")
            continue
        path = draw_house(scene, topdown, args.target, out / f"{prefix}_{args.split}_{i:04d}_{args.target.replace(' ', '_')}.png")
        print(f"{path}  {about}")
    if args.overview:
        last = args.index + args.count - 1
        title = f"world {args.world!r}: {args.split} houses {args.index}..{last}"
        print(draw_houses(houses, out / f"houses_{args.world}_{args.split}_{args.index:04d}-{last:04d}.png", title=title))


if __name__ == "__main__":
    main()
