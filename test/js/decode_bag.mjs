// Decode every message of MCAP files the way the Foxglove and Lichtblick apps do:
// @mcap/core's McapIndexedReader (with @mcap/support's decompressors) for the file,
// @foxglove/rosmsg's parse(schema, {ros2: true}) for the ros2msg schema text and
// @foxglove/rosmsg2-serialization's MessageReader for the CDR payload.
//
//   node decode_bag.mjs OUT.jsonl FILE.mcap [FILE.mcap ...]
//
// Writes one JSON line per message ({topic, log_time, publish_time, sequence, message}) in
// the file's log-time order, values made plain (see plain.mjs), and prints one summary line of
// JSON on stdout: {"messages": N, "decoded": N, "failed": N, "errors": {text: count}}.
// Exit 0 when every message decoded, 3 when any failed or there was none, 2 on a usage or file error.
import { open } from "node:fs/promises";
import { createWriteStream } from "node:fs";

import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

import { plain, toJson } from "./plain.mjs";

function fileReadable(handle, size) {
  return {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await handle.read(buf, 0, buf.length, Number(offset));
      return buf;
    },
  };
}

// One MessageReader per schema, or the error that building it raised (kept per schema, so a
// bad schema fails each of its messages with the parser's own text).
function readerFor(cache, schema) {
  if (!cache.has(schema.id)) {
    try {
      if (schema.encoding !== "ros2msg") {
        throw new Error(`schema encoding ${schema.encoding} is not ros2msg`);
      }
      const text = new TextDecoder().decode(schema.data);
      cache.set(schema.id, { reader: new MessageReader(parse(text, { ros2: true })) });
    } catch (err) {
      cache.set(schema.id, { error: String(err.message ?? err) });
    }
  }
  return cache.get(schema.id);
}

async function decodeFile(path, out, summary) {
  const handle = await open(path, "r");
  try {
    const { size } = await handle.stat();
    const reader = await McapIndexedReader.Initialize({
      readable: fileReadable(handle, size),
      decompressHandlers: await loadDecompressHandlers(),
    });
    const readers = new Map();
    for await (const msg of reader.readMessages({ validateCrcs: true })) {
      summary.messages += 1;
      const channel = reader.channelsById.get(msg.channelId);
      const schema = reader.schemasById.get(channel.schemaId);
      const entry = readerFor(readers, schema);
      let message;
      try {
        if (entry.error) throw new Error(entry.error);
        if (channel.messageEncoding !== "cdr") {
          throw new Error(`message encoding ${channel.messageEncoding} is not cdr`);
        }
        message = entry.reader.readMessage(msg.data);
      } catch (err) {
        summary.failed += 1;
        const text = `${channel.topic}: ${err.message ?? err}`;
        summary.errors[text] = (summary.errors[text] ?? 0) + 1;
        continue;
      }
      summary.decoded += 1;
      out.write(toJson({
        topic: channel.topic,
        log_time: msg.logTime.toString(),
        publish_time: msg.publishTime.toString(),
        sequence: msg.sequence,
        message: plain(message),
      }) + "\n");
    }
  } finally {
    await handle.close();
  }
}

async function main() {
  const [outPath, ...files] = process.argv.slice(2);
  if (!outPath || files.length === 0) {
    console.error("usage: node decode_bag.mjs OUT.jsonl FILE.mcap [FILE.mcap ...]");
    process.exit(2);
  }
  const out = createWriteStream(outPath);
  const summary = { messages: 0, decoded: 0, failed: 0, errors: {} };
  try {
    for (const file of files) await decodeFile(file, out, summary);
  } catch (err) {
    console.error(`decode_bag: ${err.message ?? err}`);
    process.exit(2);
  }
  await new Promise((resolve) => out.end(resolve));
  console.log(JSON.stringify(summary));
  process.exit(summary.failed === 0 && summary.messages > 0 ? 0 : 3);
}

main();
