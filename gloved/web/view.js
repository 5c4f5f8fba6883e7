// gloved's hand view: the OpenXR hand skeleton of every glove, drawn on a canvas with a small
// perspective projection of our own, and the glove's numbers beside it. The data comes from
// the WebSocket of `glovectl view` (JSON messages, docs/wire-contract.md); the page draws the
// last pose of each glove once per display frame. No dependencies.
"use strict";

(function () {
  const FINGER_COLOURS = {
    palm: "#9aa3ae", wrist: "#9aa3ae", thumb: "#e6a85a", index: "#5aa9e6",
    middle: "#7bd389", ring: "#c88ae6", little: "#e6707a",
  };
  const HAND_SPACING = 0.22; // metres between two gloves' wrists
  const DEFAULT_VIEW = { yaw: -0.35, pitch: 0.75, dist: 0.3 };

  const state = {
    hello: null, // names of the joints and angles
    gloves: new Map(), // glove id -> {pose, status, latency, received, gaps, lastSeq}
    frames: 0, // display frames drawn with at least one hand
    firstDrawMs: null, // performance.now() when the first hand was drawn
    messages: 0,
    connected: false,
    view: { ...DEFAULT_VIEW },
  };
  window.gloveView = state; // for tests and the curious: the page's whole state

  // ------------------------------------------------------------------- the WebSocket
  const conn = document.getElementById("conn");

  function connect() {
    const ws = new WebSocket(`ws://${location.host}/ws?poses=latest`);
    ws.onopen = () => { state.connected = true; conn.textContent = "connected"; };
    ws.onclose = () => {
      state.connected = false;
      conn.textContent = "disconnected: retrying…";
      setTimeout(connect, 1000);
    };
    ws.onerror = () => { /* onclose follows and retries */ };
    ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
  }

  function glove(id) {
    let g = state.gloves.get(id);
    if (!g) {
      g = { pose: null, status: null, latency: null, received: 0, gaps: 0, lastSeq: null,
            card: null, dirty: true };
      state.gloves.set(id, g);
    }
    return g;
  }

  function onMessage(msg) {
    state.messages += 1;
    if (msg.type === "hello") { state.hello = msg; return; }
    if (!msg.glove) return;
    const g = glove(msg.glove);
    if (msg.type === "pose") {
      if (g.lastSeq !== null && msg.seq !== g.lastSeq + 1) g.gaps += 1;
      g.lastSeq = msg.seq;
      g.received += 1;
      g.pose = msg;
    } else if (msg.type === "latency") {
      g.latency = msg.latency;
    } else if (msg.type === "status") {
      g.status = msg.status;
    }
    g.dirty = true;
  }

  // ------------------------------------------------------------------- the camera
  const canvas = document.getElementById("hand");
  const ctx = canvas.getContext("2d");

  function camera(width, height) {
    const v = state.view;
    const cy = Math.cos(v.yaw), sy = Math.sin(v.yaw);
    const cp = Math.cos(v.pitch), sp = Math.sin(v.pitch);
    const focal = 0.9 * Math.min(width, height);
    const n = Math.max(1, state.gloves.size);
    const target = [(n - 1) * HAND_SPACING / 2, 0, -0.09];
    // world -> view: yaw about +Y, then pitch about +X; the eye on +Z at `dist`
    return function project(p) {
      const x = p[0] - target[0], y = p[1] - target[1], z = p[2] - target[2];
      const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;
      const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
      const depth = v.dist - z2;
      const k = focal / Math.max(depth, 1e-3);
      return [width / 2 + k * x1, height / 2 - k * y2, depth, k];
    };
  }

  function fingerOf(name) { return name.split("_")[0]; }

  function drawGrid(project) {
    ctx.strokeStyle = "#232831";
    ctx.lineWidth = 1;
    const n = Math.max(1, state.gloves.size);
    const x0 = -0.12, x1 = (n - 1) * HAND_SPACING + 0.12;
    ctx.beginPath();
    for (let z = 0.04; z >= -0.24; z -= 0.04) {
      const a = project([x0, -0.06, z]), b = project([x1, -0.06, z]);
      ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]);
    }
    for (let x = x0; x <= x1 + 1e-9; x += 0.04) {
      const a = project([x, -0.06, 0.04]), b = project([x, -0.06, -0.24]);
      ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]);
    }
    ctx.stroke();
  }

  function drawHand(pose, offset, project) {
    const names = state.hello ? state.hello.joints : null;
    const parents = state.hello ? state.hello.parents : null;
    if (!names || !parents) return false;
    const pts = pose.positions.map((p) => project([p[0] + offset, p[1], p[2]]));
    const items = [];
    for (let j = 0; j < pts.length; j++) {
      const parent = parents[j];
      if (parent >= 0 && names[j] !== "palm") {
        items.push({ kind: "bone", j, parent, depth: (pts[j][2] + pts[parent][2]) / 2 });
      }
      items.push({ kind: "joint", j, depth: pts[j][2] - 1e-4 });
    }
    items.sort((a, b) => b.depth - a.depth); // far first
    ctx.lineCap = "round";
    for (const it of items) {
      const p = pts[it.j];
      const colour = FINGER_COLOURS[fingerOf(names[it.j])] || "#ccc";
      if (it.kind === "bone") {
        const q = pts[it.parent];
        ctx.strokeStyle = colour;
        ctx.globalAlpha = 0.85;
        ctx.lineWidth = Math.max(2, 1.2 * pose.radii[it.j] * (p[3] + q[3]) / 2);
        ctx.beginPath(); ctx.moveTo(q[0], q[1]); ctx.lineTo(p[0], p[1]); ctx.stroke();
      } else {
        ctx.globalAlpha = 1;
        ctx.fillStyle = names[it.j] === "palm" ? "#5b636e" : "#e9edf2";
        const big = names[it.j] === "palm" || names[it.j] === "wrist";
        const r = Math.max(2, (big ? 0.25 : 0.45) * pose.radii[it.j] * p[3]);
        ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI); ctx.fill();
      }
    }
    ctx.globalAlpha = 1;
    return true;
  }

  function draw() {
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const project = camera(w, h);
    drawGrid(project);
    let drawn = false;
    const ids = [...state.gloves.keys()].sort();
    ids.forEach((id, i) => {
      const g = state.gloves.get(id);
      if (g.pose && drawHand(g.pose, i * HAND_SPACING, project)) {
        drawn = true;
        const label = project([i * HAND_SPACING, -0.02, 0.045]);
        ctx.fillStyle = "#9aa3ae"; ctx.font = "12px system-ui, sans-serif";
        ctx.textAlign = "center"; ctx.fillText(id, label[0], label[1]);
      }
    });
    if (drawn) {
      state.frames += 1;
      if (state.firstDrawMs === null) state.firstDrawMs = performance.now();
    }
    for (const id of ids) updateCard(id, state.gloves.get(id));
    requestAnimationFrame(draw);
  }

  // ------------------------------------------------------------------- the readouts
  const panel = document.getElementById("panel");

  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }

  function row(table, name, field) {
    const tr = el("tr");
    tr.appendChild(el("td", "n", name));
    const v = el("td", "v", "–");
    v.dataset.field = field; v.dataset.name = name;
    tr.appendChild(v);
    const bar = el("td", "bar"); const track = el("div", "track"); const fill = el("div", "fill");
    track.appendChild(fill); bar.appendChild(track); tr.appendChild(bar);
    table.appendChild(tr);
    return { v, fill };
  }

  function makeCard(id) {
    const card = el("div", "glove");
    card.dataset.glove = id;
    card.appendChild(el("h2", null, id));
    const meta = el("div", "meta", ""); meta.dataset.field = "meta"; card.appendChild(meta);
    const nums = el("div", "meta", ""); nums.dataset.field = "numbers"; card.appendChild(nums);
    card.appendChild(el("h3", null, "joint angles (°)"));
    const angles = el("table", "angles");
    const names = state.hello ? state.hello.angle_names : [];
    const angleRows = names.map((n) => row(angles, n, "angle"));
    card.appendChild(angles);
    card.appendChild(el("h3", null, "pattern ratios"));
    const ratios = el("table", "ratios");
    card.appendChild(ratios);
    const empty = document.getElementById("empty");
    if (empty) empty.remove();
    panel.appendChild(card);
    return { card, meta, nums, angleRows, ratios, ratioRows: new Map() };
  }

  function fmt(x, digits) { return typeof x === "number" ? x.toFixed(digits) : "–"; }

  function updateCard(id, g) {
    if (!g.dirty || !state.hello) return;
    g.dirty = false;
    if (!g.card) g.card = makeCard(id);
    const c = g.card, p = g.pose, st = g.status || {}, lat = g.latency;
    const hsize = p ? p.h_size_cm : st.h_size_cm;
    c.meta.textContent = `${st.state || "?"} · cal ${(p && p.cal) || st.cal || "?"} · ` +
      `${(p && p.hand) || "?"} hand · H_size ${hsize ? hsize.toFixed(1) + " cm" : "default"}`;
    let line = p ? `seq ${p.seq} · confidence ${fmt(p.confidence, 3)}` : "no pose yet";
    if (lat) {
      const t = lat.stages.total;
      line += ` · ${fmt(lat.rate_hz, 1)} Hz · read→put p50 ${fmt(t.p50 / 1e6, 2)} ms ` +
        `p99 ${fmt(t.p99 / 1e6, 2)} ms`;
    }
    if (p) line += ` · read→view ${fmt((p.t_view_ns - p.t_mono_ns) / 1e6, 2)} ms`;
    c.nums.textContent = line;
    c.nums.dataset.seq = p ? String(p.seq) : "";
    c.nums.dataset.confidence = p ? fmt(p.confidence, 3) : "";
    c.nums.dataset.rate = lat ? fmt(lat.rate_hz, 1) : "";
    if (!p) return;
    p.angles.forEach((a, i) => {
      const r = c.angleRows[i];
      if (!r) return;
      r.v.textContent = a.toFixed(1);
      r.fill.style.width = `${Math.min(100, Math.max(0, (a + 20) / 130 * 100))}%`;
    });
    for (const [name, value] of Object.entries(p.ratios)) {
      let r = c.ratioRows.get(name);
      if (!r) { r = row(c.ratios, name, "ratio"); c.ratioRows.set(name, r); }
      r.v.textContent = value.toFixed(3);
      r.fill.style.width = `${Math.min(100, Math.max(0, value * 100))}%`;
    }
  }

  // ------------------------------------------------------------------- the mouse
  let drag = null;
  canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    state.view.yaw += (e.clientX - drag[0]) * 0.01;
    state.view.pitch = Math.max(-1.5, Math.min(1.5, state.view.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    state.view.dist = Math.max(0.12, Math.min(2.0, state.view.dist * Math.exp(e.deltaY * 0.001)));
  }, { passive: false });
  canvas.addEventListener("dblclick", () => { state.view = { ...DEFAULT_VIEW }; });

  connect();
  requestAnimationFrame(draw);
})();
