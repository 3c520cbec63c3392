"""`bsmc run --realtime --live`: a Foxglove WebSocket client (subprotocol
`foxglove.sdk.v1`, the Foxglove WebSocket protocol with inline schemas, spoken
here with the `websockets` package) subscribes to `/bsmc/control`, receives
its protobuf messages while the run lasts, decodes them with the advertised
schema, and finds the run's CSV values, every step to the last; the server
closes the connection when the run ends. The same run also writes its MCAP
file (`--mcap` with `--live`), and the file holds every step, the ones
served live among them equal to what was served."""

from __future__ import annotations

import asyncio
import base64
import csv
import json
import os
import socket
import struct
import subprocess
from pathlib import Path
from typing import Any, Dict, List, Tuple

import pytest

websockets = pytest.importorskip("websockets")
descriptor_pb2 = pytest.importorskip("google.protobuf.descriptor_pb2")
from google.protobuf import descriptor_pool, message_factory  # noqa: E402

DT = 0.002


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def message_class(channel: Dict[str, Any]) -> Any:
    """The protobuf class of an advertised channel (its schema is a base64
    FileDescriptorSet)."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def watch(url: str, topic: str, subprotocol: str = "foxglove.sdk.v1"
                ) -> Tuple[List[str], List[Tuple[int, Any]], List[int]]:
    """Connects offering only `subprotocol` (retrying while the server
    starts), subscribes to `topic` and collects (timestamp, message) and the
    clock's time broadcasts until the server closes the connection."""
    for _ in range(250):
        try:
            ws = await websockets.connect(url, subprotocols=[subprotocol])  # type: ignore[list-item]
            assert ws.subprotocol == subprotocol, ws.subprotocol
            break
        except OSError:
            await asyncio.sleep(0.02)
    else:
        raise AssertionError(f"no server at {url}")
    topics: List[str] = []
    got: List[Tuple[int, Any]] = []
    times: List[int] = []
    cls = None
    async with ws:
        try:
            async for frame in ws:
                if isinstance(frame, str):
                    op = json.loads(frame)
                    if op["op"] == "advertise":
                        for ch in op["channels"]:
                            topics.append(ch["topic"])
                            if ch["topic"] == topic:
                                cls = message_class(ch)
                                await ws.send(json.dumps({
                                    "op": "subscribe",
                                    "subscriptions": [{"id": 7, "channelId": ch["id"]}],
                                }))
                elif frame[0] == 0x01:  # message data
                    sub, ts = struct.unpack_from("<IQ", frame, 1)
                    assert sub == 7 and cls is not None
                    got.append((ts, cls.FromString(bytes(frame[13:]))))
                elif frame[0] == 0x02:  # time
                    times.append(struct.unpack_from("<Q", frame, 1)[0])
        except websockets.ConnectionClosed:
            pass
    return topics, got, times


# Foxglove's current name of the protocol, and the legacy one that
# Lichtblick and older Foxglove Studio builds offer alone
@pytest.mark.parametrize("subprotocol", ["foxglove.sdk.v1", "foxglove.websocket.v1"])
def test_a_live_run_serves_its_messages_to_a_foxglove_client(tmp_path: Path,
                                                             subprotocol: str) -> None:
    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set")
    port = free_port()
    table = tmp_path / "run.csv"
    log = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [exe, "run", "-s", "paper-sim", "-p", "bsdfc", "--t-end", "2", "--realtime",
         "--live", f"127.0.0.1:{port}", "--log-start", "0", "--csv", str(table),
         "--mcap", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        topics, got, times = asyncio.run(
            asyncio.wait_for(watch(f"ws://127.0.0.1:{port}", "/bsmc/control", subprotocol), 30))
    finally:
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err.decode()
    assert f"ws://127.0.0.1:{port}".encode() in err
    assert sorted(topics) == sorted(["/bsmc/reference", "/bsmc/measurement", "/bsmc/control",
                                     "/bsmc/estimates", "/bsmc/plant"])
    # connected within the run's first second: most of its 1000 steps arrive
    assert len(got) > 400, len(got)
    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1000
    steps = []
    for ts, m in got:
        # --log-start 0: the timestamp is the control instant
        k = round(ts / 1e9 / DT)
        assert ts == round(float(rows[k]["t"]) * 1e9)
        assert m.voltage == float(rows[k]["voltage"]), k
        assert m.w1 == float(rows[k]["e"]), k
        assert m.terms.fwnn == float(rows[k]["term_fwnn"]), k
        steps.append(k)
    # in order and without gaps from the first received to the end of the run
    assert steps == list(range(steps[0], 1000))
    # the clients' clock follows the loop at most 50 times a second (20 ms
    # of log time apart), not at every 2 ms step, and ends at the last step
    assert 1 < len(times) <= 102, len(times)
    assert times == sorted(times)
    assert all(b - a >= 20_000_000 for a, b in zip(times[:-1], times[1:-1])), times[:10]
    assert times[-1] == got[-1][0] == round(float(rows[-1]["t"]) * 1e9)

    # the file written alongside: every step, and the live ones equal
    reader_mod = pytest.importorskip("mcap.reader")
    with open(log, "rb") as f:
        logged = {m.log_time: m.data for _, _, m in
                  reader_mod.make_reader(f).iter_messages(topics=["/bsmc/control"])}
    assert len(logged) == 1000
    for ts, m in got:
        assert type(m).FromString(logged[ts]) == m, ts


def test_live_keep_serves_after_the_run_until_ctrl_c(tmp_path: Path) -> None:
    """`--live-keep`: the run finishes and writes its CSV, the server stays
    up (a client connecting after the run still gets the channels
    advertised), and SIGINT ends the command with status 0."""
    import signal
    import time

    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set")
    port = free_port()
    table = tmp_path / "run.csv"
    proc = subprocess.Popen(
        [exe, "run", "-s", "paper-sim", "-p", "bsdfc", "--t-end", "0.2", "--realtime",
         "--live", f"127.0.0.1:{port}", "--live-keep", "--csv", str(table)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30
        while not table.exists():
            assert proc.poll() is None, proc.communicate()[1].decode()
            assert time.monotonic() < deadline, "the run did not finish"
            time.sleep(0.05)
        time.sleep(0.3)
        assert proc.poll() is None, "the server ended with the run"

        async def advertised() -> List[str]:
            async with websockets.connect(f"ws://127.0.0.1:{port}",
                                          subprotocols=["foxglove.websocket.v1"]) as ws:
                while True:
                    op = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    if op["op"] == "advertise":
                        return [ch["topic"] for ch in op["channels"]]

        topics = asyncio.run(advertised())
        assert "/bsmc/control" in topics
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err.decode()
    assert b"still serving" in err and b"live: stopped" in err
    with open(table, newline="") as f:
        assert len(list(csv.DictReader(f))) == 100


def _ws_frames(sock: socket.socket, buf: bytearray) -> Any:
    """Yields the server's (unmasked) frames as (opcode, payload)."""
    while True:
        while len(buf) >= 2:
            n = buf[1] & 0x7F
            at = 2
            if n == 126:
                if len(buf) < 4:
                    break
                n, at = struct.unpack(">H", buf[2:4])[0], 4
            elif n == 127:
                if len(buf) < 10:
                    break
                n, at = struct.unpack(">Q", buf[2:10])[0], 10
            if len(buf) < at + n:
                break
            frame = (buf[0] & 0x0F, bytes(buf[at:at + n]))
            del buf[:at + n]
            yield frame
        chunk = sock.recv(65536)
        if not chunk:
            return
        buf += chunk


@pytest.mark.parametrize("client", ["silent", "half-handshake", "stalled-subscriber"])
@pytest.mark.parametrize("stop", ["run-ends", "sigint"])
def test_a_client_that_stops_talking_does_not_delay_the_exit(client: str, stop: str) -> None:
    """#32 class 4: a client connects and sends nothing, or half its
    upgrade request, or subscribes to every channel and then reads no more
    (its socket buffers fill, the server's sends to it block). The run
    still ends within a few seconds of its last step, or of one SIGINT. On
    bf61382 a silent client kept a 3 s run alive for minutes and SIGINT did
    nothing; a stalled subscriber delayed the exit by 10 s."""
    import signal
    import time

    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set")
    port = free_port()
    t_end = 2.0 if stop == "run-ends" else 60.0
    proc = subprocess.Popen(
        [exe, "run", "--t-end", str(t_end), "--realtime", "--live", f"127.0.0.1:{port}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        for _ in range(500):
            try:
                sock = socket.create_connection(("127.0.0.1", port), timeout=5)
                break
            except OSError:
                time.sleep(0.01)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                   f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                   "Sec-WebSocket-Version: 13\r\n"
                   "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n").encode()
        if client == "half-handshake":
            sock.sendall(request[: len(request) // 2])
        elif client == "stalled-subscriber":
            sock.sendall(request)
            buf = bytearray()
            while b"\r\n\r\n" not in buf:
                buf += sock.recv(4096)
            head, _, rest = bytes(buf).partition(b"\r\n\r\n")
            assert b" 101 " in head.split(b"\r\n")[0], head
            ids: List[int] = []
            for opcode, payload in _ws_frames(sock, bytearray(rest)):
                if opcode == 1 and json.loads(payload).get("op") == "advertise":
                    ids = [ch["id"] for ch in json.loads(payload)["channels"]]
                    break
            assert len(ids) == 5, ids
            sub = json.dumps({"op": "subscribe", "subscriptions": [
                {"id": i, "channelId": c} for i, c in enumerate(ids)]}).encode()
            mask = os.urandom(4)
            header = bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(sub)) + mask
            sock.sendall(header + bytes(b ^ mask[i % 4] for i, b in enumerate(sub)))
        started = time.monotonic()
        # ... and nothing more from the client
        if stop == "sigint":
            time.sleep(1.0)
            proc.send_signal(signal.SIGINT)
            limit = 1.0 + 3.0
        else:
            limit = t_end + 3.0
        try:
            proc.wait(timeout=limit + 30)
        except subprocess.TimeoutExpired:
            pass
        took = time.monotonic() - started
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = proc.stderr.read().decode() if proc.stderr else ""
    assert proc.returncode == (0 if stop == "run-ends" else 130), err
    assert took < limit, f"exit {took:.1f} s after the client went quiet ({stop})"
    sock.close()
