// Live map of the swarm: telemetry frames from WS /api/telemetry drawn with Leaflet, which the ground
// station serves itself (/static/leaflet, the xstatic-leaflet package): no external assets.
// Without a basemap the map is the local plane in metres: L.CRS.Simple, 1 unit = 1 m, x east,
// y north (Leaflet's [lat, lng] is [y, x]). With the ground station's tile_url (data-tile-url) and
// a known origin it is Web Mercator with that tile layer, local metres converted around the origin.
// The view is fitted to the swarm once, at the first frame with a position (and by the fit button),
// so the user's pan and zoom stick. The token for commands comes from the input or the URL
// fragment #token=... The frame's `commands` (newest first) fill the Commands panel; a queued one
// can be cancelled. The flight command being flown (the newest one sent) has its plan drawn: every
// member's route and slot as its companion reported it (GET /api/commands/{id}/plan), never a guess.
"use strict";

const TRAIL_POINTS = 300;
const TRAIL_EVERY_S = 0.2; // one trail point per aircraft at most this often: 60 s of trail at any frame rate
const FIT_PAD_M = 300; // a fitted view shows at least this much around the swarm
const TILE_URL = document.body.dataset.tileUrl || "";
// Replay mode (replay.js feeds render() a recorded flight's frames; no WebSocket): #replay=<flight>
// in the URL, or a server that only replays (data-replay on <body>).
const REPLAY = Boolean(document.body.dataset.replay) || /(?:^|&)replay=/.test(location.hash.slice(1));
const WGS84_A = 6378137, WGS84_E2 = 6.69437999014e-3;
const trails = new Map(); // aircraft id -> [[x, y, unix_s], ...] in local metres (survives a map rebuild)
const commandRows = new Map(); // command id -> { row, key }: a row is rebuilt only when it changes
const ENDED_WITH_REASON = new Set(["failed", "superseded", "cancelled"]);
let latest = null;
let plans = []; // the last drawPlans input, drawn again when the map is rebuilt
// the plan drawn: its command row's key, how many routes it had, when it was fetched (ms)
const planShown = { key: null, routes: 0, at: -Infinity, fetching: false };
const FLIGHT_KINDS = new Set(["assemble", "switch", "avoid", "drop", "rtl", "hold"]);
const FLOWN = new Set(["sent", "planning", "executing", "done"]);
const PLAN_RETRY_MS = 2000; // while members have not all reported a route, fetch again this often
let view = null; // the Leaflet map and what is drawn on it (buildMap)

const finite = (v) => typeof v === "number" && Number.isFinite(v); // frames carry null for non-finite
const isPoint = (p) => Array.isArray(p) && finite(p[0]) && finite(p[1]);
const hasFix = (a) => finite(a.x_m) && finite(a.y_m);

function tokenFromFragment() {
  const match = /(?:^|&)token=([^&]+)/.exec(location.hash.slice(1));
  return match ? decodeURIComponent(match[1]) : "";
}

function textElement(text) { // tooltip content as text, never parsed as HTML
  const node = document.createElement("div");
  node.textContent = text;
  return node;
}

// Local metres [x east, y north] -> LatLng. Without a basemap the plane is the CRS itself. On a
// basemap: flat earth around the origin, with the ellipsoid's radii of curvature there; within the
// few km a swarm spans this is well under a metre from the ENU x/y the ground station computes.
function toLatLng(p) {
  const geo = view.geo;
  if (!geo) return L.latLng(p[1], p[0]);
  const phi = (geo.lat * Math.PI) / 180, w = 1 - WGS84_E2 * Math.sin(phi) ** 2;
  const north = (WGS84_A * (1 - WGS84_E2)) / w ** 1.5, east = (WGS84_A / Math.sqrt(w)) * Math.cos(phi);
  return L.latLng(geo.lat + (p[1] / north) * (180 / Math.PI), geo.lon + (p[0] / east) * (180 / Math.PI));
}

const FitControl = L.Control.extend({
  options: { position: "topleft" },
  onAdd() {
    const button = L.DomUtil.create("button", "leaflet-bar fit-view");
    button.id = "fit-view";
    button.type = "button";
    button.textContent = "fit";
    button.title = "fit the view to the swarm";
    L.DomEvent.disableClickPropagation(button);
    L.DomEvent.on(button, "click", () => fitSwarm(latest));
    return button;
  },
});

// (Re)build the map: the local plane (geo null) or Web Mercator with the tile layer around `geo`.
function buildMap(geo) {
  if (view) view.map.remove();
  const options = geo ? { zoomSnap: 0.25 } : { crs: L.CRS.Simple, minZoom: -8, maxZoom: 4, zoomSnap: 0.25 };
  const map = L.map("map", options);
  const layers = {
    aircraft: L.layerGroup(), trails: L.layerGroup(), obstacles: L.layerGroup(), fence: L.layerGroup(),
    origin: L.layerGroup(), plans: L.layerGroup(),
  };
  view = { map, layers, geo, markers: new Map(), trailLines: new Map(), overlayKey: null, fitted: false };
  const overlays = {
    aircraft: layers.aircraft, trails: layers.trails, "obstacles and areas": layers.obstacles,
    fence: layers.fence, origin: layers.origin, "planned routes": layers.plans,
  };
  if (geo) {
    overlays.basemap = L.tileLayer(TILE_URL, { maxZoom: 19 }).addTo(map);
  } else {
    view.grid = L.polyline([], { className: "grid", color: "#cfd6dc", weight: 1, interactive: false });
    overlays.grid = view.grid.addTo(map);
    map.on("moveend", drawGrid);
    map.attributionControl.addAttribution("local plane: x east, y north, metres");
  }
  for (const layer of Object.values(layers)) layer.addTo(map);
  L.control.layers(null, overlays).addTo(map);
  L.control.scale({ metric: true, imperial: false }).addTo(map);
  new FitControl().addTo(map);
  fitTo([]);
  drawPlans(plans);
}

function drawGrid() { // lines every power of ten metres, 2 to 20 across the view
  const b = view.map.getBounds();
  const step = Math.pow(10, Math.floor(Math.log10((b.getEast() - b.getWest()) / 2)));
  const lines = [];
  for (let x = Math.ceil(b.getWest() / step) * step; x <= b.getEast(); x += step)
    lines.push([[b.getSouth(), x], [b.getNorth(), x]]);
  for (let y = Math.ceil(b.getSouth() / step) * step; y <= b.getNorth(); y += step)
    lines.push([[y, b.getWest()], [y, b.getEast()]]);
  view.grid.setLatLngs(lines);
}

function overlayPoints(overlay) {
  const points = [];
  if (!overlay) return points;
  const area = overlay.area;
  if (area && isPoint(area.center) && finite(area.length_m) && finite(area.width_m)) {
    const [cx, cy] = area.center, l = area.length_m, w = area.width_m;
    points.push([cx - l / 2, cy - w / 2], [cx + l / 2, cy + w / 2]);
  }
  for (const o of overlay.obstacles || []) {
    if (!o || !isPoint(o.center) || !finite(o.radius_m)) continue;
    const [cx, cy] = o.center, r = o.radius_m;
    points.push([cx - r, cy - r], [cx + r, cy + r]);
  }
  return points;
}

// Fit the view to these local points with FIT_PAD_M around them (the origin when there are none).
function fitTo(points) {
  const all = points.length ? points : [[0, 0]];
  const xs = all.map((p) => p[0]), ys = all.map((p) => p[1]);
  const corners = [
    [Math.min(...xs) - FIT_PAD_M, Math.min(...ys) - FIT_PAD_M],
    [Math.max(...xs) + FIT_PAD_M, Math.max(...ys) + FIT_PAD_M],
  ];
  view.map.fitBounds(L.latLngBounds(corners.map(toLatLng)), { animate: false });
}

function fitSwarm(frame) {
  if (!frame) return fitTo([]);
  fitTo((frame.aircraft || []).filter(hasFix).map((a) => [a.x_m, a.y_m]).concat(overlayPoints(frame.overlay)));
}

function drawOverlay(overlay) {
  const { obstacles, fence } = view.layers;
  obstacles.clearLayers();
  fence.clearLayers();
  if (!overlay) return;
  const area = overlay.area;
  if (area && isPoint(area.center) && finite(area.length_m) && finite(area.width_m)) {
    const [cx, cy] = area.center, l = area.length_m / 2, w = area.width_m / 2;
    const corners = [[cx - l, cy - w], [cx + l, cy - w], [cx + l, cy + w], [cx - l, cy + w]];
    L.polygon(corners.map(toLatLng), {
      className: "area", color: "#c08000", weight: 2, dashArray: "8 5", fill: false, interactive: false,
    }).addTo(obstacles);
  }
  for (const o of overlay.obstacles || []) {
    if (!o || !isPoint(o.center) || !finite(o.radius_m)) continue;
    L.circle(toLatLng(o.center), {
      radius: o.radius_m, className: "obstacle", color: "#d03030", weight: 1.5, fillOpacity: 0.25,
    }).bindTooltip(textElement(`obstacle at ${o.center.join(", ")} m, radius ${o.radius_m} m`)).addTo(obstacles);
  }
  const geofence = overlay.geofence;
  const style = { className: "geofence", color: "#7c3aed", weight: 2.5, dashArray: "12 6", fill: false, interactive: false };
  if (geofence && Array.isArray(geofence.polygon)) {
    L.polygon(geofence.polygon.filter(isPoint).map(toLatLng), style).addTo(fence);
  } else if (geofence && geofence.circle && isPoint(geofence.circle.center) && finite(geofence.circle.radius_m)) {
    L.circle(toLatLng(geofence.circle.center), { ...style, radius: geofence.circle.radius_m }).addTo(fence);
  }
}

function drawOrigin(origin) {
  const group = view.layers.origin;
  group.clearLayers();
  const where = origin && finite(origin.lat) && finite(origin.lon)
    ? `origin ${origin.lat.toFixed(6)}, ${origin.lon.toFixed(6)}` : "origin (not known yet)";
  L.circleMarker(toLatLng([0, 0]), { className: "origin", radius: 5, color: "#1d2330", weight: 2, fillOpacity: 0 })
    .bindTooltip(textElement(`${where} · x 0, y 0`)).addTo(group);
}

/**
 * Draw planned routes on the "planned routes" layer, replacing the ones drawn before.
 * plans: [{aircraft_id, points: [[x, y], ...], slot: [x, y], planned_arrival_s}] in local metres:
 * each route as a dashed line, its slot as a ring (its tooltip says when the aircraft arrives).
 */
function drawPlans(next) {
  plans = next || [];
  const group = view.layers.plans;
  group.clearLayers();
  for (const plan of plans) {
    const route = (plan.points || []).filter(isPoint).map(toLatLng);
    const style = { className: "plan", color: "#0d9488", weight: 2, interactive: false };
    if (route.length >= 2) {
      const line = L.polyline(route, { ...style, dashArray: "6 4" }).addTo(group);
      line.aircraftId = plan.aircraft_id; // read back by planDrawn()
      line.points = plan.points.filter(isPoint);
    }
    if (isPoint(plan.slot)) {
      const when = finite(plan.planned_arrival_s) ? ` · arrives at swarm t ${fmt(plan.planned_arrival_s)} s` : "";
      L.circleMarker(toLatLng(plan.slot), { ...style, className: "slot", radius: 6, interactive: true })
        .bindTooltip(textElement(`slot of aircraft ${plan.aircraft_id}${when}`)).addTo(group);
    }
  }
}

// The routes drawn, as [{aircraft_id, points}] in local metres (for the page test and the console).
function planDrawn() {
  const out = [];
  view.layers.plans.eachLayer((layer) => { if (layer.points) out.push({ aircraft_id: layer.aircraftId, points: layer.points }); });
  return out.sort((a, b) => a.aircraft_id - b.aircraft_id);
}

// The flight command being flown: the newest flight command sent (the rows come newest first).
function planTarget(commands) {
  return commands.find((c) => FLIGHT_KINDS.has(c.kind) && FLOWN.has(c.status)) || null;
}

// Fetch and draw the plan of the command being flown when its row changes, and again every
// PLAN_RETRY_MS while some member has not reported its route yet.
async function refreshPlan(commands) {
  const c = planTarget(commands);
  if (!c) {
    if (planShown.key !== null) { planShown.key = null; drawPlans([]); }
    return;
  }
  const key = JSON.stringify([c.id, c.status, c.planned_arrival_s, c.comm_rounds, c.reporting_aircraft]);
  const missing = planShown.routes < (c.members || []).length && performance.now() - planShown.at > PLAN_RETRY_MS;
  if (planShown.fetching || (key === planShown.key && !missing)) return;
  planShown.fetching = true;
  planShown.at = performance.now();
  try {
    const response = await fetch(`/api/commands/${c.id}/plan`);
    if (!response.ok) return;
    const plan = await response.json();
    planShown.key = key;
    planShown.routes = plan.routes.length;
    drawPlans(plan.routes.map((r) => ({
      aircraft_id: r.aircraft_id, points: r.path, slot: r.slot, planned_arrival_s: r.planned_arrival_s,
    })));
  } finally {
    planShown.fetching = false;
  }
}

function aircraftText(a) {
  return `aircraft ${a.id} · ${a.mode || "–"} · control ${a.control || "–"} · ` +
    `alt ${fmt(a.alt_m)} m · IAS ${fmt(a.airspeed_mps, 1)} m/s · hdg ${fmt(a.heading_deg)}°`;
}

// The marker's element exists only while its layer is shown: paint it now and whenever it is added.
function paintMarker(marker) {
  const node = marker.getElement(), a = marker.aircraft;
  if (!node) return;
  node.classList.toggle("stale", !(a.link && a.link.healthy));
  Object.assign(node.dataset, { id: a.id, control: a.control || "", x: a.x_m.toFixed(1), y: a.y_m.toFixed(1) });
  node.firstElementChild.style.transform = `rotate(${finite(a.heading_deg) ? a.heading_deg : 0}deg)`;
}

function drawAircraft(aircraft) {
  const seen = new Set();
  for (const a of aircraft) {
    if (!hasFix(a)) continue;
    seen.add(a.id);
    const trail = trails.get(a.id) || [];
    let line = view.trailLines.get(a.id);
    if (!line) {
      line = L.polyline([], { className: "trail", color: "#1f5fbf", opacity: 0.45, weight: 2, interactive: false });
      view.trailLines.set(a.id, line.addTo(view.layers.trails));
    }
    line.setLatLngs(trail.map(toLatLng));
    let marker = view.markers.get(a.id);
    if (!marker) {
      const icon = L.divIcon({
        className: "aircraft", iconSize: [24, 24], iconAnchor: [12, 12],
        html: `<svg viewBox="-12 -12 24 24" width="24" height="24"><polygon points="0,-10 7,8 0,4 -7,8"/></svg>` +
          `<span class="label">${Number(a.id)}</span>`,
      });
      marker = L.marker(toLatLng([a.x_m, a.y_m]), { icon, keyboard: false });
      marker.tip = textElement("");
      marker.bindTooltip(marker.tip, { direction: "right", offset: [14, 0] });
      marker.on("add", () => paintMarker(marker));
      view.markers.set(a.id, marker);
    }
    marker.aircraft = a;
    marker.tip.textContent = aircraftText(a);
    marker.setLatLng(toLatLng([a.x_m, a.y_m]));
    if (!view.layers.aircraft.hasLayer(marker)) view.layers.aircraft.addLayer(marker);
    paintMarker(marker);
  }
  for (const [id, marker] of view.markers) { // no position (any more): not drawn
    if (!seen.has(id)) { view.layers.aircraft.removeLayer(marker); view.markers.delete(id); }
  }
}

function fmt(v, digits = 0) { return v === null || v === undefined ? "–" : Number(v).toFixed(digits); }

function drawTable(aircraft) {
  const body = document.querySelector("#aircraft-table tbody");
  body.replaceChildren();
  for (const a of aircraft) {
    const row = document.createElement("tr");
    row.dataset.id = a.id;
    const link = a.link || {};
    const armed = a.armed === null || a.armed === undefined ? "–" : a.armed ? "yes" : "no";
    const cells = [a.id, a.mode || "–", a.control || "–", armed, fmt(a.x_m), fmt(a.y_m),
      fmt(a.alt_m), fmt(a.airspeed_mps, 1), fmt(a.heading_deg),
      link.healthy ? "ok" : (link.connected ? "stale" : "down")];
    for (const c of cells) {
      const td = document.createElement("td");
      td.textContent = c;
      row.appendChild(td);
    }
    row.lastChild.className = link.healthy ? "good" : "bad";
    row.children[2].className = "control" + (a.control && a.control !== "swarm" ? " bad" : "");
    const action = document.createElement("td");
    if (a.control === "console" || a.control === "failsafe") {  // hand it back to the swarm
      const button = document.createElement("button");
      button.className = "release";
      button.textContent = "release";
      button.addEventListener("click", guarded(() => releaseAircraft(a.id)));
      action.appendChild(button);
    }
    row.appendChild(action);
    body.appendChild(row);
  }
}

function commandDetail(c) {
  if (c.status === "queued") return c.queued_behind === null ? "next in queue" : `queued behind #${c.queued_behind}`;
  return ENDED_WITH_REASON.has(c.status) ? c.reason : "";
}

function commandRow(c) {
  const row = document.createElement("tr");
  row.dataset.id = c.id;
  row.dataset.status = c.status;
  row.className = `command ${c.status}` + (c.scenario_id ? " from-scenario" : "");
  if (c.scenario_id) row.title = `scenario ${c.scenario_id}`;
  const cell = (text, className) => {
    const td = document.createElement("td");
    if (className) td.className = className;
    td.textContent = text;
    row.appendChild(td);
    return td;
  };
  cell(c.id);
  cell(c.kind, "kind");
  const state = cell("", "state");
  const badge = document.createElement("span");
  badge.className = `badge ${c.status}`;
  badge.textContent = c.status;
  state.appendChild(badge);
  const detail = cell("", "detail");
  const text = document.createElement("div");
  text.textContent = commandDetail(c);
  text.title = text.textContent;
  detail.appendChild(text);
  cell(c.reporting_aircraft === null ? "–" : fmt(c.comm_rounds), "rounds"); // 0 until someone reports
  const arrives = cell("–", "arrives");
  if (finite(c.planned_arrival_s)) arrives.dataset.arrival = c.planned_arrival_s; // counted down each frame
  const members = c.members || [];
  const reporting = cell(`${fmt(c.reporting_aircraft)}/${members.length || "–"}`, "reporting");
  reporting.title = members.length ? `members ${members.join(", ")}` : "not sent yet";
  const action = cell("", "action");
  if (c.status === "queued") {
    const button = document.createElement("button");
    button.className = "cancel";
    button.type = "button";
    button.textContent = "Cancel";
    button.addEventListener("click", guarded(() => cancelCommand(c.id)));
    action.appendChild(button);
  }
  return row;
}

// A planned arrival against the swarm clock of the latest frame: "in 42 s", "12 s ago".
function arrivalText(arrival_s) {
  const now = latest && latest.swarm_s;
  if (!finite(now)) return `t ${fmt(arrival_s)} s`;
  const dt = arrival_s - now;
  return dt >= 0 ? `in ${fmt(dt)} s` : `${fmt(-dt)} s ago`;
}

function drawCommands(commands) {
  // Rows are kept while their command is unchanged (and not moved), so a Cancel click is never lost.
  const body = document.querySelector("#commands-table tbody");
  const seen = new Set();
  let next = body.firstElementChild;
  for (const c of commands) {
    seen.add(c.id);
    const key = JSON.stringify(c);
    let entry = commandRows.get(c.id);
    if (!entry || entry.key !== key) {
      if (entry) {
        if (entry.row === next) next = next.nextElementSibling;
        entry.row.remove();
      }
      entry = { row: commandRow(c), key };
      commandRows.set(c.id, entry);
    }
    if (entry.row === next) next = next.nextElementSibling;
    else body.insertBefore(entry.row, next);
  }
  for (const [id, entry] of commandRows) {
    if (!seen.has(id)) { entry.row.remove(); commandRows.delete(id); }
  }
  for (const td of body.querySelectorAll("td.arrives[data-arrival]")) td.textContent = arrivalText(Number(td.dataset.arrival));
  const queued = commands.filter((c) => c.status === "queued").length;
  document.getElementById("commands-count").textContent = commands.length ? `(${queued} queued)` : "";
  document.getElementById("commands-empty").hidden = commands.length > 0;
}

function render(frame) {
  latest = frame;
  const origin = frame.origin;
  if (TILE_URL && origin && finite(origin.lat) && finite(origin.lon)) { // a basemap needs the origin
    if (!view.geo) buildMap(origin);
    view.geo = origin; // a started scenario may move it
  }
  const aircraft = frame.aircraft || [];
  for (const a of aircraft) {
    if (!hasFix(a)) continue;
    const trail = trails.get(a.id) || [];
    const last = trail[trail.length - 1];
    const moved = !last || last[0] !== a.x_m || last[1] !== a.y_m;
    if (moved && (!last || frame.unix_s - last[2] >= TRAIL_EVERY_S)) trail.push([a.x_m, a.y_m, frame.unix_s]);
    if (trail.length > TRAIL_POINTS) trail.shift();
    trails.set(a.id, trail);
  }
  const overlayKey = JSON.stringify([frame.overlay, origin]);
  if (overlayKey !== view.overlayKey) { // redrawn only when it changes
    view.overlayKey = overlayKey;
    drawOverlay(frame.overlay);
    drawOrigin(origin);
  }
  drawAircraft(aircraft);
  if (!view.fitted && aircraft.some(hasFix)) { // once: from then on the view is the user's
    view.fitted = true;
    fitSwarm(frame);
  }
  drawTable(aircraft);
  drawCommands(frame.commands || []);
  if (!frame.replay) refreshPlan(frame.commands || []).catch((error) => console.warn("plan fetch failed", error));
  window.gcsPlots && gcsPlots.update(frame);
}

function connect() {
  const status = document.getElementById("link-status");
  const token = encodeURIComponent(document.getElementById("token").value);
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/api/telemetry?token=${token}`);
  ws.onopen = () => { status.textContent = "telemetry: live"; status.className = "good"; };
  // frames come as telemetry arrives (up to the ground station's rate): draw the newest once
  // per screen refresh, and none while the tab is hidden
  let pending = null;
  ws.onmessage = (event) => {
    if (pending === null) requestAnimationFrame(() => { const data = pending; pending = null; render(JSON.parse(data)); });
    pending = event.data;
  };
  ws.onclose = () => {
    status.textContent = "telemetry: reconnecting"; status.className = "bad";
    setTimeout(connect, 1000);
  };
}

function pair(text) {
  const parts = text.split(",").map((s) => Number(s.trim()));
  if (parts.length !== 2 || parts.some(Number.isNaN)) throw new Error(`expected "a,b", got "${text}"`);
  return parts;
}

function authorization() {
  return { Authorization: `Bearer ${document.getElementById("token").value}` };
}

function showRefusal(what, response, reply) {
  const status = document.getElementById("command-status");
  status.className = "bad";
  const detail = Array.isArray(reply.detail)
    ? reply.detail.map((d) => `${d.loc.join(".")}: ${d.msg}`).join("; ") : reply.detail;
  status.textContent = `${what} refused (${response.status}): ${detail}`;
}

async function postCommand(kind, body) {
  const status = document.getElementById("command-status");
  const response = await fetch(`/api/commands/${kind}`, {
    method: "POST",
    headers: { "Content-Type": "application/json", ...authorization() },
    body: JSON.stringify(body),
  });
  const reply = await response.json();
  if (response.status === 202) {
    status.className = "good";
    status.dataset.commandId = reply.id;
    const behind = reply.queued_behind === null ? "" : ` behind #${reply.queued_behind}`;
    status.textContent = `${kind} command ${reply.id}: ${reply.status}${behind}`;
  } else {
    showRefusal(kind, response, reply);
  }
}

async function releaseAircraft(id) {
  const status = document.getElementById("command-status");
  const response = await fetch(`/api/aircraft/${id}/release`, { method: "POST", headers: authorization() });
  const reply = await response.json();
  if (response.status === 200) {
    status.className = "good";
    status.textContent = `aircraft ${id} released to the swarm`;
  } else {
    showRefusal(`release of aircraft ${id}`, response, reply);
  }
}

async function cancelCommand(id) {
  const status = document.getElementById("command-status");
  const response = await fetch(`/api/commands/${id}`, { method: "DELETE", headers: authorization() });
  const reply = await response.json();
  if (response.status === 200) {
    status.className = "good";
    status.dataset.commandId = reply.id;
    status.textContent = `${reply.kind} command ${reply.id}: ${reply.status}`;
  } else {
    showRefusal(`cancel of command ${id}`, response, reply);
  }
}

function guarded(fn) {
  const fail = (err) => {
    const status = document.getElementById("command-status");
    status.className = "bad"; status.textContent = err.message;
  };
  return (event) => {
    event.preventDefault();
    try { Promise.resolve(fn()).catch(fail); } catch (err) { fail(err); }
  };
}

document.getElementById("token").value = tokenFromFragment();
document.getElementById("formation-form").addEventListener("submit", guarded(() => postCommand("switch", {
  formation: {
    shape: document.getElementById("shape").value,
    spacing_m: Number(document.getElementById("spacing").value),
    half_angle_deg: Number(document.getElementById("half-angle").value),
  },
  preempt: document.getElementById("formation-preempt").checked,
})));
document.getElementById("avoid-form").addEventListener("submit", guarded(() => {
  const [length_m, width_m] = pair(document.getElementById("area-size").value);
  const obstacles = document.getElementById("obstacles").value.split("\n").filter((l) => l.trim()).map((line) => {
    const parts = line.split(",").map((s) => Number(s.trim()));
    if (parts.length !== 3 || parts.some(Number.isNaN)) throw new Error(`obstacle "${line}": expected x,y,radius`);
    return { center: [parts[0], parts[1]], radius_m: parts[2] };
  });
  return postCommand("avoid", {
    area: { center: pair(document.getElementById("area-center").value), length_m, width_m },
    obstacles,
    reform: { shape: document.getElementById("reform-shape").value, spacing_m: Number(document.getElementById("spacing").value) },
    preempt: document.getElementById("avoid-preempt").checked,
  });
}));
document.getElementById("send-rtl").addEventListener("click", guarded(() => postCommand("rtl", {})));
document.getElementById("send-hold").addEventListener("click", guarded(() => postCommand("hold", {})));
buildMap(null); // the local plane until a frame brings the origin a basemap needs
// for the console and the page test
window.gcsMap = {
  get map() { return view.map; },
  get layers() { return view.layers; },
  drawPlans,
  planDrawn,
  fit: () => fitSwarm(latest),
  fitTo, // local points [[x, y], ...]: a replay fits the whole flight
  replay: REPLAY,
  render,
  // a replay's trails: id -> [[x, y, unix_s], ...] up to the instant shown, replacing what was drawn
  resetTrails(entries) { trails.clear(); for (const [id, points] of entries || []) trails.set(id, points); },
};
if (!REPLAY) connect();
