"""A name registry for one plug-in family: built-ins by decorator, third parties by entry point."""

from __future__ import annotations

from importlib import metadata
from typing import Callable, Generic, TypeVar

from aeromap_fg.errors import PluginError

T = TypeVar("T")


class Registry(Generic[T]):
    """Classes registered under names; ``group`` is the ``importlib.metadata`` entry-point group."""

    def __init__(self, kind: str, group: str):
        self.kind = kind
        self.group = group
        self._classes: dict[str, type[T]] = {}

    def register(self, name: str) -> Callable[[type[T]], type[T]]:
        """Class decorator: make ``cls`` available as ``name`` (and set ``cls.name``)."""

        def deco(cls: type[T]) -> type[T]:
            cls.name = name
            self._classes[name] = cls
            return cls

        return deco

    def _load_entry_points(self) -> None:
        for ep in metadata.entry_points(group=self.group):
            if ep.name in self._classes:
                continue
            try:
                cls = ep.load()
            except Exception as exc:  # a broken third-party plug-in must not hide the built-ins
                raise PluginError(f"{self.kind} plug-in {ep.name!r} ({ep.value}) failed to load: {exc}") from exc
            cls.name = ep.name
            self._classes[ep.name] = cls

    def names(self) -> list[str]:
        """Every name accepted by :meth:`get` (built-ins and installed entry points)."""
        self._load_entry_points()
        return sorted(self._classes)

    def get(self, name: str) -> type[T]:
        """The class registered as ``name``; PluginError naming the known ones otherwise."""
        if name not in self._classes:
            self._load_entry_points()
        if name not in self._classes:
            raise PluginError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}")
        return self._classes[name]
