"""Reflection between tries (`faea.skills.lessons`): a lesson follows from the failure's typed reason
and the object or joint it names, never from its words."""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import TryReport
from faea.skills.failure import Failure
from faea.skills.lessons import Lessons


def failed_try(failure: Failure | None, reason: str = "") -> TryReport:
    return TryReport(1, False, 100, {}, reason or str(failure or ""), None, failure)


def no_placements(state: dict[str, Any]) -> list[tuple[str, np.ndarray, np.ndarray]]:
    return []


def test_a_missed_grasp_drops_the_correction_and_starts_from_the_next_candidates():
    lessons = Lessons(grasp_offset={"can_1": np.array([0.06, 0.0])})
    missed = Failure(FailureReason.GRASP_MISSED, "could not grasp can_1: the object did not rise", "can_1")
    lessons.learn(failed_try(missed), 3, no_placements)
    assert "can_1" not in lessons.grasp_offset and lessons.grasp_start == {"can_1": 3}
    assert lessons.notes == ["try 1: the grasp of can_1 missed; next: another grasp candidate"]


def test_a_joint_short_of_its_range_is_approached_the_other_way_next():
    lessons = Lessons()
    short = Failure(FailureReason.JOINT_SHORT, "drawer_1 did not reach its open range (at -0.05)", "drawer_1")
    lessons.learn(failed_try(short), 3, no_placements)
    assert lessons.joint_approach == {"drawer_1": 1} and "drawer_1 fell short" in lessons.notes[0]


def test_any_other_failure_moves_the_goal_point_of_an_object_placed_off_it():
    lessons = Lessons()
    placed = [("bowl_1", np.array([0.02, 0.0, 0.9]), np.array([0.0, 0.0, 0.9]))]
    blocked = Failure(FailureReason.BLOCKED, "the hand could not get behind drawer_1's handle to push it", "drawer_1")
    lessons.learn(failed_try(blocked), 3, lambda state: placed)
    assert np.allclose(lessons.place_shift["bowl_1"], [-0.02, 0.0]) and not lessons.joint_approach


def test_the_words_alone_teach_nothing_about_a_grasp():
    lessons = Lessons()
    lessons.learn(failed_try(None, "could not grasp can_1: the object did not rise"), 3, no_placements)
    assert not lessons.grasp_start and not lessons.notes
