"""The parameter registry: one table of named, typed, range-checked parameters.

The MAVLink parameter protocol exposes exactly this registry (``names()`` order is the MAVLink
``param_index``). The registry holds no specs itself: each owner declares a tuple of :class:`ParamSpec`
beside its code and the composition root builds one :class:`ParamRegistry` from all of them.

Values are stored as MAVLink carries them: INT parameters as Python ints inside int32, FLOAT parameters
as Python floats rounded to float32 (``struct.pack('<f')``), so what a ground station reads back is
exactly what was set. Components read the registry's ``version`` at tick boundaries and rebuild their
frozen configs when it changed (PX4's ``parameters_updated()``).

``.parm`` files are the MAVProxy / ArduPilot format: ``NAME VALUE`` or ``NAME,VALUE`` per line, ``#``
comments and blank lines; QGroundControl's ``.params`` lines (``SYSID COMPID NAME VALUE TYPE``, tab-separated)
are read too.

    >>> reg = ParamRegistry([ParamSpec("WPNAV_SPEED", 500, 10, 2000, "cm/s", "waypoint speed")])
    >>> reg.set("WPNAV_SPEED", 0.1 + 999.9)
    1000.0
    >>> reg.version
    1
"""

from __future__ import annotations

import difflib
import enum
import logging
import math
import numbers
import os
import re
import struct
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

log = logging.getLogger(__name__)

Value = float | int
Listener = Callable[[str, Value, Value], None]

NAME_MAX_LEN = 16
"""MAVLink ``param_id`` is char[16]."""
_NAME_RE = re.compile(r"[A-Z0-9_]{1,16}")
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_FLOAT32_MAX = 3.4028234663852886e38


class ParamType(enum.Enum):
    """Storage type of a parameter, as MAVLink's MAV_PARAM_TYPE_INT32 / MAV_PARAM_TYPE_REAL32."""

    INT = "int32"
    FLOAT = "float32"


def to_float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (as a Python float); OverflowError past float32's range."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def format_value(value: Value) -> str:
    """Shortest text that reads back to the same value: ints as ints, integral floats without a fraction
    (``2000``), float32 values as the shortest decimal that rounds to the same float32 (``0.15``), other
    floats as ``repr``."""
    if isinstance(value, numbers.Integral):
        return str(int(value))
    value = float(value)
    if not math.isfinite(value):
        return repr(value)
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    if abs(value) <= _FLOAT32_MAX and to_float32(value) == value:
        for digits in range(1, 10):  # 9 significant digits always identify a float32
            text = f"{value:.{digits}g}"
            if to_float32(float(text)) == value:
                return text
    return repr(value)


class ParamError(ValueError):
    """Base of the registry's errors; ``str()`` is a complete, specific message."""


class UnknownParamError(ParamError, KeyError):
    """No parameter of that name (or index)."""

    def __init__(self, name: str, known: Iterable[str] = ()) -> None:
        self.name = name
        close = difflib.get_close_matches(str(name).upper(), list(known), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        super().__init__(f"unknown parameter {name!r}{hint}")

    def __str__(self) -> str:
        return str(self.args[0])


class ParamRangeError(ParamError):
    """A value outside the parameter's [min, max]."""

    def __init__(self, name: str, value: Value, min: Value, max: Value, units: str) -> None:
        self.name, self.value, self.min, self.max, self.units = name, value, min, max, units
        unit = f" {units}" if units else ""
        super().__init__(f"{name} {format_value(value)} out of range "
                         f"[{format_value(min)}, {format_value(max)}]{unit}")


class ParamTypeError(ParamError):
    """A value of the wrong kind: not a number, a bool, non-finite, or a non-integer for an INT parameter."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name, self.value, self.reason = name, value, reason
        super().__init__(f"{name} {value!r} {reason}")


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and type(value).__name__ != "bool_"


def check_name(name: object) -> str:
    """``name`` if it is a valid parameter name (ASCII A-Z, 0-9, _; 1 to 16 characters), else ValueError."""
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise ValueError(f"invalid parameter name {name!r}: use 1 to {NAME_MAX_LEN} characters "
                         "of A-Z, 0-9 and _")
    return name


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """Declaration of one parameter.

    Attributes:
        name: 1-16 characters of A-Z, 0-9, _ (MAVLink param_id).
        default: value before any set (overridden per airframe by ``per_airframe``).
        min, max: inclusive range of valid values.
        units: unit text shown to users ('' if none), e.g. 'cm/s'.
        description: one line for ``vfc params`` and ground stations.
        type: INT (int32) or FLOAT (float32).
        per_airframe: airframe name -> default override; a dict is accepted and stored as a sorted tuple of
            (name, value) pairs so the spec stays hashable.
        reboot_required: the owner reads it only at start-up.
        bits: storage width of an INT parameter, 8, 16 or 32 (ArduPilot's AP_Int8 / AP_Int16 / AP_Int32; a
            ground station sees it as MAV_PARAM_TYPE_INT8 / INT16 / INT32); 32 for FLOAT.
        compat: accepted for compatibility only: stored and served so ground stations find it, read by
            nothing that flies (``vfc params`` says so).
        strict: [min, max] holds even for an unranged set (a simulator setting the physics cannot take
            outside it).
    """

    name: str
    default: Value
    min: Value
    max: Value
    units: str = ""
    description: str = ""
    type: ParamType = ParamType.FLOAT
    per_airframe: tuple[tuple[str, Value], ...] | None = None
    reboot_required: bool = False
    bits: int = 32
    compat: bool = False
    strict: bool = False

    def __post_init__(self) -> None:
        check_name(self.name)
        if not isinstance(self.type, ParamType):
            raise ValueError(f"parameter {self.name}: type must be a ParamType, got {self.type!r}")
        if self.bits not in (8, 16, 32) or (self.type is ParamType.FLOAT and self.bits != 32):
            raise ValueError(f"parameter {self.name}: bits {self.bits!r} must be 8, 16 or 32 (32 for FLOAT)")
        for label in ("min", "max"):
            bound = getattr(self, label)
            if not _is_number(bound) or not math.isfinite(bound):
                raise ValueError(f"parameter {self.name}: {label} {bound!r} is not a finite number")
            low, high = self.storage_range
            if self.type is ParamType.INT and not (float(bound).is_integer() and low <= bound <= high):
                raise ValueError(f"parameter {self.name}: {label} {bound!r} is not an int{self.bits}")
            if self.type is ParamType.FLOAT and abs(bound) > _FLOAT32_MAX:
                raise ValueError(f"parameter {self.name}: {label} {bound!r} is outside float32's range")
        if self.min > self.max:
            raise ValueError(f"parameter {self.name}: min {self.min!r} > max {self.max!r}")
        overrides = self.per_airframe
        if isinstance(overrides, Mapping):
            overrides = tuple(sorted(overrides.items()))
            object.__setattr__(self, "per_airframe", overrides)
        for airframe, value in overrides or ():
            if not isinstance(airframe, str):
                raise ValueError(f"parameter {self.name}: per_airframe key {airframe!r} is not a name")
            _coerce(self, value, f"default for airframe {airframe!r}")
        _coerce(self, self.default, "default")

    @property
    def storage_range(self) -> tuple[Value, Value]:
        """The values the storage type can hold: the signed range of an int8/int16/int32, float32's."""
        if self.type is ParamType.FLOAT:
            return -_FLOAT32_MAX, _FLOAT32_MAX
        return -(2 ** (self.bits - 1)), 2 ** (self.bits - 1) - 1

    def default_for(self, airframe: str | None) -> Value:
        """The default for ``airframe`` (its override if it has one), coerced to the stored type."""
        for name, value in self.per_airframe or ():
            if name == airframe:
                return _coerce(self, value)
        return _coerce(self, self.default)


def _coerce(spec: ParamSpec, value: object, what: str = "", ranged: bool = True) -> Value:
    """The value stored for ``value`` under ``spec``, or the ParamError saying why it is invalid (outside
    [min, max]; with ``ranged`` False only outside what the storage type holds, unless ``spec.strict``)."""
    ranged = ranged or spec.strict
    label = f"{spec.name} ({what})" if what else spec.name
    if not _is_number(value):
        kind = "a bool" if isinstance(value, bool) or type(value).__name__ == "bool_" else \
            f"a {type(value).__name__}"
        raise ParamTypeError(label, value, f"is {kind}, not a number")
    as_float = float(value)  # type: ignore[arg-type]
    if not math.isfinite(as_float):
        raise ParamTypeError(label, value, "is not a finite number")
    if spec.type is ParamType.INT:
        if isinstance(value, numbers.Integral):
            stored = int(value)
        elif as_float.is_integer():
            stored = int(as_float)
        else:
            raise ParamTypeError(label, value, "is not an integer (INT parameter)")
        low, high = (spec.min, spec.max) if ranged else spec.storage_range
        if not low <= stored <= high:
            raise ParamRangeError(label, stored, low, high, spec.units)
        return stored
    low, high = (to_float32(float(spec.min)), to_float32(float(spec.max))) if ranged else spec.storage_range
    try:
        stored_f = to_float32(as_float)
    except OverflowError:  # beyond float32, hence beyond the (float32) bounds
        stored_f = as_float
    if not low <= stored_f <= high:
        raise ParamRangeError(label, value, *((spec.min, spec.max) if ranged else (low, high)),  # type: ignore[arg-type]
                              spec.units)
    return stored_f


class ParamRegistry:
    """All parameters of one vehicle, in declaration order (= MAVLink param_index).

    Listeners registered with :meth:`on_change` run after a successful change, with (name, old, new).
    The value is stored and ``version`` bumped *before* any listener runs, so a listener that raises
    cannot corrupt the registry: every listener is still called, then the first exception is re-raised
    to the caller of ``set`` (later ones are logged). Setting a parameter to the value it already has is
    not a change: no version bump, no listener call.
    """

    def __init__(self, specs: Iterable[ParamSpec], airframe: str | None = None) -> None:
        self.airframe = airframe
        self._specs: dict[str, ParamSpec] = {}
        for spec in specs:
            if not isinstance(spec, ParamSpec):
                raise TypeError(f"expected ParamSpec, got {spec!r}")
            if spec.name in self._specs:
                raise ValueError(f"duplicate parameter name {spec.name!r}")
            self._specs[spec.name] = spec
        self._names: tuple[str, ...] = tuple(self._specs)
        self._index = {name: i for i, name in enumerate(self._names)}
        self._defaults = {name: spec.default_for(airframe) for name, spec in self._specs.items()}
        self._values: dict[str, Value] = dict(self._defaults)
        self._listeners: list[Listener] = []
        self.validators: list[Callable[[ParamRegistry], None]] = []
        """Checks of the values as a whole, run (on the tentatively stored values) by an unranged set: a
        ValueError refuses the change and restores the old values (a value outside [min, max] that the
        owner cannot work with, e.g. a negative speed)."""
        self.version = 0
        """Incremented by one on every change of any value."""

    # --- lookup -------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def names(self) -> tuple[str, ...]:
        """Parameter names in declaration order; position i is MAVLink param_index i."""
        return self._names

    def _spec_or_raise(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except (KeyError, TypeError):
            raise UnknownParamError(name, self._names) from None

    def index(self, name: str) -> int:
        """MAVLink param_index of ``name``."""
        self._spec_or_raise(name)
        return self._index[name]

    def name_at(self, index: int) -> str:
        """Name of the parameter at MAVLink param_index ``index`` (IndexError if out of range)."""
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(self._names):
            raise IndexError(f"parameter index {index!r} out of range [0, {len(self._names)})")
        return self._names[index]

    def spec(self, name: str) -> ParamSpec:
        """The declaration of ``name``."""
        return self._spec_or_raise(name)

    def get(self, name: str) -> Value:
        """Current value of ``name``."""
        self._spec_or_raise(name)
        return self._values[name]

    __getitem__ = get

    # --- changes ------------------------------------------------------------------------------------
    def check(self, name: str, value: object) -> Value:
        """The value ``set(name, value)`` would store, without storing it (ParamError if invalid)."""
        return _coerce(self._spec_or_raise(name), value)

    def set(self, name: str, value: object, ranged: bool = True) -> Value:
        """Store ``value`` (range- and type-checked, float32-rounded) and return what was stored. With
        ``ranged`` False the value may lie outside [min, max], as ArduPilot's PARAM_SET stores it, but not
        outside what the storage type holds, and it must still be a finite number (a whole one for INT)."""
        return self.update({name: value}, ranged)[name]

    def update(self, values: Mapping[str, object], ranged: bool = True) -> dict[str, Value]:
        """Set several parameters atomically: all are checked first, then all stored, then listeners run.

        Returns name -> stored value. Raises the first ParamError (nothing stored) if any value is invalid.
        """
        stored = {name: _coerce(self._spec_or_raise(name), value, ranged=ranged) for name, value in values.items()}
        if not ranged and self.validators:
            self._validate(stored)
        changes = []
        for name, new in stored.items():
            old = self._values[name]
            if new != old:
                self._values[name] = new
                self.version += 1
                changes.append((name, old, new))
        self._notify(changes)
        return stored

    def _validate(self, stored: Mapping[str, Value]) -> None:
        """Run the validators on ``stored`` put in place; restore the old values whatever they say."""
        old = {name: self._values[name] for name in stored}
        self._values.update(stored)
        try:
            for check in self.validators:
                check(self)
        except (ValueError, ArithmeticError) as err:
            names = ", ".join(f"{n} {v:g}" for n, v in stored.items())
            raise ParamError(f"{names} refused: {err}") from None
        finally:
            self._values.update(old)

    def reset(self, name: str) -> Value:
        """Set ``name`` back to its (airframe) default; returns it."""
        self._spec_or_raise(name)
        return self.set(name, self._defaults[name])

    def on_change(self, callback: Listener) -> Callable[[], None]:
        """Call ``callback(name, old, new)`` after every change; returns a function that unsubscribes it."""
        self._listeners.append(callback)

        def unsubscribe() -> None:
            if callback in self._listeners:
                self._listeners.remove(callback)

        return unsubscribe

    def _notify(self, changes: list[tuple[str, Value, Value]]) -> None:
        first: BaseException | None = None
        for name, old, new in changes:
            for listener in list(self._listeners):
                try:
                    listener(name, old, new)
                except Exception as exc:
                    if first is None:
                        first = exc
                    else:
                        log.exception("parameter listener %r failed for %s", listener, name)
        if first is not None:
            raise first

    # --- views --------------------------------------------------------------------------------------
    def defaults(self) -> dict[str, Value]:
        """name -> default (with this registry's airframe overrides), in declaration order."""
        return dict(self._defaults)

    def snapshot(self) -> dict[str, Value]:
        """A copy of name -> current value, in declaration order."""
        return dict(self._values)

    def changed(self) -> list[str]:
        """Names whose value differs from the default, in declaration order."""
        return [name for name in self._names if self._values[name] != self._defaults[name]]


# --- .parm files ------------------------------------------------------------------------------------
class ParamFileError(ValueError):
    """A bad line in a .parm file; ``str()`` is ``"path:line: message"``."""

    def __init__(self, path: str | os.PathLike[str], line: int, message: str) -> None:
        self.path, self.line, self.message = str(path), line, message
        super().__init__(f"{self.path}:{line}: {message}")


def _read_lines(path: str | os.PathLike[str]) -> list[str]:
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ParamFileError(path, line, f"not UTF-8 text (byte 0x{data[exc.start]:02x})") from None


def load_parm(path: str | os.PathLike[str]) -> list[tuple[str, float, int]]:
    """Parse a .parm file into (name, value, line number) tuples, in file order.

    Raises ParamFileError on a malformed line, a bad name, a value that is not a finite number, or a
    name given twice.
    """
    entries: list[tuple[str, float, int]] = []
    seen: dict[str, int] = {}
    for number, raw in enumerate(_read_lines(path), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        fields = text.replace(",", " ").split()
        if len(fields) == 5 and all(_is_int_text(fields[i]) for i in (0, 1, 4)):   # QGroundControl's .params
            fields = fields[2:4]
        if len(fields) != 2:
            raise ParamFileError(path, number, f"expected 'NAME VALUE', 'NAME,VALUE' or QGroundControl's "
                                 f"'SYSID COMPID NAME VALUE TYPE', got {text!r}")
        name, value_text = fields
        try:
            check_name(name)
        except ValueError as exc:
            raise ParamFileError(path, number, f"field 'name': {exc}") from None
        try:
            value = float(value_text)
        except ValueError:
            raise ParamFileError(path, number, f"{name}: field 'value': {value_text!r} is not a number") \
                from None
        if not math.isfinite(value):
            raise ParamFileError(path, number, f"{name}: field 'value': {value_text!r} is not finite")
        if name in seen:
            raise ParamFileError(path, number, f"{name} is already set on line {seen[name]}")
        seen[name] = number
        entries.append((name, value, number))
    return entries


def _is_int_text(text: str) -> bool:
    return text.lstrip("-").isdigit()


class ParamTarget(Protocol):
    """What a parameter file is applied to: the registry, or a view of it under another autopilot's names
    (``vfc.param_names.ParamNames``)."""

    def check(self, name: str, value: object) -> Value: ...

    def update(self, values: Mapping[str, object]) -> dict[str, Value]: ...


def apply_parm(registry: ParamTarget, path: str | os.PathLike[str]) -> dict[str, Value]:
    """Apply a .parm file all or nothing: every line is checked first; on the first bad one a
    ParamFileError naming file, line, parameter and value is raised and nothing is changed. ``registry``
    may be a view with the same ``check`` and ``update`` (``vfc.param_names.ParamNames``: another
    autopilot's names).

    Returns name -> stored value.
    """
    entries = load_parm(path)
    values: dict[str, float] = {}
    for name, value, number in entries:
        try:
            registry.check(name, value)
        except ParamError as exc:
            raise ParamFileError(path, number, str(exc)) from None
        values[name] = value
    return registry.update(values)


def save_parm(registry: ParamRegistry, path: str | os.PathLike[str], only_changed: bool = False) -> None:
    """Write the registry as a .parm file that :func:`apply_parm` reloads to identical values."""
    names = registry.changed() if only_changed else registry.names()
    header = f"# vfc parameters{f' (airframe {registry.airframe})' if registry.airframe else ''}\n"
    body = "".join(f"{name:<16} {format_value(registry.get(name))}\n" for name in names)
    Path(path).write_text(header + body, encoding="utf-8")
