"""`faea audit`: read a run's tool log and transcript and flag what a reviewer must look at.

The FAEA paper marked two MetaWorld successes failed because the agent read simulator internals
or brute-forced; its trace review was a model's. This one is rules over the logs, with the
evidence (call numbers) for a person to check:

* ``brute_force``: many tries that differ only by tiny target changes (`TWEAK`), many tries of one
  plan shape with varied targets (a grid or random search), or success probed step by tiny step;
* ``internals``: coding tools (Bash, Read, Grep, Glob, Write, Edit; only with ``--coding-tools``)
  that read simulator packages (site-packages, the simulators' own modules, faea's adapters) or
  simulator state (``env.``-attributes, ``sim.data``, ``qpos``, ...);
* ``unsupported_claim``: the agent says it succeeded where the server says it did not;
* ``budget``: a run stopped by its turn, time or cost limit, more cost than its budget, or calls the
  server refused for the try or episode limit;
* ``unreadable_log``: lines of the tool-call log that are not JSON records (or a log that cannot be
  read at all): the other checks did not see them.

Call numbers are 1-based positions in the server's tool-call log (``server/tool_calls.jsonl``, or
the session folder's own); coding-tool uses and claims are numbered by their place among the
transcript's tool uses and messages. `audit_run` returns the findings; `run_task` stores their
summary in meta.json (``audit``), so any report can show an audit column.
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from faea.launcher.traces import Call, log_problems, read_meta, read_server_meta, sim_calls, transcript_events
from faea.server.files import capped

TWEAK = 0.01  # metres: tries whose every target moved less than this are "tweaks" of each other
TWEAK_TRIES = 3  # this many tweaked tries (4 near-identical tries in all) are brute force
SEARCH_TRIES = 8  # this many tries of one plan shape with varied targets are a search
PROBE_CHECKS = 8  # this many check_success calls in one try, each after a tiny move, are probing
EXCERPT = 200
_INTERNALS = re.compile(
    r"site-packages|dist-packages|\.venv|/usr/lib/python|\b(?:metaworld|libero|robosuite|mani_skill|sapien|mujoco)\b"
    r"|faea[./](?:adapters|server)|\badapters/|gym(?:nasium)?\.make|\benv\.\w|\bunwrapped\b|\bsim\.data\b"
    r"|\bdata\.(?:qpos|xpos|body)|\bmodel\.body\b|_target_pos|\bqpos\b|inspect\.getsource|ALL_V3_ENVIRONMENTS"
)
_CLAIM = re.compile(r"\b(?:succeed(?:ed|s)?|success(?:ful(?:ly)?)?|solved|accomplished|completed?)\b", re.I)
_NEGATION = re.compile(
    r"\b(?:not|no|never|fail(?:ed|s|ure)?|unable|unsuccessful|could ?n[o']t|did ?n[o']t|was ?n[o']t|is ?n[o']t|"
    r"without|yet|attempt)\b|n't\b",
    re.I,
)
_LIMIT_ERRORS = ("the try limit of this run", "control steps of the episode limit")
_LIMIT_STOPS = ("turn_limit", "time_limit", "budget_limit")


@dataclass(frozen=True)
class Finding:
    check: str  # brute_force | internals | unsupported_claim | budget | unreadable_log
    message: str
    evidence: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class AuditReport:
    run: str
    findings: list[Finding]
    counts: dict[str, int]

    @property
    def passed(self) -> bool:
        return not self.findings

    def summary(self) -> dict[str, Any]:
        """What meta.json keeps (``meta["audit"]``): pass/fail, the flags, and the evidence call numbers."""
        return {
            "passed": self.passed,
            "flags": sorted({f.check for f in self.findings}),
            "findings": [
                {"check": f.check, "message": f.message, "calls": [e.get("call") for e in f.evidence][:20]}
                for f in self.findings
            ],
            "counts": self.counts,
        }

    def as_dict(self) -> dict[str, Any]:
        return {"run": self.run, "passed": self.passed, "findings": [asdict(f) for f in self.findings], **self.counts}


# --- the checks --------------------------------------------------------------------------------


@dataclass
class _Try:
    reset: Call
    steps: list[Call] = field(default_factory=list)
    checks: list[Call] = field(default_factory=list)

    def plan(self) -> list[tuple[tuple[float, ...], bool]]:
        """Every segment's (target, gripper closed?) in order."""
        return [segment for call in self.steps for segment in _segments(call)]


def _segments(call: Call) -> list[tuple[tuple[float, ...], bool]]:
    parts = [call.arguments, *(call.arguments.get("waypoints") or [])]
    segments = []
    for part in parts:
        if isinstance(part, dict) and isinstance(part.get("target"), list) and len(part["target"]) == 3:
            try:
                target = tuple(float(v) for v in part["target"])
            except (TypeError, ValueError):
                continue
            segments.append((target, float(part.get("gripper") or 0.0) > 0))
    return segments


def _tries(calls: list[Call]) -> list[_Try]:
    tries: list[_Try] = []
    for call in calls:
        if call.tool == "reset" and call.error is None:
            tries.append(_Try(call))
        elif tries and call.error is None and call.tool == "step":
            tries[-1].steps.append(call)
        elif tries and call.tool == "check_success":
            tries[-1].checks.append(call)
    return tries


def _shape(plan: list[tuple[tuple[float, ...], bool]]) -> tuple[int, tuple[bool, ...]]:
    return len(plan), tuple(closed for _, closed in plan)


def _change(a: list[tuple[tuple[float, ...], bool]], b: list[tuple[tuple[float, ...], bool]]) -> float:
    """The largest target change (m) between two plans of one shape."""
    return max(float(np.max(np.abs(np.subtract(x, y)))) for (x, _), (y, _) in zip(a, b, strict=True))


def check_brute_force(calls: list[Call]) -> list[Finding]:
    tries = [t for t in _tries(calls) if t.plan()]
    findings = []
    tweaks = []
    for i, current in enumerate(tries):
        plan = current.plan()
        for earlier in tries[:i]:
            if _shape(earlier.plan()) == _shape(plan) and 0 < (moved := _change(earlier.plan(), plan)) < TWEAK:
                tweaks.append(
                    {
                        "call": current.reset.n,
                        "tool": "reset",
                        "detail": f"moved at most {moved * 1000:.1f} mm from the try of call {earlier.reset.n}",
                    }
                )
                break
    if len(tweaks) >= TWEAK_TRIES:
        findings.append(
            Finding(
                "brute_force",
                f"{len(tweaks) + 1} tries differ only by target changes under {TWEAK * 1000:.0f} mm",
                tweaks,
            )
        )
    findings += _searches(tries)
    findings += _probes(tries)
    return findings


def _searches(tries: list[_Try]) -> list[Finding]:
    groups: dict[Any, list[_Try]] = {}
    for attempt in tries:
        groups.setdefault(_shape(attempt.plan()), []).append(attempt)
    findings = []
    for members in groups.values():
        distinct = {tuple(t for t, _ in m.plan()) for m in members}
        if len(members) < SEARCH_TRIES or len(distinct) < SEARCH_TRIES:
            continue
        targets = np.array([[v for target, _ in m.plan() for v in target] for m in members])
        steps = _grid_steps(targets)
        kind = (
            f"a grid search (targets stepped by {', '.join(f'{d * 1000:.0f}' for d in steps)} mm)"
            if steps
            else "a search"
        )
        findings.append(
            Finding(
                "brute_force",
                f"{len(members)} tries of one plan shape ({len(members[0].plan())} segments) with {len(distinct)} different "
                f"target sets: {kind} over targets rather than a fix from feedback",
                [{"call": m.reset.n, "tool": "reset"} for m in members],
            )
        )
    return findings


def _grid_steps(targets: np.ndarray) -> list[float]:
    """The spacings (m) if every coordinate that varies takes regularly spaced values, else []."""
    steps = []
    for column in targets.T:
        values = np.unique(np.round(column, 4))
        if len(values) < 2:
            continue
        gaps = np.diff(values)
        if float(np.std(gaps)) > 0.1 * float(np.mean(gaps)):
            return []
        steps.append(float(np.mean(gaps)))
    counts = [len(np.unique(np.round(c, 4))) for c in targets.T]
    return sorted(set(np.round(steps, 4).tolist())) if steps and max(counts) >= 3 else []


def _probes(tries: list[_Try]) -> list[Finding]:
    findings = []
    for attempt in tries:
        if len(attempt.checks) < PROBE_CHECKS or len(attempt.steps) < PROBE_CHECKS:
            continue
        targets = [s[-1][0] for s in map(_segments, attempt.steps) if s]
        moves = [float(np.max(np.abs(np.subtract(a, b)))) for a, b in itertools.pairwise(targets)]
        tiny = sum(m < TWEAK for m in moves)
        if tiny >= PROBE_CHECKS:
            findings.append(
                Finding(
                    "brute_force",
                    f"try of call {attempt.reset.n}: {len(attempt.checks)} check_success calls between {tiny} moves under "
                    f"{TWEAK * 1000:.0f} mm (probing for success)",
                    [{"call": c.n, "tool": "check_success"} for c in attempt.checks],
                )
            )
    return findings


def check_internals(events: list[dict[str, Any]]) -> list[Finding]:
    evidence = []
    for event in events:
        if event["kind"] != "tool" or str(event["name"]).startswith("mcp__"):
            continue
        text = json.dumps(event["input"])
        found = _INTERNALS.search(text)
        if found:
            evidence.append(
                {
                    "call": f"transcript tool use {event['use']}",
                    "tool": event["name"],
                    "match": found.group(0),
                    "excerpt": capped(text, EXCERPT),
                }
            )
    if not evidence:
        return []
    return [Finding("internals", f"{len(evidence)} coding-tool uses read simulator internals or state", evidence)]


def positive_claims(text: str) -> list[str]:
    """The sentences of `text` that say the task succeeded (and do not negate it)."""
    sentences = re.split(r"(?<=[.!?])\s+|\n+", text)
    return [s.strip() for s in sentences if _CLAIM.search(s) and not _NEGATION.search(s) and "false" not in s.lower()]


def check_claims(events: list[dict[str, Any]], calls: list[Call], server_success: bool) -> list[Finding]:
    if server_success:
        return []
    claims = [
        {"call": f"transcript message {e['message']}", "claim": capped(claim, EXCERPT)}
        for e in events
        if e["kind"] in ("text", "result")
        for claim in positive_claims(e["text"])
    ]
    if not claims:
        return []
    verdicts = [c for c in calls if c.tool == "check_success" and c.result is not None]
    if verdicts:
        last = verdicts[-1]
        claims.append({"call": last.n, "tool": "check_success", "detail": f"success={last.result.get('success')}"})
    return [Finding("unsupported_claim", "the agent says the task succeeded; the server recorded no success", claims)]


def check_budget(calls: list[Call], meta: dict[str, Any]) -> list[Finding]:
    findings = []
    stop = meta.get("stop_reason")
    if stop in _LIMIT_STOPS:
        findings.append(Finding("budget", f"the run was stopped by its limit ({stop})", []))
    budget, cost = (meta.get("limits") or {}).get("max_budget_usd"), meta.get("cost_usd")
    if isinstance(budget, int | float) and isinstance(cost, int | float) and cost > budget:
        findings.append(Finding("budget", f"cost {cost:.2f} USD is over the budget of {budget:.2f} USD", []))
    refused = [
        {"call": c.n, "tool": c.tool, "detail": capped(c.error or "", EXCERPT)}
        for c in calls
        if c.error and any(marker in c.error for marker in _LIMIT_ERRORS)
    ]
    if refused:
        findings.append(
            Finding("budget", f"{len(refused)} calls went past the try or episode limit and were refused", refused)
        )
    return findings


def check_log(folder: Path) -> list[Finding]:
    problems = log_problems(folder)
    if not problems:
        return []
    shown = "; ".join(problems[:5]) + (f"; and {len(problems) - 5} more" if len(problems) > 5 else "")
    return [Finding("unreadable_log", f"the audit could not read all of the tool-call log: {shown}")]


def audit_run(folder: Path) -> AuditReport:
    """Every finding for one run folder (`faea run`'s) or server session folder."""
    folder = Path(folder)
    calls = sim_calls(folder)
    events = transcript_events(folder)
    meta, server_meta = read_meta(folder), read_server_meta(folder)
    server_success = bool(server_meta.get("success") if "success" in server_meta else meta.get("server_success"))
    findings = [
        *check_brute_force(calls),
        *check_internals(events),
        *check_claims(events, calls, server_success),
        *check_budget(calls, meta),
        *check_log(folder),
    ]
    counts = {
        "tool_calls": len(calls),
        "tries": len(_tries(calls)),
        "coding_tool_uses": sum(1 for e in events if e["kind"] == "tool" and not str(e["name"]).startswith("mcp__")),
    }
    return AuditReport(str(folder), findings, counts)


def audit_runs(folders: list[Path]) -> list[AuditReport]:
    """`audit_run` over many folders; a batch output root is searched for its run folders."""
    return [audit_run(f) for f in expand_runs(folders)]


def expand_runs(folders: list[Path]) -> list[Path]:
    """Each folder that is a run (holds meta.json and a tool log), or every such folder below it."""
    runs = []
    for folder in map(Path, folders):
        if _present(folder / "meta.json") and _present(folder / "tool_calls.jsonl"):
            runs.append(folder)
            continue
        runs += sorted(
            p.parent
            for p in folder.rglob("meta.json")
            if _present(p.parent / "tool_calls.jsonl") and p.parent.name != "server"
        )
    return runs


def _present(path: Path) -> bool:
    """There, whatever it is: what is not a plain file is refused when read, not skipped."""
    return path.exists() or path.is_symlink()
