// Reading an ffd recording in Node: every record of an MCAP file, its zstd chunks decompressed
// (@mcap/core's stream reader, fzstd for zstd).
import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";

/** Schemas, channels, messages (in file order), attachments and metadata of an MCAP file. */
export function readMcap(path) {
  const reader = new McapStreamReader({
    decompressHandlers: {
      zstd: (data, size) => {
        const out = decompress(data);
        if (BigInt(out.length) !== size) {
          throw new Error(`${path}: a zstd chunk decompressed to ${out.length} bytes, not ${size}`);
        }
        return out;
      },
    },
    validateCrcs: true,
  });
  reader.append(readFileSync(path));
  const file = { schemas: new Map(), channels: new Map(), messages: [], attachments: [], metadata: [] };
  for (let r; (r = reader.nextRecord()) !== undefined; ) {
    switch (r.type) {
      case "Schema":
        file.schemas.set(r.id, r);
        break;
      case "Channel":
        file.channels.set(r.id, r);
        break;
      case "Message":
        file.messages.push(r);
        break;
      case "Attachment":
        file.attachments.push(r);
        break;
      case "Metadata":
        file.metadata.push(r);
        break;
      default:
        break;
    }
  }
  if (!reader.done()) {
    throw new Error(`${path}: the file ends before its footer (an unfinished recording)`);
  }
  return file;
}

/** The messages of `topic`, decoded as JSON, with their log times (ns, bigint). */
export function jsonMessages(file, topic) {
  const ids = new Set([...file.channels.values()].filter((c) => c.topic === topic).map((c) => c.id));
  const text = new TextDecoder();
  return file.messages
    .filter((m) => ids.has(m.channelId))
    .map((m) => ({ logTime: m.logTime, value: JSON.parse(text.decode(m.data)) }));
}
