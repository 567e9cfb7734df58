"""Shaded pictures of a motion: the posed body mesh and the object, depth-sorted, seen from the side.

Why not the stick figure from the front: with a camera behind the person the object
hides the body, and a skeleton drawn over a box cannot show whether the hands are on
it, under it, or in it. Here the camera looks across the line from the person to the
object (person left, object right), both meshes are drawn as Lambert-shaded triangles
in painter's order (far first, back faces culled), and both cast a shadow on the
floor, so a lifted box is a box above its own shadow.

The body is a decimated proxy of the body model's mesh (about 2,500 triangles) whose
vertices are a subset of the full mesh's, so posing it costs one body-model call and
an index. Pure numpy + PIL, no OpenGL: 60 frames of 420 px take about a second.
Hands and feet in contact with the object are drawn red.
"""
from __future__ import annotations

import textwrap
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

PROXY_TRIANGLES = 2500
OBJECT_TRIANGLES = 800
BODY_RGB = np.array([96, 130, 186], float)
CONTACT_RGB = np.array([214, 52, 43], float)
OBJECT_RGB = np.array([226, 160, 64], float)
FLOOR_RGB = (226, 226, 222)
GRID_RGB = (206, 206, 202)
SHADOW_RGB = (178, 178, 174)
BACKGROUND_RGB = (250, 250, 250)
#: the body parts whose contact is drawn red, in the order ``frame(contact=...)`` takes them
CONTACT_PARTS = ("left hand", "right hand", "left foot", "right foot")
PATH_RGB = {"object": (200, 120, 20), "root": (70, 70, 70)}


@dataclass(frozen=True)
class BodyProxy:
    """A low-polygon body: ``faces`` index ``vertex_index`` (a subset of the body model's vertices)."""

    vertex_index: np.ndarray  # (K,) indices into the full mesh
    faces: np.ndarray         # (F, 3) indices into vertex_index
    left_hand: np.ndarray     # (F,) bool: triangle belongs to the left hand
    right_hand: np.ndarray    # (F,) bool
    left_foot: np.ndarray     # (F,) bool
    right_foot: np.ndarray    # (F,) bool

    def parts(self) -> tuple[np.ndarray, ...]:
        """The triangle masks in the order of :data:`CONTACT_PARTS`."""
        return self.left_hand, self.right_hand, self.left_foot, self.right_foot


def body_proxy(body_model, triangles: int = PROXY_TRIANGLES) -> BodyProxy:
    """The decimated proxy of ``body_model``'s rest mesh (cached per model)."""
    return _body_proxy(body_model, int(triangles))


@lru_cache(maxsize=4)
def _body_proxy(body_model, triangles: int) -> BodyProxy:
    import fast_simplification
    from scipy.spatial import cKDTree

    rest = np.asarray(body_model.rest_vertices(np.zeros(body_model.num_betas)), np.float64)
    faces = np.asarray(body_model.faces, np.int64)
    reduction = max(0.0, 1.0 - triangles / len(faces))
    v, f = fast_simplification.simplify(rest.astype(np.float32), faces.astype(np.int32), target_reduction=reduction)
    _, nearest = cKDTree(rest).query(np.asarray(v, np.float64))
    index, f = np.unique(nearest, return_inverse=True)[0], np.asarray(f, np.int64)
    f = np.searchsorted(index, nearest)[f]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]  # snapping can collapse a triangle
    full = index[f]
    sets = body_model.vertex_sets

    def on(name: str) -> np.ndarray:
        return np.isin(full, sets[name]).sum(axis=1) >= 2

    return BodyProxy(index, f, on("left_hand"), on("right_hand"), on("left_foot"), on("right_foot"))


class OrthoCamera:
    """A fixed orthographic view: elevation and azimuth (degrees, matplotlib's convention), fitted to points."""

    def __init__(self, points: np.ndarray, size: tuple[int, int], elev: float = 14.0, azim: float = -90.0,
                 pad: float = 0.06):
        e, a = np.radians(elev), np.radians(azim)
        self.right = np.array([-np.sin(a), np.cos(a), 0.0])
        self.up = np.array([-np.sin(e) * np.cos(a), -np.sin(e) * np.sin(a), np.cos(e)])
        self.back = np.cross(self.right, self.up)  # towards the viewer
        uv = np.stack([points @ self.right, points @ self.up], -1)
        lo, hi = uv.min(0), uv.max(0)
        w, h = size
        self.scale = min(w / ((hi[0] - lo[0]) * (1 + 2 * pad) + 1e-6), h / ((hi[1] - lo[1]) * (1 + 2 * pad) + 1e-6))
        self.center = (lo + hi) / 2
        self.size = (w, h)

    def project(self, p: np.ndarray) -> np.ndarray:
        uv = np.stack([p @ self.right, p @ self.up], -1) - self.center
        w, h = self.size
        return np.stack([w / 2 + uv[..., 0] * self.scale, h / 2 - uv[..., 1] * self.scale], -1)

    def depth(self, p: np.ndarray) -> np.ndarray:
        """Larger is nearer the viewer."""
        return p @ self.back


def side_azimuth(root_xy: np.ndarray, object_xy: np.ndarray) -> float:
    """Azimuth (degrees) of a camera looking across the person -> object line, the person on the left.

    The line is the mean horizontal offset from the pelvis to the object over the window;
    the camera sits to its right-hand side, so screen-right points from person to object.
    """
    d = (np.asarray(object_xy, np.float64).reshape(-1, 2).mean(0)
         - np.asarray(root_xy, np.float64).reshape(-1, 2).mean(0))
    heading = np.arctan2(d[1], d[0]) if np.linalg.norm(d) > 1e-6 else 0.0
    # matplotlib's camera at azimuth a sees screen-right along (-sin a, cos a): pick a = heading - 90 deg
    return float(np.degrees(heading) - 90.0)


def _normals(tris: np.ndarray) -> np.ndarray:
    """(F, 3) unnormalised normals of triangles (F, 3, 3) by their winding."""
    return np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])


def _shade(tris: np.ndarray, light: np.ndarray, base: np.ndarray) -> np.ndarray:
    """uint8 (F, 3) Lambert colours (two-sided) of triangles with base colour (3,) or (F, 3)."""
    n = _normals(tris)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    lam = np.abs(n @ light)
    return np.clip(np.asarray(base, float) * (0.42 + 0.58 * lam)[:, None], 0, 255).astype(np.uint8)


def _subdivided(vertices: np.ndarray, faces: np.ndarray, max_faces: int = OBJECT_TRIANGLES):
    """Split a coarse object mesh (T, N, 3) until its triangles are small next to the object.

    Painter's order sorts whole triangles by their centres: a box face of two triangles
    would be drawn entirely before or after a hand resting on it.
    """
    import trimesh

    extent = float(np.ptp(vertices[0], axis=0).max())
    while len(faces) * 4 <= max_faces:
        edges = vertices[0][faces] - np.roll(vertices[0][faces], 1, axis=1)
        if np.linalg.norm(edges, axis=-1).max() < extent / 6.0:
            break
        frames = [trimesh.remesh.subdivide(v, faces) for v in vertices]
        vertices, faces = np.stack([f[0] for f in frames]), frames[0][1]
    return vertices, faces


def _facing(tris: np.ndarray, back: np.ndarray) -> np.ndarray:
    return _normals(tris) @ back > 0.0


class MotionPainter:
    """Draws frames of one motion with one camera: floor, shadows, paths, body and object meshes."""

    def __init__(self, body_vertices: np.ndarray, proxy: BodyProxy, obj_vertices: np.ndarray | None,
                 obj_faces: np.ndarray | None, root_xy: np.ndarray, size: tuple[int, int] = (480, 360),
                 paths: dict[str, np.ndarray] | None = None, elev: float = 14.0, azim: float | None = None):
        self.body = np.asarray(body_vertices, np.float64)[:, proxy.vertex_index]   # (T, K, 3)
        self.proxy = proxy
        self.obj = None if obj_vertices is None else np.asarray(obj_vertices, np.float64)
        self.obj_faces = None if obj_faces is None else np.asarray(obj_faces, np.int64)
        if self.obj is not None and self.obj_faces is not None:
            self.obj, self.obj_faces = _subdivided(self.obj, self.obj_faces)
        self.obj_closed = False
        if self.obj is not None and self.obj_faces is not None:
            import trimesh

            m = trimesh.Trimesh(self.obj[0], self.obj_faces, process=False)
            self.obj_closed = bool(m.is_watertight and m.is_winding_consistent and m.volume > 0)
        if azim is None:
            obj_xy = self.obj.mean(axis=1)[:, :2] if self.obj is not None else root_xy + np.array([1.0, 0.0])
            azim = side_azimuth(root_xy, obj_xy)
        pts = [self.body.reshape(-1, 3)]
        if self.obj is not None:
            pts.append(self.obj.reshape(-1, 3))
        pts = np.concatenate(pts)
        lo, hi = pts.min(0), pts.max(0)
        self.floor = np.array([[lo[0] - 0.4, lo[1] - 0.4, 0], [hi[0] + 0.4, lo[1] - 0.4, 0],
                               [hi[0] + 0.4, hi[1] + 0.4, 0], [lo[0] - 0.4, hi[1] + 0.4, 0]])
        self.camera = OrthoCamera(np.concatenate([pts, self.floor[:, :]]), size, elev=elev, azim=azim)
        # light from above, over the viewer's shoulder
        light = self.camera.back * 0.6 + np.array([0.0, 0.0, 1.0]) + self.camera.right * 0.3
        self.light = light / np.linalg.norm(light)
        self.paths = {k: np.asarray(v, np.float64) for k, v in (paths or {}).items() if v is not None}
        self.base = self._background()

    def _background(self):
        from PIL import Image, ImageDraw

        cam = self.camera
        img = Image.new("RGB", cam.size, BACKGROUND_RGB)
        d = ImageDraw.Draw(img)
        d.polygon([tuple(p) for p in cam.project(self.floor)], fill=FLOOR_RGB)
        (x0, y0, _), (x1, y1, _) = self.floor[0], self.floor[2]
        for x in np.arange(np.ceil(x0 / 0.5) * 0.5, x1, 0.5):
            d.line([tuple(p) for p in cam.project(np.array([[x, y0, 0], [x, y1, 0]]))], fill=GRID_RGB)
        for y in np.arange(np.ceil(y0 / 0.5) * 0.5, y1, 0.5):
            d.line([tuple(p) for p in cam.project(np.array([[x0, y, 0], [x1, y, 0]]))], fill=GRID_RGB)
        return img

    def _shadow(self, d, tris: np.ndarray) -> None:
        flat = tris.copy()
        flat[..., 2] = 0.0
        for poly in self.camera.project(flat):
            d.polygon([tuple(p) for p in poly], fill=SHADOW_RGB)

    def frame(self, t: int, contact: tuple[bool, ...] = (), label: str | None = None,
              title: str | None = None, legend: bool = True):
        """The picture (PIL image) of frame ``t``; ``contact`` flags the :data:`CONTACT_PARTS` drawn red."""
        from PIL import ImageDraw

        cam = self.camera
        img = self.base.copy()
        d = ImageDraw.Draw(img)
        body_tris = self.body[t][self.proxy.faces]
        obj_tris = self.obj[t][self.obj_faces] if self.obj is not None and self.obj_faces is not None else None
        self._shadow(d, body_tris[:: 2])
        if obj_tris is not None:
            self._shadow(d, obj_tris)
        for k, (name, path) in enumerate(self.paths.items()):
            flat = path.copy()
            flat[:, 2] = 0.0
            color = PATH_RGB.get(name.split()[0], (90, 90, 160))
            d.line([tuple(p) for p in cam.project(flat)], fill=color, width=2)
            if legend:
                d.text((6, 6 + 12 * k), name, fill=color)
        # body: back faces culled, parts red while in contact
        keep = _facing(body_tris, cam.back)
        colors = np.repeat(BODY_RGB[None], len(body_tris), 0)
        for mask, on in zip(self.proxy.parts(), contact):
            if on:
                colors[mask] = CONTACT_RGB
        tris, cols = [body_tris[keep]], [_shade(body_tris[keep], self.light, colors[keep])]
        if obj_tris is not None:
            ok = _facing(obj_tris, cam.back) if self.obj_closed else np.ones(len(obj_tris), bool)
            tris.append(obj_tris[ok])
            cols.append(_shade(obj_tris[ok], self.light, OBJECT_RGB))
        tris = np.concatenate(tris)
        cols = np.concatenate(cols)
        order = np.argsort(cam.depth(tris.mean(axis=1)))
        uv = cam.project(tris)
        for i in order:
            c = tuple(int(x) for x in cols[i])
            d.polygon([tuple(p) for p in uv[i]], fill=c, outline=c)
        w, h = cam.size
        if label:
            d.text((6, h - 30), label, fill=(30, 30, 30))
        if title:
            d.text((6, h - 16), textwrap.shorten(title, int(w / 6.2)), fill=(20, 20, 20))
        return img
