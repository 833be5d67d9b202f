// Subscribe to /joint_states of a servo-sim Foxglove bridge with @foxglove/ws-protocol's
// FoxgloveClient (the protocol library of the Foxglove and Lichtblick players) on Node's own
// WebSocket, offering foxglove.sdk.v1; print what the server said, then one hex payload a line.
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");

const [url, count] = [process.argv[2], Number(process.argv[3] || 100)];
const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
ws.binaryType = "arraybuffer";
const client = new FoxgloveClient({ ws });
const payloads = [];
let info = null;
let channel = null;
client.on("serverInfo", (i) => { info = i; });
client.on("advertise", (channels) => {
  for (const c of channels) {
    if (c.topic === "/joint_states" && channel === null) { channel = c; client.subscribe(c.id); }
  }
});
client.on("message", ({ data }) => {
  payloads.push(Buffer.from(data.buffer, data.byteOffset, data.byteLength).toString("hex"));
  if (payloads.length !== count) return;
  const { topic, encoding, schemaName, schemaEncoding } = channel;
  const header = JSON.stringify({ subprotocol: ws.protocol, server: info.name,
    capabilities: info.capabilities, channel: { topic, encoding, schemaName, schemaEncoding } });
  client.close();
  // One write, exit once flushed: process.exit() would cut a piped stdout short.
  process.stdout.write([header, ...payloads.slice(0, count)].join("\n") + "\n", () => process.exit(0));
});
client.on("error", (e) => { console.error(`error: ${e && e.message}`); process.exit(1); });
setTimeout(() => { console.error(`timeout: ${payloads.length} of ${count}`); process.exit(1); }, 60000);
