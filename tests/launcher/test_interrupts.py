"""`run_interruptibly`: Ctrl-C as a cancellation the work's shields hold off, in a real child interpreter
(a signal needs a process of its own), and a second Ctrl-C that stops at once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

CHILD = r"""
import sys, time
from pathlib import Path
import anyio
from faea.launcher.interrupts import run_interruptibly

out = Path(sys.argv[1])

async def work(pause):
    try:
        out.joinpath("started").touch()
        await anyio.sleep(60)
    except anyio.get_cancelled_exc_class():
        with anyio.CancelScope(shield=True):
            await anyio.sleep(pause)  # a save that takes a while, shielded
            out.joinpath("saved").touch()
        raise

try:
    run_interruptibly(work, float(sys.argv[2]), notice="stopping, saving")
except KeyboardInterrupt:
    out.joinpath("interrupted").touch()
    sys.exit(130)
sys.exit(0)
"""


def _start(tmp_path: Path, pause: float) -> subprocess.Popen[str]:
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path), str(pause)],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's Ctrl-C reaches it
    )
    deadline = time.monotonic() + 60
    while not (tmp_path / "started").exists():
        assert child.poll() is None and time.monotonic() < deadline, child.stderr.read() if child.stderr else ""
        time.sleep(0.05)
    return child


def test_ctrl_c_cancels_the_work_its_shielded_save_finishes_and_keyboard_interrupt_follows(tmp_path: Path):
    child = _start(tmp_path, pause=1.0)
    child.send_signal(signal.SIGINT)
    _, stderr = child.communicate(timeout=60)
    assert child.returncode == 130, stderr
    assert (tmp_path / "saved").exists() and (tmp_path / "interrupted").exists()
    assert "stopping, saving" in stderr


def test_a_second_ctrl_c_stops_without_waiting_for_the_save(tmp_path: Path):
    child = _start(tmp_path, pause=30.0)
    child.send_signal(signal.SIGINT)
    time.sleep(1.0)  # the first one has cancelled the work; its save now waits
    child.send_signal(signal.SIGINT)
    _, stderr = child.communicate(timeout=20)
    assert child.returncode == 130, stderr
    assert not (tmp_path / "saved").exists()
