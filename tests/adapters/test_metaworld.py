"""MetaWorld's reset geometry, on the real simulator."""

from __future__ import annotations

import numpy as np

from faea.adapters.registry import get_benchmark
from faea.contract.rotations import rpy_to_matrix


def test_a_loose_object_reported_off_its_body_origin_has_its_box_around_the_point_reported():
    # Assembly's nut is reported by its handle (13 cm from the body's origin, the ring's centre): its
    # box, in the frame at that point, reaches from the handle back over the ring.
    adapter = get_benchmark("metaworld").make("assembly-v3")
    try:
        adapter.reset(0)
        state, box = adapter.state(), adapter.scene()["geometry"]["objects"]["object"]
        body = adapter._env.data.xpos[adapter._object_body()]
        rotation = rpy_to_matrix(state["object_rpy"])
        local = rotation.T @ (body - np.asarray(state["object_pos"]))
        inside = np.abs(local - np.asarray(box["center"])) <= np.asarray(box["size"]) + 1e-3
        assert float(np.linalg.norm(local)) > 0.1 and inside.all(), "the ring's centre lies in the box"
        assert (np.abs(np.asarray(box["center"])) <= np.asarray(box["size"])).all(), "... and so does the handle"
    finally:
        adapter.close()


def test_a_fixed_objects_joint_is_listed_with_its_axis_and_its_position_follows_in_the_state():
    # door-lock's latch turns about a horizontal hinge on the door's face: reset lists that joint (the
    # one that moves the part the reported point lies on), and the state its angle as the latch turns.
    adapter = get_benchmark("metaworld").make("door-lock-v3")
    try:
        adapter.reset(0)
        geometry, state = adapter.scene()["geometry"], adapter.state()
        entry = geometry["joints"]["object_joint"]
        assert (entry["of"], entry["type"], entry["unit"]) == ("object", "hinge", "rad")
        assert entry["axis"] == [0.0, 1.0, 0.0] and entry["range"] == [0.0, 1.57]
        assert entry["handle_pos"] == state["object_pos"]
        arm = np.asarray(state["object_pos"]) - np.asarray(entry["anchor"])
        assert 0.05 < float(np.linalg.norm(arm[[0, 2]])) < 0.15  # the point sits on the latch, off the axis
        before = state["object_joint_qpos"]
        model, data = adapter._env.model, adapter._env.data
        data.qpos[model.jnt_qposadr[model.body("lock_link").jntadr[0]]] = 0.8
        adapter._obs = np.asarray(adapter._env._get_obs(), dtype=np.float64)  # as a step leaves it
        assert before == 0.0 and adapter.state()["object_joint_qpos"] == 0.8
    finally:
        adapter.close()


def test_loose_objects_and_a_plate_that_slides_both_ways_list_no_joint():
    for task in ("pick-place-v3", "plate-slide-v3"):
        adapter = get_benchmark("metaworld").make(task)
        try:
            adapter.reset(0)
            assert "joints" not in adapter.scene()["geometry"], task
            assert not any(key.endswith("_qpos") for key in adapter.state()), task
        finally:
            adapter.close()
