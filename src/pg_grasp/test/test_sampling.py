"""Surface sampling, the contact filter and the random triples."""

import itertools
import math

import numpy as np
from grasp_shapes import cube, t_shape

from pg_grasp.sampling import FingerModel, TripleSampler, contact_filter, draw_triples, sample_surface


def test_points_lie_on_the_surface_with_outward_normals():
    mesh = t_shape()
    s = sample_surface(mesh, 400, np.random.default_rng(0))
    _, dist, _ = mesh.nearest.on_surface(s.points)
    assert dist.max() < 1e-9
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0)
    assert not mesh.contains(s.points + 1e-4 * s.normals).any()
    assert mesh.contains(s.points - 1e-4 * s.normals).all()


def test_sampling_is_uniform_by_area_and_seeded():
    mesh = cube(0.05)
    a = sample_surface(mesh, 6000, np.random.default_rng(7))
    b = sample_surface(mesh, 6000, np.random.default_rng(7))
    np.testing.assert_array_equal(a.points, b.points)
    bottom = np.mean(a.normals[:, 2] < -0.5)
    assert abs(bottom - 1 / 6) < 0.02  # one face of six
    assert not np.array_equal(a.points, sample_surface(mesh, 6000, np.random.default_rng(8)).points)


def test_filter_drops_floor_points_and_points_not_joined_to_the_source():
    mesh = cube(0.04)
    mesh.apply_translation([0.0, 0.1, 0.0])
    source = np.array([0.0, 0.0, 0.04])
    s = sample_surface(mesh, 500, np.random.default_rng(1))
    finger = FingerModel()
    field = finger.free_space(mesh, 0.0, 0.002, 0.01, source[None]).from_source(source)
    masks = contact_filter(s, mesh, 0.0, 0.01, finger, field)
    np.testing.assert_array_equal(masks.above_floor, s.points[:, 2] >= 0.01)
    assert not (masks.connected & ~masks.tipped).any() and not (masks.tipped & ~masks.above_floor).any()
    # Every face but the bottom can be reached around the cube; points on the bottom face touch the floor.
    faces_up = s.normals[:, 2] > -0.5
    np.testing.assert_array_equal(masks.connected, masks.above_floor & faces_up)
    np.testing.assert_allclose(masks.tips[faces_up], s.points[faces_up] + finger.offset * s.normals[faces_up])
    unjoined = contact_filter(s, mesh, 0.0, 0.01, finger, None)
    np.testing.assert_array_equal(unjoined.connected, unjoined.tipped)
    np.testing.assert_array_equal(unjoined.tipped, masks.tipped)


def test_triples_are_distinct_reproducible_and_cover_indices_uniformly():
    t = draw_triples(50, 3000, np.random.default_rng(4))
    assert t.shape == (3000, 3)
    assert np.all((t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2]))
    assert len(np.unique(np.sort(t, axis=1), axis=0)) == 3000
    np.testing.assert_array_equal(t, draw_triples(50, 3000, np.random.default_rng(4)))
    hist = np.bincount(t.ravel(), minlength=50)
    assert hist.min() > 0.7 * 180 and hist.max() < 1.3 * 180  # 9000 draws over 50 indices


def test_all_triples_when_fewer_exist_than_asked():
    t = draw_triples(6, 100, np.random.default_rng(0))
    assert len(t) == math.comb(6, 3)
    assert len(np.unique(np.sort(t, axis=1), axis=0)) == len(t)


def test_triples_with_a_supporting_index_only_uniformly_among_them():
    support = np.zeros(12, dtype=bool)
    support[[0, 1]] = True
    # C(12, 3) - C(10, 3) = 100 triples hold index 0 or 1; 10 of them hold both.
    assert TripleSampler(12, np.random.default_rng(0), support).total == 100
    t = TripleSampler(12, np.random.default_rng(3), support).draw(60)
    assert t.shape == (60, 3) and support[t].any(axis=1).all()
    assert len(np.unique(np.sort(t, axis=1), axis=0)) == 60
    np.testing.assert_array_equal(t, TripleSampler(12, np.random.default_rng(3), support).draw(60))
    first = np.array([TripleSampler(12, np.random.default_rng(s), support).draw(1)[0] for s in range(3000)])
    both = np.mean(support[first].sum(axis=1) == 2)
    assert abs(both - 0.1) < 0.02  # 3000 draws: 3 standard deviations
    assert len(TripleSampler(12, np.random.default_rng(0), np.zeros(12, dtype=bool)).draw(10)) == 0


def test_every_supported_triple_once_when_fewer_are_left_than_asked():
    rng = np.random.default_rng(5)
    support = rng.random(9) < 0.3
    support[0] = True
    sampler = TripleSampler(9, rng, support)
    head = sampler.draw(20)
    rest = sampler.draw(1000)
    every = {t for t in itertools.combinations(range(9), 3) if support[list(t)].any()}
    drawn = [tuple(sorted(t)) for t in np.concatenate([head, rest]).tolist()]
    assert len(drawn) == len(set(drawn)) == len(every) == sampler.total and set(drawn) == every
    assert len(sampler.draw(5)) == 0
