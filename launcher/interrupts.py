"""Ctrl-C for the long commands (`faea batch`, `faea eval`): the first one cancels the work in its own
event loop, so that every shielded save (an interrupted rollout's meta.json, a run set aside) runs to its
end before the command returns; a second one stops at once, as Python's default does."""

from __future__ import annotations

import signal
import sys
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

import anyio

T = TypeVar("T")

STOPPING = "faea: stopping: the runs in progress are saved as interrupted (Ctrl-C again to stop at once)"


def run_interruptibly(work: Callable[..., Awaitable[T]], *args: Any, notice: str | None = None) -> T:
    """`anyio.run(work, *args)`; the first SIGINT cancels `work` (an anyio cancellation, which its shields
    hold off) and, once it has unwound, raises `KeyboardInterrupt` here; `notice` is printed at that Ctrl-C."""
    return anyio.run(_until_interrupted, work, args, notice)


async def _until_interrupted(work: Callable[..., Awaitable[T]], args: tuple[Any, ...], notice: str | None) -> T:
    interrupted = False
    result: Any = None

    async def watch(scope: anyio.CancelScope) -> None:
        nonlocal interrupted
        with anyio.open_signal_receiver(signal.SIGINT) as signals:
            async for _ in signals:
                interrupted = True
                if notice:
                    print(notice, file=sys.stderr, flush=True)
                scope.cancel()
                return  # the receiver's handler goes: a second Ctrl-C is the event loop's own

    async with anyio.create_task_group() as group:
        group.start_soon(watch, group.cancel_scope)
        result = await work(*args)
        group.cancel_scope.cancel()  # the work is done: stop watching
    if interrupted:
        raise KeyboardInterrupt
    return result
