"""Simulator adapters behind one contract; see `faea.adapters.base`."""

from faea.adapters.base import Action, ActionSpec, Adapter, Benchmark, SimulatorError, StepInfo, TaskInfo
from faea.adapters.registry import BenchmarkUnavailableError, UnknownBenchmarkError, benchmark_names, get_benchmark

__all__ = [
    "Action",
    "ActionSpec",
    "Adapter",
    "Benchmark",
    "BenchmarkUnavailableError",
    "SimulatorError",
    "StepInfo",
    "TaskInfo",
    "UnknownBenchmarkError",
    "benchmark_names",
    "get_benchmark",
]
