// graspforce viewer: one ES module that builds the scene from the API's answer (no framework, no build step).
// State for tests and scripts: <body data-state="loading|ready|error">, #summary[data-dims="p1,p2,h1,h2"].
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const EXAMPLES = { fig2: "fig2_dexterous", fig3: "fig3_intermediate", fig4: "fig4_power", jaw_box: "jaw_box",
                   three_finger_ball: "three_finger_ball", finger_on_table: "finger_on_table",
                   rolling_pad: "rolling_pad" };
const COMPONENT_NAMES = ["active", "passive", "controllable_internal", "uncontrollable_internal"];
const $ = (id) => document.getElementById(id);

let renderer = null, scene, camera, controls, group, labels = [];
let lastRequest = null, lastAnswer = null;

function setState(state) { document.body.dataset.state = state; }

// --- scene --------------------------------------------------------------------------------------------------------
function initScene() {
  const canvas = $("scene");
  try {
    renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  } catch (error) {
    renderer = null;
    const message = $("webgl-message");
    message.hidden = false;
    message.textContent = "WebGL is not available in this browser: the scene cannot be drawn (the summary still is).";
    return;
  }
  renderer.setClearColor(0xffffff);
  scene = new THREE.Scene();
  camera = new THREE.PerspectiveCamera(45, 1, 1e-4, 1e4);
  controls = new OrbitControls(camera, canvas);
  scene.add(new THREE.AmbientLight(0xffffff, 0.7));
  const light = new THREE.DirectionalLight(0xffffff, 0.8);
  light.position.set(1, 2, 3);
  scene.add(light);
  group = new THREE.Group();
  scene.add(group);
  window.addEventListener("resize", resize);
  resize();
  renderer.setAnimationLoop(() => { controls.update(); renderer.render(scene, camera); placeLabels(); });
}

function resize() {
  if (!renderer) return;
  const stage = $("stage");
  renderer.setSize(stage.clientWidth, stage.clientHeight, false);
  camera.aspect = stage.clientWidth / Math.max(stage.clientHeight, 1);
  camera.updateProjectionMatrix();
}

const v3 = (a) => new THREE.Vector3(a[0], a[1], a[2]);

function clearScene() {
  if (!group) return;
  for (const child of [...group.children]) group.remove(child);
  labels = [];
  $("labels").innerHTML = "";
}

function label(text, position) {
  const span = document.createElement("span");
  span.textContent = text;
  $("labels").appendChild(span);
  labels.push({ span, position: position.clone() });
}

function placeLabels() {
  const canvas = $("scene");
  for (const { span, position } of labels) {
    const p = position.clone().project(camera);
    span.style.left = `${(p.x * 0.5 + 0.5) * canvas.clientWidth}px`;
    span.style.top = `${(-p.y * 0.5 + 0.5) * canvas.clientHeight}px`;
    span.style.display = p.z < 1 ? "block" : "none";
  }
}

function marginColour(margin, scale) {
  const t = Math.max(0, Math.min(1, margin / Math.max(scale, 1e-12)));
  return new THREE.Color().setHSL(0.33 * t, 0.85, 0.45); // red at the friction limit, green well inside
}

function drawFrame(size) {
  const axes = new THREE.AxesHelper(size);
  group.add(axes);
  label("origin", new THREE.Vector3(0, 0, 0));
}

function drawContact(contact, answer, index, size, marginScale) {
  const p = v3(contact.position);
  const frame = answer.contact_slices[index].frame;
  const n = v3(frame.n), t1 = v3(frame.t1), t2 = v3(frame.t2);
  const forces = answer.contacts ? answer.contacts[index] : null;
  const colour = forces ? marginColour(forces.friction_margin, marginScale) : new THREE.Color(0x888888);
  const dot = new THREE.Mesh(new THREE.SphereGeometry(size * 0.04), new THREE.MeshLambertMaterial({ color: colour }));
  dot.position.copy(p);
  group.add(dot);
  group.add(new THREE.ArrowHelper(n, p, size * 0.35, 0x2266cc, size * 0.06, size * 0.03));
  if (contact.model !== "point_frictionless") drawCone(p, n, contact.mu, size * 0.3, colour);
  if (contact.model === "line") {
    const half = t1.clone().multiplyScalar(contact.length / 2);
    const geometry = new THREE.BufferGeometry().setFromPoints([p.clone().sub(half), p.clone().add(half)]);
    group.add(new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: 0x000000 })));
  } else if (contact.model === "plane") {
    const [a, b] = contact.half_extents;
    const corners = [[1, 1], [1, -1], [-1, -1], [-1, 1], [1, 1]].map(([sa, sb]) =>
      p.clone().add(t1.clone().multiplyScalar(sa * a)).add(t2.clone().multiplyScalar(sb * b)));
    group.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(corners),
                             new THREE.LineBasicMaterial({ color: 0x000000 })));
  }
  label(answer.contact_slices[index].name, p);
}

function drawCone(apex, axis, mu, height, colour) {
  const radius = height * mu; // half-angle atan(mu)
  const geometry = new THREE.ConeGeometry(radius, height, 32, 1, true);
  geometry.translate(0, -height / 2, 0); // apex at the origin, opening along -y
  geometry.rotateX(Math.PI); // opening along +y
  const material = new THREE.MeshLambertMaterial({ color: colour, transparent: true, opacity: 0.25,
                                                   side: THREE.DoubleSide, depthWrite: false });
  const cone = new THREE.Mesh(geometry, material);
  cone.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), axis);
  cone.position.copy(apex);
  group.add(cone);
}

function contactForceWorld(answer, index, component) {
  const slice = answer.contact_slices[index];
  const vector = component === "total" ? answer.contact_forces : answer.components[component];
  const f = vector.slice(slice.start, slice.start + slice.size);
  const frame = slice.frame;
  const world = v3(frame.n).multiplyScalar(f[0]);
  if (slice.size >= 3) world.add(v3(frame.t1).multiplyScalar(f[1])).add(v3(frame.t2).multiplyScalar(f[2]));
  return world;
}

function drawForces(request, answer, size, component) {
  if (!answer.contact_forces) return null;
  const vectors = request.contacts.map((_, i) => contactForceWorld(answer, i, component));
  const largest = Math.max(...vectors.map((v) => v.length()), 1e-300);
  const scale = (size * 0.8) / largest;
  vectors.forEach((v, i) => {
    if (v.length() <= largest * 1e-9) return;
    const start = v3(request.contacts[i].position);
    group.add(new THREE.ArrowHelper(v.clone().normalize(), start, v.length() * scale, 0xd04010, size * 0.08,
                                    size * 0.04));
  });
  const w = v3(request.wrench || [0, 0, 0]);
  if (w.length() > 0) group.add(new THREE.ArrowHelper(w.clone().normalize(), new THREE.Vector3(0, 0, 0),
                                                      Math.min(w.length() * scale, size * 0.6), 0x7030a0,
                                                      size * 0.08, size * 0.04));
  return largest;
}

function drawJoints(request, answer, size) {
  const joints = (request.hand && request.hand.fingers || []).flatMap((f) => f.joints);
  const torques = answer.joint_torques || [];
  const largest = Math.max(...torques.map(Math.abs), 1e-300);
  joints.forEach((joint, j) => {
    if (!joint.point) return;
    const a = v3(joint.axis).normalize().multiplyScalar(size * 0.15);
    const p = v3(joint.point);
    const t = torques.length ? Math.abs(torques[j]) / largest : 0;
    const colour = new THREE.Color().setHSL(0.66 * (1 - t), 0.8, 0.45); // blue idle, red the largest torque
    const geometry = new THREE.BufferGeometry().setFromPoints([p.clone().sub(a), p.clone().add(a)]);
    group.add(new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: colour, linewidth: 2 })));
    if (torques.length) label(`${joint.name} ${torques[j].toExponential(2)}`, p);
  });
}

function sceneSize(request) {
  const points = request.contacts.map((c) => v3(c.position));
  for (const finger of (request.hand && request.hand.fingers) || []) {
    for (const joint of finger.joints) if (joint.point) points.push(v3(joint.point));
  }
  const box = new THREE.Box3().setFromPoints(points.length ? points : [new THREE.Vector3()]);
  return { box, size: Math.max(box.getSize(new THREE.Vector3()).length(), 1e-3) * 0.5 };
}

function resetView() {
  if (!renderer || !lastRequest) return;
  const { box, size } = sceneSize(lastRequest);
  const centre = box.getCenter(new THREE.Vector3());
  camera.position.copy(centre.clone().add(new THREE.Vector3(1.2, -1.6, 1.1).multiplyScalar(size * 0.9)));
  camera.up.set(0, 0, 1);
  camera.near = size * 1e-3;
  camera.far = size * 1e3;
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

function draw(request, answer) {
  if (!renderer) return null;
  clearScene();
  const { size } = sceneSize(request);
  drawFrame(size * 0.4);
  const margins = answer.contacts ? answer.contacts.map((c) => c.friction_margin) : [];
  const marginScale = Math.max(...(answer.contacts || []).map((c) => Math.abs(c.force[0])), 1e-12) * 0.5;
  request.contacts.forEach((c, i) => drawContact(c, answer, i, size, marginScale));
  drawJoints(request, answer, size);
  return drawForces(request, answer, size, $("component").value);
}

// --- summary ------------------------------------------------------------------------------------------------------
function escape(text) {
  return String(text).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));
}

function showSummary(answer, quality, forceScale) {
  const d = answer.subspaces;
  const dims = COMPONENT_NAMES.map((k) => d[k].dim);
  const summary = $("summary");
  summary.dataset.dims = dims.join(",");
  summary.dataset.graspType = answer.grasp_type;
  const rows = (answer.joint_names || []).map((name, j) =>
    `<tr><td>${escape(name)}</td><td>${answer.joint_torques ? answer.joint_torques[j].toExponential(3) : "-"}</td></tr>`);
  const warnings = (answer.warnings || []).map((w) => `<li>${escape(w.message)}</li>`).join("");
  summary.innerHTML = `
    <p><b class="grasp-type">${escape(answer.grasp_type)}</b> grasp · dims p1,p2,h1,h2 =
      <b class="dims">${dims.join(",")}</b> · status <b class="status">${escape(answer.status)}</b></p>
    <p>objective ${escape(answer.objective)} = ${answer.objective_value === null ? "-" : answer.objective_value.toExponential(4)}
      · Nc = ${answer.connectivity} · metric ${escape(answer.metric)}</p>
    ${quality ? `<p>force closure ${quality.force_closure} · epsilon ${quality.epsilon.toFixed(4)}</p>` : ""}
    ${forceScale ? `<p class="scale">largest drawn force ${forceScale.toExponential(3)} N (arrows to scale)</p>` : ""}
    ${answer.message ? `<p>${escape(answer.message)}</p>` : ""}
    ${warnings ? `<ul>${warnings}</ul>` : ""}
    <table><tr><th>joint</th><th>torque [N·m or N]</th></tr>${rows.join("")}</table>`;
}

function showProblem(problem) {
  const summary = $("summary");
  summary.dataset.dims = "";
  const errors = (problem.errors || []).map((e) => `<li><code>${escape(e.field)}</code>: ${escape(e.message)}</li>`);
  summary.innerHTML = `<p class="error">${escape(problem.title || "Error")} (${problem.status}): ${escape(problem.detail || "")}</p>
    <ul class="errors">${errors.join("")}</ul>`;
}

// --- requests -----------------------------------------------------------------------------------------------------
async function post(path, body) {
  const response = await fetch(path, { method: "POST", headers: { "Content-Type": "application/json" }, body });
  return { ok: response.ok, body: await response.json() };
}

async function solve() {
  setState("loading");
  let request;
  try {
    request = JSON.parse($("request").value);
  } catch (error) {
    showProblem({ title: "Malformed JSON", status: 400, detail: error.message, errors: [] });
    setState("error");
    return;
  }
  const answer = await post("/v1/optimize", JSON.stringify(request));
  if (!answer.ok) {
    showProblem(answer.body);
    setState("error");
    return;
  }
  const qualityRequest = { ...request, options: { quality: {} } };
  const quality = await post("/v1/quality", JSON.stringify(qualityRequest)).catch(() => null);
  lastRequest = drawnRequest(request, answer.body);
  lastAnswer = answer.body;
  const forceScale = draw(lastRequest, answer.body);
  if (renderer) resetView();
  showSummary(answer.body, quality && quality.ok ? quality.body.quality : null, forceScale);
  setState("ready");
}

// A scene request carries no contacts: draw the ones MuJoCo found (as a request would give them), about the origin
// and under the load the service used (the object's weight unless the request gave a wrench).
function drawnRequest(request, answer) {
  if (!request.scene || !answer.scene) return request;
  const weight = [0, 0, -9.81 * answer.scene.mass, 0, 0, 0];
  return { ...request, contacts: answer.scene.contacts.map((c) => c.contact),
           object: { origin: answer.scene.origin }, wrench: request.wrench || weight };
}

async function loadExample(key) {
  const name = EXAMPLES[key];
  if (!name) return false;
  const schema = await (await fetch("/openapi.json")).json();
  const examples = schema.paths["/v1/optimize"].post.requestBody.content["application/json"].examples;
  $("request").value = JSON.stringify(examples[name].value, null, 2);
  $("example").value = key;
  showObjective();
  return true;
}

// The request is solved as written: the objective menu shows the request's objective and, when the user picks
// another one, writes it into the request (and any bound max_margin needs, said in the note) before solving.
function showObjective() {
  try {
    const options = JSON.parse($("request").value).options || {};
    $("objective").value = options.objective || "min_torque";
  } catch (error) { /* not JSON yet: solving says so */ }
}

function pickObjective() {
  let request;
  try { request = JSON.parse($("request").value); } catch (error) { return solve(); }
  const options = { ...(request.options || {}), objective: $("objective").value };
  let note = "";
  if (options.objective === "max_margin" && options.max_normal_force == null && options.torque_limits == null) {
    options.max_normal_force = 10.0;
    note = "added options.max_normal_force = 10 N: max_margin needs a bound on the forces (edit it in the request)";
  }
  request.options = options;
  $("request").value = JSON.stringify(request, null, 2);
  $("note").textContent = note;
  return solve();
}

async function main() {
  initScene();
  $("solve").addEventListener("click", solve);
  $("reset").addEventListener("click", resetView);
  $("component").addEventListener("change", () => {
    if (lastAnswer) draw(lastRequest, lastAnswer);
  });
  $("example").addEventListener("change", async (event) => { if (await loadExample(event.target.value)) solve(); });
  $("objective").addEventListener("change", pickObjective);
  $("request").addEventListener("input", showObjective);
  $("file").addEventListener("change", async (event) => {
    const file = event.target.files[0];
    if (file) { $("request").value = await file.text(); showObjective(); solve(); }
  });
  const key = new URLSearchParams(window.location.search).get("example");
  if (key && !EXAMPLES[key]) {
    showProblem({ title: "Unknown example", status: 404, errors: [],
                  detail: `no example '${key}'; the examples are ${Object.keys(EXAMPLES).join(", ")}` });
    setState("error");
  } else if (key && await loadExample(key)) {
    await solve();
  } else {
    setState("ready");
  }
}

main().catch((error) => {
  showProblem({ title: "Viewer error", status: 0, detail: String(error), errors: [] });
  setState("error");
});
