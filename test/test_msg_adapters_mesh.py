"""trimesh.Trimesh <-> shape_msgs/Mesh (msg_adapters.mesh)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

shape_msgs = pytest.importorskip("shape_msgs.msg", reason="shape_msgs (ros-jazzy wheels) is not installed")

from geometry_msgs.msg import Point  # noqa: E402

from dechoi_ros.errors import MessageError  # noqa: E402
from msg_adapters.mesh import mesh_msg_to_trimesh, trimesh_to_mesh_msg  # noqa: E402


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(3, 60), size=st.floats(0.01, 5.0))
def test_round_trip_keeps_vertices_and_faces_exactly(seed, n, size):
    rng = np.random.default_rng(seed)
    vertices = rng.uniform(-size, size, size=(n, 3))
    vertices[:2] = [[-size, -size, -size], [size, size, size]]  # the size is what was drawn
    faces = rng.integers(0, n, size=(rng.integers(1, 2 * n), 3))
    msg = trimesh_to_mesh_msg(trimesh.Trimesh(vertices, faces, process=False))
    assert isinstance(msg, shape_msgs.Mesh) and len(msg.vertices) == n and len(msg.triangles) == len(faces)
    back = mesh_msg_to_trimesh(msg)
    np.testing.assert_array_equal(back.vertices, vertices)  # process=False: nothing merged or reordered
    np.testing.assert_array_equal(back.faces, faces)


def test_catalog_like_mesh_round_trip():
    box = trimesh.creation.box((0.4, 0.3, 0.2))
    back = mesh_msg_to_trimesh(trimesh_to_mesh_msg(box))
    assert np.isclose(back.volume, box.volume) and back.is_watertight


def mesh_msg(vertices, faces):
    return shape_msgs.Mesh(vertices=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices],
                           triangles=[shape_msgs.MeshTriangle(vertex_indices=np.asarray(f, dtype=np.uint32))
                                      for f in faces])


TRI = [[0, 0, 0], [0.3, 0, 0], [0, 0.3, 0]]


@pytest.mark.parametrize("vertices, faces, kwargs, field", [
    (TRI, [], {}, "Mesh.triangles is empty"),
    ([[0, 0, 0], [0.3, float("nan"), 0], [0, 0.3, 0]], [[0, 1, 2]], {}, r"Mesh.vertices\[1\].y must be finite"),
    ([[0, 0, 0], [0.3, 0, 0], [0, 0.3, float("inf")]], [[0, 1, 2]], {}, r"Mesh.vertices\[2\].z must be finite"),
    (TRI, [[0, 1, 2], [0, 1, 3]], {}, r"Mesh.triangles\[1\].vertex_indices \[0, 1, 3\] out of range for 3"),
    (TRI, [[0, 1, 2]], {"max_vertices": 2}, "Mesh.vertices has 3 vertices, more than the limit 2"),
    ([[0, 0, 0], [5e-4, 0, 0], [0, 5e-4, 0]], [[0, 1, 2]], {}, "Mesh.vertices all lie within 1 mm"),
    ([[0, 0, 0], [300, 0, 0], [0, 300, 0]], [[0, 1, 2]], {}, "Mesh.vertices span a 300 m bounding box"),
])
def test_reader_rejections(vertices, faces, kwargs, field):
    with pytest.raises(MessageError, match=field):
        mesh_msg_to_trimesh(mesh_msg(vertices, faces), **kwargs)


def test_reader_accepts_a_mesh_at_the_limits():
    mesh = mesh_msg_to_trimesh(mesh_msg([[0, 0, 0], [10.0, 0, 0], [0, 0.002, 0]], [[0, 1, 2]]), max_vertices=3)
    assert mesh.vertices.shape == (3, 3)


def test_writer_rejections():
    with pytest.raises(MessageError, match=r"mesh.vertices\[1, 0\] must be finite"):
        trimesh_to_mesh_msg(trimesh.Trimesh([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False))
    with pytest.raises(MessageError, match="mesh.triangles is empty"):
        trimesh_to_mesh_msg(trimesh.Trimesh(TRI, np.zeros((0, 3), int), process=False))
    with pytest.raises(MessageError, match="mesh.vertices span"):
        trimesh_to_mesh_msg(trimesh.creation.box((400.0, 300.0, 200.0)))  # millimetres
