"""Vector curves: three-point arcs, circles, loops and profiles, and their polygons."""

import math

import numpy as np
import pytest

from recad_core.part import curves
from recad_core.part.curves import (CHORD_TOLERANCE, Arc, Circle, Line, Loop, Profile, curve_from_dict,
                               profiles_bounds)
from recad_core.errors import ValidationError

from helpers import polygon_loop, rect_loop, shoelace


def on_circle(c, r, angle):
    return (c[0] + r * math.cos(angle), c[1] + r * math.sin(angle))


def arc_chain(arc: Arc) -> np.ndarray:
    """The arc's polygon with its end point appended (points() leaves it to the next curve)."""
    return np.vstack([arc.points(), [arc.end]])


def true_arc_bounds(c, r, a0, sweep):
    angles = [a0, a0 + sweep]
    lo, hi = sorted((a0, a0 + sweep))
    angles += [k * math.pi / 2 for k in range(math.ceil(lo / (math.pi / 2)), math.floor(hi / (math.pi / 2)) + 1)]
    pts = np.array([on_circle(c, r, a) for a in angles])
    return pts.min(axis=0), pts.max(axis=0)


def max_chord_error(chain: np.ndarray, c, r) -> float:
    """Largest curve-to-polygon distance of a polyline whose vertices lie on the circle:
    each chord is farthest from its arc at its middle (the sagitta)."""
    mids = (chain[:-1] + chain[1:]) / 2
    return float(np.max(r - np.linalg.norm(mids - c, axis=1)))


# --- arcs --------------------------------------------------------------------------------

@pytest.mark.parametrize("c, r, angles", [
    ((0.3, -0.2), 0.7, (0.1, 1.0, 2.5)),
    ((0.5, 0.5), 0.25, (-2.0, -1.0, 0.5)),
    ((-3.0, 4.0), 10.0, (0.2, 0.25, 0.3)),
    ((0.0, 0.0), 1e-3, (0.0, 2.0, 4.0)),
])
def test_arc_circle_through_three_points(c, r, angles):
    arc = Arc(*(on_circle(c, r, a) for a in angles))
    centre, radius = arc.circle()
    np.testing.assert_allclose(centre, c, atol=1e-9 * max(1, r))
    assert radius == pytest.approx(r, rel=1e-9)


def test_arc_sweep_direction_ccw_and_cw():
    ccw = Arc((1, 0), (0, 1), (-1, 0))
    cw = Arc((1, 0), (0, -1), (-1, 0))
    assert ccw.sweep() == pytest.approx((0.0, math.pi))
    assert cw.sweep() == pytest.approx((0.0, -math.pi))
    # the polygon runs through the side the mid point is on
    assert (ccw.points()[:, 1] >= -1e-12).all()
    assert (cw.points()[:, 1] <= 1e-12).all()
    assert shoelace(arc_chain(ccw)) > 0 > shoelace(arc_chain(cw))


def test_arc_sweep_longer_than_half_a_turn():
    # from 0 round through -90 degrees to +90 degrees: three quarters of a turn, clockwise
    arc = Arc((1, 0), (0, -1), (0, 1))
    a0, sweep = arc.sweep()
    assert a0 == pytest.approx(0.0)
    assert sweep == pytest.approx(-1.5 * math.pi)
    pts = arc_chain(arc)
    assert pts[:, 0].min() == pytest.approx(-1.0)  # it passes the far side (180 degrees)


def test_arc_reversed_sweeps_the_other_way_over_the_same_points():
    arc = Arc(on_circle((0.2, 0.1), 0.5, 0.3), on_circle((0.2, 0.1), 0.5, 1.3), on_circle((0.2, 0.1), 0.5, 2.9))
    rev = arc.reversed()
    assert rev.start == arc.end and rev.end == arc.start and rev.mid == arc.mid
    assert rev.sweep()[1] == pytest.approx(-arc.sweep()[1])


def test_arc_polygon_starts_at_start_and_stays_on_the_circle():
    arc = Arc((0.9, 0.5), (0.5, 0.9), (0.1, 0.5))
    pts = arc.points()
    assert tuple(pts[0]) == arc.start
    c, r = arc.circle()
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), r, atol=1e-12)
    assert not np.allclose(pts[-1], arc.end)  # end left to the next curve


@pytest.mark.parametrize("points", [
    ((0, 0), (0.5, 0.5), (1, 1)),
    ((0, 0), (2, 0), (1, 0)),
    ((0.3, 0.3), (0.3, 0.3), (0.7, 0.1)),
    ((0.3, 0.3), (0.5, 0.1), (0.3, 0.3)),  # start == end: not a three-point arc
])
def test_collinear_or_coincident_arc_points_raise(points):
    with pytest.raises(ValidationError, match="collinear"):
        Arc(*points)


@pytest.mark.parametrize("c, r, a0, sweep", [
    ((0.5, 0.5), 0.4, 0.3, 2.0),
    ((0.5, 0.5), 0.4, 0.3, -2.0),
    ((0.5, 0.5), 0.4, -0.7, 5.5),
    ((0.1, 0.2), 0.05, 3.0, -4.0),
    ((0.5, 0.5), 0.3, 0.0, math.pi),        # ends on quadrant points
    ((0.5, 0.5), 0.3, math.pi / 2, -math.pi),
])
def test_arc_polygon_bounding_box_equals_the_arc_bounding_box(c, r, a0, sweep):
    arc = Arc(on_circle(c, r, a0), on_circle(c, r, a0 + sweep / 2), on_circle(c, r, a0 + sweep))
    pts = arc_chain(arc)
    lo, hi = true_arc_bounds(c, r, a0, sweep)
    np.testing.assert_allclose(pts.min(axis=0), lo, atol=1e-12)
    np.testing.assert_allclose(pts.max(axis=0), hi, atol=1e-12)


@pytest.mark.parametrize("r, sweep", [
    (0.5, 3.0), (0.05, 6.0), (0.002, 2.0), (0.7, 0.5),
    # shallow arcs of a large radius spanning about a unit chord (the frame's size):
    # these used to get a single segment, far over the tolerance
    (10.0, 0.1), (50.0, 0.024), (200.0, 0.006), (5000.0, 2.4e-4),
])
@pytest.mark.parametrize("a0", [0.37, 2.0, -1.1])
def test_arc_chord_error_under_tolerance(r, sweep, a0):
    c = (0.5 - r * math.cos(a0 + sweep / 2), 0.5 - r * math.sin(a0 + sweep / 2))
    arc = Arc(on_circle(c, r, a0), on_circle(c, r, a0 + sweep / 2), on_circle(c, r, a0 + sweep))
    centre, radius = arc.circle()
    err = max_chord_error(arc_chain(arc), centre, radius)
    assert err <= CHORD_TOLERANCE * (1 + 1e-6)


def test_arc_polygon_has_no_zero_length_edges():
    # a half circle whose even steps fall on its quarter point
    for arc in (Arc((1, 0), (0, 1), (-1, 0)), Arc((0.5, 0), (0, 0.5), (-0.5, 0))):
        edges = np.linalg.norm(np.diff(arc_chain(arc), axis=0), axis=1)
        assert edges.min() > 1e-6


# --- circles -----------------------------------------------------------------------------

@pytest.mark.parametrize("r", [1e-3, 0.01, 0.1, 0.4, 0.5, 1.0])
def test_circle_polygon_chord_error_and_bounds(r):
    c = (0.3, -0.1)
    circ = Circle(c, r)
    pts = circ.points()
    assert len(pts) % 4 == 0 and len(pts) >= 8
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), r, rtol=1e-12)
    closed = np.vstack([pts, pts[:1]])
    assert max_chord_error(closed, np.array(c), r) <= CHORD_TOLERANCE * (1 + 1e-6)
    np.testing.assert_allclose(pts.min(axis=0), (c[0] - r, c[1] - r), atol=1e-15)
    np.testing.assert_allclose(pts.max(axis=0), (c[0] + r, c[1] + r), atol=1e-15)
    # counter-clockwise, inscribed: short of the disc by at most perimeter x sagitta
    deficit = math.pi * r * r - shoelace(pts)
    assert 0 < deficit <= 2 * math.pi * r * CHORD_TOLERANCE


@pytest.mark.parametrize("r", [0, -0.5, math.nan, math.inf, "abc", None])
def test_circle_radius_must_be_positive_number(r):
    with pytest.raises(ValidationError, match="radius"):
        Circle((0, 0), r)


@pytest.mark.parametrize("p", [(0,), (0, 1, 2), "xy", None, (0, math.nan), (math.inf, 0)])
def test_points_must_be_finite_2d(p):
    with pytest.raises(ValidationError, match="point|finite"):
        Line(p, (1, 1))
    with pytest.raises(ValidationError):
        Circle(p, 1.0)


# --- one angle grid ----------------------------------------------------------------------

def nearest(points: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest of the others."""
    return np.linalg.norm(points[:, None] - others[None], axis=2).min(axis=1)


def test_a_circle_and_an_arc_of_it_in_frames_of_other_scales_share_their_vertices():
    # DeepCAD 00120317: a hole (a circle of radius 0.4 on a face at scale 0.25) and, in a
    # later sketch drawn at scale 1, a slot whose arc is the hole circle's upper half
    hole = 0.25 * Circle((0.5, 0.5), 0.4).points()
    slot_arc = arc_chain(Arc((0.3, 0.2), (0.2, 0.3), (0.1, 0.2))) - 0.075  # centre (0.2, 0.2), radius 0.1
    assert len(slot_arc) == len(hole) // 2 + 1 and nearest(slot_arc, hole).max() < 1e-12


@pytest.mark.parametrize("r", [1e-3, 0.05, 0.25, curves.GRID_RADIUS])
def test_every_circle_a_frame_holds_has_the_same_vertex_angles(r):
    pts = Circle((0.5, 0.5), r).points() - 0.5
    angles = np.arctan2(pts[:, 1], pts[:, 0]) % (2 * math.pi)
    n = len(Circle((0.5, 0.5), curves.GRID_RADIUS).points())
    np.testing.assert_allclose(angles, np.arange(n) * 2 * math.pi / n, atol=1e-9)


@pytest.mark.parametrize("a0, sweep", [(0.3, 2.0), (0.3, -2.0), (-3.0, 5.9), (2.0, -0.05)])
def test_an_arcs_vertices_are_its_start_and_the_circles_grid_points_inside_it_in_order(a0, sweep):
    c, r = (0.4, 0.6), 0.3
    arc = Arc(on_circle(c, r, a0), on_circle(c, r, a0 + sweep / 2), on_circle(c, r, a0 + sweep))
    grid = Circle(c, r).points()
    along = ((np.arange(len(grid)) * 2 * math.pi / len(grid) - a0) * np.sign(sweep)) % (2 * math.pi)
    inside = grid[np.argsort(along)][: int(np.sum(along < abs(sweep)))]
    pts = arc.points()
    assert tuple(pts[0]) == arc.start
    np.testing.assert_allclose(pts[1:], inside, atol=1e-12)


# --- loops -------------------------------------------------------------------------------

def test_closed_chain_and_its_polygon():
    loop = Loop((Line((0, 0), (1, 0)), Arc((1, 0), (1.5, 0.5), (1, 1)), Line((1, 1), (0, 0))))
    poly = loop.polygon()
    assert tuple(poly[0]) == (0.0, 0.0)
    assert (1.0, 0.0) in map(tuple, poly) and (1.0, 1.0) in map(tuple, poly)
    assert not np.allclose(poly[0], poly[-1])  # first vertex not repeated
    assert poly[:, 0].max() == pytest.approx(1.5)  # the arc's quadrant point


def test_loop_not_closed_raises():
    with pytest.raises(ValidationError, match="not closed"):
        Loop((Line((0, 0), (1, 0)), Line((1, 0), (1, 1)), Line((1, 1), (0, 0.1))))
    with pytest.raises(ValidationError, match="not closed: curve 0"):
        Loop((Line((0, 0), (1, 0)), Line((1.01, 0), (0, 0))))


def test_loop_join_tolerance():
    gap = curves.JOIN_TOLERANCE / 10
    loop = Loop((Line((0, 0), (1, 0)), Line((1, 0), (1, 1)), Line((1, 1), (0, gap))))
    assert len(loop.polygon()) == 3
    with pytest.raises(ValidationError, match="not closed"):
        Loop((Line((0, 0), (1, 0)), Line((1, 0), (1, 1)), Line((1, 1), (0, 1000 * gap))))


def test_circle_must_be_its_own_loop():
    Loop((Circle((0, 0), 1),))
    with pytest.raises(ValidationError, match="own"):
        Loop((Circle((0, 0), 1), Line((0, 0), (0, 0))))


def test_empty_loop_raises():
    with pytest.raises(ValidationError, match="at least one curve"):
        Loop(())


def test_transformed_keeps_circles_and_arcs():
    loop = Loop((Line((0, 0), (1, 0)), Arc((1, 0), (1.5, 0.5), (1, 1)), Line((1, 1), (0, 0))))
    t = loop.transformed((0.5, 0.5), (0.25, -0.5))
    assert [type(c) for c in t.curves] == [Line, Arc, Line]
    centre, radius = t.curves[1].circle()
    np.testing.assert_allclose(centre, (1 * 0.5 + 0.25, 0.5 * 0.5 - 0.5))
    assert radius == pytest.approx(0.25)
    circ = Loop((Circle((0.4, 0.2), 0.1),)).transformed((2.0, 2.0), (1.0, 1.0))
    assert isinstance(circ.curves[0], Circle)
    assert circ.curves[0].center == pytest.approx((1.8, 1.4))
    assert circ.curves[0].radius == pytest.approx(0.2)


def test_transformed_by_a_negative_uniform_scale_keeps_the_radius_positive():
    circ = Loop((Circle((0.4, 0.2), 0.1),)).transformed((-1.0, -1.0), (1.0, 1.0))
    assert circ.curves[0].radius == pytest.approx(0.1)
    assert circ.curves[0].center == pytest.approx((0.6, 0.8))


@pytest.mark.parametrize("scale", [(1.0, 2.0), (0.5, 0.5000001), (1.0, -1.0)])
def test_transformed_rejects_non_uniform_scale(scale):
    with pytest.raises(ValidationError, match="uniform"):
        Loop((Circle((0, 0), 1),)).transformed(scale, (0, 0))


# --- dict forms and profiles -------------------------------------------------------------

@pytest.mark.parametrize("curve", [Line((0, 0.5), (1, 0.25)), Arc((0, 0), (0.5, 0.4), (1, 0)),
                                   Circle((0.5, 0.5), 0.125)])
def test_curve_dict_round_trip(curve):
    back = curve_from_dict(curve.to_dict())
    assert type(back) is type(curve) and back == curve


@pytest.mark.parametrize("data, words", [
    ({"type": "spline", "points": []}, "unknown curve type"),
    ({"points": [[0, 0], [1, 1]]}, "must be an object with a type"),
    ("line", "must be an object with a type"),
    ({"type": "line", "points": [[0, 0]]}, "line curve needs a list of 2 points"),
    ({"type": "arc", "points": [[0, 0], [1, 1]]}, "arc curve needs a list of 3 points"),
    ({"type": "circle", "center": [0, 0]}, "a circle needs a center and a radius"),
    ({"type": "line", "points": 5}, "line curve needs a list of 2 points"),
    ({"type": "line", "points": [[0, 0], "ab"]}, "line end must be a 2D point"),
    ({"type": "circle", "center": [0, 0], "radius": 10 ** 400}, "radius must be a positive number"),
    ({"type": ["line"], "points": []}, "unknown curve type"),
])
def test_bad_curve_dicts_raise(data, words):
    with pytest.raises(ValidationError, match=words):
        curve_from_dict(data)


def test_profile_dict_round_trip_and_loops():
    p = Profile(rect_loop(0, 0, 1, 1), (Loop((Circle((0.5, 0.5), 0.2),)), rect_loop(0.1, 0.1, 0.2, 0.2)))
    back = Profile.from_dict(p.to_dict())
    assert back == p
    assert back.loops() == (p.outer, *p.holes)
    assert len(back.polygons()) == 3


@pytest.mark.parametrize("data, words", [
    ({"holes": []}, "outer loop"),
    ([], "outer loop"),
    ({"outer": "abc"}, "list of curves"),
    ({"outer": rect_loop(0, 0, 1, 1).to_list(), "holes": "abc"}, "holes must be a list"),
])
def test_bad_profile_dicts_raise(data, words):
    with pytest.raises(ValidationError, match=words):
        Profile.from_dict(data)


def test_profile_transformed():
    p = Profile(rect_loop(0, 0, 1, 1), (Loop((Circle((0.5, 0.5), 0.2),)),))
    t = p.transformed((0.5, 0.5), (0.5, 0.0))
    assert t.holes[0].curves[0] == Circle((0.75, 0.25), 0.1)
    np.testing.assert_allclose(t.outer.polygon().max(axis=0), (1.0, 0.5))


def test_profiles_bounds_are_exact_for_curves():
    profs = [Profile(Loop((Circle((0.3, 0.4), 0.2),))),
             Profile(polygon_loop([(0.6, 0.1), (0.9, 0.1), (0.9, 0.3)]))]
    lo, hi = profiles_bounds(profs)
    np.testing.assert_allclose(lo, (0.1, 0.1), atol=1e-15)
    np.testing.assert_allclose(hi, (0.9, 0.6), atol=1e-15)


def test_a_huge_circle_polygonizes_at_the_segment_cap_instead_of_dividing_by_zero():
    from recad_core.part.curves import Circle
    assert len(Circle((0.0, 0.0), 9007199254741.0).points()) == 256
