"""The policies `faea eval` runs: a Python callable, or a LeRobot policy in the LeRobot environment.

A policy maps a `faea/Sim-v0` observation (a dict of the privileged state's fields as float64
vectors, ``t``, and ``images`` where asked for: docs/gymnasium.md) to the env's action: faea's
action abstraction as one vector, the end-effector target [x, y, z] (m), [roll, pitch, yaw] (deg)
where the arm's orientation is controllable, then the gripper (-1 open .. +1 closed). A callable may
also return the abstraction as the ``step`` tool takes it, ``{"target": [...], "gripper": g,
"orientation": [...]}``. Anything else is refused with what the env takes (`to_env_action`).

* ``module:function`` (`CallablePolicy`): imported as ``uvicorn`` imports an app (the current folder
  on the path); called from the rollout's thread; if it has a ``reset()`` attribute, that is called
  before each rollout. Rollouts that run at once share it: keep it stateless, or use ``--parallel 1``.
* a folder (`LeRobotPolicy`): a LeRobot pretrained policy (``config.json`` and ``model.safetensors``,
  or a ``lerobot-train`` output folder, whose ``checkpoints/last/pretrained_model`` is taken), trained
  on the gym layout (`faea.export.lerobot_gym`). It runs in the LeRobot environment, one server
  process (`lerobot_policy_server.py`) per rollout running at once, kept for the next rollout.
"""

from __future__ import annotations

import base64
import importlib
import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from faea.contract.errors import FaeaError
from faea.export import lerobot_gym

SERVER = Path(__file__).with_name("lerobot_policy_server.py")
IMAGES = "observation.images."  # the gym layout's image features: observation.images.<camera>


@dataclass(frozen=True)
class Views:
    """The cameras a policy looks through, and their image size (width, height); none: state only."""

    cameras: tuple[str, ...] = ()
    size: tuple[int, int] | None = None


class PolicyError(FaeaError):
    """A policy that cannot be loaded, or that answered what the env cannot take; the message says what to fix."""


class Policy(Protocol):
    def reset(self) -> None:
        """A new rollout starts."""

    def __call__(self, observation: dict[str, Any]) -> Any:
        """The action for `observation`."""


class PolicySource(Protocol):
    name: str  # what the manifest and the report call it
    kind: str  # "callable" or "lerobot"

    def start(self) -> None:
        """Load it once now, so that a broken policy stops `faea eval` before any rollout."""

    def acquire(self) -> Policy: ...

    def release(self, policy: Policy) -> None: ...

    def check(self, fields: list[tuple[str, int]], action_names: list[str]) -> None:
        """Refuse a task whose observation or action the policy was not made for."""

    def views(self) -> Views:
        """The cameras the env must render for it (a callable's: none; `faea eval --cameras` adds them)."""

    def close(self) -> None: ...


def load_policy(spec: str, log: Path | None = None) -> PolicySource:
    """`spec`: ``module:function``, or the folder of a LeRobot policy."""
    path = Path(spec)
    if path.exists():
        return LeRobotPolicy(path, log)
    if ":" not in spec:
        raise PolicyError(
            f"--policy {spec!r} is neither a folder nor module:function; give a LeRobot policy's folder "
            "(config.json and model.safetensors, or a lerobot-train output) or a Python callable as module:function"
        )
    return CallablePolicy(spec)


class CallablePolicy:
    kind = "callable"

    def __init__(self, spec: str) -> None:
        self.name = spec
        module_name, _, attribute = spec.partition(":")
        if os.getcwd() not in sys.path:
            sys.path.insert(0, os.getcwd())
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise PolicyError(f"--policy {spec}: cannot import {module_name!r} ({exc})") from None
        function = getattr(module, attribute, None)
        if not callable(function):
            found = sorted(n for n in vars(module) if callable(getattr(module, n)) and not n.startswith("_"))
            raise PolicyError(
                f"--policy {spec}: {module_name} has no callable {attribute!r}; its callables: {', '.join(found)}"
            )
        self.function: Callable[[dict[str, Any]], Any] = function

    def start(self) -> None:
        return None

    def acquire(self) -> Policy:
        return _Called(self.function)

    def release(self, policy: Policy) -> None:
        return None

    def check(self, fields: list[tuple[str, int]], action_names: list[str]) -> None:
        return None

    def views(self) -> Views:
        return Views()

    def close(self) -> None:
        return None


class _Called:
    def __init__(self, function: Callable[[dict[str, Any]], Any]) -> None:
        self.function = function

    def reset(self) -> None:
        reset = getattr(self.function, "reset", None)
        if callable(reset):
            reset()

    def __call__(self, observation: dict[str, Any]) -> Any:
        return self.function(observation)


def pretrained_folder(path: Path) -> Path:
    """The folder holding config.json and model.safetensors: `path`, its ``pretrained_model``, or a
    training run's last checkpoint."""
    for candidate in (path, path / "pretrained_model", path / "checkpoints" / "last" / "pretrained_model"):
        if (candidate / "config.json").is_file() and (candidate / "model.safetensors").is_file():
            return candidate
    raise PolicyError(
        f"{path} holds no LeRobot policy: no config.json and model.safetensors in it, its pretrained_model/, "
        "or its checkpoints/last/pretrained_model/ (what lerobot-train writes)"
    )


class LeRobotPolicy:
    kind = "lerobot"

    def __init__(self, path: Path, log: Path | None = None) -> None:
        from faea.export.lerobot_export import lerobot_python

        self.folder = pretrained_folder(path)
        self.name = str(path)
        self.python = lerobot_python()
        self.log = log
        self.ready: dict[str, Any] = {}
        self._idle: list[_Server] = []
        self._all: list[_Server] = []
        self._lock = threading.Lock()

    def start(self) -> None:
        self.release(self.acquire())

    def acquire(self) -> Policy:
        with self._lock:
            if self._idle:
                return self._idle.pop()
        server = _Server(self.python, self.folder, self.log)
        with self._lock:
            self._all.append(server)
            self.ready = server.ready
        return server

    def release(self, policy: Policy) -> None:
        assert isinstance(policy, _Server)
        with self._lock:
            if policy.alive:
                self._idle.append(policy)

    def check(self, fields: list[tuple[str, int]], action_names: list[str]) -> None:
        if not self.ready:
            self.start()  # what the policy takes is known once one server has loaded it
        inputs, action = self.ready["inputs"], self.ready["action"]
        state_keys = {lerobot_gym.STATE, lerobot_gym.ENVIRONMENT}
        unsupported = sorted(k for k in inputs if k not in state_keys and not k.startswith(IMAGES))
        if unsupported:
            raise PolicyError(
                f"{self.name} takes {', '.join(unsupported)}: faea eval feeds LeRobot policies the gym layout's "
                f"features ({', '.join(sorted(state_keys))}, {IMAGES}<camera>); train on `faea export --layout gym`"
            )
        robot, environment = lerobot_gym.split_fields(fields)
        observed = {lerobot_gym.STATE: robot, lerobot_gym.ENVIRONMENT: environment}
        for key, feature in ((k, f) for k, f in inputs.items() if k in state_keys):
            names = lerobot_gym.field_names(observed[key])
            if feature["shape"] != [len(names)] or feature["names"] not in (None, names):
                raise PolicyError(
                    f"{self.name} was trained on {key} = {feature['names'] or feature['shape']}, but this task "
                    f"observes {names}: was it trained on another task? (`faea export --layout gym` of this task)"
                )
        if action["shape"] != [len(action_names)] or action["names"] not in (None, action_names):
            raise PolicyError(
                f"{self.name} acts with {action['names'] or action['shape']}, but this task's env takes {action_names}"
            )

    def views(self) -> Views:
        if not self.ready:
            self.start()
        shapes = {k.removeprefix(IMAGES): f["shape"] for k, f in self.ready["inputs"].items() if k.startswith(IMAGES)}
        sizes = {(shape[2], shape[1]) for shape in shapes.values()}  # LeRobot's (channels, height, width)
        if len(sizes) > 1:
            raise PolicyError(f"{self.name} takes images of different sizes ({shapes}); the env renders one size")
        return Views(tuple(shapes), sizes.pop() if sizes else None)

    def close(self) -> None:
        with self._lock:
            servers, self._all, self._idle = self._all, [], []
        for server in servers:
            server.close()


class _Server:
    """One `lerobot_policy_server.py` process, spoken to in JSON lines."""

    def __init__(self, python: Path, folder: Path, log: Path | None) -> None:
        self._log = open(log, "ab") if log is not None else None  # noqa: SIM115 - closed in close()
        self.process = subprocess.Popen(
            [str(python), str(SERVER), str(folder)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
            env={**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")},
        )
        answer = self._read()
        if "ready" not in answer:
            self.close()
            raise PolicyError(answer.get("error", f"the LeRobot policy server did not start: {answer}"))
        self.ready: dict[str, Any] = answer["ready"]

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def _read(self) -> dict[str, Any]:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        where = f"; its output is in {self._log.name}" if self._log is not None else ""
        if not line:
            return {"error": f"the LeRobot policy server stopped (exit status {self.process.wait()}){where}"}
        try:
            answer = json.loads(line)
        except ValueError:
            answer = None
        return (
            answer if isinstance(answer, dict) else {"error": f"the LeRobot policy server said {line[:200]!r}{where}"}
        )

    def _ask(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.process.stdin is not None
        try:
            self.process.stdin.write(json.dumps(request) + "\n")
            self.process.stdin.flush()
        except BrokenPipeError:
            pass  # `_read` says how it ended
        answer = self._read()
        if "error" in answer:
            raise PolicyError(f"the LeRobot policy failed: {answer['error']}")
        return answer

    def reset(self) -> None:
        self._ask({"reset": True})

    def __call__(self, observation: dict[str, Any]) -> Any:
        fields = [(k, np.asarray(v).size) for k, v in observation.items() if k not in ("t", "images")]
        inputs: dict[str, Any] = {
            k: v.tolist()
            for k, v in lerobot_gym.policy_inputs(observation, fields).items()
            if k in self.ready["inputs"]
        }
        for key in (k for k in self.ready["inputs"] if k.startswith(IMAGES)):
            frame = np.ascontiguousarray(observation["images"][key.removeprefix(IMAGES)], dtype=np.uint8)
            inputs[key] = {"shape": list(frame.shape), "uint8": base64.b64encode(frame.tobytes()).decode()}
        return self._ask({"observation": inputs})["action"]

    def close(self) -> None:
        if self.alive:
            assert self.process.stdin is not None
            self.process.stdin.close()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self._log is not None:
            self._log.close()


def to_env_action(raw: Any, names: list[str], policy: str) -> np.ndarray:
    """A policy's answer as the env's action vector (one number per name); refused with what the env takes."""
    orientation = "roll" in names
    takes = (
        f"faea/Sim-v0 takes {len(names)} numbers here, [{', '.join(names)}] (target in metres within "
        f"the workspace, {'orientation in degrees, ' if orientation else ''}gripper -1 open .. +1 closed), or a dict "
        f"{{'target': [x, y, z], 'gripper': g{', ' + repr('orientation') + ': [roll, pitch, yaw]' if orientation else ''}}}"
    )
    if isinstance(raw, dict):
        unknown = sorted(set(raw) - {"target", "gripper", "orientation"})
        if unknown or "target" not in raw or "gripper" not in raw or (("orientation" in raw) != orientation):
            raise PolicyError(f"the policy {policy} returned the dict {sorted(raw)}; {takes}")
        raw = [*raw["target"], *(raw.get("orientation") or []), raw["gripper"]]
    try:
        action = np.asarray(raw, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise PolicyError(f"the policy {policy} returned {type(raw).__name__} {str(raw)[:80]}; {takes}") from None
    if action.shape != (len(names),):
        raise PolicyError(f"the policy {policy} returned {action.size} numbers; {takes}")
    if not np.all(np.isfinite(action)):
        raise PolicyError(f"the policy {policy} returned non-finite numbers {action.tolist()}; {takes}")
    return action
