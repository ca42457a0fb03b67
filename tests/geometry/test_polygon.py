import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from yodo.geometry.polygon import convex_decomposition, regular_polygon, signed_area, to_shapely
from yodo.geometry.solid import Slab, convex_parts, prism_mesh, render_mesh


def _star(n=7, r0=1.0, r1=0.45):
    a = np.arange(2 * n) * np.pi / n
    r = np.where(np.arange(2 * n) % 2 == 0, r0, r1)
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


@pytest.mark.parametrize("holes", [(), (regular_polygon(0.2, 16, circumscribed=True),)])
def test_convex_decomposition_is_exact_and_convex(holes):
    outer = _star()
    pieces = convex_decomposition(outer, holes)
    union = shapely.union_all([Polygon(p) for p in pieces])
    target = to_shapely(outer, holes)
    assert union.symmetric_difference(target).area < 1e-12
    assert sum(Polygon(p).area for p in pieces) == pytest.approx(target.area, rel=1e-12)  # no overlap
    for p in pieces:
        assert signed_area(p) > 0
        assert Polygon(p).convex_hull.area == pytest.approx(Polygon(p).area, rel=1e-12)


def test_regular_polygon_radii():
    inscribed = regular_polygon(1.0, 8)
    circumscribed = regular_polygon(1.0, 8, circumscribed=True)
    assert np.allclose(np.linalg.norm(inscribed, axis=1), 1.0)
    mid = 0.5 * (circumscribed + np.roll(circumscribed, -1, axis=0))
    assert np.allclose(np.linalg.norm(mid, axis=1), 1.0)


def test_solid_render_mesh_equals_union_of_parts():
    slabs = [Slab(0.0, 0.01, _star() * 0.02, (regular_polygon(0.004, 32, circumscribed=True),)),
             Slab(0.01, 0.03, regular_polygon(0.008, 32), (regular_polygon(0.004, 32, circumscribed=True),))]
    mesh = render_mesh(slabs)
    assert mesh.is_watertight
    parts = [prism_mesh(v) for v in convex_parts(slabs)]
    assert all(p.is_watertight and p.is_winding_consistent and p.volume > 0 for p in parts)
    assert sum(p.volume for p in parts) == pytest.approx(mesh.volume, rel=1e-6)


def test_invalid_profile_raises():
    bowtie = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], dtype=float)
    with pytest.raises(ValueError, match="invalid profile"):
        Slab(0.0, 1.0, bowtie)
