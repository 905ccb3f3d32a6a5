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
