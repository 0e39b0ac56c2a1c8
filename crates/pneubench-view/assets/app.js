// pneubench view: live plots over server-sent events, status polling, token-guarded controls.
"use strict";
const params = new URLSearchParams(location.search);
const token = params.get("token") || "";
const WINDOW_S = Number(params.get("window") || 10);
const $ = (id) => document.getElementById(id);
const KEYS = ["t_s", "x_mm", "ref_mm", "error_mm", "s", "p1_kpa", "p2_kpa", "valve1_v", "valve2_v", "load_n", "locked"];
let data = {};
KEYS.forEach((k) => (data[k] = []));
let dirty = false, frames = 0, batches = 0;
window.pneubench = { frames: () => frames, batches: () => batches, data: () => data };

function plot(el, title, series, extra) {
  const s = [{ label: "t (s)" }].concat(series.map(([label, stroke]) => ({ label, stroke, width: 1.5 })));
  const opts = Object.assign({ title, width: Math.max(300, (innerWidth - 24) / 2), height: 200, series: s,
    scales: { x: { time: false } }, legend: { live: false } }, extra || {});
  return new uPlot(opts, [[]].concat(series.map(() => [])), $(el));
}
const band = { hooks: { draw: [(u) => {
  const c = u.ctx, y1 = u.valToPos(0.1, "y", true), y2 = u.valToPos(-0.1, "y", true);
  c.save(); c.fillStyle = "rgba(0,160,0,0.12)";
  c.fillRect(u.bbox.left, Math.min(y1, y2), u.bbox.width, Math.abs(y2 - y1)); c.restore();
}] } };
const plots = [
  [plot("p_pos", "position and reference (mm)", [["reference", "#d04010"], ["x", "#1f5fbf"]]), ["ref_mm", "x_mm"]],
  [plot("p_err", "error (mm), 0.1 mm band", [["error", "#a02080"]], { plugins: [band] }), ["error_mm"]],
  [plot("p_s", "sliding variable s (m/s)", [["s", "#2a8a5a"]]), ["s"]],
  [plot("p_p", "chamber pressures (kPa)", [["p1", "#1f5fbf"], ["p2", "#d04010"]]), ["p1_kpa", "p2_kpa"]],
  [plot("p_v", "valve voltages (V)", [["valve 1", "#1f5fbf"], ["valve 2", "#d04010"]]), ["valve1_v", "valve2_v"]],
  [plot("p_load", "load cell (N), rod lock (1 = engaged)", [["load", "#555"], ["lock", "#c90"]]), ["load_n", "locked"]],
];

function append(points) {
  const n = points.t_s.length;
  if (n && data.t_s.length && points.t_s[0] < data.t_s[data.t_s.length - 1]) KEYS.forEach((k) => (data[k] = []));
  KEYS.forEach((k) => { const col = points[k] || []; for (let i = 0; i < n; i++) data[k].push(k === "locked" ? (col[i] ? 1 : 0) : col[i]); });
  const t = data.t_s, cut = t.length ? t[t.length - 1] - WINDOW_S : 0;
  let drop = 0; while (drop < t.length && t[drop] < cut) drop++;
  if (drop) KEYS.forEach((k) => data[k].splice(0, drop));
  dirty = true;
}
function draw() {
  if (dirty) { plots.forEach(([u, cols]) => u.setData([data.t_s].concat(cols.map((c) => data[c])))); dirty = false; frames++; }
  requestAnimationFrame(draw);
}
requestAnimationFrame(draw);

const fmt = (v, d) => (v === null || v === undefined || Number.isNaN(v) ? "-" : Number(v).toFixed(d));
let filledGains = false;
async function poll() {
  try {
    const r = await fetch("/api/status", { headers: token ? { "x-pneubench-token": token } : {} });
    const s = await r.json();
    $("mode").textContent = s.mode; $("conn").textContent = s.connect || "";
    $("board_state").textContent = s.board_state;
    $("fault").textContent = s.fault; $("fault").className = s.fault_code ? "fault" : "ok";
    $("scheme").textContent = s.scheme || "-";
    const g = s.gains; $("gains").textContent = `lambda ${g.lambda}, k ${g.k}, d ${g.boundary}, a ${g.exponent}, zeta ${g.zeta}`;
    $("trajectory").textContent = s.trajectory ? `${s.trajectory}, ${fmt(s.duration_s, 1)} s` : "-";
    $("ended").textContent = s.ended || (s.running ? "running" : "-");
    $("received").textContent = s.received; $("lost").textContent = s.lost; $("duplicated").textContent = s.duplicated;
    $("host_dropped").textContent = s.host_dropped; $("view_dropped").textContent = s.view_dropped_batches; $("viewers").textContent = s.viewers;
    const l = s.lateness; $("p50").textContent = l.p50_us + " us"; $("p99").textContent = l.p99_us + " us"; $("pmax").textContent = l.max_us + " us"; $("overruns").textContent = l.overruns;
    const p = s.last;
    if (p) { $("now_t").textContent = fmt(p.t_s, 3); $("now_x").textContent = fmt(p.x_mm, 3); $("now_ref").textContent = fmt(p.ref_mm, 3);
      $("now_err").textContent = fmt(p.error_mm, 3); $("now_load").textContent = fmt(p.load_n, 2); $("now_lock").textContent = p.locked ? "engaged" : "released";
      $("now_t").dataset.tick = p.tick; }
    $("controls").classList.toggle("hidden", !s.control);
    if (s.control && !filledGains && s.gains) { ["lambda", "k", "boundary", "exponent", "zeta"].forEach((k) => ($("g_" + k).value = g[k])); filledGains = s.scheme !== ""; }
    if (s.mode === "review") review(); else stream();
  } catch (e) { $("conn").textContent = "no answer: " + e; }
  setTimeout(poll, 200);
}
poll();

let reviewing = false;
async function review() {
  if (reviewing) return; reviewing = true;
  $("reviewbox").classList.remove("hidden");
  document.querySelectorAll(".live").forEach((e) => e.classList.add("hidden"));
  const runs = (await (await fetch("/api/runs")).json()).runs;
  runs.forEach((n) => { const o = document.createElement("option"); o.textContent = n; $("runsel").appendChild(o); });
  const show = async () => {
    const t = await (await fetch("/api/trace?run=" + encodeURIComponent($("runsel").value))).json();
    KEYS.forEach((k) => (data[k] = t.points[k].map((v) => (v === null ? NaN : v))));
    $("revinfo").textContent = `${t.rows} rows, every ${t.every}th shown`; dirty = true;
  };
  $("runsel").onchange = show; show();
}

let streaming = false;
function stream() {
  if (streaming) return; streaming = true;
  const es = new EventSource("/api/stream");
  es.onmessage = (ev) => { batches++; append(JSON.parse(ev.data).points); };
}

async function post(path, body) {
  const r = await fetch("/api/" + path, { method: "POST", headers: { "x-pneubench-token": token, "content-type": "application/json" }, body: JSON.stringify(body || {}) });
  const j = await r.json().catch(() => ({}));
  $("msg").textContent = `${path}: ${r.status} ${j.ok || j.error || ""}`;
}
const num = (id) => Number($(id).value);
const dur = () => ({ duration_s: num("dur_s") });
$("b_step").onclick = () => post("start", { trajectory: { kind: "step", target_mm: num("step_mm"), step_time_s: 0 }, run: dur() });
$("b_sine").onclick = () => post("start", { trajectory: { kind: "sine", amplitude_mm: num("sine_amp"), frequency_hz: num("sine_hz"), offset_mm: num("sine_off") }, run: dur() });
$("b_ramp").onclick = () => post("start", { trajectory: { kind: "points", points: [{ t_s: 0, position_mm: 0 }, { t_s: num("ramp_s"), position_mm: num("ramp_mm") }] }, run: dur() });
$("b_points").onclick = () => post("start", { trajectory: { kind: "points", points: $("pts").value.split(",").map((p) => { const [t, x] = p.split(":").map(Number); return { t_s: t, position_mm: x }; }) }, run: dur() });
$("b_stop").onclick = () => post("stop");
$("b_abort").onclick = () => post("abort");
$("b_clear").onclick = () => post("clear");
$("b_lock").onclick = () => post("lock");
$("b_release").onclick = () => post("release");
$("b_gains").onclick = () => { const b = {}; ["lambda", "k", "boundary", "exponent", "zeta"].forEach((k) => { if ($("g_" + k).value !== "") b[k] = num("g_" + k); }); post("gains", b); };
$("clock").textContent = new Date().toISOString();
