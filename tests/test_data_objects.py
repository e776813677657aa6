"""Object library and mesh loading: watertight, hand-sized, deterministic; validation errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from toho_core.data.objects import guess_units, list_objects, load_mesh, make_object, validate_mesh
from toho_core.errors import InputError


@pytest.mark.parametrize("name", list_objects())
def test_every_object_is_watertight_hand_sized_and_graspable(name):
    s = make_object(name, seed=5)
    m = s.mesh
    assert m.is_watertight and m.volume > 0
    assert 0.02 < m.extents.max() < 0.35
    np.testing.assert_allclose(m.bounds.mean(0), 0, atol=1e-9)  # centred on its bounding box
    assert s.grasps and all(abs(np.linalg.norm(g.axis) - 1) < 1e-9 for g in s.grasps)
    for g in s.grasps:
        c, a, n = g.at(0.3)
        assert abs(a @ n) < 1e-9                      # palm normal orthogonal to the thumb axis
        assert np.all(np.abs(c) < m.extents)          # the region is on the object
    assert set(s.tasks) <= {"lift", "pass", "offhand", "drink", "pour", "inspect"}


def test_objects_are_deterministic_and_seed_varies_size():
    a, b, c = make_object("mug", 3), make_object("mug", 3), make_object("mug", 4)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    assert not np.allclose(a.mesh.extents, c.mesh.extents)
    s = make_object("bottle", 1, size=0.2)
    assert abs(s.mesh.extents.max() - 0.2) < 1e-9
    with pytest.raises(InputError, match="unknown object 'teapot'"):
        make_object("teapot")
    with pytest.raises(InputError, match="not hand-sized"):
        make_object("box", 0, size=5.0)


def test_load_mesh_round_trip_and_units(tmp_path):
    mug = make_object("mug", 0).mesh
    p = tmp_path / "mug.ply"
    mug.export(p)
    m = load_mesh(p)
    np.testing.assert_allclose(m.extents, mug.extents, atol=1e-6)
    mm = mug.copy()
    mm.apply_scale(1000.0)
    mm.export(tmp_path / "mm.ply")
    # never rescaled on a guess: metres unless told, and the refusal names the unit that fits
    with pytest.raises(InputError, match=r"largest side is 125.* m \(read in m\), not a hand-sized"
                                         r".*if its unit is mm \(0\.125 m\)"):
        load_mesh(tmp_path / "mm.ply")
    m2 = load_mesh(tmp_path / "mm.ply", units="mm")
    np.testing.assert_allclose(m2.extents, mug.extents, rtol=1e-5)
    assert guess_units(150.0) == ("mm", 0.001)      # hundreds of units: millimetres
    assert guess_units(25.0) == ("cm", 0.01)
    assert guess_units(0.12) == ("m", 1.0)
    assert guess_units(5e6) is None


def test_load_mesh_refuses_bad_meshes(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_mesh(tmp_path / "nope.ply")
    (tmp_path / "junk.ply").write_bytes(b"ply\nformat nonsense\n")
    with pytest.raises(InputError):
        load_mesh(tmp_path / "junk.ply")
    with pytest.raises(InputError, match="empty"):
        validate_mesh(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    bad = trimesh.creation.box()
    bad.vertices[0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        validate_mesh(bad)
    huge = trimesh.creation.box(extents=(4e6, 1e6, 1e6))
    with pytest.raises(InputError, match="not a hand-sized object"):
        validate_mesh(huge)


def test_open_mesh_is_repaired_or_flagged():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    assert not open_box.is_watertight
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed = validate_mesh(open_box)
    assert fixed.is_watertight  # one missing triangle: trimesh fills it
    sphere = trimesh.creation.icosphere(2, 0.05)
    keep = sphere.triangles_center[:, 1] < 0.01        # a bowl: a big hole trimesh cannot fill
    cup = trimesh.Trimesh(sphere.vertices, sphere.faces[keep], process=True)
    with pytest.raises(InputError, match="not watertight"):
        validate_mesh(cup, require_watertight=True)
    with pytest.warns(UserWarning, match="not watertight"):
        validate_mesh(cup)   # kept: its inside/outside comes from the SDF's voxel closing
