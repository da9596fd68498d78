// Writes the official JSON schemas of the Foxglove messages ffd records (from the npm package
// @foxglove/schemas, pinned in package.json) into crates/ffd/schemas/, where ffd embeds them.
// Run after changing the pinned version; validate.mjs fails while the copies differ.
import { writeFileSync } from "node:fs";
import { fileURLToPath } from "node:url";
import * as schemas from "@foxglove/schemas/jsonschema.js";

export const RECORDED = ["FrameTransforms", "SceneUpdate"];
export const schemaDir = fileURLToPath(new URL("../../crates/ffd/schemas/", import.meta.url));

export function schemaText(name) {
  return JSON.stringify(schemas[name], null, 2) + "\n";
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  for (const name of RECORDED) {
    writeFileSync(`${schemaDir}foxglove.${name}.json`, schemaText(name));
    console.log(`wrote ${schemaDir}foxglove.${name}.json`);
  }
}
