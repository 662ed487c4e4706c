"""Finger length calibration (section 4.2), pure: touches or an intensity image in, mm out.

Two ways:
- two touches: the fingertip first, then the base of the finger (the crease where it meets
  the palm); the length is the distance between their first points of contact;
- a hand intensity image (as the Surface gives): threshold, keep the largest blob, find the
  fingertips and the valleys between fingers on its outline, identify the thumb (the tip
  farthest from its nearest neighbour tip), then index and middle next to it; the finger
  length is the average of the index (tip to the index/middle valley) and middle (tip to the
  midpoint of its two valleys) lengths.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from fwd.errors import AnalysisError
from fwd.model import Touch

# Plausible adult index/middle finger lengths; outside this a calibration is surely wrong.
MIN_FINGER_MM, MAX_FINGER_MM = 30.0, 140.0


def finger_from_touches(touches: Sequence[Touch]) -> float:
    """Length (mm) between the first two kept touches: fingertip, then finger base."""
    kept = sorted((t for t in touches if not t.excluded and t.samples), key=lambda t: t.t_down)
    if len(kept) < 2:
        raise AnalysisError(f"calibration needs two touches (fingertip, then finger base), got {len(kept)}")
    tip, base = kept[0].footprint, kept[1].footprint
    return checked_length(math.hypot(tip.x - base.x, tip.y - base.y), "two-touch calibration")


def checked_length(length_mm: float, how: str) -> float:
    if not (MIN_FINGER_MM <= length_mm <= MAX_FINGER_MM):
        raise AnalysisError(
            f"{how} measured {length_mm:.1f} mm, outside the plausible {MIN_FINGER_MM:.0f}-{MAX_FINGER_MM:.0f} mm "
            f"for a finger; try again"
        )
    return length_mm


@dataclass(frozen=True)
class HandMeasurement:
    finger_mm: float
    index_mm: float
    middle_mm: float
    tips: np.ndarray  # (5, 2) pixel (row, col) in outline order, thumb first
    valleys: np.ndarray  # (4, 2) pixel positions between consecutive fingers
    threshold: float


def finger_from_image(image: np.ndarray, mm_per_pixel: float, threshold: float | None = None) -> HandMeasurement:
    """Measure index and middle finger lengths on a hand intensity image (bright hand)."""
    if not (math.isfinite(mm_per_pixel) and mm_per_pixel > 0.0):
        raise AnalysisError(f"mm per pixel must be positive, not {mm_per_pixel}")
    gray = np.asarray(image, dtype=float)
    if gray.ndim != 2 or min(gray.shape) < 16:
        raise AnalysisError(f"expected a 2-D intensity image of at least 16x16 pixels, got shape {gray.shape}")
    if not np.isfinite(gray).all():
        raise AnalysisError("the hand image contains NaN or infinite intensities")
    if gray.max() - gray.min() < 1e-6:
        raise AnalysisError("the hand image is uniform: no hand to measure")
    level = _otsu(gray) if threshold is None else threshold
    blob = largest_blob(gray > level)
    outline = trace_outline(blob)
    ordered_tips, ordered_valleys = fingertips_and_valleys(outline, blob)
    index_mm = float(np.linalg.norm(ordered_tips[1] - ordered_valleys[1])) * mm_per_pixel
    middle_base = 0.5 * (ordered_valleys[1] + ordered_valleys[2])
    middle_mm = float(np.linalg.norm(ordered_tips[2] - middle_base)) * mm_per_pixel
    finger = checked_length(0.5 * (index_mm + middle_mm), "image calibration")
    return HandMeasurement(finger, index_mm, middle_mm, ordered_tips, ordered_valleys, float(level))


def _otsu(gray: np.ndarray) -> float:
    """Otsu's threshold: the level that best separates two intensity classes."""
    hist, edges = np.histogram(gray, bins=256)
    centres = 0.5 * (edges[:-1] + edges[1:])
    weight = np.cumsum(hist)
    mean = np.cumsum(hist * centres)
    total_w, total_m = weight[-1], mean[-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        between = (total_m * weight - mean * total_w) ** 2 / (weight * (total_w - weight))
    return float(centres[int(np.nanargmax(between[:-1]))])


def largest_blob(mask: np.ndarray) -> np.ndarray:
    labels, count = ndimage.label(mask)
    if count == 0:
        raise AnalysisError("no hand found in the image: nothing is brighter than the threshold")
    sizes = np.bincount(labels.ravel())[1:]
    blob = labels == (int(np.argmax(sizes)) + 1)
    return ndimage.binary_fill_holes(blob)


def trace_outline(blob: np.ndarray) -> np.ndarray:
    """Boundary pixels in order around the blob (Moore neighbour tracing), (N, 2) row/col."""
    padded = np.pad(blob, 1)
    rows, cols = np.nonzero(padded)
    start = (int(rows[0]), int(cols[0]))  # top-most, then left-most pixel
    # neighbours clockwise starting west
    steps = [(0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1)]
    outline = [start]
    current, backtrack = start, 0
    for _ in range(4 * padded.size):
        for k in range(8):
            direction = (backtrack + k) % 8
            r, c = current[0] + steps[direction][0], current[1] + steps[direction][1]
            if padded[r, c]:
                current = (r, c)
                backtrack = (direction + 5) % 8  # start next search just past where we came from
                break
        else:
            break  # a single isolated pixel
        if current == start:
            break
        outline.append(current)
    return np.array(outline, dtype=float) - 1.0


def fingertips_and_valleys(outline: np.ndarray, blob: np.ndarray, fingers: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Fingertips, thumb first, and the valleys between consecutive fingers (Malik-style).

    A point is a fingertip candidate where the vectors to the outline points ``k`` before and
    after it make a sharp angle and the midpoint of those two neighbours lies inside the blob
    (convex). The ``fingers`` sharpest well-separated candidates are kept. The valley between
    two neighbouring tips is the outline point between them nearest the palm centre.
    """
    count = len(outline)
    if count < 40:
        raise AnalysisError("the hand outline is too small to find fingers in (image too small or blurred?)")
    k = max(count // 40, 3)
    before, after = np.roll(outline, k, axis=0), np.roll(outline, -k, axis=0)
    a, b = before - outline, after - outline
    cosine = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1) + 1e-9)
    middle = np.round(0.5 * (before + after)).astype(int)
    inside = blob[np.clip(middle[:, 0], 0, blob.shape[0] - 1), np.clip(middle[:, 1], 0, blob.shape[1] - 1)]
    sharp = cosine > math.cos(math.radians(60.0))
    tip_index = np.sort(_peaks(np.where(sharp & inside, cosine, -np.inf), separation=3 * k, limit=fingers))
    if len(tip_index) < fingers:
        raise AnalysisError(f"found {len(tip_index)} fingertips on the hand outline, need {fingers} "
                            f"(spread the fingers, or adjust --threshold)")
    depth = np.linalg.norm(outline - np.argwhere(blob).mean(axis=0), axis=1)
    order = _thumb_first(outline[tip_index])
    valleys = [_valley(outline, depth, tip_index[i], tip_index[j]) for i, j in zip(order[:-1], order[1:])]
    return outline[tip_index[order]], np.array(valleys)


def _valley(outline: np.ndarray, depth: np.ndarray, first: int, second: int) -> np.ndarray:
    """The outline point nearest the palm centre on the short way between two tips."""
    count = len(outline)
    forward = (second - first) % count
    segment = (first + np.arange(forward)) % count if forward <= count - forward else (
        second + np.arange(count - forward)) % count
    return outline[segment[np.argmin(depth[segment])]]


def _peaks(score: np.ndarray, separation: int, limit: int) -> np.ndarray:
    """Indices of the highest scores at least ``separation`` apart around a closed outline."""
    order = np.argsort(score)[::-1]
    chosen: list[int] = []
    count = len(score)
    for index in order:
        if not np.isfinite(score[index]) or len(chosen) == limit:
            break
        if all(min(abs(index - c), count - abs(index - c)) >= separation for c in chosen):
            chosen.append(int(index))
    return np.array(chosen, dtype=int)


def _thumb_first(tips: np.ndarray) -> np.ndarray:
    """Order of the tips (in outline order) as thumb, index, middle, ring, little.

    The thumb is the tip farthest from its nearest other tip; the index is whichever of its
    two outline neighbours is nearer to it.
    """
    count = len(tips)
    distance = np.linalg.norm(tips[:, None, :] - tips[None, :, :], axis=2)
    np.fill_diagonal(distance, np.inf)
    thumb = int(np.argmax(distance.min(axis=1)))
    following, preceding = (thumb + 1) % count, (thumb - 1) % count
    step = 1 if distance[thumb, following] <= distance[thumb, preceding] else -1
    return np.array([(thumb + step * i) % count for i in range(count)])
