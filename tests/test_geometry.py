"""The precomputed tables against exact geometry: isovists, labelling, walkable cells, geodesics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from guide_env.crowd.kernels import isovist_radius
from guide_env.crowd.reference import ReferenceModel
from guide_env.geometry.tables import kernel_geometry


def _walkable_points(geometry, rng, n, near=None, radius=1.5):
    """Random positions a pedestrian may occupy (anywhere in a walkable cell)."""
    out = []
    while len(out) < n:
        if near is None:
            row = rng.integers(geometry.centres.shape[0])
            p = geometry.centres[row] + rng.uniform(-0.5, 0.5, 2) * geometry.cell_size
        else:
            p = np.asarray(near[rng.integers(len(near))]) + rng.uniform(-radius, radius, 2)
        if geometry.row_at(*p) >= 0:
            out.append(p)
    return np.array(out)


@pytest.fixture(scope="module")
def ref(two_rooms, config):
    return ReferenceModel(two_rooms, config)


def test_table_equals_exact_ray_casts_at_cell_centres(two_rooms_geometry, ref):
    g = two_rooms_geometry
    rows = np.random.default_rng(0).choice(g.centres.shape[0], 150, replace=False)
    for row in rows:
        c = tuple(g.centres[row])
        exact = [ref.cast(c, k) for k in range(g.vis.shape[1])]
        np.testing.assert_allclose(g.vis[row], exact, atol=1e-9)


@pytest.mark.parametrize("where", ["anywhere", "door edges", "pillar corners"])
def test_isovist_radius_from_any_position_is_within_tolerance(
    two_rooms_geometry, ref, config, where
):
    """No tail: even where rays graze a door jamb, the error stays below the tolerance."""
    g = two_rooms_geometry
    near = {
        "anywhere": None,
        "door edges": [(10, 4), (10, 6), (12, 4), (12, 6)],
        "pillar corners": [(4, 4), (5.3, 4), (5.3, 6.2), (4, 6.2)],
    }[where]
    G = kernel_geometry(g)
    worst = 0.0
    for p in _walkable_points(g, np.random.default_rng(1), 150, near=near):
        row = g.row_at(*p)
        for k in range(g.vis.shape[1]):
            err = abs(isovist_radius(G, row, k, p[0], p[1]) - ref.cast(tuple(p), k))
            worst = max(worst, err)
    assert worst <= config.isovist_tolerance


def test_walkable_cells_keep_the_centre_on_the_pedestrians_side(
    two_rooms_geometry, two_rooms, config
):
    g = two_rooms_geometry
    boundary = two_rooms.free_space.boundary
    assert np.all(g.clearance >= config.body_margin)
    for p in _walkable_points(g, np.random.default_rng(2), 400):
        c = g.centres[g.row_at(*p)]
        assert two_rooms.free_space.contains(Point(c))
        assert not boundary.intersects(LineString([p, c]))


def test_label_table_matches_distance_and_line_of_sight(two_rooms_geometry, two_rooms, config):
    g = two_rooms_geometry
    boundary = two_rooms.free_space.boundary
    rng = np.random.default_rng(3)
    for gi, d in enumerate(two_rooms.destinations):
        near = np.flatnonzero(np.hypot(*(g.centres - d.position).T) < config.label_radius + 1)
        for row in rng.choice(near, min(200, near.size), replace=False):
            c = g.centres[row]
            sees = math.dist(c, d.position) <= config.label_radius and not boundary.intersects(
                LineString([c, d.position])
            )
            assert bool(g.label[gi, row]) == sees


def test_geodesic_within_three_percent_of_exact_shortest_path(two_rooms_geometry, ref):
    """Against the reference's visibility graph (shapely sight lines, heap Dijkstra)."""
    g = two_rooms_geometry
    worst = 0.0
    for p in _walkable_points(g, np.random.default_rng(4), 120):
        for gi in range(g.n_destinations):
            path = ref.route_from(tuple(p), gi)
            exact = math.dist(p, path[0]) + sum(map(math.dist, path[:-1], path[1:]))
            worst = max(worst, abs(g.geodesic(p[0], p[1], gi) - exact) / max(exact, 1e-9))
    assert worst <= 0.03


def test_cell_distances_are_exact_at_centres(two_rooms_geometry, ref):
    g = two_rooms_geometry
    for row in np.random.default_rng(5).choice(g.centres.shape[0], 60, replace=False):
        c = tuple(g.centres[row])
        for gi in range(g.n_destinations):
            path = ref.route_from(c, gi)
            exact = math.dist(c, path[0]) + sum(map(math.dist, path[:-1], path[1:]))
            assert g.cell_dist[gi, row] == pytest.approx(exact, rel=1e-6)


def test_geodesic_refuses_a_point_off_the_walkable_grid(two_rooms_geometry):
    with pytest.raises(ValueError, match="not in a walkable cell"):
        two_rooms_geometry.geodesic(0.05, 0.05, 0)
