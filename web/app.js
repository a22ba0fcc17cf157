// The page of `ivr --serve` (README.md: Exploring in the browser). One frame
// request in flight at a time; inputs meanwhile only update what the next
// request asks for, so a fast drag never queues frames. While the mouse
// moves, frames are smaller JPEGs; when it rests, a full-size PNG.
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
const $ = (id) => document.getElementById(id);
const image = $("image"), tfCanvas = $("tf");
let info = null;
let state = null; // the frame parameters the page wants
let moving = false, restTimer = 0;
let inflight = false, wanted = null, gone = false;
let selected = -1;
// For tests and tools/bench-serve.sh: what happened, frame by frame.
window.ivr = { frames: 0, latencies: [], last: null, errors: [], refused: [], requests: 0, conflicts: 0 };
// The 409 protocol: another client's newer request took this one's place in
// the server's one-place queue. The page asks again after a pause that
// doubles with each 409 in a row (50 ms to 1.6 s, with jitter so that
// clients do not step in time), instead of at once: three pages asking at
// once would otherwise take turns superseding each other thousands of
// times a second.
const BACKOFF_MS = 50, BACKOFF_MAX_MS = 1600;
let backoff = 0, holdUntil = 0, holdTimer = 0;

function headers() {
  return { "X-Ivr-Token": token, "Content-Type": "application/json" };
}

function serverGone() {
  gone = true;
  $("gone").hidden = false;
}

// While moving: a smaller image and, since its pixels are larger, samples
// twice as far apart along each ray (opacity-corrected, so the picture
// keeps its brightness); at rest the full image at the chosen step.
function frameParams() {
  const full = state.size, scale = moving ? (full >= 1024 ? 4 : 2) : 1;
  const side = Math.max(16, Math.round(full / scale));
  return {
    azimuth: state.azimuth, elevation: state.elevation, zoom: state.zoom,
    width: side, height: side, shade: state.shade, step: moving ? 2 * state.step : state.step,
    tint: state.tint, time: state.time,
    points: state.points, format: moving ? "jpeg" : "png", quality: 80,
  };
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
// flight returns).
function want() {
  if (gone || !state) return;
  const params = frameParams(), why = refusal(params);
  if (why) {
    $("message").textContent = "ivr: " + why;
    window.ivr.refused.push(why);
    return;
  }
  wanted = { params, event: performance.now(), moving };
  if (!inflight && performance.now() >= holdUntil) send();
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
async function errorText(r) {
  const text = await r.text();
  try {
    const e = JSON.parse(text);
    return e.error || text;
  } catch (_) {
    return text;
  }
}

function timing(header) {
  const t = {};
  for (const part of (header || "").split(";")) {
    const [k, v] = part.split("=");
    if (k) t[k] = Number(v);
  }
  return t;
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

async function send() {
  const job = wanted;
  wanted = null;
  inflight = true;
  window.ivr.requests++;
  const sent = performance.now();
  try {
    const r = await fetch("/frame", { method: "POST", headers: headers(), body: JSON.stringify(job.params) });
    if (r.status === 200) {
      const blob = await r.blob();
      const received = performance.now();
      const bitmap = await createImageBitmap(blob);
      const ctx = image.getContext("2d");
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(bitmap, 0, 0, image.width, image.height);
      bitmap.close();
      await new Promise(requestAnimationFrame);
      const drawn = performance.now();
      const t = timing(r.headers.get("X-Ivr-Timing"));
      const network = Math.max(0, (received - sent) / 1000 - t.server);
      const record = { moving: job.moving, latency: drawn - job.event, drawn, timing: t, network };
      window.ivr.latencies.push(record);
      if (window.ivr.latencies.length > 2000) window.ivr.latencies.shift();
      window.ivr.frames++;
      window.ivr.last = record;
      showTiming(t, network, record.latency);
      $("message").textContent = "";
      backoff = 0;
    } else if (r.status === 409) {
      // Ask again (unless this page already wants something newer), after
      // the pause.
      window.ivr.conflicts++;
      if (!wanted) wanted = job;
      inflight = false;
      holdOff();
      return;
    } else {
      const text = await errorText(r);
      window.ivr.errors.push(r.status + " " + text);
      $("message").textContent = "ivr: " + text;
      if (r.status === 503) serverGone();
    }
  } catch (e) {
    serverGone();
    inflight = false;
    return;
  }
  inflight = false;
  if (wanted) send();
}

function rest() {
  clearTimeout(restTimer);
  restTimer = setTimeout(() => { moving = false; want(); }, REST_MS);
}

function sizeCanvas() {
  image.width = image.height = state.size;
}

// ---- orbit and zoom ----
let drag = null;
image.addEventListener("pointerdown", (e) => {
  drag = { x: e.clientX, y: e.clientY };
  image.setPointerCapture(e.pointerId);
  image.classList.add("dragging");
});
image.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  if (!dx && !dy) return;
  drag = { x: e.clientX, y: e.clientY };
  state.azimuth -= 0.5 * dx;
  state.elevation = Math.max(-89, Math.min(89, state.elevation + 0.5 * dy));
  moving = true;
  clearTimeout(restTimer);
  want();
});
function endDrag() {
  if (!drag) return;
  drag = null;
  image.classList.remove("dragging");
  rest();
}
image.addEventListener("pointerup", endDrag);
image.addEventListener("pointercancel", endDrag);
image.addEventListener("wheel", (e) => {
  e.preventDefault();
  state.zoom = Math.max(0.05, Math.min(50, state.zoom * Math.exp(-0.0015 * e.deltaY)));
  moving = true;
  want();
  rest();
}, { passive: false });

// ---- controls ----
function resetView() {
  const i = info.initial;
  Object.assign(state, { azimuth: i.azimuth, elevation: i.elevation, zoom: i.zoom });
  want();
}
$("reset").addEventListener("click", resetView);
$("shade").addEventListener("change", (e) => { state.shade = e.target.checked; want(); });
$("tint").addEventListener("change", (e) => { state.tint = e.target.checked; want(); });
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
}
$("time").addEventListener("input", (e) => { state.time = Number(e.target.value); showTime(); want(); });
$("size").addEventListener("change", (e) => { state.size = Number(e.target.value); sizeCanvas(); want(); });
$("preset").addEventListener("change", (e) => {
  const p = e.target.value ? info.presets[e.target.value] : info.initial.points;
  if (p) { state.points = p.map((q) => q.slice()); selected = -1; drawTf(); want(); }
});

// ---- transfer-function editor: opacity over value, on the histogram ----
function axis() {
  const [lo, hi] = info.data_range;
  const values = state.points.map((p) => p[0]);
  const a = Math.min(lo, ...values), b = Math.max(hi, ...values);
  return [a, b > a ? b : a + 1];
}
const toX = (v) => { const [a, b] = axis(); return ((v - a) / (b - a)) * tfCanvas.width; };
const toValue = (x) => { const [a, b] = axis(); return a + (x / tfCanvas.width) * (b - a); };
const toY = (alpha) => tfCanvas.height - 4 - alpha * (tfCanvas.height - 8);
const toAlpha = (y) => Math.max(0, Math.min(1, (tfCanvas.height - 4 - y) / (tfCanvas.height - 8)));
const css = (p) => `rgb(${p.slice(1, 4).map((c) => Math.round(255 * c)).join(",")})`;

function drawTf() {
  const ctx = tfCanvas.getContext("2d"), w = tfCanvas.width, h = tfCanvas.height;
  ctx.clearRect(0, 0, w, h);
  const bins = info.histogram, most = Math.log1p(Math.max(...bins));
  const [lo, hi] = info.data_range;
  ctx.fillStyle = "#555";
  bins.forEach((n, i) => {
    const x0 = toX(lo + (i / bins.length) * (hi - lo)), x1 = toX(lo + ((i + 1) / bins.length) * (hi - lo));
    const bar = most > 0 ? (Math.log1p(n) / most) * (h - 8) : 0;
    ctx.fillRect(x0, h - 4 - bar, Math.max(1, x1 - x0), bar);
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
  if (selected >= 0) {
    const p = state.points[selected];
    $("colour").value = "#" + p.slice(1, 4).map((c) => Math.round(255 * c).toString(16).padStart(2, "0")).join("");
  }
}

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
  const x = e.offsetX, y = e.offsetY;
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
    $("message").textContent = r.status === 403 ? "ivr: the URL lacks the token ivr printed at start" : "ivr: " + (await errorText(r));
    return;
  }
  info = await r.json();
  const i = info.initial;
  state = {
    azimuth: i.azimuth, elevation: i.elevation, zoom: i.zoom, size: Math.max(i.width, i.height),
    shade: i.shade, step: i.step, tint: false, points: i.points.map((p) => p.slice()),
    time: i.time || 0,
  };
  if (info.steps > 1) {
    $("time-box").hidden = false;
    $("time").max = String(info.steps - 1);
    $("time").value = String(state.time);
    showTime();
  }
  $("volume").textContent = `${info.dims.join("\u00d7")} ${info.type}`;
  $("layout").textContent = `${info.ranks} ranks: ${info.groups} groups of ${info.members}; ${info.device}`;
  $("shade").checked = state.shade;
  $("step").value = state.step;
  const sizes = $("size");
  if (![...sizes.options].some((o) => Number(o.value) === state.size)) sizes.add(new Option(String(state.size)));
  sizes.value = String(state.size);
  const presets = $("preset");
  presets.add(new Option("(command line)", ""));
  for (const name of Object.keys(info.presets)) presets.add(new Option(name));
  sizeCanvas();
  drawTf();
  want();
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
