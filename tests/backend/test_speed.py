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


def test_rest_of_the_pending_chain_equals_its_composition():
    """After a key at k the pending chain k -> n is derived from L -> k and L -> n, not recomposed."""
    gt, steps, meas = scenario(duration_s=30.0, delay=(0.2, 1.0))
    est, _ = run("isam2", gt, steps, meas[:-4])
    L, n = est._keys[-1], est.times.n - 1
    k = (L + n) // 2
    assert L < k < n
    D_Lk, C_Lk = est._segment(L, k)
    D, C = est._rest_of_chain(D_Lk, C_Lk)
    D_ref, C_ref = est._segment(k, n)
    assert np.abs(D - D_ref).max() < 1e-9
    assert np.abs(C - C_ref).max() < 1e-9 * np.abs(C_ref).max()
