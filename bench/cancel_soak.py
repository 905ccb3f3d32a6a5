"""Soak: several MCP clients on one HTTP server, a tenth of their step calls cancelled at random.

Each client solves the fake pick-and-place over and over (the ``slow`` task: 20 ms a control step, so
a cancel lands mid-segment) and checks every reply against what it asked and what it knows:

* a *mismatched reply* is one whose shape is another tool's (a reset's fields in a get_obs result...);
* a *stale state* is a `t` that is not the steps this client's calls ran (the cancelled ones counted
  as the next result reports them, in ``cancelled_calls``);
* every try's episode, failed ones too, is replayed at the end (``faea replay``: exit 0 expected, the replay
  ending in the state the try ended in).

A cancel that reaches the server after it sent the reply cancels nothing (MCP's own race): the client
then learns that call's steps from the next state's `t`, checked to lie within what the call asked for.

With ``--view`` the server serves its live view, every session is watched (an event stream open on each,
so frames are rendered as it steps) and the operator posts a note every ``--note-every`` seconds to a live
session picked at random (its id in the note): every note must arrive once, in the session it was sent to
(*lost* and *misdelivered* notes are counted); notes stop a few seconds before the end and each client
drains with a last get_obs.

Prints the counts and writes bench/results/cancel_soak.json. ``--seconds`` (default 180), ``--clients``
(default 4), ``--cancel`` (the fraction of step calls cancelled, default 0.1).
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.launcher.offline.served import connect, serve_http, view_url

SHAPES = {  # keys a tool's result always has, and keys only another tool's has
    "reset": ({"try", "instruction", "action", "state"}, {"steps_left", "succeeded_at_step"}),
    "get_obs": ({"t", "hand_pos"}, {"instruction", "steps", "succeeded_at_step"}),
    "step": ({"steps", "t", "state", "steps_left"}, {"instruction", "succeeded_at_step"}),
    "check_success": ({"success", "try", "t", "succeeded_at_step"}, {"state", "instruction"}),
}


class Tally:
    def __init__(self) -> None:
        self.calls = self.cancelled = self.mismatched = self.stale = self.errors = self.solved = 0
        self.problems: list[str] = []
        self.notes: list[list[str]] = []  # per client, the operator notes its results carried

    def note(self, kind: str, message: str) -> None:
        setattr(self, kind, getattr(self, kind) + 1)
        if len(self.problems) < 20:
            self.problems.append(message)


async def client_loop(url: str, deadline: float, cancel: float, rng: random.Random, tally: Tally) -> None:
    async with connect(url) as client:
        expected_t = 0
        notes: list[str] = []
        tally.notes.append(notes)

        async def call(tool: str, strict: bool = True, **arguments: Any) -> dict[str, Any] | None:
            nonlocal expected_t
            tally.calls += 1
            result = await client.call_tool(tool, arguments)
            if result.is_error:
                tally.note("errors", f"{tool}: {result.content[0].text[:200]}")
                return None
            reply = json.loads(result.content[0].text)
            notes.extend(reply.get("operator_notes") or [])
            must, must_not = SHAPES[tool]
            if not must <= set(reply) or must_not & set(reply):
                tally.note("mismatched", f"{tool} got a reply shaped {sorted(reply)[:8]}")
            for cancelled in reply.get("cancelled_calls", []):
                expected_t += cancelled.get("steps_run", 0)
            if tool == "reset":
                expected_t = 0
            elif tool == "step":
                expected_t += reply["steps"]
            t = reply.get("t", reply.get("state", {}).get("t"))
            if strict and t is not None and t != expected_t:
                tally.note("stale", f"{tool}: t={t}, but the calls so far ran {expected_t} control steps")
                expected_t = t
            return reply

        while anyio.current_time() < deadline:
            opening = await call("reset", seed=rng.randrange(1000))
            if opening is None:
                continue
            cube, goal = opening["state"]["cube_pos"], opening["state"]["goal_pos"]
            plan = [
                {"target": [cube[0], cube[1], 0.15], "gripper": -1, "max_steps": 40},
                {"target": cube, "gripper": -1, "max_steps": 40, "tolerance": 0.001},
                {"target": cube, "gripper": 1, "max_steps": 3},
                {"target": goal, "gripper": 1, "max_steps": 60, "tolerance": 0.001},
            ]
            for move in plan:
                if rng.random() < cancel:
                    tally.cancelled += 1
                    tally.calls += 1
                    before = expected_t
                    with anyio.move_on_after(rng.uniform(0.05, 0.5)) as waited:
                        result = await client.call_tool("step", move)
                    if not waited.cancelled_caught:  # it finished first: an ordinary reply
                        finished = json.loads(result.content[0].text)
                        expected_t += finished["steps"] + sum(
                            c.get("steps_run", 0) for c in finished.get("cancelled_calls", [])
                        )
                        notes.extend(finished.get("operator_notes") or [])
                    obs = await call(
                        "get_obs", strict=False
                    )  # what the cancelled step ran, if the server saw the cancel
                    if obs is not None and obs.get("cancelled_calls") and obs["t"] != expected_t:
                        tally.note("stale", f"after a cancelled step: t={obs['t']}, its notice says {expected_t}")
                    if obs is not None and not before <= obs["t"] <= before + move["max_steps"]:
                        tally.note(
                            "stale", f"after a cancelled step: t={obs['t']}, expected {before}..+{move['max_steps']}"
                        )
                    if obs is not None:  # a cancel that came after the reply was sent: its steps are in t only
                        expected_t = obs["t"]
                await call("step", **move)
            verdict = await call("check_success")
            tally.solved += bool(verdict and verdict["success"])
        await call("get_obs", strict=False)  # the notes still on their way


class Operator:
    """Watches every session of the view and posts a note every `every` seconds to one of them."""

    def __init__(self, url: str, every: float, rng: random.Random) -> None:
        from faea.server.live.access import published_key

        self.url, self.every, self.rng = url, every, rng
        self.headers = {"authorization": f"Bearer {published_key(url)}", "content-type": "application/json"}
        self.sent: list[str] = []
        self.refused = 0
        self.streams: dict[str, Any] = {}

    def _request(self, path: str, body: Any = None) -> tuple[int, Any]:
        import urllib.error
        import urllib.request

        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + path, data=data, headers=self.headers)
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                return response.status, json.loads(response.read())
        except urllib.error.HTTPError as exc:
            return exc.code, exc.read()

    def _watch_new(self) -> list[str]:
        from faea.launcher.offline.events import EventStream

        _, listing = self._request("api/sessions")
        live = [s["id"] for s in listing["sessions"] if s["live"]]
        for sid in live:
            if sid not in self.streams:
                self.streams[sid] = EventStream(f"{self.url}api/sessions/{sid}/events", self.headers)
        return live

    async def run(self, until: float) -> None:
        n = 0
        while anyio.current_time() < until:
            await anyio.sleep(self.every)
            live = await anyio.to_thread.run_sync(self._watch_new)
            if not live:
                continue
            n += 1
            sid = self.rng.choice(live)
            text = f"note {n} for {sid}"
            path, body = f"api/sessions/{sid}/note", {"text": text}
            status, _ = await anyio.to_thread.run_sync(self._request, path, body)
            if status == 200:
                self.sent.append(text)
            else:
                self.refused += 1

    def frames(self) -> int:
        count = 0
        for stream in self.streams.values():
            while not stream.events.empty():
                count += stream.events.get_nowait()["type"] == "frame"
        return count

    def close(self) -> None:
        for stream in self.streams.values():
            stream.close()


def note_counts(operator: Operator, tally: Tally) -> dict[str, Any]:
    received = [note for notes in tally.notes for note in notes]
    misdelivered = 0
    for notes in tally.notes:  # one client is one session: its notes all name the same one
        targets = [note.rsplit(" for ", 1)[1] for note in notes]
        if targets:
            misdelivered += sum(t != max(set(targets), key=targets.count) for t in targets)
    return {
        "notes_sent": len(operator.sent),
        "notes_refused": operator.refused,
        "notes_received": len(received),
        "notes_lost": len(set(operator.sent) - set(received)),
        "lost_notes": sorted(set(operator.sent) - set(received))[:20],
        "notes_delivered_twice": len(received) - len(set(received)),
        "notes_misdelivered": misdelivered,
        "sessions_watched": len(operator.streams),
        "frames_seen": operator.frames(),
    }


async def soak(seconds: float, clients: int, cancel: float, out: Path, note_every: float | None) -> dict[str, Any]:
    tally = Tally()
    viewing = ("--view",) if note_every is not None else ()
    operator = None
    with serve_http(out, "--max-sessions", str(clients), *viewing, task="slow") as served:
        deadline = anyio.current_time() + seconds
        async with anyio.create_task_group() as tasks:
            for i in range(clients):
                tasks.start_soon(client_loop, served.url, deadline, cancel, random.Random(i), tally)
            if note_every is not None:
                operator = Operator(view_url(served), note_every, random.Random(99))
                tasks.start_soon(operator.run, deadline - 5.0)
        if operator is not None:
            notes = note_counts(operator, tally)
            operator.close()
    # Every try of every session, failed ones too: each must replay to the state it ended in (exit 0).
    episodes = sorted(out.glob("*/episodes/try-*.json"))
    print(f"soak over: {tally.calls} calls; replaying the episodes of {len(episodes)} tries", flush=True)

    def replay(path: Path) -> int:
        return subprocess.run([sys.executable, "-m", "faea.cli", "replay", str(path)], capture_output=True).returncode

    with ThreadPoolExecutor(max_workers=2) as pool:
        codes = list(pool.map(replay, episodes))
    failed = [str(p) for p, code in zip(episodes, codes, strict=True) if code != 0]
    return {
        "seconds": seconds,
        "clients": clients,
        "cancel_fraction": cancel,
        "tool_calls": tally.calls,
        "step_calls_cancelled": tally.cancelled,
        "mismatched_replies": tally.mismatched,
        "stale_states": tally.stale,
        "tool_errors": tally.errors,
        "solved_tries": tally.solved,
        "tries_replayed": len(episodes),
        "tries_that_replay": len(episodes) - len(failed),
        "replay_failures": failed,
        "problems": tally.problems,
        **(notes if operator is not None else {}),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=180.0)
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--cancel", type=float, default=0.1)
    parser.add_argument("--view", action="store_true", help="serve the live view, watch every session, post notes")
    parser.add_argument("--note-every", type=float, default=3.0, help="with --view: seconds between notes")
    parser.add_argument("--keep", help="write the sessions here (kept) instead of a temporary folder")
    args = parser.parse_args()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(args.keep) if args.keep else Path(scratch)
        every = args.note_every if args.view else None
        result = anyio.run(soak, args.seconds, args.clients, args.cancel, out, every)
    result["wall_s"] = round(time.perf_counter() - started, 1)
    print(json.dumps({k: v for k, v in result.items() if k != "problems"}, indent=1))
    for problem in result["problems"]:
        print("  problem:", problem)
    save("cancel_soak", result)
    clean = not (result["mismatched_replies"] or result["stale_states"] or result["replay_failures"])
    clean = clean and not (
        result.get("notes_lost") or result.get("notes_misdelivered") or result.get("notes_delivered_twice")
    )
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
