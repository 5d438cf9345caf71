"""Co-occurrence statistics of the procedural world, measured over many houses.

    distnav stats --houses 200 [--split train] [--out data/stats]    # = python -m datagen.world.stats

The numbers say how strong each tendency of DESIGN.md section 4 is in the generated
houses (a tendency, not a rule); tests/test_houses.py keeps them inside bounds. A second
table, `adjacency_lift`, says which room types the plans join by openings more (or less)
often than chance.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from tqdm import tqdm

from datagen.stage_cli import save_results, stage_parser
from datagen.world.categories import TARGET_CATEGORIES
from datagen.world.scene import Scene, SceneObject

SMALL = ("cup", "bottle", "book", "vase", "clock")


def gap_m(a: SceneObject, b: SceneObject) -> float:
    """Distance between the footprints' bounding boxes (0 when they touch or overlap)."""
    dx = max(a.bbox_min_m[0] - b.bbox_max_m[0], b.bbox_min_m[0] - a.bbox_max_m[0], 0.0)
    dy = max(a.bbox_min_m[1] - b.bbox_max_m[1], b.bbox_min_m[1] - a.bbox_max_m[1], 0.0)
    return float(np.hypot(dx, dy))


def _share(hits: int, total: int) -> float:
    return hits / total if total else float("nan")


def cooccurrence_stats(scenes: list[Scene]) -> dict[str, float]:
    """Shares of the co-occurrence tendencies and per-house counts over a list of houses."""
    n = Counter()
    for sc in scenes:
        objs = sc.objects
        rooms = {r.room_id: r.room_type for r in sc.rooms}
        tables = [o for o in objs if o.kind in ("dining_table", "desk")]
        sinks = [o for o in objs if o.category == "sink"]
        for o in objs:
            rtype = rooms.get(o.room_id)
            if o.category == "chair":
                n["chair"] += 1
                n["chair_near_table"] += any(gap_m(o, t) <= 1.5 for t in tables)
            elif o.category == "toilet":
                n["toilet"] += 1
                n["toilet_near_sink"] += any(gap_m(o, s) <= 2.0 for s in sinks)
                n["toilet_in_bathroom"] += rtype == "bathroom"
            elif o.category == "tv":
                n["tv"] += 1
                with_couch = any(c.category == "couch" and c.room_id == o.room_id for c in objs)
                n["tv_with_couch"] += with_couch
                if o.kind == "tv":  # a television, not a desk monitor (also category tv)
                    n["television"] += 1
                    n["television_with_couch"] += with_couch
            elif o.category == "bed":
                n["bed"] += 1
                n["bed_in_bedroom"] += rtype == "bedroom"
                n["bed_with_nightstand"] += any(s.kind == "nightstand" and gap_m(o, s) <= 0.3 for s in objs)
            elif o.category == "oven":
                n["oven"] += 1
                n["oven_in_kitchen"] += rtype == "kitchen"
            elif o.category == "refrigerator":
                n["refrigerator"] += 1
                n["refrigerator_in_kitchen"] += rtype == "kitchen"
            elif o.category == "sink":
                n["sink"] += 1
                n["sink_in_kitchen_or_bathroom"] += rtype in ("kitchen", "bathroom")
            elif o.category == "couch":
                n["couch"] += 1
                n["couch_in_living_room"] += rtype == "living_room"
            if o.category in SMALL:
                n["small"] += 1
                n["small_on_furniture"] += o.support_id is not None
        for r in sc.rooms:
            if r.room_type == "kitchen":
                n["kitchen"] += 1
                kinds = {o.category for o in objs if o.room_id == r.room_id}
                n["kitchen_with_oven_sink_fridge"] += {"oven", "sink", "refrigerator"} <= kinds
        present = {o.category for o in objs}
        for t in TARGET_CATEGORIES:
            n[f"house_has_{t}"] += t in present
        n["targets_present"] += len(present & set(TARGET_CATEGORIES))
        n["rooms"] += len(sc.rooms)
        n["objects"] += len(objs)
        n["doors"] += sum(d.kind == "door" for d in sc.doors)
        n["passages"] += sum(d.kind == "passage" for d in sc.doors)
    h = len(scenes)
    out = {
        "houses": h,
        "chairs_within_1.5m_of_table_or_desk": _share(n["chair_near_table"], n["chair"]),
        "toilets_within_2m_of_sink": _share(n["toilet_near_sink"], n["toilet"]),
        "toilets_in_bathroom": _share(n["toilet_in_bathroom"], n["toilet"]),
        "tvs_in_room_with_couch": _share(n["tv_with_couch"], n["tv"]),
        "televisions_in_room_with_couch": _share(n["television_with_couch"], n["television"]),
        "beds_in_bedroom": _share(n["bed_in_bedroom"], n["bed"]),
        "beds_with_nightstand": _share(n["bed_with_nightstand"], n["bed"]),
        "couches_in_living_room": _share(n["couch_in_living_room"], n["couch"]),
        "ovens_in_kitchen": _share(n["oven_in_kitchen"], n["oven"]),
        "refrigerators_in_kitchen": _share(n["refrigerator_in_kitchen"], n["refrigerator"]),
        "sinks_in_kitchen_or_bathroom": _share(n["sink_in_kitchen_or_bathroom"], n["sink"]),
        "kitchens_with_oven_sink_refrigerator": _share(n["kitchen_with_oven_sink_fridge"], n["kitchen"]),
        "small_objects_on_furniture": _share(n["small_on_furniture"], n["small"]),
        "mean_rooms": n["rooms"] / h,
        "mean_objects": n["objects"] / h,
        "mean_doors": n["doors"] / h,
        "mean_passages": n["passages"] / h,
        "mean_targets_present": n["targets_present"] / h,
    }
    for t in TARGET_CATEGORIES:
        out[f"houses_with_{t.replace(' ', '_')}"] = n[f"house_has_{t}"] / h
    return out


def adjacency_lift(scenes: list[Scene]) -> dict[str, dict]:
    """How much more often than chance an opening joins rooms of two types.

    Per unordered pair of room types (a, b): the openings (doors and passages) joining
    them, against what independent ends would give: N * p_a * p_b (times 2 for a != b),
    N the openings between typed rooms, p_t the share of opening ends in rooms of type t.
    A lift of 1 is no tendency; real houses put bathrooms by bedrooms, kitchens by dining
    rooms, bedrooms together (lifts well above 1), which is what tells an agent in one room
    where an unseen room lies."""
    pairs: Counter = Counter()
    for sc in scenes:
        rt = {r.room_id: r.room_type for r in sc.rooms}
        for d in sc.doors:
            a, b = d.room_ids
            if a in rt and b in rt:
                pairs[tuple(sorted((rt[a], rt[b])))] += 1
    ends: Counter = Counter()
    for (a, b), k in pairs.items():
        ends[a] += k
        ends[b] += k
    n, e = sum(pairs.values()), sum(ends.values())
    out = {}
    for (a, b), k in sorted(pairs.items()):
        expected = n * (ends[a] / e) * (ends[b] / e) * (1 if a == b else 2)
        out[f"{a}-{b}"] = {"openings": k, "lift": k / expected}
    return out


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    from datagen.world.houses import SPLIT_SEEDS, generate_house, house_seed

    ap = stage_parser(__doc__, prog)
    ap.add_argument("--houses", type=int, default=200, help="houses measured (indices 0.. of the split)")
    ap.add_argument("--split", default="train", choices=list(SPLIT_SEEDS), help="procedural house split")
    ap.add_argument("--out", type=str, default="data/stats", help="folder of stats.json and config.yaml")
    ap.add_argument("--json", type=str | None, default=None, help="also write the numbers to this file")
    args = ap.parse_args(argv)
    if args.houses < 1:
        ap.error(f"--houses must be >= 1, got {args.houses}")
    scenes = [generate_house(house_seed(args.split, i)) for i in tqdm(range(args.houses), desc="houses")]
    stats = cooccurrence_stats(scenes)
    for key, value in stats.items():
        print(f"{key:42s} {value:8.3f}" if isinstance(value, float) else f"{key:42s} {value:8d}")
    lift = adjacency_lift(scenes)
    print("\nroom types joined by an opening: count, lift over independent placement")
    for key, v in sorted(lift.items(), key=lambda kv: -kv[1]["lift"]):
        print(f"{key:42s} {v['openings']:5d} {v['lift']:6.2f}")
    path = save_results(ap, args, args.out, {**stats, "adjacency_lift": lift}, "stats.json")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(path.read_text())


if __name__ == "__main__":
    main()
