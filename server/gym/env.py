"""A Gymnasium environment over the same abstraction the agent uses: ``faea/Sim-v0``.

    import gymnasium
    import faea.gym  # registers faea/Sim-v0 (or make "faea.gym:faea/Sim-v0")

    env = gymnasium.make("faea/Sim-v0", benchmark="metaworld", task="pick-place-v3")
    obs, info = env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

One `env.step` is one control step of the shared action: the absolute end-effector target [x, y, z]
(metres, the frame `reset` describes), then [roll, pitch, yaw] (degrees, world frame, extrinsic XYZ)
where the arm's orientation is controllable, then the gripper (-1 open .. +1 closed). The observation
is a dict of the privileged state's numeric fields, as the MCP tools return them (float64 vectors;
a field a perturbation dropped reads NaN), and, with ``cameras``, an ``images`` dict of uint8 frames.
``info["success"]`` is the benchmark's own check; ``terminated`` when it holds, ``truncated`` when
the benchmark's episode limit is used up; the reward is 1.0 on success, else 0.0.

It runs a real `faea.server.session.session.SimSession`: the same simulator worker process, the same seeds
(``reset(seed=s)`` is the MCP tools' ``reset(seed=s)``; without a seed, see below), and
the same session folder under ``out`` (tool-call log, meta.json, and ``episode.json`` for each
successful episode), so a policy's rollouts replay (`faea replay`) and export (`faea export`) like an
agent's. Close it (``env.close()``) to stop its simulator.

Seeds: ``reset(seed=s)`` seeds the env, as Gymnasium's envs are seeded; ``reset()`` without a seed
then starts the next scene of that seed's sequence (drawn from ``np_random``), and before any seed
the env's own ``seed``. A vector env's sub-envs (``gymnasium.make_vec(..., vectorization_mode="async")``,
reset with ``seed=S``: sub-env i gets S + i) thus move on to new, reproducible scenes when they
autoreset (`faea.gym.check_vector_env` checks it).
"""

from __future__ import annotations

import json
import secrets
import threading
import time
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np
from anyio.from_thread import BlockingPortal, start_blocking_portal
from gymnasium import spaces
from pydantic import ValidationError

from faea.contract.errors import FaeaError
from faea.server.session.config import ServerConfig
from faea.server.session.session import Segment, SimSession
from faea.server.worker.pool import COLD, WorkerSource

ENV_ID = "faea/Sim-v0"
SEED_RANGE = 2**31 - 1  # the seeds an unseeded reset draws from, where any seed is a scene (`FixedScenes`)


def action_names(orientation: bool) -> list[str]:
    """What each number of the action is: the target, the orientation where controllable, the gripper."""
    return ["x", "y", "z", *(["roll", "pitch", "yaw"] if orientation else []), "gripper"]


class FaeaSimEnv(gymnasium.Env):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        benchmark: str,
        task: str,
        seed: int = 0,
        cameras: tuple[str, ...] | list[str] = (),
        image_size: tuple[int, int] = (128, 128),
        out: str | Path = "runs",
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        session_dir: str | Path | None = None,
        portal: BlockingPortal | None = None,
        workers: WorkerSource = COLD,
    ) -> None:
        """`session_dir`: the session folder itself (default: a new ``gym-...`` folder under `out`).
        `portal` and `workers` run the session in a caller's event loop, on its warm simulator
        workers (`faea eval` does: each rollout's env in a thread, its session in the batch's loop)."""
        self.render_mode = render_mode
        self._size = (int(image_size[0]), int(image_size[1]))
        self._seed = seed
        self._seeded = False  # whether np_random holds a seed's sequence yet
        config = ServerConfig(
            benchmark=benchmark,
            task=task,
            seed=seed,
            out_root=Path(out),
            agent="gym",
            max_episode_steps=max_episode_steps,
        )
        self._portal_context = start_blocking_portal() if portal is None else None
        self._portal: BlockingPortal = portal if portal is not None else self._portal_context.__enter__()
        self._open = True
        self._lock = threading.Lock()
        stamp = time.strftime("%Y%m%d-%H%M%S")
        folder = Path(out) / f"gym-{benchmark}-{task.replace('/', '_')}-{stamp}-{secrets.token_hex(3)}"
        folder = Path(session_dir) if session_dir is not None else folder
        self._session = SimSession(config, secrets.token_urlsafe(16), folder, workers=workers)
        try:
            self._portal.call(self._session.start_worker)
        except BaseException:
            self.close()
            raise
        info = self._session.info
        spec = info.action_spec
        self._orientation = spec.orientation_control
        self.cameras = tuple(cameras)
        unknown = [c for c in self.cameras if c not in info.cameras]
        if unknown:
            self.close()
            raise ValueError(f"unknown camera(s) {', '.join(unknown)}; valid cameras: {', '.join(info.cameras)}")
        low = [*spec.position_low, *((-180.0,) * 3 if self._orientation else ()), -1.0]
        high = [*spec.position_high, *((180.0,) * 3 if self._orientation else ()), 1.0]
        self.action_space = spaces.Box(np.array(low), np.array(high), dtype=np.float64)
        self.action_names = action_names(self._orientation)
        self._layout = dict(info.state_layout)
        self.state_fields = list(info.state_layout)  # (field, size) in the state's order (the Dict space sorts)
        self.observation_space = self._observation_space()
        self._last_state: dict[str, Any] = {}

    def _observation_space(self) -> spaces.Dict:
        fields: dict[str, spaces.Space[Any]] = {
            name: spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64) for name, size in self._layout.items()
        }
        fields["t"] = spaces.Box(0, np.inf, shape=(1,), dtype=np.float64)
        if self.cameras:
            width, height = self._size
            frame = spaces.Box(0, 255, shape=(height, width, 3), dtype=np.uint8)
            fields["images"] = spaces.Dict({camera: frame for camera in self.cameras})
        return spaces.Dict(fields)

    @property
    def session_dir(self) -> Path:
        """The session folder the rollouts are recorded in (made at the first reset)."""
        return self._session.out_dir

    def _run(self, tool: str, arguments: dict[str, Any], fn: Any, *args: Any) -> Any:
        """One call of the session, logged in its tool-call log as the MCP tools log theirs."""
        with self._lock:
            started = time.perf_counter()
            try:
                result = self._portal.call(fn, *args)
            except FaeaError as exc:
                self._session.record_call(tool, arguments, None, time.perf_counter() - started, str(exc))
                raise
            told = result[0] if isinstance(result, tuple) else result
            logged = json.dumps(told.model_dump(mode="json", exclude_unset=True, by_alias=True), separators=(",", ":"))
            self._session.record_call(tool, arguments, logged, time.perf_counter() - started, None)
            return result

    def _observation(self, state: dict[str, Any], t: int) -> dict[str, Any]:
        obs: dict[str, Any] = {}
        for name, size in self._layout.items():
            value = state.get(name)
            obs[name] = np.full(size, np.nan) if value is None else np.asarray(value, dtype=np.float64).reshape(size)
        obs["t"] = np.array([float(t)])
        if self.cameras:
            obs["images"] = {camera: self._frame(camera) for camera in self.cameras}
        return obs

    def _frame(self, camera: str) -> np.ndarray:
        """The camera's frame as the simulator rendered it (an array across the pipe: no PNG on the way)."""
        width, height = self._size
        arguments = {"camera": camera, "width": width, "height": height}
        _, images = self._run("get_obs", arguments, self._session.get_obs, camera, width, height, None, None, True)
        return images[0].pixels

    def _scene_seed(self, seed: int | None) -> int:
        """The scene of this reset: `seed`; else the next of the last seed's sequence (one of LIBERO's
        init states, on LIBERO); else, before any seed, the env's own."""
        if seed is not None:
            self._seeded = True
            return seed
        if not self._seeded:
            super().reset(seed=self._seed)
            self._seeded = True
            return self._seed
        return int(self.np_random.integers(self._session.info.scene_count or SEED_RANGE))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
        super().reset(seed=seed)
        scene = self._scene_seed(seed)
        opening = self._run("reset", {"seed": scene}, self._session.reset, scene, None)
        self._last_state = opening.state
        info = {"instruction": opening.instruction, "try": opening.try_, "seed": opening.seed, "success": False}
        return self._observation(self._last_state, 0), info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != self.action_space.shape:
            raise ValueError(f"an action has {self.action_space.shape[0]} numbers, got {action.shape[0]}")
        orientation = [float(v) for v in action[3:6]] if self._orientation else None
        try:
            request = Segment(
                target=[float(v) for v in action[:3]],
                gripper=float(np.clip(action[-1], -1, 1)),
                orientation=orientation,
            )
        except ValidationError as exc:
            raise ValueError(f"not a valid action {action.tolist()}: {exc.errors()[0]['msg']}") from None
        arguments = {"target": request.target, "gripper": request.gripper, "orientation": orientation}
        result = self._run("step", arguments, self._session.step, [request])
        self._last_state = result.state
        success = bool(result.success)
        info = {"success": success, "t": result.t, "steps_left": result.steps_left}
        if result.clipped_target is not None:
            info["clipped_target"] = list(result.clipped_target)
        truncated = result.steps_left <= 0 and not success
        return self._observation(self._last_state, result.t), float(success), success, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self._frame(self.cameras[0] if self.cameras else self._session.info.cameras[0])

    def close(self) -> None:
        if not getattr(self, "_open", False):
            return
        self._open = False
        try:
            self._portal.call(self._session.close)
        finally:
            if self._portal_context is not None:  # our own portal (not a caller's): its thread ends here
                self._portal_context.__exit__(None, None, None)


def register() -> None:
    """Register ``faea/Sim-v0`` with Gymnasium (once: importing `faea.gym` does it)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point=FaeaSimEnv, disable_env_checker=False)
