"""What the adapter knows of the vehicle, built from the MAVLink messages it streams.

Heights are above the take-off point: a downward rangefinder (DISTANCE_SENSOR) minus its reading when
the take-off was asked for (``mark_ground``) while it is fresh and in range, else LOCAL_POSITION_NED's
altitude above where the vehicle stood then. Velocities come from LOCAL_POSITION_NED (north, east, down) rotated into the
body frame by the ATTITUDE yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from mission.api import Refusal, Takeover, Telemetry
from plugins.mavlink.protocol import (
    MAV_LANDED_STATE_ON_GROUND,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_SENSOR_ROTATION_PITCH_270,
    MAV_SEVERITY_WARNING,
)

RANGE_FRESH_S = 0.5
STATUS_TEXT_KEEP_S = 3.0


@dataclass
class Ack:
    """The vehicle's latest answer to one command."""

    result: int
    time_s: float


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT as it arrived."""

    time_s: float
    severity: int
    text: str


@dataclass
class VehicleState:
    """The latest of everything the vehicle reported; the drone guards it with its lock."""

    last_message_s: float = -math.inf
    armed: bool = False
    custom_mode: int | None = None
    landed_state: int | None = None
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    attitude_s: float = -math.inf
    ned_position_m: tuple[float, float, float] | None = None
    ned_velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    position_s: float = -math.inf
    ground_down_m: float | None = None
    range_m: float | None = None
    range_s: float = -math.inf
    ground_range_m: float = 0.0
    battery_fraction: float | None = None
    battery_unknown: bool = False
    """The vehicle reports its battery, but without a charge (battery_remaining -1)."""
    acks: dict[int, Ack] = field(default_factory=dict)
    status_texts: list[StatusText] = field(default_factory=list)
    last_seen_s: dict[str, float] = field(default_factory=dict)
    """When each message type last arrived (the streams the adapter asked for, and whether they came)."""

    def handle(self, msg: Any, now_s: float, autopilot_component: int) -> None:
        """Take in one message from the vehicle."""
        self.last_message_s = now_s
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() != autopilot_component:
            return  # a camera or gimbal: alive, but not the autopilot's state
        self.last_seen_s[kind] = now_s
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is not None:
            handler(msg, now_s)

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        self.custom_mode = msg.custom_mode

    def _on_extended_sys_state(self, msg: Any, now_s: float) -> None:
        self.landed_state = msg.landed_state

    def _on_attitude(self, msg: Any, now_s: float) -> None:
        self.roll_rad, self.pitch_rad, self.yaw_rad = msg.roll, msg.pitch, msg.yaw
        self.attitude_s = now_s

    def _on_local_position_ned(self, msg: Any, now_s: float) -> None:
        self.ned_position_m = (msg.x, msg.y, msg.z)
        self.ned_velocity_m_s = (msg.vx, msg.vy, msg.vz)
        self.position_s = now_s
        if self.ground_down_m is None:
            self.ground_down_m = msg.z

    def _on_distance_sensor(self, msg: Any, now_s: float) -> None:
        if msg.orientation != MAV_SENSOR_ROTATION_PITCH_270:
            return
        if not msg.min_distance <= msg.current_distance <= msg.max_distance:
            return
        if self.range_m is None:
            self.ground_range_m = msg.current_distance / 100.0
        self.range_m, self.range_s = msg.current_distance / 100.0, now_s

    def _on_sys_status(self, msg: Any, now_s: float) -> None:
        self._battery(msg.battery_remaining)

    def _on_battery_status(self, msg: Any, now_s: float) -> None:
        self._battery(msg.battery_remaining)

    def _battery(self, remaining_pct: int) -> None:
        if remaining_pct >= 0:
            self.battery_fraction = remaining_pct / 100.0
        else:
            self.battery_unknown = True

    def _on_command_ack(self, msg: Any, now_s: float) -> None:
        self.acks[msg.command] = Ack(msg.result, now_s)

    def _on_statustext(self, msg: Any, now_s: float) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        self.status_texts = [s for s in self.status_texts if now_s - s.time_s <= STATUS_TEXT_KEEP_S]
        self.status_texts.append(StatusText(now_s, msg.severity, text.rstrip("\x00").strip()))

    def mark_ground(self) -> None:
        """Take the current readings as the ground: heights count from here (called on take-off)."""
        if self.range_m is not None:
            self.ground_range_m = self.range_m
        if self.ned_position_m is not None:
            self.ground_down_m = self.ned_position_m[2]

    def warnings_since(self, since_s: float) -> str:
        """The vehicle's warnings (severity WARNING or worse: "PreArm: ...", "Arm: ...") since ``since_s``, joined."""
        texts = [s.text for s in self.status_texts if s.time_s >= since_s and s.severity <= MAV_SEVERITY_WARNING]
        return "; ".join(dict.fromkeys(texts))

    def height_m(self, now_s: float) -> float:
        """Height above the take-off point: rangefinder if fresh, else local position."""
        if self.range_m is not None and now_s - self.range_s <= RANGE_FRESH_S:
            return self.range_m - self.ground_range_m
        if self.ned_position_m is not None and self.ground_down_m is not None:
            return self.ground_down_m - self.ned_position_m[2]
        return 0.0

    def flying(self) -> bool:
        """Armed and, if the vehicle reports it, not standing on the ground."""
        return self.armed and self.landed_state != MAV_LANDED_STATE_ON_GROUND

    def telemetry(self, now_s: float, takeover: Takeover | None = None, refusal: Refusal | None = None) -> Telemetry:
        """A snapshot at the time of the last message; ``link_age_s`` is how long ago that was."""
        north, east, down = self.ned_velocity_m_s
        sin_yaw, cos_yaw = math.sin(self.yaw_rad), math.cos(self.yaw_rad)
        return Telemetry(
            time_s=self.last_message_s if math.isfinite(self.last_message_s) else now_s,
            armed=self.armed,
            flying=self.flying(),
            roll_rad=self.roll_rad,
            pitch_rad=self.pitch_rad,
            yaw_rad=self.yaw_rad,
            velocity_forward_m_s=north * cos_yaw + east * sin_yaw,
            velocity_right_m_s=-north * sin_yaw + east * cos_yaw,
            velocity_down_m_s=down,
            height_m=self.height_m(now_s),
            battery_fraction=self.battery_fraction if self.battery_fraction is not None else 0.0,
            link_age_s=max(0.0, now_s - self.last_message_s),
            takeover=takeover,
            refusal=refusal,
        )
