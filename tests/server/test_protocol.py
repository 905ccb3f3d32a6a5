"""The pipe protocol names every message: each reply (`faea.server.replies`) is `protocol.<Name>`, and a
frame carries any message across unchanged."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np

from faea.server import protocol, replies


def test_every_reply_is_named_through_protocol():
    reply_types = [
        obj for _, obj in inspect.getmembers(replies, inspect.isclass)
        if dataclasses.is_dataclass(obj) and obj.__module__ == replies.__name__
    ]  # fmt: skip
    assert len(reply_types) > 10
    missing = [t.__name__ for t in reply_types if getattr(protocol, t.__name__, None) is not t]
    assert not missing, f"add these to protocol.py's import of the replies: {missing}"


def test_a_frame_carries_a_message_unchanged():
    pixels = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    frame = protocol.encode(7, protocol.Ok(protocol.RawImage(pixels)))
    length = protocol.HEADER.unpack(frame[: protocol.HEADER.size])[0]
    request_id, message = protocol.decode(frame[protocol.HEADER.size :])
    assert length == len(frame) - protocol.HEADER.size and request_id == 7
    assert np.array_equal(message.value.pixels, pixels)
