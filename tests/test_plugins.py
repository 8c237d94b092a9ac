"""The one plug-in registry: lazy built-ins, entry points, broken plug-ins reported and skipped."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import pytest

from aeromap_fg.cli import main
from aeromap_fg.errors import ConfigError, PluginError
from aeromap_fg.plugins import ADAPTERS, ESTIMATORS, FAMILIES, MATCHERS, ODOMETRY, Registry


def _broken_ep(name: str) -> SimpleNamespace:
    def load():
        raise ImportError("No module named 'missing_dep'")

    return SimpleNamespace(name=name, value="third_party.mod:Thing", load=load)


def test_every_family_lists_its_builtins_without_importing_them():
    # (other tests may register classes of their own at run time: those come after these)
    assert MATCHERS.builtin_names()[:5] == ["auto", "sift", "aliked-lightglue", "xfeat-lighterglue", "roma"]
    assert ADAPTERS.builtin_names()[:3] == ["none", "fourier-mellin", "learned"]
    assert ODOMETRY.builtin_names()[:3] == ["ref-odom", "file", "orb-vo"]
    assert ESTIMATORS.builtin_names()[:3] == ["ekf", "fixed-lag", "isam2"]
    # every lazy target resolves to what it names (a typo here would only show when chosen)
    for registry in FAMILIES.values():
        for name in registry.builtin_names():
            assert callable(registry.get(name)), name


def test_broken_entry_point_is_reported_and_never_hides_builtins(monkeypatch):
    monkeypatch.setattr(MATCHERS, "entry_points", lambda: {"bad": _broken_ep("bad")})
    assert "sift" in MATCHERS.names() and "bad" in MATCHERS.names()
    assert MATCHERS.create("sift").name == "sift"
    with pytest.raises(PluginError, match=r"matcher plug-in 'bad' \(third_party.mod:Thing\) failed to load: No module"):
        MATCHERS.get("bad")
    status = MATCHERS.describe()
    assert status["sift"] == "ok" and "failed to load" in status["bad"]


def test_unknown_name_and_bad_option_are_one_error_type():
    reg = Registry("widget", "aeromap_fg.no_such_group", builtins={"dict": "builtins:dict"})

    class Widget:
        def __init__(self, size: int = 1):
            if size < 0:
                raise ConfigError("widget size must be >= 0")
            self.size = size

    reg.register("widget")(Widget)
    assert reg.names() == ["dict", "widget"]
    assert reg.create("widget", size=3).size == 3 and Widget.name == "widget"
    with pytest.raises(PluginError, match=r"unknown widget 'nope'; known: dict, widget"):
        reg.get("nope")
    with pytest.raises(PluginError, match=r"widget 'widget': unknown options \['colour'\]"):
        reg.create("widget", colour="red")
    with pytest.raises(ConfigError, match="size must be"):  # a plug-in's own validation passes through
        reg.create("widget", size=-1)
    assert issubclass(PluginError, ConfigError)


def test_entry_point_of_the_wrong_type_is_refused(monkeypatch):
    monkeypatch.setattr(ESTIMATORS, "entry_points", lambda: {"int": SimpleNamespace(name="int", value="builtins:int", load=lambda: int)})
    with pytest.raises(PluginError, match="not a Estimator subclass"):
        ESTIMATORS.get("int")


def test_plugins_command_lists_families(monkeypatch, capsys):
    monkeypatch.setattr(ODOMETRY, "entry_points", lambda: {"wheel": _broken_ep("wheel")})
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "odometry: ref-odom, file, orb-vo" in out.replace("  ", " ") or "ref-odom" in out
    assert "wheel" in out and "failed to load" in out and "sift" in out


def test_cli_choices_come_from_the_registry(monkeypatch, capsys):
    class Wheel:
        pass

    monkeypatch.setattr(ODOMETRY, "entry_points", lambda: {"wheel": SimpleNamespace(name="wheel", value="x:Wheel", load=lambda: Wheel)})
    with pytest.raises(SystemExit):
        main(["fuse", "--help"])
    assert "wheel" in capsys.readouterr().out
