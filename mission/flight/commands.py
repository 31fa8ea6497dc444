"""The tick's one command: clipped to the mission's limits, sent to the drone, and recorded as sent.

Behaviours put at most one ``Command`` a tick on the blackboard; this is the only place that calls the
drone's command methods, so every backend receives setpoints already within the mission's speed limits,
and the flight log says exactly what went out.
"""

from __future__ import annotations

import math

from mission.drone import Drone
from mission.load.mission_file import DroneSettings
from mission.types import Command

MAX_YAW_RATE_RAD_S = math.radians(100.0)
"""Yaw rate limit of every drone."""


def clip_command(limits: DroneSettings, command: Command) -> Command:
    """A velocity setpoint within the mission's speed limits (horizontal speed scaled, not clipped per axis, so the
    direction is kept); an action is returned as it is."""
    if command.kind != "velocity":
        return command
    sideways_m_s = math.hypot(command.forward_m_s, command.right_m_s)
    scale = min(1.0, limits.max_horizontal_m_s / sideways_m_s) if sideways_m_s > 0 else 1.0
    return Command(
        forward_m_s=command.forward_m_s * scale,
        right_m_s=command.right_m_s * scale,
        down_m_s=max(-limits.max_climb_m_s, min(limits.max_descent_m_s, command.down_m_s)),
        yaw_rate_rad_s=max(-MAX_YAW_RATE_RAD_S, min(MAX_YAW_RATE_RAD_S, command.yaw_rate_rad_s)),
    )


def send_command(drone: Drone, limits: DroneSettings, command: Command | None) -> Command | None:
    """Clip ``command`` and send it to ``drone``; returns what was sent (None: nothing was asked this tick,
    and nothing is sent, so the drone's own setpoint watchdog holds it after 0.5 s)."""
    if command is None:
        return None
    sent = clip_command(limits, command)
    if sent.kind == "velocity":
        drone.set_velocity(sent.forward_m_s, sent.right_m_s, sent.down_m_s, sent.yaw_rate_rad_s)
    elif sent.kind == "hold":
        drone.hold()
    elif sent.kind == "takeoff":
        drone.takeoff()
    elif sent.kind == "land":
        drone.land()
    elif sent.kind == "emergency_stop":
        drone.emergency_stop()
    else:
        raise ValueError(f"unknown command kind {sent.kind!r}")
    return sent
