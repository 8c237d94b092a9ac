"""The back-end bench's cached inputs: read back memory-mapped, equal to what was simulated."""

from __future__ import annotations

import argparse

import numpy as np

from aeromap_fg.benchmarks.backend import make_inputs, read_inputs


def test_cached_inputs_read_back_memory_mapped_and_equal(tmp_path):
    args = argparse.Namespace(cache=str(tmp_path), minutes=0.5, rate=10.0, outliers=0.05, seed=3,
                              odometry_noise_model="per_step")
    path = make_inputs(args)
    gt, odo, meas = read_inputs(path)
    with np.load(path) as z:
        assert np.array_equal(gt.poses, z["gt_T"]) and np.array_equal(odo.T, z["odo_T"])
        assert np.array_equal(odo.cov, z["odo_cov"]) and np.array_equal(odo.t_to, z["odo_t_to"])
        assert [m.t_capture for m in meas] == z["m_t"].tolist()
        assert np.array_equal(np.array([m.cov_xi for m in meas]), z["m_cov"])
    assert isinstance(odo.T.base, np.memmap) or isinstance(odo.T.base.base, np.memmap)  # no copy
    assert odo.valid(float(odo.t_from[0]))
    again = read_inputs(path)[1]  # from the .arrays directory made the first time
    assert np.array_equal(again.T, odo.T) and (tmp_path / path.with_suffix(".arrays").name / "done").exists()


def test_a_regenerated_npz_is_unpacked_again(tmp_path):
    args = argparse.Namespace(cache=str(tmp_path), minutes=0.2, rate=10.0, outliers=0.05, seed=3,
                              odometry_noise_model="per_step")
    path = make_inputs(args)
    read_inputs(path)
    with np.load(path) as z:  # the same cache name with other contents (e.g. a changed simulator)
        arrays = {k: z[k] for k in z.files}
    arrays["odo_T"] = arrays["odo_T"].copy()
    arrays["odo_T"][:, 0, 3] += 1.0
    np.savez(path, **arrays)
    assert np.array_equal(read_inputs(path)[1].T, arrays["odo_T"])
