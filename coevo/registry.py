"""One generic registry, used by every family (terrains, encoders, constraint
handlers, optimizers, schedules).

A registry maps a name to a member (a class, a factory function or data), a
one-line description and the member's pydantic config (``kind`` literal). A
duplicate name is an error; an unknown name lists the known ones. Every family is
built the same way: ``FAMILY.build(spec, *args)`` takes a config, a mapping with
``kind`` or a registered name, validates it against the members registered now
(``FAMILY.config``) and calls the family's ``make(member, config, *args)``.

Members may live in other packages (``coevo.plugins``): a name the registry does
not hold loads the installed plugins once before it is reported unknown, and
whatever is told of registrations (``on_register``: the run config rebuilds its
unions) hears of those made after it was imported.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Annotated, Any, Callable, Generic, Iterator, Literal, TypeVar, Union

T = TypeVar("T")


class UnknownNameError(KeyError, ValueError):
    """Raised for a name the registry does not hold; the message lists the known ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class Entry(Generic[T]):
    name: str
    member: T
    description: str
    config: Any = None  # the member's config model, where the member does not carry it as ``Config``
    module: str | None = None  # the module that registered it (a plugin's, or coevo's own)

    @property
    def config_model(self) -> Any:
        """The member's config model (registered with it, else its ``Config``; None: none)."""
        return self.config if self.config is not None else getattr(self.member, "Config", None)


def _call(member: Any, config: Any, *args: Any, **kwargs: Any) -> Any:
    """The default way to build a member: ``member(config, *args, **kwargs)``."""
    return member(config, *args, **kwargs)


class Registry(Generic[T]):
    """Named members of one family.

    >>> r = Registry[int]("number")
    >>> r.register("one", 1, "the first")
    1
    >>> r.get("one")
    1
    """

    def __init__(self, family: str, make: Callable[..., Any] = _call) -> None:
        self.family = family
        self._entries: dict[str, Entry[T]] = {}
        self._make = make
        self._listeners: list[Callable[[], None]] = []
        self._adapters: dict[tuple[str, ...], Any] = {}

    def register(self, name: str, member: T, description: str, config: Any = None) -> T:
        if name in self._entries:
            raise ValueError(f"{self.family} {name!r} is already registered")
        if not description or "\n" in description:
            raise ValueError(f"{self.family} {name!r} needs a one-line description")
        self._entries[name] = Entry(name, member, description, config, _registering_module())
        for listener in list(self._listeners):
            listener()
        return member

    def on_register(self, listener: Callable[[], None]) -> None:
        """Call ``listener()`` after every later registration (e.g. to rebuild a union)."""
        self._listeners.append(listener)

    def __call__(self, name: str, description: str):
        """Decorator form: ``@REGISTRY("name", "one line")``."""

        def deco(member: T) -> T:
            return self.register(name, member, description)

        return deco

    def get(self, name: str) -> T:
        return self.entry(name).member

    def entry(self, name: str) -> Entry[T]:
        """The entry of ``name``; a name not held loads the plugins, then is an
        ``UnknownNameError`` listing the known names."""
        if name not in self._entries and isinstance(name, str):
            from coevo.plugins import load_plugins

            load_plugins()
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            known = ", ".join(sorted(self._entries)) or "(none)"
            raise UnknownNameError(
                f"unknown {self.family} {name!r}; known: {known}"
            ) from None

    def resolve(self, name_or_member):
        """A registered name becomes its member; anything else is returned as is."""
        return self.get(name_or_member) if isinstance(name_or_member, str) else name_or_member

    def names(self) -> list[str]:
        return list(self._entries)

    def entries(self) -> list[Entry[T]]:
        return list(self._entries.values())

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def config_union(self) -> Any:
        """The discriminated union (on ``kind``) of the members' config models, in
        registration order: what a run config holds, derived here (the one place)
        so a new member is one module plus one registration."""
        from pydantic import Field

        models = tuple(e.config_model for e in self._entries.values())
        return Annotated[Union[models], Field(discriminator="kind")]

    def adapter(self) -> Any:
        """A pydantic ``TypeAdapter`` of `config_union` as the registry holds it now."""
        key = tuple(self._entries)
        if key not in self._adapters:
            from pydantic import TypeAdapter

            self._adapters[key] = TypeAdapter(self.config_union())
        return self._adapters[key]

    def config(self, spec: Any) -> Any:
        """A member's pydantic config from ``spec``: a config model (as is), a
        registered name (that member's config with its defaults) or a mapping with
        ``kind`` (validated against the members registered now)."""
        if isinstance(spec, str):
            model = self.entry(spec).config_model
            return spec if model is None else model()
        if hasattr(type(spec), "model_fields"):  # a pydantic model
            return spec
        spec = dict(spec)
        if isinstance(spec.get("kind"), str):
            self.entry(spec["kind"])  # an unknown kind: plugins loaded, else the known ones listed
        return self.adapter().validate_python(spec)

    def build(self, spec: Any, *args: Any, **kwargs: Any) -> Any:
        """The member ``spec`` (`config`'s argument) describes, built by the family's
        ``make(member, config, *args, **kwargs)`` (a member without a config model is
        returned as is: a schedule)."""
        config = self.config(spec)
        if isinstance(config, str):
            return self.get(config)
        return self._make(self.get(config.kind), config, *args, **kwargs)

    def literal(self) -> Any:
        """``Literal`` of the registered names (for a config field that picks one)."""
        return Literal[tuple(self._entries)]


def _registering_module() -> str | None:
    """The module whose code called ``register`` (past this module's frames)."""
    frame = sys._getframe(1)
    while frame is not None and frame.f_globals.get("__name__") == __name__:
        frame = frame.f_back
    return frame.f_globals.get("__name__") if frame is not None else None


def retype_fields(fields: list[tuple[Any, str, Any]]) -> None:
    """Give each pydantic ``model``'s field ``name`` the type ``annotation`` (a union
    or ``Literal`` derived from a registry, as it is now) and rebuild the models, in
    the order given (a model holding another comes after it). The field keeps its
    default, description and discriminator."""
    import copy
    import typing

    models: list[Any] = []
    for model, name, annotation in fields:
        table = model.__dict__.get("__pydantic_fields__") or model.model_fields
        field = copy.copy(table[name])
        args = typing.get_args(annotation) if typing.get_origin(annotation) is typing.Annotated else ()
        field.annotation = args[0] if args else annotation  # the discriminator is already on the field
        table[name] = field
        if model not in models:
            models.append(model)
    for model in models:
        model.model_rebuild(force=True)
