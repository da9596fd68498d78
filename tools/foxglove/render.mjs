// Renders one moment of an ffd recording in 3D, from the recorded data alone, to a PNG:
//
//   node tools/foxglove/render.mjs RECORDING.mcap OUT.png [--hold-s 3] [--chromium PATH]
//
// What it draws is what Foxglove's 3D panel draws from the same channels: the links of the
// URDF attachment (its visual boxes and cylinders, their materials) placed by the /tf message
// of that moment, the part's STL model (/part/scene) in its frame, and /hand/scene's force
// arrows (estimated blue, reference orange), planned contacts (green) and friction cones.
// The moment: --hold-s seconds after the grasp reached Hold (default 3). The page is built
// with three.js, served on 127.0.0.1 and photographed by headless Chromium (SwiftShader GL).
import { spawn } from "node:child_process";
import { createServer } from "node:http";
import { readFileSync, mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { fileURLToPath } from "node:url";
import { jsonMessages, readMcap } from "./mcap.mjs";

const args = process.argv.slice(2);
const option = (name, fallback) => {
  const at = args.indexOf(name);
  return at >= 0 ? args.splice(at, 2)[1] : fallback;
};
const holdS = Number(option("--hold-s", "3"));
const chromium = option("--chromium", process.env.CHROMIUM ?? "chromium");
if (args.length !== 2 || !Number.isFinite(holdS)) {
  console.error("usage: node tools/foxglove/render.mjs RECORDING.mcap OUT.png [--hold-s S] [--chromium PATH]");
  process.exit(2);
}
const [recording, out] = args;
const file = readMcap(recording);

// The moment.
const hold = jsonMessages(file, "/hand/phase").find((m) => m.value.phase === "hold");
if (hold === undefined) {
  console.error(`${recording}: the grasp never reached Hold`);
  process.exit(1);
}
const at = hold.logTime + BigInt(Math.round(holdS * 1e9));
const lastBefore = (topic) => {
  const ms = jsonMessages(file, topic).filter((m) => m.logTime <= at);
  if (ms.length === 0) {
    console.error(`${recording}: no ${topic} message before the moment`);
    process.exit(1);
  }
  return ms[ms.length - 1];
};
const tf = lastBefore("/tf");
const scene = lastBefore("/hand/scene").value;
const part = lastBefore("/part/scene").value;

// Poses in the hand frame, composed from /tf.
const mul = (a, b) => {
  // Quaternion product and point transform: a ∘ b.
  const [ax, ay, az, aw] = a.q;
  const [bx, by, bz, bw] = b.q;
  const q = [
    aw * bx + ax * bw + ay * bz - az * by,
    aw * by - ax * bz + ay * bw + az * bx,
    aw * bz + ax * by - ay * bx + az * bw,
    aw * bw - ax * bx - ay * by - az * bz,
  ];
  return { p: add(a.p, rotate(a.q, b.p)), q };
};
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const rotate = ([x, y, z, w], v) => {
  // v + 2w(u×v) + 2u×(u×v)
  const u = [x, y, z];
  const c1 = cross(u, v);
  const c2 = cross(u, c1);
  return [v[0] + 2 * (w * c1[0] + c2[0]), v[1] + 2 * (w * c1[1] + c2[1]), v[2] + 2 * (w * c1[2] + c2[2])];
};
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const fromPose = (p) => ({ p: [p.position.x, p.position.y, p.position.z], q: [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w] });
const rpyQuat = (r, p, y) => {
  // URDF rpy: Rz(y)·Ry(p)·Rx(r).
  const [cr, sr, cp, sp, cy, sy] = [Math.cos(r / 2), Math.sin(r / 2), Math.cos(p / 2), Math.sin(p / 2), Math.cos(y / 2), Math.sin(y / 2)];
  return [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy];
};

const poses = new Map([["hand", { p: [0, 0, 0], q: [0, 0, 0, 1] }]]);
const transforms = tf.value.transforms;
for (let placed = -1; placed !== poses.size; ) {
  placed = poses.size;
  for (const t of transforms) {
    const parent = poses.get(t.parent_frame_id);
    if (parent !== undefined && !poses.has(t.child_frame_id)) {
      const r = t.rotation;
      poses.set(t.child_frame_id, mul(parent, { p: [t.translation.x, t.translation.y, t.translation.z], q: [r.x, r.y, r.z, r.w] }));
    }
  }
}

// The URDF's visuals.
const urdf = new TextDecoder().decode(file.attachments.find((a) => a.name === "hand.urdf").data);
const attr = (tag, name) => tag.match(new RegExp(`${name}="([^"]*)"`))?.[1];
const nums = (s) => s.trim().split(/\s+/).map(Number);
const materials = new Map();
for (const m of urdf.matchAll(/<material\s+name="([^"]+)">\s*<color\s+rgba="([^"]+)"/g)) {
  materials.set(m[1], nums(m[2]));
}
const items = [];
for (const link of urdf.matchAll(/<link\s+name="([^"]+)"[^>]*>([\s\S]*?)<\/link>/g)) {
  const pose = poses.get(link[1]);
  if (pose === undefined) continue;
  for (const visual of link[2].matchAll(/<visual[^>]*>([\s\S]*?)<\/visual>/g)) {
    const body = visual[1];
    const origin = body.match(/<origin[^>]*>/)?.[0] ?? "";
    const xyz = nums(attr(origin, "xyz") ?? "0 0 0");
    const rpy = nums(attr(origin, "rpy") ?? "0 0 0");
    const local = { p: xyz, q: rpyQuat(...rpy) };
    const world = mul(pose, local);
    const material = body.match(/<material\s+name="([^"]+)"/)?.[1];
    const inline = body.match(/<color\s+rgba="([^"]+)"/)?.[1];
    const rgba = inline ? nums(inline) : materials.get(material) ?? [0.7, 0.7, 0.7, 1];
    const box = body.match(/<box\s+size="([^"]+)"/);
    const cylinder = body.match(/<cylinder[^>]*>/);
    const sphere = body.match(/<sphere[^>]*>/);
    if (box) items.push({ kind: "box", pose: world, size: nums(box[1]), rgba });
    else if (cylinder) items.push({ kind: "cylinder", pose: world, radius: Number(attr(cylinder[0], "radius")), length: Number(attr(cylinder[0], "length")), rgba });
    else if (sphere) items.push({ kind: "sphere", pose: world, radius: Number(attr(sphere[0], "radius")), rgba });
  }
}

// The part, the forces, the contacts, the cones.
const rgbaOf = (c) => [c.r, c.g, c.b, c.a];
for (const e of part.entities) {
  const frame = poses.get(e.frame_id);
  for (const m of e.models) {
    items.push({ kind: "stl", pose: mul(frame, fromPose(m.pose)), data: m.data, rgba: rgbaOf(m.color) });
  }
}
for (const e of scene.entities) {
  const frame = poses.get(e.frame_id);
  for (const a of e.arrows) {
    items.push({ kind: "arrow", pose: mul(frame, fromPose(a.pose)), shaft: a.shaft_length, shaftD: a.shaft_diameter, head: a.head_length, headD: a.head_diameter, rgba: rgbaOf(a.color) });
  }
  for (const s of e.spheres) {
    items.push({ kind: "sphere", pose: mul(frame, fromPose(s.pose)), radius: s.size.x / 2, rgba: rgbaOf(s.color) });
  }
  for (const c of e.cylinders) {
    items.push({ kind: "cone", pose: mul(frame, fromPose(c.pose)), radius: c.size.x / 2, length: c.size.z, bottom: c.bottom_scale, top: c.top_scale, rgba: rgbaOf(c.color) });
  }
}
const target = poses.get("part")?.p ?? [0, 0.17, 0];
const phase = hold.value.phase;
const caption = `${recording.split("/").pop()} · ${holdS} s into ${phase} · ffd's /tf, /hand/scene, /part/scene`;

const page = `<!doctype html><html><head><meta charset="utf-8"><style>
html,body{margin:0;background:#f4f5f7;font:14px sans-serif} #c{position:absolute;left:12px;bottom:10px;color:#333}
</style></head><body><div id="c"></div><script type="module">
import * as THREE from "/three/three.module.js";
const scene = ${JSON.stringify({ items, target, caption })};
document.getElementById("c").textContent = scene.caption;
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setSize(innerWidth, innerHeight);
document.body.appendChild(renderer.domElement);
const world = new THREE.Scene();
world.background = new THREE.Color(0xf4f5f7);
world.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(0.4, -0.8, 0.6);
world.add(sun);
const mat = (c) => new THREE.MeshStandardMaterial({ color: new THREE.Color(c[0], c[1], c[2]), transparent: c[3] < 1, opacity: c[3], roughness: 0.6, metalness: 0.1, side: THREE.DoubleSide, depthWrite: c[3] >= 1 });
const place = (o, pose) => { o.position.set(...pose.p); o.quaternion.set(...pose.q); world.add(o); return o; };
const zUp = new THREE.Matrix4().makeRotationX(Math.PI / 2); // three's cylinders lie along y, URDF's and Foxglove's along z
for (const it of scene.items) {
  if (it.kind === "box") place(new THREE.Mesh(new THREE.BoxGeometry(...it.size), mat(it.rgba)), it.pose);
  else if (it.kind === "sphere") place(new THREE.Mesh(new THREE.SphereGeometry(it.radius, 24, 16), mat(it.rgba)), it.pose);
  else if (it.kind === "cylinder") place(new THREE.Mesh(new THREE.CylinderGeometry(it.radius, it.radius, it.length, 32).applyMatrix4(zUp), mat(it.rgba)), it.pose);
  else if (it.kind === "cone") place(new THREE.Mesh(new THREE.CylinderGeometry(it.radius * it.top, it.radius * it.bottom, it.length, 32, 1, true).applyMatrix4(zUp), mat(it.rgba)), it.pose);
  else if (it.kind === "arrow") {
    const g = new THREE.Group();
    const shaft = new THREE.Mesh(new THREE.CylinderGeometry(it.shaftD / 2, it.shaftD / 2, it.shaft, 16), mat(it.rgba));
    shaft.rotation.z = -Math.PI / 2; shaft.position.x = it.shaft / 2; g.add(shaft);
    const head = new THREE.Mesh(new THREE.ConeGeometry(it.headD / 2, it.head, 16), mat(it.rgba));
    head.rotation.z = -Math.PI / 2; head.position.x = it.shaft + it.head / 2; g.add(head);
    place(g, it.pose);
  } else if (it.kind === "stl") {
    const bytes = Uint8Array.from(atob(it.data), (ch) => ch.charCodeAt(0));
    const view = new DataView(bytes.buffer);
    const n = view.getUint32(80, true);
    const positions = new Float32Array(n * 9);
    for (let i = 0; i < n; i++) for (let k = 0; k < 9; k++) positions[i * 9 + k] = view.getFloat32(84 + i * 50 + 12 + k * 4, true);
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
    geometry.computeVertexNormals();
    place(new THREE.Mesh(geometry, mat(it.rgba)), it.pose);
  }
}
const camera = new THREE.PerspectiveCamera(38, innerWidth / innerHeight, 0.005, 10);
camera.up.set(0, -1, 0); // gravity is +y in the hand frame: the hand above, the part below
const t = new THREE.Vector3(...scene.target);
// From the front, a little above: the palm at the top of the picture, the part at the bottom.
camera.position.set(t.x + 0.42, t.y * 0.5 - 0.16, t.z + 0.5);
camera.lookAt(t.x, t.y * 0.55, t.z);
renderer.render(world, camera);
document.title = "rendered";
</script></body></html>`;

// Serve the page and three.js, photograph it.
const threeDir = fileURLToPath(new URL("./node_modules/three/build/", import.meta.url));
const server = createServer((req, res) => {
  if (req.url === "/" || req.url === "/index.html") {
    res.writeHead(200, { "content-type": "text/html" }).end(page);
  } else if (req.url.startsWith("/three/") && /^[a-z.]+$/.test(req.url.slice(7))) {
    try {
      res.writeHead(200, { "content-type": "text/javascript" }).end(readFileSync(join(threeDir, req.url.slice(7))));
    } catch {
      res.writeHead(404).end();
    }
  } else {
    res.writeHead(404).end();
  }
});
await new Promise((resolve) => server.listen(0, "127.0.0.1", resolve));
const url = `http://127.0.0.1:${server.address().port}/`;
const profile = mkdtempSync(join(tmpdir(), "ffhand-render-"));
const shot = await new Promise((resolve) => {
  // Chromium runs while this process serves the page: spawned, not run to its end.
  {
    const c = spawn(chromium, [
      "--headless", "--no-sandbox", "--disable-gpu-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
      "--hide-scrollbars", `--user-data-dir=${profile}`, "--window-size=1280,800", "--virtual-time-budget=15000",
      `--screenshot=${out}`, url,
    ], { stdio: ["ignore", "ignore", "pipe"] });
    let err = "";
    c.stderr.on("data", (d) => { err += d; });
    c.on("error", (e) => resolve({ status: null, err: e.message }));
    c.on("close", (status) => resolve({ status, err }));
  }
});
server.close();
rmSync(profile, { recursive: true, force: true });
if (shot.status !== 0) {
  console.error(`${chromium}: ${shot.err.trim().split("\n").slice(-3).join(" | ")}`);
  process.exit(1);
}
console.log(`${out}: ${items.length} things drawn from ${recording} at ${holdS} s into Hold`);
