// Foxglove's @foxglove/ws-protocol client (offering only "foxglove.websocket.v1", as Lichtblick
// and foxglove_bridge-era tools do) against the drill_twin view: decode every advertised channel
// (cdr/ros2msg with @foxglove/rosmsg2-serialization, protobuf with protobufjs), set a parameter
// twice (to a value and back) and print one JSON report on stdout.
// Usage: node client.js PORT PARAM VALUE RESTORE TIMEOUT_S TOPIC,TOPIC,... (the parameter is set
// once these topics have been decoded)
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");
const WebSocket = require("ws");

const [port, param, value, restore, timeoutS, awaited] = process.argv.slice(2);
const awaitedTopics = awaited.split(",");
const report = {
  protocol: null, httpStatus: null, serverInfo: null, channels: {}, status: [],
  replies: {}, pushes: [], errors: [],
};
const decoders = new Map(); // subscription id -> {topic, decode}

function decoderFor(channel) {
  if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    return (data) => reader.readMessage(data);
  }
  if (channel.encoding === "protobuf" && channel.schemaEncoding === "protobuf") {
    const set = descriptor.FileDescriptorSet.decode(Buffer.from(channel.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(channel.schemaName);
    return (data) => type.toObject(type.decode(data), { longs: Number, defaults: true });
  }
  throw new Error(`no decoder for ${channel.encoding}/${channel.schemaEncoding}`);
}

function summary(topic, msg) {   // a few fields the test checks
  if (msg.transforms) {
    return msg.transforms.map((t) => [t.parent_frame_id ?? t.parentFrameId,
      t.child_frame_id ?? t.childFrameId, t.translation.z]);
  }
  if (topic.endsWith("/joint_states")) return msg.name;
  return undefined;
}

const ws = new WebSocket(`ws://127.0.0.1:${port}`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
ws.on("unexpected-response", (_req, res) => {
  report.httpStatus = res.statusCode;
  finish();
});
const client = new FoxgloveClient({ ws });
client.on("open", () => { report.protocol = ws.protocol; });
client.on("error", (err) => report.errors.push(String(err && err.message ? err.message : err)));
client.on("serverInfo", (info) => {
  report.serverInfo = info;
  client.subscribeParameterUpdates([param]);
});
client.on("advertise", (channels) => {
  for (const channel of channels) {
    const entry = { topic: channel.topic, encoding: channel.encoding,
      schemaName: channel.schemaName, messages: 0, decodeError: null, sample: null };
    report.channels[channel.topic] = entry;
    let decode;
    try {
      decode = decoderFor(channel);
    } catch (err) {
      entry.decodeError = String(err.message);
      continue;
    }
    decoders.set(client.subscribe(channel.id), { entry, decode });
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const route = decoders.get(subscriptionId);
  if (!route) return;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  try {
    const msg = route.decode(bytes);
    route.entry.messages += 1;
    route.entry.sample = summary(route.entry.topic, msg) ?? route.entry.sample;
  } catch (err) {
    route.entry.decodeError = route.entry.decodeError ?? String(err.message);
  }
});
client.on("status", (status) => report.status.push(status));
client.on("parameterValues", (msg) => {
  if (msg.id !== undefined) {
    report.replies[msg.id] = msg.parameters;
  } else {
    report.pushes.push(...msg.parameters.filter((p) => p.name === param)
      .map((p) => p.value));
  }
});

let stage = 0;
const timer = setInterval(() => {
  const allDecoded = awaitedTopics.every((t) => report.channels[t] &&
    (report.channels[t].messages > 0 || report.channels[t].decodeError));
  if (stage === 0 && allDecoded) {
    stage = 1;
    client.setParameters([{ name: param, value: Number(value) }], "set");
    setTimeout(() => {
      client.setParameters([{ name: param, value: Number(restore) }], "restore");
      setTimeout(finish, 1500);
    }, 1500);
  }
}, 100);
setTimeout(finish, Number(timeoutS) * 1000);

let done = false;
function finish() {
  if (done) return;
  done = true;
  clearInterval(timer);
  process.stdout.write(JSON.stringify(report, (_k, v) => (typeof v === "bigint" ? Number(v) : v)));
  process.stdout.write("\n");
  try { ws.terminate(); } catch (_err) { /* already closed */ }
  process.exit(0);
}
