// The intrimorph morph viewer: one WebGL pane per method, all on one orbit camera, a time
// slider with play/pause, the frame's metrics, and each metric plotted against t.
//
// The page embeds everything (this bundle, the data), so it opens from file:// with no
// network. Data, written by intrimorph.viewer:
//   <script id="intrimorph-meta" type="application/json">: title, up axis, times, the
//     methods with their metrics per frame, the [key, description] of each metric to
//     show ("plotted"), the quantisation box, blob names;
//   <script class="intrimorph-blob" data-name=… type="application/octet-stream">: base64
//     of little-endian arrays — "triangles" (uint32, 3 per triangle), and per method its
//     positions as uint16 per coordinate, frame after frame, quantised to the box.
// Only positions change between frames: one index buffer, one position buffer per pane.

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const COLORS = ["#4e79a7", "#e15759", "#59a14f", "#f28e2b", "#b07aa1", "#76b7b2", "#edc948"];

function decodeBase64(text) {
  const clean = text.replace(/\s+/g, "");
  if (typeof Uint8Array.fromBase64 === "function") return Uint8Array.fromBase64(clean);
  const binary = atob(clean);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
  return bytes;
}

function readBlobs() {
  const blobs = {};
  for (const node of document.querySelectorAll("script.intrimorph-blob")) {
    blobs[node.dataset.name] = decodeBase64(node.textContent).buffer;
    node.textContent = ""; // the decoded copy is the one kept
  }
  return blobs;
}

function formatValue(value) {
  if (value === null || value === undefined || Number.isNaN(value)) return "–";
  if (Number.isInteger(value)) return String(value);
  const magnitude = Math.abs(value);
  if (magnitude !== 0 && (magnitude < 1e-3 || magnitude >= 1e4)) return value.toExponential(2);
  return value.toFixed(4);
}

function element(tag, attributes = {}, text = "") {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (text) node.textContent = text;
  return node;
}

class Pane {
  constructor(container, method, colour, triangles, vertexCount, camera) {
    this.method = method;
    this.root = element("div", { class: "pane", "data-method": method.name });
    this.root.append(element("div", { class: "pane-label" }, method.name));
    container.append(this.root);
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(0xffffff, 1);
    this.root.append(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.6));
    this.light = new THREE.DirectionalLight(0xffffff, 1.8);
    this.scene.add(this.light);
    this.scene.add(this.light.target);
    this.positions = new Float32Array(vertexCount * 3);
    const geometry = new THREE.BufferGeometry();
    geometry.setIndex(new THREE.BufferAttribute(triangles, 1));
    this.attribute = new THREE.BufferAttribute(this.positions, 3);
    this.attribute.setUsage(THREE.DynamicDrawUsage);
    geometry.setAttribute("position", this.attribute);
    this.geometry = geometry;
    const material = new THREE.MeshStandardMaterial({
      color: colour,
      flatShading: true,
      roughness: 0.65,
      metalness: 0.0,
      side: THREE.DoubleSide,
    });
    this.mesh = new THREE.Mesh(geometry, material);
    this.scene.add(this.mesh);
    this.camera = camera;
  }

  show(quantised, frame, box) {
    const n = this.positions.length;
    const offset = frame * n;
    const { origin, step } = box;
    for (let i = 0; i < n; i += 3) {
      this.positions[i] = origin[0] + step[0] * quantised[offset + i];
      this.positions[i + 1] = origin[1] + step[1] * quantised[offset + i + 1];
      this.positions[i + 2] = origin[2] + step[2] * quantised[offset + i + 2];
    }
    this.attribute.needsUpdate = true;
    this.geometry.computeBoundingSphere();
  }

  resize(width, height) {
    this.renderer.setSize(width, height, true);
  }

  render() {
    // The key light sits over the viewer's shoulder, so shading follows the orbit.
    this.light.position.copy(this.camera.position).add(this.camera.up.clone().multiplyScalar(0.5));
    this.renderer.render(this.scene, this.camera);
  }
}

class Plot {
  constructor(container, key, label, methods, times) {
    this.key = key;
    this.methods = methods;
    this.times = times;
    this.root = element("figure", { class: "plot", "data-metric": key });
    this.root.append(element("figcaption", {}, label));
    this.canvas = element("canvas", { width: "320", height: "150" });
    this.root.append(this.canvas);
    container.append(this.root);
  }

  draw(frame) {
    const context = this.canvas.getContext("2d");
    const { width, height } = this.canvas;
    const left = 44, right = 8, top = 8, bottom = 20;
    context.clearRect(0, 0, width, height);
    let lo = Infinity, hi = -Infinity;
    for (const method of this.methods) {
      for (const row of method.metrics) {
        const v = row[this.key];
        if (typeof v === "number" && Number.isFinite(v)) {
          lo = Math.min(lo, v);
          hi = Math.max(hi, v);
        }
      }
    }
    if (!Number.isFinite(lo)) lo = hi = 0;
    // Counts (self-intersections) stay whole numbers on the axis.
    const counts = this.methods.every((m) => m.metrics.every((r) => Number.isInteger(r[this.key] ?? 0)));
    if (hi - lo < 1e-12) {
      if (counts) { hi = lo + 1; } else { lo -= 0.5; hi += 0.5; }
    }
    const t0 = this.times[0], t1 = this.times[this.times.length - 1] || 1;
    const x = (t) => left + ((t - t0) / (t1 - t0 || 1)) * (width - left - right);
    const y = (v) => top + (1 - (v - lo) / (hi - lo)) * (height - top - bottom);
    context.strokeStyle = "#999";
    context.lineWidth = 1;
    context.strokeRect(left, top, width - left - right, height - top - bottom);
    context.fillStyle = "#444";
    context.font = "10px sans-serif";
    context.textAlign = "right";
    context.fillText(formatValue(hi), left - 3, top + 8);
    context.fillText(formatValue(lo), left - 3, height - bottom);
    context.textAlign = "center";
    context.fillText("t", (left + width - right) / 2, height - 4);
    this.methods.forEach((method, k) => {
      context.strokeStyle = COLORS[k % COLORS.length];
      context.lineWidth = 1.5;
      context.beginPath();
      let drawing = false;
      method.metrics.forEach((row, i) => {
        const v = row[this.key];
        if (typeof v !== "number" || !Number.isFinite(v)) { drawing = false; return; }
        if (drawing) context.lineTo(x(this.times[i]), y(v));
        else context.moveTo(x(this.times[i]), y(v));
        drawing = true;
      });
      context.stroke();
    });
    context.strokeStyle = "#000";
    context.setLineDash([3, 3]);
    context.beginPath();
    context.moveTo(x(this.times[frame]), top);
    context.lineTo(x(this.times[frame]), height - bottom);
    context.stroke();
    context.setLineDash([]);
  }
}

function fitCamera(camera, controls, box, up) {
  const { origin, step } = box;
  const size = step.map((s) => s * 65535);
  const centre = new THREE.Vector3(...origin.map((o, k) => o + size[k] / 2));
  const radius = 0.5 * Math.hypot(...size) || 1;
  // A little inside the bounding sphere: the box's corners are rarely all filled.
  const distance = (0.85 * radius) / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2));
  camera.up.set(...(up === "z" ? [0, 0, 1] : [0, 1, 0]));
  // A three-quarter view from the front, slightly above.
  const direction = up === "z" ? new THREE.Vector3(0.8, -1.2, 0.6) : new THREE.Vector3(0.8, 0.6, 1.2);
  camera.position.copy(centre).add(direction.normalize().multiplyScalar(distance));
  camera.near = distance / 100;
  camera.far = distance * 10;
  camera.updateProjectionMatrix();
  controls.forEach((c) => { c.target.copy(centre); c.update(); });
}

function start() {
  const meta = JSON.parse(document.getElementById("intrimorph-meta").textContent);
  const blobs = readBlobs();
  const triangles = new Uint32Array(blobs.triangles);
  const times = meta.times;
  // [key, description] of each metric shown, chosen by the page's writer.
  const plotted = meta.plotted;
  const frameCount = times.length;
  const app = document.getElementById("app");
  const title = element("h1", {}, meta.title);
  const panes = element("div", { id: "panes" });
  const bar = element("div", { id: "controls" });
  const play = element("button", { id: "play", type: "button" }, "▶ play");
  const slider = element("input", {
    id: "time", type: "range", min: "0", max: String(frameCount - 1), step: "1", value: "0",
  });
  const label = element("span", { id: "time-label" });
  bar.append(play, slider, label);
  const table = element("table", { id: "frame-metrics" });
  const plots = element("div", { id: "plots" });
  app.append(title, panes, bar, table, plots);

  const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 1000);
  const methodData = meta.methods.map((m) => ({ ...m, quantised: new Uint16Array(blobs[m.positions]) }));
  const paneList = methodData.map(
    (m, k) => new Pane(panes, m, COLORS[k % COLORS.length], triangles, meta.vertex_count, camera),
  );
  const controls = paneList.map((p) => {
    const c = new OrbitControls(camera, p.renderer.domElement);
    c.enableDamping = false;
    return c;
  });
  fitCamera(camera, controls, meta.box, meta.up);

  const header = element("tr");
  header.append(element("th", {}, "method"));
  for (const [, text] of plotted) header.append(element("th", {}, text));
  const thead = element("thead");
  thead.append(header);
  const tbody = element("tbody");
  table.append(thead, tbody);
  const cells = methodData.map((m, k) => {
    const row = element("tr", { "data-method": m.name });
    const name = element("td", {}, m.name);
    name.style.color = COLORS[k % COLORS.length];
    row.append(name);
    const values = plotted.map(() => element("td"));
    row.append(...values);
    tbody.append(row);
    return values;
  });
  const plotList = plotted.map(([key, text]) => new Plot(plots, key, text, methodData, times));

  let frame = 0;
  const renderAll = () => paneList.forEach((p) => p.render());
  const layout = () => {
    const columns = paneList.length;
    // Video mode (the offscreen renderer): the panes alone fill the window.
    const video = document.body.classList.contains("video-mode");
    const gap = video ? 0 : 8;
    panes.style.gap = `${gap}px`;
    const room = video ? window.innerWidth : panes.clientWidth;
    const width = Math.max(video ? 16 : 160, Math.floor((room - gap * (columns - 1)) / columns));
    const height = video
      ? window.innerHeight
      : Math.max(160, Math.min(Math.round(width * 0.8), Math.round(window.innerHeight * 0.6)));
    camera.aspect = width / height;
    camera.updateProjectionMatrix();
    paneList.forEach((p) => p.resize(width, height));
    renderAll();
  };
  const setFrame = (k) => {
    frame = Math.max(0, Math.min(frameCount - 1, Math.round(k)));
    slider.value = String(frame);
    label.textContent = `t = ${times[frame].toFixed(3)}  (frame ${frame + 1} of ${frameCount})`;
    paneList.forEach((p) => p.show(p.method.quantised, frame, meta.box));
    cells.forEach((values, k) => {
      const row = methodData[k].metrics[frame] || {};
      plotted.forEach(([key], j) => { values[j].textContent = formatValue(row[key]); });
    });
    plotList.forEach((p) => p.draw(frame));
    renderAll();
  };
  controls.forEach((c) => c.addEventListener("change", renderAll));
  slider.addEventListener("input", () => setFrame(Number(slider.value)));
  let timer = null;
  const stop = () => { if (timer !== null) { clearInterval(timer); timer = null; play.textContent = "▶ play"; } };
  play.addEventListener("click", () => {
    if (timer !== null) { stop(); return; }
    play.textContent = "❚❚ pause";
    if (frame === frameCount - 1) setFrame(0);
    timer = setInterval(() => {
      if (frame >= frameCount - 1) { stop(); return; }
      setFrame(frame + 1);
    }, 1000 / (meta.frames_per_second || 10));
  });
  window.addEventListener("resize", layout);
  layout();
  setFrame(0);
  // For scripted use (tests, the video renderer): frame control and readiness.
  window.intrimorphViewer = {
    setFrame, layout, frameCount, methods: methodData.map((m) => m.name),
  };
  document.body.dataset.ready = "1";
}

function fail(error) {
  const app = document.getElementById("app");
  const message = element("p", { class: "viewer-error" }, `The viewer could not start: ${error.message}`);
  app.prepend(message);
  document.body.dataset.ready = "error";
  throw error;
}

if (document.readyState === "loading") {
  document.addEventListener("DOMContentLoaded", () => { try { start(); } catch (e) { fail(e); } });
} else {
  try { start(); } catch (e) { fail(e); }
}
