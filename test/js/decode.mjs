// Decode topics of an MCAP bag with Foxglove's own readers; print one JSON line per message.
// Usage: node decode.mjs FILE.mcap TOPIC... (bigints and typed arrays printed as numbers)
import { open } from 'node:fs/promises';
import { McapIndexedReader } from '@mcap/core';
import { parse } from '@foxglove/rosmsg';
import { MessageReader } from '@foxglove/rosmsg2-serialization';

const [file, ...topics] = process.argv.slice(2);
const handle = await open(file, 'r');
const { size } = await handle.stat();
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buffer = Buffer.alloc(Number(length));
    await handle.read(buffer, 0, Number(length), Number(offset));
    return new Uint8Array(buffer.buffer, buffer.byteOffset, buffer.length);
  },
};
const reader = await McapIndexedReader.Initialize({ readable });
const readers = new Map();
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  const definition = parse(new TextDecoder().decode(schema.data), { ros2: true });
  readers.set(channel.id, { topic: channel.topic, reader: new MessageReader(definition) });
}
const plain = (key, value) => (typeof value === 'bigint' ? Number(value)
  : ArrayBuffer.isView(value) ? Array.from(value) : value);
for await (const message of reader.readMessages({ topics })) {
  const { topic, reader: decode } = readers.get(message.channelId);
  const decoded = decode.readMessage(message.data);
  process.stdout.write(JSON.stringify({ topic, logTime: message.logTime, message: decoded },
    plain) + '\n');
}
await handle.close();
