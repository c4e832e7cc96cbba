"""The parameter protocol over the controller's one registry.

PARAM_REQUEST_LIST streams every parameter (a bounded number per loop tick, so a download never stalls the
flight), after the firmware banner (STATUSTEXTs to the asking peer, ArduPilot's ``send_banner``);
PARAM_REQUEST_READ answers by name or index (by name with param_index 65535, ArduPilot's -1); PARAM_SET
stores the value as ArduPilot's ``handle_param_set`` does, without checking the documented range, but a
value that is not finite, not whole for an integer parameter or beyond what its storage type holds
(int8/int16/int32, float32) is refused (stricter than ArduPilot, on purpose), the current value echoed and a
STATUSTEXT says why; an accepted change acts at the next controller tick and is echoed to every peer.
Each parameter's MAVLink type is ``mav_param_type`` (ArduPilot's per parameter: INT8, INT16, INT32, REAL32).

Values travel in the dialect's encoding, advertised in AUTOPILOT_VERSION: ArduPilot's C cast (the float of
the value) or PX4's byte-wise one (an integer parameter's int32 bytes reinterpreted as the float field).
A dialect may also serve other names for registry parameters (``ParamAlias``, PX4's names and units), listed
after the registry's own: reading or setting one reads or sets the parameter it stands for, so the registry
stays the one truth the flight uses, and a change is echoed under both names.
"""

from __future__ import annotations

import logging
import math
import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

from pymavlink.dialects.v20 import ardupilotmega as mav

from vfc.params import ParamError, ParamRegistry, ParamSpec, ParamType, Value, to_float32

if TYPE_CHECKING:
    from mavlink_bridge.bridge import MavlinkBridge
    from mavlink_bridge.links import Peer

log = logging.getLogger("vfc.mavlink")

PARAMS_PER_TICK = 40   # PARAM_VALUEs sent per bridge pump while a list download runs
INT_PARAM_TYPES = frozenset({mav.MAV_PARAM_TYPE_UINT8, mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_UINT16,
                             mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_UINT32, mav.MAV_PARAM_TYPE_INT32})


MAV_INT_TYPES = {8: mav.MAV_PARAM_TYPE_INT8, 16: mav.MAV_PARAM_TYPE_INT16, 32: mav.MAV_PARAM_TYPE_INT32}
NO_INDEX = 65535   # param_index of a PARAM_VALUE not sent by index (ArduPilot's -1 in a uint16)


def mav_param_type(spec: ParamSpec, int_widths: bool = True) -> int:
    """The MAV_PARAM_TYPE a parameter travels as: REAL32 for FLOAT, INT8/INT16/INT32 by its storage width
    (ArduPilot's AP_Int8/AP_Int16/AP_Int32); with ``int_widths`` False (PX4, whose integers are all int32)
    INT32 for every integer. The one place the type is decided: PARAM_VALUE and every other listing of the
    parameters (such as ArduPilot's packed parameter file) use it."""
    if spec.type is ParamType.FLOAT:
        return mav.MAV_PARAM_TYPE_REAL32
    return MAV_INT_TYPES[spec.bits if int_widths else 32]


def param_type_name(spec: ParamSpec) -> str:
    """``mav_param_type`` as text: INT8, INT16, INT32 or REAL32."""
    return mav.enums["MAV_PARAM_TYPE"][mav_param_type(spec)].name.removeprefix("MAV_PARAM_TYPE_")


def _param_id(raw: object) -> str:
    """The name from a PARAM_* message's param_id (bytes or str, NUL-padded)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0].strip()


def encode_value(value: Value, spec: ParamSpec, bytewise: bool) -> float:
    """PARAM_VALUE.param_value of ``value``: its float (C cast), or for an integer parameter in the byte-wise
    encoding the float whose four bytes are the int32's."""
    if bytewise and spec.type is ParamType.INT:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode_value(param_value: float, param_type: int, bytewise: bool) -> float | int:
    """The value a PARAM_SET carries: with the byte-wise encoding an integer-typed one is the int32 of the
    float field's bytes; otherwise the float itself."""
    if bytewise and param_type in INT_PARAM_TYPES:
        return struct.unpack("<i", struct.pack("<f", param_value))[0]
    return param_value


@dataclass(frozen=True, slots=True)
class ParamAlias:
    """Another autopilot's name for a registry parameter, in that autopilot's units and type.

    Attributes:
        spec: the alias's own declaration (name, default, range, units, meaning) as that autopilot has it.
        target: the registry parameter it stands for.
        scale: alias value = target value * scale (PX4's m/s for WPNAV_SPEED's cm/s: 0.01).
        values: for enumerations, (alias value, target value) pairs; the first pair that matches wins, in
            either direction (so several target values may read as one alias value).
        zero: what the alias reads when the target is 0 and 0 there means a default (PILOT_TKOFF_ALT 0 is a
            2.5 m takeoff); None: 0 reads as 0.
    """

    spec: ParamSpec
    target: str
    scale: float = 1.0
    values: tuple[tuple[Value, Value], ...] = ()
    zero: Value | None = None

    def _stored(self, value: float) -> Value:
        return round(value) if self.spec.type is ParamType.INT else to_float32(value)

    def read(self, registry: ParamRegistry) -> Value:
        """The alias's value now (from the target's)."""
        target = registry.get(self.target)
        if self.values:
            return next((a for a, t in self.values if t == target), self.spec.default)
        if target == 0 and self.zero is not None:
            return self._stored(self.zero)
        return self._stored(target * self.scale)

    def write(self, registry: ParamRegistry, value: object) -> Value:
        """Check ``value`` against the alias's own declaration, set the target to it (converted); return the
        alias's value afterwards. ParamError (naming the alias, or the target when its range refuses the
        converted value) when invalid; nothing is changed then."""
        checked = ParamRegistry((self.spec,)).check(self.spec.name, value)
        if self.values:
            target = next((t for a, t in self.values if a == checked), None)
            if target is None:
                raise ParamError(f"{self.spec.name} {checked} has no {self.target} equivalent")
        else:
            target = checked / self.scale
            if registry.spec(self.target).type is ParamType.INT:
                target = round(target)
        registry.set(self.target, target)
        return self.read(registry)


class ParamServer:
    """Serves the registry (and the dialect's aliases) to ground stations (see the module docstring)."""

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge
        self._downloads: dict[Peer, int] = {}   # peer -> index of its next PARAM_VALUE, oldest download first
        self._alias_list = tuple(bridge.dialect.param_aliases)
        self.aliases = {a.spec.name: a for a in self._alias_list}
        self._alias_index = {a.spec.name: i for i, a in enumerate(self._alias_list)}

    @property
    def registry(self) -> ParamRegistry:
        """The registry served (the vehicle's; it changes after a reboot)."""
        return self.bridge.vehicle.params

    # --- the served list: the registry's parameters, then the aliases -------------------------------------
    def count(self) -> int:
        """How many parameters are served (PARAM_VALUE.param_count)."""
        return len(self.registry) + len(self._alias_list)

    def name_at(self, index: int) -> str:
        """The name at param_index ``index`` (IndexError beyond the list)."""
        reg = self.registry
        if index < len(reg):
            return reg.name_at(index)
        return self._alias_list[index - len(reg)].spec.name

    def known(self, name: str) -> bool:
        """Whether ``name`` is served."""
        return name in self.aliases or name in self.registry

    def spec(self, name: str) -> ParamSpec:
        """The declaration served for ``name``."""
        alias = self.aliases.get(name)
        return alias.spec if alias is not None else self.registry.spec(name)

    def value(self, name: str) -> Value:
        """The value served for ``name``."""
        alias = self.aliases.get(name)
        return alias.read(self.registry) if alias is not None else self.registry.get(name)

    def index_of(self, name: str) -> int:
        """param_index of a served name."""
        alias = self._alias_index.get(name)
        return self.registry.index(name) if alias is None else len(self.registry) + alias

    def value_message(self, name: str, by_index: bool = True) -> mav.MAVLink_param_value_message:
        """PARAM_VALUE for ``name``, in the dialect's encoding; ``by_index`` False: param_index 65535, as
        ArduPilot answers a read by name and announces a change."""
        spec = self.spec(name)
        index = self.index_of(name) if by_index or not self.bridge.dialect.param_echo_no_index else NO_INDEX
        value = encode_value(self.value(name), spec, self.bridge.dialect.bytewise_params)
        ptype = mav_param_type(spec, self.bridge.dialect.param_int_widths)
        return mav.MAVLink_param_value_message(name.encode("ascii"), value, ptype, self.count(), index)

    def _partners(self, name: str) -> list[str]:
        """The other names of the parameter ``name`` is (its target, or the aliases standing for it)."""
        alias = self.aliases.get(name)
        if alias is not None:
            return [alias.target]
        return [a.spec.name for a in self._alias_list if a.target == name]

    def handle(self, msg: mav.MAVLink_message, peer: Peer) -> bool:
        """Handle a parameter-protocol message; False if ``msg`` is not one (``get_type()`` names its class)."""
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            self.bridge.flavour.send_banner(peer)
            self._downloads.pop(peer, None)   # a repeat restarts it, at the back: O(1), however many run
            self._downloads[peer] = 0
        elif t == "PARAM_REQUEST_READ":
            self._read(cast(mav.MAVLink_param_request_read_message, msg), peer)
        elif t == "PARAM_SET":
            self._set(cast(mav.MAVLink_param_set_message, msg), peer)
        else:
            return False
        return True

    def _read(self, msg: mav.MAVLink_param_request_read_message, peer: Peer) -> None:
        if msg.param_index >= 0:
            if msg.param_index >= self.count():
                return   # no such index: no answer, as ArduPilot
            name = self.name_at(msg.param_index)
        else:
            name = _param_id(msg.param_id)
            if not self.known(name):
                return
            self.bridge.send(self.value_message(name, by_index=False), peer)
            return
        self.bridge.send(self.value_message(name), peer)

    def _set(self, msg: mav.MAVLink_param_set_message, peer: Peer) -> None:
        reg = self.registry
        name = _param_id(msg.param_id)
        if not self.known(name):
            self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"Param {name!r} unknown")
            return
        value = decode_value(msg.param_value, msg.param_type, self.bridge.dialect.bytewise_params)
        try:
            if not math.isfinite(value):
                raise ParamError(f"{name}: value {value} is not finite")
            if self.spec(name).type is ParamType.INT:
                if value != int(value):
                    raise ParamError(f"{name}: {value:g} is not a whole number")
                value = int(value)
            alias = self.aliases.get(name)
            if alias is not None:
                alias.write(reg, value)
            else:
                reg.set(name, value, ranged=not self.bridge.dialect.param_set_unranged)
        except (ParamError, OverflowError, ValueError) as err:
            self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"Param {name} refused: {err}")
            self.bridge.send(self.value_message(name, by_index=False), peer)
            return
        for served in (name, *self._partners(name)):
            self.bridge.broadcast(self.value_message(served, by_index=False))

    def pump(self) -> None:
        """Send the next few PARAM_VALUEs of running list downloads (a peer its link has forgotten, expired or
        pushed out, gets no more: there are never more downloads than peers)."""
        if not self._downloads:
            return
        count = self.count()
        for _ in range(PARAMS_PER_TICK):
            if not self._downloads:
                return
            peer, index = next(iter(self._downloads.items()))
            known = peer.link.peers.get(peer.address) is peer
            if known and index + 1 < count:
                self._downloads[peer] = index + 1
            else:
                del self._downloads[peer]
            if known and index < count:
                self.bridge.send(self.value_message(self.name_at(index)), peer)
