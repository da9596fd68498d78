// A minimal Foxglove WebSocket viewer: connects to ffd's live view, subscribes to every
// channel and prints how many messages of each topic came within the given time.
//
//   node --experimental-websocket tools/foxglove/watch.mjs ws://127.0.0.1:8765 [SECONDS]
//
// (Node 22 has WebSocket without the flag.) It retries the connection for 30 s, so it can be
// started before the daemon.
const [url, seconds = "10"] = process.argv.slice(2);
if (url === undefined) {
  console.error("usage: node --experimental-websocket tools/foxglove/watch.mjs ws://HOST:PORT [SECONDS]");
  process.exit(2);
}
const counts = new Map();
const connect = () =>
  new Promise((resolve, reject) => {
    const ws = new WebSocket(url, ["foxglove.sdk.v1", "foxglove.websocket.v1"]);
    ws.binaryType = "arraybuffer";
    ws.onopen = () => resolve(ws);
    ws.onerror = () => reject(new Error(`cannot connect to ${url}`));
  });
let ws;
for (const start = Date.now(); ws === undefined; ) {
  try {
    ws = await connect();
  } catch (e) {
    if (Date.now() - start > 30000) {
      console.error(e.message);
      process.exit(1);
    }
    await new Promise((r) => setTimeout(r, 250));
  }
}
const topics = new Map();
ws.onmessage = (event) => {
  if (typeof event.data === "string") {
    const m = JSON.parse(event.data);
    if (m.op === "advertise") {
      for (const c of m.channels) topics.set(c.id, c.topic);
      ws.send(JSON.stringify({ op: "subscribe", subscriptions: m.channels.map((c) => ({ id: c.id, channelId: c.id })) }));
    }
    return;
  }
  const view = new DataView(event.data);
  const topic = topics.get(view.getUint32(1, true)) ?? "?";
  counts.set(topic, (counts.get(topic) ?? 0) + 1);
};
setTimeout(() => {
  ws.close();
  console.log(JSON.stringify(Object.fromEntries(counts)));
  process.exit(0);
}, Number(seconds) * 1000);
