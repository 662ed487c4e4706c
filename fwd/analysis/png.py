"""A small PNG reader (stdlib zlib + numpy) for hand intensity images; no imaging library.

Reads non-interlaced PNGs of bit depth 8 or 16 in grey, grey+alpha, RGB, RGBA and 8-bit
palette colour, and returns intensity in [0, 1] (luma for colour, alpha ignored), or the
samples themselves (the browser test reads colours off screenshots).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from fwd.errors import AnalysisError

SIGNATURE = b"\x89PNG\r\n\x1a\n"
CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


def read_png_intensity(path: str | Path) -> np.ndarray:
    """The image at ``path`` as a float array (rows, cols) of intensities in [0, 1]."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot read image ({exc.strerror})") from None
    return decode_png(data, str(path))


def decode_png(data: bytes, origin: str = "image") -> np.ndarray:
    """Intensity in [0, 1] (rows, cols): luma for colour images."""
    samples = decode_png_samples(data, origin)
    if samples.shape[2] >= 3:
        return samples[..., 0] * 0.299 + samples[..., 1] * 0.587 + samples[..., 2] * 0.114
    return samples[..., 0]


def decode_png_samples(data: bytes, origin: str = "image") -> np.ndarray:
    """Samples in [0, 1] (rows, cols, channels): grey, grey+alpha, RGB or RGBA (a palette
    image comes as RGB)."""
    if not data.startswith(SIGNATURE):
        raise AnalysisError(f"{origin}: not a PNG file")
    header, palette, compressed = _chunks(data, origin)
    width, height, depth, colour, interlace = header
    if colour not in CHANNELS or depth not in (8, 16) or (colour == 3 and depth != 8):
        raise AnalysisError(f"{origin}: unsupported PNG (colour type {colour}, bit depth {depth}); use 8-bit")
    if interlace:
        raise AnalysisError(f"{origin}: interlaced PNGs are not supported")
    try:
        raw = zlib.decompress(compressed)
    except zlib.error as exc:
        raise AnalysisError(f"{origin}: corrupt PNG image data ({exc})") from None
    channels = CHANNELS[colour]
    bytes_per_pixel = channels * depth // 8
    stride = width * bytes_per_pixel
    if len(raw) != height * (stride + 1):
        raise AnalysisError(f"{origin}: PNG image data has {len(raw)} bytes, expected {height * (stride + 1)}")
    pixels = _unfilter(np.frombuffer(raw, dtype=np.uint8).reshape(height, stride + 1), bytes_per_pixel, origin)
    if depth == 16:
        values = pixels.reshape(height, width * channels, 2).astype(np.uint16)
        return ((values[..., 0] << 8) | values[..., 1]).reshape(height, width, channels) / 65535.0
    if colour == 3:
        if palette is None:
            raise AnalysisError(f"{origin}: palette PNG without a PLTE chunk")
        return palette[pixels.reshape(height, width)] / 255.0
    return pixels.reshape(height, width, channels) / 255.0


def _chunks(data: bytes, origin: str) -> tuple[tuple[int, int, int, int, int], np.ndarray | None, bytes]:
    position, header, palette, parts = len(SIGNATURE), None, None, []
    while position + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[position : position + 8])
        body = data[position + 8 : position + 8 + length]
        if len(body) != length:
            raise AnalysisError(f"{origin}: truncated PNG chunk {kind!r}")
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            header = (width, height, depth, colour, interlace)
        elif kind == b"PLTE":
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3).astype(float)
        elif kind == b"IDAT":
            parts.append(body)
        elif kind == b"IEND":
            break
        position += 12 + length
    if header is None or not parts:
        raise AnalysisError(f"{origin}: PNG without header or image data")
    return header, palette, b"".join(parts)


def _unfilter(rows: np.ndarray, bpp: int, origin: str) -> np.ndarray:
    """Undo the per-row PNG filters (none, sub, up, average, Paeth)."""
    height, stride = rows.shape[0], rows.shape[1] - 1
    out = np.zeros((height, stride), dtype=np.uint8)
    previous = np.zeros(stride, dtype=np.int32)
    for r in range(height):
        kind, line = rows[r, 0], rows[r, 1:].astype(np.int32)
        if kind == 0:
            current = line
        elif kind == 2:
            current = (line + previous) & 0xFF
        elif kind == 1:  # sub: a running sum per channel, vectorised
            current = (np.cumsum(line.reshape(-1, bpp), axis=0) & 0xFF).ravel()
        elif kind in (3, 4):
            current = _unfilter_left(kind, line, previous, bpp)
        else:
            raise AnalysisError(f"{origin}: bad PNG filter type {kind} on row {r}")
        out[r] = current
        previous = current.astype(np.int32)
    return out


def _unfilter_left(kind: int, line: np.ndarray, previous: np.ndarray, bpp: int) -> np.ndarray:
    """Filters that depend on the reconstructed pixel to the left: byte by byte."""
    current = np.zeros_like(line)
    for i in range(len(line)):
        left = current[i - bpp] if i >= bpp else 0
        up = previous[i]
        if kind == 1:
            predictor = left
        elif kind == 3:
            predictor = (left + up) // 2
        else:
            upper_left = previous[i - bpp] if i >= bpp else 0
            p = left + up - upper_left
            pa, pb, pc = abs(p - left), abs(p - up), abs(p - upper_left)
            predictor = left if pa <= pb and pa <= pc else (up if pb <= pc else upper_left)
        current[i] = (line[i] + predictor) & 0xFF
    return current
