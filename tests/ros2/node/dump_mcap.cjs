// Prints every message of an MCAP file as one JSON line, decoded by tools we did not write:
// @mcap/core reads the file through its summary and index with every CRC validated, and
// @foxglove/rosmsg2-serialization decodes each message with the ros2msg schema embedded in
// the file. Exits 1 on any error (a bad CRC, a message its schema does not decode).
//
//   node dump_mcap.cjs FILE.mcap    (NODE_PATH: scripts/install-node-deps.sh)
//
// Lines: {"topic", "schema", "sequence", "log_time_ns", "publish_time_ns", "message"}; times
// as decimal strings (they exceed 2^53), typed arrays as arrays, NaN as null (JSON has none).
"use strict";

const fs = require("node:fs");
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

const { plain } = require("./plain.cjs");

async function main() {
  const path = process.argv[2];
  const handle = await fs.promises.open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle) });
    const decoders = new Map();
    for (const [id, schema] of reader.schemasById) {
      if (schema.encoding !== "ros2msg") throw new Error(`schema ${id}: encoding ${schema.encoding}`);
      decoders.set(id, new MessageReader(parse(new TextDecoder().decode(schema.data), { ros2: true })));
    }
    const out = [];
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(message.channelId);
      const schema = reader.schemasById.get(channel.schemaId);
      const decoded = decoders.get(channel.schemaId).readMessage(message.data);
      out.push(JSON.stringify({
        topic: channel.topic,
        schema: schema.name,
        sequence: message.sequence,
        log_time_ns: message.logTime.toString(),
        publish_time_ns: message.publishTime.toString(),
        message: plain(decoded),
      }));
      if (out.length >= 1000) {
        process.stdout.write(out.join("\n") + "\n");
        out.length = 0;
      }
    }
    if (out.length > 0) process.stdout.write(out.join("\n") + "\n");
  } finally {
    await handle.close();
  }
}

main().catch((error) => {
  console.error(`dump_mcap: ${error.stack ?? error}`);
  process.exit(1);
});
