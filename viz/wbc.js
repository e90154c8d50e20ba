// wbc live view: the meshcat viewer (left) and the image planes and error curve (right).
// Served by wbc.server; everything is local (no CDN). Messages on /ws/data (JSON):
//   {type: "meta", robot, scenario, solver, dt, duration, cameras: [{name, width, height}], n_points, x_d}
//   {type: "step", k, t, x, e, e_still}      x: features of the image at t (camera, point, (u, v));
//                                           a value that is not a finite number is null
//   {type: "batch", messages: [...]}         what was published since the server's last frame
"use strict";
const COLOURS = ["#e41a1c", "#4daf4a", "#377eb8", "#ff7f00", "#984ea3", "#a65628"];
const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
window.viewer = viewer;
viewer.connect(`ws://${location.host}/ws/meshcat`);

const wbc = { meta: null, steps: [], planes: [] };
window.wbc = wbc;

function makePlanes(meta) {
  const box = document.getElementById("images");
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

function drawPlanes(x) {
  const meta = wbc.meta, n = meta.n_points;
  wbc.planes.forEach((canvas, c) => {
    const g = canvas.getContext("2d");
    g.fillStyle = "#1e1e28"; g.fillRect(0, 0, canvas.width, canvas.height);
    g.strokeStyle = "#555"; g.strokeRect(0.5, 0.5, canvas.width - 1, canvas.height - 1);
    for (let i = 0; i < n; i++) {
      const j = 2 * (c * n + i), col = COLOURS[i % COLOURS.length];
      g.strokeStyle = col; g.lineWidth = 1.5;
      g.beginPath(); g.arc(meta.x_d[j], meta.x_d[j + 1], 7, 0, 2 * Math.PI); g.stroke();
      if (x) { g.fillStyle = col; g.beginPath(); g.arc(x[j], x[j + 1], 3.5, 0, 2 * Math.PI); g.fill(); }
    }
  });
}

function drawCurve() {
  const canvas = document.getElementById("curve"), g = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, L = 40, B = 24;
  g.clearRect(0, 0, W, H);
  const T = Math.max(wbc.meta ? wbc.meta.duration : 1, 1e-3);
  const ymax = Math.max(1, ...wbc.steps.map((s) => Math.max(s.e, s.e_still))) * 1.15;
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
}

function connectData() {
  const ws = new WebSocket(`ws://${location.host}/ws/data`);
  const fixed = (v) => (v === null ? "n/a" : v.toFixed(2));   // null: not a finite number (no image)
  const take = (msg) => {   // one message; true if it is a step to show
    if (msg.type === "meta") {
      wbc.meta = msg; wbc.steps = [];
      document.getElementById("title").textContent = `wbc — ${msg.robot}, ${msg.scenario} (${msg.solver})`;
      makePlanes(msg); drawPlanes(null); drawCurve();
    } else if (msg.type === "step" && wbc.meta) {
      wbc.steps.push(msg);
      return true;
    }
    return false;
  };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    // the server sends what was published since its last frame as one batch
    const steps = (msg.type === "batch" ? msg.messages : [msg]).filter(take);
    if (!steps.length) return;
    const last = steps[steps.length - 1];
    document.getElementById("status").textContent =
      `t = ${last.t.toFixed(2)} s · |x − x_d| of point 1 = ${fixed(last.e)} px (not moving: ${fixed(last.e_still)} px)`;
    drawPlanes(last.x); drawCurve();
  };
  ws.onclose = () => { document.getElementById("status").textContent = "disconnected from wbc"; };
}
connectData();
