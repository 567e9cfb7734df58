"""The body model: a real SMPL-X file when the user has one, else the shipped mannequin.

Both are run by the unmodified ``smplx`` package. The adapter turns the
FullBodyManipulation parameters (betas, root_orient, pose_body, trans) into
our 24 joints (``skeleton.SMPLX_JOINT_INDEX``) and the mesh vertices, and
relates them to the FK of ``kinematics`` via the DESIGN relation
``trans = pelvis position + trans2joint`` with ``trans2joint = -rest pelvis``.
Frames are the model frame of the file (the body-model ``transl`` adds on top).
"""
from __future__ import annotations

import os
import pickle
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dechoi_ros.body.kinematics import forward_kinematics, smplx_params_to_local
from dechoi_ros.body.skeleton import NUM_JOINTS, PARENTS, SMPLX_JOINT_INDEX
from dechoi_ros.body.vertex_sets import VERTEX_SET_NAMES, vertex_sets_from_weights
from dechoi_ros.errors import BodyModelError
from dechoi_ros.settings import SMPLX_MODEL_ENV

#: Betas carried by every record (FullBodyManipulation uses 16).
NUM_BETAS = 16
#: Keys smplx.SMPLX needs from a model file.
REQUIRED_KEYS = (
    "v_template", "f", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table",
    "hands_componentsl", "hands_componentsr", "hands_meanl", "hands_meanr", "lmk_faces_idx", "lmk_bary_coords",
)
#: smplx indexes vertices up to 9929 for its extra joints.
MIN_VERTICES = 9930
_VERTEX_SET_PREFIX = "vertex_set_"


@dataclass
class BodyOutput:
    """Body-model output: joints (T, 24, 3) and optionally vertices (T, V, 3) (numpy or torch)."""

    joints: np.ndarray | torch.Tensor
    vertices: np.ndarray | torch.Tensor | None = None


def rest_offsets_from_joints(rest_joints: np.ndarray) -> np.ndarray:
    """Parent-relative rest offsets (24, 3); row 0 is the rest pelvis position (FullBodyManipulation)."""
    rest = np.asarray(rest_joints, dtype=np.float64)
    offsets = rest.copy()
    offsets[1:] = rest[1:] - rest[list(PARENTS[1:])]
    return offsets.astype(np.float32)


def trans2joint_from_joints(rest_joints: np.ndarray) -> np.ndarray:
    """``trans2joint`` (3,): body-model transl minus pelvis position, i.e. minus the rest pelvis."""
    return (-np.asarray(rest_joints, dtype=np.float64)[0]).astype(np.float32)


def mannequin_path() -> Path:
    """The shipped procedural mannequin (SMPL-X format)."""
    from dechoi_ros.body.mannequin import MANNEQUIN_PATH

    return MANNEQUIN_PATH


def _resolve(path: str | Path | None, gender: str) -> tuple[Path, bool]:
    """The model file to load and whether it is the shipped mannequin."""
    if path is None:
        env = os.environ.get(SMPLX_MODEL_ENV)
        if env:
            path = env
    if path is None:
        return mannequin_path(), True
    p = Path(path).expanduser()
    if p.is_dir():
        for ext in ("npz", "pkl"):
            cand = p / f"SMPLX_{gender.upper()}.{ext}"
            if cand.exists():
                return cand, False
        raise BodyModelError(f"{p}: no SMPLX_{gender.upper()}.npz or .pkl in this folder")
    return p, p.resolve() == mannequin_path().resolve()


#: Set to 1 to load SMPL-X ``.pkl`` files (pickles: loading one can run code). The ``.npz`` needs no opt-in.
ALLOW_PICKLE_ENV = "DECHOI_ALLOW_PICKLE"


def _safe_npz_for_smplx(path: Path, arrays: dict, object_keys: list[str]) -> Path:
    """``path`` itself when it holds no pickled (object) arrays, else a numeric-only copy in the cache.

    smplx opens the file again with ``allow_pickle=True``; that only unpickles object members, so a file
    (or copy) without any is safe to hand it.
    """
    if not object_keys:
        return path
    from dechoi_ros.io_safety import atomic_savez, file_digest
    from dechoi_ros.settings import cache_dir

    copy = cache_dir() / "body_models" / f"{file_digest(path).split(':', 1)[1][:24]}_{path.stem}.npz"
    if not copy.is_file():
        atomic_savez(copy, **arrays)
    return copy


def _read_arrays(path: Path) -> dict:
    """The model file's arrays, or a one-line BodyModelError.

    ``.npz`` files load with ``allow_pickle=False`` (members that are pickled objects are skipped: smplx needs
    none of them); ``.pkl`` files are pickles and load only with ``$DECHOI_ALLOW_PICKLE=1``.
    """
    if not path.exists():
        raise BodyModelError(f"{path}: body-model file not found")
    ext = path.suffix.lower()
    object_keys: list[str] = []
    try:
        if ext == ".npz":
            arrays = {}
            with np.load(path, allow_pickle=False) as data:
                for k in data.files:
                    try:
                        arrays[k] = data[k]
                    except ValueError:  # "Object arrays cannot be loaded when allow_pickle=False"
                        object_keys.append(k)
        elif ext == ".pkl":
            if os.environ.get(ALLOW_PICKLE_ENV) != "1":
                raise BodyModelError(f"{path}: a .pkl body model is a pickle, which can run code when loaded; use "
                                     f"the SMPLX_*.npz of the same release, or set {ALLOW_PICKLE_ENV}=1 if you "
                                     f"trust this file")
            with open(path, "rb") as fh:
                arrays = dict(pickle.load(fh, encoding="latin1"))
        else:
            raise BodyModelError(f"{path}: unsupported body-model file type {ext!r} (expected .npz or .pkl)")
    except BodyModelError:
        raise
    except Exception as exc:  # zip/pickle errors of every kind
        raise BodyModelError(f"{path}: cannot read body-model file ({type(exc).__name__}: {exc})") from None
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        raise BodyModelError(f"{path}: not an SMPL-X model file (missing {', '.join(missing)})")
    nv = int(np.asarray(arrays["v_template"]).shape[0])
    if nv < MIN_VERTICES:
        raise BodyModelError(f"{path}: SMPL-X model needs >= {MIN_VERTICES} vertices, file has {nv}")
    nj = int(np.asarray(arrays["kintree_table"]).shape[-1])
    expected = {
        "v_template": (nv, 3), "weights": (nv, nj), "J_regressor": (nj, nv), "kintree_table": (2, nj),
        "shapedirs": (nv, 3), "posedirs": (nv, 3, (nj - 1) * 9), "f": (None, 3),
    }
    for key, shape in expected.items():
        got = tuple(getattr(arrays[key], "shape", np.shape(arrays[key])))
        if len(got) < len(shape) or any(s is not None and s != g for s, g in zip(shape, got)):
            want = "x".join("F" if s is None else str(s) for s in shape)
            raise BodyModelError(f"{path}: malformed SMPL-X array {key} of shape {got} (expected {want}...)")
    if nj != 55:
        raise BodyModelError(f"{path}: an SMPL-X model has 55 joints, this file has {nj}")
    if ext == ".npz":
        arrays["__smplx_path__"] = _safe_npz_for_smplx(path, arrays, object_keys)
    return arrays


def _tensor(x, width: int) -> torch.Tensor:
    """A float32 tensor of shape (-1, width); tensors keep their autograd graph."""
    t = x.to(torch.float32) if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x), dtype=torch.float32)
    return t.reshape(-1, width)


class BodyModel:
    """An SMPL-X body model (real or mannequin) with our 24-joint view of it."""

    _cache: dict[tuple[str, str], "BodyModel"] = {}
    _lock = threading.Lock()

    def __init__(self, path: Path, gender: str, is_mannequin: bool, arrays: dict):
        import smplx

        ext = path.suffix.lower().lstrip(".")
        load_path = arrays.pop("__smplx_path__", path)
        try:
            self.smplx = smplx.SMPLX(
                str(load_path), ext=ext, gender=gender, num_betas=NUM_BETAS, use_pca=False, flat_hand_mean=True,
                batch_size=1,
            )
            with torch.no_grad():  # one evaluation finds arrays that load but do not fit together
                smoke = self.smplx().vertices
            if not torch.isfinite(smoke).all():
                raise ValueError("the rest mesh has non-finite vertices")
        except Exception as exc:
            msg = str(exc).splitlines()[0] if str(exc) else ""
            raise BodyModelError(
                f"{path}: smplx cannot run a model from this file ({type(exc).__name__}: {msg})") from None
        self.smplx.eval()
        for p in self.smplx.parameters():
            p.requires_grad_(False)
        self.path = path
        self.gender = gender
        self.is_mannequin = is_mannequin
        self.faces = np.asarray(arrays["f"], dtype=np.int64)
        self.num_vertices = int(np.asarray(arrays["v_template"]).shape[0])
        #: betas the file really has (16 for the mannequin and SMPL-X 1.1; 10 for files with few components).
        self.model_num_betas = int(self.smplx.num_betas)
        sets = {k[len(_VERTEX_SET_PREFIX):]: np.asarray(v, dtype=np.int64)
                for k, v in arrays.items() if k.startswith(_VERTEX_SET_PREFIX)}
        if not all(n in sets for n in VERTEX_SET_NAMES):
            sets = vertex_sets_from_weights(np.asarray(arrays["weights"], dtype=np.float64))
        self.vertex_sets: dict[str, np.ndarray] = sets
        self._joint_index = torch.as_tensor(SMPLX_JOINT_INDEX, dtype=torch.long)
        self._rest_cache: dict[bytes, np.ndarray] = {}

    @property
    def num_betas(self) -> int:
        """Betas accepted by :meth:`forward` (16; extra ones are ignored by files with fewer)."""
        return NUM_BETAS

    @classmethod
    def load(cls, path: str | Path | None = None, gender: str = "neutral") -> "BodyModel":
        """``path``, else ``$DECHOI_SMPLX_MODEL``, else the shipped mannequin; cached per (file, gender).

        ``path`` may be an SMPL-X ``.npz``/``.pkl`` file or a folder holding ``SMPLX_<GENDER>.npz|pkl``.
        The mannequin is gender-neutral: asking it for another gender gives the same model.
        """
        gender = (gender or "neutral").lower()
        if gender not in ("neutral", "male", "female"):
            raise BodyModelError(f"unknown body-model gender {gender!r} (expected neutral, male or female)")
        resolved, is_mannequin = _resolve(path, gender)
        # One model per file: a file fixes the body (a folder picks SMPLX_<GENDER> above); the mannequin is neutral.
        stem = resolved.stem.upper()
        gender = "neutral" if is_mannequin else next(
            (g for g in ("female", "male", "neutral") if stem.endswith(g.upper())), gender)
        key = (str(resolved.resolve()) if resolved.exists() else str(resolved), gender)
        with cls._lock:
            if key not in cls._cache:
                arrays = _read_arrays(resolved)
                cls._cache[key] = cls(resolved, gender, is_mannequin, arrays)
            return cls._cache[key]

    # ------------------------------------------------------------------ evaluation

    def _betas(self, betas, batch: int) -> torch.Tensor:
        b = _tensor(betas, 1).reshape(-1)
        if b.numel() > NUM_BETAS:
            raise ValueError(f"betas has {b.numel()} values; at most {NUM_BETAS}")
        b = torch.nn.functional.pad(b, (0, NUM_BETAS - b.numel()))[: self.model_num_betas]
        return b[None].expand(batch, -1)

    def _run(self, betas: torch.Tensor, root_orient: torch.Tensor, pose_body: torch.Tensor,
             trans: torch.Tensor, return_vertices: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        T = root_orient.shape[0]
        zeros = lambda n: torch.zeros(T, n, dtype=torch.float32)  # noqa: E731
        out = self.smplx(
            betas=betas, global_orient=root_orient, body_pose=pose_body, transl=trans,
            left_hand_pose=zeros(45), right_hand_pose=zeros(45), jaw_pose=zeros(3), leye_pose=zeros(3),
            reye_pose=zeros(3), expression=zeros(self.smplx.num_expression_coeffs), return_verts=return_vertices,
        )
        joints = out.joints.index_select(1, self._joint_index)
        return joints, (out.vertices if return_vertices else None)

    def forward_torch(self, betas, root_orient, pose_body, trans, return_vertices: bool = True) -> BodyOutput:
        """Differentiable version of :meth:`forward` on float32 tensors (one batch, no chunking)."""
        ro, pb, tr = _tensor(root_orient, 3), _tensor(pose_body, 63), _tensor(trans, 3)
        joints, verts = self._run(self._betas(betas, ro.shape[0]), ro, pb, tr, return_vertices)
        return BodyOutput(joints=joints, vertices=verts)

    @torch.no_grad()
    def forward(self, betas, root_orient, pose_body, trans, return_vertices: bool = True,
                chunk: int = 64) -> BodyOutput:
        """Joints (T, 24, 3) float32 and vertices (T, V, 3) float32 (or None), in chunks of ``chunk`` frames."""
        ro = torch.as_tensor(np.asarray(root_orient), dtype=torch.float32).reshape(-1, 3)
        pb = torch.as_tensor(np.asarray(pose_body), dtype=torch.float32).reshape(-1, 63)
        tr = torch.as_tensor(np.asarray(trans), dtype=torch.float32).reshape(-1, 3)
        if not (ro.shape[0] == pb.shape[0] == tr.shape[0]):
            raise ValueError(f"frame counts differ: root_orient {ro.shape[0]}, "
                             f"pose_body {pb.shape[0]}, trans {tr.shape[0]}")
        T = ro.shape[0]
        if not return_vertices:  # joints only: the exact FK of the rest skeleton, much cheaper than skinning
            rest = self.rest_joints(betas)
            local = smplx_params_to_local(ro, pb)
            root = tr + torch.from_numpy(rest[0])
            pos, _ = forward_kinematics(local, root, torch.from_numpy(rest_offsets_from_joints(rest)))
            return BodyOutput(joints=pos.numpy().astype(np.float32), vertices=None)
        joints = np.empty((T, NUM_JOINTS, 3), dtype=np.float32)
        verts = np.empty((T, self.num_vertices, 3), dtype=np.float32) if return_vertices else None
        for s in range(0, T, chunk):
            e = min(T, s + chunk)
            j, v = self._run(self._betas(np.asarray(betas), e - s), ro[s:e], pb[s:e], tr[s:e], return_vertices)
            joints[s:e] = j.numpy()
            if verts is not None:
                verts[s:e] = v.numpy()
        return BodyOutput(joints=joints, vertices=verts)

    def rest_joints(self, betas) -> np.ndarray:
        """Our 24 joints (24, 3) at zero pose and zero transl for ``betas`` (16 or (1, 16))."""
        b = np.asarray(betas.detach().cpu() if isinstance(betas, torch.Tensor) else betas, dtype=np.float32).reshape(-1)
        key = b.tobytes()
        cached = self._rest_cache.get(key)
        if cached is None:
            zero3, zero63 = torch.zeros(1, 3), torch.zeros(1, 63)
            with torch.no_grad():
                joints, _ = self._run(self._betas(b, 1), zero3, zero63, zero3, return_vertices=False)
            cached = joints[0].numpy().copy()
            if len(self._rest_cache) > 256:
                self._rest_cache.clear()
            self._rest_cache[key] = cached
        return cached.copy()

    @torch.no_grad()
    def rest_vertices(self, betas) -> np.ndarray:
        """The shaped mesh at zero pose and zero transl: (V, 3) for betas (16,), (B, V, 3) for (B, 16)."""
        b = np.asarray(betas.detach().cpu() if isinstance(betas, torch.Tensor) else betas, dtype=np.float32)
        rows = b.reshape(-1, b.shape[-1]) if b.ndim > 1 else b[None]
        if rows.shape[-1] > NUM_BETAS:
            raise ValueError(f"betas has {rows.shape[-1]} values; at most {NUM_BETAS}")
        bt = torch.nn.functional.pad(torch.from_numpy(rows), (0, NUM_BETAS - rows.shape[-1]))[:, : self.model_num_betas]
        zero3, zero63 = torch.zeros(len(rows), 3), torch.zeros(len(rows), 63)
        _, verts = self._run(bt, zero3, zero63, zero3, return_vertices=True)
        out = verts.numpy()
        return out if b.ndim > 1 and b.shape[0] > 1 else out[0]

    def __repr__(self) -> str:
        kind = "mannequin" if self.is_mannequin else "SMPL-X"
        from dechoi_ros.settings import repo_relative

        return f"BodyModel({kind}, {repo_relative(self.path)}, gender={self.gender}, vertices={self.num_vertices})"
