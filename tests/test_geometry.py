import json

import numpy as np
import pytest

from contactplan.errors import GeometryError, InputError
from contactplan.pushing.geometry import (
    STANDARD_SLIDERS,
    Slider,
    face_normals,
    load_slider_file,
    polygon_centroid,
    standard_slider,
)


@pytest.mark.parametrize("name", STANDARD_SLIDERS)
def test_standard_sliders_are_ccw_and_centred(name):
    s = standard_slider(name)
    from contactplan.pushing.geometry import signed_area

    assert signed_area(s.outline) > 0
    from shapely.geometry import Polygon

    c = Polygon(s.outline).centroid
    assert abs(c.x) < 1e-12 and abs(c.y) < 1e-12


def test_standard_sliders_match_the_instance_file():
    data = json.load(open(__file__.rsplit("/tests/", 1)[0] + "/src/contactplan/data/sliders.json"))
    for name, vertices in data.items():
        got = standard_slider(name).outline
        assert {tuple(np.round(v, 9)) for v in got} == {tuple(np.round(v, 9)) for v in np.asarray(vertices)}


def test_tee_outline_has_eight_faces_and_two_parts():
    tee = standard_slider("tee")
    assert tee.num_faces == 8 and len(tee.parts) == 2
    assert tee.area == pytest.approx(0.2 * 0.05 + 0.05 * 0.15)


@pytest.mark.parametrize("name", STANDARD_SLIDERS)
def test_face_normals_are_outward_unit_and_perpendicular_to_their_faces(name):
    slider = standard_slider(name)
    normals = face_normals(slider.outline)
    edges = np.roll(slider.outline, -1, axis=0) - slider.outline
    middles = slider.outline + 0.5 * edges
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0) and np.allclose(np.sum(normals * edges, axis=1), 0.0)
    outside = middles + 1e-4 * normals
    assert all(slider.distance(p) > 0 for p in outside)
    assert np.allclose(normals, [slider.face_normal(i) for i in range(slider.num_faces)])


def test_clockwise_vertices_are_reordered():
    cw = [[-1, -1], [-1, 1], [1, 1], [1, -1]]
    s = Slider.convex("sq", cw)
    assert np.allclose(polygon_centroid(s.outline), 0)
    from contactplan.pushing.geometry import signed_area

    assert signed_area(s.outline) > 0


def test_non_convex_polygon_is_rejected_with_the_vertex():
    with pytest.raises(GeometryError, match=r"not convex.*vertex"):
        Slider.convex("l", [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]])


def test_self_intersecting_polygon_is_rejected():
    with pytest.raises(GeometryError, match="self-intersecting"):
        Slider.convex("bow", [[0, 0], [1, 1], [1, 0], [0, 1]])


@pytest.mark.parametrize(
    "vertices, message",
    [
        ([[0, 0], [1, 0]], "at least 3 vertices"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "repeated"),
        ([[0, 0], [1, 0], [2, 0], [1, 1]], "collinear"),
        ([[0, 0], [1, float("nan")], [1, 1]], "NaN"),
    ],
)
def test_degenerate_polygons_are_rejected(vertices, message):
    with pytest.raises(InputError, match=message):
        Slider.convex("bad", vertices)


def test_unknown_slider_name():
    with pytest.raises(InputError, match="unknown slider 'hexagon'"):
        standard_slider("hexagon")


def test_slider_files(tmp_path):
    (tmp_path / "tri.json").write_text(json.dumps({"vertices": [[0, 0], [0.1, 0], [0, 0.1]]}))
    assert load_slider_file(tmp_path / "tri.json").num_faces == 3
    (tmp_path / "l.json").write_text(json.dumps({"parts": [[[0, 0], [0.2, 0], [0.2, 0.05], [0, 0.05]],
                                                           [[0, 0], [0.05, 0], [0.05, 0.2], [0, 0.2]]]}))
    l_shape = load_slider_file(tmp_path / "l.json")
    assert l_shape.num_faces == 6 and not l_shape.is_convex
    (tmp_path / "both.json").write_text(json.dumps({"vertices": [], "parts": []}))
    with pytest.raises(InputError, match="exactly one of"):
        load_slider_file(tmp_path / "both.json")
    with pytest.raises(InputError, match="cannot read slider file"):
        load_slider_file(tmp_path / "missing.json")
    (tmp_path / "apart.json").write_text(json.dumps({"parts": [[[0, 0], [0.1, 0], [0, 0.1]], [[1, 1], [1.1, 1], [1, 1.1]]]}))
    with pytest.raises(GeometryError, match="one connected polygon"):
        load_slider_file(tmp_path / "apart.json")
