"""What a training set holds: episode lengths, how smooth the motion is, how much the episodes differ.

Computed from each re-run episode (`trace.EpisodeTrace`), per task, by `faea export` (written as
``<out>/quality.md`` and ``quality.json``) and by `faea data` (without writing a dataset):

* **length**: control steps to success (the episode as exported), and seconds at the control rate;
* **jerk**: the hand's jerk, the third derivative of its position (finite differences at the control
  rate), as an RMS over the episode, m/s³: scripted plans that jump between targets score high;
* **action steps**: how far the commanded target moves from one control step to the next (mean and
  largest, mm), and how often the gripper command changes side (to closing, > 0, or back);
* **start spread**: how far the scenes' start states lie from their mean: the RMS over episodes of
  distance of an episode's object and goal positions (every ``*_pos`` field that is not the robot's)
  from their mean positions, m; ``duplicate starts`` counts episodes whose start equals another's;
* **trajectory spread**: the hand paths, resampled to `PATH_POINTS` points of normalized time: the
  RMS distance of a path from the mean path (m), and the median distance from each path to its
  nearest other path (m). Near-zero means the demonstrations repeat one motion.
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from faea.export.trace import EpisodeTrace
from faea.server.files import write_json

PATH_POINTS = 50
ROBOT_FIELDS = ("hand_", "gripper")  # the robot's own state fields (as `lerobot_gym` splits them)


@dataclass
class EpisodeQuality:
    task: str
    seed: int
    run: str
    steps: int
    seconds: float
    jerk_rms: float  # m/s^3
    action_step_mean_mm: float
    action_step_max_mm: float
    gripper_switches: int
    start: list[float]  # the objects' and goals' positions at the start (m)
    path: list[list[float]]  # the hand path, PATH_POINTS x 3 (m)


def _start_positions(trace: EpisodeTrace) -> np.ndarray:
    columns = [
        i
        for i, name in enumerate(trace.state_names)
        if name.split(".")[0].endswith("_pos") and not name.startswith(ROBOT_FIELDS)
    ]
    return trace.state[0, columns] if columns else np.zeros(0)


def _resampled(path: np.ndarray, points: int = PATH_POINTS) -> np.ndarray:
    """`path` (T, 3) at `points` evenly spaced instants of normalized time (linear interpolation)."""
    if len(path) == 1:
        return np.repeat(path, points, axis=0)
    source, target = np.linspace(0.0, 1.0, len(path)), np.linspace(0.0, 1.0, points)
    return np.column_stack([np.interp(target, source, path[:, axis]) for axis in range(path.shape[1])])


def episode_quality(trace: EpisodeTrace) -> EpisodeQuality:
    hz = float(trace.head.control_hz)
    hand = trace.hand_pos
    jerk = np.diff(hand, n=3, axis=0) * hz**3 if len(hand) > 3 else np.zeros((1, 3))
    targets = trace.action[:, :3]
    moves = np.linalg.norm(np.diff(targets, axis=0), axis=1) * 1000.0 if len(targets) > 1 else np.zeros(1)
    closing = trace.action[:, -1] > 0  # the gripper's side: closing (> 0), or open (-1 .. 0)
    switches = int(np.count_nonzero(np.diff(closing)))
    return EpisodeQuality(
        task=str(trace.episode["task"]),
        seed=int(trace.episode["seed"]),
        run=str(trace.run),
        steps=trace.steps,
        seconds=round(trace.steps / hz, 3),
        jerk_rms=round(float(np.sqrt(np.mean(np.sum(jerk**2, axis=1)))), 3),
        action_step_mean_mm=round(float(moves.mean()), 3),
        action_step_max_mm=round(float(moves.max()), 3),
        gripper_switches=switches,
        start=[round(float(v), 5) for v in _start_positions(trace)],
        path=np.round(_resampled(hand), 5).tolist(),
    )


def _rms_from_mean(points: np.ndarray) -> float:
    """`points` (episodes, m, 3): the RMS over episodes and the m points of the distance from the mean (m)."""
    if len(points) < 2 or points.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=-1))))


def _nearest_path_distance(paths: np.ndarray) -> float | None:
    """The median, over paths, of the mean pointwise distance to the nearest other path (m)."""
    if len(paths) < 2:
        return None
    pairwise = np.linalg.norm(paths[:, None] - paths[None, :], axis=-1).mean(axis=-1)
    np.fill_diagonal(pairwise, np.inf)
    return float(np.median(pairwise.min(axis=1)))


def task_summary(task: str, episodes: list[EpisodeQuality]) -> dict[str, Any]:
    steps = [e.steps for e in episodes]
    starts = np.array([e.start for e in episodes])
    duplicates = len(episodes) - len({tuple(np.round(s, 4)) for s in starts}) if starts.size else 0
    paths = np.array([e.path for e in episodes])
    nearest = _nearest_path_distance(paths)
    return {
        "task": task,
        "episodes": len(episodes),
        "seeds": len({e.seed for e in episodes}),
        "steps_median": statistics.median(steps),
        "steps_min": min(steps),
        "steps_max": max(steps),
        "jerk_rms_median": round(statistics.median(e.jerk_rms for e in episodes), 2),
        "action_step_mean_mm": round(statistics.mean(e.action_step_mean_mm for e in episodes), 2),
        "action_step_max_mm": round(max(e.action_step_max_mm for e in episodes), 2),
        "gripper_switches_mean": round(statistics.mean(e.gripper_switches for e in episodes), 2),
        "start_spread_m": round(_rms_from_mean(starts.reshape(len(episodes), -1, 3)), 4),
        "duplicate_starts": duplicates,
        "trajectory_spread_m": round(_rms_from_mean(paths), 4),
        "nearest_trajectory_m": None if nearest is None else round(nearest, 4),
    }


COLUMNS = [
    ("task", "task"),
    ("episodes", "episodes"),
    ("seeds", "seeds"),
    ("steps_median", "steps (median)"),
    ("steps_min", "min"),
    ("steps_max", "max"),
    ("jerk_rms_median", "hand jerk RMS (m/s³, median)"),
    ("action_step_mean_mm", "target step (mm, mean)"),
    ("action_step_max_mm", "target step (mm, max)"),
    ("gripper_switches_mean", "gripper switches / episode"),
    ("start_spread_m", "start spread (m)"),
    ("duplicate_starts", "duplicate starts"),
    ("trajectory_spread_m", "trajectory spread (m)"),
    ("nearest_trajectory_m", "nearest other trajectory (m, median)"),
]


class QualityReport:
    """Per-episode measures as episodes come, summarized per task at the end (one episode's summary
    is a few KB: the traces themselves are not kept)."""

    def __init__(self) -> None:
        self.episodes: list[EpisodeQuality] = []

    def add(self, trace: EpisodeTrace) -> None:
        self.episodes.append(episode_quality(trace))

    def summary(self) -> list[dict[str, Any]]:
        by_task: dict[str, list[EpisodeQuality]] = defaultdict(list)
        for episode in self.episodes:
            by_task[episode.task].append(episode)
        return [task_summary(task, episodes) for task, episodes in sorted(by_task.items())]

    def markdown(self) -> str:
        rows = self.summary()
        lines = ["| " + " | ".join(title for _, title in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        for row in rows:
            lines.append("| " + " | ".join("–" if row[key] is None else str(row[key]) for key, _ in COLUMNS) + " |")
        return "\n".join(lines) + "\n"

    def write(self, folder: Path) -> dict[str, Path]:
        """``quality.md`` (the table, with what each column means) and ``quality.json`` (per task and per episode)."""
        folder.mkdir(parents=True, exist_ok=True)
        md = folder / "quality.md"
        md.write_text(f"# What the episodes hold\n\n{self.markdown()}\n{_LEGEND}")
        record = {
            "tasks": self.summary(),
            "episodes": [{k: v for k, v in asdict(e).items() if k != "path"} for e in self.episodes],
        }
        write_json(folder / "quality.json", record, indent=1)
        return {"markdown": md, "json": folder / "quality.json"}


_LEGEND = (
    "Steps are control steps to success. Jerk is the hand's, from its positions at the control rate. A target\n"
    "step is how far the commanded target moved between two control steps. Start spread: RMS distance of the\n"
    "episodes' object and goal positions from their mean positions. Trajectory spread: RMS distance of the\n"
    "hand paths' points (resampled to 50 instants of normalized time) from the mean path's; nearest other\n"
    "trajectory: the median distance from a path to its nearest other path (docs/data.md).\n"
)
