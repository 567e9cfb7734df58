"""trimesh.Trimesh <-> shape_msgs/Mesh (the ``object_mesh`` topic: an unseen object's geometry).

The mesh is in the object's own frame (metres), as a catalog mesh: the pose
topics then place that frame in the world.  Reading is defensive because the
mesh feeds the BPS encoder and the SDF: it must have triangles, finite
vertices, indices in range, at most ``max_vertices`` vertices, and a sensible
size (larger than 1 mm, a bounding box of at most 10 m a side), so a mesh in
millimetres or a single point is refused rather than synthesized around.
The trimesh is built with ``process=False``: vertices and faces stay exactly
as sent (no merging or reordering), so indices keep their meaning.
"""
from __future__ import annotations

import numpy as np
import trimesh
from geometry_msgs.msg import Point
from shape_msgs.msg import Mesh, MeshTriangle

from dechoi_ros.errors import MessageError
from msg_adapters.stamps import finite_array

MIN_EXTENT = 1e-3   # m: every vertex within this of the others is a point, not an object
MAX_EXTENT = 10.0   # m: a bigger bounding box is a room or a mesh in the wrong unit


def _check_geometry(vertices: np.ndarray, faces: np.ndarray, field: str, max_vertices: int | None) -> None:
    if max_vertices is not None and len(vertices) > max_vertices:
        raise MessageError(f"{field}.vertices has {len(vertices)} vertices, more than the limit {max_vertices}")
    if len(faces) == 0:
        raise MessageError(f"{field}.triangles is empty: a mesh needs at least one triangle")
    if len(vertices) == 0:
        raise MessageError(f"{field}.vertices is empty but there are {len(faces)} triangles")
    if faces.min() < 0 or faces.max() >= len(vertices):
        i = int(np.argmax(((faces < 0) | (faces >= len(vertices))).any(axis=1)))
        raise MessageError(f"{field}.triangles[{i}].vertex_indices {faces[i].tolist()} out of range "
                           f"for {len(vertices)} vertices")
    extent = np.ptp(vertices, axis=0)
    if extent.max() < MIN_EXTENT:
        raise MessageError(f"{field}.vertices all lie within {MIN_EXTENT * 1000:g} mm: a degenerate mesh")
    if extent.max() > MAX_EXTENT:
        raise MessageError(f"{field}.vertices span a {extent.max():.3g} m bounding box, over {MAX_EXTENT:g} m "
                           f"(a mesh in millimetres?)")


def trimesh_to_mesh_msg(mesh: trimesh.Trimesh) -> Mesh:
    """A shape_msgs/Mesh of ``mesh`` (same vertices and faces, same checks as reading)."""
    vertices = finite_array(mesh.vertices, "mesh.vertices", (None, 3))
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    _check_geometry(vertices, faces, "mesh", None)
    msg = Mesh()
    msg.vertices = [Point(x=x, y=y, z=z) for x, y, z in vertices.tolist()]
    msg.triangles = [MeshTriangle(vertex_indices=row) for row in faces.astype(np.uint32)]
    return msg


def mesh_msg_to_trimesh(msg: Mesh, max_vertices: int = 200_000) -> trimesh.Trimesh:
    """A trimesh (``process=False``) of a shape_msgs/Mesh, validated (module docstring)."""
    if len(msg.vertices) > max_vertices:
        raise MessageError(f"Mesh.vertices has {len(msg.vertices)} vertices, more than the limit {max_vertices}")
    vertices = np.array([(p.x, p.y, p.z) for p in msg.vertices], dtype=np.float64).reshape(-1, 3)
    bad = ~np.isfinite(vertices)
    if bad.any():
        i, c = np.argwhere(bad)[0]
        raise MessageError(f"Mesh.vertices[{i}].{'xyz'[c]} must be finite, got {vertices[i, c]}")
    faces = np.array([t.vertex_indices for t in msg.triangles], dtype=np.int64).reshape(-1, 3)
    _check_geometry(vertices, faces, "Mesh", max_vertices)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
