"""Scene grids: cell/world conversions, the body-height projection, inflation, scenes and mesh loading."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.errors import DechoiError
from dechoi_ros.planning.astar import astar
from dechoi_ros.planning.grid import SceneGrid, clearance, inflate, largest_free_component, project_scene
from dechoi_ros.planning.scene import furniture_mesh, load_scene_mesh, procedural_scene

finite = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(res=st.sampled_from([0.02, 0.05, 0.1, 0.25]), ox=finite, oy=finite,
       i=st.integers(0, 499), j=st.integers(0, 499))
def test_cell_world_cell_round_trip(res, ox, oy, i, j):
    grid = SceneGrid(np.zeros((500, 500), bool), resolution=res, origin_xy=(ox, oy))
    xy = grid.cell_to_world((i, j))
    assert tuple(grid.world_to_cell(xy)) == (i, j)


@settings(max_examples=200, deadline=None)
@given(res=st.sampled_from([0.05, 0.1]), ox=finite, oy=finite, u=st.floats(0, 0.9999), v=st.floats(0, 0.9999))
def test_world_cell_world_is_within_half_a_cell(res, ox, oy, u, v):
    grid = SceneGrid(np.zeros((40, 30), bool), resolution=res, origin_xy=(ox, oy))
    xy = np.array([ox + u * 30 * res, oy + v * 40 * res])
    cell = grid.world_to_cell(xy)
    assert grid.in_bounds(cell)
    assert np.all(np.abs(grid.cell_to_world(cell) - xy) <= res / 2 + 1e-9)


def test_row_is_y_and_column_is_x():
    grid = SceneGrid(np.zeros((10, 20), bool), resolution=0.5, origin_xy=(1.0, 2.0))
    assert tuple(grid.world_to_cell((1.1, 2.1))) == (0, 0)
    assert tuple(grid.world_to_cell((1.1 + 3.0, 2.1))) == (0, 6)  # x moves the column
    assert tuple(grid.world_to_cell((1.1, 2.1 + 3.0))) == (6, 0)  # y moves the row


def _box(x0, y0, z0, x1, y1, z1):
    return trimesh.creation.box(extents=[x1 - x0, y1 - y0, z1 - z0],
                                transform=trimesh.transformations.translation_matrix([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2]))


def _cell(grid, x, y):
    return tuple(grid.world_to_cell((x, y)))


def test_projection_uses_the_body_height_band():
    scene = trimesh.Scene()
    scene.add_geometry(_box(0, 0, -0.05, 6, 4, 0.0), node_name="floor")
    scene.add_geometry(_box(1.0, 1.0, 0.0, 2.0, 2.0, 2.5), node_name="pillar")  # thick: inside has no band surface
    scene.add_geometry(_box(3.0, 1.0, 0.0, 4.0, 2.0, 0.01), node_name="rug")  # below 5 cm
    scene.add_geometry(_box(3.0, 2.5, 2.0, 4.0, 3.5, 2.3), node_name="lamp")  # above 1.8 m
    scene.add_geometry(furniture_mesh("table", (4.5, 0.5), (5.5, 1.5), 0.75), node_name="table")
    wall = trimesh.Trimesh(vertices=[[0.5, 3.5, 0], [2.5, 3.5, 0], [2.5, 3.5, 2.5], [0.5, 3.5, 2.5]],
                           faces=[[0, 1, 2], [0, 2, 3]])  # an open scan surface, zero thickness
    scene.add_geometry(wall, node_name="scan_wall")
    grid = project_scene(scene, resolution=0.05)
    occ = grid.occupied
    assert occ[_cell(grid, 1.5, 1.5)], "inside of a solid spanning the band"
    assert occ[_cell(grid, 1.02, 1.5)] and not occ[_cell(grid, 0.9, 1.5)]
    assert not occ[_cell(grid, 3.5, 1.5)], "a rug does not block"
    assert not occ[_cell(grid, 3.5, 3.0)], "a lamp above head height does not block"
    assert occ[_cell(grid, 5.0, 1.0)], "a table top blocks"
    assert occ[_cell(grid, 1.5, 3.5)] and not occ[_cell(grid, 1.5, 3.3)], "an open vertical surface blocks its line"
    assert not occ[_cell(grid, 0.5, 0.5)] and not occ[_cell(grid, 3.0, 0.5)], "bare floor is free"


def test_inflation_is_a_round_margin():
    occ = np.zeros((41, 41), bool)
    occ[20, 20] = True
    grid = SceneGrid(occ, resolution=0.05)
    inflated = inflate(grid, 0.3)
    ii, jj = np.indices(occ.shape)
    dist = np.hypot(ii - 20, jj - 20) * 0.05
    np.testing.assert_array_equal(inflated.occupied, dist <= 0.3 + 1e-9)
    assert inflated.occupied.sum() > 9  # more than the cell itself
    assert not inflated.occupied[20, 27] and inflated.occupied[20, 26]
    assert clearance(grid)[20, 26] == pytest.approx(0.3)
    assert inflate(grid, 0.0).occupied.sum() == 1
    with pytest.raises(DechoiError):
        inflate(grid, -0.1)


def test_procedural_scene_is_seeded_and_walkable():
    a, b = procedural_scene(1), procedural_scene(1)
    ga, gb = project_scene(a), project_scene(b)
    np.testing.assert_array_equal(ga.occupied, gb.occupied)
    assert not np.array_equal(ga.occupied, project_scene(procedural_scene(2)).occupied)
    assert len(a.rooms) == 2 and a.doors
    assert max(ga.shape) <= 200, "a scene fits the 200 x 200 benchmark grid"
    inflated = inflate(ga, 0.3)
    comp = largest_free_component(inflated)
    # Both rooms are reachable through a door: room centres lie in one component.
    (x0, y0, x1, y1), (u0, v0, u1, v1) = a.rooms
    left = np.argwhere(comp[:, : inflated.world_to_cell(((x0 + x1) / 2, 0))[1] + 1])
    right = np.argwhere(comp[:, inflated.world_to_cell(((u0 + u1) / 2, 0))[1]:])
    assert len(left) and len(right)
    assert astar(inflated, tuple(left[0]), (right[0][0], right[0][1] + inflated.world_to_cell(((u0 + u1) / 2, 0))[1]))
    for dx, dy, dw in a.doors:
        assert not ga.occupied[_cell(ga, dx, dy)], "door gaps are free"
        assert ga.occupied[_cell(ga, dx, dy + dw / 2 + 0.15)] or dy + dw / 2 + 0.15 > a.size_xy[1]


def test_load_scene_mesh_converts_y_up(tmp_path):
    # A y-up file: a 4 x 4 m floor sheet at y = -0.3 (normal +y) and a box 2 m tall along y on it.
    floor = trimesh.Trimesh(vertices=[[0, -0.3, 0], [4, -0.3, 0], [4, -0.3, -4], [0, -0.3, -4]],
                            faces=[[0, 1, 2], [0, 2, 3]])
    assert floor.face_normals[0, 1] > 0.99
    box = _box(1.0, -0.3, -2.0, 2.0, 1.7, -1.5)
    path = tmp_path / "room.ply"
    trimesh.util.concatenate([floor, box]).export(path)
    scene = load_scene_mesh(path, up_axis="y")
    bounds = scene.bounds
    np.testing.assert_allclose(bounds[1] - bounds[0], [4.0, 4.0, 2.0], atol=1e-6)
    assert bounds[0, 2] == pytest.approx(0.0, abs=1e-6)  # the floor sheet is at z = 0
    grid = project_scene(scene)
    assert grid.occupied[_cell(grid, 1.5, 1.75)] and not grid.occupied[_cell(grid, 3.0, 3.0)]
    z_up = load_scene_mesh(path, up_axis="z")
    np.testing.assert_allclose(z_up.bounds[1] - z_up.bounds[0], [4.0, 2.0, 4.0], atol=1e-6)


def test_loaded_y_up_scene_projects_like_the_original(tmp_path):
    built = procedural_scene(5)
    merged = trimesh.util.concatenate(built.scene.dump())
    merged.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z-up -> y-up
    path = tmp_path / "scene.glb"
    merged.export(path)
    loaded = load_scene_mesh(path, up_axis="y")
    a, b = project_scene(built), project_scene(loaded)
    assert a.shape == b.shape
    assert (a.occupied != b.occupied).mean() < 0.002  # the floor slab is not mistaken for the floor level


def test_load_scene_mesh_errors_name_the_file(tmp_path):
    with pytest.raises(DechoiError, match="missing.glb"):
        load_scene_mesh(tmp_path / "missing.glb")
    bad = tmp_path / "broken.ply"
    bad.write_bytes(b"not a mesh at all")
    with pytest.raises(DechoiError, match="broken.ply"):
        load_scene_mesh(bad)
    with pytest.raises(DechoiError, match="up_axis"):
        load_scene_mesh(bad, up_axis="x")
