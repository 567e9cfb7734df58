"""Named vertex sets (hands, feet, whole body) for contact and penetration metrics."""
from __future__ import annotations

import numpy as np

VERTEX_SET_NAMES = ("left_hand", "right_hand", "hands", "left_foot", "right_foot", "feet", "body")
#: SMPL-X joints whose skin makes up each part (wrist + fingers; ankle + toes).
LEFT_HAND_JOINTS = (20,) + tuple(range(25, 40))
RIGHT_HAND_JOINTS = (21,) + tuple(range(40, 55))
LEFT_FOOT_JOINTS = (7, 10)
RIGHT_FOOT_JOINTS = (8, 11)


def vertex_sets_from_weights(weights: np.ndarray, threshold: float = 0.5) -> dict[str, np.ndarray]:
    """Vertex indices of each part: vertices whose skinning weight on the part's joints exceeds ``threshold``.

    Works for any SMPL-X-topology weights (V, 55): the shipped mannequin and a real SMPL-X file alike.
    """
    def part(joints: tuple[int, ...]) -> np.ndarray:
        return weights[:, list(joints)].sum(axis=1) > threshold

    lh, rh = part(LEFT_HAND_JOINTS), part(RIGHT_HAND_JOINTS)
    lf, rf = part(LEFT_FOOT_JOINTS), part(RIGHT_FOOT_JOINTS)
    idx = lambda m: np.nonzero(m)[0].astype(np.int64)  # noqa: E731
    return {
        "left_hand": idx(lh), "right_hand": idx(rh), "hands": idx(lh | rh),
        "left_foot": idx(lf), "right_foot": idx(rf), "feet": idx(lf | rf),
        "body": np.arange(len(weights), dtype=np.int64),
    }
