// firesight ground-station dashboard: live incident and alarm lists, incident and alarm pages, a
// Leaflet map (vendored in static/vendor/leaflet) in WGS84 — vanilla JS, no build.
"use strict";

const $ = (s) => document.querySelector(s);
const API = "/api/v1";
const state = { alarms: [], incidents: [], selectedIncident: null, selected: null, tracks: {}, origin: null, filter: "", offset: 0, pageSize: 100 };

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
function fmtPos(a) {  // WGS84 lat, lon when known (local metres converted with the origin)
  if (!a.position) return "no position";
  const [x, y] = a.position;
  const ll = toLatLng(x, y, a.geo);
  return ll ? `${ll[0].toFixed(5)}, ${ll[1].toFixed(5)}` : `E ${x.toFixed(1)} N ${y.toFixed(1)} m (no origin)`;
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
  $("#detail").hidden = false; $("#incident").hidden = true;
  $("#d-id").textContent = a.alarm_id;
  if (a.incident_id) { $("#d-incident").href = "#/incident/" + encodeURIComponent(a.incident_id); $("#d-incident").textContent = "incident " + a.incident_id; }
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

// --- incidents ------------------------------------------------------------------------------
async function loadIncidents() {
  const data = await getJSON(API + "/incidents?limit=100");
  state.incidents = data.incidents;
  $("#inc-counts").textContent = `${data.total} incident${data.total === 1 ? "" : "s"}`;
  const tb = $("#incidents tbody");
  tb.replaceChildren();
  for (const i of data.incidents) {
    const img = i.thumb ? el("img", { class: "thumb", alt: "evidence", src: withToken(`${API}/images/${i.thumb}?thumb=true`) }) : "";
    const tr = el("tr", { "data-incident-id": i.incident_id, "data-status": i.status },
      el("td", {}, img), el("td", { text: i.kind }),
      el("td", {}, el("span", { class: "badge " + i.status, text: i.status })),
      el("td", { text: String(i.n_alarms) }), el("td", { text: i.uav_ids.join(", ") }),
      el("td", { text: fmtPos(i) }), el("td", { text: fmtTime(i.updated_at) }));
    if (i.incident_id === state.selectedIncident) tr.classList.add("sel");
    tr.addEventListener("click", () => { location.hash = "#/incident/" + encodeURIComponent(i.incident_id); });
    tb.append(tr);
  }
  $("#inc-empty").hidden = data.incidents.length > 0;
  drawMap();
}

async function showIncident(id) {
  state.selectedIncident = id; state.selected = null;
  let inc;
  try { inc = await getJSON(`${API}/incidents/${encodeURIComponent(id)}`); }
  catch (e) { $("#incident").hidden = true; return; }
  $("#detail").hidden = true; $("#incident").hidden = false;
  $("#i-id").textContent = inc.incident_id;
  const b = $("#i-status"); b.textContent = inc.status; b.className = "badge " + inc.status;
  const canAct = !!token();
  $("#i-confirm").disabled = !canAct || inc.status === "confirmed";
  $("#i-dismiss").disabled = !canAct || inc.status === "dismissed";
  $("#i-close").disabled = !canAct || inc.status === "closed";
  $("#i-cap").href = withToken(`${API}/exports/cap/incidents/${encodeURIComponent(inc.incident_id)}.xml`);
  $("#i-cap").hidden = inc.status !== "confirmed";
  const info = $("#i-info"); info.replaceChildren();
  for (const [k, v] of [["kind", inc.kind], ["position", fmtPos(inc)],
    ["± (1σ)", inc.position_sigma != null ? inc.position_sigma.toFixed(1) + " m" : "—"],
    ["alarms", inc.n_alarms], ["UAVs", inc.uav_ids.join(", ")], ["first", fmtTime(inc.first_t)], ["last", fmtTime(inc.last_t)]])
    info.append(el("tr", {}, el("td", { text: k }), el("td", { text: v == null ? "—" : String(v) })));
  const box = $("#i-alarms"); box.replaceChildren();
  for (const a of inc.alarms) {
    const im = a.images[0];
    const li = el("li", { "data-alarm-id": a.alarm_id },
      im ? el("img", { class: "thumb", alt: "evidence", src: withToken(`${API}/images/${im.sha256}?thumb=true`) }) : "",
      el("a", { href: "#/alarm/" + encodeURIComponent(a.alarm_id), text: a.alarm_id }),
      el("span", { class: "muted", text: ` ${a.uav_state}, ${fmtPos(a)}` }));
    box.append(li);
  }
  $("#i-history").replaceChildren(...inc.history.map((h) =>
    el("li", { text: `${new Date(h.at * 1000).toLocaleString()}: ${h.event} by ${h.by}` + (h.note ? ` — ${h.note}` : "") })));
  drawMap();
  focusOn(inc);
}
async function setIncidentStatus(status) {
  const id = state.selectedIncident; if (!id) return;
  const r = await fetch(`${API}/incidents/${encodeURIComponent(id)}/status`, {
    method: "POST", headers: { "Content-Type": "application/json", ...authHeaders() },
    body: JSON.stringify({ status }),
  });
  $("#i-msg").textContent = r.ok ? "" : `refused: HTTP ${r.status}`;
  await Promise.all([showIncident(id), loadIncidents(), loadAlarms()]);
}
$("#i-confirm").addEventListener("click", () => setIncidentStatus("confirmed"));
$("#i-dismiss").addEventListener("click", () => setIncidentStatus("dismissed"));
$("#i-close").addEventListener("click", () => setIncidentStatus("closed"));

// --- map: Leaflet (vendored), WGS84 everywhere ------------------------------------------------
// Base layers: the configured tile server, and an offline grid drawn locally (no network); the
// map falls back to the grid when tiles fail to load.
const R_EARTH = 6371008.8, RAD = Math.PI / 180;
function toLatLng(x, y, geo) {  // [lat, lon] or null when a local position has no origin
  if (geo) return [y, x];
  const o = state.origin;
  if (!o) return null;
  return [o.lat + (y / R_EARTH) / RAD, o.lon + (x / (R_EARTH * Math.cos(o.lat * RAD))) / RAD];
}
const OfflineGrid = L.GridLayer.extend({
  createTile(coords) {
    const tile = document.createElement("canvas");
    const size = this.getTileSize();
    tile.width = size.x; tile.height = size.y;
    const ctx = tile.getContext("2d");
    ctx.fillStyle = "#0f1418"; ctx.fillRect(0, 0, size.x, size.y);
    ctx.strokeStyle = "#25303a"; ctx.strokeRect(0, 0, size.x, size.y);
    const nw = this._map.unproject([coords.x * size.x, coords.y * size.y], coords.z);
    ctx.fillStyle = "#5d6b78"; ctx.font = "10px sans-serif";
    ctx.fillText(`${nw.lat.toFixed(4)}, ${nw.lng.toFixed(4)}`, 4, 12);
    return tile;
  },
});
let map = null, layers = null, fitted = false;
function initMap(cfg) {
  map = L.map("map", { zoomControl: true, attributionControl: true, worldCopyJump: true });
  const offline = new OfflineGrid({ attribution: "offline grid" });
  const bases = { "offline grid": offline };
  if (cfg.tiles) {
    const tiles = L.tileLayer(cfg.tiles, { maxZoom: 19, attribution: cfg.tiles_attribution || "" });
    let errors = 0;
    tiles.on("tileerror", () => {
      if (++errors === 4 && map.hasLayer(tiles)) {  // no tile server reachable: go offline
        map.removeLayer(tiles); offline.addTo(map);
        $("#map-frame").textContent = "(tiles unreachable: offline grid)";
      }
    });
    bases["map tiles"] = tiles;
    tiles.addTo(map);
  } else {
    offline.addTo(map);
    $("#map-frame").textContent = "(offline grid)";
  }
  L.control.layers(bases, {}, { collapsed: true }).addTo(map);
  L.control.scale({ imperial: false }).addTo(map);
  layers = L.layerGroup().addTo(map);
  const o = cfg.origin;
  map.setView(o ? [o.lat, o.lon] : [20, 0], o ? 14 : 2);
}
async function loadTracks() {
  const t = await getJSON(API + "/tracks");
  state.tracks = t.tracks; state.origin = t.origin || state.origin;
  drawMap();
}
function focusOn(item) {
  if (!map || !item.position) return;
  const ll = toLatLng(item.position[0], item.position[1], item.geo);
  if (ll) map.setView(ll, Math.max(map.getZoom(), 15));
}
function drawMap() {
  if (!map) return;
  layers.clearLayers();
  const pts = [];
  const colours = ["#6cb8ff", "#34c759", "#bf5af2", "#ffd60a", "#64d2ff", "#ff9f0a"];
  Object.entries(state.tracks).forEach(([u, track], k) => {
    const lls = track.map((q) => toLatLng(q[1], q[2], !!q[4])).filter(Boolean);
    if (!lls.length) return;
    L.polyline(lls, { className: "track", color: colours[k % colours.length], weight: 2 }).bindTooltip(u).addTo(layers);
    L.circleMarker(lls[lls.length - 1], { radius: 4, className: "uav", color: colours[k % colours.length] }).bindTooltip(u).addTo(layers);
    pts.push(...lls);
  });
  let unplaced = 0;
  for (const i of state.incidents || []) {
    if (!i.position) { unplaced++; continue; }
    const ll = toLatLng(i.position[0], i.position[1], i.geo);
    if (!ll) { unplaced++; continue; }
    if (i.position_sigma) L.circle(ll, { radius: 3 * i.position_sigma, className: "incident-sigma " + i.status, weight: 1 }).addTo(layers);
    const m = L.circleMarker(ll, { radius: 8, className: "incident " + i.status, weight: 2 })
      .bindTooltip(`incident ${i.incident_id} (${i.status}, ${i.n_alarms} alarms)`).addTo(layers);
    if (m.getElement()) m.getElement().setAttribute("data-incident-id", i.incident_id);
    m.on("click", () => { location.hash = "#/incident/" + encodeURIComponent(i.incident_id); });
    pts.push(ll);
  }
  for (const a of state.alarms) {
    if (!a.position) continue;
    const ll = toLatLng(a.position[0], a.position[1], a.geo);
    if (!ll) continue;
    const m = L.circleMarker(ll, { radius: 4, className: "fire " + a.status, weight: 1 })
      .bindTooltip(`${a.alarm_id} (${a.status})`).addTo(layers);
    if (m.getElement()) m.getElement().setAttribute("data-alarm-id", a.alarm_id);
    m.on("click", () => { location.hash = "#/alarm/" + encodeURIComponent(a.alarm_id); });
    pts.push(ll);
  }
  $("#map-unplaced").textContent = unplaced ? `${unplaced} incident${unplaced === 1 ? "" : "s"} without a position (not on the map)` : "";
  if (!fitted && pts.length) { map.fitBounds(L.latLngBounds(pts).pad(0.3), { maxZoom: 17 }); fitted = true; }
}

// --- routing and live updates -----------------------------------------------------------------
function route() {
  const { tok, route: r } = splitHash(location.hash);
  if (tok !== null) {  // a deep link with a token opened in a tab already showing the dashboard
    localStorage.setItem("fs-token", tok);
    $("#token").value = tok;
    history.replaceState(null, "", location.pathname + location.search + (r ? "#" + r : ""));
    whoami(); headerLinks();
  }
  const m = r.match(/^\/alarm\/(.+)$/), i = r.match(/^\/incident\/(.+)$/);
  if (m) { $("#incident").hidden = true; state.selectedIncident = null; showAlarm(decodeURIComponent(m[1])); }
  else if (i) showIncident(decodeURIComponent(i[1]));
  else { state.selected = null; state.selectedIncident = null; $("#detail").hidden = true; $("#incident").hidden = true; }
}
window.addEventListener("hashchange", route);

let pending = null;
function refreshSoon(alsoDetail) {
  if (pending) return;
  pending = setTimeout(async () => {
    pending = null;
    await Promise.all([loadAlarms().catch(() => {}), loadIncidents().catch(() => {}), loadTracks().catch(() => {})]);
    if (alsoDetail && state.selected) showAlarm(state.selected);
    if (alsoDetail && state.selectedIncident) showIncident(state.selectedIncident);
  }, 250);
}
function connect() {
  const es = new EventSource(withToken(API + "/events"));
  es.addEventListener("hello", () => { $("#live").textContent = "live"; $("#live").className = "live on"; refreshSoon(true); });
  es.addEventListener("alarm", (e) => { const d = JSON.parse(e.data); refreshSoon(d.alarm_id === state.selected); });
  es.addEventListener("status", (e) => { const d = JSON.parse(e.data); refreshSoon(d.alarm_id === state.selected); });
  es.addEventListener("incident", (e) => { const d = JSON.parse(e.data); refreshSoon(d.incident_id === state.selectedIncident); });
  es.addEventListener("track", () => loadTracks().catch(() => {}));
  es.addEventListener("resync", () => { refreshSoon(true); loadTracks().catch(() => {}); });
  es.onerror = () => { $("#live").textContent = "reconnecting…"; $("#live").className = "live off"; };
}

// a slow poll as well: covers changes made by other stations sharing a PostgreSQL store, whose
// events this server does not see
setInterval(() => refreshSoon(true), 15000);

whoami();
headerLinks();
getJSON(API + "/config").catch(() => ({ tiles: null, origin: null })).then((cfg) => {
  state.origin = cfg.origin;
  initMap(cfg);
  return Promise.all([loadAlarms(), loadIncidents()]);
}).then(route).catch((e) => { $("#empty").textContent = String(e); });
loadTracks().catch(() => {});
connect();
