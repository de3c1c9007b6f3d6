"""The generalized grasp prototype: the quality bound as a theorem (property tests),
eq. 6 against a naive evaluation on cddlib's facets, and bad input.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_ellipsoid_contacts
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracles import cdd_facets

from planner import (
    BallTask,
    EllipsoidTask,
    GeneralizedPrototype,
    InvalidInputError,
    PolytopeTask,
    PrototypeError,
    contact_wrenches,
    grasp_quality,
)

GRASPS_PER_EXAMPLE = 50
EXAMPLES = 50  # 4 settings x 50 examples x 50 grasps = 10,000 perturbed grasps


def _task(kind: str, d: int, rng: np.random.Generator):
    if kind == "ball":
        return BallTask(float(rng.uniform(0.5, 2.0)))
    if kind == "ellipsoid":
        m = rng.normal(size=(d, d))
        return EllipsoidTask(m @ m.T / d + 0.1 * np.eye(d))
    vertices = np.vstack([np.diag(rng.uniform(0.3, 2, d)), -np.diag(rng.uniform(0.3, 2, d))])
    return PolytopeTask(np.vstack([vertices, rng.normal(size=(3, d))]))


def _prototype(rng, space, friction, contacts, task):
    """A random force-closure prototype: contacts on a random ellipsoid (ellipse)."""
    for _ in range(1000):
        axes = rng.uniform(0.5, 1.5, size=space)
        p, n = random_ellipsoid_contacts(rng, contacts, axes)
        lam = 1.0 / axes.max()
        w = contact_wrenches(p, n, torque_scale=lam, friction=friction)
        if grasp_quality(w) > 1e-3:
            return p, n, lam, GeneralizedPrototype.from_wrenches(w, task)
    raise AssertionError("no force-closure prototype found")


def _perturbed(rng, p, n, lam, scale, friction):
    """A new grasp near the prototype: moved points, tilted normals, maybe other friction."""
    p2 = p + scale * rng.normal(size=p.shape)
    n2 = n + scale * rng.normal(size=n.shape)
    return contact_wrenches(p2, n2, torque_scale=lam, friction=friction)


SETTINGS = [  # (space, prototype friction, contacts, candidate frictions)
    (2, None, 6, [None, (0.3, 2)]),
    (2, (0.4, 2), 4, [(0.4, 2), (0.2, 2)]),
    (3, None, 14, [None, (0.3, 4)]),
    (3, (0.5, 6), 5, [(0.5, 6), (0.5, 8), (0.3, 3)]),
]


@pytest.mark.parametrize("space, friction, contacts, candidate_frictions", SETTINGS)
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["ball", "ellipsoid", "polytope"]))
def test_bound_is_a_theorem(space, friction, contacts, candidate_frictions, seed, kind) -> None:
    """Whenever Q_min > 0: Q(new grasp) >= Q_min. Also the prototype's own properties."""
    rng = np.random.default_rng(seed)
    d = 3 if space == 2 else 6
    task = _task(kind, d, rng)
    p, n, lam, ggp = _prototype(rng, space, friction, contacts, task)
    # The prototype: Q_min equals Q_proto; it lies in GGP(q) for every q <= Q_proto.
    assert ggp.quality == pytest.approx(grasp_quality(ggp.wrenches, task), rel=1e-12)
    assert ggp.lower_bound(ggp.wrenches) == pytest.approx(ggp.quality, rel=1e-12)
    for q in np.linspace(0, ggp.quality, 5):
        assert ggp.contains(ggp.wrenches, q)
    assert not ggp.contains(ggp.wrenches, ggp.quality * 1.001)
    positive = 0
    scales = np.geomspace(1e-4, 0.3, GRASPS_PER_EXAMPLE)
    for scale in scales:
        fr = candidate_frictions[int(rng.integers(len(candidate_frictions)))]
        w = _perturbed(rng, p, n, lam, scale, fr)
        if rng.uniform() < 0.2:  # also arbitrary wrenches, not only unit-force ones
            w = w + scale * rng.normal(size=w.shape)
        bound = ggp.lower_bound(w)
        if bound > 0:
            positive += 1
            assert grasp_quality(w, task) >= bound - 1e-9
    assert positive >= 1  # the smallest perturbations keep Q_min > 0: the theorem is exercised


def _naive_contact_quality(wrenches, task, candidates):
    """Eq. 6 with friction, by loops over cddlib's facets (no qhull, no merging code)."""
    c, k, d = wrenches.shape
    normals, offsets = cdd_facets(wrenches.reshape(-1, d))
    gamma = task.support(normals)
    on = np.abs(wrenches.reshape(-1, d) @ normals.T - offsets) < 1e-9
    on = on.reshape(c, k, -1)
    out = np.full((candidates.shape[0], c), np.inf)
    for m, cand in enumerate(candidates):
        for i in range(c):
            worst = np.inf
            for kk in range(k):
                js = np.flatnonzero(on[i, kk])
                if js.size == 0:
                    continue
                best = max(
                    min(cand[kp] @ normals[j] / gamma[j] for j in js) for kp in range(cand.shape[0])
                )
                worst = min(worst, best)
            out[m, i] = worst
    return out


@pytest.mark.parametrize(
    "space, friction, contacts", [(2, None, 6), (3, None, 12), (3, (0.5, 4), 4)]
)
def test_contact_quality_matches_naive_eq6(space, friction, contacts) -> None:
    rng = np.random.default_rng(21)
    task = _task("ellipsoid", 3 if space == 2 else 6, rng)
    p, n, lam, ggp = _prototype(rng, space, friction, contacts, task)
    pc, nc = random_ellipsoid_contacts(rng, 60, rng.uniform(0.5, 1.5, space))
    cand = contact_wrenches(pc, nc, torque_scale=lam, friction=(0.3, 4) if space == 3 else None)
    expected = _naive_contact_quality(ggp.wrenches, task, cand)
    np.testing.assert_allclose(ggp.contact_qualities(cand), expected, atol=1e-12)
    for i in range(ggp.n_contacts):
        np.testing.assert_allclose(ggp.contact_quality(i, cand), expected[:, i], atol=1e-12)
    grasps = cand[: 4 * ggp.n_contacts].reshape(4, ggp.n_contacts, *cand.shape[1:])
    np.testing.assert_allclose(
        ggp.lower_bounds(grasps),
        [min(expected[m * ggp.n_contacts + i, i] for i in range(ggp.n_contacts)) for m in range(4)],
        atol=1e-12,
    )


def test_facets_are_merged_and_g_sets_cover_every_facet() -> None:
    rng = np.random.default_rng(22)
    _, _, _, ggp = _prototype(rng, 3, (0.5, 6), 5, BallTask())
    normals, _ = cdd_facets(ggp.wrenches.reshape(-1, 6))
    assert ggp.n_facets == normals.shape[0]  # qhull's simplices merged to cdd's facets
    assert np.all(ggp.membership.reshape(-1, ggp.n_facets).sum(axis=0) >= 6)  # >= d points each


def test_round_trip_through_dict() -> None:
    rng = np.random.default_rng(23)
    _, _, _, ggp = _prototype(rng, 3, None, 14, BallTask())
    again = GeneralizedPrototype.from_dict(ggp.to_dict())
    cand = rng.normal(size=(30, 6))
    np.testing.assert_array_equal(again.contact_qualities(cand), ggp.contact_qualities(cand))
    assert again.quality == ggp.quality


def test_zero_quality_prototype_is_refused() -> None:
    two = contact_wrenches([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], torque_scale=1)
    with pytest.raises(PrototypeError, match="Q_proto = 0"):
        GeneralizedPrototype.from_wrenches(two)
    rng = np.random.default_rng(24)
    p, n = random_ellipsoid_contacts(rng, 30)
    up = n[:, 2] > 0.1
    with pytest.raises(PrototypeError, match="not force closure"):
        GeneralizedPrototype.from_wrenches(contact_wrenches(p[up], n[up], torque_scale=1.0))


def test_bad_candidates_raise() -> None:
    rng = np.random.default_rng(25)
    _, _, _, ggp = _prototype(rng, 2, None, 6, BallTask())
    with pytest.raises(InvalidInputError, match="dimension"):
        ggp.contact_quality(0, np.ones((3, 6)))
    with pytest.raises(InvalidInputError, match="out of range"):
        ggp.contact_quality(6, np.ones((3, 3)))
    with pytest.raises(InvalidInputError, match="NaN"):
        ggp.contact_qualities(np.full((3, 3), np.nan))
    with pytest.raises(InvalidInputError, match="contacts"):
        ggp.lower_bounds(np.ones((2, 5, 1, 3)))
    with pytest.raises(InvalidInputError, match="dimension"):
        GeneralizedPrototype.from_wrenches(ggp.wrenches, EllipsoidTask(np.eye(6)))


@pytest.mark.parametrize("scale", [1e-4, 3e-3, 3e-2, 0.3])
def test_pruned_bound_equals_the_dense_one(scale: float) -> None:
    """The pruned evaluator skips facets, primitives and grasps; it must not change a value."""
    rng = np.random.default_rng(26)
    p, n, lam, ggp = _prototype(rng, 3, (0.5, 8), 5, _task("ellipsoid", 6, rng))
    assert ggp.slots.size > 32  # large groups: the case the pruning is for
    grasps = np.stack([_perturbed(rng, p, n, lam, scale, (0.5, 8)) for _ in range(300)])
    dense = ggp.lower_bounds(grasps, method="dense")
    pruned = ggp.lower_bounds(grasps, method="pruned")
    np.testing.assert_allclose(pruned, dense, rtol=0, atol=1e-12)
    assert ggp.lower_bounds(grasps) == pytest.approx(dense, abs=1e-12)  # "auto" picks pruned
    with pytest.raises(InvalidInputError, match="method"):
        ggp.lower_bounds(grasps, method="fast")
