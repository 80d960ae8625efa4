// Checks an MCAP file cubreach wrote (tests/ros2/write_mcap_sample) with tools we did not
// write: @mcap/core reads it (indexed, CRCs validated; and streamed), and
// @foxglove/rosmsg2-serialization decodes every message with the schema embedded in the file
// and encodes the expected values again, which must give the file's bytes exactly.
//
//   node check_mcap.cjs FILE.mcap EXPECTED.json    (NODE_PATH: scripts/install-node-deps.sh)
"use strict";

const fs = require("node:fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader, MessageWriter } = require("@foxglove/rosmsg2-serialization");

let failures = 0;
let encodes = 0;
let skippedEncodes = 0;
function fail(what) {
  failures += 1;
  if (failures <= 50) console.error("FAIL " + what);
}
function check(condition, what) {
  if (!condition) fail(what);
}

// Typed arrays as plain arrays, so that both sides compare alike (plain.cjs).
const { plain } = require("./plain.cjs");

// Exact comparison: same keys, numbers identical (Object.is: -0 and NaN as themselves).
function compare(actual, expected, where) {
  if (Array.isArray(expected)) {
    if (!Array.isArray(actual)) return fail(`${where}: not an array: ${JSON.stringify(actual)}`);
    if (actual.length !== expected.length) {
      return fail(`${where}: ${actual.length} elements, expected ${expected.length}`);
    }
    expected.forEach((e, i) => compare(actual[i], e, `${where}[${i}]`));
  } else if (expected !== null && typeof expected === "object") {
    if (actual === null || typeof actual !== "object") return fail(`${where}: not an object`);
    const a = Object.keys(actual).sort().join(",");
    const e = Object.keys(expected).sort().join(",");
    if (a !== e) return fail(`${where}: fields ${a}, expected ${e}`);
    for (const key of Object.keys(expected)) compare(actual[key], expected[key], `${where}.${key}`);
  } else if (!Object.is(actual, expected)) {
    fail(`${where}: ${JSON.stringify(actual)}, expected ${JSON.stringify(expected)}`);
  }
}

function hex(bytes) {
  return Buffer.from(bytes.buffer, bytes.byteOffset, bytes.byteLength).toString("hex");
}

async function checkIndexed(path, expected) {
  const handle = await fs.promises.open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle) });
    check(reader.header.profile === "ros2", `profile ${reader.header.profile}`);
    check(reader.header.library === "cubreach", `library ${reader.header.library}`);
    check(reader.chunkIndexes.length === expected.chunk_count,
          `${reader.chunkIndexes.length} chunk indexes, the writer made ${expected.chunk_count}`);
    check(reader.chunkIndexes.length > 1, "one chunk only: the sample should span several");

    const codecs = new Map();  // schema id -> {reader, writer}
    for (const [id, schema] of reader.schemasById) {
      check(id !== 0, "schema id 0");
      check(schema.encoding === "ros2msg", `schema ${id} encoding ${schema.encoding}`);
      const definitions = parse(new TextDecoder().decode(schema.data), { ros2: true });
      codecs.set(id, { reader: new MessageReader(definitions), writer: new MessageWriter(definitions) });
    }
    for (const [id, channel] of reader.channelsById) {
      check(reader.schemasById.has(channel.schemaId), `channel ${id}: unknown schema ${channel.schemaId}`);
      check(channel.messageEncoding === "cdr", `channel ${id} encoding ${channel.messageEncoding}`);
      check(typeof channel.metadata.get("offered_qos_profiles") === "string" &&
            channel.metadata.get("offered_qos_profiles").startsWith("- history: keep_last\n"),
            `channel ${id} (${channel.topic}): offered_qos_profiles missing`);
    }

    const byKey = new Map(expected.messages.map((m) => [`${m.topic}#${m.sequence}`, m]));
    const counts = new Map();
    let seen = 0;
    let lastTime = -1n;
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      seen += 1;
      const channel = reader.channelsById.get(message.channelId);
      counts.set(message.channelId, (counts.get(message.channelId) ?? 0) + 1);
      check(message.logTime >= lastTime, `readMessages out of log-time order at ${message.logTime}`);
      lastTime = message.logTime;
      const key = `${channel.topic}#${message.sequence}`;
      const want = byKey.get(key);
      if (!want) {
        fail(`unexpected message ${key}`);
        continue;
      }
      byKey.delete(key);
      const schema = reader.schemasById.get(channel.schemaId);
      check(schema.name === want.type, `${key}: schema ${schema.name}, expected ${want.type}`);
      check(message.logTime === BigInt(want.log_time_ns), `${key}: log time ${message.logTime}`);
      check(message.publishTime === BigInt(want.publish_time_ns), `${key}: publish time ${message.publishTime}`);
      check(hex(message.data) === want.cdr_hex, `${key}: the file's bytes are not the writer's`);

      // Our payloads end padded to 4 bytes, the count in the encapsulation options' low two
      // bits (as Cyclone DDS sends them); MessageWriter writes no padding.
      const padding = message.data[3] & 0x03;
      const content = message.data.subarray(0, message.data.length - padding);
      check(message.data.subarray(content.length).every((b) => b === 0), `${key}: padding not zero`);
      check((message.data.length - 4) % 4 === 0, `${key}: not padded to 4 bytes`);

      const { reader: decoder, writer: encoder } = codecs.get(channel.schemaId);
      const decoded = decoder.readMessage(message.data);
      check(decoder.lastReadByteLength() === content.length,
            `${key}: decoding took ${decoder.lastReadByteLength()} bytes, the content is ${content.length}`);
      compare(plain(decoded), want.value, key);

      // @foxglove/cdr 3.5.0's CdrWriter.string takes a string's length in UTF-16 units, not
      // UTF-8 bytes, and so truncates non-ASCII text: such messages are not re-encoded.
      if (/[^\x00-\x7f]/.test(JSON.stringify(want.value))) {
        skippedEncodes += 1;
        continue;
      }
      const encoded = encoder.writeMessage(want.value);
      const ours = Buffer.from(content);
      ours[3] = 0;  // MessageWriter's options: no padding
      check(hex(encoded) === hex(ours),
            `${key}: MessageWriter gives\n  ${hex(encoded)}\n  file has (unpadded)\n  ${hex(ours)}`);
      encodes += 1;
    }
    for (const key of byKey.keys()) fail(`message ${key} not read`);
    check(seen === expected.messages.length, `${seen} messages read, ${expected.messages.length} written`);

    const stats = reader.statistics;
    check(stats !== undefined, "no Statistics record");
    if (stats) {
      check(stats.messageCount === BigInt(seen), `Statistics message_count ${stats.messageCount}, read ${seen}`);
      check(stats.schemaCount === reader.schemasById.size, `Statistics schema_count ${stats.schemaCount}`);
      check(stats.channelCount === reader.channelsById.size, `Statistics channel_count ${stats.channelCount}`);
      check(stats.chunkCount === reader.chunkIndexes.length, `Statistics chunk_count ${stats.chunkCount}`);
      for (const [id, n] of counts) {
        check(stats.channelMessageCounts.get(id) === BigInt(n),
              `Statistics channel ${id}: ${stats.channelMessageCounts.get(id)}, read ${n}`);
      }
      check(stats.channelMessageCounts.size === counts.size, "Statistics lists channels without messages");
      const times = expected.messages.map((m) => BigInt(m.log_time_ns));
      const min = times.reduce((a, b) => (b < a ? b : a));
      const max = times.reduce((a, b) => (b > a ? b : a));
      check(stats.messageStartTime === min && stats.messageEndTime === max, "Statistics start/end times");
    }
    return seen;
  } finally {
    await handle.close();
  }
}

// Streamed, record by record, as a reader without the summary would: the order of records,
// and log times inside each chunk.
function checkStreamed(bytes) {
  const reader = new McapStreamReader({ validateCrcs: true, includeChunks: true });
  reader.append(bytes);
  const schemas = new Set();
  const channels = new Set();
  const seen = [];
  let chunk = undefined;
  let lastTime = -1n;
  let messages = 0;
  for (let record; (record = reader.nextRecord()) !== undefined; ) {
    seen.push(record.type);
    switch (record.type) {
      case "Schema":
        check(record.id !== 0, "Schema id 0");
        schemas.add(record.id);
        break;
      case "Channel":
        check(schemas.has(record.schemaId), `Channel ${record.id} before its Schema`);
        channels.add(record.id);
        break;
      case "Chunk":
        chunk = record;
        lastTime = -1n;
        break;
      case "Message":
        messages += 1;
        check(channels.has(record.channelId), `Message on channel ${record.channelId} before its Channel`);
        check(record.logTime >= lastTime, `log time decreases inside a chunk at ${record.logTime}`);
        lastTime = record.logTime;
        if (chunk) {
          check(record.logTime >= chunk.messageStartTime && record.logTime <= chunk.messageEndTime,
                "Message outside its chunk's start/end times");
        }
        break;
      default:
        break;
    }
  }
  check(reader.done(), `stream reader not done (${reader.bytesRemaining()} bytes left)`);
  check(seen[0] === "Header", "first record is not Header");
  check(seen.includes("DataEnd"), "no DataEnd");
  check(seen[seen.length - 1] === "Footer", "last record is not Footer");
  for (const type of ["Statistics", "ChunkIndex", "SummaryOffset", "MessageIndex"]) {
    check(seen.includes(type), `no ${type} record`);
  }
  return messages;
}

function checkFlipDetected(bytes) {
  // A byte in the middle of the first message's data (inside the first chunk).
  const copy = Buffer.from(bytes);
  const at = copy.indexOf(Buffer.from("r_shoulder_pitch"));
  copy[at] ^= 0x01;
  const reader = new McapStreamReader({ validateCrcs: true });
  let error = "";
  try {
    reader.append(copy);
    while (reader.nextRecord() !== undefined) {}
  } catch (e) {
    error = String(e.message);
  }
  check(/crc/i.test(error), `a flipped byte at ${at} was not reported as a CRC error (got '${error}')`);
}

async function main() {
  const [path, expectedPath] = process.argv.slice(2);
  const expected = JSON.parse(fs.readFileSync(expectedPath, "utf8"));
  const indexed = await checkIndexed(path, expected);
  const bytes = fs.readFileSync(path);
  const streamed = checkStreamed(bytes);
  check(streamed === indexed, `streamed ${streamed} messages, indexed ${indexed}`);
  checkFlipDetected(bytes);
  if (failures > 0) {
    console.error(`${failures} failures`);
    process.exit(1);
  }
  const types = new Set(expected.messages.map((m) => m.type));
  check(encodes > 0, "no message re-encoded");
  console.log(`ok: ${indexed} messages of ${types.size} types in ${expected.chunk_count} chunks ` +
              `decoded with the file's schemas; ${encodes} re-encoded byte for byte by MessageWriter ` +
              `(${skippedEncodes} with non-ASCII strings not: MessageWriter truncates them)`);
}

main().catch((e) => {
  console.error(e.stack || String(e));
  process.exit(1);
});
