"""Room programmes of Matterport3D-scale houses: which rooms, how big, in which zone.

A programme lists the rooms of one house (corridors aside: the layout, datagen/world/
zoning.py, adds one per private wing) in the groups the layout keeps together:

- `public`: entryway, living room, dining room, kitchen, in zone order (the dining room
  between the living room and the kitchen, the entry, and in larger houses a hall, at
  the living room's end);
- `service`: family room, office, laundry, utility room, half bath ("toilet"), garage: a
  service wing where the outline has one, else appended to the public rooms next to the
  kitchen;
- `private`: units that stay side by side, each a bedroom with its closet and, for the
  master bedroom, its bathroom (a suite), or a shared bathroom, or a linen closet.

Counts follow real homes rather than the room count: two to four bedrooms, one to three
toilets in all (bathrooms and half baths), one kitchen, living and dining room; a larger
house gets more closets, service rooms, halls and a garage, not more instances of every
target: floor where no goal is in sight, as in real homes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Floor area (m^2) per room type in Matterport3D-scale houses: (low, high).
MP3D_AREA_M2: dict[str, tuple[float, float]] = {
    "living_room": (14.0, 21.0),
    "family_room": (12.0, 18.0),
    "kitchen": (10.0, 17.0),
    "dining_room": (10.5, 15.0),
    "bedroom": (10.0, 14.5),
    "bathroom": (4.0, 7.0),
    "toilet": (2.0, 3.2),
    "closet": (2.0, 4.0),
    "office": (8.0, 13.0),
    "laundry": (4.0, 7.0),
    "entryway": (4.5, 9.0),
    "utility_room": (3.0, 6.0),
    "corridor": (7.0, 13.0),  # a hall in the public zone (the private corridors follow their blocks)
    "garage": (18.0, 30.0),
}
MASTER_BEDROOM_M2 = (14.0, 20.0)
MASTER_BATHROOM_M2 = (6.0, 9.5)
MAX_BEDROOMS = 4
BEDROOM_SHARE = (0.1, 0.17)  # bedrooms per room of the house: three in a house of 20 rooms, mostly
MAX_TOILETS = 3  # bathrooms and half baths together
PUBLIC_CORE = ("living_room", "dining_room", "kitchen")
HALL_PROBABILITY = 0.8  # houses of HALL_MIN_ROOMS rooms or more: a hall in the public zone
HALL_MIN_ROOMS = 11
GARAGE_PROBABILITY = 0.9  # houses of GARAGE_MIN_ROOMS rooms or more: an attached garage (no target in it)
GARAGE_MIN_ROOMS = 10


@dataclass
class ProgRoom:
    """One room of a programme: its type, its target area, its suite (-1: none)."""

    room_type: str
    area_m2: float
    suite: int = -1


@dataclass
class Programme:
    public: list[ProgRoom] = field(default_factory=list)  # in zone order
    service: list[ProgRoom] = field(default_factory=list)  # in zone order
    private: list[list[ProgRoom]] = field(default_factory=list)  # units, in order

    @property
    def n_rooms(self) -> int:
        return len(self.public) + len(self.service) + sum(len(u) for u in self.private)

    def room_types(self) -> list[str]:
        return [r.room_type for r in self.public + self.service] + [r.room_type for u in self.private for r in u]


def _area(room_type: str, rng: np.random.Generator) -> float:
    return float(rng.uniform(*MP3D_AREA_M2[room_type]))


def room_counts(n_rooms: int, rng: np.random.Generator) -> dict[str, int]:
    """How many rooms of each type a house of n_rooms (private corridors aside) has.

    The essentials (living room, kitchen, dining room, bedrooms, bathrooms) first; the rest
    drawn from the optional types by weight, each up to its own maximum, so that bedrooms
    and bathrooms grow slowly with the house and closets and service rooms fill it."""
    if n_rooms < 4:
        raise ValueError(f"a Matterport3D-scale programme needs at least 4 rooms, got {n_rooms}")
    beds = int(np.clip(round(n_rooms * rng.uniform(*BEDROOM_SHARE)), 2, MAX_BEDROOMS))
    baths = int(np.clip(round(beds * rng.uniform(0.25, 0.55)), 1, MAX_TOILETS - 1))
    counts = {"living_room": 1, "kitchen": 1, "dining_room": int(n_rooms >= 9 or rng.random() < 0.8),
              "bedroom": beds, "bathroom": baths}
    while sum(counts.values()) > n_rooms:  # a small house: fewer of the essentials
        if counts["bedroom"] > 2:
            counts["bedroom"] -= 1
        elif counts["bathroom"] > 1:
            counts["bathroom"] -= 1
        elif counts["dining_room"]:
            counts["dining_room"] = 0
        else:
            counts["bedroom"] -= 1
    if n_rooms >= HALL_MIN_ROOMS and rng.random() < HALL_PROBABILITY:
        counts["corridor"] = 1
    if n_rooms >= GARAGE_MIN_ROOMS and rng.random() < GARAGE_PROBABILITY:
        counts["garage"] = 1
    # optional types: (weight, most of it, smallest house that has it)
    optional = {
        "entryway": (3.0, 1, 9),
        "closet": (3.0, counts["bedroom"] + 2, 0),
        "laundry": (2.5, 1, 9),
        "toilet": (1.0, min(1, MAX_TOILETS - counts["bathroom"]), 12),
        "office": (2.0, 1, 10),  # one: its desk chair and the dining chairs are the house's chairs
        "family_room": (2.0, 1, 12),
        "utility_room": (1.0, 1 + int(n_rooms >= 20), 13),
    }
    while sum(counts.values()) < n_rooms:
        kinds = [k for k, (_w, most, smallest) in optional.items() if counts.get(k, 0) < most and n_rooms >= smallest]
        if kinds:
            w = np.array([optional[k][0] for k in kinds])
            k = kinds[int(rng.choice(len(kinds), p=w / w.sum()))]
        elif counts["bedroom"] < MAX_BEDROOMS:
            k = "bedroom"
        else:
            k = "closet"
        counts[k] = counts.get(k, 0) + 1
    return counts


def make_programme(n_rooms: int, rng: np.random.Generator) -> Programme:
    """The rooms of one house, grouped by zone and suite (see the module docstring)."""
    counts = room_counts(n_rooms, rng)
    beds, baths, closets = counts["bedroom"], counts["bathroom"], counts.get("closet", 0)
    prog = Programme()

    # private: suites of bedroom + closet (+ ensuite bathroom for the master)
    suites: list[list[ProgRoom]] = []
    ensuite = baths >= 2 or rng.random() < 0.2
    for i in range(beds):
        master = i == 0
        bed = ProgRoom("bedroom", float(rng.uniform(*MASTER_BEDROOM_M2)) if master else _area("bedroom", rng), i)
        unit = [bed]
        if closets and rng.random() < (0.85 if master else 0.5):
            closets -= 1
            unit.insert(0 if rng.random() < 0.5 else 1, ProgRoom("closet", _area("closet", rng), i))
        if master and ensuite:
            baths -= 1
            bath = ProgRoom("bathroom", float(rng.uniform(*MASTER_BATHROOM_M2)), i)
            # the bathroom on the bedroom's other side from its closet
            unit = [bath, *unit] if unit[-1].room_type == "closet" else [*unit, bath]
        suites.append(unit)
    shared = [[ProgRoom("bathroom", _area("bathroom", rng))] for _ in range(baths)]
    prog.private = [suites[0]]
    rest = suites[1:]
    for bath in shared:  # each shared bathroom beside a bedroom of the children's wing
        rest.insert(int(rng.integers(0, len(rest) + 1)), bath)
    prog.private += rest

    # public: entry (with a coat closet and a half bath nearby), living, dining, kitchen
    public = [ProgRoom(t, _area(t, rng)) for t in PUBLIC_CORE for _ in range(counts.get(t, 0))]
    front: list[ProgRoom] = []
    if counts.get("entryway"):
        front.append(ProgRoom("entryway", _area("entryway", rng)))
        if closets and rng.random() < 0.5:
            closets -= 1
            front.append(ProgRoom("closet", _area("closet", rng)))
    if counts.get("corridor"):  # a hall between the entry and the living room
        front.append(ProgRoom("corridor", _area("corridor", rng)))
    service: list[ProgRoom] = []
    for _ in range(counts.get("toilet", 0)):
        (front if front and rng.random() < 0.6 else service).append(ProgRoom("toilet", _area("toilet", rng)))
    prog.public = front + public

    # service rooms: family room first (beside the kitchen), then office, laundry, utility,
    # the garage at the wing's end
    for t in ("family_room", "office", "laundry", "utility_room", "garage"):
        for _ in range(counts.get(t, 0)):
            room = ProgRoom(t, _area(t, rng))
            if t == "laundry" and rng.random() < 0.35:
                prog.private.insert(int(rng.integers(1, len(prog.private) + 1)), [room])
            else:
                service.append(room)
    order = {"family_room": 0, "toilet": 1, "office": 2, "laundry": 3, "utility_room": 4, "garage": 5}
    prog.service = sorted(service, key=lambda r: order[r.room_type])
    for _ in range(closets):  # linen closets in the bedroom zone
        prog.private.insert(int(rng.integers(1, len(prog.private) + 1)), [ProgRoom("closet", _area("closet", rng))])
    return prog
