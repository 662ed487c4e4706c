"""The tuio: driver on real loopback sockets: python-tuio as a foreign live sender, a TCP
TUIO server written here, the driver contract, URIs and the missing-extra error."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator

import pytest
from driver_contract import DriverContract, VirtualClock
from test_tuio_wire import touches, tuio1_frame, tuio2_frame

from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.drivers.tuio import TuioDriver, decoder_params
from fwd.drivers.tuio.transport import frame_tcp_packet
from fwd.drivers.uri import DeviceURI
from fwd.errors import DeviceGone, InvalidParameter, InvalidURI
from fwd.model import Frame


def read_frames(driver: Driver, count: int, timeout: float = 2.0) -> list[Frame]:
    frames: list[Frame] = []
    while len(frames) < count:
        frame = driver.read(timeout)
        if frame is None:
            break
        frames.append(frame)
    return frames


def test_the_udp_transport_waits_in_poll_on_a_socket_that_never_blocks() -> None:
    from fwd.drivers.tuio.transport import UdpTransport

    transport = UdpTransport("127.0.0.1", 0)
    transport.open()
    try:
        assert transport.receive(0.0) is None  # nothing there: at once, not a blocking read
        sock = transport._sock
        assert sock is not None and not sock.getblocking() and sock.gettimeout() == 0.0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for data in (b"one", b"two"):
                sender.sendto(data, transport.address)
        assert transport.receive(None) == b"one" and transport.receive(5.0) == b"two"
        assert transport.receive(0.01) is None
        assert sock.gettimeout() == 0.0  # never switched: no system call per read for it
    finally:
        transport.close()


# -- URIs ---------------------------------------------------------------------------------
def test_the_device_id_names_the_bound_port_once_open() -> None:
    driver = open_driver("tuio:udp://127.0.0.1:0")
    assert driver.device_id == "tuio-udp-127-0-0-1-0"
    with driver:
        port = driver.address[1]
        assert port != 0 and driver.device_id == f"tuio-udp-127-0-0-1-{port}"


def test_default_uri_listens_on_loopback_3333() -> None:
    driver = open_driver("tuio:")
    assert driver.address == ("127.0.0.1", 3333)
    assert driver.transport_kind == "udp"
    assert driver.info.width_mm == 600.0 and driver.info.bus == "udp"


def test_uri_parameters_reach_the_decoder() -> None:
    uri = DeviceURI.parse("tuio:tcp://192.168.1.5:4444?width_mm=800&height_mm=450&flip_y=1&source=REAC&release_timeout=0.3")
    driver = TuioDriver(uri)
    assert driver.address == ("192.168.1.5", 4444) and driver.transport_kind == "tcp"
    assert decoder_params(uri) == {
        "width_mm": 800.0, "height_mm": 450.0, "flip_x": False, "flip_y": True,
        "source_filter": "REAC", "release_timeout": 0.3,
    }
    assert driver.decoder.geometry.flip_y and driver.decoder.source_filter == "REAC"


@pytest.mark.parametrize("text", ["tuio:ws://127.0.0.1:1", "tuio:udp://127.0.0.1:99999", "tuio:/dev/x"])
def test_bad_endpoints_are_rejected(text: str) -> None:
    with pytest.raises(InvalidURI):
        open_driver(text)


def test_bad_parameter_is_rejected() -> None:
    with pytest.raises(InvalidParameter, match="width_mm"):
        open_driver("tuio:?width_mm=-3")


def test_tuio_decodes_without_python_osc() -> None:
    # python-osc is only the tests' reference: the driver and decoder must not need it
    code = (
        "import sys; sys.modules['pythonosc'] = None\n"
        "from fwd.drivers.registry import resolve_driver\n"
        "from fwd.drivers.tuio import TuioDecoder\n"
        "resolve_driver('tuio')\n"
        f"(frame,) = TuioDecoder(100.0, 100.0).feed(0.0, {tuio1_frame(1, {1: (0.25, 0.5)})!r})\n"
        "print([(c.x, c.y) for c in frame.contacts])\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.stdout.strip() == "[(25.0, 50.0)]", result.stderr


# -- python-tuio as a live foreign sender --------------------------------------------------
def test_python_tuio_server_cursors_arrive_with_down_move_up() -> None:
    from pythontuio import Cursor, TuioServer

    with open_driver("tuio:udp://127.0.0.1:0?width_mm=1000&height_mm=1000") as driver:
        server = TuioServer(*driver.address)
        first, second = Cursor(7), Cursor(8)
        first.position = (0.2, 0.5)
        server.cursors.append(first)
        server.send_bundle()  # frame 1: first down
        for step in range(1, 6):  # frames 2-6: first moves right
            first.position = (0.2 + 0.02 * step, 0.5)
            server.send_bundle()
        second.position = (0.6, 0.4)
        server.cursors.append(second)
        server.send_bundle()  # frame 7: second down, double stance
        server.cursors.remove(first)
        server.send_bundle()  # frame 8: first up
        second.position = (0.62, 0.4)
        server.send_bundle()  # frame 9
        server.cursors.remove(second)
        server.send_bundle()  # frame 10: second up
        frames = read_frames(driver, 10)
    samples, order = touches(frames)
    assert order == ["down0", "down1", "up0", "up1"]
    device = "tuio-default"
    assert [round(x) for _, x, _ in samples[device, 0]] == [200, 220, 240, 260, 280, 300, 300]
    assert [round(x) for _, x, _ in samples[device, 1]] == [600, 600, 620]
    assert {round(y) for _, _, y in samples[device, 1]} == {400}
    times = [f.t for f in frames]
    assert times == sorted(times)
    assert driver.stats.reports == 10 and driver.stats.frames == 10
    assert driver.decoder.counters["ignored_profiles"] == 10  # python-tuio's empty 2Dobj alive
    assert not driver.stats.parse_errors


# -- TCP ----------------------------------------------------------------------------------
@pytest.fixture
def tcp_server() -> Iterator[socket.socket]:
    with socket.create_server(("127.0.0.1", 0)) as server:
        yield server


def test_tcp_length_prefixed_frames_decode(tcp_server: socket.socket) -> None:
    port = tcp_server.getsockname()[1]
    packets = [tuio2_frame(i, {3: (0.1 * i, 0.5)}, source="tcp_tracker") for i in range(1, 5)]
    packets.append(tuio2_frame(5, {}, source="tcp_tracker"))
    wire = b"".join(frame_tcp_packet(p) for p in packets)
    with open_driver(f"tuio:tcp://127.0.0.1:{port}?width_mm=100&height_mm=100") as driver:
        connection, _ = tcp_server.accept()
        with connection:
            for start in range(0, len(wire), 37):  # split across packet boundaries
                connection.sendall(wire[start : start + 37])
            frames = read_frames(driver, 5)
            assert [f.device for f in frames] == ["tuio2-tcp_tracker"] * 5
            assert [[round(c.x) for c in f.contacts] for f in frames] == [[10], [20], [30], [40], []]
        with pytest.raises(DeviceGone, match="closed"):
            driver.read(2.0)


def test_tcp_desynchronised_stream_is_counted_and_the_connection_lost(tcp_server: socket.socket) -> None:
    port = tcp_server.getsockname()[1]
    with open_driver(f"tuio:tcp://127.0.0.1:{port}") as driver:
        first, _ = tcp_server.accept()
        with first:
            first.sendall(b"\x7f\xff\xff\xff garbage")
            with pytest.raises(DeviceGone, match="out of sync"):
                for _ in range(200):  # bounded: the bad prefix arrives, is counted, the connection is lost
                    assert driver.read(0.1) is None
        assert driver.stats.parse_errors["tcp_framing"] == 1
        tcp_server.setblocking(False)
        with pytest.raises(BlockingIOError):
            tcp_server.accept()  # reconnecting is the service's (with backoff), not the driver's


# -- the driver contract, on packets that arrive on the contract's clock -----------------------
class ScriptedTransport:
    """A TUIO transport whose packets arrive at set times of a :class:`VirtualClock`: a receive
    waits (moves the clock) until the next one is due, or for its whole timeout if that comes
    first, as a socket would; nothing here depends on the machine's scheduling."""

    def __init__(self, clock: VirtualClock, packets: list[tuple[float, bytes]]) -> None:
        self.clock = clock
        self._packets = sorted(packets, key=lambda item: item[0])
        self.opened = self.closed = 0
        self.kernel_drops = 0

    @property
    def address(self) -> tuple[str, int]:
        return "127.0.0.1", 3333

    def open(self) -> None:
        self.opened += 1

    def close(self) -> None:
        self.closed += 1

    def receive(self, timeout: float | None) -> bytes | None:
        if not self._packets:
            self.clock.sleep(timeout or 0.0)  # a silent sender: the whole timeout passes
            return None
        due = self._packets[0][0]
        if timeout is not None and due > self.clock() + timeout:
            self.clock.sleep(timeout)
            return None
        self.clock.sleep(due - self.clock())
        return self._packets.pop(0)[1]


def contract_walk() -> list[tuple[float, bytes]]:
    """One cursor down at 0 s, then after half a second of silence a walk at 60 Hz with a second
    finger down for four frames (the silence lets a read time out)."""
    packets = [(0.0, tuio1_frame(0, {1: (0.3, 0.5)}, source="contract"))]
    for i in range(1, 12):
        cursors = {1: (0.3 + 0.01 * i, 0.5)}
        if 4 <= i < 8:
            cursors[2] = (0.35, 0.55)
        packets.append((0.5 + i / 60, tuio1_frame(i, cursors, source="contract")))
    return packets


class TestTuioDriverContract(DriverContract):
    min_frames = 5
    virtual_time = True

    def make_driver(self) -> Driver:
        uri = DeviceURI.parse("tuio:udp://127.0.0.1:3333?width_mm=300&height_mm=200")
        return TuioDriver(uri, clock=self.clock, transport=ScriptedTransport(self.clock, contract_walk()))


class _SluggishTransport(ScriptedTransport):
    """Waits for its sender as long as it likes to, whatever the read's timeout."""

    def receive(self, timeout: float | None) -> bytes | None:
        return super().receive(max(timeout or 0.0, 1.0))


def test_a_tuio_driver_that_waits_past_its_timeout_fails_the_contract() -> None:
    class Contract(TestTuioDriverContract):
        def make_driver(self) -> Driver:
            uri = DeviceURI.parse("tuio:udp://127.0.0.1:3333")
            return TuioDriver(uri, clock=self.clock, transport=_SluggishTransport(self.clock, contract_walk()))

    honest, sluggish = TestTuioDriverContract(), Contract()
    for contract in (honest, sluggish):
        contract.clock = VirtualClock()
    honest.test_reads_wait_no_longer_than_their_timeout()
    with pytest.raises(AssertionError):
        sluggish.test_reads_wait_no_longer_than_their_timeout()


def test_the_scripted_contract_walk_decodes_to_its_touches() -> None:
    clock = VirtualClock()
    driver = TuioDriver(DeviceURI.parse("tuio:?width_mm=300&height_mm=200"), clock=clock,
                        transport=ScriptedTransport(clock, contract_walk()))
    with driver:
        frames = read_frames(driver, 20, timeout=2.0)
    # the sender then falls silent: its finger is released once its release_timeout (1 s) has
    # passed on the driver's clock, seen within a quarter of it (how often a read wakes up)
    assert [len(f.contacts) for f in frames] == [1] * 4 + [2] * 4 + [1] * 4 + [0]
    assert frames[0].t == 0.0 and frames[1].t == pytest.approx(0.5 + 1 / 60)
    assert frames[-2].contacts[0].x == pytest.approx(0.41 * 300)
    assert 1.0 <= frames[-1].t - frames[-2].t <= 1.25


# -- recording and replay of raw datagrams ---------------------------------------------------
def test_recorded_datagrams_replay_through_the_same_decoder(tmp_path, corpus) -> None:  # type: ignore[no-untyped-def]
    from fwd.record import RecordingHeader, RecordingWriter

    datagrams = [p.read_bytes() for p in sorted((corpus / "tuio/packets/tuio11_cpp_ref_2cursor_walk").glob("*.bin"))]
    path = tmp_path / "walk.fwdrec"
    with open_driver("tuio:udp://127.0.0.1:0?width_mm=500&height_mm=300&flip_x=1") as driver:
        header = RecordingHeader("tuio", driver.info, decoder=driver.decoder_settings)
        with RecordingWriter(path, header) as writer, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            driver.raw_sink = writer.write_raw
            for data in datagrams:
                sender.sendto(data, driver.address)
            live = read_frames(driver, 49)
            for _ in range(40):  # the trailing empty bundles make no frame; let them arrive
                if driver.stats.reports == len(datagrams):
                    break
                assert driver.read(0.05) is None
    assert driver.stats.reports == len(datagrams)
    with open_driver(f"replay:{path}") as replay:
        replayed = read_frames(replay, 100, timeout=0.5)
    assert len(live) == 49
    strip = [(f.device, [(c.id, round(c.x, 6), round(c.y, 6)) for c in f.contacts]) for f in live]
    assert [(f.device, [(c.id, round(c.x, 6), round(c.y, 6)) for c in f.contacts]) for f in replayed] == strip
    assert [f.t for f in replayed] == pytest.approx([f.t for f in live], abs=1e-6)
    assert live[0].contacts[0].x == pytest.approx(500 * (1 - 0.5))  # flip_x survived the round trip


def test_driver_releases_contacts_of_a_sender_that_fell_silent() -> None:
    with open_driver("tuio:udp://127.0.0.1:0?release_timeout=0.2") as driver, socket.socket(
        socket.AF_INET, socket.SOCK_DGRAM
    ) as sender:
        sender.sendto(tuio1_frame(1, {1: (0.5, 0.5)}, source="gone"), driver.address)
        down = driver.read(2.0)
        released = driver.read(2.0)  # nothing more is sent: the lift must come from the timeout
    assert down is not None and len(down.contacts) == 1
    assert released is not None and released.contacts == () and released.device == "tuio-gone"
    assert released.t - down.t >= 0.2
    assert driver.decoder.counters["timeout_releases"] == 1


def test_a_configured_driver_keeps_the_device_ids_of_a_bounded_number_of_sources() -> None:
    """A sender that names a new source in every datagram makes nothing grow without end."""
    import socket

    from fwd.service.config import DeviceSettings
    from fwd.service.devices import MAX_KEPT_SOURCES, ConfiguredDriver

    driver = ConfiguredDriver(TuioDriver(DeviceURI.parse("tuio:udp://127.0.0.1:0")), DeviceSettings(uri="tuio:udp://127.0.0.1:0"))
    driver.open()
    host, port = driver.inner.address
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    devices = set()
    try:
        for n in range(MAX_KEPT_SOURCES + 40):
            source = f"src{n}@10.0.0.{n % 250}"
            for datagram in (tuio1_frame(1, {1: (0.5, 0.5)}, source=source), tuio1_frame(2, {}, source=source)):
                out.sendto(datagram, (host, port))  # a touch, then its lift: the source may be forgotten
                frame = driver.read(1.0)
                assert frame is not None
                devices.add(frame.device)
    finally:
        driver.close()
        out.close()
    assert len(driver._devices) == MAX_KEPT_SOURCES
    assert len(devices) == MAX_KEPT_SOURCES + 40  # every source still its own device


def test_a_configured_driver_has_its_first_source_named_by_the_tuio_driver() -> None:
    """The first source's frames come under the configured id from the decoder itself (no copy
    of each frame), and its release too; the decoder's own ids of its sources stay as they were."""
    from fwd.service.config import DeviceSettings
    from fwd.service.devices import ConfiguredDriver

    clock = VirtualClock()
    packets = [(0.0, tuio1_frame(1, {1: (0.3, 0.5)}, source="a")), (0.01, tuio1_frame(1, {4: (0.6, 0.5)}, source="b")),
               (0.02, tuio1_frame(2, {1: (0.31, 0.5)}, source="a")), (0.03, tuio1_frame(2, {}, source="b"))]
    inner = TuioDriver(DeviceURI.parse("tuio:?release_timeout=0.5"), clock=clock, transport=ScriptedTransport(clock, packets))
    driver = ConfiguredDriver(inner, DeviceSettings(uri="tuio:", name="table"))
    with driver:
        frames = read_frames(driver, 5, timeout=1.0)
    assert [(f.device, len(f.contacts)) for f in frames] == [("table", 1), ("tuio-b", 1), ("table", 1), ("tuio-b", 0),
                                                             ("table", 0)]
    assert inner.decoder.devices == ["tuio-a", "tuio-b"]
    assert inner.decoder.feed(2.0, tuio1_frame(3, {1: (0.3, 0.5)}, source="a"))[0].device == "table"
    assert not inner.rename("tuio-nobody", "x")


def test_a_configured_driver_hands_raw_records_to_a_sink_set_while_open_and_past_a_failed_recording(
    tmp_path,  # type: ignore[no-untyped-def]
) -> None:
    from fwd.record import RecordingWriter
    from fwd.service.config import DeviceSettings
    from fwd.service.devices import ConfiguredDriver

    class DiskFull(RecordingWriter):
        def write_raw(self, t: float, kind: str, data: bytes) -> None:
            if self.records >= 5:  # the header and four datagrams fit
                raise OSError(28, "No space left on device")
            super().write_raw(t, kind, data)

    clock = VirtualClock()
    packets = [(i / 60, tuio1_frame(i, {1: (0.3 + 0.01 * i, 0.5)}, source="a")) for i in range(8)]
    inner = TuioDriver(DeviceURI.parse("tuio:"), clock=clock, transport=ScriptedTransport(clock, packets))
    driver = ConfiguredDriver(inner, DeviceSettings(uri="tuio:"), tmp_path, writer=DiskFull)
    seen: list[bytes] = []
    with driver:
        assert driver.recording is not None and len(read_frames(driver, 2)) == 2
        driver.raw_sink = lambda t, kind, data: seen.append(data)
        assert len(read_frames(driver, 6)) == 6
    assert seen == [data for _, data in packets[2:]]  # each one, before and after the recording stopped
    assert driver.recording is None and driver.stats.last_error.startswith("recording stopped")
