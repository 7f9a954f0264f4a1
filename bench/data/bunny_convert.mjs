// bunny_convert.mjs — writes the npm `bunny` package (the low-resolution Stanford bunny as
// JS arrays: positions, cells) as bench/data/bunny.obj and bench/data/bunny.glb, so that
// every tool in bench/ reads the same mesh: primshade and f3d read either, model-viewer
// and Blender's glTF importer read the GLB. The GLB carries smooth vertex normals
// (area-weighted face normals, as an importer would generate for the OBJ), so that every
// viewer shades the same surface. usage: node bench/data/bunny_convert.mjs [PATH_TO_bunny]
import { createRequire } from 'node:module';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const where = process.argv[2] || process.env.PS_BUNNY_JS || path.join(here, '../../tests/web/node_modules/bunny');
const { positions, cells } = createRequire(import.meta.url)(path.resolve(where));

const obj = [`# Stanford bunny (low resolution) from the npm package "bunny": ${positions.length} vertices, ${cells.length} triangles`];
for (const p of positions) obj.push(`v ${p[0]} ${p[1]} ${p[2]}`);
for (const c of cells) obj.push(`f ${c[0] + 1} ${c[1] + 1} ${c[2] + 1}`);
fs.writeFileSync(path.join(here, 'bunny.obj'), obj.join('\n') + '\n');

// glTF 2.0 binary: one mesh, POSITION + NORMAL (float32), uint32 indices.
const nv = positions.length, nt = cells.length;
const pos = new Float32Array(nv * 3), nrm = new Float32Array(nv * 3), idx = new Uint32Array(nt * 3);
positions.forEach((p, i) => pos.set(p, 3 * i));
cells.forEach((c, i) => idx.set(c, 3 * i));
for (const [a, b, c] of cells) {
  const e1 = [0, 1, 2].map((k) => pos[3 * b + k] - pos[3 * a + k]);
  const e2 = [0, 1, 2].map((k) => pos[3 * c + k] - pos[3 * a + k]);
  const n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
  for (const v of [a, b, c]) for (let k = 0; k < 3; k++) nrm[3 * v + k] += n[k];
}
for (let i = 0; i < nv; i++) {
  const l = Math.hypot(nrm[3 * i], nrm[3 * i + 1], nrm[3 * i + 2]) || 1;
  for (let k = 0; k < 3; k++) nrm[3 * i + k] /= l;
}
const min = [0, 1, 2].map((k) => Math.min(...positions.map((p) => p[k])));
const max = [0, 1, 2].map((k) => Math.max(...positions.map((p) => p[k])));
const bin = Buffer.concat([Buffer.from(pos.buffer), Buffer.from(nrm.buffer), Buffer.from(idx.buffer)]);
const gltf = {
  asset: { version: '2.0', generator: 'primshade bench/data/bunny_convert.mjs' },
  scene: 0, scenes: [{ nodes: [0] }], nodes: [{ mesh: 0, name: 'bunny' }],
  meshes: [{ name: 'bunny', primitives: [{ attributes: { POSITION: 0, NORMAL: 1 }, indices: 2, material: 0 }] }],
  materials: [{ name: 'grey', pbrMetallicRoughness: { baseColorFactor: [0.8, 0.8, 0.8, 1], metallicFactor: 0, roughnessFactor: 0.6 } }],
  buffers: [{ byteLength: bin.length }],
  bufferViews: [
    { buffer: 0, byteOffset: 0, byteLength: pos.byteLength, target: 34962 },
    { buffer: 0, byteOffset: pos.byteLength, byteLength: nrm.byteLength, target: 34962 },
    { buffer: 0, byteOffset: pos.byteLength + nrm.byteLength, byteLength: idx.byteLength, target: 34963 },
  ],
  accessors: [
    { bufferView: 0, componentType: 5126, count: nv, type: 'VEC3', min, max },
    { bufferView: 1, componentType: 5126, count: nv, type: 'VEC3' },
    { bufferView: 2, componentType: 5125, count: nt * 3, type: 'SCALAR' },
  ],
};
let json = Buffer.from(JSON.stringify(gltf));
json = Buffer.concat([json, Buffer.alloc((4 - (json.length % 4)) % 4, 0x20)]);
const chunk = (type, data) => {
  const h = Buffer.alloc(8);
  h.writeUInt32LE(data.length, 0);
  h.write(type, 4, 'latin1');
  return Buffer.concat([h, data]);
};
const body = Buffer.concat([chunk('JSON', json), chunk('BIN\0', bin)]);
const head = Buffer.alloc(12);
head.write('glTF', 0, 'latin1');
head.writeUInt32LE(2, 4);
head.writeUInt32LE(12 + body.length, 8);
fs.writeFileSync(path.join(here, 'bunny.glb'), Buffer.concat([head, body]));
console.log(`bench/data: bunny.obj and bunny.glb, ${nv} vertices, ${nt} triangles`);
