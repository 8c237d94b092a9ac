"""Helpers of the reliability tests: a `fuse` command line and the one-line-error check."""

from __future__ import annotations

from aeromap_fg.cli import main


def fuse_argv(inputs: dict, out, *extra: str, measurements: str = "m") -> list[str]:
    """``aeromap-fg fuse`` (ref-odom, ekf) on ``inputs[measurements]`` with the reference ``inputs["gt"]``."""
    return ["fuse", "--odometry", "ref-odom", "--gt", str(inputs["gt"]), "--measurements", str(inputs[measurements]),
            "--estimator", "ekf", "--out", str(out), *extra]


def cli_fails(capsys, argv: list[str], *match: str) -> str:
    """Run the CLI and assert it exits 1 with one line on stderr (no traceback) holding every ``match``."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 1, (rc, err)
    assert "Traceback" not in err and err.strip().count("\n") == 0, err
    for m in match:
        assert m in err, err
    return err
