// firesight ground-station dashboard: live alarm list, alarm page, map — vanilla JS, no build.
"use strict";

const $ = (s) => document.querySelector(s);
const API = "/api/v1";
const state = { alarms: [], selected: null, tracks: {}, origin: null, filter: "", offset: 0, pageSize: 100 };

// --- token: from #token=… once (then removed from the address bar) or localStorage ----------
// Deep links: "#token=…&/alarm/ID", "#/alarm/ID&token=…", "#/incident/ID" all work.
function splitHash(hash) {
  const parts = hash.replace(/^#/, "").split("&");
  let tok = null;
  const rest = [];
  for (const p of parts) {
    if (p.startsWith("token=")) tok = decodeURIComponent(p.slice(6)); else if (p) rest.push(p);
  }
  return { tok, route: rest.join("&") };
}
(function initToken() {
  const { tok, route } = splitHash(location.hash);
  if (tok !== null) {
    localStorage.setItem("fs-token", tok);
    history.replaceState(null, "", location.pathname + location.search + (route ? "#" + route : ""));
  }
  $("#token").value = localStorage.getItem("fs-token") || "";
  $("#token").addEventListener("change", (e) => {
    localStorage.setItem("fs-token", e.target.value.trim());
    whoami();
    headerLinks();
  });
})();

function token() { return localStorage.getItem("fs-token") || ""; }
function authHeaders() { const t = token(); return t ? { Authorization: "Bearer " + t } : {}; }
function withToken(url) {  // for <img> and EventSource, which cannot send headers
  const t = token();
  return t ? url + (url.includes("?") ? "&" : "?") + "access_token=" + encodeURIComponent(t) : url;
}
async function getJSON(url) {
  const r = await fetch(url, { headers: authHeaders() });
  if (!r.ok) throw new Error(url + ": HTTP " + r.status);
  return r.json();
}
function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
}
function svg(tag, attrs = {}) {
  const e = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  return e;
}
const fmtTime = (t) => (t > 1e9 ? new Date(t * 1000).toLocaleTimeString() : t.toFixed(1) + " s");
function fmtPos(a) {
  if (!a.position) return "—";
  const [x, y] = a.position;
  return a.geo ? `${y.toFixed(5)}, ${x.toFixed(5)}` : `E ${x.toFixed(1)} N ${y.toFixed(1)} m`;
}

// the header's export links carry the token too (they are plain links: no header can be set)
function headerLinks() {
  document.querySelectorAll("a[data-api]").forEach((a) => { a.href = withToken(a.dataset.api); });
}
// only http(s) or same-site relative links are followed (the server checks this as well)
function safeHref(u) {
  try {
    const url = new URL(u, location.href);
    return url.protocol === "http:" || url.protocol === "https:" ? url.href : null;
  } catch (e) { return null; }
}

async function whoami() {
  if (!token()) { $("#whoami").textContent = "(read-only)"; return; }
  try { const w = await getJSON(API + "/whoami"); $("#whoami").textContent = `${w.name} (${w.role})`; }
  catch (e) { $("#whoami").textContent = "token refused"; }
}

// --- alarm list -------------------------------------------------------------------------------
let known = new Set();
async function loadAlarms() {
  const q = state.filter ? "&status=" + state.filter : "";
  const data = await getJSON(`${API}/alarms?limit=${state.pageSize}&offset=${state.offset}` + q);
  state.alarms = data.alarms;
  $("#counts").textContent = `${data.total} alarm${data.total === 1 ? "" : "s"}`;
  const last = Math.min(data.total, state.offset + data.alarms.length);
  $("#page-info").textContent = data.total ? `${state.offset + 1}–${last} of ${data.total}` : "";
  $("#page-prev").disabled = state.offset === 0;
  $("#page-next").disabled = data.next_offset == null;
  state.nextOffset = data.next_offset;
  const tb = $("#alarms tbody");
  tb.replaceChildren();
  for (const a of data.alarms) {
    const img = a.thumb ? el("img", { class: "thumb", alt: "evidence", src: withToken(`${API}/images/${a.thumb}?thumb=true`) }) : "";
    const tr = el("tr", { "data-alarm-id": a.alarm_id, "data-status": a.status },
      el("td", {}, img), el("td", { text: a.alarm_id }), el("td", { text: a.uav_id }),
      el("td", { text: a.kind }), el("td", { text: a.uav_state }),
      el("td", {}, el("span", { class: "badge " + a.status, text: a.status })),
      el("td", { text: fmtPos(a) }), el("td", { text: fmtTime(a.updated_at) }));
    if (known.size && !known.has(a.alarm_id)) tr.classList.add("fresh");
    if (a.alarm_id === state.selected) tr.classList.add("sel");
    tr.addEventListener("click", () => { location.hash = "#/alarm/" + encodeURIComponent(a.alarm_id); });
    tb.append(tr);
  }
  known = new Set(data.alarms.map((a) => a.alarm_id));
  $("#empty").hidden = data.alarms.length > 0;
  drawMap();
}

// --- alarm page -------------------------------------------------------------------------------
async function showAlarm(id) {
  state.selected = id;
  document.querySelectorAll("#alarms tr.sel").forEach((r) => r.classList.remove("sel"));
  const row = document.querySelector(`#alarms tr[data-alarm-id="${CSS.escape(id)}"]`);
  if (row) row.classList.add("sel");
  let a;
  try { a = await getJSON(`${API}/alarms/${encodeURIComponent(id)}`); }
  catch (e) { $("#detail").hidden = true; return; }
  $("#detail").hidden = false;
  $("#d-id").textContent = a.alarm_id;
  const b = $("#d-status"); b.textContent = a.status; b.className = "badge " + a.status;
  $("#d-cap").href = withToken(`${API}/exports/cap/${encodeURIComponent(a.alarm_id)}.xml`);
  $("#d-cap").hidden = a.status !== "confirmed";
  const canAct = !!token();
  $("#btn-confirm").disabled = !canAct || a.status === "confirmed";
  $("#btn-dismiss").disabled = !canAct || a.status === "dismissed";
  $("#btn-reset").disabled = !canAct || a.status === "new";
  // evidence images with the detections drawn on top (bbox in image pixels)
  const box = $("#d-images"); box.replaceChildren();
  a.images.forEach((im, k) => {
    const fig = el("div", { class: "evidence" });
    fig.append(el("img", { src: withToken(`${API}/images/${im.sha256}`), alt: `evidence ${k}`, "data-sha": im.sha256 }));
    const over = svg("svg", { viewBox: `0 0 ${im.width} ${im.height}`, preserveAspectRatio: "none" });
    for (const d of a.detections.filter((d) => (d.image_index || 0) === k)) {
      const [x, y, w, h] = d.bbox;
      over.append(svg("rect", { x, y, width: w, height: h, class: "det" }));
      const fs = (12 * im.width) / 480;  // ≈ 12 px on screen (the image shows 480 px wide)
      const t = svg("text", { x, y: Math.max(fs, y - 2), "font-size": fs });
      t.textContent = `${d.kind} #${d.track_id}` + (d.score != null ? ` ${d.score.toFixed(2)}` : "");
      over.append(t);
    }
    fig.append(over);
    box.append(fig);
  });
  for (const u of a.evidence_urls || []) {
    const href = safeHref(u);
    if (href) box.append(el("a", { href, text: "evidence link", rel: "noopener noreferrer", target: "_blank" }));
  }
  const info = $("#d-info"); info.replaceChildren();
  const rows = [["UAV", a.uav_id], ["kind", a.kind], ["UAV says", a.uav_state], ["track", a.track_id],
    ["position", fmtPos(a)], ["± (1σ)", a.position_sigma != null ? a.position_sigma.toFixed(1) + " m" : "—"],
    ["raised", fmtTime(a.t)], ["received", new Date(a.received_at * 1000).toLocaleString()],
    ["status by", a.status_by ? `${a.status_by} at ${new Date(a.status_at * 1000).toLocaleString()}` : "—"],
    ["message", a.message]];
  for (const [k, v] of rows) info.append(el("tr", {}, el("td", { text: k }), el("td", { text: v == null ? "—" : String(v) })));
  $("#d-history").replaceChildren(...a.history.map((h) =>
    el("li", { text: `${fmtTime(h.t)}: ${fmtPos({ position: h.position, geo: a.geo })}` + (h.position_sigma != null ? ` ± ${h.position_sigma.toFixed(1)} m` : "") })));
  $("#d-changes").replaceChildren(...a.status_changes.map((c) =>
    el("li", { text: `${new Date(c.at * 1000).toLocaleString()}: ${c.status} by ${c.by}` + (c.note ? ` — ${c.note}` : "") })));
}

async function setStatus(status) {
  const id = state.selected; if (!id) return;
  const r = await fetch(`${API}/alarms/${encodeURIComponent(id)}/status`, {
    method: "POST", headers: { "Content-Type": "application/json", ...authHeaders() },
    body: JSON.stringify({ status }),
  });
  $("#d-msg").textContent = r.ok ? "" : `refused: HTTP ${r.status}`;
  await Promise.all([showAlarm(id), loadAlarms()]);
}
$("#btn-confirm").addEventListener("click", () => setStatus("confirmed"));
$("#btn-dismiss").addEventListener("click", () => setStatus("dismissed"));
$("#btn-reset").addEventListener("click", () => setStatus("new"));
$("#filter").addEventListener("change", (e) => { state.filter = e.target.value; state.offset = 0; loadAlarms(); });
$("#page-prev").addEventListener("click", () => { state.offset = Math.max(0, state.offset - state.pageSize); loadAlarms(); });
$("#page-next").addEventListener("click", () => { if (state.nextOffset != null) { state.offset = state.nextOffset; loadAlarms(); } });

// --- map: UAV tracks and fires in local metres (or lon/lat scaled by cos(lat)) -------------------
async function loadTracks() {
  const t = await getJSON(API + "/tracks");
  state.tracks = t.tracks; state.origin = t.origin;
  drawMap();
}
function toLocal(x, y, geo) {  // → [east, north] metres, or null when it cannot be placed
  const o = state.origin;
  if (!geo) return [x, y];
  if (!o) return null;
  const R = 6371008.8, rad = Math.PI / 180;
  return [(x - o.lon) * rad * R * Math.cos(o.lat * rad), (y - o.lat) * rad * R];
}
function drawMap() {
  const m = $("#map"); m.replaceChildren();
  const W = 600, H = 400, pad = 24;
  const anyLocal = state.alarms.some((a) => a.position && !a.geo) ||
    Object.values(state.tracks).some((p) => p.some((q) => !q[4]));
  const geoOnly = !anyLocal && !state.origin;
  const P = (x, y, geo) => (geoOnly ? [x * Math.cos((y * Math.PI) / 180) * 111320, y * 110540] : toLocal(x, y, geo));
  const fires = state.alarms.filter((a) => a.position).map((a) => ({ a, p: P(a.position[0], a.position[1], a.geo) })).filter((f) => f.p);
  const tracks = Object.entries(state.tracks).map(([u, pts]) => [u, pts.map((q) => P(q[1], q[2], !!q[4])).filter(Boolean)]);
  const all = fires.map((f) => f.p).concat(...tracks.map(([, p]) => p));
  $("#map-frame").textContent = geoOnly ? "(lon/lat)" : state.origin ? `(metres from ${state.origin.lat}, ${state.origin.lon})` : "(local metres)";
  if (!all.length) { const t = svg("text", { x: W / 2 - 60, y: H / 2 }); t.textContent = "no positions yet"; m.append(t); return; }
  let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (const [x, y] of all) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
  for (const { a, p } of fires) {  // keep the uncertainty circles in view
    const r = geoOnly ? 0 : a.position_sigma || 0;
    x0 = Math.min(x0, p[0] - r); x1 = Math.max(x1, p[0] + r); y0 = Math.min(y0, p[1] - r); y1 = Math.max(y1, p[1] + r);
  }
  const span = Math.max(x1 - x0, y1 - y0, 20);
  const s = Math.min((W - 2 * pad) / span, (H - 2 * pad) / span);
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const X = (x) => W / 2 + (x - cx) * s, Y = (y) => H / 2 - (y - cy) * s;  // north up
  const step = Math.pow(10, Math.floor(Math.log10(span / 4)));
  for (let g = Math.floor((cx - W / 2 / s) / step) * step; g < cx + W / 2 / s; g += step) m.append(svg("line", { x1: X(g), x2: X(g), y1: 0, y2: H, class: "grid" }));
  for (let g = Math.floor((cy - H / 2 / s) / step) * step; g < cy + H / 2 / s; g += step) m.append(svg("line", { y1: Y(g), y2: Y(g), x1: 0, x2: W, class: "grid" }));
  const bar = svg("line", { x1: 10, x2: 10 + step * s, y1: H - 10, y2: H - 10, stroke: "#8a9099", "stroke-width": 3 });
  const lab = svg("text", { x: 10, y: H - 15 }); lab.textContent = `${step} m`;
  m.append(bar, lab);
  const colours = ["#6cb8ff", "#34c759", "#bf5af2", "#ffd60a", "#64d2ff", "#ff9f0a"];
  tracks.forEach(([u, pts], k) => {
    if (!pts.length) return;
    m.append(svg("polyline", { points: pts.map(([x, y]) => `${X(x)},${Y(y)}`).join(" "), class: "track", stroke: colours[k % colours.length] }));
    const [lx, ly] = pts[pts.length - 1];
    m.append(svg("circle", { cx: X(lx), cy: Y(ly), r: 4, fill: colours[k % colours.length] }));
    const t = svg("text", { x: X(lx) + 6, y: Y(ly) - 6 }); t.textContent = u; m.append(t);
  });
  for (const { a, p } of fires) {
    if (a.position_sigma) m.append(svg("circle", { cx: X(p[0]), cy: Y(p[1]), r: Math.max(2, a.position_sigma * s), class: "sigma" }));
    const c = svg("circle", { cx: X(p[0]), cy: Y(p[1]), r: 5, class: "fire " + a.status, "data-alarm-id": a.alarm_id });
    const tt = svg("title"); tt.textContent = `${a.alarm_id} (${a.status})`; c.append(tt);
    c.addEventListener("click", () => { location.hash = "#/alarm/" + encodeURIComponent(a.alarm_id); });
    m.append(c);
  }
}

// --- routing and live updates -----------------------------------------------------------------
function route() {
  const m = splitHash(location.hash).route.match(/^\/alarm\/(.+)$/);
  if (m) showAlarm(decodeURIComponent(m[1])); else { state.selected = null; $("#detail").hidden = true; }
}
window.addEventListener("hashchange", route);

let pending = null;
function refreshSoon(alsoDetail) {
  if (pending) return;
  pending = setTimeout(async () => {
    pending = null;
    await Promise.all([loadAlarms().catch(() => {}), loadTracks().catch(() => {})]);
    if (alsoDetail && state.selected) showAlarm(state.selected);
  }, 250);
}
function connect() {
  const es = new EventSource(withToken(API + "/events"));
  es.addEventListener("hello", () => { $("#live").textContent = "live"; $("#live").className = "live on"; refreshSoon(true); });
  es.addEventListener("alarm", (e) => { const d = JSON.parse(e.data); refreshSoon(d.alarm_id === state.selected); });
  es.addEventListener("status", (e) => { const d = JSON.parse(e.data); refreshSoon(d.alarm_id === state.selected); });
  es.addEventListener("track", () => loadTracks().catch(() => {}));
  es.addEventListener("resync", () => { refreshSoon(true); loadTracks().catch(() => {}); });
  es.onerror = () => { $("#live").textContent = "reconnecting…"; $("#live").className = "live off"; };
}

// a slow poll as well: covers changes made by other stations sharing a PostgreSQL store, whose
// events this server does not see
setInterval(() => refreshSoon(true), 15000);

whoami();
headerLinks();
loadAlarms().then(route).catch((e) => { $("#empty").textContent = String(e); });
loadTracks().catch(() => {});
connect();
