// Connect to a Foxglove WebSocket server as the Foxglove app does and decode what it sends:
// @foxglove/ws-protocol's FoxgloveClient over the `ws` WebSocket, every advertised channel's
// ros2msg schema parsed by @foxglove/rosmsg (ros2: true) and its CDR messages decoded by
// @foxglove/rosmsg2-serialization.
//
//   node live_client.mjs URL SUBPROTOCOL SECONDS MIN_PER_TOPIC TOPIC [TOPIC ...]
//
// Subscribes to each named topic once it is advertised and runs until every topic has
// MIN_PER_TOPIC decoded messages or SECONDS have passed. Prints one JSON line: {subprotocol
// (the one the server accepted), advertised: [topics], statuses: [status texts], topics: {topic: {schemaName, received,
// decoded, errors: {text: count}, last: message}}}. Exit 0 when every topic reached
// MIN_PER_TOPIC decoded messages, 3 otherwise, 2 on a connection error.
import WebSocket from "ws";
import wsProtocol from "@foxglove/ws-protocol";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

import { plain, toJson } from "./plain.mjs";

const { FoxgloveClient } = wsProtocol;   // a CommonJS package

const [url, subprotocol, secondsText, minText, ...wanted] = process.argv.slice(2);
if (!url || !subprotocol || wanted.length === 0) {
  console.error("usage: node live_client.mjs URL SUBPROTOCOL SECONDS MIN_PER_TOPIC TOPIC [TOPIC ...]");
  process.exit(2);
}
const minPerTopic = Number(minText);
const ws = new WebSocket(url, [subprotocol]);
const client = new FoxgloveClient({ ws });
const byChannel = new Map();    // subscription id -> {topic, reader | error}
const topics = Object.fromEntries(wanted.map((t) => [t, { received: 0, decoded: 0, errors: {} }]));
const advertised = [];
const statuses = [];
const channelTopics = new Map();  // channel id -> topic
const subscriptions = new Map();  // topic -> subscription id

function finish(code) {
  const out = { subprotocol: ws.protocol, advertised, statuses, topics };
  console.log(toJson(out));
  client.close();
  process.exit(code);
}

function done() {
  return wanted.every((t) => topics[t].decoded >= minPerTopic);
}

client.on("error", (err) => {
  console.error(`live_client: ${err.message ?? err}`);
  process.exit(2);
});
// foxglove-sdk 0.30 can announce a channel before it accepts subscriptions to it and then answers
// "Unknown channel ID: N" (docs/live_view.md); the app subscribes again, and so does this client.
client.on("status", (event) => {
  statuses.push(event.message);
  const m = /Unknown channel ID: (\d+)/.exec(event.message);
  const topic = m && channelTopics.get(Number(m[1]));
  if (topic && subscriptions.has(topic)) {
    const entry = byChannel.get(subscriptions.get(topic));
    byChannel.delete(subscriptions.get(topic));
    setTimeout(() => {
      const id = client.subscribe(Number(m[1]));
      subscriptions.set(topic, id);
      byChannel.set(id, entry);
    }, 100);
  }
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    advertised.push(ch.topic);
    channelTopics.set(ch.id, ch.topic);
    if (!(ch.topic in topics) || topics[ch.topic].subscribed) continue;
    const entry = { topic: ch.topic };
    try {
      if (ch.encoding !== "cdr") throw new Error(`message encoding ${ch.encoding} is not cdr`);
      if (ch.schemaEncoding !== "ros2msg") throw new Error(`schema encoding ${ch.schemaEncoding} is not ros2msg`);
      entry.reader = new MessageReader(parse(ch.schema, { ros2: true }));
    } catch (err) {
      entry.error = String(err.message ?? err);
    }
    topics[ch.topic].schemaName = ch.schemaName;
    topics[ch.topic].subscribed = true;
    const id = client.subscribe(ch.id);
    subscriptions.set(ch.topic, id);
    byChannel.set(id, entry);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const entry = byChannel.get(subscriptionId);
  if (!entry) return;
  const t = topics[entry.topic];
  t.received += 1;
  try {
    if (entry.error) throw new Error(entry.error);
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    t.last = plain(entry.reader.readMessage(bytes));
    t.decoded += 1;
  } catch (err) {
    const text = String(err.message ?? err);
    t.errors[text] = (t.errors[text] ?? 0) + 1;
  }
  if (done()) finish(0);
});
setTimeout(() => finish(done() ? 0 : 3), Number(secondsText) * 1000);
