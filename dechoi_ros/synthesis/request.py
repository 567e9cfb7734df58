"""What a user asks for: :class:`SynthesisRequest` (instruction, object, start states, goal, sampler).

A request is plain data, validated on construction so a bad value fails with
one :class:`~dechoi_ros.errors.DechoiError` line naming it before any model
runs. It loads from YAML or JSON (``SynthesisRequest.load(path)``) with the
same field names as the dataclasses below, e.g.::

    instruction: "Lift the box, move the box, and put down the box."
    object: largebox              # catalog name or a mesh file
    goal: [1.5, 0.5]              # object centroid target x, y [, z] (metres, world)
    human:  {root_position: [0, 0], facing_deg: 0}      # optional; defaults: standing mannequin
    object_pose: {position: [1.2, 0, 0], rotation: [0, 0, 0]}
    sampler: dpm                  # ddpm | ddim | dpm; omit for the pipeline default
    steps: 20
    seed: 0
    num_samples: 1
    guidance: true                # AG inference guidance (contact, feet); false to switch off, or a
                                  # mapping of dechoi_ros.guidance.GuidanceConfig fields; omit for the default

Conventions (DESIGN.md): world z up, floor z = 0, metres. ``object_pose.position``
is the translation applied to the mesh as shipped (catalog meshes rest on
z = 0 centred in xy, so ``[x, y, 0]`` puts the object on the floor at x, y);
``rotation`` is an axis-angle (3,) or a matrix (3, 3). ``goal`` is where the
object's centroid must be at the last frame; without z the centroid keeps its
start height (the object is put down as high as it started).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.synthesis.priors import MAX_GOAL_DISTANCE, STANDING_POSE

SAMPLERS = ("ddpm", "ddim", "dpm")
NUM_BETAS = 16
#: Object start default: 1.2 m in front of the default human (at the origin facing +x); training starts
#: humans 0.9-2.2 m from the object (dechoi_ros.data.synthetic.compose).
DEFAULT_OBJECT_POSITION = (1.2, 0.0, 0.0)


def _array(value: Any, shape: tuple[int, ...] | tuple[tuple[int, ...], ...], what: str) -> np.ndarray:
    """``value`` as a finite float array of one of the allowed shapes; DechoiError naming ``what``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DechoiError(f"{what} must be numbers, got {value!r}") from None
    shapes = shape if isinstance(shape[0], tuple) else (shape,)
    for s in shapes:
        if arr.size == int(np.prod(s)) and (arr.shape == s or arr.ndim == 1 or arr.ndim == len(s)):
            arr = arr.reshape(s)
            break
    else:
        raise DechoiError(f"{what} has shape {arr.shape}, expected {' or '.join(str(s) for s in shapes)}")
    if not np.all(np.isfinite(arr)):
        raise DechoiError(f"{what} has a non-finite value: {np.array2string(arr.reshape(-1), threshold=12)}")
    return arr


def rotation_matrix(value: Any, what: str) -> np.ndarray:
    """Axis-angle (3,) or rotation matrix (3, 3) -> a proper rotation matrix."""
    from scipy.spatial.transform import Rotation

    arr = _array(value, ((3,), (3, 3)), what)
    if arr.shape == (3,):
        return Rotation.from_rotvec(arr).as_matrix()
    if not np.allclose(arr @ arr.T, np.eye(3), atol=1e-4) or np.linalg.det(arr) < 0:
        raise DechoiError(f"{what} is not a rotation matrix: {arr.tolist()}")
    return arr


def facing_orientation(facing_deg: float) -> np.ndarray:
    """Axis-angle of an upright SMPL-X body (model y up, facing +z) facing ``facing_deg`` from world +x."""
    from scipy.spatial.transform import Rotation

    # model -> world: Rz(facing + 90 deg) @ Rx(90 deg) turns model y to world z and model z to world x
    return Rotation.from_euler("ZX", [math.radians(facing_deg) + math.pi / 2, math.pi / 2]).as_rotvec()


def standing_body_pose() -> np.ndarray:
    """Axis-angle (21, 3) of the relaxed stance training sequences start from (see :mod:`.priors`)."""
    return STANDING_POSE.copy()


@dataclass
class HumanState:
    """Human start state. ``root_position`` (x, y[, z]) of the pelvis; without z (or None) the body stands on
    the floor. ``root_orientation`` axis-angle (3,) overrides ``facing_deg``; ``body_pose`` (21, 3) axis-angle
    of joints 1-21 (default: :func:`standing_body_pose`); ``betas`` (16,) shape (default zeros)."""

    root_position: Any = None
    root_orientation: Any = None
    facing_deg: float = 0.0
    body_pose: Any = None
    betas: Any = None

    def __post_init__(self) -> None:
        if self.root_position is not None:
            self.root_position = _array(self.root_position, ((2,), (3,)), "human.root_position")
        if not math.isfinite(float(self.facing_deg)):
            raise DechoiError(f"human.facing_deg is not finite: {self.facing_deg}")
        self.facing_deg = float(self.facing_deg)
        self.root_orientation = (facing_orientation(self.facing_deg) if self.root_orientation is None else
                                 _array(self.root_orientation, (3,), "human.root_orientation"))
        self.body_pose = (standing_body_pose() if self.body_pose is None else
                          _array(self.body_pose, (21, 3), "human.body_pose"))
        if self.betas is None:
            self.betas = np.zeros(NUM_BETAS)
        else:
            betas = np.asarray(self.betas, dtype=np.float64).reshape(-1)
            if betas.size > NUM_BETAS:
                raise DechoiError(f"human.betas has {betas.size} values, at most {NUM_BETAS}")
            self.betas = _array(np.pad(betas, (0, NUM_BETAS - betas.size)), (NUM_BETAS,), "human.betas")

    @property
    def on_floor(self) -> bool:
        """True when the pelvis height is left to the body model (feet on the floor)."""
        return self.root_position is None or self.root_position.shape == (2,)

    def root_xy(self) -> np.ndarray:
        return np.zeros(2) if self.root_position is None else self.root_position[:2].copy()


@dataclass
class ObjectPose:
    """Object start pose: translation of the mesh as shipped (3,) and rotation (axis-angle or 3x3)."""

    position: Any = DEFAULT_OBJECT_POSITION
    rotation: Any = None

    def __post_init__(self) -> None:
        self.position = _array(self.position, ((2,), (3,)), "object_pose.position")
        if self.position.shape == (2,):
            self.position = np.append(self.position, 0.0)
        self.rotation = np.eye(3) if self.rotation is None else rotation_matrix(self.rotation, "object_pose.rotation")


@dataclass
class SynthesisRequest:
    """One synthesis job; validated on construction (see the module docstring)."""

    instruction: str
    object: str
    goal: Any
    human: HumanState = field(default_factory=HumanState)
    object_pose: ObjectPose = field(default_factory=ObjectPose)
    sampler: str | None = None  # None: the pipeline's measured default
    steps: int | None = None
    seed: int = 0
    num_samples: int = 1
    max_goal_distance: float = MAX_GOAL_DISTANCE
    #: None: the measured default (dechoi_ros.guidance.DEFAULT_ENABLED); True/False; or GuidanceConfig fields
    guidance: bool | dict | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.instruction, str) or not self.instruction.strip():
            raise DechoiError(f"instruction is empty: {self.instruction!r}")
        self.instruction = " ".join(self.instruction.split())
        if isinstance(self.human, dict):
            self.human = _build(HumanState, self.human, "human")
        if isinstance(self.object_pose, dict):
            self.object_pose = _build(ObjectPose, self.object_pose, "object_pose")
        self.object = str(self.object)
        self._check_object()
        self.goal = _array(self.goal, ((2,), (3,)), "goal")
        if self.sampler is not None and self.sampler not in SAMPLERS:
            raise DechoiError(f"unknown sampler {self.sampler!r}: choose one of {', '.join(SAMPLERS)}")
        if self.steps is not None:
            if isinstance(self.steps, bool) or int(self.steps) != self.steps or not 1 <= int(self.steps) <= 1000:
                raise DechoiError(f"steps must be an integer in 1..1000, got {self.steps!r}")
            self.steps = int(self.steps)
        if isinstance(self.seed, bool) or int(self.seed) != self.seed:
            raise DechoiError(f"seed must be an integer, got {self.seed!r}")
        self.seed = int(self.seed)
        if isinstance(self.num_samples, bool) or int(self.num_samples) != self.num_samples or self.num_samples < 1:
            raise DechoiError(f"num_samples must be a positive integer, got {self.num_samples!r}")
        self.num_samples = int(self.num_samples)
        self._check_guidance()
        self._check_reach()

    def _check_guidance(self) -> None:
        if self.guidance is None or isinstance(self.guidance, bool):
            return
        if isinstance(self.guidance, dict):
            from dechoi_ros.guidance import GuidanceConfig

            self.guidance = GuidanceConfig.from_dict(self.guidance).to_dict()
            return
        raise DechoiError(f"guidance must be true, false or a mapping of settings, got {self.guidance!r}")

    def guidance_config(self):
        """The :class:`~dechoi_ros.guidance.GuidanceConfig` to sample with, or None when guidance is off."""
        from dechoi_ros.guidance import DEFAULT_ENABLED, DEFAULT_GUIDANCE, GuidanceConfig

        if isinstance(self.guidance, dict):
            return GuidanceConfig.from_dict(self.guidance)
        enabled = DEFAULT_ENABLED if self.guidance is None else self.guidance
        return DEFAULT_GUIDANCE if enabled else None

    def _check_object(self) -> None:
        from dechoi_ros.objects.catalog import OBJECT_NAMES

        if self.object in OBJECT_NAMES:
            return
        if not Path(self.object).expanduser().is_file():
            raise DechoiError(f"unknown object '{self.object}': not a catalog name ({', '.join(OBJECT_NAMES)}) "
                              f"nor a mesh file")

    def _check_reach(self) -> None:
        start = self.object_pose.position[:2]
        distance = float(np.linalg.norm(self.goal[:2] - start))
        if distance > self.max_goal_distance:
            raise DechoiError(
                f"goal {self.goal.tolist()} is {distance:.2f} m from the object start {start.tolist()}, out of reach "
                f"of one {WINDOW_SECONDS:.0f} s window (max {self.max_goal_distance:.2f} m); use a long-sequence plan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict that :meth:`from_dict` reads back."""
        def plain(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            return v
        return plain(asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "request") -> "SynthesisRequest":
        if not isinstance(data, dict):
            raise DechoiError(f"{source}: expected a mapping of request fields, got {type(data).__name__}")
        for key in ("instruction", "object", "goal"):
            if key not in data:
                raise DechoiError(f"{source}: missing field '{key}'")
        return _build(cls, data, source)

    @classmethod
    def load(cls, path: str | Path) -> "SynthesisRequest":
        """Read a request from a ``.yaml``/``.yml`` or ``.json`` file."""
        path = Path(path)
        if not path.is_file():
            raise DechoiError(f"request file not found: {path}")
        try:
            text = path.read_text()
            if path.suffix.lower() == ".json":
                data = json.loads(text)
            else:
                import yaml

                data = yaml.safe_load(text)
        except Exception as err:
            raise DechoiError(f"cannot parse request file {path}: {str(err).splitlines()[0]}") from None
        return cls.from_dict(data, source=str(path))


def _build(cls, data: dict[str, Any], source: str):
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise DechoiError(f"{source}: unknown field(s) {', '.join(unknown)} (known: {', '.join(sorted(names))})")
    return cls(**data)


def _window_seconds() -> float:
    from dechoi_ros.data.layout import FPS, WINDOW

    return WINDOW / FPS


WINDOW_SECONDS = _window_seconds()


def continue_request(item, goal: Any, frame: int = -1, **overrides: Any) -> SynthesisRequest:
    """A request that starts where ``item`` (an Interaction) is at ``frame``: for chaining windows.

    The human start is the full pose of that frame (pelvis position included, not re-grounded) and the
    object starts at its pose there; instruction, object and sampler settings carry over unless overridden.
    """
    meta = dict(item.metadata.get("request", {}))
    pelvis = np.asarray(item.joints[frame, 0], np.float64)
    fields_ = {
        "instruction": item.instruction, "object": meta.get("object", item.obj_name), "goal": goal,
        "human": HumanState(root_position=pelvis, root_orientation=item.root_orient[frame],
                            body_pose=np.asarray(item.pose_body[frame]).reshape(21, 3), betas=item.betas),
        "object_pose": ObjectPose(position=item.obj_trans[frame], rotation=item.obj_rot[frame]),
        "sampler": meta.get("sampler"), "steps": meta.get("steps"), "seed": meta.get("seed", 0),
        "guidance": meta.get("guidance"),
    }
    fields_.update(overrides)
    return SynthesisRequest(**fields_)
