"""A parameter registry under another autopilot's names: a view, the registry stays the one truth.

A :class:`ParamNames` serves a :class:`~vfc.params.ParamRegistry` under a naming: some registry parameters
are hidden (another autopilot's names for them are served instead, :class:`NamedParam`, in that
autopilot's units, type and range), the rest are served as they are. Reading a named parameter converts the
registry parameter it stands for; setting one converts back and sets that parameter, so the flight (which
reads the registry) obeys it. With no naming the view is the registry itself, in its order.

    >>> from vfc.params import ParamSpec, ParamType
    >>> reg = ParamRegistry([ParamSpec("WPNAV_SPEED", 500.0, 20.0, 2000.0, "cm/s")])
    >>> cruise = NamedParam(ParamSpec("MPC_XY_CRUISE", 5.0, 3.0, 20.0, "m/s"), "WPNAV_SPEED", factor=100.0)
    >>> view = ParamNames(reg, (cruise,), hidden={"WPNAV_SPEED"})
    >>> view.names(), view.get("MPC_XY_CRUISE")
    (('MPC_XY_CRUISE',), 5.0)
    >>> view.set("MPC_XY_CRUISE", 3.0), reg["WPNAV_SPEED"]
    (3.0, 300.0)
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

from vfc.params import (
    ParamError,
    ParamRegistry,
    ParamSpec,
    ParamType,
    UnknownParamError,
    Value,
    _coerce,
    format_value,
    to_float32,
)


@dataclass(frozen=True, slots=True)
class NamedParam:
    """Another autopilot's name for a registry parameter, with that autopilot's declaration.

    Attributes:
        spec: the name's own declaration (name, default, range, units, type, meaning) as that autopilot has it.
        target: the registry parameter it stands for.
        factor: target units per unit of this name (100 for the registry's cm against this name's m): target
            value = value * factor; value = target value / factor.
        values: for enumerations, (value, target value) pairs instead of ``factor``; the first pair that
            matches wins, in either direction (several target values may read as one value).
        zero: what this name reads while the target is 0 and 0 there means a default (PILOT_TKOFF_ALT 0 is a
            2.5 m takeoff); None: 0 reads as 0.
    """

    spec: ParamSpec
    target: str
    factor: float = 1.0
    values: tuple[tuple[Value, Value], ...] = ()
    zero: Value | None = None

    @property
    def name(self) -> str:
        """The served name."""
        return self.spec.name

    def _own(self, value: float) -> Value:
        return round(value) if self.spec.type is ParamType.INT else to_float32(value)

    def from_target(self, target: Value) -> Value:
        """This name's value for a target value (``spec.default`` for a target value no pair reads)."""
        if self.values:
            return next((a for a, t in self.values if t == target), self.spec.default)
        if target == 0 and self.zero is not None:
            return self._own(self.zero)
        return self._own(target / self.factor)

    def to_target(self, value: Value, target_spec: ParamSpec) -> Value:
        """The target value for ``value`` (already this name's type); ParamError when it has none."""
        if self.values:
            target = next((t for a, t in self.values if a == value), None)
            if target is None:
                known = ", ".join(format_value(a) for a in dict(self.values))
                raise ParamError(f"{self.name} {format_value(value)} has no equivalent here (valid: {known})")
            return target
        target = value * self.factor
        if target == 0 and self.zero is not None and value != self.zero:
            raise ParamError(f"{self.name} {format_value(value)} has no equivalent here ({self.target} 0 means "
                             f"{format_value(self.zero)} {self.spec.units})")
        if target_spec.type is not ParamType.INT:
            return target
        whole = round(target)
        if abs(target - whole) > 1e-6 * max(1.0, abs(target)):   # float32's rounding of e.g. 0.7 m/s as cm/s
            unit = f" {self.spec.units}" if self.spec.units else ""
            raise ParamError(f"{self.name} {format_value(value)}{unit} is not a whole number of "
                             f"{target_spec.units or 'units'} ({self.target})")
        return whole


class ParamNames:
    """``registry`` served under a naming (see the module docstring).

    Args:
        registry: the parameters the vehicle flies on.
        named: the names served for hidden registry parameters (one each at most).
        hidden: registry parameters not served under their own name.
        ranged: a value must lie in a name's own [min, max] (False: only what its type holds, as PX4's
            PARAM_SET, which checks no range); the registry's range of the target always holds.
    """

    def __init__(self, registry: ParamRegistry, named: Sequence[NamedParam] = (),
                 hidden: Collection[str] = frozenset(), ranged: bool = True) -> None:
        self.registry, self.ranged = registry, ranged
        self.named = {n.name: n for n in named}
        if len(self.named) != len(named):
            raise ValueError("a name is given twice")
        shown = [name for name in registry.names() if name not in hidden]
        clash = sorted(set(shown) & set(self.named))
        if clash:
            raise ValueError(f"{', '.join(clash)}: both a registry parameter and a served name")
        self._names: tuple[str, ...] = tuple(shown) + tuple(self.named)
        self._index = {name: i for i, name in enumerate(self._names)}
        self._by_target = {n.target: n.name for n in named}

    # --- lookup ---------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> tuple[str, ...]:
        """The served names: the registry's shown parameters in its order, then the named ones."""
        return self._names

    def name_at(self, index: int) -> str:
        """The name at position ``index`` (IndexError beyond the list)."""
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(self._names):
            raise IndexError(f"parameter index {index!r} out of range [0, {len(self._names)})")
        return self._names[index]

    def index(self, name: str) -> int:
        """Position of a served name."""
        self._check_known(name)
        return self._index[name]

    def _check_known(self, name: str) -> None:
        if name in self._index:
            return
        if isinstance(name, str) and name in self._by_target:
            raise _renamed(name, self.named[self._by_target[name]].spec)
        if isinstance(name, str) and name in self.registry:
            raise ParamError(f"parameter {name!r} has no name in this flavour (it keeps its default here)")
        raise UnknownParamError(name, self._names)

    def spec(self, name: str) -> ParamSpec:
        """The declaration served for ``name``."""
        self._check_known(name)
        named = self.named.get(name)
        return named.spec if named is not None else self.registry.spec(name)

    def get(self, name: str) -> Value:
        """The value served for ``name`` now."""
        self._check_known(name)
        named = self.named.get(name)
        return named.from_target(self.registry.get(named.target)) if named else self.registry.get(name)

    __getitem__ = get

    def default(self, name: str) -> Value:
        """The value ``name`` reads with the registry at its defaults."""
        self._check_known(name)
        named = self.named.get(name)
        defaults = self.registry.defaults()
        return named.from_target(defaults[named.target]) if named else defaults[name]

    def target(self, name: str) -> str:
        """The registry parameter a served name reads and sets (itself when not named)."""
        self._check_known(name)
        named = self.named.get(name)
        return named.target if named is not None else name

    # --- changes --------------------------------------------------------------------------------------------
    def _registry_values(self, values: Mapping[str, object]) -> dict[str, object]:
        """name -> value as registry parameter -> value, each checked; ParamError on the first invalid."""
        out: dict[str, object] = {}
        for name, value in values.items():
            self._check_known(name)
            named = self.named.get(name)
            if named is None:
                target, converted = name, value
            else:
                own = _coerce(named.spec, value, ranged=self.ranged)
                target = named.target
                converted = named.to_target(own, self.registry.spec(target))
                try:
                    self.registry.check(target, converted)
                except ParamError as err:
                    raise ParamError(f"{name} {format_value(own)} refused: {err}") from None
            if target in out:
                raise ParamError(f"{name} sets {target}, which another name in the same change sets too")
            out[target] = converted
        return out

    def check(self, name: str, value: object) -> Value:
        """The value ``name`` would read after ``set(name, value)``, without setting it (ParamError if invalid)."""
        target, converted = next(iter(self._registry_values({name: value}).items()))
        stored = self.registry.check(target, converted)
        named = self.named.get(name)
        return named.from_target(stored) if named is not None else stored

    def update(self, values: Mapping[str, object]) -> dict[str, Value]:
        """Set several served parameters atomically (all checked first, nothing set on an error); returns
        name -> the value each reads afterwards."""
        self.registry.update(self._registry_values(values))
        return {name: self.get(name) for name in values}

    def set(self, name: str, value: object) -> Value:
        """Set one served parameter; returns the value it reads afterwards."""
        return self.update({name: value})[name]


def _renamed(name: str, served: ParamSpec) -> ParamError:
    unit = f" (in {served.units})" if served.units else ""
    return ParamError(f"parameter {name!r} is not served under that name here: set {served.name}{unit}")
