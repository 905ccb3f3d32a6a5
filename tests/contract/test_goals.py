"""The goal vocabulary (`faea.contract.goals`) and the skill table (`faea.contract.skills`): a closed set of
predicates with typed arguments, each turned into skill calls the same way on every benchmark."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from faea.contract import ResetResult
from faea.contract.goals import MEANING, SIGNATURES, Predicate, PredicateName
from faea.contract.results import Goal
from faea.contract.skills import SKILLS, SkillCall, skill_calls, snake_case, table_markdown

DOC = Path(__file__).parents[2] / "docs" / "skills.md"
BEGIN, END = "<!-- skill-table:begin -->", "<!-- skill-table:end -->"


def test_every_predicate_has_a_signature_a_meaning_and_skill_calls_the_tier_serves():
    for name in PredicateName:
        assert name in SIGNATURES and MEANING[name].startswith(f"{name.value}(")
        roles = SIGNATURES[name]
        predicate = Predicate.of(name, *(f"{role}_1" for role in roles))
        for graspable in (True, False):
            for call in skill_calls(predicate, graspable):
                assert call.tool in SKILLS, f"{predicate} maps to {call.tool}, which the tier does not serve"


def test_a_predicate_takes_exactly_its_signatures_arguments_and_says_which():
    assert Predicate.of("On", "bowl_1", "plate_1").arguments() == {"object": "bowl_1", "target": "plate_1"}
    with pytest.raises(ValidationError, match=r"Open takes \(fixture\); got object"):
        Predicate(name=PredicateName.OPEN, object="drawer_1")
    with pytest.raises(ValidationError, match="only On takes a list of targets"):
        Predicate(name=PredicateName.IN, object="a", target=["b", "c"])
    with pytest.raises(ValueError, match="'Stack' is not a valid PredicateName"):
        Predicate.of("Stack", "a", "b")
    lintel = Predicate.of("On", "cubeC", ["cubeA", "cubeB"])
    assert lintel.names() == ["cubeC", "cubeA", "cubeB"] and str(lintel) == "On(cubeC, [cubeA, cubeB])"


def test_the_skill_table_pick_and_place_push_a_fixture_skill_and_snake_case_for_the_rest():
    on = Predicate.of("On", "bowl_1", "plate_1")
    assert skill_calls(on) == [
        SkillCall("pick", {"object": "bowl_1"}),
        SkillCall("place", {"object": "bowl_1", "target": "plate_1", "relation": "on"}),
    ]
    assert skill_calls(on, graspable=False) == [SkillCall("push", {"object": "bowl_1", "target": "plate_1"})]
    assert [c.tool for c in skill_calls(Predicate.of("At", "cube", "goal"), reachable=False)] == ["push"]
    assert skill_calls(Predicate.of("TurnOn", "stove_1")) == [SkillCall("turn_on", {"fixture": "stove_1"})]
    assert [c.tool for c in skill_calls(Predicate.of("Inserted", "peg", "hole"))] == ["pick", "insert"]
    assert skill_calls(Predicate.of("HandAt", "goal")) == [SkillCall("reach", {"target": "goal"})]
    assert skill_calls(Predicate.of("Upright", "peg")) == [SkillCall("upright", {"object": "peg"})]
    assert snake_case("TurnOff") == "turn_off" and snake_case("Wipe") == "wipe"


def test_a_goal_is_stated_or_unstated_and_names_only_what_the_geometry_lists():
    with pytest.raises(ValidationError, match="either stated"):
        Goal(predicates=[Predicate.of("Lift", "cube")], unstated="why")
    opening = {
        "try": 1, "task": "t", "instruction": "", "seed": 0, "cameras": [], "state": {},
        "action": {"frame": "f", "position_low": [0, 0, 0], "position_high": [1, 1, 1], "control_hz": 20,
                   "max_episode_steps": 10},
        "geometry": {"objects": {"cube": {"size": [0.02, 0.02, 0.02]}}, "regions": {"goal": {"radius": 0.05}}},
    }  # fmt: skip
    assert ResetResult.model_validate({**opening, "goal": {"predicates": [Predicate.of("At", "cube", "goal")]}})
    with pytest.raises(ValidationError, match="the goal names mug, which the geometry does not list"):
        ResetResult.model_validate({**opening, "goal": {"predicates": [Predicate.of("At", "mug", "goal")]}})


def test_docs_skills_md_shows_the_skill_table_the_contract_gives():
    text = DOC.read_text()
    assert BEGIN in text and END in text, "docs/skills.md holds the generated skill table between its markers"
    shown = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert shown == table_markdown().strip(), "regenerate it: python -m faea.contract.skills"
