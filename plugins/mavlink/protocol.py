"""The MAVLink numbers the adapter uses, and what differs between ArduPilot and PX4.

Plain numbers from the MAVLink common message set, so that this module imports without pymavlink.
"""

from __future__ import annotations

from dataclasses import dataclass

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

MESSAGE_IDS = {"SYS_STATUS": 1, "ATTITUDE": 30, "LOCAL_POSITION_NED": 32, "DISTANCE_SENSOR": 132,
               "BATTERY_STATUS": 147, "EXTENDED_SYS_STATE": 245}
TELEMETRY_RATES_HZ = {"ATTITUDE": 20.0, "LOCAL_POSITION_NED": 20.0, "DISTANCE_SENSOR": 20.0,
                      "SYS_STATUS": 2.0, "BATTERY_STATUS": 1.0, "EXTENDED_SYS_STATE": 2.0}
"""What the adapter asks the vehicle to stream on connect (MAV_CMD_SET_MESSAGE_INTERVAL)."""


@dataclass(frozen=True)
class Autopilot:
    """How one autopilot family is flown from off-board.

    ``control_mode`` is (param2, param3) of MAV_CMD_DO_SET_MODE with the custom-mode flag: ArduPilot's
    custom mode number, or PX4's (main mode, sub mode).
    """

    name: str
    control_mode_name: str
    control_mode: tuple[float, float]
    velocity_frame: int
    takeoff_by_command: bool
    """ArduPilot climbs with MAV_CMD_NAV_TAKEOFF; PX4 in OFFBOARD is climbed with velocity setpoints."""
    arm_before_mode: bool
    """PX4 wants setpoints streaming, then arming, then OFFBOARD; ArduPilot wants GUIDED, then arming."""


ARDUPILOT = Autopilot(
    "ArduPilot", "GUIDED", (4.0, 0.0), MAV_FRAME_BODY_OFFSET_NED, takeoff_by_command=True, arm_before_mode=False,
)
PX4 = Autopilot("PX4", "OFFBOARD", (6.0, 0.0), MAV_FRAME_BODY_NED, takeoff_by_command=False, arm_before_mode=True)
AUTOPILOTS = {MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT, MAV_AUTOPILOT_PX4: PX4}


def result_name(result: int) -> str:
    """A COMMAND_ACK result in words."""
    return MAV_RESULT_NAMES.get(result, f"result {result}")
