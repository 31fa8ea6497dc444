"""The "tello" backend against a loopback Tello speaking the UDP SDK text protocol (tests/peers/tello_drone.py):
take-off, rc sticks scaled from m/s, the setpoint watchdog, the keep-alive, land, link loss, and frames
from djitellopy's decoder converted from RGB to BGR."""

from __future__ import annotations

import contextlib
import sys
import time
import types
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from mission.clock import WallClock
from mission.drone import Drone
from mission.load.mission_file import Mission
from mission.host.manager import drone_backends, load_plugins
from mission.types import Command
from peers.polling import assert_watchdog_held, poll_through_cut, wait_for_hold, wait_until
from peers.ports import free_udp_port
from peers.tello_drone import LoopbackTello
from plugins.tello_backend import TelloDrone, parse_state, rc_command



def tello_mission(uri: str) -> Mission:
    return Mission.model_validate({
        "mission": "tello loopback", "building": {"rope_length_m": 5},
        "drone": {"backend": "tello", "uri": uri, "max_horizontal_m_s": 0.5, "max_climb_m_s": 0.5, "max_descent_m_s": 0.5},
        "stages": [{"name": "takeoff", "params": {}}],
    })


@contextlib.contextmanager
def connected(uri_options: str = ";video=off", **peer_options: Any) -> Iterator[tuple[LoopbackTello, TelloDrone]]:
    """A loopback Tello and a TelloDrone connected to it; both closed afterwards."""
    command_port, state_port = free_udp_port(), free_udp_port()
    peer = LoopbackTello(command_port, state_port, **peer_options).start()
    uri = f"127.0.0.1;command_port={command_port};state_port={state_port};connect_timeout_s=2{uri_options}"
    drone = TelloDrone(tello_mission(uri), WallClock())
    try:
        drone.connect()
        yield peer, drone
    finally:
        drone.close()
        peer.close()


def sticks(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split()[1:])


def test_takeoff_rc_scaling_watchdog_keepalive_and_land() -> None:
    with connected(";video=off;keepalive_s=0.3", auto_land_s=1.0) as (peer, drone):
        assert isinstance(drone, Drone)
        assert drone.telemetry().battery_fraction == pytest.approx(0.9)
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().flying, 10.0)
        assert wait_until(lambda: drone.telemetry().height_m == pytest.approx(0.8, abs=0.01), 10.0)  # ToF - ToF on the ground

        set_s = time.monotonic()
        drone.set_velocity(0.3, -0.2, -0.25, 0.5)  # limits 0.5 m/s; yaw full stick 100 deg/s; then quiet

        def received() -> list[tuple[float, tuple[int, ...]]]:
            return [(t, sticks(text)) for t, text in peer.record.texts("rc ") if t > set_s]

        moving, held = (-40, 60, 50, 29), (0, 0, 0, 0)  # a right, b forward, c up, d yaw clockwise
        assert wait_for_hold(received, moving, held)
        assert_watchdog_held(received(), set_s, moving, held)

        # past the peer's 1 s auto-land: the rc stream and the keep-alive (every keepalive_s) keep it up
        assert wait_until(lambda: len([text for _t, text in peer.record.commands if text == "command"]) >= 4, 10.0)
        assert peer.flying and "auto-land: no command" not in peer.events()

        drone.land()
        assert wait_until(lambda: not drone.telemetry().flying, 10.0)
        assert peer.events()[-2:] == ["land", "landed"]
        landed_s = max(t for t, what in peer.record.events if what == "landed")
        assert not [t for t, _text in peer.record.texts("rc ") if t > landed_s]  # the descent took 0.27 s of the Tello's time


def test_link_loss_reports_link_age_never_blocks_and_sees_the_auto_landing() -> None:
    with connected(auto_land_s=0.6) as (peer, drone):
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().flying, 10.0)
        cut = poll_through_cut(drone, peer, 1.2)
        cut.assert_link_age_honest_and_calls_unblocked()
        assert peer.record.dropped >= 5  # the rc stream went on (24 on a quiet machine)
        assert "auto-land: no command" in peer.events()
        assert wait_until(lambda: not drone.telemetry().flying, 10.0)  # seen once the link is back
        assert wait_until(lambda: drone.telemetry().link_age_s < 0.5, 10.0)


def test_no_tello_is_a_clear_connection_error() -> None:
    uri = f"127.0.0.1;command_port={free_udp_port()};state_port={free_udp_port()};video=off;connect_timeout_s=0.3"
    with pytest.raises(ConnectionError, match=r"no answer to 'command' from the Tello at 127\.0\.0\.1:\d+ within 0\.3 s"):
        TelloDrone(tello_mission(uri), WallClock()).connect()


def test_frames_from_djitellopys_decoder_are_converted_to_bgr(monkeypatch: pytest.MonkeyPatch) -> None:
    class FakeBackgroundFrameRead:
        """djitellopy's decoder as it behaves: a placeholder first, then new RGB arrays."""

        def __init__(self, tello: object, address: str) -> None:
            assert address.startswith("udp://@127.0.0.1:")
            self.frame = np.zeros((300, 400, 3), np.uint8)

        def start(self) -> None:
            rgb = np.zeros((720, 960, 3), np.uint8)
            rgb[..., 0] = 200  # red
            self.frame = rgb

        def stop(self) -> None:
            pass

    fake = types.ModuleType("djitellopy")
    fake_tello = types.ModuleType("djitellopy.tello")
    fake_tello.BackgroundFrameRead = FakeBackgroundFrameRead  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "djitellopy", fake)
    monkeypatch.setitem(sys.modules, "djitellopy.tello", fake_tello)
    with connected(";video=on") as (peer, drone):
        assert wait_until(lambda: drone.frame() is not None, 10.0)
        frame = drone.frame()
        assert frame is not None and frame.image.shape == (240, 320, 3)
        assert tuple(frame.image[120, 160]) == (0, 0, 200)  # BGR: red is last
        assert wait_until(lambda: "streamon" in [text for _t, text in peer.record.commands], 10.0)


def test_state_string_and_rc_scaling_units() -> None:
    state = parse_state("pitch:-2;roll:1;yaw:90;vgx:3;vgy:-1;vgz:0;templ:60;temph:62;tof:95;h:80;bat:76;baro:1.5;time:4;\r\n")
    assert state["bat"] == 76 and state["vgx"] == 3 and state["yaw"] == 90
    assert rc_command(Command(0.25, 0.5, 0.5, -1.0), 0.5, 0.5, 100.0) == "rc 100 50 -100 -57"
    assert rc_command(Command(5.0, 0.0, 0.0, 0.0), 0.5, 0.5, 100.0) == "rc 0 100 0 0"  # clipped to full stick


def test_the_backend_is_installed_without_djitellopy() -> None:
    backend = drone_backends(load_plugins())["tello"]
    assert backend.make is TelloDrone and not backend.simulated
