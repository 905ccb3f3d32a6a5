from __future__ import annotations

import pytest

from faea.adapters.base import UnknownTaskError
from faea.adapters.registry import UnknownBenchmarkError, get_benchmark


def test_unknown_benchmark_lists_valid_names():
    with pytest.raises(UnknownBenchmarkError, match=r"valid benchmarks: .*fake.*metaworld"):
        get_benchmark("nope")


def test_unknown_task_lists_valid_ids():
    with pytest.raises(UnknownTaskError, match="valid tasks: pick-place, reach"):
        get_benchmark("fake").make("stack")


def test_simulator_is_imported_only_when_used():
    import subprocess
    import sys

    code = (
        "import sys, faea.adapters, faea.server.mcp.tools; print('mujoco' in sys.modules, 'metaworld' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False False"
