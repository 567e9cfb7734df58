"""The 17 synthetic subjects: mannequin shape parameters and the skeleton quantities motion needs.

Subjects 1-15 are the training split and 16-17 the test split, as in
FullBodyManipulation. Each subject's betas are drawn from a fixed seed, so the
same subject always has the same body.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dechoi_ros.body import skeleton as sk

NUM_SUBJECTS = 17
TRAIN_SUBJECT_IDS = tuple(range(1, 16))
TEST_SUBJECT_IDS = (16, 17)
NUM_BETAS = 16


def subject_betas(subject: int) -> np.ndarray:
    """Shape parameters (16,) of a subject: the first ones (height, proportions) vary most."""
    if not 1 <= subject <= NUM_SUBJECTS:
        raise ValueError(f"subject {subject} outside 1..{NUM_SUBJECTS}")
    rng = np.random.default_rng(7919 * subject + 17)
    scale = np.array([1.0, 0.9, 0.8, 0.7] + [0.4] * (NUM_BETAS - 4))
    return np.clip(rng.normal(size=NUM_BETAS) * scale, -2.0, 2.0)


@dataclass(frozen=True)
class SubjectBody:
    """Rest skeleton of one subject (SMPL-X model frame: y up, facing +z) and its foot geometry."""

    subject: int
    betas: np.ndarray          # (16,)
    rest_joints: np.ndarray    # (24, 3) model frame
    rest_offsets: np.ndarray   # (24, 3) joint minus parent
    trans2joint: np.ndarray    # (3,) = -rest pelvis
    sole_y: float              # lowest foot-vertex height in the rest pose (model y)
    gender: str = "neutral"

    def height_above_sole(self, joint: int) -> float:
        """Rest height of a joint above the sole: the floor clearance of that joint when standing."""
        return float(self.rest_joints[joint, 1] - self.sole_y)

    @property
    def ankle_height(self) -> float:
        return 0.5 * (self.height_above_sole(sk.LEFT_ANKLE) + self.height_above_sole(sk.RIGHT_ANKLE))

    @property
    def toe_height(self) -> float:
        return 0.5 * (self.height_above_sole(sk.LEFT_TOE) + self.height_above_sole(sk.RIGHT_TOE))

    @property
    def pelvis_height(self) -> float:
        return self.height_above_sole(sk.PELVIS)

    def bone(self, joint: int) -> float:
        return float(np.linalg.norm(self.rest_offsets[joint]))

    def leg_lengths(self, side: int) -> tuple[float, float]:
        """(thigh, shin) of the left (0) or right (1) leg."""
        knee, ankle = (4, 7) if side == 0 else (5, 8)
        return self.bone(knee), self.bone(ankle)

    def arm_lengths(self, side: int) -> tuple[float, float]:
        """(upper arm, forearm) of the left (0) or right (1) arm."""
        elbow, wrist = (18, 20) if side == 0 else (19, 21)
        return self.bone(elbow), self.bone(wrist)

    @property
    def arm_reach(self) -> float:
        """Shoulder to hand joint when the arm is straight (min over sides)."""
        return min(sum(self.arm_lengths(s)) + self.bone(22 + s) for s in (0, 1))


@lru_cache(maxsize=32)
def subject_body(subject: int) -> SubjectBody:
    """The rest skeleton of a subject from the body model (the shipped mannequin unless configured)."""
    return body_from_betas(subject_betas(subject), subject)


def body_from_betas(betas: np.ndarray, subject: int = 0) -> SubjectBody:
    """Rest skeleton and foot geometry of any shape parameters."""
    from dechoi_ros.body.body_model import rest_offsets_from_joints, trans2joint_from_joints

    model = _body_model()
    betas = np.asarray(betas, dtype=np.float64).reshape(-1)
    rest = np.asarray(model.rest_joints(betas), dtype=np.float64)
    return SubjectBody(
        subject=subject,
        betas=betas,
        rest_joints=rest,
        rest_offsets=np.asarray(rest_offsets_from_joints(rest), dtype=np.float64),
        trans2joint=np.asarray(trans2joint_from_joints(rest), dtype=np.float64).reshape(3),
        sole_y=_sole_height(model, betas),
    )


@lru_cache(maxsize=1)
def _body_model():
    from dechoi_ros.body.body_model import BodyModel

    return BodyModel.load()


def _sole_height(model, betas: np.ndarray) -> float:
    """Lowest foot vertex of the rest pose (model frame y), the floor level of a standing subject."""
    zeros = np.zeros((1, 3))
    out = model.forward(betas, zeros, np.zeros((1, 63)), zeros)
    verts = np.asarray(out.vertices)[0]
    feet = model.vertex_sets.get("feet") if hasattr(model, "vertex_sets") else None
    chosen = verts[np.asarray(feet)] if feet is not None and len(feet) else verts
    return float(chosen[:, 1].min())
