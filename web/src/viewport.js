// The live view: three.js with orbit controls, the softex mesh shaded with its per-vertex
// texture colours (the paper's Gouraud colours) under the scene's own lights and Blinn–Phong
// finish, and the keys as handles that can be dragged (TransformControls).

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { TransformControls } from "three/examples/jsm/controls/TransformControls.js";

// Colours are handled by hand: vertex colours arrive as sRGB bytes, the shader lights in
// linear RGB (as softex does) and writes sRGB, so three.js must not convert anything.
THREE.ColorManagement.enabled = false;

const MAX_LIGHTS = 8;

const vertexShader = /* glsl */ `
attribute vec3 srgb;
varying vec3 vAlbedo;
varying vec3 vNormal;
varying vec3 vPosition;
vec3 toLinear(vec3 c) {
  return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}
void main() {
  vAlbedo = toLinear(srgb);
  vNormal = normal;              // no rotation or scale: the model matrix only translates
  vPosition = (modelMatrix * vec4(position, 1.0)).xyz;  // world space (the mesh's origin added)
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;

// softex's blinn_phong (crates/softex/src/shading/light.rs): ambient·albedo + Σ radiance·
// (diffuse·albedo·max(n·l, 0) + specular·max(n·h, 0)^shininess), no distance fall-off.
const fragmentShader = /* glsl */ `
#define MAX_LIGHTS ${MAX_LIGHTS}
uniform vec3 ambient;
uniform int lightCount;
uniform vec4 lightVector[MAX_LIGHTS];   // xyz: direction travelled (w = 0) or position (w = 1)
uniform vec3 lightRadiance[MAX_LIGHTS];
uniform float diffuse;
uniform float specular;
uniform float shininess;
varying vec3 vAlbedo;
varying vec3 vNormal;
varying vec3 vPosition;
vec3 toSrgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
void main() {
  vec3 n = normalize(vNormal);
  if (!gl_FrontFacing) n = -n;
  vec3 toEye = normalize(cameraPosition - vPosition);
  vec3 c = ambient * vAlbedo;
  for (int i = 0; i < MAX_LIGHTS; i++) {
    if (i >= lightCount) break;
    vec3 l = lightVector[i].w > 0.5 ? normalize(lightVector[i].xyz - vPosition) : normalize(-lightVector[i].xyz);
    float ndl = dot(n, l);
    if (ndl <= 0.0) continue;
    vec3 h = normalize(l + toEye);
    float spec = specular > 0.0 ? pow(max(dot(n, h), 0.0), shininess) : 0.0;
    c += lightRadiance[i] * (vAlbedo * (diffuse * ndl) + vec3(specular * spec));
  }
  gl_FragColor = vec4(toSrgb(c), 1.0);
}`;

// Drawn over the surface, so that keys inside it can be seen and picked.
const handleMaterials = {
  draggable: new THREE.MeshBasicMaterial({ color: 0xffd21f, depthTest: false }),
  fixed: new THREE.MeshBasicMaterial({ color: 0x8a8f98, depthTest: false }),
};

const v3 = (a) => new THREE.Vector3(a[0], a[1], a[2]);

export class Viewport {
  /// A view in `container`; `onDrag(index, position, done)` while a handle moves and once
  /// when it is let go.
  constructor(container, onDrag) {
    this.container = container;
    this.onDrag = onDrag;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
    this.renderer.setPixelRatio(1);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.perspective = new THREE.PerspectiveCamera(35, 1, 0.01, 1000);
    this.orthographic = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.01, 1000);
    this.camera = this.perspective;
    this.orbit = new OrbitControls(this.camera, this.renderer.domElement);
    this.orbit.addEventListener("change", () => this.draw());
    // A view the user moved is no longer the scene's camera (see `currentCamera`).
    this.orbit.addEventListener("start", () => (this.viewMoved = true));
    this.sceneCamera = null;
    this.viewMoved = false;

    this.material = new THREE.ShaderMaterial({
      vertexShader,
      fragmentShader,
      side: THREE.DoubleSide,
      uniforms: {
        ambient: { value: new THREE.Vector3() },
        lightCount: { value: 0 },
        lightVector: { value: Array.from({ length: MAX_LIGHTS }, () => new THREE.Vector4()) },
        lightRadiance: { value: Array.from({ length: MAX_LIGHTS }, () => new THREE.Vector3()) },
        diffuse: { value: 1 },
        specular: { value: 0.35 },
        shininess: { value: 40 },
      },
    });
    this.surface = new THREE.Mesh(new THREE.BufferGeometry(), this.material);
    this.surface.frustumCulled = false;
    this.scene.add(this.surface);

    this.handles = new THREE.Group();
    this.scene.add(this.handles);
    this.transform = new TransformControls(this.camera, this.renderer.domElement);
    this.transform.setSize(0.8);
    this.scene.add(this.transform.getHelper());
    this.transform.addEventListener("dragging-changed", (e) => {
      this.orbit.enabled = !e.value;
      const h = this.transform.object;
      if (!e.value && h) this.onDrag(h.userData.index, h.position.toArray(), true);
    });
    this.transform.addEventListener("objectChange", () => {
      const h = this.transform.object;
      if (h && this.transform.dragging) this.onDrag(h.userData.index, h.position.toArray(), false);
    });
    this.transform.addEventListener("change", () => this.draw());
    this.raycaster = new THREE.Raycaster();
    this.renderer.domElement.addEventListener("pointerdown", (e) => this.pick(e));

    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth);
    const h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h);
    this.perspective.aspect = w / h;
    this.perspective.updateProjectionMatrix();
    this.updateOrtho();
    this.draw();
  }

  /// Size of the view in CSS pixels: the size of the Render button's image.
  size() {
    return [Math.max(1, this.container.clientWidth), Math.max(1, this.container.clientHeight)];
  }

  updateOrtho() {
    if (!this.sceneCamera || this.sceneCamera.height === undefined) return;
    const [w, h] = this.size();
    const half = this.sceneCamera.height / 2;
    Object.assign(this.orthographic, { left: (-half * w) / h, right: (half * w) / h, top: half, bottom: -half });
    this.orthographic.updateProjectionMatrix();
  }

  /// Take the scene's camera (a new scene, or its `[camera]` changed); an unchanged camera
  /// leaves the user's view alone.
  setSceneCamera(cam) {
    if (this.sceneCamera && JSON.stringify(this.sceneCamera) === JSON.stringify(cam)) return;
    this.sceneCamera = cam;
    this.viewMoved = false;
    const ortho = cam.height !== undefined;
    this.camera = ortho ? this.orthographic : this.perspective;
    if (!ortho) this.perspective.fov = cam.fov;
    const radius = v3(cam.position).distanceTo(v3(cam.look_at));
    for (const c of [this.perspective, this.orthographic]) {
      c.position.copy(v3(cam.position));
      c.up.copy(v3(cam.up)).normalize();
      c.near = radius / 100;
      c.far = radius * 100;
      c.lookAt(v3(cam.look_at));
      c.updateProjectionMatrix();
    }
    this.updateOrtho();
    this.orbit.object = this.camera;
    this.transform.camera = this.camera;
    this.orbit.target.copy(v3(cam.look_at));
    this.orbit.update();
    this.draw();
  }

  /// The camera of the current view, as a scene file's `[camera]`: the scene's own numbers
  /// while the user has not moved the view (so that Render matches `softex render` exactly).
  currentCamera() {
    if (!this.viewMoved && this.sceneCamera) return this.sceneCamera;
    const c = this.camera;
    const cam = { position: c.position.toArray(), look_at: this.orbit.target.toArray(), up: c.up.toArray() };
    if (c === this.orthographic) cam.height = (c.top - c.bottom) / c.zoom;
    else cam.fov = c.fov;
    return cam;
  }

  /// Lights, ambient and finish from the scene's facts (crates/softex-wasm/src/info.rs).
  setLighting(info) {
    const u = this.material.uniforms;
    u.ambient.value.fromArray(info.ambient);
    const lights = info.lights.slice(0, MAX_LIGHTS);
    u.lightCount.value = lights.length;
    lights.forEach((l, i) => {
      const point = l.type === "point";
      u.lightVector.value[i].set(...(point ? l.position : l.direction), point ? 1 : 0);
      u.lightRadiance.value[i].fromArray(l.radiance);
    });
    u.diffuse.value = info.finish.diffuse;
    u.specular.value = info.finish.specular;
    u.shininess.value = info.finish.shininess;
    const [r, g, b] = info.background;
    this.renderer.setClearColor(new THREE.Color(r / 255, g / 255, b / 255), 1);
  }

  /// Show a mesh: the worker's transferred arrays, handed to WebGL as they are.
  setMesh(mesh) {
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(mesh.positions, 3));
    g.setAttribute("normal", new THREE.BufferAttribute(mesh.normals, 3));
    g.setAttribute("srgb", new THREE.BufferAttribute(mesh.colors, 3, true));
    g.setAttribute("fhc", new THREE.BufferAttribute(mesh.fhc, 3));
    g.setIndex(new THREE.BufferAttribute(mesh.indices, 1));
    // A mesh far from the origin has positions relative to its origin: move it there.
    this.surface.position.fromArray(mesh.origin ?? [0, 0, 0]);
    this.surface.geometry.dispose();
    this.surface.geometry = g;
    this.draw();
  }

  /// One handle per key; draggable keys (whose position the file writes) are yellow.
  setKeys(keys) {
    const dragging = this.transform.dragging ? this.transform.object : null;
    const selected = this.transform.object ? this.transform.object.userData.index : null;
    if (!dragging) this.transform.detach();
    for (const h of [...this.handles.children]) {
      if (h !== dragging) this.handles.remove(h);
    }
    // One sphere for all handles, sized from the smallest key.
    const size = Math.min(...keys.map((k) => k.radius)) * 0.08;
    if (!this.handleGeometry || this.handleSize !== size) {
      if (this.handleGeometry) this.handleGeometry.dispose();
      this.handleGeometry = new THREE.SphereGeometry(size, 16, 12);
      this.handleSize = size;
    }
    for (const k of keys) {
      if (dragging && dragging.userData.index === k.index) continue;
      const h = new THREE.Mesh(this.handleGeometry, k.draggable ? handleMaterials.draggable : handleMaterials.fixed);
      h.renderOrder = 1;
      h.position.fromArray(k.position);
      h.userData = { index: k.index, draggable: k.draggable, name: k.name };
      this.handles.add(h);
      if (!dragging && selected === k.index && k.draggable) this.transform.attach(h);
    }
    this.draw();
  }

  /// A click on a draggable handle attaches the gizmo to it.
  pick(event) {
    if (this.transform.dragging || this.transform.axis) return;
    const rect = this.renderer.domElement.getBoundingClientRect();
    const ndc = new THREE.Vector2(
      ((event.clientX - rect.left) / rect.width) * 2 - 1,
      -((event.clientY - rect.top) / rect.height) * 2 + 1,
    );
    this.raycaster.setFromCamera(ndc, this.camera);
    const hit = this.raycaster.intersectObjects(this.handles.children, false).find((h) => h.object.userData.draggable);
    if (hit) this.transform.attach(hit.object);
    this.draw();
  }

  /// Where each handle is on the page (client pixels), for tests and tools.
  handleScreenPositions() {
    const rect = this.renderer.domElement.getBoundingClientRect();
    return this.handles.children.map((h) => {
      const p = h.position.clone().project(this.camera);
      return {
        index: h.userData.index,
        name: h.userData.name,
        draggable: h.userData.draggable,
        x: rect.left + ((p.x + 1) / 2) * rect.width,
        y: rect.top + ((1 - p.y) / 2) * rect.height,
      };
    });
  }

  /// Draw now, or, inside `batch`, once at its end.
  draw() {
    if (this.batching) {
      this.dirty = true;
      return;
    }
    this.renderer.render(this.scene, this.camera);
  }

  /// Run `f` (several changes: camera, lights, mesh, handles) and draw once after it.
  batch(f) {
    this.batching = true;
    this.dirty = false;
    try {
      f();
    } finally {
      this.batching = false;
      if (this.dirty) this.draw();
    }
  }

  canvas() {
    return this.renderer.domElement;
  }
}
