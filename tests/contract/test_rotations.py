"""The one rotation convention: conversions checked against scipy and against each simulator's ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from faea.adapters.registry import get_benchmark
from faea.contract.rotations import (
    angle_between,
    matrix_to_quat,
    matrix_to_rpy,
    quat_to_matrix,
    rotation_vector,
    rpy,
    rpy_to_matrix,
    step_toward,
)
from tests.conftest import import_or_skip

SAMPLES = Rotation.random(200, random_state=7)


def test_rpy_is_scipys_extrinsic_xyz_in_both_directions():
    for rotation in SAMPLES:
        expected = rotation.as_euler("xyz", degrees=True)
        assert np.allclose(rpy_to_matrix(expected), rotation.as_matrix(), atol=1e-9)
        assert angle_between(rpy_to_matrix(matrix_to_rpy(rotation.as_matrix())), rotation.as_matrix()) < 1e-4


def test_quaternion_orders_and_back():
    for rotation in SAMPLES:
        xyzw = rotation.as_quat()
        wxyz = xyzw[[3, 0, 1, 2]]
        assert np.allclose(quat_to_matrix(wxyz, "wxyz"), rotation.as_matrix(), atol=1e-9)
        assert np.allclose(quat_to_matrix(xyzw, "xyzw"), rotation.as_matrix(), atol=1e-9)
        assert angle_between(quat_to_matrix(matrix_to_quat(rotation.as_matrix())), rotation.as_matrix()) < 1e-4


def test_the_reported_form_the_model_reads():
    down = rpy_to_matrix([180, 0, 30])
    assert rpy(down) == [180.0, 0.0, 30.0] and rpy(rpy_to_matrix([-179.99, 0, 0]))[0] == 180.0
    assert rpy(np.eye(3)) == [0.0, 0.0, 0.0], "no -0.0"
    gimbal = rpy_to_matrix([40, 90, 10])
    assert angle_between(rpy_to_matrix(matrix_to_rpy(gimbal)), gimbal) < 1e-4, "pitch 90: roll and yaw merge"


def test_turning_toward_a_rotation_is_bounded_and_arrives():
    start, goal = np.eye(3), rpy_to_matrix([0, 0, 100])
    current, turns = start, 0
    while angle_between(current, goal) > 1e-9:
        nxt = step_toward(current, goal, 15.0)
        assert angle_between(current, nxt) <= 15.0 + 1e-9
        current, turns = nxt, turns + 1
    assert turns == 7
    assert np.allclose(rotation_vector(rpy_to_matrix([0, 0, 180])), [0, 0, np.pi])


# --- simulator ground truth: a known rotation set in the simulator reads back as it was set ---------

KNOWN = rpy_to_matrix([12.0, -25.0, 70.0])


def _yawed(before: list[float], degrees: float) -> np.ndarray:
    return rpy_to_matrix([0, 0, degrees]) @ rpy_to_matrix(before)


@pytest.mark.parametrize("task", ["pick-place-v3", "reach-v3", "assembly-v3", "hammer-v3", "door-open-v3"])
def test_metaworld_object_rotation_reads_back_in_either_quaternion_order(task):
    """pick-place and reach report scipy's [x, y, z, w], assembly and hammer MuJoCo's [w, x, y, z]."""
    import mujoco

    adapter = get_benchmark("metaworld").make(task)
    try:
        env = adapter._env
        before = adapter.state()["object_rpy"]
        if task == "door-open-v3":  # a hinge: open it by 30° about its (vertical) axis
            joint = env.model.joint("doorjoint")
            env.data.qpos[joint.qposadr[0]] += np.radians(-30.0)
            expected = _yawed(before, -30.0)
        else:  # a free object: turn it 30° about the world vertical
            body = env.model.body(int(adapter._object_body()))
            joint = env.model.jnt_bodyid.tolist().index(int(env.model.body_rootid[body.id]))
            address = env.model.jnt_qposadr[joint]
            env.data.qpos[address + 3 : address + 7] = matrix_to_quat(
                rpy_to_matrix([0, 0, 30]) @ quat_to_matrix(env.data.qpos[address + 3 : address + 7])
            )
            expected = _yawed(before, 30.0)
        mujoco.mj_forward(env.model, env.data)
        adapter._obs = np.asarray(env._get_obs(), dtype=np.float64)
        after = adapter.state()["object_rpy"]
    finally:
        adapter.close()
    assert angle_between(rpy_to_matrix(after), expected) < 1.0, (before, after)


def test_libero_object_rotation_reads_back():
    import_or_skip("libero", "LIBERO (faea[libero]) is not installed")
    import mujoco

    adapter = get_benchmark("libero").make("libero_object/0")
    try:
        model, data = adapter._arm.model, adapter._arm.data
        body = adapter._objects["alphabet_soup_1"]
        joint = model.body_jntadr[body]
        address = model.jnt_qposadr[joint]
        data.qpos[address + 3 : address + 7] = matrix_to_quat(KNOWN)
        mujoco.mj_forward(model, data)
        read = adapter.state()["alphabet_soup_1_rpy"]
    finally:
        adapter.close()
    assert angle_between(rpy_to_matrix(read), KNOWN) < 1.0, read


def test_robosuite_object_rotation_reads_back():
    import_or_skip("robosuite", "robosuite (faea[libero]) is not installed")
    adapter = get_benchmark("robosuite").make("Lift")
    try:
        env = adapter._env
        position = np.asarray(env.sim.data.get_joint_qpos(env.cube.joints[0]))[:3]
        env.sim.data.set_joint_qpos(env.cube.joints[0], np.concatenate([position, matrix_to_quat(KNOWN)]))
        env.sim.forward()
        adapter._obs = env._get_observations(force_update=True)
        read = adapter.state()["cube_rpy"]
    finally:
        adapter.close()
    assert angle_between(rpy_to_matrix(read), KNOWN) < 1.0, read


def test_maniskill_object_rotation_reads_back():
    from tests.adapters.test_maniskill import require_maniskill

    require_maniskill()
    import sapien

    adapter = get_benchmark("maniskill").make("PickCube-v1")
    try:
        sim = adapter._sim
        position = adapter.state()["cube_pos"]
        sim.cube.set_pose(sapien.Pose(p=position, q=matrix_to_quat(KNOWN)))
        adapter._obs = sim.get_obs()
        read = adapter.state()["cube_rpy"]
        hand = adapter.state()["hand_rpy"]
    finally:
        adapter.close()
    assert angle_between(rpy_to_matrix(read), KNOWN) < 1.0, read
    assert angle_between(rpy_to_matrix(hand), rpy_to_matrix([180, 0, 0])) < 5.0, "the TCP points down at reset"


def test_poses_compose_as_rigid_transforms():
    from faea.contract.rotations import Pose

    rng = np.random.default_rng(3)
    a = Pose.at(rng.normal(size=3), rng.uniform(-180, 180, 3))
    b = Pose.at(rng.normal(size=3), rng.uniform(-180, 180, 3))
    local = rng.normal(size=3)
    assert np.allclose((a @ b).point(local), a.point(b.point(local))), "composition applies the inner pose first"
    seen = a.inverse() @ (a @ b)
    assert np.allclose(seen.position, b.position) and np.allclose(seen.rotation, b.rotation)
    assert np.allclose(a.inverse().point(a.point(local)), local)
    turned = Pose.at([1.0, 0.0, 0.0], [0.0, 0.0, 90.0])
    assert np.allclose(turned.point([1.0, 0.0, 0.0]), [1.0, 1.0, 0.0]), "a frame's x axis turned onto world y"
