"""The result of a synthesis: :class:`Interaction` (SMPL-X parameters, joints, object poses, paths).

Everything is in world coordinates (z up, metres) at ``fps`` frames a second.
The object pose of frame t maps the object mesh (``obj_vertices`` in its own
frame, as loaded) to the world: ``v_world = obj_rot[t] @ v + obj_trans[t]``.
Body vertices come from the body model on demand (:meth:`Interaction.body_vertices`),
so the record stays small; ``save``/``load`` use one ``.npz`` file, and
:meth:`Interaction.export_glb` writes a glTF scene (see there).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from dechoi_ros.body.skeleton import HAND_JOINTS, NUM_JOINTS
from dechoi_ros.data.layout import FPS
from dechoi_ros.errors import DechoiError

NPZ_FORMAT = "dechoi-interaction-1"
_ARRAYS = ("betas", "root_orient", "pose_body", "trans", "joints", "obj_trans", "obj_rot",
           "obj_vertices", "obj_faces", "rest_offsets", "trans2joint", "tg_object_path", "tg_root_path")


@dataclass
class Interaction:
    """One synthesized human-object interaction (see the module docstring)."""

    instruction: str
    betas: np.ndarray          # (16,)
    root_orient: np.ndarray    # (T, 3) axis-angle, pelvis global orientation
    pose_body: np.ndarray      # (T, 63) axis-angle of joints 1-21
    trans: np.ndarray          # (T, 3) body-model translation (= pelvis + trans2joint)
    joints: np.ndarray         # (T, 24, 3) global joint positions
    obj_trans: np.ndarray      # (T, 3)
    obj_rot: np.ndarray        # (T, 3, 3)
    obj_vertices: np.ndarray   # (V, 3) object mesh in its own frame
    obj_faces: np.ndarray      # (F, 3)
    obj_name: str = ""
    gender: str = "neutral"
    fps: int = FPS
    rest_offsets: np.ndarray | None = None  # (24, 3) the skeleton the joints were built with
    trans2joint: np.ndarray | None = None   # (3,)
    tg_object_path: np.ndarray | None = None  # (T, 3) object centroid path planned by the TG
    tg_root_path: np.ndarray | None = None    # (T, 3) human root path planned by the TG
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = self.num_frames
        checks = {"root_orient": (t, 3), "pose_body": (t, 63), "trans": (t, 3), "joints": (t, NUM_JOINTS, 3),
                  "obj_trans": (t, 3), "obj_rot": (t, 3, 3)}
        for key, shape in checks.items():
            value = np.asarray(getattr(self, key), dtype=np.float64)
            if value.shape != shape:
                raise DechoiError(f"Interaction.{key} has shape {value.shape}, expected {shape}")
            setattr(self, key, value)
        self.betas = np.asarray(self.betas, dtype=np.float64).reshape(-1)
        self.obj_vertices = np.asarray(self.obj_vertices, dtype=np.float64).reshape(-1, 3)
        self.obj_faces = np.asarray(self.obj_faces, dtype=np.int64).reshape(-1, 3)
        for key in ("tg_object_path", "tg_root_path"):
            value = getattr(self, key)
            if value is not None:
                setattr(self, key, np.asarray(value, dtype=np.float64).reshape(t, 3))

    @property
    def num_frames(self) -> int:
        return int(np.asarray(self.trans).shape[0])

    @property
    def duration(self) -> float:
        return self.num_frames / float(self.fps)

    # ---- object ----------------------------------------------------------------------------------
    def object_mesh(self, frame: int | None = None) -> trimesh.Trimesh:
        """The object mesh in its own frame, or placed at ``frame`` in the world."""
        mesh = trimesh.Trimesh(self.obj_vertices.copy(), self.obj_faces.copy(), process=False)
        if frame is not None:
            transform = np.eye(4)
            transform[:3, :3], transform[:3, 3] = self.obj_rot[frame], self.obj_trans[frame]
            mesh.apply_transform(transform)
        return mesh

    def object_world_vertices(self, frames: slice | np.ndarray | None = None) -> np.ndarray:
        """(T', V, 3) object vertices in the world for ``frames`` (all by default)."""
        sel = slice(None) if frames is None else frames
        return np.einsum("tij,vj->tvi", self.obj_rot[sel], self.obj_vertices) + self.obj_trans[sel][:, None]

    def object_centroids(self) -> np.ndarray:
        """(T, 3) object centroid (mean of the mesh vertices, the feature's convention) per frame."""
        local = self.obj_vertices.mean(axis=0)
        return np.einsum("tij,j->ti", self.obj_rot, local) + self.obj_trans

    def object_contact_points(self) -> np.ndarray:
        """(V + S, 3) the mesh vertices plus area-uniform surface samples, in the object's own frame.

        Contact is a distance to the nearest of these points (the evaluation suite's convention,
        :func:`dechoi_ros.evaluation.geometry.object_geometry`): a box has only 8 vertices, so a
        hand on the middle of a face would be 20-30 cm from the nearest vertex and never count.
        """
        cached = self.__dict__.get("_contact_points")
        if cached is None:
            from dechoi_ros.objects.bps import surface_points

            cached = np.concatenate([self.obj_vertices, surface_points(self.object_mesh())], axis=0)
            self.__dict__["_contact_points"] = cached
        return cached

    def object_world_contact_points(self, frames: slice | np.ndarray | None = None) -> np.ndarray:
        """(T', V + S, 3) :meth:`object_contact_points` placed in the world for ``frames``."""
        sel = slice(None) if frames is None else frames
        return np.einsum("tij,vj->tvi", self.obj_rot[sel], self.object_contact_points()) + self.obj_trans[sel][:, None]

    def hand_contact(self, threshold: float | None = None) -> np.ndarray:
        """bool (T,): a hand joint is within ``threshold`` (default the metrics' 5 cm) of the object surface."""
        from dechoi_ros.metrics.contact import CONTACT_THRESHOLD, contact_labels

        limit = CONTACT_THRESHOLD if threshold is None else threshold
        return contact_labels(self.joints[:, list(HAND_JOINTS)], self.object_world_contact_points(), limit)

    # ---- body ------------------------------------------------------------------------------------
    def body_vertices(self, frames: range | slice | list[int] | None = None, body_model=None) -> np.ndarray:
        """(T', V, 3) body mesh vertices in the world for ``frames`` (default all), through the body model."""
        from dechoi_ros.synthesis.body import posed_vertices

        idx = np.arange(self.num_frames)[frames if frames is not None else slice(None)]
        return posed_vertices(self.betas, self.root_orient[idx], self.pose_body[idx], self.trans[idx],
                              gender=self.gender, body_model=body_model)

    def body_faces(self, body_model=None) -> np.ndarray:
        from dechoi_ros.synthesis.body import body_faces

        return body_faces(gender=self.gender, body_model=body_model)

    # ---- exchange --------------------------------------------------------------------------------
    def to_metrics_input(self, with_vertices: bool = False, body_model=None) -> dict[str, np.ndarray]:
        """The dict :func:`dechoi_ros.metrics.sequence.evaluate_sequence` reads."""
        out = {"joints": self.joints, "obj_vertices": self.object_world_contact_points(), "obj_rot": self.obj_rot,
               "obj_trans": self.obj_trans, "obj_centroid": self.object_centroids()}
        if with_vertices:
            out["vertices"] = self.body_vertices(body_model=body_model)
        return out

    def to_record(self) -> dict[str, Any]:
        """A FullBodyManipulation-style sequence record (the keys of DESIGN.md)."""
        t = self.num_frames
        return {
            "seq_name": str(self.metadata.get("seq_name", f"synth_{self.obj_name or 'object'}_000")),
            "betas": np.pad(self.betas, (0, max(0, 16 - self.betas.size)))[None, :16],
            "gender": self.gender, "trans": self.trans, "root_orient": self.root_orient,
            "pose_body": self.pose_body,
            "rest_offsets": self.rest_offsets if self.rest_offsets is not None else np.zeros((NUM_JOINTS, 3)),
            "trans2joint": self.trans2joint if self.trans2joint is not None else np.zeros(3),
            "obj_trans": self.obj_trans[..., None], "obj_rot": self.obj_rot, "obj_scale": np.ones(t),
            "obj_name": self.obj_name, "text": self.instruction,
        }

    def save(self, path: str | Path) -> Path:
        """Write one ``.npz`` (arrays plus JSON metadata); :meth:`load` reads it back."""
        from dechoi_ros.io_safety import atomic_savez

        path = Path(path)
        arrays = {k: getattr(self, k) for k in _ARRAYS if getattr(self, k) is not None}
        header = {"format": NPZ_FORMAT, "instruction": self.instruction, "obj_name": self.obj_name,
                  "gender": self.gender, "fps": int(self.fps), "metadata": self.metadata}
        return atomic_savez(path, compressed=True, header=np.array(json.dumps(header, default=_json_default)),
                            **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "Interaction":
        path = Path(path)
        if not path.is_file():
            raise DechoiError(f"interaction file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data["header"]))
                arrays = {k: data[k] for k in _ARRAYS if k in data.files}
        except Exception as err:  # truncated zip (BadZipFile, EOFError), bad JSON, missing keys...
            raise DechoiError(f"cannot read interaction file {path}: {type(err).__name__}: "
                              f"{str(err).splitlines()[0] if str(err) else ''}") from None
        if not isinstance(header, dict):
            raise DechoiError(f"{path} is not a dechoi interaction file (no header)")
        if header.get("format") != NPZ_FORMAT:
            raise DechoiError(f"{path} is not a dechoi interaction file (format {header.get('format')!r})")
        try:
            return cls(instruction=header["instruction"], obj_name=header["obj_name"], gender=header["gender"],
                       fps=header["fps"], metadata=header["metadata"], **arrays)
        except (KeyError, TypeError, ValueError) as err:
            raise DechoiError(f"{path}: malformed interaction file ({type(err).__name__}: {err})") from None

    def export_glb(self, path: str | Path, key_frames: int | list[int] = 5, body_model=None) -> Path:
        """A glTF binary scene that any viewer opens: the body mesh and the object at key frames, and the paths.

        glTF skinning or morph animation of a 10k-vertex body is not something trimesh writes, so the
        motion is shown as ``key_frames`` static snapshots (evenly spaced, or the given frame indices),
        one node per snapshot named ``body_fNNN`` / ``object_fNNN``, coloured from blue (start) to red (end),
        plus the TG paths as point clouds (``object_path``, ``root_path``). Axes are the world's (z up).
        """
        from dechoi_ros.io_safety import atomic_write_bytes

        path = Path(path)
        frames = (np.linspace(0, self.num_frames - 1, int(key_frames)).round().astype(int).tolist()
                  if isinstance(key_frames, (int, np.integer)) else [int(f) for f in key_frames])
        verts = self.body_vertices(frames, body_model=body_model)
        faces = self.body_faces(body_model=body_model)
        scene = trimesh.Scene()
        for i, frame in enumerate(frames):
            tone = i / max(1, len(frames) - 1)
            color = np.array([60 + 180 * tone, 90, 220 - 160 * tone, 255], dtype=np.uint8)
            body = trimesh.Trimesh(verts[i], faces, process=False)
            body.visual.face_colors = color
            scene.add_geometry(body, node_name=f"body_f{frame:03d}", geom_name=f"body_f{frame:03d}")
            obj = self.object_mesh(frame)
            obj.visual.face_colors = np.array([200, 160, 60, 255], dtype=np.uint8)
            scene.add_geometry(obj, node_name=f"object_f{frame:03d}", geom_name=f"object_f{frame:03d}")
        for name, points, color in (("object_path", self.tg_object_path, (230, 120, 20, 255)),
                                    ("root_path", self.tg_root_path, (30, 160, 60, 255))):
            if points is not None:
                cloud = trimesh.PointCloud(points, colors=np.tile(np.array(color, np.uint8), (len(points), 1)))
                scene.add_geometry(cloud, node_name=name, geom_name=name)
        scene.metadata["instruction"] = self.instruction
        return atomic_write_bytes(path, scene.export(file_type="glb"))


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.generic,)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")
