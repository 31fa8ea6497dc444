"""The MAVLink numbers the adapter uses, and what differs between ArduPilot and PX4.

Plain numbers from the MAVLink common message set, so that this module imports without pymavlink.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_ACTIVE = 4
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
FORCE_DISARM_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that disarms even in flight (motors stop)."""

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_IN_PROGRESS = 5
MAV_RESULT_NAMES = {
    0: "accepted", 1: "temporarily rejected", 2: "denied", 3: "unsupported", 4: "failed", 5: "in progress", 6: "cancelled",
}

MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9
VELOCITY_YAW_RATE_TYPE_MASK = 1479
"""SET_POSITION_TARGET_LOCAL_NED type_mask: ignore position, acceleration and yaw; use velocity and yaw rate."""

MAV_SENSOR_ROTATION_PITCH_270 = 25
"""DISTANCE_SENSOR orientation of a downward-looking rangefinder."""
MAV_LANDED_STATE_ON_GROUND = 1

MAV_SEVERITY_WARNING = 4

MESSAGE_IDS = {"HEARTBEAT": 0, "SYS_STATUS": 1, "ATTITUDE": 30, "LOCAL_POSITION_NED": 32, "DISTANCE_SENSOR": 132,
               "BATTERY_STATUS": 147, "EXTENDED_SYS_STATE": 245}
TELEMETRY_RATES_HZ = {"HEARTBEAT": 4.0, "ATTITUDE": 20.0, "LOCAL_POSITION_NED": 20.0, "DISTANCE_SENSOR": 20.0,
                      "SYS_STATUS": 2.0, "BATTERY_STATUS": 1.0, "EXTENDED_SYS_STATE": 2.0}
"""What the adapter asks the vehicle to stream (MAV_CMD_SET_MESSAGE_INTERVAL) from its first heartbeat on:
ArduPilot sends nothing else until asked (its SR*/MAV*_ stream rates default to 0). The heartbeat at 4 Hz
shows a mode change within a quarter of a second instead of a second."""

ARDUCOPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE", 9: "LAND",
    11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
    20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE",
    27: "AUTO_RTL", 28: "TURTLE",
}
"""ArduCopter's custom modes (HEARTBEAT custom_mode), from its Copter/mode.h."""
PX4_MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED", 8: "RATTITUDE"}
PX4_AUTO_MODES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 7: "RTGS", 8: "FOLLOW_TARGET", 9: "PRECLAND"}
"""PX4's main and AUTO sub modes (custom_mode = main << 16 | sub << 24), from its px4_custom_mode.h."""


def arducopter_mode_name(custom_mode: int) -> str:
    """ArduCopter's name for a HEARTBEAT custom_mode."""
    return ARDUCOPTER_MODES.get(custom_mode, f"mode {custom_mode}")


def px4_mode_name(custom_mode: int) -> str:
    """PX4's name for a HEARTBEAT custom_mode, e.g. "OFFBOARD" or "AUTO.LAND"."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    name = PX4_MAIN_MODES.get(main, f"mode {main}")
    return f"{name}.{PX4_AUTO_MODES.get(sub, sub)}" if main == 4 else name


@dataclass(frozen=True)
class Autopilot:
    """How one autopilot family is flown from off-board.

    ``control_mode`` is (param2, param3) of MAV_CMD_DO_SET_MODE with the custom-mode flag: ArduPilot's
    custom mode number, or PX4's (main mode, sub mode); ``control_custom_mode`` is the HEARTBEAT custom_mode
    that shows it, ``land_custom_modes`` those its land command switches to, ``self_landing_modes`` those
    in which it comes down by itself (land, return).
    """

    name: str
    control_mode_name: str
    control_mode: tuple[float, float]
    control_custom_mode: int
    land_custom_modes: frozenset[int]
    velocity_frame: int
    takeoff_by_command: bool
    """ArduPilot climbs with MAV_CMD_NAV_TAKEOFF; PX4 in OFFBOARD is climbed with velocity setpoints."""
    arm_before_mode: bool
    """PX4 wants setpoints streaming, then arming, then OFFBOARD; ArduPilot wants GUIDED, then arming."""
    mode_name: Callable[[int], str]
    self_landing_modes: frozenset[int]


ARDUPILOT = Autopilot(
    "ArduPilot", "GUIDED", (4.0, 0.0), 4, frozenset({9}), MAV_FRAME_BODY_OFFSET_NED,
    takeoff_by_command=True, arm_before_mode=False, mode_name=arducopter_mode_name,
    self_landing_modes=frozenset({6, 9, 21, 27}),  # RTL, LAND, SMART_RTL, AUTO_RTL
)
PX4 = Autopilot(
    "PX4", "OFFBOARD", (6.0, 0.0), 6 << 16, frozenset({4 << 16 | 6 << 24}), MAV_FRAME_BODY_NED,
    takeoff_by_command=False, arm_before_mode=True, mode_name=px4_mode_name,
    self_landing_modes=frozenset({4 << 16 | 5 << 24, 4 << 16 | 6 << 24, 4 << 16 | 9 << 24}),  # AUTO.RTL, .LAND, .PRECLAND
)
AUTOPILOTS = {MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT, MAV_AUTOPILOT_PX4: PX4}


def result_name(result: int) -> str:
    """A COMMAND_ACK result in words."""
    return MAV_RESULT_NAMES.get(result, f"result {result}")
