"""Simulator adapters behind one contract; see `faea.adapters.base`."""

from faea.adapters.base import Action, ActionSpec, Adapter, Benchmark, StepInfo, TaskInfo
from faea.adapters.registry import (
    BenchmarkUnavailableError,
    UnknownBenchmarkError,
    benchmark_names,
    check_task,
    get_benchmark,
)
from faea.contract.errors import FaeaError, SimulatorError, UnavailableError, UnknownNameError

__all__ = [
    "Action",
    "ActionSpec",
    "Adapter",
    "Benchmark",
    "BenchmarkUnavailableError",
    "FaeaError",
    "SimulatorError",
    "StepInfo",
    "TaskInfo",
    "UnavailableError",
    "UnknownBenchmarkError",
    "UnknownNameError",
    "benchmark_names",
    "check_task",
    "get_benchmark",
]
