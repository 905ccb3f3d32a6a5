"""Benchmarks by name, imported only when asked for.

Each entry names a module and a factory; the simulator behind it is imported inside that module,
so listing the registry (or starting the server) costs nothing until a benchmark is used.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from faea.adapters.base import Benchmark, TaskInfo, find_task
from faea.contract.errors import UnavailableError, UnknownNameError


class UnknownBenchmarkError(UnknownNameError):
    """A benchmark name that is not registered; the message lists the registered ones."""


class BenchmarkUnavailableError(UnavailableError):
    """The benchmark is registered but its simulator is not installed or cannot run here."""


@dataclass(frozen=True)
class BenchmarkEntry:
    module: str
    factory: str
    requirement: str  # what to install when the import fails

    def load(self) -> Benchmark:
        try:
            module = importlib.import_module(self.module)
        except ImportError as exc:
            raise BenchmarkUnavailableError(
                f"{self.module} cannot be imported ({exc}); install {self.requirement}"
            ) from exc
        return getattr(module, self.factory)()


REGISTRY: dict[str, BenchmarkEntry] = {
    "metaworld": BenchmarkEntry("faea.adapters.metaworld", "MetaWorldBenchmark", "faea[metaworld]"),
    "fake": BenchmarkEntry("faea.adapters.fake", "FakeBenchmark", "faea"),
    "libero": BenchmarkEntry("faea.adapters.libero", "LiberoBenchmark", "faea[libero]"),
    "robosuite": BenchmarkEntry("faea.adapters.robosuite_suite", "RobosuiteBenchmark", "faea[libero]"),
    "maniskill": BenchmarkEntry("faea.adapters.maniskill", "ManiSkillBenchmark", "faea[maniskill]"),
}


def benchmark_names() -> list[str]:
    return sorted(REGISTRY)


def get_benchmark(name: str) -> Benchmark:
    """The benchmark registered under `name`; an unknown name lists the valid ones."""
    try:
        entry = REGISTRY[name]
    except KeyError:
        raise UnknownBenchmarkError(
            f"unknown benchmark {str(name)[:200]!r}; valid benchmarks: {', '.join(benchmark_names())}"
        ) from None
    return entry.load()


def check_task(benchmark: str, task: str) -> TaskInfo:
    """The task `task` of `benchmark`, or an error listing the valid choices (benchmark or task)."""
    return find_task(get_benchmark(benchmark).tasks(), task, benchmark)
