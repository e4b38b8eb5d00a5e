"""The bundled head-like mesh: generated deterministically, closed, small and head-shaped."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from iabcli.geometry import MeshHead
from iabcli.geometry.head_shape import geodesic_sphere, head_like_mesh

REPO = Path(__file__).resolve().parent.parent
HEAD_MESH = REPO / "mechanisms" / "heads" / "head-small.stl"


@pytest.mark.parametrize("f", [1, 2, 5])
def test_geodesic_sphere_counts_and_closure(f):
    v, faces = geodesic_sphere(f)
    assert v.shape == (10 * f * f + 2, 3) and faces.shape == (20 * f * f, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0)
    mesh = trimesh.Trimesh(v, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def same_mesh(a: trimesh.Trimesh, b: trimesh.Trimesh) -> bool:
    """Equal faces and vertices to 1 um (STL stores float32; libm may differ in the last ulp)."""
    return np.array_equal(a.faces, b.faces) and np.allclose(
        a.vertices, b.vertices, rtol=0.0, atol=1e-6
    )


def load_raw(path: Path) -> trimesh.Trimesh:
    return trimesh.load(str(path), file_type="stl", process=False)


@pytest.fixture(scope="module")
def fresh_stl(tmp_path_factory) -> Path:
    """The mesh generated in this process, as the STL the script writes (generated once)."""
    out = tmp_path_factory.mktemp("mesh") / "fresh.stl"
    out.write_bytes(head_like_mesh().export(file_type="stl"))
    return out


def test_committed_mesh_is_the_generated_one(fresh_stl):
    assert same_mesh(load_raw(fresh_stl), load_raw(HEAD_MESH))


def test_script_regenerates_the_mesh_deterministically(tmp_path, fresh_stl):
    out = tmp_path / "a.stl"
    subprocess.run(
        [sys.executable, str(REPO / "scripts" / "make_head_mesh.py"), "--out", str(out)],
        check=True,
        capture_output=True,
    )
    # two independent generations (the script's process and this one): same machine, byte for
    # byte
    assert out.read_bytes() == fresh_stl.read_bytes()
    assert same_mesh(load_raw(out), load_raw(HEAD_MESH))


def test_bundled_mesh_is_small_closed_and_head_sized():
    assert HEAD_MESH.stat().st_size < 500_000
    head = MeshHead(HEAD_MESH)
    mesh = head.mesh
    assert mesh.is_watertight and len(mesh.faces) <= 4000
    lo, hi = mesh.bounds
    assert hi[0] - lo[0] == pytest.approx(0.15, abs=0.005)  # breadth (x)
    assert hi[1] == pytest.approx(0.105, abs=0.005)  # vertex
    assert lo[1] < -0.18  # neck stub below the chin
    assert lo[2] == pytest.approx(-0.105, abs=0.005)  # occiput
    # The most anterior point is the nose tip, on the mid-sagittal plane, below the forehead.
    tip = mesh.vertices[np.argmax(mesh.vertices[:, 2])]
    assert abs(tip[0]) < 0.005 and -0.05 < tip[1] < 0.0 and tip[2] > 0.105
    # Adult head + neck stub volume: ~4 litres.
    assert 3.0e-3 < head.volume_m3 < 5.5e-3
    assert np.allclose(head.centre_of_volume_m[0], 0.0, atol=1e-9)  # left-right symmetric


def test_face_features_make_the_profile_non_convex():
    """Nose, chin and neck give concave (negative-curvature) regions, unlike an ellipsoid."""
    head = MeshHead(HEAD_MESH)
    c = head.principal_curvatures(head.mesh.vertices)
    assert np.sum(c.k2 < 0) > 50
    nose_tip = head.mesh.vertices[np.argmax(head.mesh.vertices[:, 2])]
    k = head.principal_curvatures(nose_tip[None])
    assert k.k2[0] > 30.0  # the nose tip is sharply convex (radius < ~3 cm)
