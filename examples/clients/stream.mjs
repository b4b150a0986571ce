// Streams a WAV file to `gesture-cli serve` at real time and writes the motion frames it gets.
//
//   node --experimental-websocket examples/clients/stream.mjs speech.wav frames.json \
//        [ws://127.0.0.1:8080] [TOKEN]
//
// Node 22 and later have WebSocket without the flag. The WAV (16-bit PCM, any rate and channel
// count) is sent in 100 ms pieces, each when its time comes; the output is
// {"fps", "joints", "parents", "frames": [[x0, y0, z0, x1, ...], ...]} in cm.
import { readFileSync, writeFileSync } from "node:fs";

const [wavPath, outPath, base = "ws://127.0.0.1:8080", token] = process.argv.slice(2);
if (!outPath) {
  console.error("usage: stream.mjs IN.wav OUT.json [ws://HOST:PORT] [TOKEN]");
  process.exit(2);
}

/** The format and the PCM bytes of a RIFF/WAVE file. */
function readWav(path) {
  const b = readFileSync(path);
  if (b.toString("ascii", 0, 4) !== "RIFF" || b.toString("ascii", 8, 12) !== "WAVE") {
    throw new Error(`${path}: not a WAV file`);
  }
  let format = null;
  for (let at = 12; at + 8 <= b.length; ) {
    const id = b.toString("ascii", at, at + 4);
    const size = b.readUInt32LE(at + 4);
    const body = at + 8;
    if (id === "fmt ") {
      format = { channels: b.readUInt16LE(body + 2), rate: b.readUInt32LE(body + 4), bits: b.readUInt16LE(body + 14) };
    } else if (id === "data") {
      if (!format || format.bits !== 16) throw new Error(`${path}: 16-bit PCM WAV only`);
      return { ...format, pcm: b.subarray(body, Math.min(body + size, b.length)) };
    }
    at = body + size + (size % 2);
  }
  throw new Error(`${path}: no data chunk`);
}

const { rate, channels, pcm } = readWav(wavPath);
const pieceMs = 100;
const step = Math.floor((rate * pieceMs) / 1000) * 2 * channels;
const url = `${base}/v1/stream?sample_rate=${rate}&encoding=s16le&channels=${channels}`;
// Browsers cannot set headers on a WebSocket; Node's WebSocket takes them as an option.
const ws = new WebSocket(url, token ? { headers: { Authorization: `Bearer ${token}` } } : undefined);
ws.binaryType = "arraybuffer";

let start = null;
const frames = [];
ws.onmessage = (event) => {
  const message = JSON.parse(event.data);
  if (message.type === "start") {
    start = message;
    const began = performance.now();
    let k = 0;
    const sendNext = () => {
      const at = k * step;
      if (at >= pcm.length) {
        ws.send(JSON.stringify({ type: "end" }));
        return;
      }
      ws.send(pcm.subarray(at, at + step));
      k += 1;
      // Each piece when its audio would have been heard.
      setTimeout(sendNext, Math.max(0, began + k * pieceMs - performance.now()));
    };
    sendNext();
  } else if (message.type === "frames") {
    frames.push(...message.positions);
  } else if (message.type === "end") {
    writeFileSync(outPath, JSON.stringify({ fps: start.fps, joints: start.joints, parents: start.parents, frames }));
    console.log(`${outPath}: ${frames.length} frames at ${start.fps} fps`);
    ws.close();
  } else {
    console.error(`server: ${message.message ?? JSON.stringify(message)}`);
    process.exitCode = 1;
    ws.close();
  }
};
ws.onerror = (event) => {
  console.error(`${url}: ${event.message ?? "connection failed"}`);
  process.exitCode = 1;
};
