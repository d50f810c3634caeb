// clearance view: polls the view server's /api (itself a client of clearanced) and draws the map.
// URL parameters: layers=mesh,slice,obstacles,robot,plan (default all), z=HEIGHT, still=1 (the
// plan drawn at its start, not animated: for screenshots).
'use strict';

const params = new URLSearchParams(window.location.search);
const still = params.get('still') === '1';
const layers = new Set((params.get('layers') || 'mesh,slice,obstacles,robot,plan').split(','));
const $ = (id) => document.getElementById(id);
const state = { version: -1, planSequence: -1, sliceZ: null, range: 1, plan: null, loadingSlice: false, framed: false };

function showError(message) { $('error').textContent = message || ''; }

async function fetchJson(path) {
  const r = await fetch(path, { cache: 'no-store' });
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || (path + ': HTTP ' + r.status));
  return body;
}

async function fetchBinary(path) {
  const r = await fetch(path, { cache: 'no-store' });
  if (!r.ok) {
    let message = path + ': HTTP ' + r.status;
    try { message = (await r.json()).error; } catch (e) { /* not JSON */ }
    throw new Error(message);
  }
  return r.arrayBuffer();
}

// ---- The 3D scene (z up, metres) ------------------------------------------------------------

const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x101418);
const camera = new THREE.PerspectiveCamera(50, 1, 0.05, 500);
camera.up.set(0, 0, 1);
camera.position.set(-6, -8, 7);
const controls = new THREE.OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', render);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 0.75));
const sun = new THREE.DirectionalLight(0xffffff, 0.6);
sun.position.set(3, -5, 10);
scene.add(sun);

const groups = {};
for (const name of ['mesh', 'slice', 'obstacles', 'robot', 'plan']) {
  groups[name] = new THREE.Group();
  groups[name].visible = layers.has(name);
  scene.add(groups[name]);
}

function clear(group) {
  while (group.children.length > 0) {
    const child = group.children.pop();
    child.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
      if (o.material) { if (o.material.map) o.material.map.dispose(); o.material.dispose(); }
    });
  }
}

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = w + 'px';
  renderer.domElement.style.height = h + 'px';
  camera.aspect = w / Math.max(1, h);
  camera.updateProjectionMatrix();
  const rect = (el) => { const b = el.getBoundingClientRect(); return [b.left, b.top, b.width, b.height].map(Math.round).join(','); };
  document.body.dataset.viewRect = rect(renderer.domElement);
  document.body.dataset.sliceRect = rect($('slice'));
  render();
}
window.addEventListener('resize', resize);

function render() { renderer.render(scene, camera); }

function frame(boundsMin, boundsMax) {
  const c = new THREE.Vector3().fromArray(boundsMin).add(new THREE.Vector3().fromArray(boundsMax)).multiplyScalar(0.5);
  const size = new THREE.Vector3().fromArray(boundsMax).sub(new THREE.Vector3().fromArray(boundsMin)).length();
  controls.target.copy(c);
  camera.position.set(c.x - 0.55 * size, c.y - 0.75 * size, c.z + 0.75 * size);
  controls.update();
}

// ---- Colours --------------------------------------------------------------------------------

// Distance d (metres) over [0, range]: dark blue → teal → yellow (perceptually ordered);
// d <= 0: red. Returns [r, g, b] in 0..255.
const stops = [[0.0, [48, 18, 59]], [0.25, [50, 110, 200]], [0.5, [30, 190, 160]], [0.75, [170, 220, 60]], [1.0, [250, 240, 40]]];
function colour(d, range) {
  if (d <= 0) return [179, 0, 27];
  const t = Math.min(1, d / range);
  for (let i = 1; i < stops.length; ++i) {
    if (t <= stops[i][0]) {
      const a = stops[i - 1], b = stops[i], u = (t - a[0]) / (b[0] - a[0]);
      return [0, 1, 2].map((k) => Math.round(a[1][k] + u * (b[1][k] - a[1][k])));
    }
  }
  return stops[stops.length - 1][1];
}

function drawScale() {
  const c = $('scale'), g = c.getContext('2d');
  for (let x = 0; x < c.width; ++x) {
    const [r, gr, b] = colour(((x + 0.5) / c.width) * state.range, state.range);
    g.fillStyle = `rgb(${r},${gr},${b})`;
    g.fillRect(x, 0, 1, c.height);
  }
  const ticks = $('ticks');
  ticks.innerHTML = '';
  for (let i = 0; i <= 4; ++i) {
    const s = document.createElement('span');
    s.textContent = (state.range * i / 4).toFixed(2) + (i === 4 ? ' m+' : '');
    ticks.appendChild(s);
  }
}

// ---- Map layers -----------------------------------------------------------------------------

async function loadMesh() {
  const buf = await fetchBinary('/api/mesh');
  const head = new DataView(buf, 0, 16);
  const nv = head.getUint32(0, true), nt = head.getUint32(4, true);
  const positions = new Float32Array(buf, 16, 3 * nv);
  const normals = new Float32Array(buf, 16 + 12 * nv, 3 * nv);
  const indices = new Uint32Array(buf, 16 + 24 * nv, 3 * nt);
  clear(groups.mesh);
  if (nt > 0) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
    geometry.setAttribute('normal', new THREE.BufferAttribute(normals, 3));
    geometry.setIndex(new THREE.BufferAttribute(indices, 1));
    const material = new THREE.MeshLambertMaterial({ color: 0xc8c8c0, side: THREE.DoubleSide });
    groups.mesh.add(new THREE.Mesh(geometry, material));
  }
  $('mesh-stats').textContent = `${nv} vertices, ${nt} triangles`;
  document.body.dataset.meshTriangles = String(nt);
}

async function loadSlice() {
  if (state.loadingSlice) return;
  state.loadingSlice = true;
  try {
    const buf = await fetchBinary('/api/slice?z=' + state.sliceZ.toFixed(3));
    const head = new DataView(buf, 0, 32);
    const w = head.getUint32(0, true), h = head.getUint32(4, true);
    const ox = head.getFloat32(8, true), oy = head.getFloat32(12, true), res = head.getFloat32(16, true);
    const z = head.getFloat32(20, true);
    const d = new Float32Array(buf, 32, w * h);
    const observed = new Uint8Array(buf, 32 + 4 * w * h, w * h);
    // The slice image, north (+y) up: row 0 of the canvas is the largest y.
    const img = document.createElement('canvas');
    img.width = Math.max(1, w);
    img.height = Math.max(1, h);
    const g = img.getContext('2d');
    const data = g.createImageData(img.width, img.height);
    for (let j = 0; j < h; ++j) {
      for (let i = 0; i < w; ++i) {
        const k = j * w + i, p = 4 * ((h - 1 - j) * w + i);
        let rgb;
        if (!observed[k]) rgb = ((i + j) % 4 < 2) ? [110, 110, 110] : [154, 154, 154];  // hatched: unknown
        else rgb = colour(d[k], state.range);
        data.data[p] = rgb[0]; data.data[p + 1] = rgb[1]; data.data[p + 2] = rgb[2]; data.data[p + 3] = 255;
      }
    }
    g.putImageData(data, 0, 0);
    // The panel's copy keeps the aspect ratio.
    const panel = $('slice'), pg = panel.getContext('2d');
    pg.fillStyle = '#262626';
    pg.fillRect(0, 0, panel.width, panel.height);
    if (w > 0 && h > 0) {
      const s = Math.min(panel.width / w, panel.height / h);
      pg.imageSmoothingEnabled = false;
      pg.drawImage(img, (panel.width - s * w) / 2, (panel.height - s * h) / 2, s * w, s * h);
    }
    clear(groups.slice);
    if (w > 0 && h > 0) {
      const texture = new THREE.CanvasTexture(img);
      texture.magFilter = THREE.NearestFilter;
      const plane = new THREE.Mesh(new THREE.PlaneGeometry(w * res, h * res),
        new THREE.MeshBasicMaterial({ map: texture, side: THREE.DoubleSide, transparent: true, opacity: 0.85 }));
      plane.position.set(ox - 0.5 * res + 0.5 * w * res, oy - 0.5 * res + 0.5 * h * res, z);
      groups.slice.add(plane);
    }
    $('z-value').textContent = z.toFixed(2) + ' m';
    document.body.dataset.sliceSamples = String(w * h);
    document.body.dataset.sliceZ = z.toFixed(3);
    render();
  } finally {
    state.loadingSlice = false;
  }
}

function loadObstacles(obstacles) {
  clear(groups.obstacles);
  const material = () => new THREE.MeshLambertMaterial({ color: 0xff9f1c, transparent: true, opacity: 0.7 });
  for (const o of obstacles) {
    let geometry = null;
    if (o.type === 'box') geometry = new THREE.BoxGeometry(2 * o.half_extents[0], 2 * o.half_extents[1], 2 * o.half_extents[2]);
    else if (o.type === 'sphere') geometry = new THREE.SphereGeometry(o.radius, 24, 16);
    else if (o.type === 'cylinder') geometry = new THREE.CylinderGeometry(o.radius, o.radius, 2 * o.half_height, 24).rotateX(Math.PI / 2);
    else if (o.type === 'plane') geometry = new THREE.BoxGeometry(20, 20, 0.01).translate(0, 0, -0.005);
    if (!geometry) continue;
    const m = new THREE.Mesh(geometry, material());
    m.position.fromArray(o.translation);
    const [w, x, y, z] = o.rotation_wxyz;
    m.quaternion.set(x, y, z, w);
    groups.obstacles.add(m);
  }
  $('obstacle-count').textContent = String(obstacles.length);
}

function sphereMeshes(group, count, colour) {
  clear(group);
  const meshes = [];
  for (let i = 0; i < count; ++i) {
    const m = new THREE.Mesh(new THREE.SphereGeometry(1, 16, 12),
      new THREE.MeshLambertMaterial({ color: colour, transparent: true, opacity: 0.8 }));
    group.add(m);
    meshes.push(m);
  }
  return meshes;
}

function placeSpheres(meshes, xyzr, offset) {
  for (let i = 0; i < meshes.length; ++i) {
    const k = offset + 4 * i;
    meshes[i].position.set(xyzr[k], xyzr[k + 1], xyzr[k + 2]);
    meshes[i].scale.setScalar(Math.max(1e-3, xyzr[k + 3]));
  }
}

async function loadRobot() {
  const robot = await fetchJson('/api/robot');
  if (!robot.robot_id) return;
  const n = robot.spheres_xyzr.length / 4;
  placeSpheres(sphereMeshes(groups.robot, n, 0x4fc3f7), robot.spheres_xyzr, 0);
  $('robot').textContent = `${robot.robot_id}: ${n} spheres`;
}

async function loadPlan() {
  const plan = await fetchJson('/api/plan');
  if (plan.sequence === state.planSequence) return;
  state.planSequence = plan.sequence;
  if (plan.sequence === 0) return;
  const n = plan.sphere_count, waypoints = plan.waypoints;
  clear(groups.plan);
  const meshes = sphereMeshes(groups.plan, n, 0x7cff6b);
  // The path of the robot's last sphere (a drone's only one, an arm's outermost), as a line.
  const last = [];
  for (let w = 0; w < waypoints; ++w) {
    const k = 4 * (w * n + n - 1);
    last.push(new THREE.Vector3(plan.spheres_xyzr[k], plan.spheres_xyzr[k + 1], plan.spheres_xyzr[k + 2]));
  }
  const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(last), new THREE.LineBasicMaterial({ color: 0x7cff6b }));
  groups.plan.add(line);
  state.plan = { meshes, plan, start: performance.now() };
  placeSpheres(meshes, plan.spheres_xyzr, 0);
  $('plan').textContent = `#${plan.sequence} ${plan.robot_id}`;
  $('plan-detail').textContent = `${plan.planner_id}, ${waypoints} waypoints, ${plan.times_s[plan.times_s.length - 1].toFixed(2)} s, ` +
    `min clearance ${plan.min_clearance_m === null ? 'n/a' : (plan.min_clearance_m * 100).toFixed(1) + ' cm'}, map version ${plan.map_version}`;
  document.body.dataset.planSequence = String(plan.sequence);
  render();
}

// The plan replays in real time (looped, one second's pause at each end), drawn at most 30 times
// a second.
let lastFrame = 0;
function animate(now) {
  requestAnimationFrame(animate);
  const p = state.plan;
  if (!p || !groups.plan.visible || now - lastFrame < 33) return;
  lastFrame = now;
  const times = p.plan.times_s, total = times[times.length - 1];
  let t = ((performance.now() - p.start) / 1000) % (total + 2) - 1;
  t = Math.max(0, Math.min(total, t));
  let w = 0;
  while (w + 1 < times.length - 1 && times[w + 1] < t) ++w;
  const w1 = Math.min(w + 1, times.length - 1), span = times[w1] - times[w];
  const u = span > 0 ? Math.max(0, Math.min(1, (t - times[w]) / span)) : 0;
  const n = p.plan.sphere_count, s = p.plan.spheres_xyzr;
  for (let i = 0; i < n; ++i) {
    const a = 4 * (w * n + i), b = 4 * (w1 * n + i);
    p.meshes[i].position.set(s[a] + u * (s[b] - s[a]), s[a + 1] + u * (s[b + 1] - s[a + 1]), s[a + 2] + u * (s[b + 2] - s[a + 2]));
    p.meshes[i].scale.setScalar(Math.max(1e-3, s[a + 3]));
  }
  render();
}

// ---- Polling --------------------------------------------------------------------------------

async function poll() {
  try {
    const info = await fetchJson('/api/info');
    $('address').textContent = info.address;
    $('scans').textContent = String(info.scans_integrated);
    if (state.sliceZ === null) {
      state.sliceZ = params.has('z') ? Number(params.get('z')) : info.slice_z_m;
      const zr = $('z');
      zr.min = info.bounds_min_m[2].toFixed(2);
      zr.max = info.bounds_max_m[2].toFixed(2);
      zr.step = String(info.voxel_size_m);
      zr.value = String(state.sliceZ);
      zr.addEventListener('change', () => { state.sliceZ = Number(zr.value); loadSlice().catch((e) => showError(e.message)); });
      state.range = Math.min(2.0, info.max_distance_m);
      drawScale();
    }
    // The camera frames the map once it has blocks (a viewer started before the first scan waits).
    if (!state.framed && info.tsdf_blocks > 0) {
      frame(info.bounds_min_m, info.bounds_max_m);
      state.framed = true;
    }
    if (info.map_version !== state.version) {
      if (layers.has('mesh')) await loadMesh();
      if (layers.has('slice')) await loadSlice();
      loadObstacles(info.obstacles);
      state.version = info.map_version;
      // Written last: a test that reads the version knows the layers of that version are drawn.
      $('map-version').textContent = String(info.map_version);
      document.body.dataset.mapVersion = String(info.map_version);
      render();
    }
    if (layers.has('plan')) await loadPlan();
    showError('');
  } catch (e) {
    showError(e.message);
  }
  setTimeout(poll, 1000);
}

resize();
if (layers.has('robot')) loadRobot().catch((e) => showError(e.message));
poll();
if (!still) requestAnimationFrame(animate);
