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
A dialect may serve the registry under another autopilot's names (``Dialect.param_aliases``, a
``vfc.param_names.ParamNames`` view: PX4's names, units and defaults, the ArduCopter names hidden): reading or
setting one reads or sets the registry parameter it stands for, so the registry stays the one truth the flight
uses. The naming is ``vfc``'s data; this module only encodes it.
"""

from __future__ import annotations

import logging
import math
import struct
from typing import TYPE_CHECKING, cast

from pymavlink.dialects.v20 import ardupilotmega as mav

from vfc.param_names import ParamNames
from vfc.params import ParamError, ParamRegistry, ParamSpec, ParamType, Value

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


def param_type_name(spec: ParamSpec, int_widths: bool = True) -> str:
    """``mav_param_type`` as text: INT8, INT16, INT32 or REAL32."""
    return mav.enums["MAV_PARAM_TYPE"][mav_param_type(spec, int_widths)].name.removeprefix("MAV_PARAM_TYPE_")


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


class ParamServer:
    """Serves the registry (and the dialect's aliases) to ground stations (see the module docstring)."""

    def __init__(self, bridge: MavlinkBridge) -> None:
        self.bridge = bridge
        self._downloads: dict[Peer, int] = {}   # peer -> index of its next PARAM_VALUE, oldest download first
        self._view: ParamNames | None = None

    @property
    def registry(self) -> ParamRegistry:
        """The registry served (the vehicle's; it changes after a reboot)."""
        return self.bridge.vehicle.params

    @property
    def view(self) -> ParamNames:
        """The registry under the dialect's names (rebuilt when the registry is a new one)."""
        reg = self.registry
        if self._view is None or self._view.registry is not reg:
            dialect = self.bridge.dialect
            self._view = ParamNames(reg, dialect.param_aliases, dialect.param_hidden, ranged=False)
        return self._view

    # --- the served list ----------------------------------------------------------------------------------
    def count(self) -> int:
        """How many parameters are served (PARAM_VALUE.param_count)."""
        return len(self.view)

    def name_at(self, index: int) -> str:
        """The name at param_index ``index`` (IndexError beyond the list)."""
        return self.view.name_at(index)

    def known(self, name: str) -> bool:
        """Whether ``name`` is served."""
        return name in self.view

    def spec(self, name: str) -> ParamSpec:
        """The declaration served for ``name``."""
        return self.view.spec(name)

    def value(self, name: str) -> Value:
        """The value served for ``name``."""
        return self.view.get(name)

    def default(self, name: str) -> Value:
        """The default served for ``name``."""
        return self.view.default(name)

    def index_of(self, name: str) -> int:
        """param_index of a served name."""
        return self.view.index(name)

    def value_message(self, name: str, by_index: bool = True) -> mav.MAVLink_param_value_message:
        """PARAM_VALUE for ``name``, in the dialect's encoding; ``by_index`` False: param_index 65535, as
        ArduPilot answers a read by name and announces a change."""
        spec = self.spec(name)
        index = self.index_of(name) if by_index or not self.bridge.dialect.param_echo_no_index else NO_INDEX
        value = encode_value(self.value(name), spec, self.bridge.dialect.bytewise_params)
        ptype = mav_param_type(spec, self.bridge.dialect.param_int_widths)
        return mav.MAVLink_param_value_message(name.encode("ascii"), value, ptype, self.count(), index)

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
            if name in self.view.named:
                self.view.set(name, value)
            else:
                reg.set(name, value, ranged=not self.bridge.dialect.param_set_unranged)
        except (ParamError, OverflowError, ValueError) as err:
            self.bridge.statustext(mav.MAV_SEVERITY_WARNING, f"Param {name} refused: {err}")
            self.bridge.send(self.value_message(name, by_index=False), peer)
            return
        self.bridge.broadcast(self.value_message(name, by_index=False))

    @property
    def downloading(self) -> bool:
        """Whether a list download runs (``pump`` has PARAM_VALUEs to send)."""
        return bool(self._downloads)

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
