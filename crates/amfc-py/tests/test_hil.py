"""amfc.hil: the wire format (docs/hil.md), PlantClient, and the two Python clients of the docs
(docs/hil.md's bare-socket client and examples/hil_python_controller.py) against `amfc
plant-server` in lockstep, equal to amfc.simulate bit for bit. Every datagram goes to 127.0.0.1
with ports the OS picks, and every wait is bounded."""

import doctest
import math
import os
import re
import socket
import struct
import subprocess
import sys
import threading

import pytest
from conftest import ROOT, find_amfc_bin

import amfc
import amfc.hil

DOC = ROOT / "docs" / "hil.md"


def start_server(*args: str) -> "tuple[subprocess.Popen, str]":
    """`amfc plant-server ... --bind 127.0.0.1:0`, and the address it printed first."""
    server = subprocess.Popen(
        [str(find_amfc_bin()), "plant-server", *args, "--bind", "127.0.0.1:0"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    first = server.stdout.readline()
    if not first.startswith("listening on 127.0.0.1:"):
        server.kill()
        pytest.fail(f"the plant server did not start: {first!r} {server.stderr.read()}")
    return server, first.split()[-1]


def finish(server: subprocess.Popen) -> str:
    out, err = server.communicate(timeout=60)
    assert server.returncode == 0, out + err
    return out


def test_the_modules_examples_run():
    # amfc.hil is not in amfc.__all__, so test_docs.py does not run its examples: they run here.
    failures, tries = doctest.testmod(amfc.hil, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert failures == 0
    assert tries >= 15


def test_a_command_is_the_documented_bytes():
    data = amfc.hil.pack_command(7, 3.5e-4, 5.25)
    assert data.hex() == "414d4643010002000700000000000000c7bab88d06f0363f0000000000001540"
    # The documentation's hex, spaces removed.
    doc = DOC.read_text()
    shown = re.search(r"in hex,\n`([0-9a-f ]+)`", doc).group(1).replace(" ", "")
    assert shown == data.hex()
    # Written out with struct, field by field, as the table says.
    assert data == b"AMFC" + struct.pack("<H", 1) + struct.pack("<H", 2) + struct.pack("<Q", 7) + struct.pack(
        "<d", 3.5e-4
    ) + struct.pack("<d", 5.25)
    assert amfc.hil.pack_command(7, 3.5e-4, 5.25, raw=True) == struct.pack("<d", 5.25)
    assert amfc.hil.pack_hello() == b"AMFC\x01\x00\x03\x00" + bytes(16)
    assert amfc.hil.pack_hello(raw=True) == b""


def test_measurements_round_trip_and_malformed_ones_say_why():
    for raw in (False, True):
        data = amfc.hil.pack_measurement(9, 4.5e-4, 0.015, 0.0123, math.nan, 2.5e6, True, raw=raw)
        assert len(data) == (40 if raw else 64)
        m = amfc.hil.unpack_measurement(data, raw=raw, seq=9)
        assert (m.seq, m.r_m_per_s, m.v_meas_m_per_s, m.p_l_pa, m.watchdog) == (9, 0.015, 0.0123, 2.5e6, True)
        assert math.isnan(m.a_meas_m_per_s2)
        assert m.t_s == (None if raw else 4.5e-4)
    good = amfc.hil.pack_measurement(1, 0.0, 0.0, 0.0, 0.0, 0.0, False)
    cases = {
        "size": [good[:63], good + b"\x00", b""],
        "magic": [b"XMFC" + good[4:]],
        "version": [good[:4] + b"\x02\x00" + good[6:]],
        "kind": [good[:6] + b"\x02\x00" + good[8:], amfc.hil.pack_command(1, 0.0, 1.0)],
        "non_finite": [good[:32] + struct.pack("<d", math.inf) + good[40:]],
    }
    for reason, datagrams in cases.items():
        for d in datagrams:
            with pytest.raises(amfc.hil.MalformedDatagram) as e:
                amfc.hil.unpack_measurement(d)
            assert e.value.reason == reason, (reason, d)
    with pytest.raises(ValueError, match="i_ma must be finite"):
        amfc.hil.pack_command(0, 0.0, math.nan)


class FakePlant:
    """A plant on the loopback that answers a hello with what it is told to send."""

    def __init__(self):
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(("127.0.0.1", 0))
        self.socket.settimeout(5.0)
        host, port = self.socket.getsockname()
        self.address = f"{host}:{port}"

    def receive(self) -> "tuple[bytes, tuple]":
        return self.socket.recvfrom(2048)


def test_plant_client_ignores_and_counts_what_is_not_the_next_measurement():
    plant = FakePlant()
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with amfc.hil.PlantClient(plant.address, timeout_s=5.0) as client:
        answered = {}

        def run():
            answered["m0"] = client.hello()
            answered["m2"] = client.step(4.0)

        t = threading.Thread(target=run)
        t.start()
        hello, sender = plant.receive()
        assert hello == amfc.hil.pack_hello()
        measurement = lambda k: amfc.hil.pack_measurement(k, k * 5e-5, 0.015, 1e-3 * k, 0.0, 1e6, False)  # noqa: E731
        plant.socket.sendto(measurement(0), sender)
        command, _ = plant.receive()
        assert command == amfc.hil.pack_command(0, 0.0, 4.0)
        # Garbage, a stranger, the old one again, then measurement 2 (1 lost).
        plant.socket.sendto(b"garbage", sender)
        stranger.sendto(measurement(1), sender)
        plant.socket.sendto(measurement(0), sender)
        plant.socket.sendto(measurement(2), sender)
        t.join(10)
        assert answered["m0"].seq == 0 and answered["m2"].seq == 2
        assert answered["m2"].v_meas_m_per_s == 2e-3
        assert client.counts == {
            "duplicate": 1,
            "out_of_order": 0,
            "foreign": 1,
            "malformed": 1,
            "lost": 1,
            "resent": client.counts["resent"],
        }
    stranger.close()
    # Nobody answers: a TimeoutError naming the plant, after retransmissions.
    with amfc.hil.PlantClient(plant.address, timeout_s=0.1, retry_s=0.02) as client:
        with pytest.raises(TimeoutError, match=f"no measurement from the plant at {plant.address} within 0.1 s"):
            client.hello()
        assert client.counts["resent"] >= 2
        with pytest.raises(ValueError, match="call hello"):
            client.step(1.0)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="timeout_s must be finite and > 0"):
            amfc.hil.PlantClient(plant.address, timeout_s=bad)
    with pytest.raises(ValueError, match="expected IP:PORT"):
        amfc.hil.PlantClient("localhost")
    plant.socket.close()


def python_blocks(text: str) -> "list[str]":
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_the_documented_bare_socket_client_runs_the_simulated_loop(tmp_path):
    client = next(b for b in python_blocks(DOC.read_text()) if "import socket" in b)
    path = tmp_path / "client.py"
    path.write_text(client)
    server, address = start_server("scenarios/fig4a.toml", "--duration-s", "0.05", "--timeout-ms", "5000")
    try:
        done = subprocess.run(
            [sys.executable, str(path), address, "1000"], capture_output=True, text=True, timeout=120
        )
    except BaseException:
        server.kill()
        raise
    assert done.returncode == 0, done.stderr
    report = finish(server)
    assert "watchdog (10 periods): never tripped" in report
    v = float(re.search(r"v = (\S+) m/s", done.stdout).group(1))
    s = amfc.Scenario.from_toml(ROOT / "scenarios" / "fig4a.toml").with_overrides({"simulation.duration_s": 0.05})
    run = amfc.simulate(s, controller=lambda t, r, v, a: 3e5 * (r - v))
    assert v == run.v_m_per_s[-1]
    assert "t = 0.05 s" in done.stdout


def test_the_example_pi_over_udp_equals_simulate():
    env = dict(os.environ, AMFC_BIN=str(find_amfc_bin()))
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "hil_python_controller.py")],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1] == "equal, bit for bit"
    udp, simulated = (float(re.search(r": +(\S+) m/s", line).group(1)) for line in lines[:2])
    assert udp == simulated
    assert abs(udp - 0.015) < 1e-4
