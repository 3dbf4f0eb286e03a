// Decode every message of an MCAP file with Foxglove's TypeScript ROS 2 decoder (what Foxglove Studio
// uses): @mcap/core reads the records, @foxglove/rosmsg parses each ros2msg schema, and
// @foxglove/rosmsg2-serialization's MessageReader decodes the CDR bytes.
// Usage: node foxglove_decode.js FILE.mcap  -> prints one JSON object: per topic the decoded messages, and
// how many had bytes left over after the message.
const fs = require("fs");
const { McapStreamReader } = require("@mcap/core");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

const stream = new McapStreamReader({ validateCrcs: true });
stream.append(fs.readFileSync(process.argv[2]));
const schemas = new Map();
const channels = new Map();
const out = { topics: {}, trailing: {} };
for (let record; (record = stream.nextRecord()); ) {
  if (record.type === "Schema") {
    schemas.set(record.id, record);
  } else if (record.type === "Channel") {
    const schema = schemas.get(record.schemaId);
    const text = new TextDecoder().decode(schema.data);
    channels.set(record.id, { topic: record.topic, reader: new MessageReader(parse(text, { ros2: true })) });
    out.topics[record.topic] = out.topics[record.topic] || [];
    out.trailing[record.topic] = out.trailing[record.topic] || 0;
  } else if (record.type === "Message") {
    const channel = channels.get(record.channelId);
    out.topics[channel.topic].push(channel.reader.readMessage(record.data));
    if (channel.reader.lastReadHadTrailingBytes()) out.trailing[channel.topic] += 1;
  }
}
// 64-bit integers: a number when exact, else their decimal digits; typed arrays as plain arrays
const safe = (v) => v <= BigInt(Number.MAX_SAFE_INTEGER) && v >= -BigInt(Number.MAX_SAFE_INTEGER);
const plain = (key, value) =>
  typeof value === "bigint" ? (safe(value) ? Number(value) : value.toString())
    : ArrayBuffer.isView(value) ? Array.from(value, (v) => plain("", v)) : value;
process.stdout.write(JSON.stringify(out, plain));
