"""Statistics of a world's procedural houses, measured over many of them.

    distnav stats [--world small] [--houses 200] [--split train] [--out data/stats]   # = python -m datagen.world.stats
    distnav stats --world small --episodes 240       # and a test suite's episodes (navigator/eval/episode_stats.py)

Per house: rooms, floor area (the rooms' polygons) and traversable area, footprint, the
outline's kind (`outline_kind`), objects per semantic category; per room type: rooms per
house, area per room, share of the floor. Then how strong each tendency of DESIGN.md
section 4 is (`cooccurrence_stats`: a tendency, not a rule; tests/test_houses.py keeps
them inside bounds) and which room types the plans join by openings more (or less) often
than chance (`adjacency_lift`, the zoned pairs of `ZONED_PAIRS` first). The numbers go to
<out>/stats.json (and --json), the settings to <out>/config.yaml; a table is printed.
`distnav stats` is this job plus, with --episodes, the episode statistics of the navigator
side (datagen never imports navigator).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from datagen.stage_cli import save_results, stage_parser
from datagen.world.categories import SEMANTIC_CATEGORIES, TARGET_CATEGORIES
from datagen.world.houses import SPLIT_SEEDS, generate_house_with_topdown, house_seed
from datagen.world.scene import Scene, SceneObject
from datagen.world.topdown import TopDownMaps
from datagen.world.worlds import DEFAULT_WORLD, WORLDS, unknown_world, world_config

SMALL = ("cup", "bottle", "book", "vase", "clock")
# Room-type pairs that a zoned plan joins on purpose (sorted names, as adjacency_lift keys them)
ZONED_PAIRS: tuple[tuple[str, str], ...] = (
    ("bathroom", "bedroom"), ("bedroom", "closet"), ("bedroom", "bedroom"), ("dining_room", "kitchen"),
    ("dining_room", "living_room"), ("kitchen", "living_room"), ("entryway", "living_room"), ("kitchen", "laundry"),
)
OUTLINE_KINDS = ("rect", "L", "U", "T", "Z", "other")


def gap_m(a: SceneObject, b: SceneObject) -> float:
    """Distance between the footprints' bounding boxes (0 when they touch or overlap)."""
    dx = max(a.bbox_min_m[0] - b.bbox_max_m[0], b.bbox_min_m[0] - a.bbox_max_m[0], 0.0)
    dy = max(a.bbox_min_m[1] - b.bbox_max_m[1], b.bbox_min_m[1] - a.bbox_max_m[1], 0.0)
    return float(np.hypot(dx, dy))


def _share(hits: int, total: int) -> float:
    return hits / total if total else float("nan")


def distribution(values: Iterable[float]) -> dict[str, float]:
    """n, mean, min, p10, median, p90 and max of some numbers ({"n": 0} for none)."""
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return {"n": 0}
    p10, median, p90 = np.percentile(v, [10, 50, 90])
    return {"n": int(v.size), "mean": float(v.mean()), "min": float(v.min()), "p10": float(p10), "median": float(median),
            "p90": float(p90), "max": float(v.max())}


# ------------------------------------------------------------------------------ outline

def rooms_outline_kind(polygons: list[np.ndarray], cell_m: float = 0.1, wall_gap_m: float = 0.3, min_notch_m2: float = 2.0) -> str:
    """The kind of outline (OUTLINE_KINDS) that the union of the room polygons makes.

    The polygons are rasterised at `cell_m`, the walls between them (gaps up to `wall_gap_m`)
    closed, and the union compared with its bounding box: each piece of the box it leaves
    out (of at least `min_notch_m2`) is a notch at a corner (it touches two adjacent sides
    of the box) or in a side (one side). None: "rect"; one corner: "L"; one side: "U"; two
    corners on one side: "T"; two opposite corners: "Z"; anything else (a courtyard, more
    notches): "other"."""
    if not polygons:
        raise ValueError("rooms_outline_kind: a house without rooms has no outline")
    pts = np.concatenate(polygons)
    k = int(np.ceil(wall_gap_m / cell_m)) + 1
    lo = pts.min(0) - (k + 1) * cell_m
    shape = tuple((np.ceil((pts.max(0) - lo) / cell_m).astype(int) + k + 2)[::-1])
    img = np.zeros(shape, np.uint8)
    for poly in polygons:
        cv2.fillPoly(img, [np.round((poly - lo) / cell_m * 16).astype(np.int32)], 1, shift=4)
    img = cv2.morphologyEx(img, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    rows, cols = np.nonzero(img)
    box = img[rows.min(): rows.max() + 1, cols.min(): cols.max() + 1]
    n, _, boxes, _ = cv2.connectedComponentsWithStats((box == 0).astype(np.uint8), connectivity=4)
    h, w = box.shape
    corners, sides = [], []
    for i in range(1, n):
        x, y, bw, bh, area = boxes[i]
        if area * cell_m**2 < min_notch_m2:
            continue
        touched = {s for s, hit in (("bottom", y == 0), ("top", y + bh == h), ("left", x == 0), ("right", x + bw == w)) if hit}
        if len(touched) == 2 and touched not in ({"bottom", "top"}, {"left", "right"}):
            corners.append(touched)
        elif len(touched) == 1:
            sides.append(touched)
        else:
            return "other"
    if not corners and not sides:
        return "rect"
    if not sides and len(corners) == 1:
        return "L"
    if not corners and len(sides) == 1:
        return "U"
    if not sides and len(corners) == 2:
        return "T" if corners[0] & corners[1] else "Z"
    return "other"


def outline_kind(scene: Scene) -> str:
    """The outline's kind: the generator's (scene.meta["outline"], a name or a mapping with
    "kind") where it records one, else measured from the rooms (`rooms_outline_kind`)."""
    meta = scene.meta.get("outline")
    if isinstance(meta, str):
        return meta
    if isinstance(meta, Mapping) and isinstance(meta.get("kind"), str):
        return meta["kind"]
    return rooms_outline_kind([r.polygon_xy_m for r in scene.rooms])


# ----------------------------------------------------------------------------- houses

def house_record(scene: Scene, topdown: TopDownMaps | None = None) -> dict:
    """The numbers of one house that the world's statistics sum (small: the house and its
    top-down maps need not be kept)."""
    ext = scene.bounds_m[1, :2] - scene.bounds_m[0, :2]
    rec = {
        "rooms": len(scene.rooms), "floor_area_m2": float(sum(r.area_m2 for r in scene.rooms)),
        "footprint_long_m": float(ext.max()), "footprint_short_m": float(ext.min()), "outline": outline_kind(scene),
        "room_areas": [(r.room_type, r.area_m2) for r in scene.rooms],
        "objects": Counter(o.category or "unlabelled" for o in scene.objects),
    }
    if topdown is not None:
        rec["traversable_m2"] = float(topdown.traversable.sum() * topdown.grid.cell_size_m**2)
    return rec


def house_stats(records: list[dict]) -> dict:
    """Rooms, areas, footprints, outline kinds, room types and objects per house of a list
    of `house_record`s."""
    h = len(records)
    out = {"houses": h}
    for key, name in (("rooms", "rooms_per_house"), ("floor_area_m2", "floor_area_m2_per_house"),
                      ("traversable_m2", "traversable_m2_per_house"), ("footprint_long_m", "footprint_long_m"),
                      ("footprint_short_m", "footprint_short_m")):
        out[name] = distribution(r[key] for r in records if key in r)
    kinds = Counter(r["outline"] for r in records)
    out["outline_kinds"] = {k: kinds[k] / h for k in [*OUTLINE_KINDS, *sorted(set(kinds) - set(OUTLINE_KINDS))] if kinds[k]}
    total = sum(r["floor_area_m2"] for r in records)
    room_types = {}
    for t in sorted({t for r in records for t, _ in r["room_areas"]}):
        areas = [a for r in records for u, a in r["room_areas"] if u == t]
        room_types[t] = {
            "rooms_per_house": len(areas) / h, "houses_with": sum(any(u == t for u, _ in r["room_areas"]) for r in records) / h,
            "area_m2": distribution(areas), "floor_share": sum(areas) / total if total else float("nan"),
        }
    out["room_types"] = room_types
    objects = {}
    for c in [*SEMANTIC_CATEGORIES, "unlabelled"]:
        counts = [r["objects"][c] for r in records]
        objects[c] = {**distribution(counts), "houses_with": sum(n > 0 for n in counts) / h}
    objects["all"] = distribution(sum(r["objects"].values()) for r in records)
    out["objects_per_house"] = objects
    return out


# ------------------------------------------------------------------------ tendencies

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


def _opening_pairs(scenes) -> tuple[Counter, Counter]:
    """(openings per sorted pair of room types, opening ends per room type); openings with
    an unknown room (-1, as in scans) left out."""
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
    return pairs, ends


def _lift(pairs: Counter, ends: Counter, a: str, b: str) -> float | None:
    n, e = sum(pairs.values()), sum(ends.values())
    if not ends[a] or not ends[b]:
        return None
    return pairs[(a, b)] / (n * (ends[a] / e) * (ends[b] / e) * (1 if a == b else 2))


def adjacency_lift(scenes: list[Scene]) -> dict[str, dict]:
    """How much more often than chance an opening joins rooms of two types.

    Per unordered pair of room types (a, b): the openings (doors and passages) joining
    them, against what independent ends would give: N * p_a * p_b (times 2 for a != b),
    N the openings between typed rooms, p_t the share of opening ends in rooms of type t.
    A lift of 1 is no tendency; real houses put bathrooms by bedrooms, kitchens by dining
    rooms, bedrooms together (lifts well above 1), which is what tells an agent in one room
    where an unseen room lies."""
    pairs, ends = _opening_pairs(scenes)
    return {f"{a}-{b}": {"openings": k, "lift": _lift(pairs, ends, a, b)} for (a, b), k in sorted(pairs.items())}


def zoned_lifts(scenes: list[Scene], pairs: tuple[tuple[str, str], ...] = ZONED_PAIRS) -> dict[str, dict]:
    """adjacency_lift of the given pairs, also where no opening joins them (lift 0), and
    None where a type has no opening at all (absent from the world)."""
    counts, ends = _opening_pairs(scenes)
    out = {}
    for a, b in (tuple(sorted(p)) for p in pairs):
        out[f"{a}-{b}"] = {"openings": counts[(a, b)], "lift": _lift(counts, ends, a, b)}
    return out


# -------------------------------------------------------------------------- the job

def measure(world: str, split: str, houses: int, progress: bool = True) -> dict:
    """Every statistic of houses 0..houses-1 of a split of a named world."""
    cfg = world_config(world)
    scenes, records = [], []
    for i in tqdm(range(houses), desc=f"{world} houses", disable=not progress):
        scene, td = generate_house_with_topdown(house_seed(split, i), cfg)
        scenes.append(scene)
        records.append(house_record(scene, td))
    return {"world": world, "split": split, **house_stats(records), "zoned_adjacency": zoned_lifts(scenes),
            "adjacency_lift": adjacency_lift(scenes), "cooccurrence": cooccurrence_stats(scenes)}


def _num(v) -> str:
    return "     -" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:6.2f}"


DIST_COLUMNS = ("mean", "min", "p10", "median", "p90", "max")


def dist_head(width: int = 30) -> str:
    """The header line over `dist_row`s."""
    return f"{'':{width}s} " + " ".join(f"{k:>6s}" for k in DIST_COLUMNS)


def dist_row(name: str, d: Mapping, width: int = 30) -> str:
    return f"{name:{width}s} " + " ".join(_num(d.get(k)) for k in DIST_COLUMNS)


def report(res: Mapping) -> str:
    """The printed table of `measure`'s numbers."""
    lines = [f"world {res['world']!r}, split {res['split']}, {res['houses']} houses", dist_head()]
    for key in ("rooms_per_house", "floor_area_m2_per_house", "traversable_m2_per_house", "footprint_long_m", "footprint_short_m"):
        lines.append(dist_row(key, res[key]))
    lines.append("outline kinds: " + ", ".join(f"{k} {v:.2f}" for k, v in res["outline_kinds"].items()))
    lines += ["", f"{'room type (area m2 per room)':30s} {'rooms/house':>11s} {'houses':>6s} {'floor':>6s}  area: mean p10 median p90"]
    for t, v in res["room_types"].items():
        a = v["area_m2"]
        lines.append(f"{t:30s} {v['rooms_per_house']:11.2f} {v['houses_with']:6.2f} {v['floor_share']:6.2f}  "
                     + " ".join(_num(a.get(k)) for k in ("mean", "p10", "median", "p90")))
    lines += ["", f"objects per house{'':13s}" + dist_head()[30:] + " houses_with"]
    for c, d in res["objects_per_house"].items():
        lines.append(dist_row(c, d) + ("" if "houses_with" not in d else f" {d['houses_with']:6.2f}"))
    lines += ["", "zoned room-type pairs: openings, lift over independent placement (-: a type absent)"]
    lines += [f"{k:30s} {v['openings']:6d} {_num(v['lift'])}" for k, v in res["zoned_adjacency"].items()]
    lines += ["", "co-occurrence"]
    lines += [f"{k:42s} {v:8.3f}" if isinstance(v, float) else f"{k:42s} {v:8d}" for k, v in res["cooccurrence"].items()]
    lines += ["", "room types joined by an opening: count, lift over independent placement"]
    for key, v in sorted(res["adjacency_lift"].items(), key=lambda kv: -kv[1]["lift"]):
        lines.append(f"{key:42s} {v['openings']:5d} {v['lift']:6.2f}")
    return "\n".join(lines)


def parser(prog: str | None = None, doc: str | None = __doc__):
    ap = stage_parser(doc, prog)
    ap.add_argument("--world", type=str, default=DEFAULT_WORLD, help=f"the named world measured (datagen/world/worlds.py), one of {list(WORLDS)}")
    ap.add_argument("--houses", type=int, default=200, help="houses measured (indices 0.. of the split)")
    ap.add_argument("--split", default="train", choices=list(SPLIT_SEEDS), help="procedural house split")
    ap.add_argument("--out", type=str, default="data/stats", help="folder of stats.json and config.yaml")
    ap.add_argument("--json", type=str | None, default=None, help="also write the numbers to this file")
    return ap


def check_args(ap, args) -> None:
    """The parser's error for an unknown world or a bad house count (before any house is made)."""
    if args.world not in WORLDS:
        ap.error(f"--world: {unknown_world(args.world)}")
    if args.houses < 1:
        ap.error(f"--houses must be >= 1, got {args.houses}")


def write(ap, args, results: dict) -> Path:
    """stats.json and config.yaml under --out (and the numbers to --json); the JSON's path."""
    path = save_results(ap, args, args.out, results, "stats.json")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(path.read_text())
    return path


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = parser(prog)
    args = ap.parse_args(argv)
    check_args(ap, args)
    res = measure(args.world, args.split, args.houses)
    print(report(res))
    print(f"[stats] -> {write(ap, args, res)}")


if __name__ == "__main__":
    main()
