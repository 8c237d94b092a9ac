"""``isam2.causal_window_s``: the causal pass on a window, the whole flight solved at the end.

Against the whole-tree iSAM2 (``causal_window_s: null``) on the same inputs: the same
gate decisions, hence the same graph and the same final estimate; the causal output
equal to the linearisation of the keys that left the window (millimetres); what a
measurement older than the window and a re-anchoring on an old key do."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.backend import make_estimator
from aeromap_fg.backend.config import BackendConfig, as_config
from aeromap_fg.backend.driver import _replay
from aeromap_fg.errors import ConfigError
from aeromap_fg.types import Estimate, PoseMeasurement
from tests.backend.helpers import pos_err, run, scenario

WHOLE = {"isam2": {"causal_window_s": None}}


def _window(w: float) -> dict:
    return {"isam2": {"causal_window_s": w}}


def _diff(a, b) -> np.ndarray:
    return np.linalg.norm(a.positions - b.positions, axis=1)


@pytest.mark.parametrize("delay", [0.0, (0.2, 1.8)])
def test_windowed_pass_makes_the_same_decisions_and_final_estimate_as_the_whole_tree(delay):
    gt, steps, meas = scenario(duration_s=120.0, delay=delay, outliers=0.1)
    whole_est, whole = run("isam2", gt, steps, meas, WHOLE)
    est, res = run("isam2", gt, steps, meas, _window(10.0))
    assert res.stats["window_keys"] < 0.2 * res.stats["keys"]  # the causal pass held a window only
    assert [e.outcome for e in est.events] == [e.outcome for e in whole_est.events]
    assert res.stats["accepted"] == whole.stats["accepted"] > 80 and res.stats["dropped_late"] == 0
    if delay:
        assert res.stats["segment_splits"] == whole.stats["segment_splits"] > 0
    g, _ = est.factor_graph()
    g_whole, _ = whole_est.factor_graph()
    assert g.size() == g_whole.size()
    assert abs(g.error(est._isam.calculateEstimate()) - g_whole.error(whole_est._isam.calculateEstimate())) \
        < 1e-5 * g_whole.error(whole_est._isam.calculateEstimate())  # iSAM2 stops at its wildfire threshold
    assert _diff(res.smoothed, whole.smoothed).max() < 0.01
    assert _diff(res.causal, whole.causal).max() < 0.01
    # the smoothed NEES samples come from the final solve of the whole graph in both modes
    (t, P), (t_w, P_w) = est.smoothed_covariances(), whole_est.smoothed_covariances()
    assert np.array_equal(t, t_w) and np.abs(P - P_w).max() < 1e-3 * np.abs(P_w).max()
    assert pos_err(res.smoothed, gt).mean() < 0.9 * pos_err(res.causal, gt).mean()


def _delayed(meas, i: int, delay_s: float) -> list[PoseMeasurement]:
    m = meas[i]
    late = PoseMeasurement(m.t_capture, m.T_world_body, m.cov_xi, m.t_capture + delay_s, m.status, m.extras)
    return meas[:i] + meas[i + 1:] + [late]


def test_a_measurement_older_than_the_window_is_dropped_as_late():
    gt, steps, meas = scenario(duration_s=60.0, delay=0.0)
    i = 20  # arrives 15 s after its capture: inside a 20 s window, outside a 10 s one
    late = _delayed(meas, i, 15.0)
    t = meas[i].t_capture
    for cfg, outcome in ((WHOLE, "accepted"), (_window(20.0), "accepted"), (_window(10.0), "dropped_late")):
        est, res = run("isam2", gt, steps, late, cfg)
        ev = [e for e in est.events if abs(e.t_capture - t) < 1e-9]
        assert len(ev) == 1 and ev[0].outcome == outcome, (cfg, ev[0].outcome)
        if outcome == "accepted":
            assert res.stats["segment_splits"] >= 1  # it splits a segment of the past
    # a dropped measurement is not in the final graph either: the smoothed output is that
    # of the flight without it
    _, res = run("isam2", gt, steps, late, _window(10.0))
    _, without = run("isam2", gt, steps, meas[:i] + meas[i + 1:], _window(10.0))
    assert _diff(res.smoothed, without.smoothed).max() < 1e-6


def test_a_widening_needs_the_segments_first_key_inside_the_window():
    """A re-anchoring widens the segment into the anchoring fix's key: impossible once the
    key before it has left the window (the re-anchoring then tries the next fix)."""
    gt, steps, meas = scenario(duration_s=60.0, delay=0.0)
    est = make_estimator("isam2", _window(10.0))
    est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    _replay(meas, steps, est, progress=False)  # the causal pass, not finished
    keys = est._keys
    assert est._window.keys[0] > keys[1]
    assert not est._widen(keys[1], np.eye(6))  # the segment from key 0, long marginalised
    assert est._widen(keys[-1], np.eye(6))  # the newest segment: inside the window
    assert est.counts["reanchor_widenings"] == 0  # (a direct call: not counted as a re-anchoring)


def test_window_setting_is_checked():
    assert BackendConfig().isam2.causal_window_s is not None  # the default: windowed
    assert as_config(WHOLE).isam2.causal_window_s is None
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ConfigError, match="causal_window_s"):
            as_config(_window(bad))


def test_after_finish_the_estimator_is_a_whole_tree_one():
    """``finish`` hands the whole graph over to one ``gtsam.ISAM2``, segment indices
    included: a measurement applied after it (a split of an old segment) still works."""
    gt, steps, meas = scenario(duration_s=60.0, delay=0.0)
    est, res = run("isam2", gt, steps, meas, _window(10.0))
    assert res.stats["final_solve_s"] > 0 and res.stats["window_keys"] > 0
    a, b = est._keys[2], est._keys[3]
    k = (a + b) // 2
    size = est.factor_graph()[0].size()
    T, P = est._predict(k)  # splits the segment a-b of the final solver
    assert est._keys[3] == k and est.factor_graph()[0].size() == size + 1
    assert np.linalg.norm(T[:3, 3] - gt.poses[k][:3, 3]) < 10.0 and np.all(np.linalg.eigvalsh(P) > 0)


def test_the_windowed_graph_before_finish_is_a_clear_error():
    est = make_estimator("isam2", as_config(_window(10.0)))
    with pytest.raises(RuntimeError, match="call it first"):
        est.factor_graph()


def test_translation_threshold_relinearises_less_with_the_same_decisions():
    """``causal_relinearize_threshold_pos_m``: fewer variables relinearised in the causal window,
    the same gate decisions and the causal output within centimetres of the uniform 0.01."""
    from aeromap_fg.backend import fuse

    gt, steps, meas = scenario(duration_s=60.0, delay=(0.2, 1.0), outliers=0.1)
    runs = {}
    for tp in (None, 0.1):
        est = make_estimator("isam2", {"isam2": {"causal_relinearize_threshold_pos_m": tp}})
        relinearized = []
        solver_update = est._solver_update

        def counting(*args, est=est, out=relinearized, f=solver_update):
            idx = f(*args)
            out.append(est._causal.getISAM2Result().getVariablesRelinearized())
            return idx

        est._solver_update = counting
        res = fuse(meas, steps, est, Estimate(gt.timestamps[0], gt.poses[0]))
        runs[tp] = (est, res, sum(relinearized))
    (e0, r0, n0), (e1, r1, n1) = runs[None], runs[0.1]
    assert n1 < 0.8 * n0
    assert [ev.outcome for ev in e0.events] == [ev.outcome for ev in e1.events]
    d = np.linalg.norm(r0.causal.positions - r1.causal.positions, axis=1)
    assert d.mean() < 0.05 and d.max() < 0.5
    assert np.linalg.norm(r0.smoothed.positions - r1.smoothed.positions, axis=1).max() < 0.01
    with pytest.raises(ConfigError, match="causal_relinearize_threshold_pos_m"):
        make_estimator("isam2", {"isam2": {"causal_relinearize_threshold_pos_m": -1.0}})
