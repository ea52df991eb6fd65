// Joint world positions of a BVH file as three.js's BVHLoader reads it (an independent reader for the
// tests: tests/bvh_readers.rs). Usage: node bvh-fk-three.mjs FILE.bvh [STEP]
// Prints JSON {"joints": [names], "frames": [frame indices], "positions": [[[x, y, z], ...], ...]} in the
// file's units, for every STEP-th frame (default 1). End sites are left out.
import { readFileSync } from 'node:fs';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';

const [file, stepArg] = process.argv.slice(2);
if (!file) {
  console.error('usage: node bvh-fk-three.mjs FILE.bvh [STEP]');
  process.exit(2);
}
const step = Math.max(1, Number.parseInt(stepArg ?? '1', 10) || 1);
const { skeleton, clip } = new BVHLoader().parse(readFileSync(file, 'utf8'));
const bones = skeleton.bones.filter((b) => b.name !== 'ENDSITE');
const byName = new Map(bones.map((b) => [b.name, b]));
const tracks = clip.tracks.map((t) => {
  const [name, property] = t.name.split('.');
  return { bone: byName.get(name), property, values: t.values, count: t.times.length };
});
const frameCount = Math.max(...tracks.map((t) => t.count));
const root = skeleton.bones[0];
const frames = [];
const positions = [];
for (let f = 0; f < frameCount; f += step) {
  // Key f of every track: what the animation mixer plays at that key's time.
  for (const t of tracks) {
    if (!t.bone) continue;
    if (t.property === 'position') t.bone.position.fromArray(t.values, 3 * f);
    else if (t.property === 'quaternion') t.bone.quaternion.fromArray(t.values, 4 * f);
  }
  root.updateMatrixWorld(true);
  frames.push(f);
  positions.push(bones.map((b) => {
    const e = b.matrixWorld.elements;
    return [e[12], e[13], e[14]];
  }));
}
process.stdout.write(JSON.stringify({ joints: bones.map((b) => b.name), frames, positions }));
