"""The mannequin's rest skeleton (55 SMPL-X joints) and its surface.

The surface is the zero level set of a signed distance field built from
tapered capsules, ellipsoids and rounded boxes placed along an SMPL-X rest
(T-pose) skeleton: model frame y up, the body facing +z, its left side at +x,
the soles on y = 0, about 1.70 m tall. Limbs blend smoothly into the torso
(polynomial smooth-min) but not into each other, so the legs and fingers stay
separate. The body is meshed at a coarse voxel size, each hand at a fine one
(fingers are thin), each mesh is decimated with quadric simplification and the
three are united with an exact boolean (manifold3d) into one watertight mesh.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: SMPL-X kinematic tree (55 joints: body 0-21, jaw 22, eyes 23-24, left hand 25-39, right hand 40-54).
SMPLX_PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
    20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38,
    21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53,
)
NUM_SMPLX_JOINTS = 55
#: Order of the five fingers inside each SMPL-X hand block (three joints each).
FINGER_ORDER = ("index", "middle", "pinky", "ring", "thumb")
LEFT_HAND_START, RIGHT_HAND_START = 25, 40

# Hand layout of the left hand relative to the wrist (palm down, fingers along +x, thumb towards +z).
_KNUCKLES = {  # base offset from the wrist, fan angle (deg, towards +z), phalanx lengths incl. tip, radii base/tip
    "index": ((0.088, -0.001, 0.025), 7.0, (0.040, 0.024, 0.021), (0.0088, 0.0074)),
    "middle": ((0.093, 0.000, 0.005), 0.0, (0.045, 0.028, 0.022), (0.0090, 0.0076)),
    "ring": ((0.087, -0.002, -0.015), -7.0, (0.042, 0.026, 0.021), (0.0085, 0.0071)),
    "pinky": ((0.077, -0.005, -0.033), -15.0, (0.032, 0.020, 0.018), (0.0076, 0.0064)),
}
_THUMB_BASE = (0.022, -0.014, 0.024)
_THUMB_DIR = (0.62, -0.22, 0.75)
_THUMB_LENGTHS = (0.036, 0.032, 0.026)
_THUMB_RADII = (0.0115, 0.0086)


def _finger_dir(angle_deg: float) -> np.ndarray:
    a = np.deg2rad(angle_deg)
    return np.array([np.cos(a), 0.0, np.sin(a)])


def _left_hand_joints(wrist: np.ndarray) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """Positions of the 15 left-hand joints and the tip point beyond each third joint."""
    joints: dict[int, np.ndarray] = {}
    tips: dict[int, np.ndarray] = {}
    for k, name in enumerate(FINGER_ORDER):
        first = LEFT_HAND_START + 3 * k
        if name == "thumb":
            base, direction, lengths = np.array(_THUMB_BASE), np.array(_THUMB_DIR), _THUMB_LENGTHS
            direction = direction / np.linalg.norm(direction)
        else:
            base, angle, lengths, _ = _KNUCKLES[name]
            base, direction = np.array(base), _finger_dir(angle)
        p = wrist + base
        for i in range(3):
            joints[first + i] = p.copy()
            p = p + lengths[i] * direction
        tips[first + 2] = p
    return joints, tips


def _mirror(p: np.ndarray) -> np.ndarray:
    return p * np.array([-1.0, 1.0, 1.0])


def rest_joints55() -> np.ndarray:
    """The 55 SMPL-X joints of the mannequin at rest (T-pose), metres, model frame."""
    left = {
        1: (0.088, 0.860, -0.005), 4: (0.095, 0.500, 0.005), 7: (0.100, 0.085, -0.030),
        10: (0.110, 0.025, 0.095), 13: (0.070, 1.385, -0.015), 16: (0.175, 1.410, -0.025),
        18: (0.435, 1.410, -0.040), 20: (0.680, 1.410, -0.030), 23: (0.032, 1.625, 0.085),
    }
    right = {1: 2, 4: 5, 7: 8, 10: 11, 13: 14, 16: 17, 18: 19, 20: 21, 23: 24}
    centre = {0: (0, 0.940, 0.0), 3: (0, 1.045, -0.020), 6: (0, 1.175, -0.010), 9: (0, 1.235, 0.0),
              12: (0, 1.470, -0.020), 15: (0, 1.550, 0.0), 22: (0, 1.545, 0.035)}
    J = np.zeros((NUM_SMPLX_JOINTS, 3))
    for j, p in centre.items():
        J[j] = p
    for j, p in left.items():
        J[j] = p
        J[right[j]] = _mirror(np.array(p))
    hand, _ = _left_hand_joints(J[20])
    for j, p in hand.items():
        J[j] = p
        J[j + (RIGHT_HAND_START - LEFT_HAND_START)] = _mirror(p)
    return J


def leaf_tips55(J: np.ndarray) -> dict[int, np.ndarray]:
    """End points of the bones of joints without a mesh child (finger ends, toes, head top)."""
    _, tips = _left_hand_joints(J[20])
    out: dict[int, np.ndarray] = {}
    for j, p in tips.items():
        out[j] = p
        out[j + (RIGHT_HAND_START - LEFT_HAND_START)] = _mirror(p)
    out[10] = np.array([0.115, 0.02, 0.19])
    out[11] = _mirror(out[10])
    out[15] = np.array([0.0, 1.705, 0.015])
    return out


# ----------------------------------------------------------------------------- SDF primitives


@dataclass(frozen=True)
class Primitive:
    """One solid: a tapered capsule, an ellipsoid or a rounded box, owned by the joint that moves it."""

    kind: str  # "cone", "ellipsoid", "box"
    owner: int
    a: tuple[float, float, float]
    b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    r: tuple[float, float] = (0.0, 0.0)
    squash: tuple[float, float, float] = (1.0, 1.0, 1.0)  # anisotropic scale about `a` (cones)
    floor: bool = False  # clip at y = 0 (flat soles)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        a = np.asarray(self.a, dtype=p.dtype)
        if self.kind == "ellipsoid":
            radii = np.asarray(self.b, dtype=p.dtype)
            q = (p - a) / radii
            d = (np.linalg.norm(q, axis=-1) - 1.0) * radii.min()
        elif self.kind == "box":
            half = np.asarray(self.b, dtype=p.dtype)
            q = np.abs(p - a) - half
            d = np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0) - self.r[0]
        else:
            s = np.asarray(self.squash, dtype=p.dtype)
            q = a + (p - a) / s
            d = _round_cone(q, a, np.asarray(self.b, dtype=p.dtype), self.r[0], self.r[1]) * s.min()
        if self.floor:
            d = np.maximum(d, -p[..., 1])
        return d


def _round_cone(p: np.ndarray, a: np.ndarray, b: np.ndarray, r1: float, r2: float) -> np.ndarray:
    """Distance-like field of a capsule from a (radius r1) to b (radius r2), linearly tapered."""
    ba = b - a
    t = np.clip(((p - a) @ ba) / (ba @ ba), 0.0, 1.0)
    closest = a + t[..., None] * ba
    return np.linalg.norm(p - closest, axis=-1) - (r1 + (r2 - r1) * t)


def smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (blend radius k)."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


@dataclass
class BodyPlan:
    """The solids of the mannequin grouped for blending: torso, limbs, and the two hands."""

    torso: list[Primitive] = field(default_factory=list)
    limbs: list[list[Primitive]] = field(default_factory=list)
    hands: list[list[list[Primitive]]] = field(default_factory=list)  # per hand: palm group, then fingers

    def all(self) -> list[Primitive]:
        out = list(self.torso)
        for g in self.limbs:
            out += g
        for hand in self.hands:
            for g in hand:
                out += g
        return out


def _t(p) -> tuple[float, float, float]:
    return tuple(float(x) for x in p)


def body_plan(J: np.ndarray) -> BodyPlan:
    """Place the solids on the rest skeleton ``J`` (55, 3)."""
    plan = BodyPlan()
    E = lambda c, r, o: Primitive("ellipsoid", o, _t(c), _t(r))  # noqa: E731
    C = lambda a, b, r1, r2, o, **kw: Primitive("cone", o, _t(a), _t(b), (r1, r2), **kw)  # noqa: E731
    plan.torso = [
        E((0, 0.905, -0.012), (0.160, 0.115, 0.112), 0),
        E((0.068, 0.865, -0.052), (0.085, 0.095, 0.082), 0),
        E((-0.068, 0.865, -0.052), (0.085, 0.095, 0.082), 0),
        E((0, 1.060, -0.002), (0.142, 0.130, 0.104), 3),
        E((0, 1.180, 0.000), (0.150, 0.120, 0.110), 6),
        E((0, 1.290, -0.004), (0.168, 0.125, 0.114), 9),
        E((0, 1.305, 0.040), (0.130, 0.080, 0.080), 9),
        C((0.045, 1.385, -0.025), (0.165, 1.400, -0.028), 0.058, 0.054, 13),
        C((-0.045, 1.385, -0.025), (-0.165, 1.400, -0.028), 0.058, 0.054, 14),
        C((0, 1.390, -0.022), (0, 1.560, 0.000), 0.056, 0.050, 12),
        E((0, 1.600, 0.015), (0.077, 0.105, 0.096), 15),
        E((0, 1.542, 0.045), (0.056, 0.045, 0.058), 15),
        E((0, 1.598, 0.102), (0.013, 0.024, 0.020), 15),
        E((0.076, 1.600, 0.008), (0.010, 0.026, 0.016), 15),
        E((-0.076, 1.600, 0.008), (0.010, 0.026, 0.016), 15),
    ]
    for side in (0, 1):
        hip, knee, ankle, foot = (1, 4, 7, 10) if side == 0 else (2, 5, 8, 11)
        shoulder, elbow, wrist = (16, 18, 20) if side == 0 else (17, 19, 21)
        sx = 1.0 if side == 0 else -1.0
        tip = leaf_tips55(J)[foot]
        plan.limbs.append([
            C(J[hip] + (0.004 * sx, 0.02, -0.01), J[knee], 0.078, 0.052, hip),
            C(J[knee], J[ankle], 0.049, 0.035, knee),
            E(J[knee] * (1, 0, 1) + (0.002 * sx, 0.36, -0.028), (0.050, 0.105, 0.052), knee),
            C((J[ankle][0], 0.045, -0.060), (J[foot][0], 0.030, J[foot][2]), 0.040, 0.036, ankle,
              squash=(1.0, 0.8, 1.0), floor=True),
            C(J[foot], tip + (0, 0.005, 0), 0.034, 0.022, foot, squash=(1.0, 0.75, 1.0), floor=True),
        ])
        plan.limbs.append([
            E(J[shoulder] + (0.0, -0.005, 0.0), (0.068, 0.062, 0.062), shoulder),
            C(J[shoulder], J[elbow], 0.052, 0.040, shoulder),
            C(J[elbow], J[wrist] - (0.04 * sx, 0, 0), 0.040, 0.031, elbow, squash=(1.0, 0.85, 1.0)),
        ])
        plan.hands.append(_hand_plan(J, side))
    return plan


def _hand_plan(J: np.ndarray, side: int) -> list[list[Primitive]]:
    """Palm (with a forearm stub that sinks into the body's forearm) and five fingers."""
    sx = 1.0 if side == 0 else -1.0
    wrist, elbow = (20, 18) if side == 0 else (21, 19)
    start = LEFT_HAND_START if side == 0 else RIGHT_HAND_START
    tips = leaf_tips55(J)
    W = J[wrist]
    stub_a = W - (0.08 * sx, 0, 0)
    # The body's forearm cone narrows from 0.040 at the elbow to 0.031 at its end; the stub stays 1.5 mm inside it.
    arm = np.linalg.norm(J[wrist] - J[elbow]) - 0.04
    r_at = lambda x: 0.040 + (0.031 - 0.040) * x / arm - 0.0015  # noqa: E731
    stub = Primitive("cone", elbow, _t(stub_a), _t(W - (0.005 * sx, 0, 0)), (r_at(arm - 0.04), 0.028),
                     squash=(1.0, 0.85, 1.0))
    palm = Primitive("box", wrist, _t(W + (0.050 * sx, -0.003, -0.003)), (0.040, 0.010, 0.037), (0.009, 0.0))
    groups: list[list[Primitive]] = [[stub, palm]]
    for k, name in enumerate(FINGER_ORDER):
        first = start + 3 * k
        radii = _THUMB_RADII if name == "thumb" else _KNUCKLES[name][3]
        pts = [J[first], J[first + 1], J[first + 2], tips[first + 2]]
        seg_r = np.linspace(radii[0], radii[1], 4)
        finger = []
        for i in range(3):
            finger.append(Primitive("cone", first + i, _t(pts[i]), _t(pts[i + 1]), (seg_r[i], seg_r[i + 1]),
                                    squash=(1.0, 0.85, 1.0)))
        if name == "thumb":  # the thenar pad joins the thumb to the palm
            finger.insert(0, Primitive("ellipsoid", first, _t(W + (0.035 * sx, -0.010, 0.018)), (0.030, 0.014, 0.020)))
        groups.append(finger)
    return groups


def _group_sdf(prims: list[Primitive], p: np.ndarray, k: float) -> np.ndarray:
    d = prims[0].sdf(p)
    for prim in prims[1:]:
        d = smooth_min(d, prim.sdf(p), k)
    return d


def body_sdf(plan: BodyPlan, p: np.ndarray) -> np.ndarray:
    """SDF of torso + limbs (without hands): each limb blends into the torso, limbs do not blend together."""
    torso = _group_sdf(plan.torso, p, 0.03)
    d = torso
    for limb in plan.limbs:
        d = np.minimum(d, smooth_min(torso, _group_sdf(limb, p, 0.02), 0.025))
    return d


def hand_sdf(hand: list[list[Primitive]], p: np.ndarray) -> np.ndarray:
    """SDF of one hand: each finger blends into the palm, fingers do not blend together."""
    palm = _group_sdf(hand[0], p, 0.012)
    d = palm
    for finger in hand[1:]:
        k = 0.012 if finger[0].kind == "ellipsoid" else 0.006
        d = np.minimum(d, smooth_min(palm, _group_sdf(finger, p, 0.004), k))
    return d


def _banded_grid(fn, axes: list[np.ndarray], coarse: int = 4) -> np.ndarray:
    """Sample ``fn`` on the grid ``axes``, exactly only near the surface.

    The field is first sampled every ``coarse`` voxels; fine samples farther
    from the surface than the coarse cell diagonal keep the interpolated value
    (their sign is right, which is all marching cubes needs there).
    """
    from scipy.ndimage import map_coordinates

    shape = tuple(len(a) for a in axes)
    coarse_axes = [a[::coarse] if (len(a) - 1) % coarse == 0 else np.append(a[::coarse], a[-1]) for a in axes]
    cgrid = np.stack(np.meshgrid(*coarse_axes, indexing="ij"), axis=-1)
    cvals = fn(cgrid.reshape(-1, 3)).reshape(cgrid.shape[:3])
    coords = [np.interp(a, ca, np.arange(len(ca))) for a, ca in zip(axes, coarse_axes)]
    mesh_idx = np.meshgrid(*coords, indexing="ij")
    values = map_coordinates(cvals, mesh_idx, order=1).astype(np.float32)
    step = max(float(ca[1] - ca[0]) for ca in coarse_axes)
    near = np.abs(values) < 2.0 * step
    idx = np.nonzero(near)
    pts = np.stack([axes[i][idx[i]] for i in range(3)], axis=-1)
    values[idx] = fn(pts)
    return values.reshape(shape)


def _grid_mesh(fn, lo: np.ndarray, hi: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    from skimage.measure import marching_cubes

    axes = [np.arange(lo[i], hi[i] + voxel, voxel, dtype=np.float32) for i in range(3)]
    values = _banded_grid(fn, axes)
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=(voxel,) * 3, allow_degenerate=False)
    verts = verts + lo[None, :]
    return verts.astype(np.float64), faces.astype(np.int64)


def _decimate(verts: np.ndarray, faces: np.ndarray, target_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    import fast_simplification

    reduction = 1.0 - target_vertices / len(verts)
    if reduction <= 0:
        return verts, faces
    v, f = fast_simplification.simplify(verts.astype(np.float32), faces.astype(np.int32), target_reduction=reduction)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def _to_manifold(verts: np.ndarray, faces: np.ndarray):
    import manifold3d

    mesh = manifold3d.Mesh(vert_properties=np.ascontiguousarray(verts, dtype=np.float32),
                           tri_verts=np.ascontiguousarray(faces, dtype=np.uint32))
    m = manifold3d.Manifold(mesh)
    if m.status() != manifold3d.Error.NoError:
        raise RuntimeError(f"mannequin part is not a manifold mesh: {m.status()}")
    return m


def build_surface(J: np.ndarray, body_voxel: float = 0.014, hand_voxel: float = 0.0022,
                  hand_vertices: int = 1000) -> tuple[np.ndarray, np.ndarray, BodyPlan]:
    """Mesh the mannequin at rest: (vertices (V, 3), faces (F, 3), the plan of solids).

    The body is meshed directly at ``body_voxel`` on a grid symmetric about
    x = 0 (so both sides get the same density); the hands need a finer grid and
    are decimated to ``hand_vertices`` each.
    """
    import trimesh

    plan = body_plan(J)
    n = int(np.ceil(0.70 / body_voxel))
    lo, hi = np.array([-n * body_voxel, -0.01, -0.16]), np.array([n * body_voxel, 1.72, 0.23])
    bv, bf = _grid_mesh(lambda p: body_sdf(plan, p), lo, hi, body_voxel)
    union = _to_manifold(bv, bf)
    # The right hand is the mirror image of the left one (the plan is symmetric).
    W = J[20]
    hlo = np.array([W[0] - 0.13, W[1] - 0.075, W[2] - 0.07])
    hhi = np.array([W[0] + 0.24, W[1] + 0.03, W[2] + 0.13])
    hv, hf = _grid_mesh(lambda p: hand_sdf(plan.hands[0], p), hlo, hhi, hand_voxel)
    hv, hf = _decimate(hv, hf, hand_vertices)
    union = union + _to_manifold(hv, hf) + _to_manifold(hv * np.array([-1.0, 1.0, 1.0]), hf[:, ::-1])
    out = union.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties[:, :3], dtype=np.float64),
                           np.asarray(out.tri_verts, dtype=np.int64), process=True)
    trimesh.smoothing.filter_taubin(mesh, lamb=0.5, nu=-0.53, iterations=4)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces), plan
