"""A small typed registry: one instance per pipeline stage.

Each entry is a factory ``cfg -> component`` registered together with its config
dataclass, and the pip extra it needs (``None`` for the core install). Third-party
components are found through entry points (group ``byogg.<stage>``), loaded lazily on
the first lookup.

Example:
    >>> from dataclasses import dataclass
    >>> R = Registry("demo")
    >>> @dataclass(frozen=True)
    ... class EchoConfig:
    ...     gain: float = 1.0
    >>> @R.register("echo", config=EchoConfig)
    ... def _make(cfg):
    ...     return ("echo", cfg.gain)
    >>> R.create("echo", gain=2.0)
    ('echo', 2.0)
"""

from __future__ import annotations

import dataclasses
import importlib.util
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Generic, TypeVar

from byogg.errors import ConfigError, RegistryError, UnknownComponentError

__all__ = ["Registry", "RegistryEntry"]

T = TypeVar("T")


@dataclass(frozen=True)
class RegistryEntry(Generic[T]):
    """One registered component.

    Attributes:
        name: lowercase snake-case name used on the command line.
        factory: callable taking the config instance and returning the component.
        config_cls: frozen dataclass holding the component's parameters.
        extra: pip extra needed (``None`` = core install).
        requires: importable modules the extra provides (checked by :meth:`Registry.available`).
        summary: one line for ``byogg list``.
    """

    name: str
    factory: Callable[[Any], T]
    config_cls: type | None
    extra: str | None
    requires: tuple[str, ...]
    summary: str


class Registry(Generic[T]):
    """Name -> factory mapping for one stage (``depth``, ``grasps``, ``odometry``, ``hand``)."""

    def __init__(self, stage: str) -> None:
        self.stage = stage
        self._entries: dict[str, RegistryEntry[T]] = {}
        self._plugins_loaded = False

    def register(
        self,
        name: str,
        *,
        config: type | None = None,
        extra: str | None = None,
        requires: tuple[str, ...] = (),
        summary: str = "",
    ) -> Callable[[Callable[[Any], T]], Callable[[Any], T]]:
        """Decorator registering ``factory`` under ``name``.

        Raises:
            RegistryError: if ``name`` is already registered or not snake case.
        """
        if not name or name != name.lower() or " " in name:
            raise RegistryError(f"{self.stage}: component names are lowercase snake case, got {name!r}")

        def deco(factory: Callable[[Any], T]) -> Callable[[Any], T]:
            if name in self._entries:
                raise RegistryError(f"{self.stage}: component {name!r} is already registered")
            doc = summary or (factory.__doc__ or "").strip().splitlines()[0:1]
            line = doc if isinstance(doc, str) else (doc[0] if doc else "")
            self._entries[name] = RegistryEntry(name, factory, config, extra, tuple(requires), line)
            return factory

        return deco

    def _load_plugins(self) -> None:
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for ep in entry_points(group=f"byogg.{self.stage}"):
            if ep.name not in self._entries:
                ep.load()  # the plugin module registers itself on import

    def unregister(self, name: str) -> None:
        """Remove ``name`` (to register another factory under it, or to undo a registration in a test).

        Raises:
            UnknownComponentError: ``name`` is not registered.
        """
        self.entry(name)
        del self._entries[name]

    def names(self) -> list[str]:
        """Registered names, sorted."""
        self._load_plugins()
        return sorted(self._entries)

    def entry(self, name: str) -> RegistryEntry[T]:
        """The entry for ``name``.

        Raises:
            UnknownComponentError: listing the valid names.
        """
        self._load_plugins()
        if name not in self._entries:
            raise UnknownComponentError(
                f"unknown {self.stage} component {name!r}; valid names: {', '.join(self.names())}"
            )
        return self._entries[name]

    def get_config_cls(self, name: str) -> type | None:
        return self.entry(name).config_cls

    def available(self, name: str) -> bool:
        """Whether every module the component needs can be imported (without importing it)."""
        return all(importlib.util.find_spec(m) is not None for m in self.entry(name).requires)

    def make_config(self, name: str, params: Mapping[str, Any] | None = None) -> Any:
        """Build the config dataclass of ``name`` from ``params``.

        Raises:
            ConfigError: on an unknown field name or a value the config rejects.
        """
        e = self.entry(name)
        params = dict(params or {})
        if e.config_cls is None:
            if params:
                raise ConfigError(f"{self.stage} component {name!r} takes no parameters, got {sorted(params)}")
            return None
        fields = {f.name for f in dataclasses.fields(e.config_cls)}
        unknown = sorted(set(params) - fields)
        if unknown:
            raise ConfigError(
                f"{self.stage}.{name}: unknown parameter(s) {unknown}; valid: {sorted(fields)}"
            )
        try:
            return e.config_cls(**params)
        except TypeError as exc:
            raise ConfigError(f"{self.stage}.{name}: {exc}") from exc

    def create(self, name: str, config: Any = None, **params: Any) -> T:
        """Create component ``name`` from a config instance or keyword parameters."""
        e = self.entry(name)
        if config is None:
            config = self.make_config(name, params)
        elif params:
            config = dataclasses.replace(config, **params)
        return e.factory(config)
