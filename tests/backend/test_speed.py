"""What the back end's speed work relies on: arrays in equal steps out, a gate prediction
without a solver update equal to the solver's own, one key per measurement epoch, and
the typed records writing what the dicts wrote."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.backend.base import OdometryBlock
from aeromap_fg.backend.driver import event_order
from aeromap_fg.backend.records import UpdateEvent
from aeromap_fg.types import Estimate
from tests.backend.helpers import pos_err, run, scenario


@pytest.mark.parametrize("name", ["ekf", "fixed-lag", "isam2"])
def test_odometry_as_one_block_gives_the_same_run(name):
    gt, steps, meas = scenario(duration_s=40.0, delay=(0.2, 1.0), outliers=0.1)
    _, ref = run(name, gt, steps, meas)
    block = OdometryBlock([s.t_from for s in steps], [s.t_to for s in steps], [s.T_from_to for s in steps],
                          [s.cov_xi for s in steps])
    res = fuse(meas, block, make_estimator(name), Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
    for out in ("causal", "smoothed"):
        a, b = getattr(ref, out), getattr(res, out)
        assert np.array_equal(a.timestamps, b.timestamps)
        assert np.abs(a.poses - b.poses).max() < 1e-9
    assert {k: ref.stats[k] for k in ("accepted", "rejected", "deferred")} == \
        {k: res.stats[k] for k in ("accepted", "rejected", "deferred")}


def test_event_order_is_arrival_order_with_odometry_first_at_ties():
    gt, steps, meas = scenario(duration_s=20.0, delay=(0.0, 0.5))
    expected = sorted([(float(s.t_to), 0, i) for i, s in enumerate(steps)]
                      + [(float(max(m.arrival, m.t_capture)), 1, i) for i, m in enumerate(meas)])
    assert event_order(meas, steps) == expected


@pytest.mark.parametrize("name", ["fixed-lag", "isam2"])
def test_prediction_after_the_newest_key_equals_the_solvers_marginal(name):
    """The gate's prediction past the newest key (no solver update) is what GTSAM gives a key added there."""
    gt, steps, meas = scenario(duration_s=30.0, delay=(0.2, 1.0))
    est, _ = run(name, gt, steps, meas[:-3])
    k = est.times.n - 1 - 4  # a few steps after the newest key
    assert k > est._keys[-1]
    T_pred, P_pred = est._predict(k)
    est._ensure_key(k)
    T_key, P_key = est._estimate(k), est._marginal(k)
    # equal up to the step the solver's own update takes (relinearisation): millimetres
    assert np.abs(T_pred[:3, 3] - T_key[:3, 3]).max() < 0.01
    assert np.abs(T_pred[:3, :3] - T_key[:3, :3]).max() < 1e-5
    assert np.abs(P_pred - P_key).max() < 1e-2 * np.abs(P_key).max()  # Jacobians at the new linearisation point


@pytest.mark.parametrize("name", ["fixed-lag", "isam2"])
def test_one_key_and_one_solver_update_per_applied_measurement(name):
    gt, steps, meas = scenario(duration_s=60.0, delay=(0.2, 1.0), outliers=0.1)
    est, res = run(name, gt, steps, meas)
    s = res.stats
    assert s["keys"] == s["accepted"] + 1  # the initial key, then one per applied measurement
    assert s["solver_updates"] == s["keys"] + s["segment_splits"]
    # against a key every second (the old default): the same answer to centimetres
    # (fixed-lag's smoothed output is each key's estimate when it left the window: other keys,
    # other moments, so it moves more, but is no less accurate)
    _, old = run(name, gt, steps, meas, {"keyframe_interval_s": 1.0})
    for out in ("causal", "smoothed"):
        d = np.linalg.norm(getattr(res, out).positions - getattr(old, out).positions, axis=1)
        assert d.mean() < (0.1 if (name, out) == ("fixed-lag", "smoothed") else 0.05), (out, d.mean())
        assert pos_err(getattr(res, out), gt).mean() < 1.05 * pos_err(getattr(old, out), gt).mean()
    assert pos_err(res.smoothed, gt).mean() < pos_err(res.causal, gt).mean()


def test_records_write_what_the_dicts_wrote():
    gt, steps, meas = scenario(duration_s=30.0, delay=(0.2, 1.0), outliers=0.2)
    est, res = run("ekf", gt, steps, meas)
    ev = est.events[0]
    assert isinstance(ev, UpdateEvent) and ev["outcome"] == ev.outcome and ev.get("missing", 7) == 7
    with pytest.raises(KeyError):
        ev["missing"]
    keys = list(res.stats)
    assert keys[:3] == ["estimator", "n_odometry", "duration_s"]
    for k in ("received", "accepted", "rejected", "pending", "gate", "reacquire", "max_association_offset_s",
              "update_ms", "odometry_ms", "repropagated_steps", "buffer_s"):
        assert k in res.stats
    assert set(res.stats["update_ms"]) == {"n", "mean", "p50", "p95", "max", "total_s"}


def test_pending_chain_is_the_composition_from_the_newest_key():
    """The chain since the newest key is composed on demand, extended from where it ends
    (only as far as asked), an index before its end composed from its start, and restarted
    empty at a new key: all equal a fresh composition."""
    gt, steps, meas = scenario(duration_s=30.0, delay=(0.2, 1.0))
    est, _ = run("isam2", gt, steps, meas[:-4])
    L, n = est._keys[-1], est.times.n - 1
    assert n - L > 20 and est._pend.start == L
    mid = (L + n) // 2
    for k, end in ((L, None), (L + 1, L + 1), (mid, mid), (n, n), (L + 3, n)):
        D, C = est._pend.at(k)
        if end is not None:
            assert est._pend.end == end
        D_ref, C_ref = est._segment(L, k)
        assert np.abs(D - D_ref).max() < 1e-9
        assert np.abs(C - C_ref).max() <= 1e-9 * max(np.abs(C_ref).max(), 1e-300)
    est._pend.restart(mid)
    assert est._pend.start == est._pend.end == mid
    for j in (mid + 1, n):
        D, C = est._pend.at(j)
        D_ref, C_ref = est._segment(mid, j)
        assert np.abs(D - D_ref).max() < 1e-9
        assert np.abs(C - C_ref).max() < 1e-9 * np.abs(C_ref).max()


def test_deferred_causal_record_equals_the_step_by_step_composition():
    """The graph smoothers compose their causal record at the end (every segment from its
    key at once): pose by pose the newest key's estimate then, composed step by step, to
    1e-9 m; the covariances those of ``propagate_cov`` step by step."""
    from aeromap_fg import lie
    from aeromap_fg.backend.estimators import graph

    gt, steps, meas = scenario(duration_s=40.0, delay=(0.2, 1.0), outliers=0.1)
    records = []
    orig = graph.GraphSmoother._defer_causal

    def spy(self, j0, j1):  # what the eager code composed: T_L, and the chain from L, step by step
        L = self._keys[-1]
        records.append((j0, j1, L, self._L_T.copy()))
        orig(self, j0, j1)

    covs = []
    complete = graph.GraphSmoother._complete_causal

    def spy_cov(self):
        covs.extend(self._rec_cov)
        complete(self)

    graph.GraphSmoother._defer_causal = spy
    graph.GraphSmoother._complete_causal = spy_cov
    try:
        est, res = run("fixed-lag", gt, steps, meas)
    finally:
        graph.GraphSmoother._defer_causal = orig
        graph.GraphSmoother._complete_causal = complete
    assert len(records) > 30
    for j0, j1, L, T_L in records[::3]:
        T = T_L.copy()
        for j in range(L + 1, j1):
            T = T @ est.increments[j - 1]
            if j >= j0 and j < j1 - 1:  # the block's last index may be re-recorded after a measurement
                assert np.abs(res.causal.poses[j] - T).max() < 1e-9
    t, P = est.causal_covariances()
    assert len(covs) == len(t) > 30
    by_index = dict(zip(est.causal_cov_index, P))
    for i, L, P_L in covs:
        ref = P_L
        for j in range(L + 1, i + 1):
            ref = lie.propagate_cov(ref, est.increments[j - 1], est.inc_covs[j - 1])
        assert np.abs(by_index[i] - ref).max() <= 1e-9 * np.abs(ref).max()


@pytest.mark.parametrize("keyframe", [0.7, 10.0])
def test_smoothed_poses_between_keys_are_the_conditional_mean_of_each_segment(keyframe):
    """The segments composed together (grouped by length, padded) give, pose by pose, the
    conditional mean of the odometry chain computed one segment at a time, step by step."""
    from aeromap_fg import lie

    gt, steps, meas = scenario(duration_s=60.0, delay=(0.2, 1.0), outliers=0.2)
    meas = [m for m in meas if not 20.0 < m.t_capture < 37.0]  # an outage: segments longer than a block
    est, res = run("isam2", gt, steps, meas, {"keyframe_interval_s": keyframe})
    keys = est.key_indices()
    assert len(set(np.diff(keys))) > 2  # segments of several lengths
    est_k = est._key_estimates()
    out = res.smoothed.poses
    for a, b in zip(keys[:-1], keys[1:]):
        F, C = [est_k[a]], [np.zeros((6, 6))]
        for i in range(a + 1, b + 1):
            F.append(F[-1] @ est.increments[i - 1])
            C.append(lie.propagate_cov(C[-1], est.increments[i - 1], est.inc_covs[i - 1]))
        w = np.linalg.solve(C[-1] + 1e-12 * np.eye(6), lie.log_se3(lie.inv_T(F[-1]) @ est_k[b]))
        for i in range(a + 1, b):
            D_ib = lie.inv_T(F[i - a]) @ F[-1]
            xi = C[i - a] @ lie.adjoint_inv(D_ib).T @ w
            ref = F[i - a] @ lie.exp_se3(xi)
            assert np.abs(out[i] - ref).max() < 1e-8, (a, b, i)
        assert np.abs(out[a] - est_k[a]).max() == 0.0


def test_nees_at_the_references_own_times_equals_the_interpolated_one():
    """NEES at the reference's own sample times reads them (no SLERP of the whole
    reference): the same figures as interpolating; off-sample times are still interpolated."""
    from aeromap_fg import lie
    from aeromap_fg.backend.consistency import nees_summary

    gt, steps, meas = scenario(duration_s=40.0, delay=(0.2, 1.0))
    est, res = run("fixed-lag", gt, steps, meas)
    t, P = est.causal_covariances()
    idx = np.searchsorted(res.causal.timestamps, t)
    fast = nees_summary(t, res.causal.poses[idx], P, gt)
    ref, inside = lie.interpolate_poses(gt.timestamps, gt.poses, t)
    assert inside.all()
    off = t.copy()
    off[:-1] += 1e-5  # off the samples by more than the 1 us tolerance (but inside the reference): SLERP
    slow = nees_summary(off, res.causal.poses[idx], P, gt)
    assert fast["n"] == slow["n"] == len(t)
    for key in ("anees", "anees_position", "nees_median"):
        assert abs(fast[key] - slow[key]) < 1e-4 * abs(slow[key]), key


def test_nees_at_epoch_times_interpolates_between_samples():
    """At epoch times (1.7e9 s) a time between two reference samples is interpolated, not
    read from the nearest sample (a relative tolerance once snapped it by up to 1.7 s)."""
    from aeromap_fg.backend.consistency import nees_summary
    from aeromap_fg.io.trajectory import Trajectory

    gt, steps, meas = scenario(duration_s=40.0, delay=(0.2, 1.0))
    est, res = run("fixed-lag", gt, steps, meas)
    t, P = est.causal_covariances()
    idx = np.searchsorted(res.causal.timestamps, t)
    half = np.minimum(t + 0.5 * np.median(np.diff(gt.timestamps)), gt.timestamps[-1])
    base = 1.7e9
    shifted = Trajectory(gt.timestamps + base, gt.poses)
    at_zero = nees_summary(half, res.causal.poses[idx], P, gt)
    at_epoch = nees_summary(half + base, res.causal.poses[idx], P, shifted)
    for key in ("anees", "anees_position", "nees_median"):
        assert abs(at_epoch[key] - at_zero[key]) < 1e-3 * abs(at_zero[key]), key


def test_measurements_checked_as_arrays_give_what_add_pose_one_by_one_gives():
    """The driver's array check lets through only what ``add_pose`` would take unchanged;
    the rest (a rotation 1e-9 off orthonormal, a covariance asymmetric by rounding, a
    non-finite one) still goes through ``add_pose``, which normalises or refuses it."""
    import dataclasses

    from aeromap_fg.backend.base import valid_as_given
    from aeromap_fg.errors import InputError
    from aeromap_fg.lie import exp_se3

    gt, steps, meas = scenario(duration_s=30.0, delay=(0.2, 1.0), outliers=0.1)
    meas = list(meas)
    bent = meas[3].T_world_body.copy()
    bent[:3, :3] = bent[:3, :3] @ (np.eye(3) + 1e-9 * np.array([[0, 1, 0], [0, 0, 0], [0, 0, 0]]))
    asym = meas[5].cov_xi.copy()
    asym[3, 4] += 1e-12 * asym.max()  # within add_pose's tolerance: symmetrised there
    meas[3] = dataclasses.replace(meas[3], T_world_body=bent)
    meas[5] = dataclasses.replace(meas[5], cov_xi=asym)
    meas[7] = dataclasses.replace(meas[7], T_world_body=meas[7].T_world_body @ exp_se3(np.r_[0.1, 0, 0, 0, 0, 0]))
    ok = valid_as_given(meas)
    assert not ok[3] and not ok[5] and ok[7] and ok.sum() == len(meas) - 2
    est = make_estimator("fixed-lag")
    est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    one_by_one = make_estimator("fixed-lag")
    one_by_one.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    for kind, i in [(k, i) for _, k, i in event_order(meas, steps)]:
        if kind == 0:
            one_by_one.add_odometry(steps[i])
        else:
            one_by_one.add_pose(meas[i])
    res = fuse(meas, steps, make_estimator("fixed-lag"), Estimate(gt.timestamps[0], gt.poses[0]))
    assert np.abs(res.causal.poses - one_by_one.trajectory("causal").poses).max() < 1e-9
    keys = ("received", "accepted", "rejected", "deferred")
    assert {k: res.stats[k] for k in keys} == {k: one_by_one.stats()[k] for k in keys}
    bad = dataclasses.replace(meas[9], cov_xi=np.full((6, 6), np.nan))
    assert not valid_as_given([bad])[0]
    with pytest.raises(InputError, match="measurement 9 .*covariance must be a finite"):
        fuse([*meas[:9], bad, *meas[10:]], steps, make_estimator("fixed-lag"), Estimate(gt.timestamps[0], gt.poses[0]))


def test_an_estimator_that_overrides_add_pose_gets_every_measurement_through_it():
    """The array check's short cut is the base class's ``add_pose``; a plug-in's own is never bypassed."""
    from aeromap_fg.backend.estimators.ekf import DelayedStateEKF

    class Counting(DelayedStateEKF):
        calls = 0

        def add_pose(self, measurement, where=None):
            type(self).calls += 1
            return super().add_pose(measurement, where)

    gt, steps, meas = scenario(duration_s=20.0, delay=(0.2, 1.0), outliers=0.0)
    fuse(meas, steps, Counting(make_estimator("ekf").config), Estimate(gt.timestamps[0], gt.poses[0]))
    assert Counting.calls == len(meas)


def test_fixed_lag_keeps_a_leaving_keys_marginal_every_smoothed_cov_record_s():
    gt, steps, meas = scenario(duration_s=60.0, delay=(0.2, 1.0))
    every, _ = run("fixed-lag", gt, steps, meas, {"fixed_lag": {"smoothed_cov_record_s": 0.0}})
    sampled, _ = run("fixed-lag", gt, steps, meas, {"fixed_lag": {"smoothed_cov_record_s": 10.0}})
    (t_all, P_all), (t, P) = every.smoothed_covariances(), sampled.smoothed_covariances()
    assert len(t_all) > 40 and 4 <= len(t) <= 6  # a key a second leaves the 5 s window; one kept per 10 s
    assert np.diff(t).min() >= 10.0 - 1e-6
    i = np.searchsorted(t_all, t)
    assert np.array_equal(t_all[i], t) and np.abs(P_all[i] - P).max() <= 1e-12 * np.abs(P).max()


def test_isam2_smoothed_covariances_are_computed_once_per_solver_state():
    """NEES and the run directory both ask for the smoothed marginals: GTSAM computes them once."""
    gt, steps, meas = scenario(duration_s=30.0, delay=(0.2, 1.0))
    est, _ = run("isam2", gt, steps, meas)
    calls = []
    marginal = est._marginal
    est._marginal = lambda k: calls.append(k) or marginal(k)
    t1, P1 = est.smoothed_covariances()
    n = len(calls)
    t2, P2 = est.smoothed_covariances()
    assert len(calls) == n and np.array_equal(t1, t2) and np.array_equal(P1, P2)
    P2[:] = 0.0  # a copy: the cache is not the caller's
    assert np.array_equal(est.smoothed_covariances()[1], P1)


@pytest.mark.parametrize("window", [None, 60.0])  # 60 s: no key leaves the causal window (its marginals are asked for before finish)
def test_isam2_smoothed_covariances_are_refreshed_when_the_solver_changes(window):
    """The cache follows the solver: a new update, then ``finish``, each give the marginals a
    fresh computation gives; nothing changed, the cached ones."""
    gt, steps, meas = scenario(duration_s=20.0)
    est = make_estimator("isam2", {"isam2": {"causal_window_s": window}})
    est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    half = len(steps) // 2
    for s in steps[:half]:
        est.add_odometry(s)
    early = [m for m in meas if m.t_capture < steps[half - 1].t_to]
    for m in early:
        est.add_pose(m)

    def check():
        t, P = est.smoothed_covariances()
        t_new, P_new = est._smoothed_marginals()
        assert np.array_equal(t, t_new) and np.array_equal(P, P_new)
        return P

    P_half = check()
    for s in steps[half:]:
        est.add_odometry(s)
    for m in meas[len(early):]:
        est.add_pose(m)
    P_all = check()
    assert P_all.shape != P_half.shape or not np.array_equal(P_all, P_half)
    est.finish()
    P_final = check()
    assert not np.array_equal(P_final, P_all)
    calls = []
    est._smoothed_marginals = lambda: calls.append(1)
    assert np.array_equal(est.smoothed_covariances()[1], P_final) and not calls  # reused


def test_timeline_adopts_the_validated_block_without_a_copy_and_copies_on_anything_else():
    """``_Grow.adopt``: appending the lent rows in order copies nothing; any other row makes
    it copy what it holds into storage of its own, never writing the lent array."""
    from aeromap_fg.backend.base import _Grow

    rows = np.arange(40.0).reshape(10, 2, 2)
    lent = rows.copy()
    g = _Grow((2, 2))
    g.reserve(10)
    g.adopt(lent)
    g.extend(lent[:4])
    g.append(lent[4])  # a single row in place too (a step after which a deferred measurement is ready)
    g.extend(lent[5:7])
    assert g.n == 7 and np.shares_memory(g.view, lent)
    g.extend(np.full((2, 2, 2), -1.0))  # not the lent rows 7, 8: copied out first
    assert not np.shares_memory(g.view, lent)
    assert np.array_equal(g.view[:7], rows[:7]) and (g.view[7:] == -1).all()
    assert np.array_equal(lent, rows)
    g2 = _Grow((2, 2))
    g2.adopt(lent)
    g2.extend(lent[:3])
    g2.append(lent[4])  # not row 3: copied
    assert not np.shares_memory(g2.view, lent) and np.array_equal(g2[3], rows[4])
    g2[1] = np.zeros((2, 2))  # a write: into its own copy
    assert np.array_equal(lent, rows) and (g2[1] == 0).all() and np.array_equal(g2[2], rows[2])


def test_timeline_indexes_only_the_rows_it_holds():
    """A negative index counts from the last row appended, not from the end of adopted
    storage (rows not yet appended); out of range is an IndexError."""
    from aeromap_fg.backend.base import _Grow

    rows = np.arange(40.0).reshape(10, 2, 2)
    g = _Grow((2, 2))
    g.adopt(rows)
    g.extend(rows[:3])
    assert np.array_equal(g[-1], rows[2]) and np.array_equal(g[np.int64(-3)], rows[0])
    assert len(g[1:]) == 2 and np.array_equal(g[1:], rows[1:3])
    for i in (3, -4, np.int64(9)):
        with pytest.raises(IndexError):
            g[i]


@pytest.mark.parametrize("name,delay", [("ekf", (0.2, 1.0)), ("fixed-lag", (0.2, 1.0)), ("isam2", 0.0)])
def test_fuse_keeps_the_odometry_block_in_place_and_returns_its_record(name, delay, monkeypatch):
    """``fuse`` lends the estimator its validated block (the timeline is the block's arrays)
    and returns the finished record without copies: the same run as with copies.  Without
    delay, measurements captured between two steps wait for the next one (deferred): that
    step is appended alone, in place too."""
    from aeromap_fg.backend import base

    import dataclasses

    gt, steps, meas = scenario(duration_s=30.0, delay=delay, outliers=0.1)
    if delay == 0.0:  # captured (and arriving) between two odometry steps
        meas = [dataclasses.replace(m, t_capture=m.t_capture + 0.05, t_arrival=m.t_capture + 0.05) for m in meas]
    block = base.OdometryBlock.from_steps(steps)
    est, res = run(name, gt, block, meas)
    assert (est.counts["deferred"] > 0) == (delay == 0.0)
    assert np.shares_memory(est.increments.view, block.T) and np.shares_memory(est.inc_covs.view, block.cov)
    assert np.shares_memory(res.causal.poses, est.causal_poses.view)
    copied = est.trajectory("causal")
    assert not np.shares_memory(copied.poses, est.causal_poses.view)
    assert not np.shares_memory(est.trajectory("smoothed").poses, est.causal_poses.view)
    monkeypatch.setattr(base.Estimator, "adopt_odometry", lambda self, T, cov: None)
    est2, res2 = run(name, gt, base.OdometryBlock.from_steps(steps), meas)
    assert not np.shares_memory(est2.increments.view, block.T)
    assert np.array_equal(res.causal.poses, res2.causal.poses)
    assert np.array_equal(res.smoothed.poses, res2.smoothed.poses)


def test_block_validation_in_chunks_normalises_and_refuses_as_one_array(monkeypatch):
    """``OdometryBlock.valid`` checks ``VALID_CHUNK`` steps at a time: a step off orthonormal
    or slightly asymmetric in a later chunk is normalised as ``add_odometry`` does it, and a
    bad step in a later chunk refuses the block (the steps are then given one by one)."""
    from aeromap_fg import lie
    from aeromap_fg.backend import base
    from aeromap_fg.io.covariance import check_covariance

    monkeypatch.setattr(base, "VALID_CHUNK", 8)
    _, steps, _ = scenario(duration_s=3.0)
    block = base.OdometryBlock.from_steps(steps)
    T, C = block.T.copy(), block.cov.copy()
    block.T[13, :3, :3] *= 1.0 + 1e-9
    block.cov[21, 0, 1] *= 1.0 + 1e-9
    assert block.valid(steps[0].t_from)
    off = T[13].copy()
    off[:3, :3] *= 1.0 + 1e-9
    assert np.array_equal(block.T[13], lie.orthonormalize(off)) and np.array_equal(block.T[:13], T[:13])
    bad_cov = C[21].copy()
    bad_cov[0, 1] *= 1.0 + 1e-9
    assert np.array_equal(block.cov[21], check_covariance(bad_cov, "x", semidefinite=True))
    assert np.array_equal(block.cov[:21], C[:21])
    bad = base.OdometryBlock.from_steps(steps)
    bad.cov[19] = -np.eye(6)
    assert not bad.valid(steps[0].t_from)
