// Reads an MCAP file with @mcap/core's McapIndexedReader, the TypeScript reader that Foxglove and Lichtblick
// are built on (zstd chunks through @foxglove/wasm-zstd), and prints what it found as JSON on stdout:
//   node mcap_check.mjs FILE.mcap
// {channels: {topic: {messageEncoding, schemaName, schemaEncoding, count, firstJson?}}, messages, noSchema}
// tests/logtools/test_mcap.py compares it with the Python side.
import { McapIndexedReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";
import { open } from "node:fs/promises";

const [file] = process.argv.slice(2);
if (!file) {
  console.error("usage: node mcap_check.mjs FILE.mcap");
  process.exit(2);
}
await zstd.isLoaded;
const fh = await open(file, "r");
const readable = {
  size: async () => BigInt((await fh.stat()).size),
  read: async (offset, size) => {
    const buf = new Uint8Array(Number(size));
    const { bytesRead } = await fh.read(buf, 0, Number(size), Number(offset));
    if (bytesRead !== Number(size)) throw new Error(`short read at ${offset}`);
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => zstd.decompress(data, Number(size)) },
});
const out = { channels: {}, messages: 0, noSchema: 0, library: reader.header.library };
for (const [, ch] of reader.channelsById) {
  const s = reader.schemasById.get(ch.schemaId);
  out.channels[ch.topic] = { messageEncoding: ch.messageEncoding, schemaName: s?.name ?? null,
    schemaEncoding: s?.encoding ?? null, count: 0 };
}
const dec = new TextDecoder();
for await (const m of reader.readMessages()) {
  const ch = reader.channelsById.get(m.channelId);
  const c = out.channels[ch.topic];
  if (!reader.schemasById.has(ch.schemaId)) out.noSchema++;
  c.count++;
  out.messages++;
  if (ch.messageEncoding === "json" && c.firstJson === undefined) c.firstJson = JSON.parse(dec.decode(m.data));
}
await fh.close();
console.log(JSON.stringify(out));
