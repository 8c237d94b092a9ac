"""The one plug-in registry: matchers, adapters, pose solvers, odometry sources, estimators.

Each family is a :class:`Registry` with *lazy built-ins* (``name -> "module:attr"``,
imported only when chosen, so torch costs nothing until a learned matcher is built),
classes registered at run time with :meth:`Registry.register`, and third-party plug-ins
from an ``importlib.metadata`` entry-point group::

    [project.entry-points."aeromap_fg.matchers"]
    my-matcher = "my_pkg.module:MyMatcher"

An unknown name or a bad option is a :class:`~aeromap_fg.errors.PluginError` (a
ConfigError) naming the known ones; a broken third-party plug-in is reported by name and
skipped, never hiding the built-ins (``aeromap-fg plugins`` lists every family).
"""

from __future__ import annotations

import importlib
import inspect
import logging
from importlib import metadata
from typing import Any, Callable, Generic, TypeVar

from aeromap_fg.errors import PluginError

log = logging.getLogger(__name__)

T = TypeVar("T")


def _import(target: str) -> Any:
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    return getattr(obj, attr) if attr else obj


class Registry(Generic[T]):
    """Named factories of one plug-in family.

    ``kind``: the family's name in messages; ``group``: its entry-point group; ``base``:
    ``"module:Class"`` every built object must be an instance of (checked after
    construction: factories may be functions); ``builtins``: ``name -> "module:attr"``.
    """

    def __init__(self, kind: str, group: str, base: str | None = None, builtins: dict[str, str] | None = None):
        self.kind = kind
        self.group = group
        self._base = base
        self._lazy = dict(builtins or {})
        self._loaded: dict[str, Callable[..., T]] = {}
        self._broken: dict[str, str] = {}

    # --- registration -------------------------------------------------------------------
    def register(self, name: str) -> Callable[[Callable[..., T]], Callable[..., T]]:
        """Decorator: make a class (or factory) available as ``name`` (and set ``.name``)."""

        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            if inspect.isclass(factory):
                factory.name = name
            self._loaded[name] = factory
            return factory

        return deco

    def entry_points(self) -> dict[str, metadata.EntryPoint]:
        """Installed entry points of this family's group, by name."""
        return {ep.name: ep for ep in metadata.entry_points(group=self.group)}

    # --- lookup -------------------------------------------------------------------------
    def builtin_names(self) -> list[str]:
        """Built-in names, in the order they were declared."""
        return list(dict.fromkeys([*self._lazy, *self._loaded]))

    def names(self) -> list[str]:
        """Every name :meth:`get` may accept: built-ins first, then entry points (not loaded)."""
        builtins = self.builtin_names()
        return builtins + sorted(set(self.entry_points()) - set(builtins))

    def get(self, name: str) -> Callable[..., T]:
        """The class or factory registered as ``name``; PluginError naming the known ones."""
        if name in self._loaded:
            return self._loaded[name]
        if name in self._lazy:
            factory = _import(self._lazy[name])
        else:
            ep = self.entry_points().get(name)
            if ep is None:
                raise PluginError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}")
            try:
                factory = ep.load()
            except Exception as exc:  # a broken third-party plug-in is reported, never a traceback
                self._broken[name] = str(exc)
                raise PluginError(f"{self.kind} plug-in {name!r} ({ep.value}) failed to load: {exc}") from None
            base = self.base()
            if base is not None and inspect.isclass(factory) and not issubclass(factory, base):
                raise PluginError(f"{self.kind} plug-in {name!r} is not a {base.__name__} subclass: {factory!r}")
        if inspect.isclass(factory):
            factory.name = name
        self._loaded[name] = factory
        return factory

    def base(self) -> type | None:
        """The family's base class (imported on first use)."""
        return None if self._base is None else _import(self._base)

    def create(self, name: str, **config: Any) -> T:
        """Build ``name`` with keyword ``config``: unknown options and bad values are PluginErrors."""
        factory = self.get(name)
        target = factory.__init__ if inspect.isclass(factory) else factory
        # a class without its own __init__ takes no options (object.__init__'s *args, **kwargs say otherwise)
        params = {} if target is object.__init__ else inspect.signature(target).parameters
        if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
            allowed = [p for p in params if p != "self"]
            unknown = sorted(set(config) - set(allowed))
            if unknown:
                raise PluginError(f"{self.kind} {name!r}: unknown options {unknown} (allowed: {allowed})")
        try:
            obj = factory(**config)
        except TypeError as exc:
            raise PluginError(f"{self.kind} {name!r}: bad configuration {config}: {exc}") from None
        base = self.base()
        if base is not None and not isinstance(obj, base):
            raise PluginError(f"{self.kind} plug-in {name!r} is not a {base.__name__} (got {type(obj).__name__})")
        return obj

    def describe(self) -> dict[str, str]:
        """``name -> "ok" | error`` for every name, loading each one (for ``aeromap-fg plugins``).

        A built-in whose optional dependency is missing (the ``[learned]`` extra) still
        loads: its dependency is imported when it is built.
        """
        out = {}
        for name in self.names():
            try:
                self.get(name)
                out[name] = "ok"
            except PluginError as exc:
                log.warning("%s", exc)
                out[name] = str(exc)
        return out


MATCHERS: Registry = Registry("matcher", "aeromap_fg.matchers", "aeromap_fg.frontend.matchers.base:Matcher", {
    "auto": "aeromap_fg.frontend.matchers.auto:make_auto",
    "sift": "aeromap_fg.frontend.matchers.sift:SiftMatcher",
    "aliked-lightglue": "aeromap_fg.frontend.matchers.aliked_lightglue:AlikedLightGlueMatcher",
    "xfeat-lighterglue": "aeromap_fg.frontend.matchers.xfeat_lighterglue:XFeatLighterGlueMatcher",
    "roma": "aeromap_fg.frontend.matchers.roma:RomaMatcher",
})

ADAPTERS: Registry = Registry("adapter", "aeromap_fg.adapters", "aeromap_fg.frontend.adapters.base:ScaleYawAdapter", {
    "none": "aeromap_fg.frontend.adapters.none:NoAdapter",
    "fourier-mellin": "aeromap_fg.frontend.adapters.fourier_mellin:FourierMellinAdapter",
    "learned": "aeromap_fg.frontend.adapters.learned:LearnedAdapter",
})

ODOMETRY: Registry = Registry("odometry source", "aeromap_fg.odometry", "aeromap_fg.odometry.base:OdometrySource", {
    "ref-odom": "aeromap_fg.odometry.ref_odom:RefOdometry",
    "file": "aeromap_fg.odometry.file:FileOdometry",
    "orb-vo": "aeromap_fg.odometry.orb_vo:OrbVisualOdometry",
})

ESTIMATORS: Registry = Registry("estimator", "aeromap_fg.estimators", "aeromap_fg.backend.base:Estimator", {
    "ekf": "aeromap_fg.backend.estimators.ekf:DelayedStateEKF",
    "fixed-lag": "aeromap_fg.backend.estimators.fixed_lag:FixedLagSmoother",
    "isam2": "aeromap_fg.backend.estimators.isam2:Isam2Smoother",
})

#: The last step of a registration: matches -> camera pose (``frontend.pose_solver``).
POSE_SOLVERS: Registry = Registry("pose solver", "aeromap_fg.pose_solvers", "aeromap_fg.frontend.solvers:PoseSolver", {
    "dem-pnp": "aeromap_fg.frontend.solvers:DemPnP",
    "homography": "aeromap_fg.frontend.solvers:HomographySolver",
    "footprint-pnp": "aeromap_fg.frontend.solvers:FootprintPnP",
})

#: Every family, by the name ``aeromap-fg plugins`` shows.
FAMILIES: dict[str, Registry] = {"matcher": MATCHERS, "adapter": ADAPTERS, "pose-solver": POSE_SOLVERS,
                                 "odometry": ODOMETRY, "estimator": ESTIMATORS}
