// The 3D view of a finished job: its preview.ply (the input cloud with its normals, colored
// by direction, optionally with short normal glyphs, and the denoised cloud over it or
// beside it) and its mesh, with orbit controls (mouse, touch, and arrow keys to pan).

import * as THREE from 'three';
import { OrbitControls } from './OrbitControls.js';
import { PLYLoader } from './PLYLoader.js';
import { bytes, el } from './dom.js';

/** Meshes bigger than this are offered as a download, not drawn. */
const MAX_MESH_BYTES = 64e6;
const BACKGROUND = 0x10151c;

/** The normal `n` as a color: each axis from [-1, 1] to [0, 1]. */
export function directionColor(n) {
  return [0.5 + 0.5 * n[0], 0.5 + 0.5 * n[1], 0.5 + 0.5 * n[2]];
}

/** Splits preview.ply's geometry by its `layer` attribute: [input, denoised]. */
function layers(geometry) {
  const position = geometry.getAttribute('position');
  const normal = geometry.getAttribute('normal');
  const layer = geometry.getAttribute('layer');
  const parts = [[], []];
  for (let i = 0; i < position.count; i += 1) parts[layer ? layer.getX(i) : 0]?.push(i);
  return parts.map((indices) => {
    const p = new Float32Array(indices.length * 3);
    const n = new Float32Array(indices.length * 3);
    const c = new Float32Array(indices.length * 3);
    indices.forEach((i, j) => {
      p.set([position.getX(i), position.getY(i), position.getZ(i)], 3 * j);
      const dir = normal ? [normal.getX(i), normal.getY(i), normal.getZ(i)] : [0, 0, 0];
      n.set(dir, 3 * j);
      c.set(directionColor(dir), 3 * j);
    });
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(p, 3));
    g.setAttribute('normal', new THREE.BufferAttribute(n, 3));
    g.setAttribute('color', new THREE.BufferAttribute(c, 3));
    return g;
  });
}

/** Short line segments from each point along its normal, `length` long. */
function glyphs(geometry, length) {
  const p = geometry.getAttribute('position');
  const n = geometry.getAttribute('normal');
  const c = geometry.getAttribute('color');
  const segments = new Float32Array(p.count * 6);
  const colors = new Float32Array(p.count * 6);
  for (let i = 0; i < p.count; i += 1) {
    const [x, y, z] = [p.getX(i), p.getY(i), p.getZ(i)];
    segments.set([x, y, z, x + length * n.getX(i), y + length * n.getY(i), z + length * n.getZ(i)], 6 * i);
    colors.set([c.getX(i), c.getY(i), c.getZ(i), c.getX(i), c.getY(i), c.getZ(i)], 6 * i);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(segments, 3));
  g.setAttribute('color', new THREE.BufferAttribute(colors, 3));
  return new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true }));
}

/** The `comment offset X Y Z` of a PLY header: where the preview's origin lies in the input. */
export function plyOffset(buffer) {
  const head = new TextDecoder().decode(new Uint8Array(buffer, 0, Math.min(buffer.byteLength, 4096)));
  const match = head.split('end_header')[0].match(/^comment offset (\S+) (\S+) (\S+)\s*$/m);
  return match ? match.slice(1, 4).map(Number) : [0, 0, 0];
}

/**
 * Builds the 3D view of `job` into `card`: loads its preview (and mesh, if small enough)
 * with `fetchBytes(path)`. Resolves to a teardown function.
 */
export async function showViewer(card, job, fetchBytes) {
  const status = el('p', { class: 'muted', role: 'status' }, 'Loading the preview…');
  const canvas = el('canvas', { id: 'view-canvas', tabIndex: 0, 'aria-label': `3D view of ${job.input.name}: drag to orbit, scroll to zoom, arrow keys to pan` });
  const toggles = el('fieldset', { class: 'toggles' }, el('legend', {}, 'Show'));
  card.replaceChildren(el('h2', { id: 'view-title' }, '3D view'), toggles, el('div', { class: 'canvas-wrap' }, canvas), status);

  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(BACKGROUND);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.2);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.001, 1000);
  const controls = new OrbitControls(camera, canvas);
  controls.listenToKeyEvents(canvas);
  controls.enableDamping = true;

  const loader = new PLYLoader();
  loader.setCustomPropertyNameMapping({ layer: ['layer'] });
  const previewBytes = await fetchBytes(job.results.preview);
  const offset = plyOffset(previewBytes);
  const preview = loader.parse(previewBytes);
  const [input, denoised] = layers(preview);
  input.computeBoundingSphere();
  const { center, radius } = input.boundingSphere;
  // about the spacing of the points on a surface of this size, so the cloud reads as a surface
  const spacing = (3 * radius) / Math.sqrt(Math.max(1, input.getAttribute('position').count));
  const pointSize = Math.min(Math.max(spacing, radius * 0.003), radius * 0.05);
  const material = () => new THREE.PointsMaterial({ size: pointSize, vertexColors: true, sizeAttenuation: true });
  const inputPoints = new THREE.Points(input, material());
  const denoisedPoints = new THREE.Points(denoised, new THREE.PointsMaterial({ size: pointSize, color: 0xf2c14e, sizeAttenuation: true }));
  const normalGlyphs = glyphs(input, radius * 0.03);
  normalGlyphs.visible = false;
  scene.add(inputPoints, normalGlyphs);
  if (denoised.getAttribute('position').count) scene.add(denoisedPoints);
  else denoisedPoints.visible = false;

  let mesh = null;
  let meshNote = '';
  if (job.results.mesh) {
    const size = job.result_bytes?.mesh;
    if (size != null && size <= MAX_MESH_BYTES) {
      const geometry = loader.parse(await fetchBytes(job.results.mesh));
      // the mesh is in input coordinates, the preview around its offset
      geometry.translate(-offset[0], -offset[1], -offset[2]);
      geometry.computeVertexNormals();
      mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({ color: 0x9fb7d0, roughness: 0.7, metalness: 0.05, side: THREE.DoubleSide }));
      mesh.visible = false;
      scene.add(mesh);
    } else {
      meshNote = size == null ? ' The mesh is not drawn (its size is unknown); download it below.' : ` The mesh (${bytes(size)}) is too big to draw here; download it below.`;
    }
  }

  const besideOffset = new THREE.Vector3(radius * 2.2, 0, 0);
  const toggle = (id, label, checked, onChange, disabled = false) => {
    const box = el('input', { type: 'checkbox', id, checked, disabled, onchange: () => onChange(box.checked) });
    toggles.append(el('label', { class: 'inline', for: id }, box, ` ${label}`));
    return box;
  };
  toggle('show-input', 'input cloud (colored by normal)', true, (on) => (inputPoints.visible = on));
  toggle('show-glyphs', 'normal glyphs', false, (on) => (normalGlyphs.visible = on));
  const hasDenoised = denoisedPoints.visible;
  toggle('show-denoised', 'denoised cloud', hasDenoised, (on) => (denoisedPoints.visible = on), !hasDenoised);
  toggle('denoised-beside', 'denoised beside the input', false, (on) => denoisedPoints.position.copy(on ? besideOffset : new THREE.Vector3()), !hasDenoised);
  toggle('show-mesh', 'mesh', false, (on) => mesh && (mesh.visible = on), !mesh);
  toggles.append(el('button', { type: 'button', onclick: () => frame() }, 'Reset view'));

  function frame() {
    controls.target.copy(center);
    camera.position.copy(center).add(new THREE.Vector3(0.9, 0.6, 1.5).normalize().multiplyScalar(radius * 3.2));
    camera.near = radius / 100;
    camera.far = radius * 100;
    camera.updateProjectionMatrix();
    controls.update();
  }
  function resize() {
    const width = canvas.clientWidth || 600;
    const height = canvas.clientHeight || 400;
    renderer.setSize(width, height, false);
    camera.aspect = width / height;
    camera.updateProjectionMatrix();
  }
  // Draws on demand: after a change, and while the orbit's damping settles.
  let running = true;
  let pending = false;
  function draw() {
    pending = false;
    if (!running) return;
    const moving = controls.update();
    sun.position.copy(camera.position);
    renderer.render(scene, camera);
    canvas.dataset.frames = String(Number(canvas.dataset.frames || 0) + 1);
    if (moving) redraw();
  }
  function redraw() {
    if (!pending) {
      pending = true;
      requestAnimationFrame(draw);
    }
  }
  controls.addEventListener('change', redraw);
  toggles.addEventListener('change', redraw);
  frame();
  resize();
  const observer = new ResizeObserver(() => {
    resize();
    redraw();
  });
  observer.observe(canvas);
  redraw();
  const shown = input.getAttribute('position').count;
  status.textContent = `Showing ${shown.toLocaleString('en-US')} of ${job.input.points.toLocaleString('en-US')} input points${hasDenoised ? ' and the denoised cloud' : ''}.${meshNote}`;
  canvas.dataset.drawn = String(shown);
  return () => {
    running = false;
    observer.disconnect();
    controls.dispose();
    scene.traverse((object) => {
      object.geometry?.dispose();
      object.material?.dispose();
    });
    renderer.dispose();
    renderer.forceContextLoss();
  };
}
