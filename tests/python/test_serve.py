"""`gesture-cli serve` as a client sees it: the real server on a free loopback port, driven over
real sockets (http.client from the standard library), against `gesture-cli generate`'s files."""

from __future__ import annotations

import base64
import http.client
import json
import os
import re
import signal
import socket
import struct
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from harness import cli_path, run_cli, speech_files

TRINITY = next(p for p in speech_files() if p.name == "audio3_20sec.wav")


@dataclass
class Server:
    """A running server: its process and where it listens."""

    proc: subprocess.Popen[str]
    host: str
    port: int
    log: list[str]

    def request(
        self,
        method: str,
        path: str,
        body: bytes | None = None,
        headers: dict[str, str] | None = None,
    ) -> tuple[int, dict[str, str], bytes]:
        conn = http.client.HTTPConnection(self.host, self.port, timeout=300)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            r = conn.getresponse()
            return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
        finally:
            conn.close()

    def error(self, method: str, path: str, body: bytes | None = None, **kw: object) -> tuple[int, str]:
        status, headers, data = self.request(method, path, body, **kw)  # type: ignore[arg-type]
        assert headers["content-type"] == "application/json", headers
        return status, json.loads(data)["error"]


@contextmanager
def serving(*args: str) -> Iterator[Server]:
    """Starts `gesture-cli serve --port 0 ARGS`, waits for its address, stops it at the end
    (SIGTERM) and checks that it exited 0."""
    proc = subprocess.Popen(
        [str(cli_path()), "serve", "--port", "0", *args],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stderr is not None
    first = proc.stderr.readline()
    m = re.search(r"listening on http://([\d.]+):(\d+)", first)
    assert m, f"no address in {first!r}"
    log: list[str] = []
    reader = threading.Thread(target=lambda: log.extend(proc.stderr), daemon=True)  # type: ignore[arg-type]
    reader.start()
    server = Server(proc, m.group(1), int(m.group(2)), log)
    try:
        yield server
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
        reader.join(timeout=10)


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with serving() as s:
        yield s


def test_health_and_model(server: Server) -> None:
    status, _, body = server.request("GET", "/v1/health")
    assert (status, json.loads(body)) == (200, {"status": "ok"})
    status, _, body = server.request("GET", "/v1/model")
    model = json.loads(body)
    assert status == 200
    bundle = json.loads((Path(__file__).parents[2] / "models/default/bundle.json").read_text())
    assert model["name"] == bundle["name"] and model["system"] == bundle["system"]
    assert model["fps"] == 20 and model["sample_rate"] == bundle["features"]["sample_rate"]
    assert [j["name"] for j in model["joints"]] == [j["name"] for j in bundle["motion"]["joints"]]
    assert [j["parent"] for j in model["joints"]] == [j["parent"] for j in bundle["motion"]["joints"]]
    # Context C = 30 frames at 20 fps, plus what a frame's prosody waits for past it (the pitch
    # path's 0.25 s margin, 45 steps of 1/180 s, half a 40 ms pitch window and one step), plus
    # half the Savitzky-Golay window of 9 frames.
    assert model["lookahead_s"] == pytest.approx(1.5 + 46 / 180 + 0.02 + 4 / 20, abs=1e-5)


@pytest.mark.parametrize("audio", speech_files(), ids=lambda p: p.name)
def test_generate_returns_the_files_the_cli_writes(server: Server, audio: Path, tmp_path: Path) -> None:
    body = audio.read_bytes()
    for fmt in ("bvh", "npy", "glb", "vrma"):
        status, headers, data = server.request("POST", f"/v1/generate?format={fmt}", body)
        assert status == 200, data[:300]
        if fmt in ("glb", "vrma"):
            assert headers["content-type"] == "model/gltf-binary" and data[:4] == b"glTF"
        out = tmp_path / f"cli.{fmt}"
        run_cli("generate", audio, "-o", out)
        assert data == out.read_bytes(), f"{audio.name} {fmt}"
    # Options as the CLI's flags.
    query = "/v1/generate?format=csv&smooth=euro&hip_center=false"
    status, headers, data = server.request("POST", query, body)
    assert status == 200 and headers["content-type"].startswith("text/csv")
    out = tmp_path / "cli.csv"
    run_cli("generate", audio, "-o", out, "--smooth", "euro", "--no-hip-center")
    assert data == out.read_bytes()


def test_bad_requests_get_clear_errors_and_the_server_goes_on(server: Server) -> None:
    status, message = server.error("POST", "/v1/generate", b"RIFF not really a wav")
    assert status == 400 and message.startswith("the request body:"), message
    assert "gesture-request" not in message, "the temporary file is not named"
    status, message = server.error("POST", "/v1/generate", b"")
    assert status == 400 and "empty" in message
    status, message = server.error("POST", "/v1/generate?format=fbx", b"x")
    assert status == 400 and "format" in message
    status, message = server.error("POST", "/v1/generate?smooth=wobble", b"x")
    assert status == 400 and message.startswith("smooth:")
    status, message = server.error("POST", "/v1/generate?hip_center=maybe", b"x")
    assert status == 400 and "hip_center" in message
    status, message = server.error("POST", "/v1/generate?colour=blue", b"x")
    assert status == 400 and "colour" in message
    status, message = server.error("GET", "/v1/nothing")
    assert status == 404
    status, message = server.error("GET", "/v1/generate")
    assert status == 405 and "method" in message
    # Still serving.
    assert server.request("GET", "/v1/health")[0] == 200


def raw_post(server: Server, head: str, body: bytes) -> tuple[int, dict[str, str]]:
    """POSTs over a bare socket, sending on a thread of its own: a server that answers before
    reading the whole body (and closes) fails the send, not the answer."""
    sock = socket.create_connection((server.host, server.port), timeout=30)

    def send() -> None:
        try:
            sock.sendall(f"POST /v1/generate HTTP/1.1\r\nHost: test\r\n{head}\r\n".encode() + body)
        except OSError:
            pass

    sender = threading.Thread(target=send)
    sender.start()
    reply = b""
    while b"\r\n\r\n" not in reply or not reply.rstrip().endswith(b"}"):
        chunk = sock.recv(65536)
        if not chunk:
            break
        reply += chunk
    sender.join(timeout=30)
    sock.close()
    status = int(reply.split(b" ", 2)[1])
    return status, json.loads(reply.split(b"\r\n\r\n", 1)[1])


def test_body_limit_refuses_large_and_declared_huge_bodies() -> None:
    with serving("--max-body-mb", "1") as s:
        big = b"\0" * (2 << 20)
        status, error = raw_post(s, f"Content-Length: {len(big)}\r\n", big)
        assert status == 413 and "1 MiB" in error["error"], error
        # Chunked, with no length declared: refused once the limit is passed.
        chunks = b"".join(b"%x\r\n" % 65536 + big[:65536] + b"\r\n" for _ in range(32))
        status, error = raw_post(s, "Transfer-Encoding: chunked\r\n", chunks + b"0\r\n\r\n")
        assert status == 413, error
        # A client that declares 2 GB and sends a little: refused at once, not read.
        start = time.monotonic()
        status, error = raw_post(s, f"Content-Length: {2 << 30}\r\n", b"RIFF" + b"\0" * 1000)
        assert status == 413 and time.monotonic() - start < 5, error
        assert s.request("GET", "/v1/health")[0] == 200


def test_token_is_required_and_no_work_is_done_without_it() -> None:
    with serving("--token", "s3cret") as s:
        # A small body: the server answers without reading a large one, and the client's send
        # of the rest would fail.
        body = TRINITY.read_bytes()[:4096]
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": "s3cret"}):
            start = time.monotonic()
            status, message = s.error("POST", "/v1/generate", body, headers=headers)
            assert status == 401 and "token" in message, (headers, message)
            assert time.monotonic() - start < 5
        assert s.error("GET", "/v1/health")[0] == 401
        ok = {"Authorization": "Bearer s3cret"}
        assert s.request("GET", "/v1/health", headers=ok)[0] == 200
        # Browsers cannot send the header on a WebSocket: the query may carry the token.
        assert s.request("GET", "/v1/health?access_token=s3cret")[0] == 200
        assert s.request("GET", "/v1/health?access_token=wrong")[0] == 401
        assert s.request("GET", "/v1/health?access_token=s3cre%74")[0] == 200, "percent-decoded"
        # The client page holds no data and is served without it.
        status, headers, page = s.request("GET", "/")
        assert status == 200 and headers["content-type"].startswith("text/html")
        assert b"<script" in page and b"http://" not in page and b"https://" not in page
        status, _, data = s.request("POST", "/v1/generate?format=npy", TRINITY.read_bytes(), headers=ok)
        assert status == 200 and data.startswith(b"\x93NUMPY")
        generated = [line for line in s.log if '"/v1/generate"' in line]
        assert sum('"status":401' in line for line in generated) == 3


def test_a_full_server_answers_429_at_once_and_serves_the_rest() -> None:
    with serving("--workers", "1") as s:
        body = TRINITY.read_bytes()
        results: list[tuple[int, bytes]] = []
        lock = threading.Lock()

        def post() -> None:
            status, _, data = s.request("POST", "/v1/generate?format=npy", body)
            with lock:
                results.append((status, data))

        threads = [threading.Thread(target=post) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=600)
        statuses = sorted(st for st, _ in results)
        assert len(statuses) == 4 and set(statuses) <= {200, 429}, statuses
        assert statuses[0] == 200 and statuses[-1] == 429, statuses
        busy = next(d for st, d in results if st == 429)
        assert "busy" in json.loads(busy)["error"]
        done = [d for st, d in results if st == 200]
        assert all(d == done[0] for d in done), "every answer is the same file"


def test_cors_origin_is_allowed_only_when_set(server: Server) -> None:
    origin = {"Origin": "http://example.test"}
    _, headers, _ = server.request("GET", "/v1/health", headers=origin)
    assert "access-control-allow-origin" not in headers
    with serving("--cors", "http://example.test") as s:
        _, headers, _ = s.request("GET", "/v1/health", headers=origin)
        assert headers["access-control-allow-origin"] == "http://example.test"
        preflight = {
            **origin,
            "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Headers": "authorization",
        }
        status, headers, _ = s.request("OPTIONS", "/v1/generate", headers=preflight)
        assert status == 200 and "POST" in headers["access-control-allow-methods"]


def test_sigterm_lets_the_request_in_flight_finish(tmp_path: Path) -> None:
    with serving() as s:
        answer: list[tuple[int, bytes]] = []

        def post() -> None:
            status, _, data = s.request("POST", "/v1/generate?format=npy", TRINITY.read_bytes())
            answer.append((status, data))

        t = threading.Thread(target=post)
        t.start()
        # Wait until the generation is under way, then ask the server to stop.
        time.sleep(0.3)
        s.proc.send_signal(signal.SIGTERM)
        t.join(timeout=300)
        assert s.proc.wait(timeout=60) == 0
        assert answer and answer[0][0] == 200
        out = tmp_path / "cli.npy"
        run_cli("generate", TRINITY, "-o", out)
        np.testing.assert_array_equal(
            np.load(__import__("io").BytesIO(answer[0][1])), np.load(out)
        )


def test_a_port_in_use_is_a_usage_error() -> None:
    with serving() as s:
        proc = subprocess.run(
            [str(cli_path()), "serve", "--port", str(s.port)],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2 and f"cannot listen on 127.0.0.1:{s.port}" in proc.stderr


def test_slow_bodies_time_out_and_stuck_clients_do_not_hold_up_a_stop() -> None:
    with serving("--idle-timeout", "1", "--shutdown-grace", "2") as s:
        # A body that never arrives: 408 after the idle timeout.
        slow = http.client.HTTPConnection(s.host, s.port, timeout=30)
        slow.putrequest("POST", "/v1/generate")
        slow.putheader("Content-Length", "100000")
        slow.endheaders()
        slow.send(b"RIFF")
        r = slow.getresponse()
        assert r.status == 408 and "did not arrive" in json.loads(r.read())["error"]
        slow.close()
        # A client that holds a request open: SIGTERM still stops the server, within the grace.
        stuck = http.client.HTTPConnection(s.host, s.port, timeout=30)
        stuck.putrequest("POST", "/v1/generate")
        stuck.putheader("Content-Length", "100000")
        stuck.endheaders()
        stuck.send(b"RIFF")
        time.sleep(0.2)
        start = time.monotonic()
        s.proc.send_signal(signal.SIGTERM)
        assert s.proc.wait(timeout=30) == 0
        assert time.monotonic() - start < 10
        stuck.close()


def test_bad_settings_are_usage_errors() -> None:
    for args in (["--workers", "0"], ["--idle-timeout", "-1"], ["--cors", "bad\norigin"]):
        proc = subprocess.run(
            [str(cli_path()), "serve", "--port", "0", *args],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2 and proc.stderr.startswith("error:"), (args, proc.stderr)


def pcm_pieces(audio: Path, ms: int) -> tuple[int, int, list[bytes]]:
    """The file's interleaved s16le samples in pieces of `ms` milliseconds."""
    import soundfile

    data, rate = soundfile.read(str(audio), dtype="int16", always_2d=True)
    step = rate * ms // 1000
    raw = [data[i : i + step].tobytes() for i in range(0, len(data), step)]
    return rate, data.shape[1], raw


def stream_file(server: Server, audio: Path, ms: int) -> tuple[dict, list[dict], dict]:
    """Streams `audio` as s16le in `ms` pieces; gives the start message, the frames messages
    and the end message."""
    from websockets.sync.client import connect

    rate, channels, pieces = pcm_pieces(audio, ms)
    url = f"ws://{server.host}:{server.port}/v1/stream?sample_rate={rate}&encoding=s16le&channels={channels}"
    frames: list[dict] = []
    with connect(url, max_size=None) as ws:
        start = json.loads(ws.recv(timeout=60))
        for piece in pieces:
            ws.send(piece)
        ws.send(json.dumps({"type": "end"}))
        while True:
            message = json.loads(ws.recv(timeout=120))
            if message["type"] == "frames":
                frames.append(message)
            else:
                assert message["type"] == "end", message
                return start, frames, message


def test_a_websocket_stream_gives_the_frames_of_generate_stream(server: Server, tmp_path: Path) -> None:
    start, frames, end = stream_file(server, TRINITY, 100)
    assert start["type"] == "start" and start["fps"] == 20
    assert start["lookahead_s"] == pytest.approx(1.5 + 46 / 180 + 0.02 + 4 / 20, abs=1e-5)
    bundle = json.loads((Path(__file__).parents[2] / "models/default/bundle.json").read_text())
    assert start["joints"] == [j["name"] for j in bundle["motion"]["joints"]]
    # Every frame, in order, with no gap.
    k = 0
    for f in frames:
        assert f["start"] == k
        k += len(f["positions"])
    assert end["frames"] == k
    got = np.array([p for f in frames for p in f["positions"]])
    out = tmp_path / "stream.npy"
    run_cli("generate", TRINITY, "-o", out, "--stream", "100")
    want = np.load(out)
    assert got.shape == want.shape, (got.shape, want.shape)
    worst = np.abs(got - want).max()
    print(f"{TRINITY.name}: {k} frames streamed in {len(frames)} messages, max |diff| {worst:.2e} cm")
    assert worst <= 1e-3
    # Frames come as the speech goes, not all at the end.
    assert len(frames) > 10


def refused_stream(url: str, send: bytes | str | None) -> tuple[str, int]:
    """Opens a stream at `url`, sends `send` after the start message (if any), and gives the
    error message that comes back and the close code that follows it."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    with connect(url, max_size=None) as ws:
        if send is not None:
            assert json.loads(ws.recv(timeout=30))["type"] == "start"
            ws.send(send)
        message = json.loads(ws.recv(timeout=30))
        with pytest.raises(ConnectionClosed):
            ws.recv(timeout=30)
        assert ws.close_code is not None
        return message["message"], ws.close_code


def test_bad_stream_input_gets_an_error_and_a_close_code_while_others_stream(server: Server) -> None:
    from websockets.sync.client import connect

    base = f"ws://{server.host}:{server.port}/v1/stream"

    def refused(query: str, send: bytes | str | None = None) -> tuple[str, int]:
        return refused_stream(base + query, send)

    good: list[tuple[dict, list[dict], dict]] = []
    beside = threading.Thread(target=lambda: good.append(stream_file(server, TRINITY, 100)))
    beside.start()
    cases = [
        ("?sample_rate=16000&channels=0", None, "channels"),
        ("?sample_rate=16000&channels=100", None, "channels"),
        ("?sample_rate=12", None, "sample_rate"),
        ("?encoding=s16le", None, "sample_rate is required"),
        ("?sample_rate=16000&encoding=u8", None, "encoding"),
        ("?sample_rate=16000", b"\x01\x02\x03", "whole frames"),
        ("?sample_rate=16000", "hello", "binary"),
        ("?sample_rate=16000", "{not json", "binary"),
    ]
    for query, send, words in cases:
        message, code = refused(query, send)
        assert words in message and code == 1008, (query, message, code)
    # A client that goes away mid-stream.
    with connect(base + "?sample_rate=16000") as ws:
        ws.recv(timeout=30)
        ws.send(b"\0\0" * 1600)
    beside.join(timeout=300)
    assert good and good[0][2]["frames"] > 0, "the well-behaved stream got all its frames"
    assert server.request("GET", "/v1/health")[0] == 200


def test_sigterm_during_a_stream_sends_its_frames_and_end_then_exits_0() -> None:
    from websockets.sync.client import connect

    rate, channels, pieces = pcm_pieces(TRINITY, 100)
    with serving() as s:
        url = f"ws://{s.host}:{s.port}/v1/stream?sample_rate={rate}&channels={channels}"
        with connect(url, max_size=None) as ws:
            assert json.loads(ws.recv(timeout=60))["type"] == "start"
            half = pieces[: len(pieces) // 2]
            for piece in half:
                ws.send(piece)
            # Frames of the first half arrive; then the server is asked to stop.
            first = json.loads(ws.recv(timeout=60))
            assert first["type"] == "frames"
            s.proc.send_signal(signal.SIGTERM)
            k = len(first["positions"])
            while True:
                message = json.loads(ws.recv(timeout=60))
                if message["type"] == "end":
                    break
                assert message["type"] == "frames" and message["start"] == k
                k += len(message["positions"])
            # Ten seconds of speech: about 200 frames, all of them sent before the end.
            seconds = sum(len(p) for p in half) / (2 * channels) / rate
            assert message["frames"] == k and abs(k - 20 * seconds) <= 2, (k, seconds)
        assert s.proc.wait(timeout=60) == 0


def test_metrics_count_what_was_served_and_streams_are_logged() -> None:
    from websockets.sync.client import connect

    arctic = next(p for p in speech_files() if p.name == "arctic_a0007.wav")
    with serving() as s:
        assert s.request("POST", "/v1/generate", arctic.read_bytes())[0] == 200
        assert s.request("POST", "/v1/generate", b"junk")[0] == 400
        _, _, end = stream_file(s, arctic, 200)
        with connect(f"ws://{s.host}:{s.port}/v1/stream?sample_rate=16000&channels=0") as ws:
            assert json.loads(ws.recv(timeout=30))["type"] == "error"
        time.sleep(0.5)
        status, headers, body = s.request("GET", "/metrics")
        assert status == 200 and headers["content-type"].startswith("text/plain; version=0.0.4")
        values: dict[str, float] = {}
        for line in body.decode().splitlines():
            if line and not line.startswith("#"):
                name, value = line.rsplit(" ", 1)
                values[name] = float(value)
        assert values['gesture_requests_total{route="/v1/generate",status="200"}'] == 1
        assert values['gesture_requests_total{route="/v1/generate",status="400"}'] == 1
        # The refused stream never started: it counts as an error, not as a stream.
        assert values["gesture_streams_total"] == 1 and values["gesture_streams_open"] == 0
        assert values["gesture_frames_sent_total"] == end["frames"] == 79
        assert values["gesture_frame_latency_seconds_count"] == 79
        assert values['gesture_frame_latency_seconds_bucket{le="+Inf"}'] == 79
        assert values['gesture_stream_errors_total{code="1008"}'] == 1
        streams = [json.loads(line) for line in s.log if line.startswith('{"')]
        streams = [line for line in streams if line.get("stream") == "/v1/stream"]
        assert len(streams) == 1 and streams[0]["frames"] == 79 and streams[0]["error_close"] is None
        import soundfile

        assert streams[0]["seconds"] == pytest.approx(soundfile.info(str(arctic)).duration)


CLIENTS = Path(__file__).parents[2] / "examples" / "clients"


@pytest.mark.parametrize("client", ["python", "node"])
def test_client_examples_stream_a_wav_at_real_time(client: str, tmp_path: Path) -> None:
    import shutil
    import sys

    arctic = next(p for p in speech_files() if p.name == "arctic_a0007.wav")
    out = tmp_path / "frames.json"
    with serving("--token", "t0ken") as s:
        url = f"ws://{s.host}:{s.port}"
        if client == "python":
            cmd = [sys.executable, str(CLIENTS / "stream.py"), str(arctic), str(out), "--url", url, "--token", "t0ken"]
        else:
            node = shutil.which("node")
            assert node, "Node.js runs the JavaScript client example"
            cmd = [node, "--experimental-websocket", str(CLIENTS / "stream.mjs"), str(arctic), str(out), url, "t0ken"]
        start = time.monotonic()
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
        took = time.monotonic() - start
        assert proc.returncode == 0, proc.stderr
    got = json.loads(out.read_text())
    want = tmp_path / "cli.npy"
    run_cli("generate", arctic, "-o", want, "--stream", "100")
    frames = np.array(got["frames"])
    assert frames.shape == np.load(want).shape
    assert np.abs(frames - np.load(want)).max() <= 1e-3
    assert got["fps"] == 20 and len(got["joints"]) == 46
    # Paced at real time: the 4 s clip takes at least that long to send.
    assert took >= 3.5, took


@pytest.mark.parametrize("source", ["microphone", "file"])
def test_the_browser_client_streams_speech_and_moves(source: str, tmp_path: Path) -> None:
    """Headless Chromium opens `/` and streams speech, from its fake microphone fed with the
    Trinity clip or from the same WAV given to the page's file input, and the skeleton moves:
    canvas screenshots at two times differ, no console errors. (Chromium opens no file whose
    path goes through `..`, as `../shared` does: the capture file is given resolved.)"""
    import io

    from PIL import Image
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    chromium, chromedriver = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
    assert chromium.exists() and chromedriver.exists(), "scripts/test.sh installs chromium"
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(chromium)
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=900,900",
        "--autoplay-policy=no-user-gesture-required",
        "--use-fake-ui-for-media-stream",
        "--use-fake-device-for-media-stream",
        f"--use-file-for-fake-audio-capture={TRINITY.resolve()}",
    ):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(chromedriver)), options=opts)
    try:
        with serving("--token", "pa55") as s:
            driver.get(f"http://{s.host}:{s.port}/#token=pa55")
            assert "gesture" in driver.title
            if source == "microphone":
                driver.find_element(By.ID, "mic").click()
            else:
                # A recording given to the page, as a user drops one: decoded, played and
                # streamed at its own pace.
                driver.find_element(By.ID, "file").send_keys(str(TRINITY.resolve()))

            def frames() -> int:
                return int(driver.execute_script("return window.gestureLive.frames"))

            def latest() -> list[float]:
                return list(driver.execute_script("return window.gestureLive.latest") or [])

            # Three seconds into the speech, then two more (however busy the machine is).
            deadline = time.monotonic() + 90
            while frames() < 60:
                status = driver.find_element(By.ID, "status").text
                assert time.monotonic() < deadline, f"{frames()} frames: {status}"
                time.sleep(0.2)
            canvas = driver.find_element(By.ID, "view")
            first, seen, pose = canvas.screenshot_as_png, frames(), latest()
            while frames() < seen + 40:
                assert time.monotonic() < deadline, f"frames stopped at {frames()}"
                time.sleep(0.1)
            second, later = canvas.screenshot_as_png, latest()
            shift = max(abs(a - b) for a, b in zip(pose, later))
            a = np.asarray(Image.open(io.BytesIO(first)).convert("L"), dtype=np.int16)
            b = np.asarray(Image.open(io.BytesIO(second)).convert("L"), dtype=np.int16)
            moved = int((np.abs(a - b) > 40).sum())
            assert moved > 50, f"no motion drawn: {moved} pixels changed, a joint moved {shift:.1f} cm"
            assert (a < 200).sum() > 200, "a skeleton is drawn"
            latency = float(driver.find_element(By.ID, "latency").text)
            # Behind the speech by about the look-ahead (1.8 s) plus the capture's blocks, and
            # more on a loaded machine; never ahead of it.
            assert 0.5 < latency < 30.0, latency
            driver.find_element(By.ID, "stop").click()
            severe = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
            assert severe == [], severe
            (tmp_path / f"live-{source}.png").write_bytes(second)
    finally:
        driver.quit()


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def raw_stream_that_never_reads(host: str, port: int, query: str, payload: bytes) -> socket.socket:
    """A WebSocket client written by hand that sends `payload` in 100 kB binary messages and
    then never reads again (a library client would read in the background)."""
    sock = socket.create_connection((host, port))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        f"GET /v1/stream?{query} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)
    assert head.startswith(b"HTTP/1.1 101"), head
    for at in range(0, len(payload), 100_000):
        piece = payload[at : at + 100_000]
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(piece))
        frame = bytes([0x82, 0x80 | 127]) + struct.pack(">Q", len(piece)) + mask + masked
        try:
            sock.sendall(frame)
        except OSError:
            break  # dropped by the server
    return sock


def test_nan_samples_big_messages_and_a_client_that_never_reads(tmp_path: Path) -> None:
    """A NaN f32 sample gets 1008, a message over --max-body-mb 1009; a client that never reads
    is dropped after --idle-timeout; a well-behaved stream beside them gets all its frames, and
    a second round of them leaves the server's memory where the first left it (no leak)."""

    with serving("--max-body-mb", "1", "--idle-timeout", "3") as s:
        # Warm: two streams at once, as the test runs them (plans made, each worker thread's
        # heap primed).
        warm: list[dict] = []
        pair = [threading.Thread(target=lambda: warm.append(stream_file(s, TRINITY, 100)[2]))
                for _ in range(2)]
        for t in pair:
            t.start()
        for t in pair:
            t.join(timeout=300)
        end = warm[0]
        baseline = rss_mib(s.proc.pid)
        base = f"ws://{s.host}:{s.port}/v1/stream"

        def refused(query: str, send: bytes) -> tuple[str, int]:
            return refused_stream(base + query, send)

        # Dropped, still unread: no stream is open any more once its sends have waited 3 s.
        def open_streams() -> float:
            body = s.request("GET", "/metrics")[2].decode()
            line = next(x for x in body.splitlines() if x.startswith("gesture_streams_open "))
            return float(line.split()[1])

        def bad_clients() -> float:
            """One round of bad clients beside a good stream; the server's RSS after it."""
            good: list[tuple[dict, list[dict], dict]] = []
            beside = threading.Thread(target=lambda: good.append(stream_file(s, TRINITY, 100)))
            beside.start()
            nan = np.full(1600, np.nan, dtype="<f4").tobytes()
            message, code = refused("?sample_rate=16000&encoding=f32le", nan)
            assert "NaN" in message and code == 1008, (message, code)
            message, code = refused("?sample_rate=16000", b"\0" * (2 << 20))
            assert code == 1009, (message, code)
            # Three minutes of speech (32 MB of 44.1 kHz stereo PCM) sent at once to a client
            # that reads none of its frames.
            rate, channels, pieces = pcm_pieces(TRINITY, 100)
            speech = b"".join(pieces) * 9
            started = time.monotonic()
            sock = raw_stream_that_never_reads(
                s.host, s.port, f"sample_rate={rate}&channels={channels}", speech
            )
            beside.join(timeout=300)
            assert good and good[0][2]["frames"] == end["frames"], "the stream beside got every frame"
            while open_streams() > 0:
                assert time.monotonic() - started < 120, "the client that never reads is still served"
                time.sleep(0.5)
            sock.close()
            _, _, again = stream_file(s, TRINITY, 100)
            assert again["frames"] == end["frames"]
            return rss_mib(s.proc.pid)

        # The first round may leave the allocator holding up to about one such message (its
        # heaps grow to the largest burst: 31 MiB more was seen on a loaded machine); RSS also
        # moves by ±15 MiB from one measure to the next. Two more rounds must take no more: a
        # leak of even a third of the message each round would show as 24 MiB.
        first, *more = [bad_clients() for _ in range(3)]
        print(f"server RSS: {baseline:.0f} MiB after two streams, "
              f"{first:.0f}, {more[0]:.0f}, {more[1]:.0f} MiB after each round of bad clients")
        assert first < baseline + 48, (baseline, first)
        assert more[-1] < max(baseline, first) + 24, (baseline, first, more)
        assert s.request("GET", "/v1/health")[0] == 200
