// node check.cjs FILE.mcap: read an MCAP file with @mcap/core, both ways Foxglove
// does (indexed and streamed, CRCs checked), parse every JSON message, print a
// JSON summary: profile, schemas by channel, message counts, time range, errors.
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const zstd = require("@foxglove/wasm-zstd");

async function main(path) {
  await zstd.isLoaded;
  const decompressHandlers = { zstd: (buf, size) => zstd.decompress(buf, Number(size)) };
  const bytes = fs.readFileSync(path);
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (off, len) => bytes.subarray(Number(off), Number(off + len)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const out = { profile: reader.header.profile, channels: {}, counts: {}, errors: [],
                start: null, end: null, streamed: 0 };
  for (const [id, ch] of reader.channelsById) {
    const s = reader.schemasById.get(ch.schemaId);
    out.channels[ch.topic] = { schema: s ? s.name : null, schemaEncoding: s ? s.encoding : null,
                               messageEncoding: ch.messageEncoding };
    out.counts[ch.topic] = 0;
  }
  const dec = new TextDecoder();
  for await (const m of reader.readMessages()) {
    const topic = reader.channelsById.get(m.channelId).topic;
    out.counts[topic] += 1;
    try { JSON.parse(dec.decode(m.data)); } catch (e) { out.errors.push(`${topic}: ${e}`); }
    const t = Number(m.logTime);
    out.start = out.start === null ? t : Math.min(out.start, t);
    out.end = out.end === null ? t : Math.max(out.end, t);
  }
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(bytes);
  for (let r; (r = stream.nextRecord()); ) if (r.type === "Message") out.streamed += 1;
  if (!stream.done()) out.errors.push("stream reader: file not complete");
  process.stdout.write(JSON.stringify(out) + "\n");
}
main(process.argv[2]).catch((e) => { process.stderr.write(`mcap check: ${e}\n`); process.exit(1); });
