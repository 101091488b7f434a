// Live map of the swarm: telemetry frames from WS /api/telemetry drawn as SVG (x east, y north, m).
// No external assets. The token for commands comes from the input or the URL fragment #token=...
// The frame's `commands` (newest first) fill the Commands panel; a queued one can be cancelled.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const TRAIL_POINTS = 300;
const TRAIL_EVERY_S = 0.2; // one trail point per aircraft at most this often: 60 s of trail at any frame rate
const trails = new Map(); // aircraft id -> [[x, y], ...]
const commandRows = new Map(); // command id -> { row, key }: a row is rebuilt only when it changes
const ENDED_WITH_REASON = new Set(["failed", "superseded", "cancelled"]);
let latest = null;

function el(name, attrs, parent) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

function tokenFromFragment() {
  const match = /(?:^|&)token=([^&]+)/.exec(location.hash.slice(1));
  return match ? decodeURIComponent(match[1]) : "";
}

function viewBox(points) {
  if (points.length === 0) return [-1000, -1000, 2000, 2000];
  const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
  const pad = 300;
  const minX = Math.min(...xs) - pad, maxX = Math.max(...xs) + pad;
  const minY = Math.min(...ys) - pad, maxY = Math.max(...ys) + pad;
  const size = Math.max(maxX - minX, maxY - minY);
  const cx = (minX + maxX) / 2, cy = (minY + maxY) / 2;
  return [cx - size / 2, -(cy + size / 2), size, size]; // SVG y grows down: draw at -y
}

function overlayPoints(overlay) {
  const points = [];
  if (!overlay) return points;
  if (overlay.area) {
    const [cx, cy] = overlay.area.center, l = overlay.area.length_m, w = overlay.area.width_m;
    points.push([cx - l / 2, cy - w / 2], [cx + l / 2, cy + w / 2]);
  }
  for (const o of overlay.obstacles || []) {
    const [cx, cy] = o.center, r = o.radius_m;
    points.push([cx - r, cy - r], [cx + r, cy + r]);
  }
  return points;
}

function drawOverlay(overlay, box) {
  const group = document.getElementById("overlay");
  group.replaceChildren();
  if (!overlay) return;
  const sw = box[2] / 400;
  if (overlay.area) {
    const [cx, cy] = overlay.area.center, l = overlay.area.length_m, w = overlay.area.width_m;
    el("rect", {
      class: "area", x: cx - l / 2, y: -(cy + w / 2), width: l, height: w,
      "stroke-width": sw, "stroke-dasharray": `${sw * 6} ${sw * 4}`,
    }, group);
  }
  for (const o of overlay.obstacles || []) {
    el("circle", { class: "obstacle", cx: o.center[0], cy: -o.center[1], r: o.radius_m, "stroke-width": sw }, group);
  }
  const fence = overlay.geofence;
  if (fence && fence.polygon) {
    el("polygon", {
      class: "geofence", points: fence.polygon.map((p) => `${p[0]},${-p[1]}`).join(" "), "stroke-width": sw * 2,
    }, group);
  } else if (fence && fence.circle) {
    const [cx, cy] = fence.circle.center;
    el("circle", { class: "geofence", cx, cy: -cy, r: fence.circle.radius_m, "stroke-width": sw * 2 }, group);
  }
}

function drawGrid(box) {
  const group = document.getElementById("grid");
  group.replaceChildren();
  group.setAttribute("class", "grid");
  const step = Math.pow(10, Math.floor(Math.log10(box[2] / 2)));
  const sw = box[2] / 800;
  for (let x = Math.ceil(box[0] / step) * step; x < box[0] + box[2]; x += step)
    el("line", { x1: x, x2: x, y1: box[1], y2: box[1] + box[3], "stroke-width": sw }, group);
  for (let y = Math.ceil(box[1] / step) * step; y < box[1] + box[3]; y += step)
    el("line", { y1: y, y2: y, x1: box[0], x2: box[0] + box[2], "stroke-width": sw }, group);
  document.getElementById("scale").textContent = `grid ${step} m · x east, y north`;
}

function drawAircraft(aircraft, box) {
  const group = document.getElementById("aircraft");
  const trailGroup = document.getElementById("trails");
  group.replaceChildren();
  trailGroup.replaceChildren();
  const size = box[2] / 60;
  for (const a of aircraft) {
    if (a.x_m === null || a.y_m === null) continue;
    const trail = trails.get(a.id) || [];
    el("polyline", {
      class: "trail", "stroke-width": size / 6,
      points: trail.map((p) => `${p[0]},${-p[1]}`).join(" "),
    }, trailGroup);
    const g = el("g", {
      class: "aircraft" + (a.link.healthy ? "" : " stale") + (a.control ? ` control-${a.control}` : ""),
      "data-id": a.id, "data-control": a.control || "", "data-x": a.x_m.toFixed(1), "data-y": a.y_m.toFixed(1),
      transform: `translate(${a.x_m},${-a.y_m})`,
    }, group);
    el("polygon", {
      points: `0,${-size} ${size * 0.6},${size * 0.7} 0,${size * 0.35} ${-size * 0.6},${size * 0.7}`,
      transform: `rotate(${a.heading_deg || 0})`, "stroke-width": size / 10,
    }, g);
    el("text", { x: size * 0.9, y: -size * 0.6, "font-size": size * 1.1 }, g).textContent = String(a.id);
  }
}

function fmt(v, digits = 0) { return v === null || v === undefined ? "–" : Number(v).toFixed(digits); }

function drawTable(aircraft) {
  const body = document.querySelector("#aircraft-table tbody");
  body.replaceChildren();
  for (const a of aircraft) {
    const row = document.createElement("tr");
    row.dataset.id = a.id;
    const cells = [a.id, a.mode || "–", a.control || "–", a.armed ? "yes" : "no", fmt(a.x_m), fmt(a.y_m),
      fmt(a.alt_m), fmt(a.airspeed_mps, 1), fmt(a.heading_deg),
      a.link.healthy ? "ok" : (a.link.connected ? "stale" : "down")];
    for (const c of cells) {
      const td = document.createElement("td");
      td.textContent = c;
      row.appendChild(td);
    }
    row.lastChild.className = a.link.healthy ? "good" : "bad";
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
  cell(fmt(c.reporting_aircraft), "reporting");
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
  const queued = commands.filter((c) => c.status === "queued").length;
  document.getElementById("commands-count").textContent = commands.length ? `(${queued} queued)` : "";
  document.getElementById("commands-empty").hidden = commands.length > 0;
}

function render(frame) {
  latest = frame;
  for (const a of frame.aircraft) {
    if (a.x_m === null || a.y_m === null) continue;
    const trail = trails.get(a.id) || [];
    const last = trail[trail.length - 1];
    const moved = !last || last[0] !== a.x_m || last[1] !== a.y_m;
    if (moved && (!last || frame.unix_s - last[2] >= TRAIL_EVERY_S)) trail.push([a.x_m, a.y_m, frame.unix_s]);
    if (trail.length > TRAIL_POINTS) trail.shift();
    trails.set(a.id, trail);
  }
  const points = [];
  for (const t of trails.values()) points.push(...t);
  const box = viewBox(points.concat(overlayPoints(frame.overlay)));
  document.getElementById("map").setAttribute("viewBox", box.join(" "));
  drawGrid(box);
  drawOverlay(frame.overlay, box);
  drawAircraft(frame.aircraft, box);
  drawTable(frame.aircraft);
  drawCommands(frame.commands || []);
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
connect();
