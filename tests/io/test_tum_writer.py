"""``write_tum`` writes, byte for byte, what ``%`` formatting of every row writes (the text
of the writer before it was vectorised), on flight-like values and on adversarial ones."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg import lie
from aeromap_fg.io.covariance import write_covariances
from aeromap_fg.io.trajectory import _TUM_DECIMALS, _format_fixed_fast, format_fixed, read_tum, write_tum


def _reference(data: np.ndarray, decimals=_TUM_DECIMALS) -> bytes:
    line = " ".join(f"%.{d}f" for d in decimals) + "\n"
    return ((line * len(data)) % tuple(np.asarray(data, dtype=float).ravel().tolist())).encode()


def _flight(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.cumsum(rng.uniform(0.01, 0.05, n))
    poses = np.array([lie.exp_se3(np.r_[rng.normal(0, 2.0, 3), rng.normal(0, 3e4, 3)]) for _ in range(n)])
    return t, poses


def test_flight_like_rows_are_the_percent_format_and_take_the_fast_path():
    t, poses = _flight(3000)
    data = np.column_stack([t, lie.tum_rows_from_poses(poses)])
    fast = _format_fixed_fast(data, _TUM_DECIMALS)
    assert fast is not None  # the vectorised path is the one measured
    assert fast == _reference(data)


def test_write_tum_file_is_byte_identical_and_reads_back(tmp_path):
    t, poses = _flight(500, seed=1)
    path = write_tum(tmp_path / "x.tum", t, poses, header="aeromap-fg ekf (causal)\nsecond line")
    rows = np.column_stack([t, lie.tum_rows_from_poses(poses)])
    assert path.read_bytes() == b"# aeromap-fg ekf (causal)\n# second line\n" + _reference(rows)
    back = read_tum(path)
    assert np.abs(back.positions - poses[:, :3, 3]).max() <= 5e-7


ADVERSARIAL = [
    0.0, -0.0, 1e-300, -1e-300, -1e-7, -4e-7, -5e-7, -6e-7, 5e-7, 4.9999999e-7,
    0.0078125, -0.0078125, 1 / 128, 3 / 256, 0.5e-6, 1.5e-6, 2.5e-6, 0.1234565, 0.1234575,
    0.9999995, -0.9999995, 9.9999995, 99999.9999995, 999999.9999995, 0.99999999999,
    1e9 + 0.0000005, 123456789.123456, 4503599.627370496, 2.0 ** 40, -(2.0 ** 40), 1e12, 1e15, 1e17,
    np.nextafter(0.0000005, 0), np.nextafter(0.0000005, 1), np.nextafter(0.0078125, 0), np.nextafter(0.0078125, 1),
    np.nextafter(2.5e-6, 0), np.nextafter(2.5e-6, 1), 1.0000000005, 0.0000000005, -0.0000000005, 0.9999999995,
]


@pytest.mark.parametrize("column", [0, 1, 4, 7])  # a 6-decimal and a 9-decimal column each
def test_adversarial_values_give_the_percent_format(column):
    """Halfway cases (exact in binary, and one ulp either side), negatives that round to
    zero, carries into the integer part, and values too large for the vectorised path."""
    rng = np.random.default_rng(7)
    base = rng.uniform(-10, 10, (len(ADVERSARIAL), 8))
    data = base.copy()
    data[:, column] = ADVERSARIAL
    assert format_fixed(data, _TUM_DECIMALS) == _reference(data)
    for v in ADVERSARIAL:  # one at a time: the fast path where it is sure of every digit
        row = base[:1].copy()
        row[0, column] = v
        assert format_fixed(row, _TUM_DECIMALS) == _reference(row)


def test_random_values_near_rounding_points_give_the_percent_format():
    rng = np.random.default_rng(11)
    k = rng.integers(-10**7, 10**7, 4000)
    for d, col in ((6, 0), (9, 5)):
        # values at and within a few ulps of the halfway points of the last decimal
        half = (k + 0.5) / 10.0 ** d
        ulps = rng.integers(-3, 4, len(k))
        vals = half + ulps * np.spacing(half)
        data = rng.uniform(-1, 1, (len(k), 8))
        data[:, col] = vals
        assert format_fixed(data, _TUM_DECIMALS) == _reference(data)
        data[:, col] = rng.uniform(-1e5, 1e5, len(k)) if d == 6 else rng.uniform(-1, 1, len(k))
        assert _format_fixed_fast(data, _TUM_DECIMALS) == _reference(data)


def test_non_finite_and_empty():
    data = np.zeros((3, 8))
    data[1, 2] = np.nan
    data[2, 5] = -np.inf
    assert format_fixed(data, _TUM_DECIMALS) == _reference(data)
    assert format_fixed(np.zeros((0, 8)), _TUM_DECIMALS) == b""


@pytest.mark.parametrize("smoothed_same", [True, False])
def test_run_directory_trajectories_are_byte_identical_to_the_percent_writer(tmp_path, smoothed_same):
    """``write_run_files`` formats a filter's smoothed output (equal to its causal one) once:
    both files are still exactly the rows of the ``%`` writer under their own headers."""
    from types import SimpleNamespace

    from aeromap_fg.backend.config import BackendConfig
    from aeromap_fg.io.rundir import write_run_files
    from aeromap_fg.io.trajectory import Trajectory

    t, poses = _flight(400, seed=2)
    other = poses.copy()
    other[:, :3, 3] += 0.25
    causal = Trajectory(t, poses)
    smoothed = Trajectory(t.copy(), poses.copy() if smoothed_same else other)
    result = SimpleNamespace(causal=causal, smoothed=smoothed, stats={"n": 1})
    rng = np.random.default_rng(4)
    A = rng.normal(size=(20, 6, 6))
    cov = (t[::20], A @ np.swapaxes(A, 1, 2) + np.eye(6))
    other_cov = (cov[0], cov[1] * 1.5)
    estimator = SimpleNamespace(causal_covariances=lambda: cov,
                                smoothed_covariances=lambda: cov if smoothed_same else other_cov)
    write_run_files(tmp_path, label="ekf", result=result, config=BackendConfig(), inputs={}, estimator=estimator)
    for name, traj in (("causal", causal), ("smoothed", smoothed)):
        rows = np.column_stack([traj.timestamps, lie.tum_rows_from_poses(traj.poses)])
        expected = f"# aeromap-fg ekf ({name})\n".encode() + _reference(rows)
        assert (tmp_path / f"{name}.tum").read_bytes() == expected
    ref_dir = tmp_path / "ref"
    ref_dir.mkdir()
    for name, c in (("causal", cov), ("smoothed", cov if smoothed_same else other_cov)):
        write_covariances(ref_dir / "x.csv", *c)
        assert (tmp_path / f"{name}_cov.csv").read_bytes() == (ref_dir / "x.csv").read_bytes()


def test_tum_text_in_chunks_is_the_whole_array_formatted_at_once():
    """``tum_text`` converts and formats chunk by chunk (its quaternions too): the bytes of
    the whole array's quaternions formatted by ``%``, across several chunks."""
    from aeromap_fg.io.trajectory import _CHUNK, tum_text

    t, poses = _flight(2 * _CHUNK + 77, seed=5)
    assert tum_text(t, poses) == _reference(np.column_stack([t, lie.tum_rows_from_poses(poses)]))
    assert tum_text(t[:0], poses[:0]) == b""
    with pytest.raises(ValueError):
        tum_text(t[:-1], poses)


def test_covariance_csv_is_byte_identical_to_the_csv_writer(tmp_path):
    """``write_covariances`` joins the fields itself: the bytes ``csv.writer`` wrote before,
    on values whose shortest repr takes every form (exponents, negatives, integers)."""
    import csv
    import io

    from aeromap_fg.io.covariance import COV_HEADER, format_float, read_covariances

    rng = np.random.default_rng(9)
    A = rng.normal(size=(50, 6, 6)) * 10.0 ** rng.integers(-12, 6, (50, 1, 1))
    covs = A @ np.swapaxes(A, 1, 2) + 1e-9 * np.eye(6)
    covs[0] = np.eye(6)  # integral values: "1.0", "0.0"
    t = 1.7e9 + np.cumsum(rng.uniform(0.01, 2.0, 50))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COV_HEADER)
    for ti, c in zip(t, covs.reshape(-1, 36)):
        w.writerow([format_float(ti), *map(format_float, c)])
    path = write_covariances(tmp_path / "c.csv", t, covs)
    assert path.read_bytes() == buf.getvalue().encode()
    back_t, back = read_covariances(path)
    assert np.array_equal(back_t, t) and np.array_equal(back, covs)
