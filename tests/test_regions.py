import numpy as np
import pytest

from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.regions import collision_free_regions, contact_range, region_adjacency


@pytest.mark.parametrize("name", ["box", "triangle", "convex_5", "tee"])
def test_region_points_keep_the_pusher_clear(name):
    slider, R = standard_slider(name), 0.015
    rng = np.random.default_rng(0)
    for region in collision_free_regions(slider, R, 0.4):
        shape = region.polygon()
        assert shape.area > 0
        minx, miny, maxx, maxy = shape.bounds
        pts = rng.uniform([minx, miny], [maxx, maxy], size=(400, 2))
        for p in pts:
            if region.contains(p):
                assert slider.distance(p) >= R - 1e-9


def test_box_regions_form_a_ring():
    regions = collision_free_regions(standard_slider("box"), 0.015, 0.4)
    assert len(regions) == 4
    assert region_adjacency(regions) == [(0, 1), (0, 3), (1, 2), (2, 3)]


def test_tee_contact_ranges_shrink_next_to_concave_corners():
    tee, R = standard_slider("tee"), 0.015
    spans = [contact_range(tee, i, R) for i in range(tee.num_faces)]
    assert all(s is not None for s in spans)
    # face 1 is the right side of the stem (length 0.15): the concave corner at its top
    # end removes exactly the pusher radius.
    lo, hi = spans[1]
    assert lo == pytest.approx(0.0) and hi == pytest.approx(1 - R / 0.15, abs=1e-6)
    # convex faces keep their full length
    assert spans[0] == (0.0, 1.0)
