"""PNG encoding with the standard library only: RGB frames, and 16-bit depth images."""

from __future__ import annotations

import struct
import zlib

import numpy as np


def encode_png(image: np.ndarray, level: int = 6) -> bytes:
    """Encode an (H, W, 3) uint8 array as an 8-bit RGB PNG."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
    height, width, _ = image.shape
    rows = np.ascontiguousarray(image, dtype=np.uint8).reshape(height, width * 3)
    return _png(rows.tobytes(), width, height, bit_depth=8, colour_type=2, row_bytes=width * 3, level=level)


def encode_depth_png(depth: np.ndarray, level: int = 6) -> bytes:
    """Encode an (H, W) depth image in metres as a 16-bit grayscale PNG of millimetres (0 stays 0)."""
    if depth.ndim != 2:
        raise ValueError(f"expected an (H, W) depth image, got shape {depth.shape}")
    height, width = depth.shape
    millimetres = np.clip(np.round(np.asarray(depth, dtype=np.float64) * 1000.0), 0, 65535).astype(">u2")
    return _png(millimetres.tobytes(), width, height, bit_depth=16, colour_type=0, row_bytes=width * 2, level=level)


def decode_depth_png(data: bytes) -> np.ndarray:
    """The (H, W) depth in metres of a PNG written by `encode_depth_png` (for clients and tests)."""
    _, _, rows = _rows(data, bytes_per_pixel=2)
    return rows.copy().view(">u2").astype(np.float64) / 1000.0


def decode_png(data: bytes) -> np.ndarray:
    """The (H, W, 3) uint8 image of a PNG written by `encode_png` (the Gymnasium env's frames, tests)."""
    width, height, rows = _rows(data, bytes_per_pixel=3)
    return rows.reshape(height, width, 3).copy()


def _rows(data: bytes, bytes_per_pixel: int) -> tuple[int, int, np.ndarray]:
    """Width, height and the pixel rows of one of our PNGs (unfiltered rows, one IDAT stream)."""
    width, height = struct.unpack(">II", data[16:24])
    payload, offset = b"", 8
    while offset < len(data):
        (length,) = struct.unpack(">I", data[offset : offset + 4])
        kind = data[offset + 4 : offset + 8]
        if kind == b"IDAT":
            payload += data[offset + 8 : offset + 8 + length]
        offset += 12 + length
    rows = np.frombuffer(zlib.decompress(payload), dtype=np.uint8).reshape(height, 1 + width * bytes_per_pixel)
    if np.any(rows[:, 0]):
        raise ValueError("only unfiltered PNG rows (as faea writes them) can be decoded here")
    return width, height, rows[:, 1:]


def _png(
    pixels: bytes, width: int, height: int, *, bit_depth: int, colour_type: int, row_bytes: int, level: int
) -> bytes:
    rows = np.frombuffer(pixels, dtype=np.uint8).reshape(height, row_bytes)
    raw = np.hstack([np.zeros((height, 1), dtype=np.uint8), rows]).tobytes()  # filter type 0 per row

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, level)) + chunk(b"IEND", b"")
    )
