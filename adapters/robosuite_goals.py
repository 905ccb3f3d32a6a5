"""robosuite 1.4's goals in faea's goal vocabulary (`faea.contract.goals`), from each task's `_check_success`,
with the fixtures and regions they name.

- Lift: the cube lifted clear; Stack: cubeA on cubeB.
- PickPlace: each object in its own compartment of the right bin (a region per object,
  ``<object>_compartment``: the quarter of the bin and the 10 cm above its floor that the check tests).
- NutAssembly: each nut around its peg (the pegs are fixtures: ``peg1`` square, ``peg2`` round).
- Door: the door open (its hinge past 0.3 rad), its lever (``handle``) a latch that turns first.
- Wipe: every marking wiped off (``markers``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters.base import rounded
from faea.contract.goals import Predicate
from faea.contract.rotations import rpy

COMPARTMENT_HEIGHT = 0.1  # robosuite counts an object in its compartment below the bin's floor + 10 cm
DOOR_OPEN = 0.3  # rad: robosuite's Door succeeds with the hinge opened past this
NUT_PEGS = {"SquareNut": "peg1", "RoundNut": "peg2"}


def stated_goal(task: str, objects: list[str]) -> dict[str, Any]:
    """The task's predicates (`objects`: the objects its state reports, in its order)."""
    if task == "Lift":
        predicates = [Predicate.of("Lift", "cube")]
    elif task == "Stack":
        predicates = [Predicate.of("On", "cubeA", "cubeB")]
    elif task.startswith("PickPlace"):
        predicates = [Predicate.of("In", name, f"{name}_compartment") for name in objects]
    elif task.startswith("NutAssembly"):
        predicates = [Predicate.of("Inserted", name, NUT_PEGS[name]) for name in objects if name in NUT_PEGS]
    elif task == "Door":
        predicates = [Predicate.of("Open", "door")]
    elif task == "Wipe":
        predicates = [Predicate.of("Wipe", "markers")]
    else:
        return {"unstated": f"no goal is stated for robosuite's {task}"}
    return {"predicates": [p.model_dump(mode="json", exclude_none=True) for p in predicates]}


def compartments(env: Any, goals: dict[str, Any]) -> dict[str, Any]:
    """A region per object of PickPlace: its compartment of the right bin, from the bin's size and the
    object's goal point (the compartment's centre on the bin's floor)."""
    size = np.asarray(env.bin_size, dtype=np.float64)
    half = [float(size[0]) / 4, float(size[1]) / 4, COMPARTMENT_HEIGHT / 2]
    regions = {}
    for field, point in goals.items():
        center = np.asarray(point, dtype=np.float64) + np.array([0.0, 0.0, COMPARTMENT_HEIGHT / 2])
        regions[field.removesuffix("_goal_pos") + "_compartment"] = {"size": rounded(half), "pos": rounded(center)}
    return regions


def pegs(env: Any, box: Any) -> dict[str, Any]:
    """NutAssembly's pegs as fixtures: their collision boxes and fixed poses (`box(model, body, data)`)."""
    model, data = env.sim.model, env.sim.data
    found = {}
    for peg in NUT_PEGS.values():
        body = model.body_name2id(peg)
        found[peg] = {**box(model, body, data), "pos": rounded(data.body_xpos[body]),
                      "rpy": rpy(data.body_xmat[body].reshape(3, 3))}  # fmt: skip
    return found


def door_joints(env: Any) -> dict[str, Any]:
    """The door's hinge (open past `DOOR_OPEN`) and its lever, named as the state names their positions
    (``hinge_qpos``, ``handle_qpos``): the lever is the latch that must turn before the hinge moves."""
    model, data = env.sim.model, env.sim.data
    hinge_joint, latch_joint = env.door.joints[:2]

    def described(name: str) -> dict[str, Any]:
        j = model.joint_name2id(name)
        return {"of": "door", "type": "hinge", "unit": "rad", "range": rounded(model.jnt_range[j]),
                "axis": rounded(data.xaxis[j]), "anchor": rounded(data.xanchor[j])}  # fmt: skip

    hinge = {**described(hinge_joint), "open": [DOOR_OPEN, None], "closed": [None, DOOR_OPEN], "latch": "handle"}
    return {"hinge": hinge, "handle": described(latch_joint)}
