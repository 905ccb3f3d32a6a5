"""What a ManiSkill3 environment needs before it is built, and the task catalogue.

Kept apart from the adapter (`faea.adapters.maniskill`) because none of it needs ManiSkill
imported: the catalogue and the asset packs are listed by `faea tasks` without the 7-11 s import,
and the checks (a usable Vulkan device, downloaded asset packs) turn what would be a Vulkan
traceback or ManiSkill's interactive download prompt into one clear error.
"""

from __future__ import annotations

import os
from typing import Any

from faea.adapters.registry import BenchmarkUnavailableError

# (task id, what to do, suite). "paper": the FAEA paper's 14 ManiSkill3 tasks.
TASKS = (
    ("PickCube-v1", "pick up the cube and move it to the goal position", "paper"),
    ("PushCube-v1", "push the cube into the goal region in front of it", "paper"),
    ("PullCube-v1", "pull the cube back into the goal region behind it", "paper"),
    ("LiftPegUpright-v1", "lift the peg lying on the table and stand it upright", "paper"),
    ("StackCube-v1", "pick up cube A and stack it on top of cube B", "paper"),
    ("PokeCube-v1", "grasp the peg and use it to poke the cube into the goal region", "paper"),
    ("RollBall-v1", "push the ball so that it rolls into the goal region", "paper"),
    ("PlaceSphere-v1", "pick up the sphere and place it into the bin", "paper"),
    ("PickSingleYCB-v1", "pick up the object and move it to the goal position", "paper"),
    ("TurnFaucet-v1", "turn the faucet handle to the target angle", "paper"),
    ("StackPyramid-v1", "stack the cubes into a pyramid: cube C on top of cubes A and B", "paper"),
    ("PegInsertionSide-v1", "pick up the peg and insert it sideways into the hole in the box", "paper"),
    ("PlugCharger-v1", "pick up the charger and plug it into the receptacle", "paper"),
    ("AssemblingKits-v1", "pick up the shape and insert it into its slot in the kit", "paper"),
    ("PullCubeTool-v1", "use the L-shaped tool to pull the cube closer to the robot", "extra"),
)

_DOWNLOAD = "python -m mani_skill.utils.download_asset {pack}"
VULKAN_HELP = (
    "ManiSkill (SAPIEN) needs a Vulkan device, even for state-only simulation, and found none usable. "
    "On a machine without a GPU install Mesa >= 25 lavapipe: run `sudo tools/install-vulkan.sh` (Debian 12: "
    "mesa-vulkan-drivers=25.0.7-2~bpo12+1 with libdrm2 and libdrm-amdgpu1 at 2.4.123-1~bpo12+1 from "
    "bookworm-backports; Debian 13: mesa-vulkan-drivers libvulkan1). Debian 12's own Mesa 22 lavapipe is rejected. "
    "Check with `vulkaninfo --summary`."
)


class ManiSkillUnavailableError(BenchmarkUnavailableError):
    """ManiSkill is installed but cannot run this task here (no Vulkan device, missing assets)."""


def _import_maniskill() -> Any:
    # Without a terminal ManiSkill's download prompt raises EOFError, and its skip switch would
    # start a download: missing assets are caught before gym.make (see `_check_assets`).
    import gymnasium as gym
    import mani_skill.envs  # noqa: F401  (registers the environments)

    return gym


# The asset packs a task downloads on first use (ManiSkill's `asset_download_ids`), kept here so
# that listing tasks needs no ManiSkill import; tests/adapters/test_maniskill.py checks them.
ASSET_PACKS = {
    "PickSingleYCB-v1": ("ycb",),
    "TurnFaucet-v1": ("partnet_mobility_faucet",),
    "AssemblingKits-v1": ("assembling_kits",),
}


def needs(task_id: str) -> str:
    packs = ASSET_PACKS.get(task_id, ())
    return f"ManiSkill asset pack {', '.join(packs)} (downloaded once; see docs/maniskill.md)" if packs else ""


def missing_asset_packs(task_id: str) -> list[str]:
    """The ManiSkill asset packs `task_id` needs that are not under MS_ASSET_DIR."""
    from mani_skill.utils.assets import data
    from mani_skill.utils.registration import REGISTERED_ENVS

    missing = []
    for pack in REGISTERED_ENVS[task_id].asset_download_ids:
        sources = data.expand_data_group_into_individual_data_source_ids(pack) if pack in data.DATA_GROUPS else [pack]
        if not all(data.is_data_source_downloaded(source) for source in sources):
            missing.append(pack)
    return missing


def _check_assets(task_id: str) -> None:
    missing = missing_asset_packs(task_id)
    if missing:
        from mani_skill import ASSET_DIR

        commands = " and ".join(f"`{_DOWNLOAD.format(pack=pack)}`" for pack in missing)
        raise ManiSkillUnavailableError(
            f"{task_id} needs the ManiSkill asset pack(s) {', '.join(missing)}, which are not in {ASSET_DIR} "
            f"(<MS_ASSET_DIR>/data; MS_ASSET_DIR defaults to ~/.maniskill). Download with {commands} "
            f"(with the same MS_ASSET_DIR), or choose a task that needs no download."
        )


# SAPIEN compiles its shaders per Vulkan context, and the context lives only while some render
# system does. One kept for the process makes every later env's first frame ~0.1 s instead of
# 4-8 s on lavapipe (a worker that switches task, or a test run over many tasks).
_RENDER_SYSTEMS: dict[str, Any] = {}


def vulkan_device_summary() -> str:
    """SAPIEN's view of the rendering devices; raises `ManiSkillUnavailableError` if none is usable."""
    import sapien

    try:
        summary = sapien.render.get_device_summary()
    except RuntimeError as exc:
        raise ManiSkillUnavailableError(f"{VULKAN_HELP} (SAPIEN: {exc})") from None
    if "Supported: 1" not in summary:
        raise ManiSkillUnavailableError(f"{VULKAN_HELP} (SAPIEN sees: {' '.join(summary.split())})")
    return summary


def _keep_render_system(sim_backend: str, render_backend: str) -> None:
    """Open (once per process) a render system on the device ManiSkill will render with."""
    if render_backend in _RENDER_SYSTEMS:
        return
    vulkan_device_summary()
    import sapien
    from mani_skill.envs.utils.system.backend import parse_sim_and_render_backend

    device = parse_sim_and_render_backend(sim_backend, render_backend).render_device
    try:
        _RENDER_SYSTEMS[render_backend] = sapien.render.RenderSystem(device)
    except RuntimeError as exc:
        raise ManiSkillUnavailableError(f"{VULKAN_HELP} (SAPIEN: {exc})") from None


def _render_backend() -> str:
    # SAPIEN renders on a CUDA device when there is one; otherwise on the CPU (lavapipe).
    chosen = os.environ.get("FAEA_MANISKILL_RENDER_BACKEND")
    if chosen:
        return chosen
    import torch

    return "gpu" if torch.cuda.is_available() else "cpu"


def make_env(task_id: str, max_episode_steps: int | None) -> tuple[Any, int]:
    """The checked, built gymnasium env for `task_id` and its episode limit in control steps."""
    try:
        gym = _import_maniskill()
    except ImportError as exc:
        raise ManiSkillUnavailableError(
            f"ManiSkill cannot be imported ({exc}); install faea[maniskill] (mani-skill==3.0.1, sapien==3.0.3)"
        ) from exc
    from mani_skill.utils.registration import REGISTERED_ENVS

    _check_assets(task_id)
    # One CPU env per session: PhysX on the CPU is deterministic and, for a single env, faster.
    sim_backend = os.environ.get("FAEA_MANISKILL_SIM_BACKEND", "cpu")
    render_backend = _render_backend()
    _keep_render_system(sim_backend, render_backend)
    try:
        env = gym.make(
            task_id,
            num_envs=1,
            obs_mode="state_dict",
            control_mode="pd_ee_pose",
            sim_backend=sim_backend,
            render_backend=render_backend,
            render_mode="rgb_array",
            max_episode_steps=max_episode_steps,  # None: the registered limit (the adapter counts its own)
        )
    except RuntimeError as exc:
        if "vk" in str(exc).lower() or "device" in str(exc).lower():
            raise ManiSkillUnavailableError(f"{VULKAN_HELP} (SAPIEN: {exc})") from None
        raise
    return env, max_episode_steps or int(REGISTERED_ENVS[task_id].max_episode_steps)
