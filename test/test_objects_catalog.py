"""The procedural object catalog: every object builds, has real-world size, rests on the floor, is closed."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.errors import ObjectError
from dechoi_ros.objects import catalog
from dechoi_ros.objects.catalog import (
    OBJECT_NAMES, STYLES, load_mesh, make_object, object_centroid, object_spec, resolve_object,
)

FBM_OBJECTS = {"largebox", "smallbox", "plasticbox", "suitcase", "trashcan", "monitor", "floorlamp",
               "clothesstand", "tripod", "woodchair", "whitechair", "smalltable", "largetable"}
CASES = [(name, style, seed) for name in OBJECT_NAMES for style in STYLES for seed in (None, 7)]


def test_catalog_holds_exactly_the_fullbodymanipulation_objects():
    assert set(OBJECT_NAMES) == FBM_OBJECTS and len(OBJECT_NAMES) == 13


@pytest.mark.parametrize("name,style,seed", CASES)
def test_object_is_a_closed_solid_on_the_floor_centred_in_xy(name, style, seed):
    mesh = make_object(name, style, seed)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert len(mesh.split(only_watertight=False)) == 1, "parts must be fused into one body"
    lo, hi = mesh.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_nominal_mesh_matches_its_spec(name):
    spec = object_spec(name)
    mesh = make_object(name)
    np.testing.assert_allclose(mesh.extents, spec.nominal_extents, atol=0.011)
    lo, hi = spec.grasp_height_range
    assert 0.0 <= lo < hi <= mesh.extents[2] + 1e-6
    assert 0.5 < spec.mass_kg < 40.0 and spec.can_lift


@pytest.mark.parametrize("name,style,seed", CASES)
def test_every_design_has_real_world_size(name, style, seed):
    spec = object_spec(name)
    ext = make_object(name, style, seed).extents
    assert 0.5 * spec.nominal_extents[2] < ext[2] < 1.5 * spec.nominal_extents[2]
    assert 0.15 < ext.max() < 2.0 and ext.min() > 0.1


def test_landmark_sizes():
    assert make_object("largebox").extents == pytest.approx([0.6, 0.5, 0.5], abs=0.1)
    assert 1.55 < make_object("floorlamp").extents[2] < 1.85
    assert 0.70 < make_object("largetable").extents[2] < 0.80
    assert make_object("largetable").extents[0] > 1.0
    assert object_spec("largetable").heavy and not object_spec("smallbox").heavy


def test_open_containers_are_open():
    """A crate and the round bin hold volume: much less solid than their bounding box."""
    for name in ("plasticbox", "trashcan"):
        mesh = make_object(name)
        assert mesh.volume < 0.4 * np.prod(mesh.extents)
    box = make_object("largebox")
    assert box.volume == pytest.approx(np.prod(box.extents), rel=1e-6)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_variation_is_deterministic_by_seed_and_differs_across_seeds(name):
    first = make_object(name, "train", 3).vertices
    rebuilt = catalog._cached_object.__wrapped__(name, "train", 3).vertices  # built afresh, not from the cache
    np.testing.assert_array_equal(first, rebuilt)
    nominal = make_object(name).extents
    other = make_object(name, "train", 4).extents
    assert not np.allclose(make_object(name, "train", 3).extents, nominal, atol=1e-3)
    assert not np.allclose(make_object(name, "train", 3).extents, other, atol=1e-3)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_unseen_design_differs_from_training_design(name):
    train, unseen = make_object(name, "train"), make_object(name, "unseen")
    size_gap = np.abs(train.extents - unseen.extents).max()
    volume_gap = abs(train.volume - unseen.volume) / train.volume
    assert size_gap > 0.02 or volume_gap > 0.2


def test_callers_get_their_own_copy():
    mesh = make_object("tripod")
    mesh.apply_translation([5.0, 0.0, 0.0])
    assert make_object("tripod").bounds[0][2] == pytest.approx(0.0)
    assert abs(make_object("tripod").bounds.mean(axis=0)[0]) < 1e-9


def test_centroid_is_the_vertex_mean():
    mesh = make_object("woodchair")
    np.testing.assert_allclose(object_centroid(mesh), mesh.vertices.mean(axis=0))


def test_unknown_names_styles_and_seeds_raise_object_error_naming_the_value():
    with pytest.raises(ObjectError, match="unknown object 'sofa'.*known: largebox"):
        make_object("sofa")
    with pytest.raises(ObjectError, match="sofa"):
        object_spec("sofa")
    with pytest.raises(ObjectError, match="'fancy'"):
        make_object("largebox", style="fancy")  # type: ignore[arg-type]
    with pytest.raises(ObjectError, match="'abc'"):
        make_object("largebox", variation_seed="abc")  # type: ignore[arg-type]
    with pytest.raises(ObjectError, match="unknown object 'no/such/file.obj'"):
        resolve_object("no/such/file.obj")


def test_load_mesh_reads_files_and_merges_scenes(tmp_path):
    chair = make_object("whitechair")
    path = tmp_path / "chair.obj"
    chair.export(path)
    loaded = load_mesh(path)
    assert isinstance(loaded, trimesh.Trimesh)
    np.testing.assert_allclose(loaded.extents, chair.extents, atol=1e-5)
    assert resolve_object(str(path)).extents == pytest.approx(chair.extents, abs=1e-5)

    parts = [trimesh.creation.box((1, 1, 1)), trimesh.creation.icosphere(radius=0.2)]
    parts[1].apply_translation([2.0, 0.0, 0.0])
    scene = trimesh.Scene(parts)
    scene_path = tmp_path / "two.glb"
    scene.export(scene_path)
    merged = load_mesh(scene_path)
    assert isinstance(merged, trimesh.Trimesh) and len(merged.faces) == sum(len(p.faces) for p in parts)
    assert merged.extents[0] == pytest.approx(2.7)


@pytest.mark.parametrize("content,suffix", [(b"", ".stl"), (b"this is not a mesh\n", ".obj"),
                                            (b"\x00\x13garbage" * 20, ".ply"), (b"solid x\nendsolid\n", ".stl")])
def test_unreadable_or_empty_mesh_files_raise_object_error_naming_the_file(tmp_path, content, suffix):
    path = tmp_path / f"broken{suffix}"
    path.write_bytes(content)
    with pytest.raises(ObjectError, match=str(path)):
        load_mesh(path)
    with pytest.raises(ObjectError, match=str(path)):
        resolve_object(path)


def test_missing_mesh_file_raises_object_error(tmp_path):
    with pytest.raises(ObjectError, match="not found.*nothing.obj"):
        load_mesh(tmp_path / "nothing.obj")


def test_grasp_heights_follow_the_mesh_height():
    from dechoi_ros.objects.catalog import grasp_heights

    nominal = make_object("floorlamp")
    assert grasp_heights("floorlamp", nominal) == pytest.approx(object_spec("floorlamp").grasp_height_range)
    tall = nominal.copy()
    tall.apply_transform(np.diag([1.0, 1.0, 1.2, 1.0]))
    lo, hi = grasp_heights("floorlamp", tall)
    assert lo == pytest.approx(0.8 * 1.2) and hi <= tall.extents[2]


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(OBJECT_NAMES), style=st.sampled_from(STYLES), seed=st.integers(0, 2**31 - 1))
def test_any_variation_seed_gives_one_closed_body_on_the_floor(name, style, seed):
    mesh = make_object(name, style, seed)
    assert mesh.is_watertight and mesh.volume > 0
    assert len(mesh.split(only_watertight=False)) == 1
    assert mesh.bounds[0][2] == pytest.approx(0.0, abs=1e-9)
