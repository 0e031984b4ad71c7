// The motion viewer: plays a .glb written by src.viz.export in every element
//   <div class="artigrasp-viewer" data-model="motion.glb" data-sequence="sequence.json"></div>
// of the page (data-sequence is optional: stage labels come from it, else from the file's own
// extras). Orbit with the mouse; play/pause, scrub and speed sit under the picture, the stage label on it.
// For scripted checks each viewer is also in window.artigraspViewers, with ready (a promise),
// seek(t), play(), pause(), frame() (a promise of the next drawn frame) and stageAt(t).
import {
  AnimationMixer, Box3, Clock, Color, DirectionalLight, HemisphereLight, PerspectiveCamera, Scene, Vector3,
  WebGLRenderer,
} from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const SPEEDS = [0.1, 0.25, 0.5, 1, 2];
const STYLE = `
.artigrasp-viewer { margin: 1em 0; border: 1px solid #d0d4da; border-radius: 4px; overflow: hidden; background: #f4f5f7; }
.artigrasp-viewer .av-canvas { position: relative; width: 100%; aspect-ratio: 16 / 10; }
.artigrasp-viewer canvas { display: block; width: 100%; height: 100%; touch-action: none; }
.artigrasp-viewer .av-stage { position: absolute; left: 0.6em; top: 0.5em; font: 600 0.8rem/1.3 sans-serif;
  color: #222; background: rgba(255,255,255,0.8); padding: 0.15em 0.5em; border-radius: 3px; }
.artigrasp-viewer .av-message { position: absolute; inset: 0; display: flex; align-items: center; justify-content: center;
  font: 0.8rem sans-serif; color: #555; padding: 1em; text-align: center; }
.artigrasp-viewer .av-bar { display: flex; gap: 0.6em; align-items: center; padding: 0.4em 0.6em; background: #fff;
  border-top: 1px solid #d0d4da; font: 0.75rem sans-serif; }
.artigrasp-viewer .av-bar input[type=range] { flex: 1; min-width: 4em; }
.artigrasp-viewer .av-bar button { min-width: 4.5em; font: inherit; padding: 0.2em 0.5em; cursor: pointer; }
.artigrasp-viewer .av-time { font-variant-numeric: tabular-nums; white-space: nowrap; }
`;

function element(tag, attrs = {}, parent = null) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key === 'text') node.textContent = value;
    else node.setAttribute(key, value);
  }
  if (parent) parent.appendChild(node);
  return node;
}

// The stage shown at `step` of a chain: its segment's object and, where the segment lists them,
// the stage whose steps hold it (step 0 of a segment is the state at reset, as in src.viz.motion_figures).
export function stageAt(segments, step, fallback = '') {
  const segment = segments.find((s) => step >= s.start_step && step < s.start_step + s.steps) ?? segments[segments.length - 1];
  if (!segment) return fallback;
  let offset = step - segment.start_step - 1;
  for (const [stage, count] of Object.entries(segment.stage_steps ?? {})) {
    if (offset < count) return `${segment.object} · ${stage}`;
    offset -= count;
  }
  return fallback ? `${segment.object} · ${fallback}` : segment.object;
}

class Viewer {
  constructor(root) {
    this.root = root;
    this.playing = true;
    this.speed = 1;
    this.time = 0;
    this.duration = 0;
    this.waiting = [];
    this.build();
    this.ready = this.load().catch((error) => {
      this.message.textContent = `The motion could not be shown: ${error.message}`;
      this.message.style.display = '';
      console.error(`artigrasp viewer (${root.dataset.model}):`, error);
      throw error;
    });
  }

  build() {
    const root = this.root;
    const holder = element('div', { class: 'av-canvas' }, root);
    this.holder = holder;
    this.stage = element('div', { class: 'av-stage', text: '' }, holder);
    this.message = element('div', { class: 'av-message', text: 'loading the motion…' }, holder);
    const bar = element('div', { class: 'av-bar' }, root);
    this.button = element('button', { type: 'button', text: 'Pause', 'aria-label': 'play or pause' }, bar);
    this.slider = element('input', { type: 'range', min: '0', max: '0', step: '0.01', value: '0', 'aria-label': 'time' }, bar);
    this.clockText = element('span', { class: 'av-time', text: '0.00 s' }, bar);
    const speed = element('select', { 'aria-label': 'speed' }, bar);
    for (const s of SPEEDS) element('option', { value: String(s), text: `${s}×` }, speed);
    speed.value = '1';
    this.button.addEventListener('click', () => (this.playing ? this.pause() : this.play()));
    this.slider.addEventListener('input', () => this.seek(Number(this.slider.value)));
    speed.addEventListener('change', () => { this.speed = Number(speed.value); });
  }

  async load() {
    const url = this.root.dataset.model;
    if (!url) throw new Error('the element has no data-model (the .glb to show)');
    const renderer = new WebGLRenderer({ antialias: true });
    renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.holder.insertBefore(renderer.domElement, this.stage);
    this.renderer = renderer;
    const [gltf, sequence] = await Promise.all([
      new GLTFLoader().loadAsync(url),
      this.root.dataset.sequence ? fetch(this.root.dataset.sequence).then((r) => {
        if (!r.ok) throw new Error(`${this.root.dataset.sequence}: HTTP ${r.status}`);
        return r.json();
      }) : Promise.resolve(null),
    ]);
    const info = gltf.scene.userData.artigrasp ?? {};
    this.segments = sequence?.segments ?? info.segments ?? [];
    this.protocol = info.protocol ?? '';
    this.dt = info.dt ?? 0.01;

    const scene = new Scene();
    scene.background = new Color(0xf4f5f7);
    scene.add(new HemisphereLight(0xffffff, 0x8d8d8d, 2.2));
    const sun = new DirectionalLight(0xffffff, 2.0);
    sun.position.set(0.6, 2.0, 1.0);
    scene.add(sun);
    scene.add(gltf.scene);
    this.scene = scene;

    const clip = gltf.animations[0];
    this.mixer = new AnimationMixer(gltf.scene);
    if (clip) {
      this.action = this.mixer.clipAction(clip);
      this.action.play();
      this.duration = clip.duration;
    }
    this.slider.max = String(this.duration);
    this.slider.step = String(this.dt);

    const camera = new PerspectiveCamera(50, 16 / 10, 0.01, 50);
    const controls = new OrbitControls(camera, renderer.domElement);
    const view = info.camera;
    if (view) {
      camera.position.fromArray(view.eye);
      controls.target.fromArray(view.target);
    } else {  // any other glTF file: look at all of it
      const box = new Box3().setFromObject(gltf.scene);
      const centre = box.getCenter(new Vector3());
      const size = box.getSize(new Vector3()).length();
      camera.position.copy(centre).add(new Vector3(0.6, 0.5, 0.8).multiplyScalar(size));
      controls.target.copy(centre);
    }
    controls.update();
    controls.addEventListener('change', () => this.draw());
    this.camera = camera;
    this.controls = controls;

    new ResizeObserver(() => this.resize()).observe(this.holder);
    this.resize();
    this.message.style.display = 'none';
    this.seek(0);
    const clock = new Clock();
    renderer.setAnimationLoop(() => {  // paused, a frame is drawn only when something changes
      const delta = Math.min(clock.getDelta(), 0.1);
      if (this.playing && this.duration > 0) this.seek((this.time + delta * this.speed) % this.duration);
    });
    return this;
  }

  resize() {
    const { clientWidth: width, clientHeight: height } = this.holder;
    if (!width || !height) return;
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.draw();
  }

  stageAt(t) {
    return stageAt(this.segments, Math.round(t / this.dt), this.protocol);
  }

  seek(t) {
    this.time = Math.max(0, Math.min(t, this.duration));
    if (this.action) {
      this.action.time = this.time;
      this.mixer.update(0);
    }
    this.slider.value = String(this.time);
    this.clockText.textContent = `${this.time.toFixed(2)} / ${this.duration.toFixed(2)} s`;
    this.stage.textContent = this.stageAt(this.time);
    this.draw();
  }

  play() {
    this.playing = true;
    this.button.textContent = 'Pause';
  }

  pause() {
    this.playing = false;
    this.button.textContent = 'Play';
  }

  draw() {
    if (!this.camera) return;
    this.renderer.render(this.scene, this.camera);
    const waiting = this.waiting;
    this.waiting = [];
    waiting.forEach((resolve) => resolve());
  }

  // resolves once a frame has been drawn after the call (scripted checks take a screenshot then)
  frame() {
    return new Promise((resolve) => {
      this.waiting.push(resolve);
      requestAnimationFrame(() => this.draw());
    });
  }
}

function start() {
  if (!document.getElementById('artigrasp-viewer-style')) {
    element('style', { id: 'artigrasp-viewer-style', text: STYLE }, document.head);
  }
  window.artigraspViewers = Array.from(document.querySelectorAll('.artigrasp-viewer')).map((root) => new Viewer(root));
}

if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start);
else start();
