"""The goal vocabulary: what a task's success is, as typed predicates over the names the scene gives.

One closed set of predicates for every benchmark: LIBERO's BDDL goals map onto it, and MetaWorld,
ManiSkill and robosuite state each task's goal in it (their adapters). A predicate says what must
hold at the end, never how to get there; the skill table (`faea.contract.skills.SKILL_TABLE`) says
which skill calls bring each one about, so a client can play any goal without knowing the task.
A goal the vocabulary cannot state says so instead (`faea.contract.results.Goal.unstated`).

Arguments are names as reset's geometry gives them, in three roles: an `object` (something that
moves, in `geometry.objects`), a `target` (where it goes: an object, a goal region or point of
`geometry.regions`; for On, a list of objects it rests on together) and a `fixture` (something
switched: an object that owns joints, or a region whose joints a goal tests).
"""

from __future__ import annotations

from enum import Enum
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Role = Literal["object", "target", "fixture"]


class PredicateName(str, Enum):
    """The predicates, a closed set (their arguments: `SIGNATURES`; their meaning: `MEANING`)."""

    ON = "On"
    IN = "In"
    AT = "At"
    BESIDE = "Beside"
    ABOVE = "Above"
    INSERTED = "Inserted"
    LIFT = "Lift"
    UPRIGHT = "Upright"
    HOLDING = "Holding"
    OPEN = "Open"
    CLOSE = "Close"
    TURN_ON = "TurnOn"
    TURN_OFF = "TurnOff"
    PRESS = "Press"
    HAND_AT = "HandAt"
    WIPE = "Wipe"


P = PredicateName
SIGNATURES: dict[PredicateName, tuple[Role, ...]] = {
    **{name: ("object", "target") for name in (P.ON, P.IN, P.AT, P.BESIDE, P.ABOVE, P.INSERTED)},
    **{name: ("object",) for name in (P.LIFT, P.UPRIGHT, P.HOLDING)},
    **{name: ("fixture",) for name in (P.OPEN, P.CLOSE, P.TURN_ON, P.TURN_OFF, P.PRESS)},
    P.HAND_AT: ("target",),
    P.WIPE: ("target",),
}

MEANING: dict[PredicateName, str] = {
    P.ON: "On(object, target): the object rests on the target (an object or a region's top; a list: on all of them)",
    P.IN: "In(object, target): the object inside the target region or container",
    P.AT: "At(object, target): the object's centre at the target region or point (within its size or radius)",
    P.BESIDE: "Beside(object, target): the object on the same support as the target, next to it",
    P.ABOVE: "Above(object, target): the object held up, its centre higher than the target point",
    P.INSERTED: "Inserted(object, target): the object in the target hole or slot (or, a ring, around the target post)",
    P.LIFT: "Lift(object): the object lifted clear of what it rests on",
    P.UPRIGHT: "Upright(object): the object standing on its end, its long axis vertical",
    P.HOLDING: "Holding(object): the hand holds the object while the rest of the goal holds (a tool)",
    P.OPEN: "Open(fixture): a joint of the fixture inside its open range",
    P.CLOSE: "Close(fixture): every joint of the fixture inside its closed range",
    P.TURN_ON: "TurnOn(fixture): a joint of the fixture inside its on range",
    P.TURN_OFF: "TurnOff(fixture): every joint of the fixture inside its off range",
    P.PRESS: "Press(fixture): the fixture (a button, a nail, a handle) pushed in along its joint to its end",
    P.HAND_AT: "HandAt(target): the hand at the target point",
    P.WIPE: "Wipe(target): every marking of the target (geometry.markers) wiped off",
}


class Predicate(BaseModel):
    """One condition of a goal: a name from the closed set and its arguments, by role."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: PredicateName = Field(description="the predicate (faea's goal vocabulary; docs/skills.md)")
    object: str | None = Field(None, description="what must move or be held, as geometry.objects names it")
    target: str | list[str] | None = Field(None, description="where: an object, a region or point of geometry.regions")
    fixture: str | None = Field(None, description="what must be switched: an object owning joints, or a region")

    @model_validator(mode="after")
    def _signature(self) -> Predicate:
        wanted = set(SIGNATURES[self.name])
        given = {role for role in ("object", "target", "fixture") if getattr(self, role) is not None}
        if given != wanted:
            roles = ", ".join(SIGNATURES[self.name])
            raise ValueError(f"{self.name.value} takes ({roles}); got {', '.join(sorted(given)) or 'nothing'}")
        if isinstance(self.target, list) and (self.name is not PredicateName.ON or not self.target):
            raise ValueError("only On takes a list of targets (the objects it rests on together), and not an empty one")
        return self

    @classmethod
    def of(cls, name: str | PredicateName, *arguments: str | list[str]) -> Predicate:
        """The predicate with its arguments in its signature's order: ``Predicate.of("On", "bowl_1", "plate_1")``."""
        head = PredicateName(name)
        roles = SIGNATURES[head]
        if len(arguments) != len(roles):
            raise ValueError(f"{head.value} takes {len(roles)} arguments ({', '.join(roles)}), got {len(arguments)}")
        return cls(name=head, **dict(zip(roles, arguments, strict=True)))

    def arguments(self) -> dict[str, str | list[str]]:
        """Its arguments by role, in its signature's order."""
        return {role: getattr(self, role) for role in SIGNATURES[self.name]}

    def names(self) -> list[str]:
        """Every scene name it uses."""
        found: list[str] = []
        for value in self.arguments().values():
            found += value if isinstance(value, list) else [value]
        return found

    def __str__(self) -> str:
        shown = [f"[{', '.join(v)}]" if isinstance(v, list) else v for v in self.arguments().values()]
        return f"{self.name.value}({', '.join(shown)})"
