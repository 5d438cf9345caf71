"""World benchmark: houses per second, top-down rasterisation, ground truth for 6 targets.

    distnav bench world [--world small] [--houses 40] [--out data/bench/world]    # = python -m datagen.world.bench_world

Prints one line per figure (reports/ records them). Ground truth is timed twice: on the
house's own grid (its bounds + 0.5 m) and on a full 24 m x 24 m (480 x 480) global map
grid centred on the house, the size the agent's map has.
"""

from __future__ import annotations

import time

import numpy as np

from datagen.stage_cli import save_results, stage_parser
from datagen.world.geodesic import target_distance_maps
from datagen.world.houses import generate_house, house_seed
from datagen.world.topdown import GridSpec, compute_topdown
from datagen.world.worlds import DEFAULT_WORLD, WORLDS, unknown_world, world_config


def _best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--world", type=str, default=DEFAULT_WORLD, help=f"the named world timed (datagen/world/worlds.py), one of {list(WORLDS)}")
    ap.add_argument("--houses", type=int, default=40, help="train houses generated and timed")
    ap.add_argument("--repeats", type=int, default=3, help="timings of the largest house; the best counts")
    ap.add_argument("--out", type=str, default="data/bench/world", help="folder of results.json and config.yaml")
    args = ap.parse_args(argv)
    if args.world not in WORLDS:
        ap.error(f"--world: {unknown_world(args.world)}")
    if args.houses < 1 or args.repeats < 1:
        ap.error(f"--houses and --repeats must be >= 1, got {args.houses}, {args.repeats}")
    world = world_config(args.world)
    res: dict[str, float | str] = {"world": args.world}

    t0 = time.perf_counter()
    scenes = [generate_house(house_seed("train", i), world) for i in range(args.houses)]
    gen_s = time.perf_counter() - t0
    faces = np.mean([len(s.mesh.faces) for s in scenes])
    rooms = np.mean([len(s.rooms) for s in scenes])
    res.update(houses_per_s=args.houses / gen_s, ms_per_house=1000 * gen_s / args.houses, mean_faces=float(faces), mean_rooms=float(rooms))
    print(f"world {args.world!r}: houses generated (plan, furniture, mesh, validity check): {args.houses / gen_s:.1f} houses/s "
          f"({1000 * gen_s / args.houses:.1f} ms/house, mean {rooms:.1f} rooms, {faces:.0f} faces)")

    big = max(scenes, key=lambda s: float(np.prod(s.bounds_m[1, :2] - s.bounds_m[0, :2])))
    cfg = world.topdown
    ext = big.bounds_m[1, :2] - big.bounds_m[0, :2]
    t_td, td = _best_of(lambda: compute_topdown(big, cfg), args.repeats)
    print(f"top-down rasterisation, largest house ({ext[0]:.1f} x {ext[1]:.1f} m, grid {td.grid.shape}, "
          f"{len(big.mesh.faces)} faces): {1000 * t_td:.1f} ms")
    t_gt, _ = _best_of(lambda: target_distance_maps(big, td, cfg), args.repeats)
    print(f"ground truth, 6 targets, house grid {td.grid.shape}: {1000 * t_gt:.1f} ms")
    res.update(topdown_ms_largest_house=1000 * t_td, ground_truth_ms_largest_house=1000 * t_gt)

    center = big.bounds_m[:, :2].mean(0)
    g24 = GridSpec.covering(center - 12.0, center + 12.0, cfg.cell_size_m)
    g24 = GridSpec(g24.origin_xy_m, (480, 480), cfg.cell_size_m)
    t_td24, td24 = _best_of(lambda: compute_topdown(big, cfg, g24), args.repeats)
    t_gt24, _ = _best_of(lambda: target_distance_maps(big, td24, cfg), args.repeats)
    print(f"24 m global grid (480 x 480): top-down {1000 * t_td24:.1f} ms, ground truth 6 targets "
          f"{1000 * t_gt24:.1f} ms, total {1000 * (t_td24 + t_gt24):.1f} ms (goal < 1000 ms)")
    res.update(topdown_ms_480=1000 * t_td24, ground_truth_ms_480=1000 * t_gt24)
    save_results(ap, args, args.out, res)


if __name__ == "__main__":
    main()
