// An independent player: loads a glTF with three.js's GLTFLoader, plays
// one animation with an AnimationMixer and prints the world position of
// the given nodes at each given frame, as one JSON object.
//
//   node sample.mjs FILE ANIMATION_INDEX FPS FIRST LAST NODE[,NODE...]
import { readFile } from 'node:fs/promises';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

const [file, animation, fpsText, firstText, lastText, nodesText] = process.argv.slice(2);
const fps = Number(fpsText);
const nodes = nodesText.split(',').map(Number);
const bytes = await readFile(file);
const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);

// Node has no image decoder: textures are not what is checked here, so
// images resolve to an empty texture instead of failing the load.
const loader = new GLTFLoader();
loader.register((parser) => ({
  name: 'croquis_no_images',
  loadTexture: () => Promise.resolve(new THREE.Texture()),
}));
const gltf = await new Promise((resolve, reject) => loader.parse(data, '', resolve, reject));

const objectOfNode = new Map();
gltf.scene.traverse((object) => {
  const association = gltf.parser.associations.get(object);
  if (association && association.nodes !== undefined && !objectOfNode.has(association.nodes)) {
    objectOfNode.set(association.nodes, object);
  }
});
const clip = gltf.animations[Number(animation)];
if (!clip) {
  console.error(`no animation ${animation}: the file has ${gltf.animations.length}`);
  process.exit(2);
}
const mixer = new THREE.AnimationMixer(gltf.scene);
const action = mixer.clipAction(clip);
action.setLoop(THREE.LoopOnce, 1);
action.clampWhenFinished = true;
action.play();

const frames = [];
const positions = [];
const v = new THREE.Vector3();
for (let f = Number(firstText); f <= Number(lastText); f++) {
  mixer.setTime(f / fps);
  gltf.scene.updateMatrixWorld(true);
  frames.push(f);
  positions.push(nodes.map((n) => {
    const object = objectOfNode.get(n);
    if (!object) {
      console.error(`node ${n} is not in the scene`);
      process.exit(2);
    }
    object.getWorldPosition(v);
    return [v.x, v.y, v.z];
  }));
}
console.log(JSON.stringify({ frames, positions, duration: clip.duration }));
