// Checks the Foxglove channels of an ffd recording against the official JSON schemas of
// @foxglove/schemas (the npm package, version pinned in package.json):
//
//   node tools/foxglove/validate.mjs RECORDING.mcap [--layout docs/foxglove-layout.json]
//
// - every message on a channel whose schema is a foxglove.* schema validates against the
//   package's schema of that name (ajv, JSON Schema draft 2020-12 as the package writes it);
// - the schema in the file, and ffd's embedded copy in crates/ffd/schemas/, are the package's;
// - /robot_description carries the URDF attachment's text, and every link of that URDF has a
//   frame transform;
// - with --layout: every topic the layout names is in the recording.
//
// Prints one line per channel and exits 0, or names the first failures and exits 1.
import { readFileSync } from "node:fs";
import Ajv2020 from "ajv/dist/2020.js";
import * as schemas from "@foxglove/schemas/jsonschema.js";
import { RECORDED, schemaDir, schemaText } from "./export-schemas.mjs";
import { jsonMessages, readMcap } from "./mcap.mjs";

const args = process.argv.slice(2);
const layoutAt = args.indexOf("--layout");
const layoutPath = layoutAt >= 0 ? args.splice(layoutAt, 2)[1] : undefined;
if (args.length !== 1) {
  console.error("usage: node tools/foxglove/validate.mjs RECORDING.mcap [--layout LAYOUT.json]");
  process.exit(2);
}
const path = args[0];
const failures = [];
const fail = (what) => {
  failures.push(what);
};

// ffd's embedded copies are the package's.
for (const name of RECORDED) {
  const embedded = readFileSync(`${schemaDir}foxglove.${name}.json`, "utf8");
  if (embedded !== schemaText(name)) {
    fail(`crates/ffd/schemas/foxglove.${name}.json differs from @foxglove/schemas: run node tools/foxglove/export-schemas.mjs`);
  }
}

const file = readMcap(path);
const ajv = new Ajv2020({ strict: false, allErrors: false });
const validators = new Map();
const validator = (name) => {
  if (!validators.has(name)) {
    const short = name.replace(/^foxglove\./, "");
    const schema = schemas[short];
    if (schema === undefined) {
      throw new Error(`${path}: schema ${name} is not in @foxglove/schemas`);
    }
    validators.set(name, ajv.compile(schema));
  }
  return validators.get(name);
};

let checked = 0;
for (const channel of file.channels.values()) {
  const schema = file.schemas.get(channel.schemaId);
  if (schema === undefined || !schema.name.startsWith("foxglove.")) {
    continue;
  }
  if (channel.messageEncoding !== "json" || schema.encoding !== "jsonschema") {
    fail(`${channel.topic}: encoding ${channel.messageEncoding}/${schema.encoding}, not json/jsonschema`);
    continue;
  }
  const inFile = JSON.parse(new TextDecoder().decode(schema.data));
  if (JSON.stringify(inFile) !== JSON.stringify(schemas[schema.name.replace(/^foxglove\./, "")])) {
    fail(`${channel.topic}: the file's schema ${schema.name} is not @foxglove/schemas'`);
  }
  const validate = validator(schema.name);
  const messages = jsonMessages(file, channel.topic);
  let bad = 0;
  for (const m of messages) {
    if (!validate(m.value)) {
      bad += 1;
      if (bad <= 3) {
        fail(`${channel.topic} at ${m.logTime} ns: ${ajv.errorsText(validate.errors)}`);
      }
    }
  }
  if (messages.length === 0) {
    fail(`${channel.topic}: no messages`);
  }
  checked += messages.length;
  console.log(`${channel.topic}: ${messages.length} ${schema.name} messages, ${bad} invalid`);
}

// The check can fail: a transform without its rotation, an arrow without its colour.
const tf = jsonMessages(file, "/tf")[0];
const scene = jsonMessages(file, "/hand/scene").find((m) => m.value.entities[0].arrows.length > 0);
if (tf !== undefined) {
  const broken = structuredClone(tf.value);
  delete broken.transforms[0].rotation;
  if (validator("foxglove.FrameTransforms")(broken)) {
    fail("the validator accepts a transform without a rotation");
  }
}
if (scene !== undefined) {
  const broken = structuredClone(scene.value);
  delete broken.entities[0].arrows[0].color;
  if (validator("foxglove.SceneUpdate")(broken)) {
    fail("the validator accepts an arrow without a colour");
  }
} else {
  fail("/hand/scene has no force arrow");
}

// The URDF: attachment, /robot_description, a transform for every link.
const urdf = file.attachments.find((a) => a.name === "hand.urdf");
const description = jsonMessages(file, "/robot_description");
if (urdf === undefined) {
  fail("no hand.urdf attachment");
} else {
  const text = new TextDecoder().decode(urdf.data);
  if (description.length === 0 || description.some((d) => d.value.data !== text)) {
    fail("/robot_description does not carry the hand.urdf attachment's text");
  }
  const links = [...text.matchAll(/<link\s+name="([^"]+)"/g)].map((m) => m[1]);
  const children = new Set(
    jsonMessages(file, "/tf").flatMap((m) => m.value.transforms.map((t) => t.child_frame_id)),
  );
  const root = "hand";
  const missing = links.filter((l) => l !== root && !children.has(l));
  if (missing.length > 0) {
    fail(`/tf has no transform for the links ${missing.join(", ")}`);
  }
  console.log(`hand.urdf: ${links.length} links, all with frame transforms: ${missing.length === 0}`);
}

if (layoutPath !== undefined) {
  const layout = readFileSync(layoutPath, "utf8");
  const topics = new Set([...file.channels.values()].map((c) => c.topic));
  const named = new Set([...layout.matchAll(/"(\/[a-z_/]+)(?:\.[^"]*)?"/g)].map((m) => m[1]));
  for (const t of named) {
    if (!topics.has(t)) {
      fail(`${layoutPath} names ${t}, which the recording has not`);
    }
  }
  console.log(`${layoutPath}: ${named.size} topics, all in the recording: ${[...named].every((t) => topics.has(t))}`);
}

if (failures.length > 0) {
  for (const f of failures) {
    console.error(`FAIL ${f}`);
  }
  process.exit(1);
}
console.log(`ok: ${checked} Foxglove messages valid against @foxglove/schemas`);
