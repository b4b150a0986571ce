"""Streams a WAV file to `gesture-cli serve` at real time and writes the motion frames it gets.

    python examples/clients/stream.py speech.wav frames.json [--url ws://127.0.0.1:8080] [--token T]

Needs `websockets` (pip install websockets). The WAV is sent as it is (16-bit PCM, any rate and
channel count) in 100 ms pieces, each when its time comes, as a microphone would give it; frames
arrive about `lookahead_s` behind. The output holds the start message's skeleton and every frame:
{"fps", "joints", "parents", "frames": [[x0, y0, z0, x1, ...], ...]} in cm.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
import wave
from pathlib import Path

from websockets.sync.client import connect


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("wav", type=Path)
    parser.add_argument("output", type=Path)
    parser.add_argument("--url", default="ws://127.0.0.1:8080")
    parser.add_argument("--token", help="the server's --token, if it has one")
    parser.add_argument("--piece-ms", type=int, default=100)
    args = parser.parse_args()

    with wave.open(str(args.wav), "rb") as w:
        if w.getsampwidth() != 2:
            raise SystemExit(f"{args.wav}: 16-bit PCM WAV only (this one has {8 * w.getsampwidth()} bits)")
        rate, channels = w.getframerate(), w.getnchannels()
        pcm = w.readframes(w.getnframes())
    step = rate * args.piece_ms // 1000 * 2 * channels
    url = f"{args.url}/v1/stream?sample_rate={rate}&encoding=s16le&channels={channels}"
    headers = {"Authorization": f"Bearer {args.token}"} if args.token else None

    with connect(url, additional_headers=headers, max_size=None) as ws:
        start = json.loads(ws.recv())
        if start["type"] != "start":
            raise SystemExit(f"server: {start.get('message', start)}")

        def send() -> None:
            began = time.monotonic()
            for k, at in enumerate(range(0, len(pcm), step)):
                # Each piece when its audio would have been heard.
                time.sleep(max(0.0, began + k * args.piece_ms / 1000 - time.monotonic()))
                ws.send(pcm[at : at + step])
            ws.send(json.dumps({"type": "end"}))

        sender = threading.Thread(target=send)
        sender.start()
        frames: list[list[float]] = []
        while True:
            message = json.loads(ws.recv())
            if message["type"] == "frames":
                frames.extend(message["positions"])
            elif message["type"] == "end":
                break
            else:
                raise SystemExit(f"server: {message.get('message', message)}")
        sender.join()

    out = {"fps": start["fps"], "joints": start["joints"], "parents": start["parents"], "frames": frames}
    args.output.write_text(json.dumps(out))
    print(f"{args.output}: {len(frames)} frames at {start['fps']} fps")


if __name__ == "__main__":
    main()
