// The page of `ivr --serve` (docs/browser.md). One frame
// request in flight at a time; inputs meanwhile only update what the next
// request asks for, so a fast drag never queues frames. While the mouse
// moves, frames are smaller JPEGs; at rest the view refines (256, 512, then
// the full size as PNG), each step drawn as it arrives. The render fills
// the view box at its aspect ratio and follows a resize; a new size never
// blanks the canvas (the old picture is scaled until the new one comes).
"use strict";
// The token comes in the URL once; the page keeps it in this tab's
// sessionStorage and takes it out of the address bar (and so out of the
// history), so that a reload still works and the URL can be shown safely.
function takeToken() {
  const query = new URLSearchParams(location.search), given = query.get("token");
  if (given) {
    sessionStorage.setItem("ivr-token", given);
    query.delete("token");
    const rest = query.toString();
    history.replaceState(null, "", location.pathname + (rest ? "?" + rest : "") + location.hash);
  }
  return sessionStorage.getItem("ivr-token") || "";
}
const token = takeToken();
const REST_MS = 150; // no input for this long: the view is at rest
const REFINE_SIDES = [256, 512]; // the longer sides shown before the full frame at rest
const $ = (id) => document.getElementById(id);
const image = $("image"), tfCanvas = $("tf"), axesCanvas = $("axes");
let info = null;
let state = null; // the frame parameters the page wants
let moving = false, restTimer = 0;
let inflight = false, wanted = null, gone = false, current = null;
let selected = -1;
let camera = null; // the last frame's camera (X-Ivr-Camera): the pan's scale, the axes
let samplesPerSecond = 0; // of the last frame at rest: the estimate of the next one's time
let lastFull = null, pendingShot = false;
// For tests and tools/bench-serve.sh: what happened, frame by frame.
window.ivr = {
  frames: 0, latencies: [], last: null, errors: [], refused: [], requests: 0, conflicts: 0,
  cancelled: 0, cancels: 0, screenshots: [], sizes: [], lastInput: 0,
};
// The 409 protocol: another client's newer request took this one's place in
// the server's one-place queue. The page asks again after a pause that
// doubles with each 409 in a row (50 ms to 1.6 s, with jitter so that
// clients do not step in time), instead of at once: three pages asking at
// once would otherwise take turns superseding each other thousands of
// times a second. A 409 {"error": "cancelled"} is a frame stopped on
// request (the cancel button, or a newer frame): it is not asked again.
const BACKOFF_MS = 50, BACKOFF_MAX_MS = 1600;
let backoff = 0, holdUntil = 0, holdTimer = 0;

function headers() {
  return { "X-Ivr-Token": token, "Content-Type": "application/json" };
}

function serverGone() {
  gone = true;
  $("gone").hidden = false;
}

// ---- sizes ----

// The full frame: the view box's shape; its longer side the size chosen,
// or the box's own pixels for "window" (at most the server's max side).
function fullSize() {
  const box = image.getBoundingClientRect();
  const bw = Math.max(16, box.width), bh = Math.max(16, box.height);
  let w, h;
  if (state.size === "window") {
    const dpr = window.devicePixelRatio || 1;
    w = bw * dpr; h = bh * dpr;
  } else if (bw >= bh) {
    w = state.size; h = (state.size * bh) / bw;
  } else {
    h = state.size; w = (state.size * bw) / bh;
  }
  const over = Math.max(w, h) / info.max_side;
  if (over > 1) { w /= over; h /= over; }
  return { width: Math.max(16, Math.round(w)), height: Math.max(16, Math.round(h)) };
}

// The full frame scaled so that its longer side is `side` (not above full).
function scaled(full, side) {
  const s = Math.min(1, side / Math.max(full.width, full.height));
  return { width: Math.max(16, Math.round(full.width * s)), height: Math.max(16, Math.round(full.height * s)) };
}

// The canvas takes the full frame's pixels; what it showed is kept, scaled.
function sizeCanvas() {
  const f = fullSize();
  if (image.width === f.width && image.height === f.height) return;
  const keep = document.createElement("canvas");
  keep.width = image.width; keep.height = image.height;
  keep.getContext("2d").drawImage(image, 0, 0);
  image.width = f.width; image.height = f.height;
  image.getContext("2d").drawImage(keep, 0, 0, f.width, f.height);
}

// ---- what to ask for ----

// While moving: a smaller image and, since its pixels are larger, samples
// twice as far apart along each ray (opacity-corrected, so the picture
// keeps its brightness); at rest the image at `side` (default the full
// size) at the chosen step.
function frameParams(side) {
  const full = fullSize(), longer = Math.max(full.width, full.height);
  const dims = moving ? scaled(full, longer / (longer >= 1024 ? 4 : 2)) : scaled(full, side || longer);
  const final = !moving && dims.width === full.width && dims.height === full.height;
  return {
    azimuth: state.azimuth, elevation: state.elevation, zoom: state.zoom, center: state.center,
    width: dims.width, height: dims.height, shade: state.shade, step: moving ? 2 * state.step : state.step,
    tint: state.tint, tint_by: state.tintBy, time: state.time,
    points: state.points, format: final ? "png" : "jpeg", quality: final ? 80 : 85,
  };
}

// At rest: the refinement's longer sides, smallest first, the full last;
// the full frame alone when it is expected within REFINE_BELOW_S (the
// steps would only delay it).
const REFINE_BELOW_S = 0.4;
function restSides() {
  const full = fullSize(), longer = Math.max(full.width, full.height);
  const p = { width: full.width, height: full.height, step: state.step };
  if (samplesPerSecond > 0 && samples(p) / samplesPerSecond < REFINE_BELOW_S) return [longer];
  return REFINE_SIDES.filter((s) => 1.5 * s <= longer).concat([longer]);
}

// The most samples a frame's rays can take, as the server bounds it
// (--serve-max-samples; host/front/serve_request.c serve_frame_samples).
function samples(p) {
  return p.width * p.height * Math.ceil(info.limits.diagonal / p.step);
}

// A frame the server would refuse is not sent: the page says why.
function refusal(p) {
  const budget = info.limits.max_samples;
  if (!(p.step > 0)) return "the step must be a number above 0";
  if (samples(p) > budget) {
    const stepFits = info.limits.diagonal / Math.floor(budget / (p.width * p.height));
    return `a ${p.width}\u00d7${p.height} frame at step ${p.step} could take ` +
      `${samples(p).toExponential(2)} samples, more than --serve-max-samples ` +
      `${budget.toExponential(2)}: raise the step to ${stepFits.toPrecision(3)} or more, or lower the size`;
  }
  return "";
}

// An input changed something: ask for a frame (now, or when the one in
// flight returns). At rest this starts the refinement at its first step;
// a long frame still rendering for an older view is cancelled.
function want() {
  if (gone || !state) return;
  const sides = moving ? null : restSides();
  const params = frameParams(sides ? sides[0] : 0), why = refusal(frameParams());
  if (why) {
    $("message").textContent = "ivr: " + why;
    window.ivr.refused.push(why);
    return;
  }
  wanted = { params, event: performance.now(), moving, sides, level: 0 };
  if (inflight && current && current.slow && !current.cancelAsked) cancelFrame(current);
  if (!inflight && performance.now() >= holdUntil) send();
}

// POST /cancel: the frame being rendered stops at its next piece on every
// rank (frames of 512 x 512 and more; docs/design.md: Serving).
async function cancelFrame(job) {
  if (job) job.cancelAsked = true;
  window.ivr.cancels++;
  try {
    await fetch("/cancel", { method: "POST", headers: headers(), body: "{}" });
  } catch (e) {
    serverGone();
  }
}

// After a 409: the next request waits out the pause.
function holdOff() {
  backoff = Math.min(BACKOFF_MAX_MS, backoff ? 2 * backoff : BACKOFF_MS);
  const pause = backoff * (0.5 + Math.random());
  holdUntil = performance.now() + pause;
  clearTimeout(holdTimer);
  holdTimer = setTimeout(() => { if (!inflight && wanted) send(); }, pause);
}

// An error answer: {"error": message, "limit": flag, "fit": {...}}, or text.
function errorOf(text) {
  try {
    return JSON.parse(text);
  } catch (_) {
    return { error: text };
  }
}

function fields(header) {
  const t = {};
  for (const part of (header || "").split(";")) {
    const [k, v] = part.split("=");
    if (k) t[k] = v;
  }
  return t;
}

function timing(header) {
  const t = fields(header);
  for (const k of Object.keys(t)) t[k] = Number(t[k]);
  return t;
}

// X-Ivr-Camera: right=x,y,z;up=x,y,z;half_height=h;center=x,y,z
function cameraOf(header) {
  const f = fields(header), v = (s) => (s || "").split(",").map(Number);
  if (!f.right) return null;
  return { right: v(f.right), up: v(f.up), halfHeight: Number(f.half_height), center: v(f.center) };
}

// X-Ivr-Histogram (a series): time=K;bins=C,C,... the shown step's
// histogram over the same value axis as GET /info's, drawn under the editor.
let histogramTime = 0;
function stepHistogram(header) {
  const f = fields(header), bins = (f.bins || "").split(",").map(Number);
  if (!f.time || bins.length !== info.histogram.length || bins.some((n) => !(n >= 0))) return;
  if (Number(f.time) === histogramTime) return;
  histogramTime = Number(f.time);
  info.histogram = bins;
  window.ivr.histogramTime = histogramTime;
  drawTf();
}

const ms = (s) => (1000 * s).toFixed(1) + " ms";

function showTiming(t, network, latency) {
  $("t-render").textContent = ms(t.render);
  $("t-composite").textContent = ms(t.composite);
  $("t-gather").textContent = ms(t.gather);
  $("t-encode").textContent = ms(t.encode);
  $("t-network").textContent = ms(network);
  $("t-latency").textContent = latency.toFixed(1) + " ms";
  $("b-image").textContent = t.bytes.toLocaleString();
  $("b-mpi").textContent = (t.composite_bytes + t.gather_bytes).toLocaleString();
  $("f-size").textContent = t.width + "\u00d7" + t.height;
  const recent = window.ivr.latencies.slice(-10);
  if (recent.length > 1) {
    const span = (recent[recent.length - 1].drawn - recent[0].drawn) / 1000;
    if (span > 0) $("f-rate").textContent = ((recent.length - 1) / span).toFixed(1);
  }
}

// The "rendering…" indicator, with the estimated time of frames over a
// second (from the last frame's samples per second).
function showBusy() {
  const job = current;
  if (!inflight || !job || job.moving) { $("busy").hidden = true; return; }
  const p = job.params, est = samplesPerSecond > 0 ? samples(p) / samplesPerSecond : 0;
  const left = est - (performance.now() - job.sent) / 1000;
  $("busy-text").textContent = `rendering ${p.width}\u00d7${p.height}\u2026` +
    (est > 1 ? ` about ${Math.max(0, left).toFixed(1)} s left of ${est.toFixed(1)} s` : "");
  $("busy").hidden = performance.now() - job.sent < 200 && est <= 1;
}
setInterval(showBusy, 100);

// The interleaving factor is the run's, not the page's: each rank holds only
// its group's brick, filtered and subsampled for its member's lattice, so
// another factor needs voxels no rank has kept (docs/browser.md).
function interleaveNote(ranks, members) {
  const i = Math.round(Math.log2(members)), allowed = [];
  for (let k = 0; ranks % (1 << k) === 0 && (1 << k) <= ranks; k++) allowed.push(k);
  return `interleaving factor i = ${i} (${ranks} ranks allow ${allowed.join(", ")}): fixed for this run, ` +
    "since each rank keeps only its own filtered share of its group's brick; to try another, " +
    "restart ivr with -i K";
}

async function draw(blob) {
  const bitmap = await createImageBitmap(blob);
  sizeCanvas();
  const ctx = image.getContext("2d");
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(bitmap, 0, 0, image.width, image.height);
  bitmap.close();
}

// A frame arrived: draw it, record it, and at rest ask for the next step
// of the refinement unless something newer is wanted.
async function delivered(job, r, sent) {
  const blob = await r.blob();
  const received = performance.now();
  await draw(blob);
  await new Promise(requestAnimationFrame);
  const drawn = performance.now();
  const t = timing(r.headers.get("X-Ivr-Timing"));
  camera = cameraOf(r.headers.get("X-Ivr-Camera")) || camera;
  stepHistogram(r.headers.get("X-Ivr-Histogram"));
  drawAxes();
  const network = Math.max(0, (received - sent) / 1000 - t.server);
  const final = !job.moving && (!job.sides || job.level === job.sides.length - 1);
  const record = { moving: job.moving, final, level: job.level, latency: drawn - job.event, drawn, timing: t, network };
  window.ivr.latencies.push(record);
  if (window.ivr.latencies.length > 2000) window.ivr.latencies.shift();
  window.ivr.sizes.push([t.width, t.height, final]);
  if (window.ivr.sizes.length > 2000) window.ivr.sizes.shift();
  window.ivr.frames++;
  window.ivr.last = record;
  if (!job.moving && t.render > 0) samplesPerSecond = samples(job.params) / Math.max(1e-3, t.server);
  showTiming(t, network, record.latency);
  $("message").textContent = "";
  backoff = 0;
  if (final) {
    lastFull = { blob, key: JSON.stringify(job.params), width: t.width, height: t.height };
    if (pendingShot) saveShot();
  }
  if (!wanted && !final && job.sides) {
    const level = job.level + 1;
    wanted = Object.assign({}, job, { level, params: frameParams(job.sides[level]), cancelAsked: false });
  }
}

async function send() {
  const job = wanted;
  wanted = null;
  inflight = true;
  current = job;
  window.ivr.requests++;
  const sent = performance.now();
  job.sent = sent;
  job.slow = samplesPerSecond > 0 && samples(job.params) / samplesPerSecond > 1;
  try {
    const r = await fetch("/frame", { method: "POST", headers: headers(), body: JSON.stringify(job.params) });
    if (r.status === 200) {
      await delivered(job, r, sent);
    } else if (r.status === 409) {
      const e = errorOf(await r.text());
      if (e.error === "cancelled") {
        window.ivr.cancelled++;
        $("message").textContent = wanted ? "" : "ivr: the frame was cancelled";
      } else {
        // Ask again (unless this page already wants something newer), after
        // the pause.
        window.ivr.conflicts++;
        if (!wanted) wanted = job;
        inflight = false;
        current = null;
        holdOff();
        return;
      }
    } else {
      const e = errorOf(await r.text());
      window.ivr.errors.push(r.status + " " + e.error);
      $("message").textContent = "ivr: " + e.error;
      if (r.status === 503) serverGone();
    }
  } catch (e) {
    serverGone();
    inflight = false;
    current = null;
    return;
  }
  inflight = false;
  current = null;
  showBusy();
  if (wanted) send();
}

function rest() {
  clearTimeout(restTimer);
  restTimer = setTimeout(() => { moving = false; want(); }, REST_MS);
}

// ---- orbit, pan and zoom ----
let drag = null;
image.addEventListener("contextmenu", (e) => e.preventDefault());
image.addEventListener("pointerdown", (e) => {
  const pan = e.button === 2 || e.shiftKey;
  drag = { x: e.clientX, y: e.clientY, pan };
  image.setPointerCapture(e.pointerId);
  image.classList.add(pan ? "panning" : "dragging");
});
// The pan moves the point looked at ("center", as --center) across the
// view, so that the picture follows the pointer: one CSS pixel is the
// view's height in world units over the canvas' CSS height.
function panBy(dx, dy) {
  if (!camera) return;
  const k = (2 * camera.halfHeight) / Math.max(1, image.getBoundingClientRect().height);
  const c = state.center || camera.center;
  state.center = c.map((v, i) => v - k * dx * camera.right[i] + k * dy * camera.up[i]);
}
image.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  if (!dx && !dy) return;
  drag.x = e.clientX; drag.y = e.clientY;
  window.ivr.lastInput = performance.now();
  if (drag.pan) {
    panBy(dx, dy);
  } else {
    state.azimuth -= 0.5 * dx;
    state.elevation = Math.max(-89, Math.min(89, state.elevation + 0.5 * dy));
  }
  moving = true;
  clearTimeout(restTimer);
  want();
});
function endDrag() {
  if (!drag) return;
  drag = null;
  image.classList.remove("dragging", "panning");
  rest();
}
image.addEventListener("pointerup", endDrag);
image.addEventListener("pointercancel", endDrag);
function zoomBy(factor) {
  state.zoom = Math.max(0.05, Math.min(50, state.zoom * factor));
  moving = true;
  want();
  rest();
}
image.addEventListener("wheel", (e) => {
  e.preventDefault();
  window.ivr.lastInput = performance.now();
  zoomBy(Math.exp(-0.0015 * e.deltaY));
}, { passive: false });

// ---- the orientation axes: the world's x, y, z as the camera sees them ----
function drawAxes() {
  const ctx = axesCanvas.getContext("2d"), s = axesCanvas.width, c = s / 2, len = 0.38 * s;
  ctx.clearRect(0, 0, s, s);
  if (!camera) return;
  const [r, u] = [camera.right, camera.up];
  // Depth along the view (right x up points at the eye): far axes first.
  const toward = [r[1] * u[2] - r[2] * u[1], r[2] * u[0] - r[0] * u[2], r[0] * u[1] - r[1] * u[0]];
  const axes = [["x", "#f55"], ["y", "#5d5"], ["z", "#59f"]].map(([name, colour], i) =>
    ({ name, colour, x: r[i], y: -u[i], depth: toward[i] }));
  axes.sort((a, b) => a.depth - b.depth);
  ctx.lineWidth = 2;
  ctx.font = "bold 12px system-ui, sans-serif";
  for (const a of axes) {
    ctx.strokeStyle = ctx.fillStyle = a.colour;
    ctx.beginPath();
    ctx.moveTo(c, c);
    ctx.lineTo(c + len * a.x, c + len * a.y);
    ctx.stroke();
    ctx.fillText(a.name, c + (len + 8) * a.x - 4, c + (len + 8) * a.y + 4);
  }
}

// ---- controls ----
function resetView() {
  const i = info.initial;
  Object.assign(state, { azimuth: i.azimuth, elevation: i.elevation, zoom: i.zoom, center: i.center });
  moving = false;
  want();
}
$("reset").addEventListener("click", resetView);
function setShade(on) {
  state.shade = on;
  $("shade").checked = on;
  moving = false;
  want();
}
$("shade").addEventListener("change", (e) => setShade(e.target.checked));
$("tint").addEventListener("change", (e) => { state.tint = e.target.checked; showLegend(); want(); });
$("tint-by").addEventListener("change", (e) => { state.tintBy = e.target.value; showLegend(); want(); });
// A step outside the field's bounds is not sent: the field says so.
$("step").addEventListener("change", (e) => {
  const field = e.target, v = Number(field.value);
  if (!field.checkValidity() || !(v > 0)) {
    $("message").textContent = `ivr: the step must be a number from ${field.min} to ${field.max}`;
    window.ivr.refused.push("step " + field.value);
    return;
  }
  state.step = v;
  want();
});
// A series' steps (ivr --steps): each step is loaded on every rank when the
// slider stops on it; only the latest position is asked for.
function showTime() {
  const n = info.step_numbers.length ? info.step_numbers[state.time] : state.time;
  $("time-label").textContent = `${n} (${state.time + 1}/${info.steps})`;
  $("time").value = String(state.time);
}
$("time").addEventListener("input", (e) => { state.time = Number(e.target.value); showTime(); want(); });
// Play: the next step at the frame rate chosen, but never before the last
// one was drawn (a slow step is shown, not skipped).
let playTimer = 0;
function playTick() {
  if (!inflight && !wanted) {
    state.time = (state.time + 1) % info.steps;
    showTime();
    moving = false;
    want();
  }
  const fps = Math.max(0.2, Math.min(30, Number($("fps").value) || 4));
  playTimer = setTimeout(playTick, 1000 / fps);
}
$("play").addEventListener("click", () => {
  if (playTimer) {
    clearTimeout(playTimer);
    playTimer = 0;
    $("play").textContent = "Play";
  } else {
    $("play").textContent = "Pause";
    playTick();
  }
});
$("size").addEventListener("change", (e) => {
  state.size = e.target.value === "window" ? "window" : Number(e.target.value);
  sizeCanvas();
  moving = false;
  want();
});
$("preset").addEventListener("change", (e) => {
  const p = e.target.value ? info.presets[e.target.value] : info.initial.points;
  if (p) { state.points = p.map((q) => q.slice()); selected = -1; drawTf(); want(); }
});
$("cancel").addEventListener("click", () => cancelFrame(current));
$("help-button").addEventListener("click", () => { $("help").hidden = !$("help").hidden; });

// The screenshot: the full-resolution PNG of the current view, saved as a
// file; if the full frame is not drawn yet, when it is.
function saveShot() {
  pendingShot = false;
  const a = document.createElement("a");
  a.href = URL.createObjectURL(lastFull.blob);
  a.download = `ivr-${lastFull.width}x${lastFull.height}.png`;
  document.body.appendChild(a);
  a.click();
  a.remove();
  window.ivr.screenshots.push(a.download);
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}
$("screenshot").addEventListener("click", () => {
  const saved = moving ? null : JSON.stringify(frameParams());
  if (lastFull && lastFull.key === saved) return saveShot();
  pendingShot = true;
  moving = false;
  if (!inflight && !wanted) want();
});

// Keys: r reset, + and - zoom, s shading, ? help (not while typing in a field).
document.addEventListener("keydown", (e) => {
  const t = e.target;
  if (!state || (t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA"))) return;
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  const k = e.key;
  if (k === "r") resetView();
  else if (k === "+" || k === "=") zoomBy(1.25);
  else if (k === "-" || k === "_") zoomBy(0.8);
  else if (k === "s") setShade(!state.shade);
  else if (k === "?") $("help").hidden = !$("help").hidden;
  else if (k === "Escape") $("help").hidden = true;
  else return;
  e.preventDefault();
});

// ---- the rank tint's legend: rank -> colour, group, member ----
function showLegend() {
  const box = $("legend");
  box.hidden = !state.tint;
  box.textContent = "";
  if (!state.tint) return;
  const pal = info.tint_palette, m = info.members;
  const entries = [];
  if (state.tintBy === "group")
    for (let g = 0; g < info.groups; g++) entries.push([g, `group ${g}: ranks ${g * m}\u2013${g * m + m - 1}`]);
  else if (state.tintBy === "member")
    for (let l = 0; l < m; l++) entries.push([l, `member ${l}: every group's rank ${l} (lattice ${l})`]);
  else
    for (let q = 0; q < info.ranks; q++) entries.push([q, `rank ${q}: group ${Math.floor(q / m)}, member ${q % m}`]);
  for (const [k, text] of entries) {
    const row = document.createElement("div"), sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = `rgb(${pal[k % pal.length].join(",")})`;
    row.appendChild(sw);
    row.appendChild(document.createTextNode(text));
    box.appendChild(row);
  }
}

// ---- transfer-function editor: opacity over value, on the histogram,
// with its colour bar and a value axis in data units ----
const PLOT_H = 128, BAR_Y = 132, BAR_H = 12, AXIS_Y = 148;
function axis() {
  const [lo, hi] = info.data_range;
  const values = state.points.map((p) => p[0]);
  const a = Math.min(lo, ...values), b = Math.max(hi, ...values);
  return [a, b > a ? b : a + 1];
}
const toX = (v) => { const [a, b] = axis(); return ((v - a) / (b - a)) * tfCanvas.width; };
const toValue = (x) => { const [a, b] = axis(); return a + (x / tfCanvas.width) * (b - a); };
const toY = (alpha) => PLOT_H - 4 - alpha * (PLOT_H - 8);
const toAlpha = (y) => Math.max(0, Math.min(1, (PLOT_H - 4 - y) / (PLOT_H - 8)));
const css = (p) => `rgb(${p.slice(1, 4).map((c) => Math.round(255 * c)).join(",")})`;

// Round tick values: 1, 2 or 5 times a power of ten, about 5 of them.
function ticks(a, b) {
  const raw = (b - a) / 5, p = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((m) => m * p).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(a / step) * step; v <= b + 1e-9 * step; v += step) out.push(v);
  return out;
}
const label = (v) => (Math.abs(v) >= 1e5 || (v !== 0 && Math.abs(v) < 1e-2) ? v.toExponential(1) : String(+v.toPrecision(4)));

function drawTf() {
  const ctx = tfCanvas.getContext("2d"), w = tfCanvas.width, h = tfCanvas.height;
  ctx.clearRect(0, 0, w, h);
  const bins = info.histogram, most = Math.log1p(Math.max(...bins));
  const [lo, hi] = info.data_range;
  ctx.fillStyle = "#555";
  bins.forEach((n, i) => {
    const x0 = toX(lo + (i / bins.length) * (hi - lo)), x1 = toX(lo + ((i + 1) / bins.length) * (hi - lo));
    const bar = most > 0 ? (Math.log1p(n) / most) * (PLOT_H - 8) : 0;
    ctx.fillRect(x0, PLOT_H - 4 - bar, Math.max(1, x1 - x0), bar);
  });
  ctx.strokeStyle = "#eee";
  ctx.beginPath();
  state.points.forEach((p, i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, toX(p[0]), toY(p[4])));
  ctx.stroke();
  state.points.forEach((p, i) => {
    ctx.fillStyle = css(p);
    ctx.strokeStyle = i === selected ? "#ff0" : "#000";
    ctx.beginPath();
    ctx.arc(toX(p[0]), toY(p[4]), 5, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
  });
  // The colour bar: each column the colour at its value.
  for (let x = 0; x < w; x++) {
    ctx.fillStyle = `rgb(${colourAt(toValue(x + 0.5)).map((c) => Math.round(255 * c)).join(",")})`;
    ctx.fillRect(x, BAR_Y, 1, BAR_H);
  }
  const [a, b] = axis();
  ctx.fillStyle = ctx.strokeStyle = "#aaa";
  ctx.font = "10px system-ui, sans-serif";
  ctx.textAlign = "center";
  for (const v of ticks(a, b)) {
    const x = toX(v);
    ctx.beginPath();
    ctx.moveTo(x, AXIS_Y);
    ctx.lineTo(x, AXIS_Y + 4);
    ctx.stroke();
    ctx.fillText(label(v), Math.max(12, Math.min(w - 12, x)), AXIS_Y + 15);
  }
  ctx.textAlign = "start";
  showPoint();
}

// The selected point's numeric fields.
function showPoint() {
  const on = selected >= 0 && selected < state.points.length;
  for (const id of ["pt-value", "pt-alpha", "colour"]) $(id).disabled = !on;
  if (!on) return;
  const p = state.points[selected];
  if (document.activeElement !== $("pt-value")) $("pt-value").value = String(+p[0].toPrecision(6));
  if (document.activeElement !== $("pt-alpha")) $("pt-alpha").value = String(+p[4].toFixed(3));
  $("colour").value = "#" + p.slice(1, 4).map((c) => Math.round(255 * c).toString(16).padStart(2, "0")).join("");
}
$("pt-value").addEventListener("change", (e) => {
  const ps = state.points, v = Number(e.target.value);
  if (selected < 0 || !Number.isFinite(v)) return;
  const below = selected > 0 ? ps[selected - 1][0] : -Infinity, above = selected < ps.length - 1 ? ps[selected + 1][0] : Infinity;
  if (!(v > below && v < above)) {
    $("message").textContent = `ivr: the point's value must lie between its neighbours' (${below} and ${above})`;
    showPoint();
    return;
  }
  ps[selected][0] = v;
  moving = false;
  drawTf();
  want();
});
$("pt-alpha").addEventListener("change", (e) => {
  const a = Number(e.target.value);
  if (selected < 0 || !(a >= 0 && a <= 1)) { showPoint(); return; }
  state.points[selected][4] = a;
  moving = false;
  drawTf();
  want();
});

function nearest(x, y) {
  let best = -1, dist = 64;
  state.points.forEach((p, i) => {
    const d = (toX(p[0]) - x) ** 2 + (toY(p[4]) - y) ** 2;
    if (d < dist) { best = i; dist = d; }
  });
  return best;
}

function colourAt(v) {
  const ps = state.points;
  if (v <= ps[0][0]) return ps[0].slice(1, 4);
  for (let i = 1; i < ps.length; i++)
    if (v <= ps[i][0]) {
      const t = (v - ps[i - 1][0]) / (ps[i][0] - ps[i - 1][0]);
      return [1, 2, 3].map((c) => ps[i - 1][c] + t * (ps[i][c] - ps[i - 1][c]));
    }
  return ps[ps.length - 1].slice(1, 4);
}

let tfDrag = -1;
tfCanvas.addEventListener("pointerdown", (e) => {
  const x = e.offsetX, y = Math.min(e.offsetY, PLOT_H);
  let i = nearest(x, y);
  if (i < 0 && state.points.length < info.max_points) {
    const v = toValue(x);
    i = state.points.findIndex((p) => p[0] > v);
    if (i < 0) i = state.points.length;
    if (state.points.some((p) => p[0] === v)) return;
    state.points.splice(i, 0, [v, ...colourAt(v), toAlpha(y)]);
    want();
  }
  selected = tfDrag = i;
  tfCanvas.setPointerCapture(e.pointerId);
  drawTf();
});
tfCanvas.addEventListener("pointermove", (e) => {
  if (tfDrag < 0) return;
  const ps = state.points, p = ps[tfDrag], [a, b] = axis(), eps = (b - a) * 1e-6;
  let v = toValue(e.offsetX);
  if (tfDrag > 0) v = Math.max(v, ps[tfDrag - 1][0] + eps);
  if (tfDrag < ps.length - 1) v = Math.min(v, ps[tfDrag + 1][0] - eps);
  p[0] = v;
  p[4] = toAlpha(e.offsetY);
  moving = true;
  drawTf();
  want();
});
tfCanvas.addEventListener("pointerup", () => { if (tfDrag >= 0) { tfDrag = -1; rest(); } });
tfCanvas.addEventListener("dblclick", (e) => {
  const i = nearest(e.offsetX, e.offsetY);
  if (i >= 0 && state.points.length > 2) {
    state.points.splice(i, 1);
    selected = -1;
    drawTf();
    want();
  }
});
$("colour").addEventListener("input", (e) => {
  if (selected < 0) return;
  const hex = e.target.value;
  for (let c = 0; c < 3; c++) state.points[selected][1 + c] = parseInt(hex.substr(1 + 2 * c, 2), 16) / 255;
  drawTf();
  want();
});

// ---- start ----
async function start() {
  let r;
  try {
    r = await fetch("/info", { headers: headers() });
  } catch (e) {
    serverGone();
    return;
  }
  if (r.status !== 200) {
    $("message").textContent = r.status === 403 ? "ivr: the URL lacks the token ivr printed at start" : "ivr: " + errorOf(await r.text()).error;
    return;
  }
  info = await r.json();
  const i = info.initial;
  state = {
    azimuth: i.azimuth, elevation: i.elevation, zoom: i.zoom, center: i.center || null,
    size: Math.max(i.width, i.height), shade: i.shade, step: i.step, tint: false, tintBy: "rank",
    points: i.points.map((p) => p.slice()), time: i.time || 0,
  };
  if (info.steps > 1) {
    $("time-box").hidden = false;
    $("time").max = String(info.steps - 1);
    showTime();
  }
  $("volume").textContent = `${info.dims.join("\u00d7")} ${info.type}`;
  $("layout").textContent = `${info.ranks} ranks: ${info.groups} groups of ${info.members}; ${info.device}`;
  $("interleave").textContent = interleaveNote(info.ranks, info.members);
  $("shade").checked = state.shade;
  $("step").value = state.step;
  const sizes = $("size");
  if (![...sizes.options].some((o) => o.value === String(state.size))) sizes.add(new Option(String(state.size)));
  sizes.value = String(state.size);
  const presets = $("preset");
  presets.add(new Option("(command line)", ""));
  for (const name of Object.keys(info.presets)) presets.add(new Option(name));
  sizeCanvas();
  drawTf();
  want();
  // A new shape of the view box: a new full size, asked for at rest.
  let shape = "";
  new ResizeObserver(() => {
    const f = fullSize(), now = f.width + "x" + f.height;
    if (now === shape) return;
    const first = !shape;
    shape = now;
    sizeCanvas();
    if (!first) { moving = false; want(); }
  }).observe(image);
  setInterval(async () => {
    if (gone) return;
    try {
      const a = await fetch("/alive", { headers: headers() });
      if (a.status !== 200) serverGone();
    } catch (e) {
      serverGone();
    }
  }, 2000);
}
start();
