"""faea's tool contract as types: what `reset`, `get_obs`, `step`, `check_success` and `record` return.

One set of pydantic models that the server fills, the MCP tools publish as their output schemas (and
return as structured content beside the same JSON as text), and every client reads (the scripted
agent, the skills, the launcher, the export). Units and frames are in each field's description. It
imports nothing else of faea.

* `faea.contract.action`: the action space (`ActionSpace`): the frame and the robot base, the
  workspace, the gripper (closing axis, closing time), the orientation's limits;
* `faea.contract.results`: each tool's result and its parts (`ResetResult`, `StepResult` and its
  `SegmentSummary`, `Observation`, `SuccessResult`, `RecordResult`), the scene's `Geometry` and the
  task's `Goal`, with success thresholds as numbers.
"""

from faea.contract.action import ActionSpace
from faea.contract.results import (
    CancelledCall,
    Goal,
    Observation,
    RecordResult,
    ResetResult,
    SafetyStop,
    SegmentSummary,
    StepResult,
    SuccessResult,
)

__all__ = [
    "ActionSpace",
    "CancelledCall",
    "Goal",
    "Observation",
    "RecordResult",
    "ResetResult",
    "SafetyStop",
    "SegmentSummary",
    "StepResult",
    "SuccessResult",
]
