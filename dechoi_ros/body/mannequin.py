"""The procedural mannequin: an SMPL-X-format model file built by our own code.

``build_mannequin()`` returns the arrays of an SMPL-X ``.npz`` that the
unmodified ``smplx.SMPLX(path, ext='npz', num_betas=16)`` loads and runs:
template mesh (>= 9930 vertices, watertight), 55-joint kinematic tree,
skinning weights, a joint regressor, 400 shape components (the first 16 are
meaningful: height, girth, limb proportions...; the rest and the 100
expression slots are zero so smplx accepts 16 betas), zero pose correctives,
identity hand PCA and face landmarks on the head. Named vertex sets
(``vertex_set_<name>``) ride along in the same file.

Rebuild the shipped file with ``dechoi body build-mannequin --out PATH``.
The build is deterministic (no randomness; same libraries give the same arrays).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dechoi_ros.body.mannequin_shape import (
    LEFT_HAND_START, NUM_SMPLX_JOINTS, RIGHT_HAND_START, SMPLX_PARENTS, build_surface, leaf_tips55,
    rest_joints55,
)
from dechoi_ros.body.vertex_sets import vertex_sets_from_weights
from dechoi_ros.settings import ASSETS_DIR

MANNEQUIN_DIR = ASSETS_DIR / "mannequin"
MANNEQUIN_PATH = MANNEQUIN_DIR / "SMPLX_NEUTRAL.npz"
#: Shape components stored (smplx reads betas from the first 300 and expressions from 300-399).
NUM_SHAPE_COMPONENTS = 400
NUM_BETAS = 16
NUM_POSE_BASIS = (NUM_SMPLX_JOINTS - 1) * 9
VERTEX_SET_PREFIX = "vertex_set_"

#: smplx's fixed vertex indices of SMPL-X landmarks (smplx/vertex_ids.py), placed on our mesh so that
#: the extra joints smplx appends (nose, eyes, ears, finger tips, toes, heels) land where their names say.
_SMPLX_VERTEX_IDS = {
    "nose": 9120, "reye": 9929, "leye": 9448, "rear": 616, "lear": 6,
    "rthumb": 8079, "rindex": 7669, "rmiddle": 7794, "rring": 7905, "rpinky": 8022,
    "lthumb": 5361, "lindex": 4933, "lmiddle": 5058, "lring": 5169, "lpinky": 5286,
    "LBigToe": 5770, "LSmallToe": 5780, "LHeel": 8846, "RBigToe": 8463, "RSmallToe": 8474, "RHeel": 8635,
}


def _children(parents: tuple[int, ...]) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {j: [] for j in range(len(parents))}
    for j, p in enumerate(parents):
        if p >= 0:
            out[p].append(j)
    return out


#: The child whose direction is each joint's bone axis (for shape stretches).
_PRIMARY_CHILD = {0: 3, 9: 12, 15: -1, 20: 28, 21: 43}
#: Joints that carry no skin (the face joints).
_SKINLESS = (22, 23, 24)


def _bone_segments(J: np.ndarray) -> dict[int, list[tuple[np.ndarray, np.ndarray]]]:
    """Segments each joint rotates: to each child carrying skin, or to its leaf tip."""
    kids = _children(SMPLX_PARENTS)
    tips = leaf_tips55(J)
    segs: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for j in range(NUM_SMPLX_JOINTS):
        if j in _SKINLESS:
            continue
        ends = [J[c] for c in kids[j] if c not in _SKINLESS]
        if j in tips:
            ends = [tips[j]]
        segs[j] = [(J[j], e) for e in ends] or [(J[j], J[j])]
    return segs


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ba = b - a
    denom = float(ba @ ba)
    t = np.zeros(len(p)) if denom == 0 else np.clip(((p - a) @ ba) / denom, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ba), axis=-1)


def _adjacency(faces: np.ndarray, n: int):
    from scipy.sparse import coo_matrix

    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], faces[:, 1], faces[:, 2], faces[:, 0]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], faces[:, 0], faces[:, 1], faces[:, 2]])
    A = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(axis=1)).ravel()
    return A, deg


#: Smoothing iterations of the skinning weights over the mesh.
SKIN_SMOOTHING = 25


def _merge_siblings(W: np.ndarray, siblings: list[tuple[int, int, int]]) -> np.ndarray:
    """Flesh shared by two siblings (the crotch between the thighs, the webs between fingers) follows
    their parent instead: split between the siblings it would tear when they move apart."""
    W = W.copy()
    for j, a, b in siblings:
        shared = np.minimum(W[:, a], W[:, b])
        W[:, j] += 2.0 * shared
        W[:, a] -= shared
        W[:, b] -= shared
    return W


def skinning_weights(verts: np.ndarray, faces: np.ndarray, J: np.ndarray, plan) -> np.ndarray:
    """Linear-blend-skinning weights (V, 55).

    Each vertex belongs to the solid nearest to it; it may be moved by that
    solid's joint, its parent and its children, blended by the distance to
    their bones (softmax, 1.2 cm scale), then smoothed over the mesh so that
    the blends near joints are gradual and the surface stays intact under pose;
    weight shared by two siblings goes to their parent (see :func:`_merge_siblings`).
    """
    prims = plan.all()
    sdf = np.stack([p.sdf(verts) for p in prims], axis=1)
    owner = np.array([p.owner for p in prims])[np.argmin(sdf, axis=1)]
    segs = _bone_segments(J)
    dist = np.full((len(verts), NUM_SMPLX_JOINTS), np.inf)
    for j, ss in segs.items():
        dist[:, j] = np.min([_segment_distance(verts, a, b) for a, b in ss], axis=0)
    kids = _children(SMPLX_PARENTS)
    allowed = np.zeros((NUM_SMPLX_JOINTS, NUM_SMPLX_JOINTS), dtype=bool)
    for j in range(NUM_SMPLX_JOINTS):
        group = [j] + ([SMPLX_PARENTS[j]] if SMPLX_PARENTS[j] >= 0 else []) + kids[j]
        allowed[j, [g for g in group if g not in _SKINLESS]] = True
    mask = allowed[owner]
    logits = np.where(mask, -dist / 0.012, -np.inf)
    logits -= logits.max(axis=1, keepdims=True)
    W = np.exp(logits)
    W /= W.sum(axis=1, keepdims=True)
    A, deg = _adjacency(faces, len(verts))
    siblings = [(j, a, b) for j in range(NUM_SMPLX_JOINTS) for a in kids[j] for b in kids[j]
                if a < b and a not in _SKINLESS and b not in _SKINLESS]
    for _ in range(SKIN_SMOOTHING):
        W = _merge_siblings(W, siblings)
        W = 0.5 * W + 0.5 * (A @ W) / deg[:, None]
    W = _merge_siblings(W, siblings)
    W[W < 1e-3] = 0.0
    W /= W.sum(axis=1, keepdims=True)
    return W


def joint_regressor(verts: np.ndarray, faces: np.ndarray, J: np.ndarray, rays: int = 16) -> np.ndarray:
    """A non-negative regressor (55, V) whose rest output is exactly ``J``.

    Each joint is the centre of the limb's cross-section: rays leave the joint
    in opposite pairs perpendicular to its bone, and the joint is written as
    the convex combination of each pair's exit points (barycentric weights of
    the hit triangles), averaged over the pairs. When a shape direction moves
    the surface, the joint follows the flesh around it (``J = J_regressor @ v_shaped``).
    """
    import trimesh

    mesh = trimesh.Trimesh(verts, faces, process=False)
    _, axes = _bone_axes(J)
    R = np.zeros((NUM_SMPLX_JOINTS, len(verts)))
    angles = np.arange(rays // 2) * (np.pi / (rays // 2))
    for j in range(NUM_SMPLX_JOINTS):
        a = axes[j]
        u = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(a, u)
        dirs = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
        dirs = np.concatenate([dirs, -dirs])
        origins = np.repeat(J[j][None], len(dirs), axis=0)
        locs, ray_idx, tri_idx = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
        hit = {int(r): (locs[i], int(tri_idx[i])) for i, r in enumerate(ray_idx)}
        row = np.zeros(len(verts))
        pairs = 0
        for k in range(rays // 2):
            if k not in hit or k + rays // 2 not in hit:
                continue
            (p1, t1), (p2, t2) = hit[k], hit[k + rays // 2]
            span = np.linalg.norm(p1 - p2)
            s = np.linalg.norm(J[j] - p2) / span  # J = s * p1 + (1 - s) * p2
            for point, tri, weight in ((p1, t1, s), (p2, t2, 1.0 - s)):
                bary = trimesh.triangles.points_to_barycentric(verts[faces[tri]][None], point[None])[0]
                np.add.at(row, faces[tri], weight * np.clip(bary, 0.0, None))
            pairs += 1
        if pairs == 0:
            raise RuntimeError(f"joint {j} is outside the mannequin surface")
        R[j] = row / row.sum()
    return R


# ----------------------------------------------------------------------------- shape space

def _shape_specs() -> list[dict]:
    """What each of the 16 betas does, per unit (about one standard deviation)."""
    legs_upper, legs_lower = (4, 5), (7, 8)
    spine = (3, 6, 9, 12)
    arms = (18, 19, 20, 21)
    hands = tuple(range(LEFT_HAND_START, NUM_SMPLX_JOINTS)) + (20, 21)
    hand_offsets = tuple(range(LEFT_HAND_START, NUM_SMPLX_JOINTS))
    all_joints = tuple(range(NUM_SMPLX_JOINTS))
    torso = (0, 3, 6, 9)
    limbs = (1, 2, 4, 5, 16, 17, 18, 19)
    return [
        {"name": "height", "offset": {j: 0.045 for j in all_joints}, "radial": {j: 0.045 for j in all_joints}},
        {"name": "girth", "radial": {**{j: 0.10 for j in torso}, **{j: 0.07 for j in limbs}, 12: 0.05, 13: 0.06,
                                     14: 0.06, 7: 0.02, 8: 0.02, 20: 0.03, 21: 0.03}},
        {"name": "legs_vs_torso",
         "offset": {**{j: 0.05 for j in legs_upper + legs_lower}, **{j: -0.04 for j in spine}}},
        {"name": "arm_length", "offset": {j: 0.06 for j in arms}},
        {"name": "shoulder_width", "offset": {16: (0.14, 0.0, 0.0), 17: (0.14, 0.0, 0.0)}, "radial": {9: 0.03}},
        {"name": "hip_width", "offset": {1: (0.14, 0.0, 0.0), 2: (0.14, 0.0, 0.0)}, "radial": {0: 0.05}},
        {"name": "belly", "field": "belly"},
        {"name": "head_size", "offset": {15: 0.06, 22: 0.06, 23: 0.06, 24: 0.06}, "radial": {15: 0.06, 12: 0.03}},
        {"name": "torso_length", "offset": {j: 0.05 for j in spine}},
        {"name": "thigh_girth", "radial": {1: 0.09, 2: 0.09}},
        {"name": "arm_girth", "radial": {j: 0.09 for j in (16, 17, 18, 19)}},
        {"name": "neck_length", "offset": {12: 0.05, 15: 0.06}},
        {"name": "foot_length", "offset": {10: 0.08, 11: 0.08}, "radial": {}},
        {"name": "hand_size", "offset": {j: 0.07 for j in hand_offsets}, "radial": {j: 0.07 for j in hands}},
        {"name": "chest_depth", "field": "chest"},
        {"name": "shin_vs_thigh", "offset": {4: 0.05, 5: 0.05, 7: -0.05, 8: -0.05}},
    ]


SHAPE_NAMES: tuple[str, ...] = tuple(s["name"] for s in _shape_specs())


def _bone_axes(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The end point of each joint's bone (primary child or leaf tip) and its unit direction."""
    kids = _children(SMPLX_PARENTS)
    tips = leaf_tips55(J)
    ends = np.zeros_like(J)
    for j in range(NUM_SMPLX_JOINTS):
        c = _PRIMARY_CHILD.get(j)
        if j in tips:
            ends[j] = tips[j]
        elif c is not None and c >= 0:
            ends[j] = J[c]
        elif kids[j]:
            ends[j] = J[kids[j][0]]
        else:  # face joints: a short bone forward
            ends[j] = J[j] + np.array([0.0, 0.0, 0.02])
    d = ends - J
    return ends, d / np.linalg.norm(d, axis=1, keepdims=True)


def shape_direction(spec: dict, verts: np.ndarray, W: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Vertex displacement (V, 3) of one beta: per-bone affine stretch, blended by the skinning weights.

    Bone j maps its joint to ``dJ_j`` and its end to ``dEnd_j`` (stretch along
    the bone) and scales the flesh around it radially; the result is shifted
    so that the soles stay on the floor.
    """
    V = len(verts)
    if "field" in spec:
        if spec["field"] == "belly":
            weight = W[:, 3] + W[:, 6] + 0.5 * W[:, 0]
            disp = np.zeros((V, 3))
            disp[:, 2] = 0.35 * weight * np.maximum(verts[:, 2] - 0.0, 0.0)
        else:  # chest depth: scale the chest front-back about the spine
            weight = W[:, 9] + 0.5 * W[:, 6] + 0.3 * (W[:, 13] + W[:, 14])
            disp = np.zeros((V, 3))
            disp[:, 2] = 0.12 * weight * (verts[:, 2] - J[9, 2])
        return disp
    offsets = spec.get("offset", {})
    radial = spec.get("radial", {})
    dJ = np.zeros_like(J)
    for j in range(NUM_SMPLX_JOINTS):  # parents precede children in SMPLX_PARENTS
        p = SMPLX_PARENTS[j]
        base = np.zeros(3) if p < 0 else J[p]
        dJ[j] = (0.0 if p < 0 else dJ[p]) + np.asarray(offsets.get(j, 0.0)) * (J[j] - base)
    ends, axis = _bone_axes(J)
    kids = _children(SMPLX_PARENTS)
    tips = leaf_tips55(J)
    disp = np.zeros((V, 3))
    for j in range(NUM_SMPLX_JOINTS):
        if not W[:, j].any():
            continue
        c = _PRIMARY_CHILD.get(j, kids[j][0] if kids[j] else -1)
        if j in tips or c is None or c < 0:
            d_end = dJ[j] + np.asarray(offsets.get(j, 0.0)) * (ends[j] - J[j])
        else:
            d_end = dJ[c]
        L = np.linalg.norm(ends[j] - J[j])
        a = axis[j]
        G = np.outer(d_end - dJ[j], a) / L + radial.get(j, 0.0) * (np.eye(3) - np.outer(a, a))
        disp += W[:, j:j + 1] * (dJ[j] + (verts - J[j]) @ G.T)
    sole = verts[:, 1] < 0.01
    disp[:, 1] -= disp[sole, 1].mean()
    return disp


def shape_directions(verts: np.ndarray, W: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Shape directions (V, 3, 400): the 16 betas of :data:`SHAPE_NAMES`, the rest zero."""
    dirs = np.zeros((len(verts), 3, NUM_SHAPE_COMPONENTS), dtype=np.float32)
    for k, spec in enumerate(_shape_specs()):
        dirs[:, :, k] = shape_direction(spec, verts, W, J)
    return dirs


# ----------------------------------------------------------------------------- assembly


def _landmark_vertex(verts: np.ndarray, name: str, W: np.ndarray, J: np.ndarray) -> int:
    """The vertex that best represents an SMPL-X landmark name."""
    tips = leaf_tips55(J)
    fingers = {"index": 0, "middle": 1, "pinky": 2, "ring": 3, "thumb": 4}
    head = W[:, 15] > 0.5
    if name == "nose":
        score = np.where(head, verts[:, 2], -np.inf)
        return int(np.argmax(score))
    if name in ("leye", "reye"):
        target = J[23] if name == "leye" else J[24]
        return int(np.argmin(np.where(head, np.linalg.norm(verts - target, axis=1), np.inf)))
    if name in ("lear", "rear"):
        sx = 1.0 if name == "lear" else -1.0
        return int(np.argmax(np.where(head & (np.abs(verts[:, 1] - 1.60) < 0.02), sx * verts[:, 0], -np.inf)))
    if name[1:] in fingers:
        start = LEFT_HAND_START if name[0] == "l" else RIGHT_HAND_START
        tip = tips[start + 3 * fingers[name[1:]] + 2]
        return int(np.argmin(np.linalg.norm(verts - tip, axis=1)))
    side = 1.0 if name[0] == "L" else -1.0
    foot = (side * verts[:, 0] > 0.03) & (verts[:, 1] < 0.06)
    if name.endswith("Heel"):
        return int(np.argmax(np.where(foot, -verts[:, 2], -np.inf)))
    toe_tip = tips[10] * np.array([side, 1.0, 1.0])
    if name.endswith("BigToe"):
        target = toe_tip + np.array([-side * 0.02, 0.0, 0.0])
    else:
        target = toe_tip + np.array([side * 0.03, 0.0, -0.03])
    return int(np.argmin(np.where(foot, np.linalg.norm(verts - target, axis=1), np.inf)))


def _landmark_permutation(verts: np.ndarray, W: np.ndarray, J: np.ndarray) -> np.ndarray:
    """A vertex order that puts each SMPL-X landmark vertex at smplx's fixed index."""
    perm = np.arange(len(verts))  # perm[new_index] = old_index
    for name, new_idx in _SMPLX_VERTEX_IDS.items():
        old = _landmark_vertex(verts, name, W, J)
        pos = int(np.nonzero(perm == old)[0][0])
        perm[pos], perm[new_idx] = perm[new_idx], perm[pos]
    return perm


def _face_landmarks(verts: np.ndarray, faces: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """51 static face landmarks (faces on the front of the head, barycentric centres)."""
    centres = verts[faces].mean(axis=1)
    head = (W[faces, 15].min(axis=1) > 0.5) & (centres[:, 2] > 0.04) & (centres[:, 1] > 1.54)
    cand = np.nonzero(head)[0]
    order = cand[np.lexsort((centres[cand, 0], centres[cand, 1]))]
    pick = order[np.linspace(0, len(order) - 1, 51).round().astype(int)]
    return pick.astype(np.int64), np.full((51, 3), 1.0 / 3.0, dtype=np.float32)


def build_mannequin() -> dict[str, np.ndarray]:
    """All arrays of the mannequin's SMPL-X npz (deterministic)."""
    J = rest_joints55()
    verts, faces, plan = build_surface(J)
    W = skinning_weights(verts, faces, J, plan)
    perm = _landmark_permutation(verts, W, J)
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(perm))
    verts, W, faces = verts[perm], W[perm], inverse[faces]
    R = joint_regressor(verts, faces, J)
    shapedirs = shape_directions(verts, W, J)
    lmk_faces, lmk_bary = _face_landmarks(verts, faces, W)
    dyn_faces = np.tile(lmk_faces[:17][None], (79, 1))
    dyn_bary = np.tile(lmk_bary[:17][None], (79, 1, 1))
    parents = np.array(SMPLX_PARENTS, dtype=np.int64)
    parents[0] = 4294967295  # as in the official files; smplx resets the root's parent to -1
    data = {
        "v_template": verts.astype(np.float32),
        "f": faces.astype(np.uint32),
        "J_regressor": R.astype(np.float32),
        "weights": W.astype(np.float32),
        "kintree_table": np.stack([parents, np.arange(NUM_SMPLX_JOINTS, dtype=np.int64)]),
        "shapedirs": shapedirs,
        "posedirs": np.zeros((len(verts), 3, NUM_POSE_BASIS), dtype=np.float32),
        "hands_componentsl": np.eye(45, dtype=np.float32),
        "hands_componentsr": np.eye(45, dtype=np.float32),
        "hands_meanl": np.zeros(45, dtype=np.float32),
        "hands_meanr": np.zeros(45, dtype=np.float32),
        "lmk_faces_idx": lmk_faces,
        "lmk_bary_coords": lmk_bary,
        "dynamic_lmk_faces_idx": dyn_faces,
        "dynamic_lmk_bary_coords": dyn_bary,
        "shape_names": np.array(SHAPE_NAMES),
    }
    for name, idx in vertex_sets_from_weights(W).items():
        data[VERTEX_SET_PREFIX + name] = idx
    return data


def save_mannequin(path: str | Path) -> Path:
    """Build the mannequin and write it as a compressed npz (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **build_mannequin())
    return path
