"""The daemon's engine outputs over real UDP: VMC read back by an independent receiver
against the daemon's own pose stream, and the plain OSC events."""

from __future__ import annotations

import socket
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pythonosc", reason="python-osc (test extra) is the independent receiver")

from pythonosc.dispatcher import Dispatcher  # noqa: E402

from fwd.daemon import Daemon  # noqa: E402
from fwd.engines.performers import Performers  # noqa: E402
from fwd.engines.sender import EngineOutputs, UdpSender  # noqa: E402
from fwd.engines.vmc import HUMAN_BONES  # noqa: E402
from fwd.errors import ConfigError  # noqa: E402
from fwd.live import LiveStage  # noqa: E402
from fwd.motion.world import WorldScale  # noqa: E402
from fwd.service.config import ConfigFileError, parse_settings  # noqa: E402
from fwd.service.stages import engine_outputs, performance_hook  # noqa: E402
from vmc_receiver import VmcReceiver  # noqa: E402

RATE = 60.0
SIM = "sim:?type=walk&path=turn90&count=1&seed=5&finger_mm=75"


def _receiver_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    return sock


def _run(uri: str | list[str], outputs: EngineOutputs, drain) -> list[tuple[str, str, dict[str, Any]]]:
    """The daemon on ``uri`` (or several) with ``outputs`` as a sink; ``drain()`` reads the receivers
    between steps, so no socket buffer overflows however fast the simulator runs."""
    seen: list[tuple[str, str, dict[str, Any]]] = []

    def sink(kind: str, device: str, body: dict[str, Any]) -> None:
        seen.append((kind, device, body))
        outputs(kind, device, body)

    settings = parse_settings("", "<test>")
    # a still host clock: the stream's own time alone paces the poses, so every frame is due
    # between the simulator's frames however fast they come
    daemon = Daemon([uri] if isinstance(uri, str) else uri, None, live=LiveStage(RATE), on_performance=performance_hook(settings, 75.0),
                    on_event=sink, clock=lambda: 0.0)
    daemon.start()
    for _ in range(100_000):
        daemon.step(0.05)
        drain()
        if daemon.ended:
            break
    daemon.shutdown()
    drain()
    return seen


def test_an_independent_vmc_receiver_follows_the_pose_stream_to_the_millimetre() -> None:
    sock = _receiver_socket()
    receiver = VmcReceiver()
    sender = UdpSender([f"127.0.0.1:{sock.getsockname()[1]}"], "VMC")
    outputs = EngineOutputs(Performers(WorldScale()), vmc=sender)
    seen = _run(SIM, outputs, lambda: receiver.read(sock))
    skeleton = next(b for k, _, b in seen if k == "skeleton")
    poses = [b for k, _, b in seen if k == "pose"]
    assert len(poses) > 100
    assert sender.stats.errors == sender.stats.dropped == 0 and outputs.failures == 0
    # every pose is one VMC frame with every bone, at the pose rate
    assert len(receiver.frames) == len(poses)
    # /VMC/Ext/T: the pose's stream time, counted from the first frame sent
    assert [f.t for f in receiver.frames] == pytest.approx([p["t"] - poses[0]["t"] for p in poses], abs=1e-4)
    assert [p["frame"] for p in poses] == list(range(len(poses)))
    gaps = np.diff([f.t for f in receiver.frames])
    assert np.abs(gaps - 1.0 / RATE).max() < 1e-4
    assert all(sorted(f.bones) == sorted(HUMAN_BONES) and f.ok == 1 for f in receiver.frames)
    # human scale: metres per table mm = 0.82 m leg / 75 mm finger; Unity = fwd mirrored in X
    m = 0.82 / skeleton["finger_mm"]
    expected = np.array([[-p["root"][0] * m, p["root"][2] * m, p["root"][1] * m] for p in poses])
    hips = np.array([f.world()["Hips"] for f in receiver.frames])
    assert np.abs(hips - expected).max() < 0.02  # metres
    feet = np.array([f.world()["LeftFoot"] for f in receiver.frames])
    stream_feet = np.array([[-p["feet"]["left"][0] * m, p["feet"]["left"][1] * m] for p in poses])
    assert np.median(np.linalg.norm(feet[:, [0, 2]] - stream_feet, axis=1)) < 0.05
    # the hips travelled the simulated turn: metres both ways on the ground
    assert np.ptp(hips[:, 0]) > 1.0 and np.ptp(hips[:, 2]) > 1.0
    sock.close(); sender.close()


def test_osc_events_arrive_with_their_documented_arguments() -> None:
    sock = _receiver_socket()
    got: dict[str, list[tuple[Any, ...]]] = {}
    dispatcher = Dispatcher()
    dispatcher.set_default_handler(lambda address, *args: got.setdefault(address, []).append(args))

    def drain() -> None:
        while True:
            try:
                data = sock.recv(65536)
            except BlockingIOError:
                return
            dispatcher.call_handlers_for_packet(data, ("127.0.0.1", 0))

    sender = UdpSender([f"127.0.0.1:{sock.getsockname()[1]}"], "OSC")
    seen = _run(SIM, EngineOutputs(Performers(WorldScale()), osc=sender), drain)
    footprints = [b for k, _, b in seen if k == "footprint"]
    poses = [b for k, _, b in seen if k == "pose"]
    contacts = sum(len(b["contacts"]) for k, _, b in seen if k == "contact")
    assert len(got["/fwd/contact"]) == contacts
    device, event, touch, x, y = got["/fwd/contact"][0]
    assert device == "sim" and event == "down" and isinstance(touch, int) and 0 < x < 1000 and 0 < y < 620
    assert len(got["/fwd/footprint"]) == len(footprints)
    final = [a for a in got["/fwd/footprint"] if a[6] == 1]
    assert len(final) == sum(b["final"] for b in footprints)
    first = next(b for b in footprints if b["final"])
    assert final[0][2:4] == pytest.approx((first["x"], first["y"]), abs=1e-3)
    states = [a[2] for a in got["/fwd/performance"]]
    assert states[0] == "begin" and states[-1] == "end"
    (klass,) = got["/fwd/class"]
    published = next(b for k, _, b in seen if k == "class")
    assert klass == ("sim", published["performance"], published["type"], pytest.approx(published["probabilities"][published["type"]]))
    assert klass[2] == "walk" and 0 < klass[3] <= 1
    assert len(got["/fwd/root"]) == len(poses)
    last = got["/fwd/root"][-1]
    assert last[1:3] == (poses[-1]["performance"], poses[-1]["frame"])
    assert last[3] == pytest.approx(poses[-1]["root"][0], abs=1e-2)  # table mm, as contacts
    assert last[7] == pytest.approx(poses[-1]["root"][1] * 0.82 / 75.0, abs=1e-4)  # world Z, metres
    assert 0.8 < last[6] < 1.0  # world Y: the hips of a person
    assert last[-1] == 0 and all(a[-1] == 1 for a in got["/fwd/root"][:-1])  # provisional until the end
    sock.close(); sender.close()


def test_vmc_and_osc_configuration() -> None:
    settings = parse_settings('[vmc]\ntarget = "127.0.0.1:39539"\n[osc]\ntarget = ["127.0.0.1:9000", "[::1]:9001"]\n',
                              "/etc/fwd/fwd.toml")
    assert settings.vmc.target == ("127.0.0.1:39539",) and settings.vmc.performer == "first"
    assert settings.osc.target == ("127.0.0.1:9000", "[::1]:9001")
    assert engine_outputs(parse_settings("", "x")) is None  # both off by default
    outputs = engine_outputs(settings)
    assert outputs is not None and outputs.vmc is not None and outputs.osc is not None
    outputs.close()
    with pytest.raises(ConfigFileError, match=r"fwd.toml:2: vmc.target: must be 'host:port'"):
        parse_settings('[vmc]\ntarget = "localhost"\n', "/etc/fwd/fwd.toml")
    with pytest.raises(ConfigFileError, match=r"osc.target: names the same target twice"):
        parse_settings('[osc]\ntarget = ["a:1", "a:1"]\n', "/etc/fwd/fwd.toml")
    with pytest.raises(ConfigFileError, match=r"vmc.performer: must be one of 'first', 'latest'"):
        parse_settings('[vmc]\nperformer = "loudest"\n', "/etc/fwd/fwd.toml")
    with pytest.raises(ConfigError, match=r"cannot resolve"):
        UdpSender(["no-such-host.invalid:39539"], "VMC")


def test_a_receiver_that_is_not_listening_is_counted_not_raised() -> None:
    sock = _receiver_socket()
    port = sock.getsockname()[1]
    sock.close()  # nothing listens there now
    sender = UdpSender([f"127.0.0.1:{port}"], "OSC")
    for _ in range(3):
        sender.send([b"/x\x00\x00,\x00\x00\x00"])
    assert sender.stats.sent + sender.stats.errors == 3
    sender.close()


def test_a_malformed_message_is_counted_and_the_sink_goes_on() -> None:
    sock = _receiver_socket()
    sender = UdpSender([f"127.0.0.1:{sock.getsockname()[1]}"], "OSC")
    outputs = EngineOutputs(Performers(WorldScale()), osc=sender)
    outputs("footprint", "sim", {"performance": 1})  # keys missing
    outputs("class", "sim", {"performance": 1, "type": "walk", "probabilities": {"walk": 0.9}})
    assert outputs.failures == 1 and sender.stats.sent == 1
    sock.close(); sender.close()


def test_fwd_run_vmc_option_is_checked_like_the_configuration(capsys) -> None:
    from fwd.cli import main

    with pytest.raises(SystemExit) as exited:  # a malformed command line: argparse's status 2
        main(["run", "--device", "sim:?count=1", "--vmc", "localhost", "--seconds", "1"])
    assert exited.value.code == 2
    assert "argument --vmc: must be 'host:port' such as '127.0.0.1:39539', got 'localhost'" in capsys.readouterr().err


def test_a_reload_moves_the_outputs_to_the_new_targets_and_a_bad_one_keeps_them() -> None:
    from fwd.service.stages import EngineSink

    old, new = _receiver_socket(), _receiver_socket()
    config = '[osc]\ntarget = "127.0.0.1:{}"\n'
    first = parse_settings(config.format(old.getsockname()[1]), "fwd.toml")
    sink = EngineSink(first)
    running = [first]
    sink.current = lambda: running[0]
    klass = {"performance": 1, "type": "walk", "probabilities": {"walk": 0.9}}
    sink("class", "sim", klass)
    running[0] = parse_settings(config.format(new.getsockname()[1]), "fwd.toml")  # SIGHUP
    sink("class", "sim", klass)
    running[0] = parse_settings('[osc]\ntarget = "no-such-host.invalid:9000"\n', "fwd.toml")
    sink("class", "sim", klass)  # cannot resolve: logged, the running target stays
    assert _count(old) == 1 and _count(new) == 2
    sink.close(); old.close(); new.close()


def _count(sock: socket.socket) -> int:
    """Datagrams that reached ``sock`` (loopback delivers at send: no waiting needed)."""
    count = 0
    while True:
        try:
            sock.recv(65536)
        except BlockingIOError:
            return count
        count += 1


def test_with_two_performers_vmc_follows_one_at_a_time() -> None:
    sock = _receiver_socket()
    receiver = VmcReceiver()
    sender = UdpSender([f"127.0.0.1:{sock.getsockname()[1]}"], "VMC")
    outputs = EngineOutputs(Performers(WorldScale(), "first"), vmc=sender)
    seen = _run([SIM, "sim:?type=jog&path=straight&count=1&seed=8&finger_mm=75"], outputs, lambda: receiver.read(sock))
    skeletons = [(d, b["performance"]) for k, d, b in seen if k == "skeleton"]
    assert len(set(skeletons)) == 2
    m = 0.82 / 75.0
    owners = []
    for frame in receiver.frames:
        hips = frame.world()["Hips"]
        owner = {(d, b["performance"]) for k, d, b in seen if k == "pose" and
                 np.abs(hips - [-b["root"][0] * m, b["root"][2] * m, b["root"][1] * m]).max() < 1e-3}
        assert len(owner) >= 1
        owners.append(owner)
    first, second = skeletons[0], skeletons[1]
    # the first performer to begin is followed to its final pose, then the other one (if
    # still under way): never the two interleaved in one stream
    switch = next((i for i, o in enumerate(owners) if first not in o), len(owners))
    assert switch > 50 and all(second in o for o in owners[switch:])
    first_poses = [b for k, d, b in seen if k == "pose" and (d, b["performance"]) == first]
    assert switch == len(first_poses)
    sock.close(); sender.close()
