"""Meridian geometry: closed-form volumes and centroids, clipping, panels, validation."""
import math

from hydroelastic_ros.core.modal.geometry import EllipseArc, LineSegment, Meridian, Panels
from hydroelastic_ros.core.modal.geometry import MyringProfile, PolylineRun
import numpy as np
import pytest

PI = np.pi


@pytest.mark.parametrize('a, b, xc', [(1.0, 1.0, 0.0), (2.0, 0.5, 1.0), (5.0, 1.0, -3.0),
                                      (0.4, 1.0, 0.2)])
def test_spheroid_volume_centroid(a, b, xc):
    m = Meridian.spheroid(a, b, xc)
    assert m.closed
    assert m.volume() == pytest.approx(4.0 / 3.0 * PI * a * b * b, rel=1e-13)
    assert m.centroid_x() == pytest.approx(xc, abs=1e-12 * a)
    assert m.length == pytest.approx(2 * a, rel=1e-14)
    # arc length of the half meridian: circle pi a, otherwise the elliptic integral
    if a == b:
        assert sum(s.length for s in m.segments) == pytest.approx(PI * a, rel=1e-13)


def test_sphere_arc_length_and_points():
    m = Meridian.sphere(2.0)
    seg = m.segments[0]
    s = np.linspace(0, seg.length, 7)
    x, r = seg.point(s)
    np.testing.assert_allclose(np.hypot(x, r), 2.0, rtol=1e-13)
    np.testing.assert_allclose(seg.curvature(s), 0.5, rtol=1e-12)


def test_capsule_volume_centroid():
    R, Lc, xc = 0.5, 19.0, 2.0
    m = Meridian.capsule(R, Lc, xc)
    assert m.volume() == pytest.approx(PI * R * R * Lc + 4 / 3 * PI * R ** 3, rel=1e-13)
    assert m.centroid_x() == pytest.approx(xc, abs=1e-12)
    assert m.length == pytest.approx(Lc + 2 * R)


def test_cone_and_paper_body():
    R, h = 0.3, 1.2
    cone = Meridian.from_points([[0, 0], [0, R], [h, 0]])
    assert cone.volume() == pytest.approx(PI * R * R * h / 3, rel=1e-13)
    assert cone.centroid_x() == pytest.approx(h / 4, rel=1e-13)
    body = Meridian.from_points([[0, 0], [0, .25], [3.1, .25], [3.3, 0]])
    v_cyl, v_cone = PI * .0625 * 3.1, PI * .0625 * 0.2 / 3
    assert body.volume() == pytest.approx(v_cyl + v_cone, rel=1e-13)
    xb = (v_cyl * 1.55 + v_cone * (3.1 + 0.05)) / (v_cyl + v_cone)
    assert body.centroid_x() == pytest.approx(xb, rel=1e-13)


def test_radius():
    body = Meridian.from_points([[0, 0], [0, .25], [3.1, .25], [3.3, 0]])
    np.testing.assert_allclose(body.radius(np.array([0.0, 1.0, 3.2, 3.3, 4.0, -1.0])),
                               [0.25, 0.25, 0.125, 0.0, 0.0, 0.0], atol=1e-12)
    assert isinstance(body.radius(1.0), float)
    sph = Meridian.sphere(1.0)
    x = np.linspace(-1, 1, 11)
    np.testing.assert_allclose(sph.radius(x), np.sqrt(1 - x * x), atol=1e-12)


def test_clip():
    sph = Meridian.sphere(1.0)
    for xcut in (-0.5, 0.0, 0.3):
        c = sph.clip(xcut)
        assert not c.closed
        h = xcut + 1.0                             # cap height below the cut
        assert c.volume() == pytest.approx(PI * h * h * (3 - h) / 3, rel=1e-12)
        assert c.x_nose == pytest.approx(xcut)
    body = Meridian.from_points([[0, 0], [0, .25], [3.1, .25], [3.3, 0]])
    c = body.clip(3.2)
    assert len(c.segments) == 3
    assert c.segments[-1].end == pytest.approx((3.2, 0.125))
    assert body.clip(5.0).closed
    with pytest.raises(ValueError, match='x_cut'):
        body.clip(0.0)


def test_panels_basic():
    body = Meridian.from_points([[0, 0], [0, .25], [3.1, .25], [3.3, 0]])
    for n in (6, 31, 320):
        p = body.panelize(n)
        assert isinstance(p, Panels) and p.n == n
        counts = np.bincount(p.segment)
        assert counts.min() >= 2
        np.testing.assert_allclose(np.hypot(p.nx, p.nr), 1.0, rtol=1e-14)
        np.testing.assert_array_equal(p.x1[1:], p.x2[:-1])
        assert p.r1[0] == 0.0 and p.r2[-1] == 0.0
        # corners (0, .25) and (3.1, .25) are panel boundaries
        ends = set(zip(np.round(p.x2, 12), np.round(p.r2, 12)))
        assert (0.0, 0.25) in ends and (3.1, 0.25) in ends
        # outward normals: tail disk -x, cylinder +r, cone forward/outward
        assert np.all(p.nx[p.segment == 0] == -1.0)
        assert np.all(p.nr[p.segment == 1] == 1.0)
        assert np.all((p.nx[p.segment == 2] > 0) & (p.nr[p.segment == 2] > 0))
    with pytest.raises(ValueError, match='n_panels'):
        body.panelize(5)


def test_panels_sphere_normals_and_curvature():
    p = Meridian.sphere(1.0).panelize(64)
    # the chord normal of a circle points along the mid-point radius
    np.testing.assert_allclose(p.nx * p.rc - p.nr * p.xc, 0.0, atol=1e-14)
    assert np.all(p.nx * p.xc + p.nr * p.rc > 0)
    np.testing.assert_allclose(p.kappa, 1.0, rtol=1e-12)
    assert p.ds.sum() == pytest.approx(PI, rel=1e-3)
    # end clustering: panels at the axis are smaller than at the equator
    assert p.ds[0] < p.ds[p.n // 4]


def test_validation_errors():
    with pytest.raises(ValueError, match='gap'):
        Meridian([LineSegment(0, 0, 0, 1), LineSegment(0, 1.1, 1, 1)])
    with pytest.raises(ValueError, match='radius'):
        Meridian([LineSegment(0, 0, 1, -0.1), LineSegment(1, -0.1, 2, 0)])
    with pytest.raises(ValueError, match='length'):
        Meridian([LineSegment(0, 0, 0, 0)])
    with pytest.raises(ValueError, match='finite'):
        LineSegment(0, 0, float('nan'), 1)
    with pytest.raises(ValueError, match='finite'):
        Meridian.from_points([[0, 0], [np.nan, 1], [1, 0]])
    with pytest.raises(ValueError, match='x extent'):
        Meridian([LineSegment(0, 0, 0, 1)])
    with pytest.raises(ValueError, match='tail to nose'):
        Meridian.from_points([[1, 0], [0.5, 1], [0, 0]])
    with pytest.raises(ValueError, match=r'EllipseArc.t1'):
        EllipseArc(0, 1, 1, 0.5, -0.5)
    with pytest.raises(ValueError, match=r'EllipseArc.a'):
        EllipseArc(0, 0.0, 1, 1.0, 0.0)
    with pytest.raises(ValueError, match='segments'):
        Meridian([])
    with pytest.raises(ValueError, match='cluster'):
        Meridian.sphere(1.0).panelize(20, cluster=2.0)


# ------------------------------------------------------------------ tabulated meridians
def _spheroid_points(n, a, b, uniform='t'):
    if uniform == 't':
        t = np.linspace(PI, 0.0, n)
        p = np.column_stack([a * np.cos(t), b * np.sin(t)])
    else:
        x = np.linspace(-a, a, n)
        p = np.column_stack([x, b * np.sqrt(np.clip(1 - (x / a) ** 2, 0, None))])
    p[0, 1] = p[-1, 1] = 0.0
    return p


@pytest.mark.parametrize('n', [400, 20_000, 100_000])
def test_dense_points_are_one_run_panelled_by_arc_length(n):
    m = Meridian.from_points(_spheroid_points(n, 2.0, 0.4))
    assert len(m.segments) == 1 and isinstance(m.segments[0], PolylineRun)
    p = m.panelize(320)                      # the default panel count, whatever n is
    assert p.n == 320
    # panel nodes lie on the spheroid (to the chord sagitta of the tabulation)
    np.testing.assert_allclose((p.x1 / 2.0) ** 2 + (p.r1 / 0.4) ** 2, 1.0, atol=1e-3)
    exact = 4 / 3 * PI * 2.0 * 0.4 ** 2
    assert m.volume() == pytest.approx(exact, rel=2e-4 * (400 / n) ** 2 + 1e-12)


def test_polyline_run_curvature_of_a_circle():
    t = np.linspace(PI, 0.0, 801)
    m = Meridian.from_points(np.column_stack([np.cos(t), np.sin(t)]))
    p = m.panelize(100, cluster=0.0)
    inner = p.kappa[5:-5]
    np.testing.assert_allclose(inner, 1.0, rtol=2e-3)      # kappa = 1/a, convex


def test_corners_cut_runs():
    # flat tail, cylinder, then a tabulated parabolic nose leaving the shoulder at 33 degrees
    # (a corner); the cylinder is one chord, the nose one run
    u = np.linspace(0.0, 1.0, 60)
    nose = np.column_stack([3.0 + 0.5 * u, 0.25 * (1 - u) * (1 - 0.3 * u)])
    m = Meridian.from_points(np.vstack([[[0, 0], [0, 0.25]], nose]))
    kinds = [type(s).__name__ for s in m.segments]
    assert kinds == ['LineSegment', 'LineSegment', 'PolylineRun']
    assert m.panelize(64).n == 64
    # a tangent-continuous join is not a corner: cylinder and elliptic nose form one run
    t = np.linspace(0.5 * PI, 0.0, 40)
    ell = np.column_stack([3.0 + np.cos(t), 0.25 * np.sin(t)])
    m2 = Meridian.from_points(np.vstack([[[0, 0], [0, 0.25]], ell]))
    assert [type(s).__name__ for s in m2.segments] == ['LineSegment', 'PolylineRun']


@pytest.mark.parametrize('pts, needle', [
    ([[0, 0], [1, 0]], 'lies on the axis'),
    ([[0, 0], [0, 1], [1, 1], [1, 0], [1, .5], [2, .5], [2, 0]], 'touches the axis'),
    ([[0, 0], [0, 1], [1, 1], [1, .2], [1, .8], [2, .5], [2, 0]], 'folds back'),
    ([[0, 0], [0, .3], [1, .3], [1.5, 0], [2, .3], [3, 0]], 'touches the axis'),
    ([[0, 0], [0, 1], [2, 1], [1, 2], [1, 0.5], [3, 0.5], [3, 0]], 'crosses itself'),
])
def test_non_simple_meridians_refused(pts, needle):
    with pytest.raises(ValueError, match=needle):
        Meridian.from_points(pts)


def test_tiny_segment_refused():
    with pytest.raises(ValueError, match='below'):
        Meridian([LineSegment(0, 0, 0, 1), LineSegment(0, 1, 1e-9, 1),
                  LineSegment(1e-9, 1, 1, 1), LineSegment(1, 1, 1, 0)])


# ------------------------------------------------------------------ Myring hull (REMUS 100)

REMUS = dict(a=0.191, b=0.654, c=0.541, d=0.191, n=2.0, theta=math.radians(25.0),
             a_offset=0.0165, c_offset=0.0368)


def test_myring_radius_at_the_ends_of_each_part():

    p = MyringProfile(**REMUS)
    a, ao, c, co, d = p.a, p.a_offset, p.c, p.c_offset, p.d
    assert p.length == pytest.approx(1.3327, abs=1e-12)
    s = (ao - a) / a
    assert p.radius_from_nose(0.0) == pytest.approx(0.5 * d * math.sqrt(1 - s * s), rel=1e-14)
    assert p.radius_from_nose(a - ao) == pytest.approx(0.5 * d, rel=1e-14)
    assert p.radius_from_nose(p.l_f) == pytest.approx(0.5 * d, rel=1e-14)
    t, tn = c - co, math.tan(p.theta)
    tail = 0.5 * d - (1.5 * d / c ** 2 - tn / c) * t ** 2 + (d / c ** 3 - tn / c ** 2) * t ** 3
    assert p.radius_from_nose(p.length) == pytest.approx(tail, rel=1e-13)
    assert p.radius(0.0) == pytest.approx(tail, rel=1e-13)       # body x from the tail face


def test_myring_is_smooth_and_closes_with_the_tail_angle():

    p = MyringProfile(**REMUS)
    h = 1e-6
    for xi in (p.a - p.a_offset, p.l_f):          # C1 at both joints: zero slope
        left = (p.radius_from_nose(xi) - p.radius_from_nose(xi - h)) / h
        right = (p.radius_from_nose(xi + h) - p.radius_from_nose(xi)) / h
        assert abs(left) < 1e-4 and abs(right) < 1e-4
    full = MyringProfile(**{**REMUS, 'c_offset': 0.0})
    end = full.length
    assert full.radius_from_nose(end) == pytest.approx(0.0, abs=1e-15)
    slope = (full.radius_from_nose(end) - full.radius_from_nose(end - h)) / h
    assert slope == pytest.approx(-math.tan(full.theta), rel=1e-4)


def test_myring_volume_against_the_integral_of_its_closed_form():
    from scipy.integrate import quad

    p = MyringProfile(**REMUS)
    breaks = [p.c - p.c_offset, p.length - (p.a - p.a_offset)]
    exact = quad(lambda x: math.pi * p.radius(x) ** 2, 0.0, p.length, points=breaks,
                 limit=200, epsabs=1e-14)[0]
    m = Meridian.myring(p)
    assert m.length == pytest.approx(p.length, rel=1e-14)
    assert m.volume() == pytest.approx(exact, rel=2e-5)            # chords: O(h^2)
    assert len(m.segments) == 3                    # tail face, one smooth run, nose face
