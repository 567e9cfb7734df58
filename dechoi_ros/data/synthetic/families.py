"""Action families of the FullBodyManipulation annotations: proportions, objects, instructions.

Proportions follow the real text annotations roughly (lift-move-put down about
30 %, pull 15 %, lift-rotate 13 %, kick 10 %, push 8 %, push-then-pull 8 %,
kick-then-carry 5 %, hold-and-turn 4 %, a few rarer ones).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ALL_OBJECTS = ("largebox", "smallbox", "plasticbox", "suitcase", "trashcan", "monitor", "floorlamp",
               "clothesstand", "tripod", "woodchair", "whitechair", "smalltable", "largetable")
KICKABLE = ("largebox", "smallbox", "plasticbox", "suitcase", "trashcan", "woodchair", "whitechair", "smalltable")
LIGHT = ("largebox", "smallbox", "plasticbox", "trashcan", "whitechair")
FLOOR_SLIDERS = ("largebox", "smallbox", "plasticbox", "suitcase", "trashcan", "woodchair", "whitechair",
                 "smalltable", "largetable", "floorlamp", "clothesstand", "tripod")
TILTABLE = ("floorlamp", "clothesstand", "tripod", "largebox", "suitcase", "trashcan", "monitor",
            "woodchair", "whitechair", "plasticbox")
EDGE_DRAG = ("largebox", "suitcase", "largetable", "smalltable", "plasticbox", "woodchair", "whitechair")

DISPLAY_NAMES = {
    "largebox": "large box", "smallbox": "small box", "plasticbox": "plastic box",
    "floorlamp": "floor lamp", "clothesstand": "clothes stand", "woodchair": "wooden chair",
    "whitechair": "white chair", "smalltable": "small table", "largetable": "large table",
}


@dataclass(frozen=True)
class Family:
    name: str
    weight: float
    objects: tuple[str, ...]
    phrasings: tuple[str, ...]


FAMILIES: tuple[Family, ...] = (
    Family("lift_move_put", 0.30, ALL_OBJECTS, (
        "Lift the {o}, move the {o}, and put down the {o}.",
        "Pick up the {o}, carry it to another place, and put it down.",
        "Lift the {o}, walk with it, and set the {o} down.",
        "Carry the {o} to a new spot and put it down.",
        "Pick up the {o}, move it, and put the {o} back on the floor.",
    )),
    Family("pull_set_down", 0.15, ALL_OBJECTS, (
        "Pull the {o} and set the {o} down.",
        "Pull the {o} towards you and set it down.",
        "Grab the {o}, pull it backwards, and set it down.",
        "Pull the {o} along the floor and put it down.",
    )),
    Family("lift_rotate_set_down", 0.13, ALL_OBJECTS, (
        "Lift the {o}, rotate the {o}, and set the {o} down.",
        "Pick up the {o}, turn it around, and put it down.",
        "Lift the {o}, rotate it, and put the {o} down.",
        "Raise the {o}, twist it to face another way, and set it down.",
    )),
    Family("kick", 0.10, KICKABLE, (
        "Kick the {o}.",
        "Kick the {o} forward.",
        "Give the {o} a kick.",
        "Kick the {o} with your foot.",
    )),
    Family("push", 0.08, FLOOR_SLIDERS, (
        "Push the {o}.",
        "Push the {o} forward.",
        "Push the {o} across the floor.",
        "Walk forward pushing the {o}.",
    )),
    Family("push_pull", 0.08, FLOOR_SLIDERS, (
        "Push the {o}, and pull the {o}.",
        "Push the {o} forward and then pull it back.",
        "Push the {o}, then drag the {o} back.",
        "Push the {o} away and pull it towards you.",
    )),
    Family("kick_lift_carry", 0.05, tuple(o for o in KICKABLE if o != "smalltable") + ("smalltable",), (
        "Kick the {o}, lift the {o}, and carry the {o}.",
        "Kick the {o}, then pick it up and carry it.",
        "Kick the {o}, pick up the {o}, and move it.",
    )),
    Family("hold_turn", 0.04, ALL_OBJECTS, (
        "Hold the {o} and turn it to a new orientation.",
        "Hold the {o} and rotate it on the floor.",
        "Grab the {o} and turn it around.",
    )),
    Family("lift_overhead_carry", 0.03, LIGHT, (
        "Lift the {o} over your head and carry it.",
        "Raise the {o} above your head, walk with it, and put it down.",
        "Lift the {o} overhead, move it, and set it down.",
    )),
    Family("tilt", 0.02, TILTABLE, (
        "Tilt the {o} and put it back.",
        "Tilt the {o} towards you and set it upright.",
        "Tip the {o} and stand it back up.",
    )),
    Family("drag_edge", 0.02, EDGE_DRAG, (
        "Lift one side of the {o} and drag it.",
        "Drag the {o} by one edge.",
        "Raise one edge of the {o} and drag it backwards.",
    )),
)
FAMILY_BY_NAME = {f.name: f for f in FAMILIES}
FAMILY_NAMES = tuple(f.name for f in FAMILIES)


def family_weights() -> np.ndarray:
    w = np.array([f.weight for f in FAMILIES])
    return w / w.sum()


def display_name(obj: str) -> str:
    return DISPLAY_NAMES.get(obj, obj)


def sample_family(rng: np.random.Generator) -> Family:
    return FAMILIES[int(rng.choice(len(FAMILIES), p=family_weights()))]


def sample_object(family: Family, rng: np.random.Generator) -> str:
    """An object for a family; heavy ones (the large table) are rarer in lifting families."""
    objs = family.objects
    w = np.array([0.35 if (o == "largetable" and "lift" in family.name) else 1.0 for o in objs])
    return objs[int(rng.choice(len(objs), p=w / w.sum()))]


def instruction(family: Family, obj: str, rng: np.random.Generator) -> str:
    return family.phrasings[int(rng.integers(len(family.phrasings)))].format(o=display_name(obj))
