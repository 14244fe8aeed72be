// farm studio: the page over the studio's JSON API (studio/server.py). No framework; one state object.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const SKETCH_MODES = ["mountain", "valley", "river", "smooth"];
let S = null;              // the last state the server sent
let mode = "mountain";
let busy = 0;
let keys = [];             // the flight's keys as the page edits them
let previewTimer = null;
let updates = 0;

async function api(path, body) {
  const opts = body === undefined ? {} : {method: "POST", body: JSON.stringify(body),
                                          headers: {"Content-Type": "application/json"}};
  opts.headers = Object.assign(opts.headers || {}, {"X-Studio-Token": TOKEN});
  busy++; status("working…");
  try {
    const r = await fetch(path, opts);
    const doc = await r.json().catch(() => ({error: `${r.status} ${r.statusText}`}));
    if (!r.ok || doc.error) { message(doc.error || `${r.status}`, true); return null; }
    return doc;
  } finally { busy--; if (!busy) status(""); }
}

function status(text) { $("status").textContent = text; }
function message(text, error) {
  const div = document.createElement("div");
  div.textContent = text;
  if (error) { div.className = "error"; document.body.dataset.errors = String(Number(document.body.dataset.errors || 0) + 1); }
  const box = $("messages"); box.prepend(div);
  while (box.childElementCount > 6) box.lastChild.remove();
}
function url(path, extra) {
  const q = new URLSearchParams(Object.assign({token: TOKEN}, extra || {}));
  return `${path}?${q}`;
}

// --- the state and the pictures -------------------------------------------------------------------
function loadImage(img, src) {
  return new Promise((resolve) => { img.onload = () => resolve(true); img.onerror = () => resolve(false); img.src = src; });
}

async function apply(doc) {
  if (!doc) return;
  S = doc;
  keys = S.keys.map((k) => Object.assign({}, k, {position: k.position.slice()}));
  const cam = S.camera, ink = $("ink");
  if (ink.width !== cam.width || ink.height !== cam.height) {
    ink.width = cam.width; ink.height = cam.height;
    $("view").width = cam.width; $("view").height = cam.height;
  }
  const m = $("map");
  if (m.width !== S.map.width) { m.width = S.map.width; m.height = S.map.height; }
  $("undo").disabled = !S.can_undo; $("redo").disabled = !S.can_redo;
  $("noise-on").checked = S.noise.enabled;
  $("terrain-strength").value = S.noise.terrain_strength; $("noise-strength").value = S.noise.noise_strength;
  $("interpolation").value = S.interpolation; $("constant-speed").checked = S.constant_speed;
  const r = S.terrain.range;
  $("info").textContent = `${S.terrain.shape[1]}×${S.terrain.shape[0]} points, ${S.terrain.spacing} m apart; ` +
    `heights ${r[0].toFixed(1)} … ${r[1].toFixed(1)} m; ${S.strokes.length} strokes` +
    (S.steps > 1 ? ` in ${S.steps} views` : "") + `; base: ${S.terrain.base}` +
    (doc.timings ? `; stroke ${(doc.timings.resolve_s * 1000).toFixed(0)} ms, quick view ${(doc.timings.render_2_s * 1000).toFixed(0)} ms` : "");
  const rev = S.revision;
  if (doc.quick) {  // a stroke: the half-size picture first (the img keeps its size), then the full one
    await loadImage($("view"), url("/api/view.png", {rev, scale: 2}));
    clearInk();
    document.body.dataset.quick = String(rev);
  }
  await Promise.all([loadImage($("view"), url("/api/view.png", {rev})),
                     loadImage(mapImage, url("/api/map.png", {rev}))]);
  clearInk();
  drawMap(); drawKeysTable(); drawTimeline(); drawStrokes();
  document.body.dataset.revision = String(rev);
  document.body.dataset.updates = String(++updates);  // for tests and scripts: one more answer shown
}

// --- sketching over the view ------------------------------------------------------------------------
let stroke = null;
function viewXY(e) {
  const r = $("ink").getBoundingClientRect();
  return [(e.clientX - r.left) * ($("ink").width / r.width), (e.clientY - r.top) * ($("ink").height / r.height)];
}
function clearInk() { const c = $("ink"); c.getContext("2d").clearRect(0, 0, c.width, c.height); }
function dragMode(e) {
  if (e.shiftKey) return "orbit";
  if (e.altKey || e.button === 1) return "pan";
  if (e.ctrlKey) return "river";
  return mode;
}

$("ink").addEventListener("pointerdown", (e) => {
  if (!S || busy) return;
  $("ink").setPointerCapture(e.pointerId);
  stroke = {mode: dragMode(e), points: [viewXY(e)], start: [e.clientX, e.clientY]};
  e.preventDefault();
});
$("ink").addEventListener("pointermove", (e) => {
  if (!stroke) return;
  const p = viewXY(e), last = stroke.points[stroke.points.length - 1];
  if (Math.hypot(p[0] - last[0], p[1] - last[1]) < 1) return;
  stroke.points.push(p);
  if (SKETCH_MODES.includes(stroke.mode)) {
    const g = $("ink").getContext("2d");
    g.strokeStyle = {mountain: "#ffb347", valley: "#7fd67f", river: "#4da3ff", smooth: "#dddddd"}[stroke.mode];
    g.lineWidth = 3; g.lineCap = "round";
    g.beginPath(); g.moveTo(last[0], last[1]); g.lineTo(p[0], p[1]); g.stroke();
  }
});
$("ink").addEventListener("pointerup", async (e) => {
  if (!stroke) return;
  const s = stroke; stroke = null;
  if (SKETCH_MODES.includes(s.mode)) {
    if (s.points.length < 2) { clearInk(); return; }
    const pts = s.points.map((p) => [Math.round(p[0] * 100) / 100, Math.round(p[1] * 100) / 100]);
    const doc = await api("/api/stroke", {mode: s.mode, points: pts});
    if (doc) { await apply(doc); message(`${s.mode}: ${doc.kind}`); } else clearInk();
    return;
  }
  const dx = e.clientX - s.start[0], dy = e.clientY - s.start[1];
  if (Math.hypot(dx, dy) < 2) return;
  const args = s.mode === "orbit" ? [dx * 0.25, -dy * 0.15] : [dx, dy];
  await apply(await api("/api/camera", {op: s.mode, args}));
});
$("ink").addEventListener("wheel", async (e) => {
  e.preventDefault();
  if (busy) return;
  await apply(await api("/api/camera", {op: "dolly", args: [e.deltaY > 0 ? 1.15 : 1 / 1.15]}));
}, {passive: false});

for (const b of document.querySelectorAll("#modes button")) {
  b.addEventListener("click", () => {
    mode = b.dataset.mode;
    for (const o of document.querySelectorAll("#modes button")) o.classList.toggle("on", o === b);
  });
}
$("undo").onclick = async () => apply(await api("/api/undo", {}));
$("redo").onclick = async () => apply(await api("/api/redo", {}));
$("clear").onclick = async () => apply(await api("/api/clear", {}));

async function sendNoise(extra) {
  apply(await api("/api/noise", Object.assign({enabled: $("noise-on").checked,
    terrain_strength: parseFloat($("terrain-strength").value),
    noise_strength: parseFloat($("noise-strength").value)}, extra || {})));
}
$("noise-on").onchange = () => sendNoise();
$("terrain-strength").onchange = () => sendNoise();
$("noise-strength").onchange = () => sendNoise();
$("noise-seed").onclick = () => sendNoise({enabled: true, seed: (S.noise.seed + 1) % 100000});

function drawStrokes() {
  const list = $("strokes");
  list.textContent = "";
  S.strokes.forEach((s, i) => {
    const li = document.createElement("li"), del = document.createElement("button");
    li.textContent = s.mode + (S.steps > 1 ? ` (view ${s.step + 1})` : "");
    del.textContent = "×"; del.title = "take this stroke out (the others are replayed)";
    del.dataset.stroke = i;
    del.onclick = async () => apply(await api("/api/remove", {index: i}));
    li.appendChild(del); list.appendChild(li);
  });
}

// --- the map and the flight -------------------------------------------------------------------------
const mapImage = new Image();
function toWorld(u, v) {
  const m = S.map;
  return [m.x0 + u * (m.x1 - m.x0) / m.width, m.y1 - v * (m.y1 - m.y0) / m.height];
}
function toMap(x, y) {
  const m = S.map;
  return [(x - m.x0) * m.width / (m.x1 - m.x0), (m.y1 - y) * m.height / (m.y1 - m.y0)];
}
function mapXY(e) {
  const c = $("map"), r = c.getBoundingClientRect();
  return [(e.clientX - r.left) * (c.width / r.width), (e.clientY - r.top) * (c.height / r.height)];
}
function drawMap() {
  const c = $("map"), g = c.getContext("2d");
  g.drawImage(mapImage, 0, 0, c.width, c.height);
  // the sketch camera
  const cam = S.camera, [cu, cv] = toMap(cam.position[0], cam.position[1]);
  const h = cam.heading * Math.PI / 180;
  g.strokeStyle = "#ffb347"; g.lineWidth = 2;
  g.beginPath(); g.arc(cu, cv, 4, 0, 2 * Math.PI); g.moveTo(cu, cv);
  g.lineTo(cu + 18 * Math.sin(h), cv - 18 * Math.cos(h)); g.stroke();
  // the interpolated path
  const xy = S.path.xy;
  if (xy.length > 1) {
    g.strokeStyle = "#ff4fd8"; g.lineWidth = 1.5; g.beginPath();
    xy.forEach((p, i) => { const [u, v] = toMap(p[0], p[1]); if (i) g.lineTo(u, v); else g.moveTo(u, v); });
    g.stroke();
  }
  const f = parseInt($("scrub").value, 10), i = S.path.frames.indexOf(f);
  if (i >= 0) {
    const [u, v] = toMap(xy[i][0], xy[i][1]);
    g.fillStyle = "#ffffff"; g.beginPath(); g.arc(u, v, 3, 0, 2 * Math.PI); g.fill();
  }
  keys.forEach((k, n) => {
    const [u, v] = toMap(k.position[0], k.position[1]), a = k.heading * Math.PI / 180;
    g.strokeStyle = "#111"; g.fillStyle = "#ffe14d"; g.lineWidth = 1.5;
    g.beginPath(); g.arc(u, v, 5, 0, 2 * Math.PI); g.fill(); g.stroke();
    g.strokeStyle = "#ffe14d"; g.beginPath(); g.moveTo(u, v); g.lineTo(u + 14 * Math.sin(a), v - 14 * Math.cos(a)); g.stroke();
    g.fillStyle = "#fff"; g.font = "11px sans-serif"; g.fillText(String(k.frame), u + 7, v - 6);
  });
}

let dragKey = null;
$("map").addEventListener("pointerdown", (e) => {
  if (!S) return;
  const [u, v] = mapXY(e);
  const tip = (k) => { const [ku, kv] = toMap(k.position[0], k.position[1]), a = k.heading * Math.PI / 180;
                       return [ku + 14 * Math.sin(a), kv - 14 * Math.cos(a)]; };
  const turn = keys.findIndex((k) => { const [tu, tv] = tip(k); return Math.hypot(tu - u, tv - v) <= 4; });
  const hit = turn >= 0 ? turn : keys.findIndex((k) => {
    const [ku, kv] = toMap(k.position[0], k.position[1]); return Math.hypot(ku - u, kv - v) <= 7; });
  dragKey = {index: hit, start: [u, v], moved: false, heading: turn >= 0};
  $("map").setPointerCapture(e.pointerId);
});
$("map").addEventListener("pointermove", (e) => {
  if (!dragKey || dragKey.index < 0) return;
  const [u, v] = mapXY(e);
  if (Math.hypot(u - dragKey.start[0], v - dragKey.start[1]) < 2 && !dragKey.moved) return;
  dragKey.moved = true;
  const k = keys[dragKey.index];
  if (dragKey.heading) {  // the heading handle: the key turns to face the pointer
    const [ku, kv] = toMap(k.position[0], k.position[1]);
    k.heading = round2((Math.atan2(u - ku, kv - v) * 180 / Math.PI + 360) % 360);
  } else {
    const [x, y] = toWorld(u, v);
    k.position[0] = round2(x); k.position[1] = round2(y);
  }
  drawMap();
});
$("map").addEventListener("pointerup", async (e) => {
  const d = dragKey; dragKey = null;
  if (!d || !S) return;
  if (d.index >= 0) { if (d.moved) await sendKeys(); return; }
  const [u, v] = mapXY(e), [x, y] = toWorld(u, v);
  const last = keys[keys.length - 1];
  const heading = last ? (Math.atan2(x - last.position[0], y - last.position[1]) * 180 / Math.PI + 360) % 360 : 0;
  keys.push({frame: last ? last.frame + 24 : 0, position: [round2(x), round2(y), null],
             heading: round2(heading), pitch: -10, bank: 0, fov: 60});
  await sendKeys();
});
function round2(v) { return Math.round(v * 100) / 100; }

async function sendKeys() {
  const doc = await api("/api/keys", {keys, interpolation: $("interpolation").value,
                                      constant_speed: $("constant-speed").checked,
                                      agl: parseFloat($("agl").value) || 0});
  if (doc) { await apply(doc); schedulePreview(); } else if (S) { await apply(S); }
}
$("interpolation").onchange = sendKeys;
$("constant-speed").onchange = sendKeys;

const FIELDS = ["frame", "x", "y", "z", "heading", "pitch", "bank", "fov"];
function drawKeysTable() {
  const body = $("keys").querySelector("tbody");
  body.textContent = "";
  keys.forEach((k, n) => {
    const tr = document.createElement("tr");
    const values = [k.frame, k.position[0], k.position[1], k.position[2], k.heading, k.pitch, k.bank, k.fov];
    FIELDS.forEach((f, j) => {
      const td = document.createElement("td"), inp = document.createElement("input");
      inp.type = "number"; inp.value = values[j]; inp.dataset.key = n; inp.dataset.field = f;
      if (f === "frame") inp.className = "frame";
      inp.onchange = () => {
        const v = parseFloat(inp.value);
        if (!Number.isFinite(v)) return;
        if (f === "frame") k.frame = Math.round(v);
        else if (f === "x" || f === "y" || f === "z") k.position["xyz".indexOf(f)] = v;
        else k[f] = v;
        sendKeys();
      };
      td.appendChild(inp); tr.appendChild(td);
    });
    const td = document.createElement("td"), del = document.createElement("button");
    del.textContent = "×"; del.title = "remove this keyframe";
    del.onclick = () => { keys.splice(n, 1); sendKeys(); };
    td.appendChild(del); tr.appendChild(td);
    body.appendChild(tr);
  });
}

function drawTimeline() {
  const scrub = $("scrub"), ticks = $("ticks");
  ticks.textContent = "";
  if (!keys.length) { scrub.min = 0; scrub.max = 0; $("frame-label").textContent = "frame –"; return; }
  const first = keys[0].frame, last = keys[keys.length - 1].frame;
  scrub.min = first; scrub.max = last;
  const v = parseInt(scrub.value, 10);
  if (!(v >= first && v <= last)) scrub.value = first;
  for (const k of keys) {
    const s = document.createElement("span");
    s.textContent = k.frame;
    s.style.left = `${last > first ? (100 * (k.frame - first) / (last - first)) : 0}%`;
    ticks.appendChild(s);
  }
  $("frame-label").textContent = `frame ${scrub.value}`;
}
function schedulePreview() {
  clearTimeout(previewTimer);
  previewTimer = setTimeout(loadPreview, 120);
}
async function loadPreview() {
  if (!keys.length) return;
  const frame = $("scrub").value;
  const ok = await loadImage($("preview"), url("/api/preview.png", {frame, rig: $("rig").value,
                                                               tilt: $("tilt").value || 0,
                                                               eye_separation: $("eye-separation").value || 30,
                                                               zero_parallax: $("zero-parallax").value || 2000,
                                                               rev: S.revision}));
  if (!ok) message("the preview failed (see the terminal)", true);
}
$("scrub").addEventListener("input", () => { $("frame-label").textContent = `frame ${$("scrub").value}`; drawMap(); schedulePreview(); });
// The preview's handles aim the keyframe at the scrubbed frame: drag up/down tilts it (pitch), Shift-drag
// left/right rolls it (bank), the wheel zooms (fov); a quarter degree per pixel, 5 degrees of fov a notch.
let aim = null;
function keyAtScrub() { const f = parseInt($("scrub").value, 10); return keys.findIndex((k) => k.frame === f); }
function clamp(v, lo, hi) { return Math.min(hi, Math.max(lo, v)); }
$("preview").addEventListener("pointerdown", (e) => {
  const n = keyAtScrub();
  if (n < 0) { message("scrub to a keyframe's frame to aim it here"); return; }
  e.preventDefault();
  aim = {n, x: e.clientX, y: e.clientY, pitch: keys[n].pitch, bank: keys[n].bank, roll: e.shiftKey, moved: false};
  $("preview").setPointerCapture(e.pointerId);
});
$("preview").addEventListener("pointermove", (e) => {
  if (!aim) return;
  const k = keys[aim.n];
  if (aim.roll) k.bank = round2(aim.bank + 0.25 * (e.clientX - aim.x));
  else k.pitch = round2(clamp(aim.pitch - 0.25 * (e.clientY - aim.y), -90, 90));
  aim.moved = true;
  $("frame-label").textContent = `frame ${k.frame}: pitch ${k.pitch}°, bank ${k.bank}°`;
});
$("preview").addEventListener("pointerup", async () => {
  const a = aim; aim = null;
  if (a && a.moved) await sendKeys();
});
let zoomTimer = null;
$("preview").addEventListener("wheel", (e) => {
  const n = keyAtScrub();
  if (n < 0) return;
  e.preventDefault();
  const k = keys[n];
  k.fov = round2(clamp(k.fov + 5 * Math.sign(e.deltaY), 1, 170));
  $("frame-label").textContent = `frame ${k.frame}: fov ${k.fov}°`;
  clearTimeout(zoomTimer);
  zoomTimer = setTimeout(sendKeys, 150);
}, {passive: false});
$("rig").onchange = schedulePreview;
for (const id of ["tilt", "eye-separation", "zero-parallax"]) $(id).onchange = schedulePreview;

// --- saving and importing ---------------------------------------------------------------------------
function viewChoice() {
  const rig = $("rig").value, number = (id, d) => { const v = parseFloat($(id).value); return isFinite(v) ? v : d; };
  if (rig === "fisheye") return {rig, tilt: number("tilt", 0)};
  if (rig === "stereo") return {rig, eye_separation: number("eye-separation", 30), zero_parallax: number("zero-parallax", 2000)};
  return {rig};
}
async function save(what, extra) {
  const doc = await api("/api/save", Object.assign({what, name: $("save-name").value}, extra || {}));
  if (!doc) return;
  message(`wrote ${doc.written.map((p) => p.split("/").pop()).join(", ")}` +
          (doc.commands ? `\nreplay: ${doc.commands.join(" && ")}` : ""));
  document.body.dataset.saved = doc.written.join("\n");
}
$("save-strokes").onclick = () => save("strokes");
$("save-terrain").onclick = () => save("terrain", {format: $("terrain-format").value});
$("save-image").onclick = () => save("image");
$("save-spec").onclick = () => save("spec", {view: viewChoice()});
$("save-tgs").onclick = () => save("tgs");
for (const ext of [".ter", ".exr", ".tif", ".png", ".asc", ".r16"]) {
  const o = document.createElement("option"); o.textContent = ext; $("terrain-format").appendChild(o);
}
$("import").onchange = async () => {
  const file = $("import").files[0];
  if (!file) return;
  const text = await file.text();
  const kind = file.name.toLowerCase().endsWith(".tgs") ? "tgs" : "spec";
  const doc = await api("/api/import", {kind, name: file.name, text});
  $("import").value = "";
  if (doc) { message(`imported ${doc.imported} keyframes from ${file.name}`); await apply(doc); schedulePreview(); }
};

window.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT") return;
  if ((e.ctrlKey || e.metaKey) && e.key === "z") { e.preventDefault(); $("undo").click(); }
  if ((e.ctrlKey || e.metaKey) && (e.key === "y" || e.key === "Z")) { e.preventDefault(); $("redo").click(); }
});

function startView(doc) {  // opened from a spec: the preview starts as its view
  const v = doc && doc.view;
  if (v && ["mono", "stereo", "fisheye"].includes(v.rig)) {
    $("rig").value = v.rig;
    const fields = {tilt: "tilt", eye_separation: "eye-separation", zero_parallax: "zero-parallax"};
    for (const [k, id] of Object.entries(fields)) if (typeof v[k] === "number") $(id).value = v[k];
  }
  return doc;
}
api("/api/state").then(startView).then(apply).then(schedulePreview);
