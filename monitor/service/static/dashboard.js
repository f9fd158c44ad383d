// gearwatch live dashboard: no build step, no third-party code. Reads the service's JSON API and
// its server-sent event stream (/api/stream); draws the trends on <canvas> itself.
"use strict";

const HOUR_NS = 3600e9;
const state = { gearboxes: [], current: null, trend: {}, stream: null, limits: [] };
const PALETTE = ["#1f6fb2", "#2e7d32", "#6a3fb2", "#00838f", "#8d6e63", "#ad1457"];
const LIMIT_COLORS = { alert_high: "#c77700", alert_low: "#c77700", danger_high: "#b3261e", danger_low: "#b3261e" };

function fmt(v, digits) {
  if (v === null || v === undefined || !isFinite(v)) return "–";
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
  return v.toFixed(digits === undefined ? 3 : digits);
}

function dataTime(ns) {
  if (ns === null || ns === undefined) return "–";
  return new Date(ns / 1e6).toISOString().replace("T", " ").replace(/\.\d+Z$/, "Z");
}

async function getJson(path) {
  const r = await fetch(path, { headers: { Accept: "application/json" } });
  if (!r.ok) throw new Error(`${path}: ${r.status}`);
  return r.json();
}

// ---------------------------------------------------------------------------- charts
function drawChart(canvas, series, opts) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || canvas.width, h = canvas.clientHeight || canvas.height;
  if (canvas.width !== Math.round(w * dpr)) { canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr); }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const pad = { l: 52, r: 10, t: 8, b: 22 };
  let t0 = Infinity, t1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const s of series) for (const [t, y] of s.points) {
    if (y === null || !isFinite(y)) continue;
    t0 = Math.min(t0, t); t1 = Math.max(t1, t); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  for (const ref of opts.refs || []) { y0 = Math.min(y0, ref.y); y1 = Math.max(y1, ref.y); }
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillStyle = "#65707c";
  if (!isFinite(t0)) { ctx.fillText("no data yet", pad.l, h / 2); return; }
  if (y1 - y0 < 1e-12) { y0 -= 0.5 * (Math.abs(y0) || 1) * 0.1; y1 += 0.5 * (Math.abs(y1) || 1) * 0.1; }
  const span = y1 - y0; y0 -= 0.06 * span; y1 += 0.06 * span;
  if (t1 === t0) t1 = t0 + 1e9;
  const X = (t) => pad.l + (t - t0) / (t1 - t0) * (w - pad.l - pad.r);
  const Y = (y) => h - pad.b - (y - y0) / (y1 - y0) * (h - pad.t - pad.b);
  ctx.strokeStyle = "#e3e7eb"; ctx.lineWidth = 1;
  for (let i = 0; i <= 4; i++) {
    const y = y0 + (y1 - y0) * i / 4, py = Y(y);
    ctx.beginPath(); ctx.moveTo(pad.l, py); ctx.lineTo(w - pad.r, py); ctx.stroke();
    ctx.fillText(fmt(y, 2), 4, py + 4);
  }
  const minutes = (t1 - t0) / 60e9;
  const spanText = `last ${minutes < 1 ? Math.round(minutes * 60) + " s" : minutes.toFixed(1) + " min"} (data time)`;
  ctx.fillText(spanText, pad.l, h - 6);
  // limit lines, each label at the right end above its line; a label that would overlap the one
  // before (two limits at one level) moves below its line
  const placed = [];
  for (const ref of [...(opts.refs || [])].sort((a, b) => b.y - a.y)) {
    const py = Y(ref.y);
    ctx.strokeStyle = ref.color; ctx.setLineDash([4, 3]);
    ctx.beginPath(); ctx.moveTo(pad.l, py); ctx.lineTo(w - pad.r, py); ctx.stroke();
    ctx.setLineDash([]); ctx.fillStyle = ref.color;
    let ly = py - 3;
    while (placed.some((y) => Math.abs(y - ly) < 11)) ly += 11;
    placed.push(ly);
    ctx.fillText(ref.label, w - pad.r - ctx.measureText(ref.label).width, ly);
  }
  // the legend on the bottom line, after the time span (clear of the limit labels)
  let lx = pad.l + ctx.measureText(spanText).width + 16;
  for (const s of series) {
    ctx.strokeStyle = s.color; ctx.lineWidth = s.width || 1.5; ctx.setLineDash(s.dash || []);
    ctx.beginPath(); let up = false;
    for (const [t, y] of s.points) {
      if (y === null || !isFinite(y)) { up = false; continue; }
      if (up) ctx.lineTo(X(t), Y(y)); else { ctx.moveTo(X(t), Y(y)); up = true; }
    }
    ctx.stroke(); ctx.setLineDash([]);
    if (series.length > 1) { ctx.fillStyle = s.color; ctx.fillText(s.label, lx, h - 6); lx += ctx.measureText(s.label).width + 14; }
  }
}

// each rule's limits (as evaluated at the newest frame) as dashed lines on the chart of its input
function limitRefs(match, scale) {
  const refs = [];
  for (const l of state.limits) {
    if (l.measure !== "value" || !match(l.input)) continue;
    for (const k of ["alert_high", "danger_high", "alert_low", "danger_low"]) {
      if (l[k] === null || l[k] === undefined) continue;
      refs.push({ y: l[k] * scale, label: `${l.alarm} ${k.replace("_", " ")}`, color: LIMIT_COLORS[k] });
    }
  }
  return refs;
}

function drawCharts() {
  const pts = state.trend[state.current] || [];
  const col = (k) => pts.map((p) => [p.t_ns, p[k]]);
  const channels = pts.length ? Object.keys(pts[pts.length - 1].rms_channels || {}) : [];
  const rmsSeries = channels.map((ch, i) => ({ label: `RMS ${ch}`, color: PALETTE[i % PALETTE.length], width: 2,
                                              points: pts.map((p) => [p.t_ns, (p.rms_channels || {})[ch]]) }));
  rmsSeries.push({ label: "SD (AC-coupled: = RMS)", color: "#c77700", points: col("sd"), dash: [5, 3] });
  const rmsChart = document.getElementById("chart-rms");
  rmsChart.dataset.series = rmsSeries.map((s) => s.label).join("|");
  const rmsRefs = limitRefs((c) => c.endsWith(".rms"), 1);
  drawChart(rmsChart, rmsSeries, { refs: rmsRefs });
  rmsChart.dataset.limits = rmsRefs.map((r) => r.label).join("|");
  drawChart(document.getElementById("chart-mesh"), [{ label: "shift", color: "#6a3fb2", points: col("mesh_shift_pct") }],
    { refs: limitRefs((c) => c.endsWith(".mesh_shift_rel"), 100) });
  drawChart(document.getElementById("chart-stiffness"), [{ label: "deviation", color: "#2e7d32", points: col("stiffness_dev_pct") }],
    { refs: limitRefs((c) => c === "twin.stiffness_dev_rel", 100) });
  const sbRefs = [{ y: 1.0, label: "S_B = 1", color: "#b3261e" }, ...limitRefs((c) => c === "twin.s_b", 1)];
  const sbChart = document.getElementById("chart-sb");
  drawChart(sbChart, [{ label: "S_B", color: "#b3261e", points: col("s_b"), width: 2 }], { refs: sbRefs });
  sbChart.dataset.limits = sbRefs.map((r) => r.label).join("|");
}

// ---------------------------------------------------------------------------- state
function showLatest(snap) {
  const l = snap.latest || {};
  const accel = Object.keys(l).find((k) => k.endsWith(".rms"));
  const ch = accel ? accel.slice(0, -4) : "";
  const pct = (v) => (v === null || v === undefined ? "–" : fmt(100 * v, 3) + " %");
  document.getElementById("rms-value").textContent = fmt(l[ch + ".rms"]);
  document.getElementById("sd-value").textContent = fmt(l[ch + ".sd"]);
  document.getElementById("kurtosis-value").textContent = fmt(l[ch + ".kurtosis"], 2);
  document.getElementById("mesh-value").textContent = pct(l[ch + ".mesh_shift_rel"]);
  document.getElementById("stiffness-value").textContent = pct(l["twin.stiffness_dev_rel"]);
  document.getElementById("sb-value").textContent = fmt(l["twin.s_b"], 2);
  const rpm = l.speed_rpm, tq = l.torque_nm, oil = l.oil_temp_c;
  document.getElementById("op-value").textContent = `${fmt(rpm, 0)} rpm · ${fmt(tq, 1)} N·m · oil ${fmt(oil, 1)} °C`;
  document.getElementById("frames-value").textContent = `${snap.frames} · ${snap.shed_samples}`;
}

function alarmRow(body, name) {
  // one row per alarm, made once and updated in place: a button never vanishes under the pointer
  let tr = body.querySelector(`tr[data-alarm="${CSS.escape(name)}"]`);
  if (tr) return tr;
  tr = document.createElement("tr");
  tr.dataset.alarm = name;
  for (let i = 0; i < 6; i++) {
    const td = document.createElement("td");
    if (i === 1) td.className = "state"; if (i >= 4) td.className = "num";
    tr.appendChild(td);
  }
  const td = document.createElement("td");
  const ack = document.createElement("button");
  ack.textContent = "Acknowledge"; ack.className = "ack";
  ack.onclick = () => act(name, "acknowledge", {});
  const shelve = document.createElement("button");
  shelve.className = "shelve";
  shelve.onclick = () => {
    if (tr.classList.contains("shelved")) return act(name, "unshelve", {});
    const d = document.getElementById("shelve-duration").value;
    return act(name, "shelve", d ? { duration_s: Number(d) } : {});
  };
  const service = document.createElement("button");
  service.className = "service";
  service.onclick = () => act(name, tr.classList.contains("out_of_service") ? "return_to_service" : "remove_from_service", {});
  td.append(ack, shelve, service); tr.appendChild(td); body.appendChild(tr);
  return tr;
}

function showAlarms(alarms) {
  const body = document.getElementById("alarm-rows");
  for (const [name, a] of Object.entries(alarms)) {
    const tr = alarmRow(body, name);
    tr.className = a.state;
    const cells = [name, a.state, a.severity || "–", dataTime(a.since_ns), fmt(a.last_value), String(a.raised)];
    cells.forEach((text, i) => { if (tr.cells[i].textContent !== text) tr.cells[i].textContent = text; });
    tr.querySelector("button.ack").disabled = !(a.state === "unacknowledged" || a.state === "rtn_unacknowledged" || a.state === "latched");
    const shelve = tr.querySelector("button.shelve");
    shelve.textContent = a.state === "shelved" ? "Unshelve" : "Shelve";
    shelve.disabled = a.state === "out_of_service";
    tr.querySelector("button.service").textContent = a.state === "out_of_service" ? "Return to service" : "Remove from service";
  }
  for (const tr of [...body.rows]) if (!(tr.dataset.alarm in alarms)) tr.remove();
}

function token() {
  let t = sessionStorage.getItem("gearwatch-token");
  if (!t) {
    t = window.prompt("API token of this gearwatch service (asked once per session):");
    if (t) sessionStorage.setItem("gearwatch-token", t);
  }
  return t;
}

async function act(alarm, action, body) {
  const status = document.getElementById("action-status");
  const t = token();
  if (!t) { status.textContent = "no token given: nothing changed"; return; }
  const note = document.getElementById("action-note").value.trim();
  if (note) body = { ...body, note };
  const r = await fetch(`/api/gearboxes/${encodeURIComponent(state.current)}/alarms/${encodeURIComponent(alarm)}/${action}`, {
    method: "POST", headers: { "Content-Type": "application/json", Authorization: `Bearer ${t}` }, body: JSON.stringify(body),
  });
  const doc = await r.json().catch(() => ({}));
  if (!r.ok) {
    if (r.status === 401 || r.status === 403) sessionStorage.removeItem("gearwatch-token");
    status.textContent = `${action} ${alarm}: ${doc.error || r.status}`;
    return;
  }
  status.textContent = `${action} ${alarm}: now ${doc.state.state}`;
  document.getElementById("action-note").value = "";
  await refresh();
  await showEvents();
}

async function showEvents() {
  if (!state.current) return;
  const events = await getJson(`/api/gearboxes/${encodeURIComponent(state.current)}/events?limit=30`);
  const body = document.getElementById("event-rows");
  body.replaceChildren(...events.reverse().map((e) => {
    const tr = document.createElement("tr");
    tr.className = e.kind;
    for (const text of [dataTime(e.time_ns), e.alarm || "(gearbox)", e.kind, e.state_after, e.severity || "–", fmt(e.value), e.note]) {
      const td = document.createElement("td"); td.textContent = text; tr.appendChild(td);
    }
    return tr;
  }));
}

async function refresh() {
  if (!state.current) return;
  const snap = await getJson(`/api/gearboxes/${encodeURIComponent(state.current)}`);
  showLatest(snap);
  showAlarms(snap.alarms || {});
}

async function select(id) {
  state.current = id;
  for (const b of document.querySelectorAll("#tabs button")) b.classList.toggle("active", b.dataset.gearbox === id);
  state.trend[id] = await getJson(`/api/gearboxes/${encodeURIComponent(id)}/trend`);
  state.limits = await getJson(`/api/gearboxes/${encodeURIComponent(id)}/limits`);
  await refresh();
  await showEvents();
  drawCharts();
}

function connect() {
  const link = document.getElementById("link");
  const es = new EventSource("/api/stream");
  state.stream = es;
  es.onopen = () => { link.textContent = "live"; link.className = "link up"; };
  es.onerror = () => { link.textContent = "reconnecting…"; link.className = "link down"; };
  let pending = false;
  es.addEventListener("frame", (ev) => {
    const p = JSON.parse(ev.data);
    const list = state.trend[p.gearbox] || (state.trend[p.gearbox] = []);
    list.push(p);
    while (list.length && p.t_ns - list[0].t_ns > HOUR_NS) list.shift();
    if (p.gearbox === state.current && !pending) {
      pending = true;
      setTimeout(async () => {
        pending = false;
        state.limits = await getJson(`/api/gearboxes/${encodeURIComponent(state.current)}/limits`).catch(() => state.limits);
        drawCharts();
        await refresh().catch(() => {});
      }, 250);
    }
  });
  es.addEventListener("alarm", () => { refresh().catch(() => {}); showEvents().catch(() => {}); });
}

async function start() {
  state.gearboxes = await getJson("/api/gearboxes");
  const tabs = document.getElementById("tabs");
  for (const g of state.gearboxes) {
    const b = document.createElement("button");
    b.textContent = g.gearbox; b.dataset.gearbox = g.gearbox; b.onclick = () => select(g.gearbox);
    tabs.appendChild(b);
  }
  if (state.gearboxes.length) await select(state.gearboxes[0].gearbox);
  connect();
  window.addEventListener("resize", drawCharts);
}

start().catch((e) => { document.getElementById("link").textContent = `error: ${e.message}`; });
