"""The data quality report's measures, on episodes whose answers are known by construction."""

from __future__ import annotations

import pytest

from faea.export.quality import QualityReport, episode_quality
from tests.export.episodes import line, trace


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
