"""The "ardrone" backend against a loopback AR.Drone 2.0 (tests/peers/ardrone.py): the AT command stream
(REF, PCMD's float bit patterns and forward sign, COMWDG, rising sequence numbers), demo navdata,
the setpoint watchdog's hover, emergency stop, link loss, and PaVE video frames converted to BGR."""

from __future__ import annotations

import contextlib
import logging
import struct
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest

from mission.clock import WallClock
from mission.drone import Drone
from mission.load.mission_file import Mission
from mission.host.manager import drone_backends, load_plugins
from peers.ardrone import LoopbackARDrone, navdata_packet
from peers.polling import IN_FLIGHT_S, assert_watchdog_held, poll_through_cut, wait_for_hold, wait_until
from peers.ports import free_tcp_port, free_udp_port
from plugins.ardrone_backend import ARDroneDrone, at, float_bits, parse_navdata



def rounded(pcmd: tuple[int, float, float, float, float]) -> tuple[float, ...]:
    """AT*PCMD's flag and sticks, the float32 sticks rounded to 1e-6."""
    return (pcmd[0], *(round(value, 6) for value in pcmd[1:]))


def ardrone_mission(uri: str) -> Mission:
    return Mission.model_validate({
        "mission": "ardrone loopback", "building": {"rope_length_m": 5},
        "drone": {"backend": "ardrone", "uri": uri, "max_horizontal_m_s": 0.5},
        "stages": [{"name": "takeoff", "params": {}}],
    })


@contextlib.contextmanager
def connected(video: str = "off", decoder: Any = None, **peer_options: Any) -> Iterator[tuple[LoopbackARDrone, ARDroneDrone]]:
    """A loopback AR.Drone and an ARDroneDrone connected to it; both closed afterwards."""
    at_port, navdata_port, video_port = free_udp_port(), free_udp_port(), free_tcp_port()
    peer = LoopbackARDrone(at_port, navdata_port, video_port if video == "on" else None, **peer_options).start()
    uri = f"127.0.0.1;at_port={at_port};navdata_port={navdata_port};video_port={video_port};video={video};connect_timeout_s=2"
    drone = ARDroneDrone(ardrone_mission(uri), WallClock(), video_decoder=decoder)
    try:
        drone.connect()
        yield peer, drone
    finally:
        drone.close()
        peer.close()


def after_what_was_on_its_way() -> float:
    """Now, once the commands sent before now have had time to arrive (``IN_FLIGHT_S``)."""
    time.sleep(IN_FLIGHT_S)
    return time.monotonic()


def test_at_command_stream_takeoff_sticks_forward_sign_watchdog_keepalive_and_land() -> None:
    with connected() as (peer, drone):
        assert isinstance(drone, Drone)
        assert [c.args for c in peer.record.named("CONFIG")][0] == ('"general:navdata_demo"', '"TRUE"')
        assert drone.telemetry().battery_fraction == pytest.approx(0.8)
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().height_m >= 0.79, 10.0)
        refs = peer.record.named("REF")
        assert refs and all(int(c.args[0]) == 0x11540000 | 1 << 9 for c in refs)
        assert peer.record.named("FTRIM")[0].seq < refs[0].seq

        set_s = time.monotonic()
        drone.set_velocity(0.2, 0.1, -0.35, 0.875)  # full stick: 0.5 m/s (the mission's limit), 0.7 m/s, 1.75 rad/s

        def received() -> list[tuple[float, tuple[float, ...]]]:
            return [(c.time_s, rounded(c.pcmd())) for c in peer.record.named("PCMD") if c.time_s > set_s]

        moving = (1, 0.2, -0.4, 0.5, 0.5)  # roll right, pitch < 0 forward, gaz up, yaw clockwise
        held = (0, 0.0, 0.0, 0.0, 0.0)  # the drone's own hover
        assert wait_for_hold(received, moving, held)
        assert_watchdog_held(received(), set_s, moving, held)
        assert wait_until(lambda: drone.telemetry().velocity_forward_m_s == pytest.approx(0.0), 10.0)
        # the keep-alive repeats while the sticks stream (every COMWDG_PERIOD_S; the peer's com watchdog is
        # 0.5 s, the SDK's 2 s): several, each a command of its own in the sequence
        assert wait_until(lambda: len(peer.record.named("COMWDG")) >= 3, 10.0)
        seqs = [c.seq for c in peer.record.commands]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)

        drone.set_stick(0.1, -0.3, 0.2, -0.4)  # the AR.Drone's own command: pitch < 0 is forward
        assert wait_until(lambda: drone.telemetry().velocity_forward_m_s > 0.25, 10.0)
        assert rounded(peer.record.named("PCMD")[-1].pcmd()) == (1, 0.1, -0.3, 0.2, -0.4)

        drone.land()
        assert wait_until(lambda: not drone.telemetry().flying, 10.0)
        assert int(peer.record.named("REF")[-1].args[0]) == 0x11540000
        quiet_s = after_what_was_on_its_way()
        time.sleep(0.5)
        assert not [c for c in peer.record.named("REF") if c.time_s > quiet_s]  # no longer repeated


def test_emergency_stop_cuts_the_motors_and_the_sticks() -> None:
    with connected() as (peer, drone):
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().flying, 10.0)
        drone.emergency_stop()
        assert wait_until(lambda: "emergency: motors off" in peer.record.events, 10.0)
        assert wait_until(lambda: not drone.telemetry().flying, 10.0)
        quiet_s = after_what_was_on_its_way()
        time.sleep(0.5)
        assert not [c for c in peer.record.named("PCMD") if c.time_s > quiet_s]
        drone.takeoff()
        assert drone.takeoff_refusal is not None and "emergency mode" in drone.takeoff_refusal


def test_link_loss_grows_the_link_age_without_blocking() -> None:
    with connected() as (peer, drone):
        cut = poll_through_cut(drone, peer, 1.2)
        cut.assert_link_age_honest_and_calls_unblocked()
        assert peer.record.dropped >= 5  # the command stream went on (36 on a quiet machine)
        assert wait_until(lambda: drone.telemetry().link_age_s < 0.2, 10.0)


class RawDecoder:
    """Stands in for ardrone-sdk's H.264 decoder: the test peer's PaVE payload is raw RGB."""

    def decode(self, packet: bytes) -> tuple[int, int, bytes]:
        header_size, payload_size, width, height = struct.unpack_from("<HIHH", packet, 6)
        return width, height, packet[header_size:header_size + payload_size]


def test_video_pave_frames_are_decoded_and_converted_to_bgr() -> None:
    with connected(video="on", decoder=RawDecoder(), video_frames=10) as (_peer, drone):
        assert wait_until(lambda: (f := drone.frame()) is not None and f.seq >= 5, 10.0)
        frame = drone.frame()
        assert frame is not None and frame.image.shape == (240, 320, 3)
        blue, green, red = frame.image[120, 160]
        assert red >= 50 and blue == 0 and green == 0


def test_video_without_ardrone_sdk_stays_dark_and_says_why(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture,
) -> None:
    monkeypatch.setitem(sys.modules, "ardrone", None)
    with caplog.at_level(logging.WARNING, "ropescout.drones"), connected(video="on", video_frames=3) as (_peer, drone):
        assert wait_until(lambda: "ropescout[ardrone]" in caplog.text, 10.0)
        assert drone.frame() is None
        assert wait_until(lambda: drone.telemetry().link_age_s < 0.5, 10.0)  # flying needs no video


def test_navdata_and_at_encoding() -> None:
    demo = (3 << 16, 61, -1500.0, 2500.0, 90000.0, 1234, 250.0, -100.0, 0.0, 7)
    navdata = parse_navdata(navdata_packet(1, 42, demo))
    assert navdata is not None and navdata.sequence == 42 and navdata.altitude_mm == 1234
    assert navdata.battery_pct == 61 and navdata.theta_mdeg == -1500.0 and navdata.vx_mm_s == 250.0
    corrupted = bytearray(navdata_packet(1, 42, demo))
    corrupted[30] ^= 0xFF
    assert parse_navdata(bytes(corrupted)) is None
    assert float_bits(-0.8) == -1085485875  # the SDK document's own example
    assert at("PCMD", 5, 1, 0.0, -0.8, 0.0, 0.0) == "AT*PCMD=5,1,0,-1085485875,0,0\r"
    assert at("CONFIG", 6, "general:navdata_demo", "TRUE") == 'AT*CONFIG=6,"general:navdata_demo","TRUE"\r'


def test_no_drone_is_a_clear_connection_error() -> None:
    uri = f"127.0.0.1;at_port={free_udp_port()};navdata_port={free_udp_port()};video=off;connect_timeout_s=0.3"
    with pytest.raises(ConnectionError, match=r"no navdata from the AR\.Drone at 127\.0\.0\.1:\d+ within 0\.3 s"):
        ARDroneDrone(ardrone_mission(uri), WallClock()).connect()


def test_the_backend_is_installed_without_ardrone_sdk() -> None:
    backend = drone_backends(load_plugins())["ardrone"]
    assert backend.make is ARDroneDrone and not backend.simulated
