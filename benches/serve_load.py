"""Load on `gesture-cli serve`, over loopback only: N WebSocket clients stream real speech paced at
real time while M clients POST /v1/generate back to back; prints frames delivered, frame latency
p50 / p99 beyond the look-ahead, errors, HTTP throughput in seconds of speech per second, and the
server's peak RSS. Bounded in count and time (--seconds).

    python benches/serve_load.py --cli target/release/gesture-cli --streams 16 --http 2 \
        --seconds 30 [--audio ../shared/data/speech/trinity/audio3_20sec.wav]

Latency of a frame: when it arrives, minus when the audio that completes it (its time plus the
look-ahead) was sent. Needs `websockets`.
"""

from __future__ import annotations

import argparse
import asyncio
import http.client
import json
import os
import re
import subprocess
import threading
import time
import wave
from pathlib import Path

from websockets.asyncio.client import connect
from websockets.exceptions import WebSocketException

ROOT = Path(__file__).resolve().parents[1]


def read_pcm(path: Path) -> tuple[int, int, bytes]:
    with wave.open(str(path), "rb") as w:
        assert w.getsampwidth() == 2, "16-bit PCM WAV"
        return w.getframerate(), w.getnchannels(), w.readframes(w.getnframes())


def peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def one_stream(
    url: str, rate: int, channels: int, pcm: bytes, until: float, delay: float, out: dict
) -> None:
    piece_ms = 100
    step = rate * piece_ms // 1000 * 2 * channels
    await asyncio.sleep(delay)
    try:
        async with connect(url, max_size=None) as ws:
            start = json.loads(await ws.recv())
            lookahead, fps = start["lookahead_s"], start["fps"]
            began = time.monotonic()
            sent_at: list[float] = []

            async def send() -> None:
                for k, at in enumerate(range(0, len(pcm), step)):
                    if time.monotonic() > until:
                        break
                    await asyncio.sleep(max(0.0, began + k * piece_ms / 1000 - time.monotonic()))
                    await ws.send(pcm[at : at + step])
                    sent_at.append(time.monotonic())
                await ws.send(json.dumps({"type": "end"}))

            sender = asyncio.create_task(send())
            frames = 0
            while True:
                m = json.loads(await ws.recv())
                if m["type"] == "frames":
                    now = time.monotonic()
                    for i in range(m["start"], m["start"] + len(m["positions"])):
                        # The audio that completes frame i: up to (i + 1) / fps + look-ahead.
                        need = (i + 1) / fps + lookahead
                        piece = min(len(sent_at) - 1, max(0, int(need * 1000 / piece_ms)))
                        if not sender.done() and piece < len(sent_at):
                            out["latency"].append(now - sent_at[piece])
                    frames += len(m["positions"])
                elif m["type"] == "end":
                    out["ended"] += 1
                    if m["frames"] == frames:
                        out["complete"] += 1
                    break
                else:
                    out["errors"].append(m.get("message", str(m)))
                    break
            await sender
            out["frames"] += frames
    except (OSError, ValueError, KeyError, WebSocketException) as e:
        out["errors"].append(repr(e))


def http_client(host: str, port: int, body: bytes, seconds_each: float, until: float, out: dict) -> None:
    while time.monotonic() < until:
        conn = http.client.HTTPConnection(host, port, timeout=300)
        try:
            conn.request("POST", "/v1/generate?format=npy", body=body)
            r = conn.getresponse()
            r.read()
            if r.status == 200:
                out["http_seconds"] += seconds_each
            elif r.status == 429:
                out["busy"] += 1
            else:
                out["errors"].append(f"HTTP {r.status}")
        except OSError as e:
            out["errors"].append(repr(e))
        finally:
            conn.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cli", type=Path, default=ROOT / "target" / "release" / "gesture-cli")
    p.add_argument("--audio", type=Path, default=ROOT.parent / "shared/data/speech/trinity/audio3_20sec.wav")
    p.add_argument("--streams", type=int, default=16)
    p.add_argument("--http", type=int, default=0, help="clients POSTing back to back")
    p.add_argument("--seconds", type=float, default=30.0, help="how long the load lasts, at most")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--log", type=Path, help="write the server's log lines here")
    args = p.parse_args()

    cmd = [str(args.cli), "serve", "--port", "0", "--max-connections", str(args.streams + args.http + 8)]
    if args.workers:
        cmd += ["--workers", str(args.workers)]
    server = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    assert server.stderr is not None
    m = re.search(r"http://([\d.]+):(\d+)", server.stderr.readline())
    assert m, "the server did not start"
    host, port = m.group(1), int(m.group(2))
    log = args.log.open("w") if args.log else None

    def drain() -> None:
        for line in server.stderr:  # type: ignore[union-attr]
            if log:
                log.write(line)

    threading.Thread(target=drain, daemon=True).start()

    rate, channels, pcm = read_pcm(args.audio)
    seconds_each = len(pcm) / (2 * channels * rate)
    out: dict = {"frames": 0, "latency": [], "errors": [], "http_seconds": 0.0, "busy": 0,
                 "ended": 0, "complete": 0}
    start = time.monotonic()
    until = start + args.seconds
    posters = [
        threading.Thread(target=http_client, args=(host, port, args.audio.read_bytes(), seconds_each, until, out))
        for _ in range(args.http)
    ]
    for t in posters:
        t.start()
    url = f"ws://{host}:{port}/v1/stream?sample_rate={rate}&encoding=s16le&channels={channels}"

    async def streams() -> None:
        # Clients start spread over one piece (100 ms), as independent speakers would.
        await asyncio.gather(*(
            one_stream(url, rate, channels, pcm, until, 0.1 * k / args.streams, out)
            for k in range(args.streams)
        ))

    asyncio.run(streams())
    for t in posters:
        t.join()
    elapsed = time.monotonic() - start
    rss = peak_rss_mib(server.pid)
    server_cpu = cpu_seconds(server.pid)
    server.terminate()
    server.wait(timeout=60)

    lat = sorted(out["latency"])

    def pct(q: float) -> float:
        return lat[min(len(lat) - 1, int(q * len(lat)))] if lat else float("nan")

    print(f"{args.streams} streams of {args.audio.name} at real time, {args.http} HTTP clients, {elapsed:.1f} s")
    print(f"streams ended with every frame: {out['complete']} of {args.streams} "
          f"({out['ended']} sent end)")
    print(f"frames delivered: {out['frames']}; latency beyond the look-ahead p50 {pct(0.5) * 1000:.0f} ms, "
          f"p99 {pct(0.99) * 1000:.0f} ms, max {(lat[-1] if lat else float('nan')) * 1000:.0f} ms")
    if args.http:
        print(f"HTTP: {out['http_seconds'] / elapsed:.1f} s of speech per second; {out['busy']} answered 429")
    print(f"errors: {len(out['errors'])} {out['errors'][:3]}")
    print(f"server peak RSS: {rss:.0f} MiB; server CPU {server_cpu:.1f} s, this client's CPU "
          f"{time.process_time():.1f} s")


if __name__ == "__main__":
    main()
