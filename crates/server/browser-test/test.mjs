// The viewer in a real browser: Debian's chromium driven by puppeteer-core.
//
// Starts `brickcast serve`, opens the page, and checks that a first frame appears (its time is
// reported against a 3 s target, not asserted),
// that a drag changes the image, and that the final (exact) frame equals, pixel for pixel, the
// PNG its "copy command" renders. Prints the frame rate while dragging, the median latency
// from a mouse event to the frame it caused, and the time to the exact frame after the mouse
// stops. Environment: BRICKCAST (the binary), STORE, TF (optional), CHROMIUM (default
// `chromium`), SIZE (canvas side, default 512), SCREENSHOT (a path: keep a screenshot),
// MEMORY (--memory), DRAG_MS (default 2000), RESULTS (a path: write the figures as JSON).

import { spawn, execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join, resolve } from "node:path";
import puppeteer from "puppeteer-core";
import pngjs from "pngjs";

const env = process.env;
const bin = resolve(env.BRICKCAST || "target/release/brickcast");
const store = env.STORE;
const side = parseInt(env.SIZE || "512", 10);
const dragMs = parseInt(env.DRAG_MS || "2000", 10);
if (!store) throw new Error("STORE must name a store");

let passed = 0, failed = 0;
function check(ok, what) {
  console.log(`${ok ? "ok" : "FAILED"}: ${what}`);
  ok ? passed++ : failed++;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? (s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2) : NaN;
};

const args = ["serve", store, "--port", "0"];
// Optional: a store of several channels, for the page's channel rows.
if (env.STORE2) args.splice(2, 0, env.STORE2);
if (env.TF) args.push("--tf", env.TF);
if (env.MEMORY) args.push("--memory", env.MEMORY);
const server = spawn(bin, args, { stdio: ["ignore", "pipe", "inherit"] });
const serverExit = new Promise((r) => server.on("exit", (code, signal) => r({ code, signal })));
const url = await new Promise((res, rej) => {
  let out = "";
  const t = setTimeout(() => rej(new Error(`no URL from brickcast serve: ${out}`)), 60000);
  server.stdout.on("data", (d) => {
    out += d;
    const m = out.match(/http:\/\/\S+/);
    if (m) { clearTimeout(t); res(m[0]); }
  });
  server.on("exit", (c) => rej(new Error(`brickcast serve exited (${c}): ${out}`)));
});
console.log(`server: ${url.replace(/token=\w+/, "token=…")}`);

const browser = await puppeteer.launch({
  executablePath: env.CHROMIUM || "chromium",
  headless: true,
  args: ["--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu", "--hide-scrollbars"],
});
let results = {};
try {
  const page = await browser.newPage();
  page.on("pageerror", (e) => console.log(`page error: ${e.message}`));
  await page.setViewport({ width: side + 360, height: Math.max(side + 80, 700) });
  const t0 = Date.now();
  await page.goto(`${url}&size=${side}&test-hooks`);
  let first = null;
  try {
    // A hang check, not a timing bound (the machine may be loaded): the time to the first
    // frame is a figure, reported below against its 3 s target.
    await page.waitForFunction(() => window.__viewer && window.__viewer.metrics.length > 0, { timeout: 30000, polling: 10 });
    first = Date.now() - t0;
  } catch {}
  check(first !== null, `a first frame appears (${first ?? "none"} ms; target 3 s, ${first !== null && first <= 3000 ? "met" : "missed"})`);
  await page.waitForFunction(() => window.__viewer.lastExact !== null, { timeout: 120000 });
  const firstExact = Date.now() - t0;
  const pixels = () => page.evaluate(() => {
    const c = document.getElementById("canvas");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let h = 2166136261;
    for (let i = 0; i < d.length; i += 7) h = Math.imul(h ^ d[i], 16777619) >>> 0;
    return h;
  });
  const before = await pixels();
  const box = await (await page.$("#canvas")).boundingBox();
  const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  const dragAt = await page.evaluate(() => performance.now());
  const steps = Math.max(10, Math.round(dragMs / 16));
  for (let i = 1; i <= steps; i++) {
    // A circle of radius 60 px: the view keeps changing, at about 60 events per second.
    const a = (2 * Math.PI * i) / steps;
    await page.mouse.move(cx + 60 * Math.sin(a), cy + 30 * (1 - Math.cos(a)));
    await sleep(16);
  }
  const upAt = await page.evaluate(() => performance.now());
  await page.mouse.up();
  await page.waitForFunction((t) => window.__viewer.lastExact && window.__viewer.lastExact.shownAt > t,
    { timeout: 120000, polling: 5 }, upAt);
  const m = await page.evaluate((a, b) => {
    const v = window.__viewer;
    const drag = v.metrics.filter((f) => f.shownAt > a && f.shownAt <= b && !f.exact);
    return { drag, exact: { shownAt: v.lastExact.shownAt, header: v.lastExact.header }, sent: v.sent };
  }, dragAt, upAt);
  const after = await pixels();
  check(after !== before, "a drag changes the image");
  const fps = m.drag.length / ((upAt - dragAt) / 1000);
  const latencies = m.drag.map((f) => f.latency).filter((x) => x !== null);
  const exactAfter = m.exact.shownAt - upAt;
  const exactRender = m.exact.header.stats.total_ms;
  results = {
    size: side, first_frame_ms: first, first_exact_ms: firstExact, drag_s: (upAt - dragAt) / 1000,
    drag_frames: m.drag.length, fps: +fps.toFixed(1),
    latency_median_ms: +median(latencies).toFixed(1), latency_max_ms: +Math.max(...latencies).toFixed(1),
    coarse_levels: [...new Set(m.drag.map((f) => f.level))], coarse_render_median_ms: +median(m.drag.map((f) => f.total_ms)).toFixed(1),
    exact_after_stop_ms: +exactAfter.toFixed(1), exact_render_ms: +exactRender.toFixed(1), exact_level: m.exact.header.level,
  };
  console.log(`figures: ${JSON.stringify(results)}`);
  console.log(`while dragging: ${fps.toFixed(1)} frames/s shown, median latency ${results.latency_median_ms} ms; ` +
    `exact frame ${exactAfter.toFixed(0)} ms after the mouse stopped (render ${exactRender.toFixed(0)} ms)`);
  check(m.drag.length > 0, `frames are shown while dragging (${m.drag.length})`);
  if (env.SCREENSHOT) {
    await page.screenshot({ path: env.SCREENSHOT });
    console.log(`screenshot: ${env.SCREENSHOT}`);
  }
  // An exact frame against the PNG its command line renders.
  const matchesItsCommand = async (what) => {
    const last = await page.evaluate(() => ({
      command: window.__viewer.lastExact.command,
      png: btoa(Array.from(window.__viewer.lastExact.png, (b) => String.fromCharCode(b)).join("")),
    }));
    const dir = mkdtempSync(join(tmpdir(), "brickcast-view-"));
    execFileSync("bash", ["-c", last.command], {
      cwd: dir, stdio: ["ignore", "inherit", "inherit"],
      env: { ...env, PATH: `${dirname(bin)}:${env.PATH}` },
    });
    const shown = pngjs.PNG.sync.read(Buffer.from(last.png, "base64"));
    const cli = pngjs.PNG.sync.read(readFileSync(join(dir, "brickcast-view.png")));
    const same = shown.width === cli.width && shown.height === cli.height && Buffer.compare(shown.data, cli.data) === 0;
    check(same, `${what} equals, pixel for pixel, the PNG of its command (${cli.width}x${cli.height})`);
  };
  await matchesItsCommand("the final frame");

  // Past the rate limit: through the page's own socket, a client that sends far faster than
  // the page would (and messages without an id); the page zooms meanwhile. It must still get
  // an exact frame, and stay connected.
  const flooded = await page.evaluate(() => {
    const v = window.__viewer, ws = v.socket();
    const request = (i) => JSON.stringify({
      type: "render", id: 1e9 + i, store: v.state.store, interactive: true,
      camera: { view: [0, 0, 1], up: [0, 1, 0], width: 8, height: 8, zoom: 1, step: 1 },
      tf: { preset: v.state.preset, range: v.state.range, opacity: 1 },
      compositing: "ea", shading: false, level: 0,
    });
    const errors = v.errors.length;
    for (let i = 0; i < 800; i++) ws.send(request(i));
    ws.send("not JSON");
    ws.send("{}");
    return { errors, at: performance.now() };
  });
  for (let i = 0; i < 5; i++) {
    await page.mouse.move(cx, cy);
    await page.mouse.wheel({ deltaY: -120 });
  }
  await page.waitForFunction((t) => window.__viewer.lastExact && window.__viewer.lastExact.shownAt > t,
    { timeout: 120000, polling: 20 }, flooded.at);
  const flood = await page.evaluate((n) => {
    const e = window.__viewer.errors.slice(n);
    return { limited: e.filter((x) => x.retry_ms !== undefined).length, idless: e.filter((x) => x.id === null).length,
      open: window.__viewer.socket().readyState === 1 };
  }, flooded.errors);
  check(flood.limited > 0, `the flood reached the rate limit (${flood.limited} requests dropped, ${flood.idless} errors without an id)`);
  check(flood.open, "the page is still connected after the flood");
  await matchesItsCommand("the exact frame after the flood");

  // The compositing menu: MIP renders, and its exact frame is its command's image too.
  const modeAt = await page.evaluate(() => performance.now());
  await page.select("#compositing", "mip");
  await page.waitForFunction((t) => window.__viewer.lastExact && window.__viewer.lastExact.shownAt > t,
    { timeout: 120000, polling: 20 }, modeAt);
  const mipCommand = await page.evaluate(() => window.__viewer.lastExact.command);
  check(mipCommand.includes("--compositing mip"), "the compositing menu reaches the frame (MIP)");
  await matchesItsCommand("the MIP frame");

  if (env.STORE2) {
    // A store of two channels: a row each; turning one off is the command's --channel-tf.
    const storeAt = await page.evaluate(() => performance.now());
    await page.select("#store", "1");
    try {
      await page.waitForFunction((t) => window.__viewer.lastExact && window.__viewer.lastExact.shownAt > t,
        { timeout: 120000, polling: 20 }, storeAt);
    } catch (e) {
      console.log(`errors: ${JSON.stringify(await page.evaluate(() => window.__viewer.errors.slice(-3)))}`);
      throw e;
    }
    const rows = await page.evaluate(() => ({
      rows: document.querySelectorAll("#channels .channel").length,
      shown: !document.getElementById("channels").hidden,
      tfHidden: document.getElementById("tf").hidden,
    }));
    check(rows.rows === 2 && rows.shown && rows.tfHidden, `a store of two channels shows a row per channel (${rows.rows})`);
    const offAt = await page.evaluate(() => performance.now());
    await page.click("#channel-1-on");
    await page.waitForFunction((t) => window.__viewer.lastExact && window.__viewer.lastExact.shownAt > t,
      { timeout: 120000, polling: 20 }, offAt);
    const cmd = await page.evaluate(() => window.__viewer.lastExact.command);
    check(cmd.includes("--channel-tf 1:off") && cmd.includes("--channel-tf 0:green:"),
      "the channel rows reach the frame (channel 1 off)");
    check(cmd.includes("--compositing mip"), "a store of two channels keeps the MIP chosen before");
    await matchesItsCommand("a MIP frame of two channels with one off");
  }
  if (env.RESULTS) writeFileSync(env.RESULTS, JSON.stringify(results, null, 2) + "\n");
} finally {
  await browser.close();
  server.kill("SIGINT");
}
const exit = await serverExit;
check(exit.code === 0, `Ctrl-C stops the server cleanly (exit ${exit.code ?? exit.signal})`);
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
