// wbc's view of a run: the meshcat scene (left) and, beside it, the image planes, the error
// curve and the player (pause / play, a time slider, the speed). One page for both uses:
//   - live (`wbc serve`, `wbc sway --view`): served by wbc.app.server; the scene comes on
//     /ws/meshcat (meshcat's commands), the run on /ws/data (JSON, below);
//   - the recording (sway.html): the same page with the scene and the run embedded
//     (window.wbc_recording = {scene: [base64 msgpack commands], messages: [JSON messages]}),
//     opened from file:// with no network.
// Messages of the run:
//   {type: "meta", robot, scenario, solver, dt, duration, cameras: [{name, width, height}],
//    n_points, x_d, moving: [meshcat paths], camera_label, scene_commands,
//    curve (a task scenario's): {label, unit, legend: [the solid curve's name (e), the dashed one's (e_still)]}}
//   {type: "step", k, t, x, e, e_still, m}   x: the features at t (camera, point, (u, v));
//                                           m: the 4 x 4 matrices (column-major, flat) of the
//                                           `moving` objects; a value that is not finite is null
//   {type: "batch", messages: [...]}         what was published since the server's last frame
// The player keeps every step: it shows the latest as it comes (live) unless paused or moved
// back with the slider. Once the scene is in and a frame drawn, the page sets data-wbc-ready
// on <html> and "ready" in its title, for scripts (a headless screenshot) to wait for.
"use strict";
const COLOURS = ["#e41a1c", "#4daf4a", "#377eb8", "#ff7f00", "#984ea3", "#a65628"];
const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 4, 10];
const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
window.viewer = viewer;

const wbc = { meta: null, steps: [], planes: [], shown: -1, playing: true, speed: 1, clock: null, follow: true };
window.wbc = wbc;
const $ = (id) => document.getElementById(id);

function makePlanes(meta) {
  const box = $("images");
  box.innerHTML = "";
  wbc.planes = meta.cameras.map((cam) => {
    const div = document.createElement("div");
    div.className = "plane";
    const canvas = document.createElement("canvas");
    canvas.width = cam.width; canvas.height = cam.height;
    canvas.dataset.camera = cam.name;
    div.appendChild(canvas);
    div.appendChild(document.createTextNode(`${cam.name} image (${cam.width} × ${cam.height} px)`));
    box.appendChild(div);
    return canvas;
  });
}

// The rendered image a camera took last at or before step k (wbc.lab.render), if the run has any.
function frameBefore(k, c) {
  for (let i = Math.min(k, wbc.steps.length - 1); i >= 0; i--) {
    const f = wbc.steps[i].images;
    if (f) return f[c];
  }
  return null;
}

function drawPlanes(x, k) {
  const meta = wbc.meta, n = meta.n_points;
  wbc.planes.forEach((canvas, c) => {
    const g = canvas.getContext("2d");
    g.fillStyle = "#1e1e28"; g.fillRect(0, 0, canvas.width, canvas.height);
    const image = k === undefined ? null : frameBefore(k, c);
    if (image && image.complete) g.drawImage(image, 0, 0, canvas.width, canvas.height);
    g.strokeStyle = "#555"; g.strokeRect(0.5, 0.5, canvas.width - 1, canvas.height - 1);
    for (let i = 0; i < n; i++) {
      const j = 2 * (c * n + i), col = COLOURS[i % COLOURS.length];
      g.strokeStyle = col; g.lineWidth = 1.5;
      g.beginPath(); g.arc(meta.x_d[j], meta.x_d[j + 1], 7, 0, 2 * Math.PI); g.stroke();
      if (x && x[j] !== null && x[j + 1] !== null) {
        g.fillStyle = col; g.beginPath(); g.arc(x[j], x[j + 1], 3.5, 0, 2 * Math.PI); g.fill();
      }
    }
  });
}

function drawCurve(now) {
  const canvas = $("curve"), g = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, L = 40, B = 24;
  g.clearRect(0, 0, W, H);
  const T = Math.max(wbc.meta ? wbc.meta.duration : 1, 1e-3);
  const values = wbc.steps.flatMap((s) => [s.e, s.e_still]).filter((v) => v !== null);
  const ymax = Math.max(1, ...values) * 1.15;
  const X = (t) => L + (W - L - 8) * t / T, Y = (e) => H - B - (H - B - 8) * e / ymax;
  g.strokeStyle = "#999"; g.lineWidth = 1; g.beginPath(); g.moveTo(L, 8); g.lineTo(L, H - B); g.lineTo(W - 8, H - B); g.stroke();
  g.fillStyle = "#333"; g.font = "11px sans-serif";
  g.fillText(`${ymax.toFixed(1)}`, 4, 14); g.fillText("0", 26, H - B); g.fillText(`${T.toFixed(1)} s`, W - 44, H - 6); g.fillText("time", L + 4, H - 6);
  const line = (key, colour, dash) => {
    g.strokeStyle = colour; g.setLineDash(dash); g.lineWidth = 1.6; g.beginPath();
    let drawing = false;   // a null value (no image) breaks the line
    wbc.steps.forEach((s) => {
      if (s[key] === null) { drawing = false; return; }
      drawing ? g.lineTo(X(s.t), Y(s[key])) : g.moveTo(X(s.t), Y(s[key]));
      drawing = true;
    });
    g.stroke(); g.setLineDash([]);
  };
  line("e_still", "#777", [5, 4]);
  line("e", "#d62728", []);
  if (now !== undefined) {   // the time shown
    g.strokeStyle = "#1f77b4"; g.lineWidth = 1; g.beginPath(); g.moveTo(X(now), 8); g.lineTo(X(now), H - B); g.stroke();
  }
}

const fixed = (v) => (v === null ? "n/a" : v.toFixed(2));   // null: not a finite number (no image)

// Show step k: the scene's moving objects, the image planes, the curve with its cursor.
function show(k) {
  const s = wbc.steps[k];
  if (!s) return;
  wbc.shown = k;
  wbc.meta.moving.forEach((path, i) => {
    if (s.m) viewer.set_transform(path.split("/").filter((p) => p), s.m.slice(16 * i, 16 * i + 16));
  });
  viewer.set_dirty();
  drawPlanes(s.x, k); drawCurve(s.t);
  const c = wbc.meta.curve;   // a task scenario's two curves, named by the header
  $("status").textContent = c
    ? `t = ${s.t.toFixed(2)} s · ${c.legend[0]} = ${fixed(s.e)} ${c.unit} (${c.legend[1]}: ${fixed(s.e_still)} ${c.unit})`
    : `t = ${s.t.toFixed(2)} s · |x − x_d| of point 1 = ${fixed(s.e)} px (not moving: ${fixed(s.e_still)} px)`;
  const seek = $("seek");
  seek.max = String(Math.max(wbc.steps.length - 1, 0)); seek.value = String(k);
  $("clock").textContent = `${s.t.toFixed(2)} / ${wbc.meta.duration.toFixed(2)} s`;
}

// Ready: a step is drawn and the whole scene is in (live: meshcat's socket has delivered the
// scene's commands, as many as the run's header says; the recording holds its scene).
function markReady() {
  if (document.documentElement.dataset.wbcReady || wbc.shown < 0) return;
  if (wbc.live && viewer.num_messages_received < wbc.meta.scene_commands) return;
  document.documentElement.dataset.wbcReady = "1";
  document.title = `${document.title} · ready`;
}

function take(msg) {   // one message of the run; true if it is a step
  if (msg.type === "meta") {
    wbc.meta = msg; wbc.steps = []; wbc.shown = -1; wbc.follow = true; wbc.clock = null;
    $("title").textContent = `wbc — ${msg.robot}, ${msg.scenario} (${msg.solver})`;
    $("curve-label").textContent = msg.curve ? msg.curve.label : `‖x − x_d‖, point 1, camera ${msg.camera_label} [px]`;
    if (msg.curve) {
      $("legend-solid").textContent = `━ ${msg.curve.legend[0]}`;
      $("legend-dashed").textContent = `┅ ${msg.curve.legend[1]}`;
    }
    makePlanes(msg); drawPlanes(null); drawCurve();
  } else if (msg.type === "step" && wbc.meta) {
    if (msg.frames) {   // rendered images: decoded once, drawn under the features from here on
      msg.images = msg.frames.map((url) => {
        const im = new Image();
        im.onload = () => { if (wbc.shown >= 0) show(wbc.shown); };
        im.src = url;
        return im;
      });
    }
    wbc.steps.push(msg);
    return true;
  }
  return false;
}

// The player: while playing, the shown time advances at `speed` x real time; live, it stays
// on the newest step as steps come (`follow`), until paused or moved back.
function tick(now) {
  markReady();
  if (wbc.playing && wbc.steps.length) {
    const last = wbc.steps.length - 1;
    if (wbc.follow && wbc.live) {
      if (wbc.shown !== last) show(last);
    } else {
      if (wbc.clock === null) wbc.clock = { wall: now, t: wbc.steps[Math.max(wbc.shown, 0)].t };
      const t = wbc.clock.t + (now - wbc.clock.wall) / 1000 * wbc.speed;
      let k = Math.max(wbc.shown, 0);
      while (k < last && wbc.steps[k + 1].t <= t) k++;
      if (k !== wbc.shown) show(k);
      if (k === last && !wbc.live) setPlaying(false);   // the recording ends paused at its end
      if (k === last && wbc.live) wbc.follow = true;     // caught up: follow the run again
    }
  }
  requestAnimationFrame(tick);
}

function setPlaying(on) {
  if (on && !wbc.live && wbc.shown >= wbc.steps.length - 1) show(0);   // play again from the start
  wbc.playing = on; wbc.clock = null;
  $("play").textContent = on ? "pause" : "play";
}

function controls() {
  $("play").onclick = () => setPlaying(!wbc.playing);
  $("seek").oninput = (ev) => { wbc.follow = false; wbc.clock = null; show(Number(ev.target.value)); };
  const speed = $("speed");
  SPEEDS.forEach((v) => { const o = document.createElement("option"); o.value = String(v); o.textContent = `${v}×`; speed.appendChild(o); });
  speed.value = "1";
  speed.onchange = (ev) => { wbc.speed = Number(ev.target.value); wbc.clock = null; };
}

// for scripts and tests: seek to time t (s) and draw that step
wbc.seek = (t) => {
  wbc.follow = false; wbc.clock = null;
  let k = 0;
  while (k < wbc.steps.length - 1 && wbc.steps[k + 1].t <= t) k++;
  show(k);
  return k;
};

function live() {
  wbc.live = true;
  viewer.connect(`ws://${location.host}/ws/meshcat`);
  const ws = new WebSocket(`ws://${location.host}/ws/data`);
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    // the server sends what was published since its last frame as one batch
    (msg.type === "batch" ? msg.messages : [msg]).forEach(take);
  };
  ws.onclose = () => { $("status").textContent = "disconnected from wbc"; };
}

function recording(rec) {
  wbc.live = false;
  for (const b64 of rec.scene) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }
  rec.messages.forEach(take);
  setPlaying(false);
  show(0);
}

controls();
if (window.wbc_recording) recording(window.wbc_recording); else live();
requestAnimationFrame(tick);
