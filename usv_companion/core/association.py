"""Detections to tracks: greedy gated nearest-neighbour association, and when an ellipse is too
round for its orientation (and so its turn rate) to be measured.

Shared by the daemon's obstacle tracks (`daemon/tracks.py`, alpha-beta rates) and the camera
tracker (`vision/tracks.py`, Kalman filters). Pure.
"""

from __future__ import annotations

import math
from typing import Sequence

#: axis ratio b/a at or above which an ellipse's orientation is not observable (a near-circle
#: turns without any visible change): its turn rate is taken as zero
ROUND_AXIS_RATIO = 0.95


def too_round_to_orient(a: float, b: float, ratio: float = ROUND_AXIS_RATIO) -> bool:
    """True when semi-axes (a >= b) leave the orientation unobservable (or there is no shape)."""
    return a <= 0.0 or b >= ratio * a


def greedy_gated_match(tracks: Sequence[tuple[float, float]], detections: Sequence[tuple[float, float]],
                       gate_m: float) -> dict[int, int]:
    """{detection index: track index} by centre distance within `gate_m`, nearest pair first.

    `tracks` are the tracks' predicted (north, east) at the detections' time. Each track and
    each detection is used at most once; ties go to the lower track, then detection, index.
    Detections left out start new tracks (the caller's business).
    """
    pairs = []
    for j, (tn, te) in enumerate(tracks):
        for i, (dn, de) in enumerate(detections):
            dist = math.hypot(dn - tn, de - te)
            if dist <= gate_m:
                pairs.append((dist, j, i))
    pairs.sort()
    matched: dict[int, int] = {}
    used = set()
    for _, j, i in pairs:
        if i not in matched and j not in used:
            used.add(j)
            matched[i] = j
    return matched
