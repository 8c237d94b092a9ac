"""The one plug-in registry: lazy built-ins, entry points, broken plug-ins reported and skipped."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import cv2
import numpy as np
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


def test_pose_solvers_are_one_family_named_by_the_config():
    from aeromap_fg.frontend.localizer import LocalizerConfig
    from aeromap_fg.frontend.solvers import PoseSolver
    from aeromap_fg.plugins import POSE_SOLVERS

    assert POSE_SOLVERS.builtin_names()[:3] == ["dem-pnp", "homography", "footprint-pnp"]
    assert all(isinstance(POSE_SOLVERS.create(n), PoseSolver) for n in POSE_SOLVERS.builtin_names()[:3])
    assert LocalizerConfig().pose_solver == "dem-pnp"
    # the former key still names the method (users' YAMLs), and is resolved into the new one
    assert LocalizerConfig.from_mapping({"baseline": "footprint-pnp"}).pose_solver == "footprint-pnp"
    assert LocalizerConfig.from_mapping({"baseline": "none"}).pose_solver == "dem-pnp"
    for key in ("pose_solver", "baseline"):
        with pytest.raises(PluginError) as err:
            LocalizerConfig.from_mapping({key: "nope"})
        message = str(err.value)
        assert "\n" not in message and message.startswith("unknown pose solver 'nope'; known: dem-pnp, homography, footprint-pnp")
    for explicit in ("footprint-pnp", "dem-pnp"):  # an explicit dem-pnp is not overridden by the former key
        with pytest.raises(ConfigError, match="disagree"):
            LocalizerConfig.from_mapping({"baseline": "homography", "pose_solver": explicit})
    assert LocalizerConfig.from_mapping({"baseline": "homography", "pose_solver": "homography"}).pose_solver == "homography"
    with pytest.raises(PluginError, match=r"pose solver 'dem-pnp': unknown options \['colour'\]"):
        POSE_SOLVERS.create("dem-pnp", colour="red")


def test_a_registered_pose_solver_is_used_by_the_localizer(monkeypatch):
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.frontend.solvers import DemPnP, PoseSolver, SolverOutcome
    from aeromap_fg.plugins import POSE_SOLVERS
    from tests.frontend.synthetic import SimCamera, body_pose, make_world, render

    calls = []
    monkeypatch.setattr(POSE_SOLVERS, "_loaded", dict(POSE_SOLVERS._loaded))  # the test's plug-in does not outlive it

    @POSE_SOLVERS.register("test-refuses-all")
    class RefusesAll(PoseSolver):
        def __init__(self, reason: str = "refused_by_plugin"):
            self.reason = reason

        def solve(self, matches, scene):
            calls.append((len(matches), matches.threshold_uav_px, matches.threshold_map_px))
            return SolverOutcome(self.reason, None, len(matches))

    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur((rng.random((500, 500, 3)) * 255).astype(np.uint8), (0, 0), 1.5)
    site, dsm = make_world(texture, gsd=2.0, relief_m=10.0, n_buildings=0)
    camera = SimCamera(240, 180, 200.0)
    T = body_pose(20.0, -30.0, 400.0 + 300.0, 0.4)
    image = render(site, dsm, camera, T @ camera.T_body_camera((0.0, 0.0, 0.0)))
    loc = Localizer(site, camera, {"matcher": "sift", "pose_solver": "test-refuses-all", "pose_solver_config": {"reason": "nope"}})
    assert isinstance(loc.pose_solver, RefusesAll) and loc.pose_solver.reason == "nope"
    assert not isinstance(loc.pose_solver, DemPnP)
    m = loc.localize(image, 0.0, (0.0, 0.0, 0.0), T)
    assert m.status == "nope" and calls and all(n >= 12 and thr_uav > 0 and thr_map > 0 for n, thr_uav, thr_map in calls)
    assert Localizer(site, camera, {"matcher": "sift"}).localize(image, 0.0, (0.0, 0.0, 0.0), T).status == "ok"
