"""One generic registry, used by every family (terrains, encoders, constraint
handlers, optimizers, schedules).

A registry maps a name to a member (a class, a factory function or data) and a
one-line description. A duplicate name is an error; an unknown name lists the
known ones.
"""

from __future__ import annotations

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


class Registry(Generic[T]):
    """Named members of one family.

    >>> r = Registry[int]("number")
    >>> r.register("one", 1, "the first")
    1
    >>> r.get("one")
    1
    """

    def __init__(self, family: str) -> None:
        self.family = family
        self._entries: dict[str, Entry[T]] = {}

    def register(self, name: str, member: T, description: str, config: Any = None) -> T:
        if name in self._entries:
            raise ValueError(f"{self.family} {name!r} is already registered")
        if not description or "\n" in description:
            raise ValueError(f"{self.family} {name!r} needs a one-line description")
        self._entries[name] = Entry(name, member, description, config)
        return member

    def __call__(self, name: str, description: str):
        """Decorator form: ``@REGISTRY("name", "one line")``."""

        def deco(member: T) -> T:
            return self.register(name, member, description)

        return deco

    def get(self, name: str) -> T:
        try:
            return self._entries[name].member
        except KeyError:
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

    def config_union(self, config_of: Callable[[T], Any] = lambda member: member.Config) -> Any:
        """The discriminated union (on ``kind``) of the members' config models, in
        registration order: what a run config holds, derived here so a new member
        is one module plus one registration."""
        from pydantic import Field

        models = tuple(e.config or config_of(e.member) for e in self._entries.values())
        return Annotated[Union[models], Field(discriminator="kind")]

    def literal(self) -> Any:
        """``Literal`` of the registered names (for a config field that picks one)."""
        return Literal[tuple(self._entries)]


def member_config(registry: Registry, adapter: Any, spec: Any) -> Any:
    """A family member's pydantic config from ``spec``: a config model (as is), a
    registered name (that member's ``Config()``, its defaults) or a mapping with
    ``kind`` (validated by ``adapter``, the family's discriminated-union TypeAdapter).
    Each family's ``*_config`` function is this with its registry and adapter."""
    if isinstance(spec, str):
        return registry.get(spec).Config()
    if hasattr(type(spec), "model_fields"):  # a pydantic model
        return spec
    return adapter.validate_python(dict(spec))
