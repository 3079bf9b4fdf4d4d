// The brickcast viewer: sends camera and settings, shows the frames the server streams back.
// Protocol: docs/viewer.md. No build step, nothing fetched but from the server itself.

const params = new URLSearchParams(location.search);
const token = params.get("token") || "";
const side = Math.max(16, Math.min(2048, parseInt(params.get("size") || "512", 10) || 512));

const $ = (id) => document.getElementById(id);
const canvas = $("canvas");
canvas.width = side;
canvas.height = side;
const ctx = canvas.getContext("2d");

// ---- vectors -------------------------------------------------------------------------------
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => Math.sqrt(dot(a, a));
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const normalize = (a) => scale(a, 1 / norm(a));
function rotate(v, axis, angle) {
  // Rodrigues' rotation of v about the unit axis.
  const c = Math.cos(angle), s = Math.sin(angle);
  return add(add(scale(v, c), scale(cross(axis, v), s)), scale(axis, dot(axis, v) * (1 - c)));
}
// The camera's right and true up, as the renderer derives them (crates/render/src/camera.rs).
function basis(view, up) {
  const d = normalize(view);
  let u0 = normalize(up);
  if (Math.abs(dot(d, u0)) > 0.999) {
    u0 = [0, 0, 1];
    if (Math.abs(dot(d, u0)) > 0.999) u0 = [0, 1, 0];
  }
  const r = normalize(cross(d, u0));
  return { d, r, u: cross(r, d) };
}

// ---- state ---------------------------------------------------------------------------------
let hello = null;
let store = null; // the hello entry of the chosen store
const state = {
  store: 0,
  view: [0, 0, 1], up: [0, 1, 0], zoom: 1, focus: null, step: 1,
  preset: "linear", range: [0, 1], opacity: 1,
  compositing: "ea", shading: false, level: 0, crop: null,
  // The isosurface's threshold (data units; null: the middle of the range) and attenuated
  // MIP's attenuation.
  iso: null, attenuation: 0.05,
  // A store of several channels: one row each, `{channel, color, range, on}` (null: the
  // store has one channel and the transfer function above applies).
  channels: null,
};
const viewer = { ready: false, metrics: [], errors: [], lastExact: null, state, sent: 0 };
// The browser test's view of the page: only with `&test-hooks` in the URL (never otherwise).
if (new URLSearchParams(location.search).has("test-hooks")) {
  window.__viewer = viewer;
  viewer.socket = () => ws;
}

function boxCentre() { return scale(store.extent, 0.5); }
function radius() { return 0.5 * norm(store.extent) || 0.5; }
function pixelSize() { return (2 * radius()) / side / state.zoom; }

function request(interactive, id) {
  return {
    type: "render", id, store: state.store, interactive,
    camera: {
      view: state.view, up: state.up, width: side, height: side, zoom: state.zoom,
      step: state.step, focus: state.focus, crop: state.crop,
    },
    tf: { preset: state.preset, range: state.range, opacity: state.opacity },
    compositing: state.compositing, shading: state.shading, level: state.level,
    attenuation: state.attenuation, iso_threshold: state.iso,
    ...(state.channels ? { channels: state.channels } : {}),
  };
}

// ---- the connection: at most two requests in flight, newest wins ----------------------------
let ws = null;
let nextId = 1;
let inflight = 0;
let wantCoarse = false, wantExact = false;
let eventAt = null; // the first input event not yet in a sent request
let exactTimer = null;
let shownId = 0;
const sentMeta = new Map();

// The connection, re-opened with backoff (0.5 s, doubling to 10 s) when it closes, unless the
// server closed it for this client's own fault (1008: too many bad messages) or the token.
let retryMs = 500;
// No request before this time: the server's `retry_ms` after it dropped one at its rate limit.
let holdUntil = 0;
let holdTimer = null;

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  ws = new WebSocket(`${scheme}://${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { retryMs = 500; };
  ws.onmessage = (e) => (typeof e.data === "string" ? onText(JSON.parse(e.data)) : onFrame(e.data));
  ws.onclose = (e) => {
    // Nothing more comes for the requests in flight: every slot is free again.
    inflight = 0;
    sentMeta.clear();
    const why = `disconnected (${e.code}${e.reason ? ": " + e.reason : ""})`;
    if (e.code === 1008) return showStats(why, true);
    showStats(`${why}; reconnecting in ${(retryMs / 1000).toFixed(1)} s`, true);
    setTimeout(connect, retryMs);
    retryMs = Math.min(10000, 2 * retryMs);
  };
}

function pump() {
  const wait = holdUntil - performance.now();
  if (wait > 0) {
    if (holdTimer === null) holdTimer = setTimeout(() => { holdTimer = null; pump(); }, wait);
    return;
  }
  while (ws && ws.readyState === WebSocket.OPEN && inflight < 2 && (wantExact || wantCoarse)) {
    const interactive = !wantExact;
    wantExact = false;
    wantCoarse = false;
    const id = nextId++;
    sentMeta.set(id, { eventAt: eventAt ?? performance.now(), interactive });
    eventAt = null;
    inflight++;
    viewer.sent++;
    ws.send(JSON.stringify(request(interactive, id)));
  }
}

// Something changed: a coarse frame now, the exact one when input rests for 150 ms.
function changed(exactNow = false) {
  if (eventAt === null) eventAt = performance.now();
  clearTimeout(exactTimer);
  if (exactNow) {
    wantCoarse = false;
    wantExact = true;
  } else {
    wantCoarse = true;
    exactTimer = setTimeout(() => { wantCoarse = false; wantExact = true; pump(); }, 150);
  }
  pump();
}

function replied(id) {
  if (sentMeta.has(id)) {
    inflight = Math.max(0, inflight - 1);
    const m = sentMeta.get(id);
    sentMeta.delete(id);
    pump();
    return m;
  }
  return null;
}

function onText(msg) {
  if (msg.type === "hello") return onHello(msg);
  if (msg.type === "cancelled") return void replied(msg.id);
  if (msg.type === "error") {
    viewer.errors.push(msg);
    if (msg.retry_ms !== undefined) holdUntil = performance.now() + msg.retry_ms;
    // Every reply names its request; one that cannot (the server found no id in what it got)
    // settles the oldest request in flight, so that a slot is never lost.
    let m = replied(msg.id);
    if (m === null && msg.id == null && sentMeta.size > 0) m = replied(sentMeta.keys().next().value);
    if (msg.retry_ms !== undefined) {
      // Dropped at the rate limit: asked again once the server takes requests.
      if (m && !m.interactive) wantExact = true;
      else if (m) wantCoarse = true;
      pump();
      return;
    }
    showStats(`error: ${msg.message}`, true);
  }
}

async function onFrame(buf) {
  const n = new DataView(buf).getUint32(0, true);
  const head = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const bytes = new Uint8Array(buf, 4 + n);
  const meta = replied(head.id);
  // Not a request of this page (or one sent before a reconnect): not shown.
  if (meta === null || head.id < shownId) return;
  const blob = new Blob([bytes], { type: head.format === "png" ? "image/png" : "image/jpeg" });
  const bitmap = await createImageBitmap(blob);
  if (head.id < shownId) return;
  shownId = head.id;
  ctx.imageSmoothingEnabled = !head.exact;
  ctx.clearRect(0, 0, side, side);
  ctx.drawImage(bitmap, 0, 0, side, side);
  bitmap.close();
  const now = performance.now();
  const latency = meta ? now - meta.eventAt : null;
  viewer.metrics.push({ id: head.id, exact: head.exact, shownAt: now, latency, level: head.level,
    total_ms: head.stats.total_ms, bytes: head.stats.bytes, width: head.width });
  if (viewer.metrics.length > 10000) viewer.metrics.splice(0, 5000);
  if (head.exact) {
    viewer.lastExact = { id: head.id, png: bytes.slice(), command: head.command, shownAt: now, header: head };
    $("command").textContent = head.command;
  }
  $("level-shown").textContent = `shown: ${head.level}`;
  const s = head.stats;
  showStats(`${head.exact ? "exact" : "coarse"} ${head.width}×${head.height} · level ${head.level} · ` +
    `${s.total_ms.toFixed(1)} ms · read ${(s.bytes_read / 1048576).toFixed(1)} MiB (${s.bricks_read} bricks) · ` +
    `cache hits ${s.cache_hits} · skipped ${s.bricks_skipped}` + (latency !== null ? ` · latency ${latency.toFixed(0)} ms` : ""));
}

function showStats(text, bad = false) {
  const el = $("stats");
  el.textContent = text;
  el.style.color = bad ? "#e77" : "";
}

// ---- the panel -----------------------------------------------------------------------------
function option(sel, value, text) {
  const o = document.createElement("option");
  o.value = value;
  o.textContent = text;
  sel.appendChild(o);
}

function onHello(msg) {
  // After a reconnect to the same stores and presets, the view stays as it was.
  const same = hello !== null && JSON.stringify([hello.stores, hello.presets]) === JSON.stringify([msg.stores, msg.presets]);
  hello = msg;
  if (same) {
    viewer.ready = true;
    return changed(true);
  }
  const ss = $("store");
  ss.replaceChildren();
  msg.stores.forEach((s) => option(ss, s.index, `${s.name} (${s.dims.join("×")})`));
  const ps = $("preset");
  ps.replaceChildren();
  msg.presets.forEach((p) => option(ps, p.name, p.name));
  chooseStore(0, msg.initial_preset);
  viewer.ready = true;
  changed();
}

function chooseStore(i, preset) {
  state.store = i;
  store = hello.stores[i];
  $("store").value = String(i);
  const ls = $("level");
  ls.replaceChildren();
  store.levels.forEach((l) => option(ls, l.level, `${l.level} (${l.dims.join("×")})`));
  state.level = 0;
  $("shading").disabled = store.halo < 2;
  state.shading = false;
  $("shading").checked = false;
  // An isosurface is shaded: a store with a halo of 1 cannot show one. A store of several
  // channels composites them by emission–absorption, MIP or MinIP (docs/rendering.md
  // § Channels).
  const several = (store.channels || 1) > 1;
  const forChannels = ["ea", "mip", "minip"];
  for (const o of $("compositing").options) {
    o.disabled = (o.value === "iso" && store.halo < 2) || (several && !forChannels.includes(o.value));
  }
  if ($("compositing").selectedOptions[0].disabled) {
    state.compositing = "ea";
    $("compositing").value = "ea";
    placeModeRows();
  }
  $("shading").disabled = store.halo < 2 || several;
  state.iso = null;
  buildChannels();
  buildCrop();
  resetCamera();
  choosePreset(preset || state.preset);
}

function choosePreset(name) {
  state.preset = name;
  $("preset").value = name;
  const p = hello.presets.find((q) => q.name === name);
  // A preset's own range, else the store's automatic range (what `render` uses without
  // --tf-range).
  const auto = store.auto_range || store.histogram_range;
  state.range = p && p.range ? [p.range[0], p.range[1]] : [auto[0], auto[1]];
  placeRangeSliders();
  placeModeRows();
  drawHistogram();
}

const [hlo, hhi] = [() => store.histogram_range[0], () => store.histogram_range[1]];
const toValue = (t) => hlo() + (hhi() - hlo()) * (t / 1000);
const toSlider = (v) => Math.round(((v - hlo()) / (hhi() - hlo())) * 1000);
const fmt = (v) => (Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3));

function placeRangeSliders() {
  $("lo").value = toSlider(state.range[0]);
  $("hi").value = toSlider(state.range[1]);
  $("lo-v").textContent = fmt(state.range[0]);
  $("hi-v").textContent = fmt(state.range[1]);
}

function drawHistogram() {
  const h = $("histogram");
  const g = h.getContext("2d");
  const bins = store.histogram;
  const top = Math.log1p(Math.max(...bins));
  g.clearRect(0, 0, h.width, h.height);
  g.fillStyle = "#567";
  bins.forEach((c, i) => {
    const y = top > 0 ? (Math.log1p(c) / top) * h.height : 0;
    g.fillRect((i * h.width) / bins.length, h.height - y, Math.ceil(h.width / bins.length), y);
  });
  g.fillStyle = "rgba(255,200,80,0.25)";
  const x0 = (toSlider(state.range[0]) / 1000) * h.width;
  const x1 = (toSlider(state.range[1]) / 1000) * h.width;
  g.fillRect(x0, 0, Math.max(1, x1 - x0), h.height);
  // The isosurface's threshold: a line across.
  if (state.compositing === "iso") {
    g.fillStyle = "#e44";
    g.fillRect((toSlider(isoValue()) / 1000) * h.width - 1, 0, 2, h.height);
  }
  // The automatic range: two ticks at the top.
  if (store.auto_range) {
    g.fillStyle = "#fc6";
    for (const v of store.auto_range) {
      g.fillRect((toSlider(v) / 1000) * h.width - 1, 0, 2, 8);
    }
    h.title = `automatic range ${fmt(store.auto_range[0])}–${fmt(store.auto_range[1])} (${store.auto_preset}): ${store.auto_reason}`;
  }
}

// The threshold shown and sent: the slider's, else the middle of the range (the default).
function isoValue() {
  return state.iso === null ? 0.5 * (state.range[0] + state.range[1]) : state.iso;
}

function placeModeRows() {
  $("iso-row").hidden = state.compositing !== "iso";
  $("attenuation-row").hidden = state.compositing !== "attenuated_mip";
  $("iso").value = toSlider(isoValue());
  $("iso-v").textContent = fmt(isoValue());
  $("attenuation-v").textContent = state.attenuation.toPrecision(3);
}

function onRange(which) {
  let lo = toValue(+$("lo").value), hi = toValue(+$("hi").value);
  if (which === "lo" && lo >= hi) lo = state.range[0];
  if (which === "hi" && hi <= lo) hi = state.range[1];
  state.range = [lo, hi];
  placeRangeSliders();
  drawHistogram();
  changed();
}

// The colours a channel row offers (brickcast's channel colours, docs/rendering.md § Channels),
// in the order the store's channels get them by default.
const CHANNEL_COLOURS = ["green", "magenta", "cyan", "yellow", "red", "blue", "white"];

// One row per channel of a store of several: shown, colour, and a value range over the
// channel's own values (starting there, as `render` does without --channel-tf).
function buildChannels() {
  const fs = $("channels");
  fs.querySelectorAll(".channel").forEach((r) => r.remove());
  const n = store.channels || 1;
  fs.hidden = n < 2;
  $("tf").hidden = n >= 2;
  if (n < 2) { state.channels = null; return; }
  state.channels = [];
  for (let c = 0; c < n; c++) {
    const [vlo, vhi] = store.channel_ranges[c];
    const lo = Math.min(0, vlo), hi = vhi > lo ? vhi : lo + 1;
    const ch = { channel: c, color: CHANNEL_COLOURS[c % CHANNEL_COLOURS.length], range: [lo, hi], on: true };
    state.channels.push(ch);
    const row = document.createElement("div");
    row.className = "channel";
    row.id = `channel-${c}`;
    const on = Object.assign(document.createElement("input"), { type: "checkbox", checked: true, id: `channel-${c}-on` });
    on.addEventListener("change", () => { ch.on = on.checked; changed(true); });
    const label = Object.assign(document.createElement("span"), { textContent: `channel ${c}` });
    const colour = document.createElement("select");
    colour.id = `channel-${c}-color`;
    CHANNEL_COLOURS.forEach((name) => option(colour, name, name));
    colour.value = ch.color;
    colour.addEventListener("change", () => { ch.color = colour.value; changed(true); });
    const range = document.createElement("div");
    range.className = "range";
    const sliders = ["lo", "hi"].map((which, i) => {
      const input = Object.assign(document.createElement("input"), { type: "range", min: 0, max: 1000, value: i * 1000 });
      const out = document.createElement("output");
      out.textContent = fmt(ch.range[i]);
      input.addEventListener("input", () => {
        const v = lo + (hi - lo) * (+input.value / 1000);
        const other = ch.range[1 - i];
        if ((i === 0 && v >= other) || (i === 1 && v <= other)) return;
        ch.range[i] = v;
        out.textContent = fmt(v);
        changed();
      });
      return [input, out];
    });
    range.append(sliders[0][0], sliders[0][1], sliders[1][0], sliders[1][1]);
    row.append(on, label, colour, range);
    fs.appendChild(row);
  }
}

function buildCrop() {
  const fs = $("crop");
  fs.querySelectorAll("label").forEach((l) => l.remove());
  ["x0", "x1", "y0", "y1", "z0", "z1"].forEach((name, i) => {
    const axis = i >> 1;
    const l = document.createElement("label");
    l.textContent = name;
    const input = document.createElement("input");
    Object.assign(input, { type: "range", min: 0, max: store.dims[axis] - 1, step: 1, id: `crop-${name}` });
    input.value = i % 2 ? store.dims[axis] - 1 : 0;
    input.addEventListener("input", onCrop);
    l.appendChild(input);
    fs.appendChild(l);
  });
  state.crop = null;
}

function onCrop() {
  const v = ["x0", "x1", "y0", "y1", "z0", "z1"].map((n) => +$(`crop-${n}`).value);
  for (let a = 0; a < 3; a++) if (v[2 * a] > v[2 * a + 1]) v[2 * a + 1] = v[2 * a];
  const whole = v.every((x, i) => x === (i % 2 ? store.dims[i >> 1] - 1 : 0));
  state.crop = whole ? null : v;
  changed();
}

function resetCamera() {
  Object.assign(state, { view: [0, 0, 1], up: [0, 1, 0], zoom: 1, focus: null });
}

// ---- the mouse -----------------------------------------------------------------------------
let drag = null;
canvas.addEventListener("pointerdown", (e) => {
  canvas.setPointerCapture(e.pointerId);
  drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey };
});
canvas.addEventListener("pointermove", (e) => {
  if (!drag || !store) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  if (dx === 0 && dy === 0) return;
  drag.x = e.clientX;
  drag.y = e.clientY;
  const b = basis(state.view, state.up);
  if (drag.pan) {
    const p = pixelSize() * (side / canvas.clientWidth);
    const f = state.focus ?? boxCentre();
    state.focus = add(add(f, scale(b.r, -dx * p)), scale(b.u, dy * p));
  } else {
    // Orbit about the focus: horizontal motion turns about the true up, vertical about right.
    let d = rotate(b.d, b.u, dx * 0.01);
    let u = b.u;
    const r = normalize(cross(d, u));
    d = rotate(d, r, dy * 0.01);
    u = rotate(u, r, dy * 0.01);
    state.view = d;
    state.up = u;
  }
  changed();
});
const endDrag = () => {
  if (drag) {
    drag = null;
    changed(true);
  }
};
canvas.addEventListener("pointerup", endDrag);
canvas.addEventListener("pointercancel", endDrag);
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  state.zoom = Math.min(1000, Math.max(0.05, state.zoom * Math.exp(-e.deltaY * 0.0015)));
  changed();
}, { passive: false });
canvas.addEventListener("dblclick", (e) => {
  // Recentre: the point under the cursor (in the focal plane) becomes the focus.
  const rect = canvas.getBoundingClientRect();
  const k = side / rect.width;
  const x = (e.clientX - rect.left) * k - side / 2, y = (e.clientY - rect.top) * k - side / 2;
  const b = basis(state.view, state.up);
  const p = pixelSize();
  state.focus = add(add(state.focus ?? boxCentre(), scale(b.r, x * p)), scale(b.u, -y * p));
  changed(true);
});
window.addEventListener("keydown", (e) => {
  if ((e.key === "r" || e.key === "R") && !(e.target instanceof HTMLInputElement) && store) {
    resetCamera();
    changed(true);
  }
});

// ---- controls ------------------------------------------------------------------------------
$("store").addEventListener("change", (e) => { chooseStore(+e.target.value); changed(true); });
$("preset").addEventListener("change", (e) => { choosePreset(e.target.value); changed(true); });
$("lo").addEventListener("input", () => onRange("lo"));
$("hi").addEventListener("input", () => onRange("hi"));
$("opacity").addEventListener("input", (e) => {
  state.opacity = Math.pow(2, +e.target.value);
  $("opacity-v").textContent = state.opacity.toFixed(2);
  changed();
});
$("compositing").addEventListener("change", (e) => {
  state.compositing = e.target.value;
  $("shading").disabled = state.compositing !== "ea" || store.halo < 2;
  if (state.compositing !== "ea") { state.shading = false; $("shading").checked = false; }
  placeModeRows();
  drawHistogram();
  changed(true);
});
$("iso").addEventListener("input", (e) => {
  state.iso = toValue(+e.target.value);
  placeModeRows();
  drawHistogram();
  changed();
});
$("attenuation").addEventListener("input", (e) => {
  state.attenuation = Math.pow(10, +e.target.value);
  placeModeRows();
  changed();
});
$("shading").addEventListener("change", (e) => { state.shading = e.target.checked; changed(true); });
$("level").addEventListener("change", (e) => { state.level = +e.target.value; changed(true); });
$("reset").addEventListener("click", () => { resetCamera(); changed(true); });
$("save").addEventListener("click", () => {
  if (!viewer.lastExact) return;
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([viewer.lastExact.png], { type: "image/png" }));
  a.download = "brickcast-view.png";
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
});
$("copy").addEventListener("click", async () => {
  if (!viewer.lastExact) return;
  try {
    await navigator.clipboard.writeText(viewer.lastExact.command);
    $("copy").textContent = "Copied";
  } catch {
    const range = document.createRange();
    range.selectNodeContents($("command"));
    getSelection().removeAllRanges();
    getSelection().addRange(range);
    $("copy").textContent = "Selected";
  }
  setTimeout(() => ($("copy").textContent = "Copy command"), 1200);
});
$("opacity-v").textContent = "1.00";

connect();
