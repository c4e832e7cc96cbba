"""PX4's failsafes as tables (``vfc.failsafe.policy``): ArduCopter's rows over the same vehicle at the
failsafe rate (PX4's NAV_DLL_ACT and COM_DL_LOSS_T are aliases of FS_GCS_ENABLE and FS_GCS_TIMEOUT,
``mavlink_bridge.dialect``), and PX4's own link rows at the navigation rate (50 Hz: a setpoint stream's
loss is found within 20 ms, as PX4's commander, which runs faster than ArduCopter's 10 Hz failsafes).

Sources (PX4/PX4-Autopilot v1.14-1.15): src/modules/commander/failsafe/failsafe.cpp (``checkStateAndMode``:
``offboard_control_signal_lost`` -> COM_OBL_RC_ACT, ``manual_control_signal_lost`` in a mode that needs the
pilot -> NAV_RCL_ACT; the actions' names as ``fromOffboardLossActParam``/``fromNavRclActParam`` give them),
src/modules/commander/HealthAndArmingChecks/checks/offboardCheck.cpp (the signal is lost COM_OF_LOSS_T after
the stream falls below 2 Hz) and rcAndDataLinkCheck.cpp (COM_RC_LOSS_T of silence). Both signals count the
link's wall time: clients stream on wall time, at any ``--speedup``.

| row           | condition                                              | delay | action         | clear  |
|---------------|--------------------------------------------------------|-------|----------------|--------|
| offboard_loss | in OFFBOARD, no setpoint for 0.5 s + COM_OF_LOSS_T     | 0     | COM_OBL_RC_ACT | silent |
| pilot_loss    | pilot heard once, silent COM_RC_LOSS_T, flying in a manual mode | 0 | NAV_RCL_ACT | silent |

Neither link row is listed among the vehicle's failsafes (as before: the HEARTBEAT stays ACTIVE); each
announces "Failsafe: <why>: <action>" and its action ends OFFBOARD.
"""

from __future__ import annotations

from vfc.failsafe import arducopter
from vfc.failsafe.policy import Failsafe, Inputs, Px4Action, Row
from vfc.failsafe.settings import FailsafeSettings
from vfc.types import Mode

STREAM_PERIOD = 0.5   # s of wall time: setpoints (pilot input) closer than this are a stream (> 2 Hz)
MANUAL_MODES = frozenset({Mode.STABILIZE, Mode.ALT_HOLD, Mode.LOITER, Mode.POSHOLD})   # MANUAL, ALTCTL, POSCTL
# COM_OBL_RC_ACT value -> action.
OFFBOARD_LOSS_ACTIONS = {0: Px4Action.POSITION, 1: Px4Action.ALTITUDE, 2: Px4Action.STABILIZED,
                         3: Px4Action.RETURN, 4: Px4Action.LAND, 5: Px4Action.HOLD, 6: Px4Action.TERMINATE,
                         7: Px4Action.DISARM}
# NAV_RCL_ACT value -> action (4 is not a PX4 value: nothing).
PILOT_LOSS_ACTIONS = {0: Px4Action.NONE, 1: Px4Action.HOLD, 2: Px4Action.RETURN, 3: Px4Action.LAND,
                      5: Px4Action.TERMINATE, 6: Px4Action.LOCKDOWN}


def streaming(i: Inputs) -> bool:
    """A setpoint within the last STREAM_PERIOD of link time (the stream is above 2 Hz)."""
    return i.link_time - i.last_setpoint <= STREAM_PERIOD


def offboard_lost(i: Inputs, s: FailsafeSettings) -> bool:
    """In OFFBOARD, and the stream fell below 2 Hz COM_OF_LOSS_T ago or longer."""
    return i.offboard and not streaming(i) and \
        i.link_time - (i.last_setpoint + STREAM_PERIOD) >= s.offboard_loss_time


def _offboard_action(i: Inputs, s: FailsafeSettings) -> Px4Action:
    return OFFBOARD_LOSS_ACTIONS.get(s.offboard_loss_action, Px4Action.POSITION)


OFFBOARD_LOSS = Row(Failsafe.OFFBOARD_LOSS, condition=offboard_lost, action=_offboard_action,
                    text=lambda i, s: f"Failsafe: offboard setpoints lost: {_offboard_action(i, s).value}",
                    reason=lambda i, s: "offboard setpoints lost", reported=False, acts_on_ground=True,
                    repeats=True)


def pilot_lost(i: Inputs, s: FailsafeSettings) -> bool:
    """Pilot input heard once and silent for longer than COM_RC_LOSS_T."""
    return i.last_pilot is not None and i.link_time - i.last_pilot > s.pilot_loss_time


def _pilot_action(i: Inputs, s: FailsafeSettings) -> Px4Action:
    return PILOT_LOSS_ACTIONS.get(s.pilot_loss_action, Px4Action.NONE)


def _pilot_text(i: Inputs, s: FailsafeSettings) -> str:
    action = _pilot_action(i, s)
    return "" if action is Px4Action.NONE else f"Failsafe: manual control lost: {action.value}"


PILOT_LOSS = Row(Failsafe.PILOT_LOSS, condition=pilot_lost,
                 may_raise=lambda i, s: i.armed and not i.landed and i.mode in MANUAL_MODES,
                 action=_pilot_action, text=_pilot_text, reason=lambda i, s: "manual control lost",
                 reported=False)

TABLE: tuple[Row, ...] = arducopter.TABLE            # at the failsafe rate (10 Hz)
LINK_TABLE: tuple[Row, ...] = (OFFBOARD_LOSS, PILOT_LOSS)   # at the navigation rate (50 Hz)
