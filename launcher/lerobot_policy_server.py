"""A LeRobot policy, served one observation at a time over stdin/stdout (JSON lines).

This file runs in the LeRobot environment (`.venv-lerobot`: lerobot 0.4.4 and the torch it
supports; docs/data.md), not in faea's, and imports nothing of faea. `faea eval` starts one per
rollout running at once (`faea.launcher.policies.LeRobotPolicy`):

    python lerobot_policy_server.py PRETRAINED_FOLDER

It loads the policy as LeRobot's own evaluation does (the policy class of ``config.json``'s type,
``from_pretrained``, the saved pre- and post-processors with their normalization statistics) on
the CPU, and answers:

* at start: ``{"ready": {"type", "inputs": {key: {"shape", "names"}}, "action": {"shape", "names"}}}``;
  ``names`` come from the training dataset's ``meta/info.json`` where ``train_config.json`` names it;
* ``{"reset": true}`` → ``{"ok": true}`` (a new episode: the policy's action queue is emptied);
* ``{"observation": {key: [numbers] or {"shape": [h, w, 3], "uint8": base64}}}`` → ``{"action": [numbers]}``
  (``select_action``, unnormalized; an image, upright uint8 rows, becomes the float (3, h, w) in [0, 1]
  that LeRobot's datasets give);
* anything that fails → ``{"error": "what went wrong"}``, and the server keeps serving.
"""

from __future__ import annotations

import base64
import json
import os
import sys
from pathlib import Path
from typing import Any


def _names(folder: Path) -> dict[str, Any]:
    """The training dataset's feature names, where its train_config.json says where the dataset is."""
    try:
        train = json.loads((folder / "train_config.json").read_text())
        root = Path(train["dataset"]["root"])  # as given to lerobot-train: give it absolute
        features = json.loads((root / "meta" / "info.json").read_text())["features"]
    except (OSError, KeyError, TypeError, ValueError):
        return {}
    return {key: feature.get("names") for key, feature in features.items()}


class Served:
    """The loaded policy with its processors."""

    def __init__(self, folder: Path) -> None:
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        torch.set_num_threads(int(os.environ.get("FAEA_POLICY_THREADS", "1")))  # one core per rollout
        self.torch = torch
        config = PreTrainedConfig.from_pretrained(folder)
        config.device = "cpu"
        self.policy = get_policy_class(config.type).from_pretrained(folder, config=config)
        self.policy.eval()
        self.pre, self.post = make_pre_post_processors(
            policy_cfg=config,
            pretrained_path=str(folder),
            preprocessor_overrides={"device_processor": {"device": "cpu"}},
        )
        names = _names(folder)
        self.ready = {
            "type": config.type,
            "inputs": {k: {"shape": list(f.shape), "names": names.get(k)} for k, f in config.input_features.items()},
            "action": {"shape": list(config.output_features["action"].shape), "names": names.get("action")},
        }

    def reset(self) -> dict[str, Any]:
        self.policy.reset()
        return {"ok": True}

    def _tensor(self, value: Any) -> Any:
        torch = self.torch
        if isinstance(value, dict):  # an image: (h, w, 3) uint8 -> (3, h, w) float in [0, 1]
            import numpy as np

            frame = np.frombuffer(base64.b64decode(value["uint8"]), dtype=np.uint8).reshape(value["shape"])
            return torch.from_numpy(frame.copy()).permute(2, 0, 1).float().div(255.0)
        return torch.tensor(value, dtype=torch.float32)

    def act(self, observation: dict[str, Any]) -> dict[str, Any]:
        torch = self.torch
        batch = {key: self._tensor(value).unsqueeze(0) for key, value in observation.items()}
        with torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        return {"action": action.reshape(-1).tolist()}


def serve(folder: Path, channel: Any) -> int:
    def say(message: dict[str, Any]) -> None:
        channel.write(json.dumps(message) + "\n")
        channel.flush()

    try:
        served = Served(folder)
    except Exception as exc:  # the caller reads why, then the exit status
        say({"error": f"cannot load a LeRobot policy from {folder}: {type(exc).__name__}: {exc}"})
        return 1
    say({"ready": served.ready})
    for line in sys.stdin:
        try:
            request = json.loads(line)
            say(served.reset() if request.get("reset") else served.act(request["observation"]))
        except Exception as exc:  # one bad request costs its answer, not the server
            say({"error": f"{type(exc).__name__}: {exc}"})
    return 0


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    # Nothing is fetched from a hub; stdout is the channel to faea, so what the libraries print goes to stderr.
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    channel = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    return serve(Path(argv[1]), channel)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
