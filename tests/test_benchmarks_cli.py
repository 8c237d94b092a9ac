"""Every benchmark of ``aeromap_fg.benchmarks`` runs through ``aeromap-fg bench NAME``."""

from __future__ import annotations

import importlib

import pytest

from aeromap_fg.cli.bench import benchmark_names


@pytest.mark.parametrize("name", benchmark_names())
def test_every_benchmark_takes_its_arguments_through_main(name, capsys):
    module = importlib.import_module(f"aeromap_fg.benchmarks.{name}")
    with pytest.raises(SystemExit) as exit_:
        module.main(["--help"])  # what `aeromap-fg bench NAME --help` calls
    assert exit_.value.code == 0 and "usage:" in capsys.readouterr().out
