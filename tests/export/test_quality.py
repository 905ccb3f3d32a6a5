"""The data quality report's measures, on episodes whose answers are known by construction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from faea.export.quality import QualityReport, episode_quality
from faea.export.trace import EpisodeTrace
from faea.server import protocol

HZ = 20.0


def trace(hand: np.ndarray, goal: tuple[float, float, float], gripper: list[float], seed: int = 0) -> EpisodeTrace:
    """A made-up episode: the hand's path, a goal position in the state, the gripper commands."""
    steps = len(hand)
    head = protocol.TraceHead("reach", HZ, (), [], None, {}, steps)
    state = np.column_stack([hand, np.tile(goal, (steps, 1))])
    targets = np.column_stack([hand, np.zeros((steps, 3)), gripper])
    return EpisodeTrace(
        run=Path(f"runs/seed-{seed}"),
        episode={"benchmark": "fake", "task": "reach", "seed": seed},
        head=head,
        state_names=["hand_pos.x", "hand_pos.y", "hand_pos.z", "goal_pos.x", "goal_pos.y", "goal_pos.z"],
        state=state,
        hand_pos=hand,
        hand_quat=np.tile([1.0, 0.0, 0.0, 0.0], (steps, 1)),
        gripper=np.asarray(gripper),
        images={},
        action=targets,
        native=np.zeros((steps, 4)),
        reward=None,
        success=np.arange(steps) == steps - 1,
    )


def line(start: float, speed: float, steps: int = 20) -> np.ndarray:
    """A hand moving along x at `speed` m per control step."""
    return np.column_stack([start + speed * np.arange(steps), np.zeros(steps), np.full(steps, 0.2)])


def test_a_hand_at_constant_speed_has_no_jerk_and_a_jump_shows_as_a_target_step():
    smooth = episode_quality(trace(line(0.0, 0.01), (0.1, 0.0, 0.0), [-1.0] * 20))
    assert smooth.jerk_rms == pytest.approx(0.0, abs=1e-6)
    assert smooth.action_step_mean_mm == pytest.approx(10.0) and smooth.steps == 20 and smooth.seconds == 1.0
    jumping = line(0.0, 0.01)
    jumping[10:, 0] += 0.05  # a 5 cm jump at step 10
    rough = episode_quality(trace(jumping, (0.1, 0.0, 0.0), [-1.0] * 10 + [1.0] * 5 + [-1.0] * 5))
    assert rough.action_step_max_mm == pytest.approx(60.0) and rough.jerk_rms > 100.0
    assert rough.gripper_switches == 2  # closed once, opened once


def test_repeated_starts_and_paths_show_as_duplicates_and_no_spread():
    report = QualityReport()
    for seed in (0, 1):
        report.add(trace(line(0.0, 0.01), (0.1, 0.0, 0.0), [-1.0] * 20, seed))
    (summary,) = report.summary()
    assert summary["episodes"] == 2 and summary["duplicate_starts"] == 1
    assert summary["start_spread_m"] == 0.0 and summary["trajectory_spread_m"] == 0.0
    assert summary["nearest_trajectory_m"] == 0.0


def test_spread_is_the_rms_distance_from_the_mean():
    report = QualityReport()
    for seed, offset in ((0, -0.05), (1, 0.05)):  # goals 10 cm apart, paths 10 cm apart all along
        report.add(trace(line(offset, 0.01), (offset, 0.3, 0.0), [-1.0] * 20, seed))
    (summary,) = report.summary()
    assert summary["duplicate_starts"] == 0
    assert summary["start_spread_m"] == pytest.approx(0.05)  # each goal 5 cm from the mean goal
    assert summary["trajectory_spread_m"] == pytest.approx(0.05) and summary["nearest_trajectory_m"] == pytest.approx(
        0.1
    )
    table = report.markdown()
    assert table.splitlines()[2].startswith("| reach | 2 | 2 | 20.0 | 20 | 20 | 0.0 | 10.0 |")
