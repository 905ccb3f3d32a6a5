"""From an instruction and the state's names to skills: the scripted agent for tabletop benchmarks.

The plan reads only tool results: the instruction's words choose the skill ("push", "stack",
"insert", "rolls", "upright", "use it to poke", "pyramid"); the objects it names are found among
the state's fields (``cubeA_pos`` for "cube A", ``peg_pos`` for "the peg"); where things go comes
from the state's goal fields (``goal_pos``, ``bin_pos``, ``<object>_goal_pos``, a ``*_hole`` or a
``goal_pos``/``goal_rpy`` pose) and the thresholds in ``goal.success``. The task id is never read.
After a failed try the skill that was running when it ended reflects on the last state and leaves
`Lessons` for the next plan (the simulator replays the same seed, so the same plan would fail the
same way).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np

from faea.skills import Move, NoSkillError, TryReport
from faea.skills.carrying import Carry
from faea.skills.constants import CLOSED, OPEN, RELEASE_GAP_BOX_SUPPORT
from faea.skills.failure import Failure
from faea.skills.handling import Grab, Hold, hand_yaw
from faea.skills.insertion import ToolPush, plan_insertion
from faea.skills.lessons import Lessons, Reflects
from faea.skills.motions import Push, StandUp, Strike
from faea.skills.pick_place import Sequence
from faea.skills.world import World, reach_along, wrap

# The instruction's words -> the skill that does it (the first that matches).
KINDS: tuple[tuple[str, str], ...] = (
    ("wipe", r"\bwipe"),
    ("door", r"\bopen the door"),
    ("pyramid", r"\bpyramid\b"),
    ("stand", r"\bupright\b"),
    ("strike", r"\brolls?\b"),
    ("tool-push", r"\buse (?:it|the \w+) to (?:poke|push)\b"),
    ("tool-pull", r"\btool to pull\b"),  # a hook's pull: no skill yet
    ("insert", r"\b(?:insert|plug)\b"),
    ("fit", r"\bfit\b.*\bonto\b"),
    ("push", r"\b(?:push|pull)\b(?!.*\btool\b)"),
    ("stack", r"\bstack\b"),
    ("place", r"\b(?:put|place)\b"),
    ("pick", r"\b(?:pick up|lift)\b"),
)


def kind_of(instruction: str) -> str | None:
    text = instruction.lower()
    return next((kind for kind, pattern in KINDS if re.search(pattern, text)), None)


def tokens(name: str) -> list[str]:
    """A state name's words: ``cubeA`` -> cube, a; ``box_hole`` -> box, hole; ``SquareNut`` -> square, nut."""
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", name).replace("_", " ")
    return [t.lower() for t in spaced.split() if t]


def mention(text: str, name: str) -> int | None:
    """Where the instruction names the object: its words in order ("cube a"), or its name ("cubea")."""
    words = tokens(name)
    found = re.search(r"\b" + r"\s+".join(map(re.escape, words)) + r"s?\b", text)
    if found is None:
        found = re.search(r"\b" + re.escape(name.lower()) + r"\b", text)
    return found.start() if found else None


def things(world: World) -> list[str]:
    """The objects that move (a size in the geometry and a position in the state), named first first."""
    text = world.instruction.lower()
    names = [n for n in world.objects() if f"{n}_pos" in world.state and "pos" not in world.objects()[n]]
    return sorted(names, key=lambda n: (mention(text, n) is None, mention(text, n) or 0))


def success_text(world: World) -> str:
    return str(world.goal.get("success", ""))


def threshold(world: World, name: str) -> Any:
    """One of the goal's success thresholds (`faea.contract.results.Thresholds`), or None."""
    return (world.goal.get("thresholds") or {}).get(name)


def goal_of(world: World, name: str) -> Callable[[World], np.ndarray]:
    """Where `name` goes: its own ``<name>_goal_pos``, else the task's ``goal_pos``."""
    field = f"{name}_goal_pos" if f"{name}_goal_pos" in world.state else "goal_pos"
    if field not in world.state:
        raise NoSkillError(f"no goal position for {name} in the state ({', '.join(world.state)})")
    return lambda w: np.asarray(w.state[field], dtype=float)


def resting_on(name: str, support: str) -> Callable[[World], np.ndarray]:
    """The origin of `name` with its bottom `RELEASE_GAP_BOX_SUPPORT` above the top of `support`."""

    def where(w: World) -> np.ndarray:
        below = float(w.pos(name)[2]) - w.box(name).bottom
        return np.array([*w.pos(support)[:2], w.box(support).top + below + RELEASE_GAP_BOX_SUPPORT])

    return where


def holding(kind: str, world: World) -> list[Any]:
    """A still hand at the end, where the benchmark wants the robot at rest."""
    if threshold(world, "at_rest"):
        return [Hold(OPEN if kind in ("stack", "place", "pyramid") else CLOSED)]
    return []


def plan(world: World, lessons: Lessons) -> list[Any]:
    """The skills for this task, from the instruction, the state's names and the success condition."""
    kind = kind_of(world.instruction)
    names = things(world)
    if kind is None or (not names and kind != "wipe"):
        raise NoSkillError(
            f"no scripted skill for {world.instruction!r} (goal: {success_text(world) or 'none given'}); "
            "set ANTHROPIC_API_KEY to run Claude on it"
        )
    builder = builders().get(kind)
    if builder is None:
        raise NoSkillError(
            f"no scripted skill to {kind} for {world.instruction!r} (goal: {success_text(world)}); "
            "set ANTHROPIC_API_KEY to run Claude on it"
        )
    return builder(world, names, lessons) + holding(kind, world)


def builders() -> dict[str, Callable[[World, list[str], Lessons], list[Any]]]:
    """Every skill builder: the tabletop ones here, the door and wiping ones in `robosuite`."""
    from faea.skills.robosuite import BUILDERS as MORE

    return {**BUILDERS, **MORE}


def _pick(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    obj = names[0]
    if "goal_pos" in world.state or f"{obj}_goal_pos" in world.state:  # pick it up and bring it there
        return [Grab(obj, lessons=lessons), Carry(obj, goal_of(world, obj), tolerance=0.005, hold=3)]
    rise = threshold(world, "lift_m") or 0.04  # lift: higher than the condition says
    start = world.pos(obj)
    return [Grab(obj, lessons=lessons), Carry(obj, lambda w: start + np.array([0.0, 0.0, rise + 0.03]), hold=3)]


def _push(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    obj = names[0]
    radius = threshold(world, "horizontal_m") or threshold(world, "distance_m") or 0.02
    return [Push(obj, goal_of(world, obj), tolerance=radius / 2, lessons=lessons)]


def _stack(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    obj, support = names[0], names[1]
    return [Grab(obj, lessons=lessons), Carry(obj, resting_on(obj, support), approach=0.03, release=True)]


def _place(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    """Into a container named in the state (``bin_pos``): its centre, at the height the condition says;
    or each object into its own place (``<object>_goal_pos``)."""
    own = [n for n in names if f"{n}_goal_pos" in world.state]
    if own:
        return [skill for n in own for skill in _into_own_place(world, n, lessons)]
    obj = names[0]
    containers = [n for n in names[1:] if mention(world.instruction.lower(), n) is not None]
    if not containers:
        raise NoSkillError(f"no container named in {world.instruction!r} among {names}")
    container = containers[0]
    above = threshold(world, "above_m")

    def where(w: World) -> np.ndarray:
        base = w.pos(container)
        height = above if above is not None else w.box(container).top - base[2] + w.box(obj).half[2]
        return base + np.array([0.0, 0.0, height + RELEASE_GAP_BOX_SUPPORT + lessons.release_dz])

    return [Grab(obj, lessons=lessons), Carry(obj, where, approach=0.03, tolerance=0.003, release=True)]


DROP = 0.03  # an object let go into its compartment falls from this high above its goal point


def _into_own_place(world: World, obj: str, lessons: Lessons) -> list[Any]:
    """Into the compartment at ``<obj>_goal_pos``: crossing at the top of the workspace (a bin's walls
    are not in the geometry), let go with its bottom `DROP` above the goal point, and back off up
    (robosuite counts it only with the hand away)."""
    goal = goal_of(world, obj)

    def where(w: World) -> np.ndarray:
        below = float(w.pos(obj)[2]) - w.box(obj).bottom
        return goal(w) + np.array([0.0, 0.0, below + DROP + lessons.release_dz])

    top = float(world.high[2]) - 0.01
    carry = Carry(obj, where, approach=0.05, tolerance=0.01, release=True, retreat=0.1, transit=top)
    return [Grab(obj, lessons=lessons), carry]


HANDLE_PAD = 0.025  # a handle is gripped this far inside its end (a finger pad's width)


def _fit(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    """Each ring (a nut) over its post (``<ring>_goal_pos``) and down onto the table around it.

    The ring is held by its handle: the end of its box away from its origin (the ring's centre is
    the origin; the box reaches further on the handle side), a finger pad inside that end. The post's
    height is not in the state: the ring crosses at the top of the workspace and is lowered to the
    height it rested at, which only a ring around the post reaches."""
    skills: list[Any] = []
    for ring in [n for n in names if f"{n}_goal_pos" in world.state]:
        half = world.box(ring).horizontal_extents()[1]
        handle_side = lambda w, r=ring: 2 * w.box(r).center - w.pos(r)  # noqa: E731 - beyond the box centre
        rest_z = float(world.pos(ring)[2])
        goal = goal_of(world, ring)
        where = lambda w, g=goal, z=rest_z: np.array([*g(w)[:2], z + 0.005])  # noqa: E731
        top = float(world.high[2]) - 0.01
        skills += [
            Grab(ring, along=half - HANDLE_PAD, toward=handle_side, lessons=lessons),
            Carry(
                ring,
                where,
                approach=0.05,
                tolerance=0.01,
                release=True,
                retreat=0.1,
                transit=top,
                far_side=True,
                guided=True,
            ),
        ]
    return skills


def _stand(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    return [StandUp(names[0], lessons=lessons)]


def _strike(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    return [Strike(names[0], goal_of(world, names[0]), lessons=lessons)]


def _tool_push(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    tool, obj = names[0], names[1]
    half = world.box(tool).horizontal_extents()[1]
    toward = lambda w: w.pos(obj)  # noqa: E731 - the tool's far end (its tip) points at the object
    return [
        Grab(tool, along=-half / 2, toward=toward, lessons=lessons),
        ToolPush(tool, obj, goal_of(world, obj), lessons=lessons),
    ]


def _pyramid(world: World, names: list[str], lessons: Lessons) -> list[Any]:
    """ "C on top of A and B": A beside B on B's face away from C (aligned with B), then C on both."""
    text = world.instruction.lower()
    cut = text.find("on top of")
    before = [n for n in names if (mention(text, n) or 10**6) < cut]
    top = max(before, key=lambda n: mention(text, n) or 0) if before else names[-1]
    base, anchor = [n for n in names if n != top][:2]
    face = face_away(world, anchor, top)
    gap = 0.01  # apart by this much: set down beside, not onto, the anchor

    def beside(w: World) -> np.ndarray:
        spacing = reach_along(w, anchor, face) + reach_along(w, base, face) + gap
        below = float(w.pos(base)[2]) - w.box(base).bottom
        return np.array(
            [*(w.pos(anchor)[:2] + face[:2] * spacing), w.box(anchor).bottom + below + RELEASE_GAP_BOX_SUPPORT]
        )

    def on_both(w: World) -> np.ndarray:
        below = float(w.pos(top)[2]) - w.box(top).bottom
        middle = (w.pos(base) + w.pos(anchor)) / 2
        return np.array([*middle[:2], max(w.box(base).top, w.box(anchor).top) + below + RELEASE_GAP_BOX_SUPPORT])

    return [
        Grab(base, lessons=lessons),
        Carry(base, beside, approach=0.03, release=True, orientation=AlignYaw(base, anchor, face)),
        Grab(top, lessons=lessons),
        Carry(top, on_both, approach=0.03, release=True, orientation=AlignYaw(top, anchor)),
    ]


def face_away(world: World, anchor: str, other: str) -> np.ndarray:
    """Of the anchor's four side faces, the normal pointing farthest from `other`."""
    axes = world.box(anchor).axes
    normals = [sign * axes[:, i] * np.array([1.0, 1.0, 0.0]) for i in range(3) for sign in (1.0, -1.0)]
    normals = [n / np.linalg.norm(n) for n in normals if np.linalg.norm(n) > 0.5]
    away = world.pos(anchor) - world.pos(other)
    return max(normals, key=lambda n: float(np.dot(n[:2], away[:2])))


class AlignYaw:
    """A hand orientation (pointing down) that turns the held object's yaw onto another's (mod 90°).

    Set down `beside` a neighbour (a horizontal direction), the opening fingers must not push it:
    of the four quarter turns that align, the one whose closing axis runs along the shared face.
    """

    def __init__(self, held: str, like: str, beside: np.ndarray | None = None) -> None:
        self.held, self.like, self.beside = held, like, beside

    def __call__(self, world: World) -> list[float] | None:
        held = float(world.state.get(f"{self.held}_rpy", [0, 0, 0])[2])
        like = float(world.state.get(f"{self.like}_rpy", [0, 0, 0])[2])
        turn = (wrap(like - held) + 45.0) % 90.0 - 45.0
        now = hand_yaw(world)

        def cost(t: float) -> float:
            if self.beside is None:
                return abs(t)
            closing = np.radians(now + t + world.closing_offset)
            along = abs(float(np.cos(closing) * self.beside[0] + np.sin(closing) * self.beside[1]))
            return abs(t) + 180.0 * along + (1000.0 if abs(wrap(now + t - world.reset_yaw)) > 120 else 0.0)

        best = min((turn + k * 90.0 for k in (-2, -1, 0, 1, 2)), key=cost)
        return world.down(wrap(now + best))


BUILDERS: dict[str, Callable[[World, list[str], Lessons], list[Any]]] = {
    "pick": _pick,
    "push": _push,
    "stack": _stack,
    "place": _place,
    "stand": _stand,
    "strike": _strike,
    "tool-push": _tool_push,
    "pyramid": _pyramid,
    "insert": plan_insertion,
    "fit": _fit,
}


class TabletopStrategy:
    """Plays the plan for the instruction, re-planned at every try with what earlier tries taught."""

    def __init__(self, task: str, lessons: Lessons | None = None) -> None:
        self.task = task
        self.lessons = lessons or Lessons()
        self.world: World | None = None
        self.sequence: Sequence | None = None

    def start(self, opening: dict[str, Any], attempt: int, previous: TryReport | None) -> None:
        if previous is not None and not previous.success and self.world is not None and self.sequence is not None:
            self.reflect(previous)
        self.world = World(opening)
        self.sequence = Sequence(plan(self.world, self.lessons))

    def reflect(self, previous: TryReport) -> None:
        """The skill that was running when the try ended reads the last state and leaves a lesson."""
        assert self.world is not None and self.sequence is not None
        end = World(self.world.opening)
        end.update(previous.last_state)
        skills = self.sequence.skills
        skill = skills[min(self.sequence.index, len(skills) - 1)]
        if isinstance(skill, Hold) and self.sequence.index > 0:
            skill = skills[self.sequence.index - 1]
        if isinstance(skill, Reflects):
            skill.reflect(end, self.lessons)
        else:
            self.lessons.careful(previous, type(skill).__name__)

    @property
    def failure(self) -> Failure | None:
        return self.sequence.failed if self.sequence is not None else None

    @property
    def notes(self) -> list[str]:
        return self.lessons.notes

    def next_move(self, state: dict[str, Any]) -> Move | None:
        assert self.world is not None and self.sequence is not None
        self.world.update(state)
        return self.sequence.next_move(self.world)


def covers(task_instruction: str) -> bool:
    """Whether an instruction names a skill there is (the objects and goals are checked at reset)."""
    return kind_of(task_instruction) in builders()


__all__ = ["CLOSED", "TabletopStrategy", "covers", "kind_of", "plan"]
