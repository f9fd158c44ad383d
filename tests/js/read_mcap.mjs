// Reads an MCAP file with @mcap/core (the Foxglove team's TypeScript reader) and prints, as JSON,
// each channel's message count and schema, whether every JSON message decoded, and the first
// message of each JSON channel.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";
import lz4 from "@foxglove/wasm-lz4";

const path = process.argv[2];
await zstd.isLoaded;
await lz4.isLoaded;
const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await handle.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: {
    zstd: (data, size) => zstd.decompress(data, Number(size)),
    lz4: (data, size) => lz4.decompress(data, Number(size)),
  },
});
const out = { channels: {}, decodeErrors: 0 };
const decoder = new TextDecoder();
for (const ch of reader.channelsById.values()) {
  const schema = reader.schemasById.get(ch.schemaId);
  out.channels[ch.topic] = { count: 0, messageEncoding: ch.messageEncoding, schemaName: schema?.name,
    schemaEncoding: schema?.encoding, schema: schema?.encoding === "jsonschema" ? JSON.parse(decoder.decode(schema.data)) : null };
}
for await (const msg of reader.readMessages()) {
  const ch = reader.channelsById.get(msg.channelId);
  const entry = out.channels[ch.topic];
  entry.count += 1;
  if (ch.messageEncoding === "json") {
    try {
      const doc = JSON.parse(decoder.decode(msg.data));
      if (entry.first === undefined) entry.first = doc;
    } catch (e) {
      out.decodeErrors += 1;
    }
  }
}
await handle.close();
console.log(JSON.stringify(out));
