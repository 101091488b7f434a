// Replay of a recorded flight on the live map page: a flight the ground station recorded (a
// scenario start), or the `swarm run` folder a replay server (`python -m gcs --replay DIR`,
// `swarm replay DIR`) serves. The timeline (GET /api/replay/flights/{flight}, with the token) has
// every aircraft sampled every dt_s; at the instant the scrubber shows, this builds a frame shaped
// like the live WebSocket's (aircraft rows, origin, overlay, command rows, swarm_s, figures) and
// hands it to map.js's render(), with the trails of the last minute rebuilt from the timeline.
// Between two samples positions are interpolated; modes, armed, control and the commands' states
// are those of the sample at or before the instant. Play advances the instant at 1x to 30x, drawn
// at most 20 times a second (the live frame rate). The plots (plots.js) are rebuilt on a scrub
// from the samples they keep (the last 10 minutes), and fed each frame while playing.
// Replay mode: #replay=<flight>&token=..., or a replay server's data-replay. On the live page a
// "Replay" list in the side panel opens any recorded flight. window.gcsReplay: console and tests.
"use strict";

(() => {
  const SPEEDS = [1, 2, 5, 10, 30];
  const FRAME_MS = 50; // at most 20 frames a second, as the live ground station sends them
  const TRAIL_S = 60; // the trails of the last minute, as the live map keeps them
  const PLOT_WINDOW_S = 600; // what the plots keep (the last 10 minutes): rebuilt on a scrub ...
  const PLOT_FRAMES = 300; // ... from at most this many samples
  const LINK_TIMEOUT_S = 3; // an older newest message: the link is stale (the live default)
  const RECENT_COMMANDS = 20;
  const finite = (v) => typeof v === "number" && Number.isFinite(v);
  const fragment = () => new URLSearchParams(location.hash.slice(1));
  const serverFlight = document.body.dataset.replay || ""; // a server that only replays
  const wanted = serverFlight || fragment().get("replay") || "";
  const state = { timeline: null, t: 0, playing: false, speed: 1, last: null, drawn: -Infinity, pending: false };

  const token = () => document.getElementById("token").value;
  const authorization = () => ({ Authorization: `Bearer ${token()}` });
  const element = (tag, props = {}, children = []) => {
    const node = Object.assign(document.createElement(tag), props);
    node.append(...children);
    return node;
  };

  function setStatus(text, good) {
    const status = document.getElementById("link-status");
    status.textContent = text;
    status.className = good ? "good" : "bad";
  }

  function wallTime(unix_s) {
    return `${new Date(unix_s * 1000).toISOString().replace("T", " ").slice(0, 19)} UTC`;
  }

  function duration(seconds) {
    const s = Math.round(seconds), h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60);
    return h ? `${h} h ${m} min` : m ? `${m} min ${s % 60} s` : `${s} s`;
  }

  // ---------------------------------------------------------------- the timeline at an instant
  // The value of [[sample, value], ...] changes at sample k (null before the first).
  function changeAt(changes, k) {
    let lo = 0, hi = changes.length;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (changes[mid][0] <= k) lo = mid + 1; else hi = mid; }
    return lo ? changes[lo - 1][1] : null;
  }

  function lerp(a, b, f) { return finite(a) && finite(b) ? a + (b - a) * f : a; }

  function angleLerp(a, b, f) {
    if (!finite(a) || !finite(b)) return a;
    const d = ((b - a + 540) % 360) - 180;
    return (a + d * f + 360) % 360;
  }

  function sampleOf(t) { // (k, fraction towards k + 1) of scenario time t
    const tl = state.timeline, x = Math.max(0, t) / tl.dt_s;
    const k = Math.min(Math.floor(x), tl.count - 1);
    return [k, k >= tl.count - 1 ? 0 : x - k];
  }

  function aircraftAt(a, k, f) {
    const k1 = Math.min(k + 1, state.timeline.count - 1);
    const age = a.last_seen_s[k];
    const healthy = finite(age) && age <= LINK_TIMEOUT_S;
    const moving = healthy && f > 0 && finite(a.last_seen_s[k1]) && a.last_seen_s[k1] <= LINK_TIMEOUT_S;
    // no message until the next sample: its age grows in between (else it is about the sample's)
    const silent = finite(age) && finite(a.last_seen_s[k1]) && a.last_seen_s[k1] >= age + state.timeline.dt_s - 0.05;
    const at = (column) => (moving ? lerp(column[k], column[k1], f) : column[k]);
    const unix = state.timeline.start_unix_s + (k + f) * state.timeline.dt_s;
    return {
      id: a.id, member: a.member, lat: null, lon: null, alt_msl_m: null,
      x_m: at(a.x_m), y_m: at(a.y_m), alt_m: at(a.alt_m),
      heading_deg: moving ? angleLerp(a.heading_deg[k], a.heading_deg[k1], f) : a.heading_deg[k],
      airspeed_mps: at(a.airspeed_mps), groundspeed_mps: at(a.groundspeed_mps),
      climb_mps: null, throttle_pct: null, roll_deg: null, pitch_deg: null,
      mode: changeAt(a.mode, k), mode_number: null, armed: changeAt(a.armed, k), control: changeAt(a.control, k),
      battery_remaining_pct: null,
      last_seen_s: finite(age) ? age + (silent ? f * state.timeline.dt_s : 0) : null,
      last_seen_unix_s: finite(age) ? unix - age : null,
      link: { connected: finite(age), healthy },
    };
  }

  function commandRowAt(c, t) {
    let row = null;
    for (const r of c.rows) { if (r.t_s <= t) row = r; else break; }
    if (!row) return null;
    return {
      id: c.id, kind: c.kind, status: row.status, reason: row.reason, queued_behind: row.queued_behind,
      comm_rounds: row.comm_rounds, planned_arrival_s: row.planned_arrival_s, members: row.members,
      reporting_aircraft: row.reporting_aircraft, scenario_id: c.scenario_id,
    };
  }

  function commandsAt(t) { // the live frame's rows: the 20 newest that existed then, newest first
    const existing = state.timeline.commands.filter((c) => c.rows.length && c.rows[0].t_s <= t);
    existing.sort((a, b) => b.rows[0].t_s - a.rows[0].t_s || b.id - a.id);
    return existing.slice(0, RECENT_COMMANDS).map((c) => commandRowAt(c, t));
  }

  function overlayAt(t) {
    let shown = null;
    for (const o of state.timeline.overlays) if (o.t_s <= t) shown = o.overlay;
    return shown;
  }

  function figuresAt(k) {
    const tl = state.timeline, f = tl.figures;
    return {
      formation_error_max_m: f.formation_error_max_m[k], formation_error_rms_m: f.formation_error_rms_m[k],
      closest_pair: f.closest_pair[k], horizontal_m: f.horizontal_m[k], vertical_m: f.vertical_m[k],
      ratio: f.ratio[k], safe_distance_m: tl.safe_distance_m, vertical_separation_m: tl.vertical_separation_m,
      command_id: f.command_id[k],
    };
  }

  // A frame as the live WebSocket sends it (plus `replay: true`), at scenario time t.
  function frameAt(t) {
    const tl = state.timeline, [k, f] = sampleOf(t), instant = Math.min(Math.max(t, 0), tl.duration_s);
    return {
      type: "telemetry", replay: true, seq: k, unix_s: tl.start_unix_s + instant,
      swarm_s: tl.swarm_clock ? instant : null, origin: tl.origin,
      aircraft: tl.aircraft.map((a) => aircraftAt(a, k, f)),
      overlay: overlayAt(instant), commands: commandsAt(instant), figures: figuresAt(k),
    };
  }

  function trailsAt(frame) { // the last TRAIL_S of every aircraft up to the frame, in map.js's form
    const tl = state.timeline, k = frame.seq, first = Math.max(0, k - Math.round(TRAIL_S / tl.dt_s));
    const out = [];
    tl.aircraft.forEach((a, n) => {
      const points = [];
      for (let j = first; j <= k; j++) {
        if (finite(a.x_m[j]) && finite(a.y_m[j])) points.push([a.x_m[j], a.y_m[j], tl.start_unix_s + j * tl.dt_s]);
      }
      const now = frame.aircraft[n];
      if (finite(now.x_m) && finite(now.y_m)) points.push([now.x_m, now.y_m, frame.unix_s]);
      out.push([a.id, points]);
    });
    return out;
  }

  function rebuildPlots(t) { // the samples the plots keep, up to the instant (render adds the instant)
    if (!window.gcsPlots) return;
    const tl = state.timeline, [k] = sampleOf(t);
    const first = Math.max(0, k - Math.round(PLOT_WINDOW_S / tl.dt_s));
    const step = Math.max(1, Math.ceil((k - first) / PLOT_FRAMES));
    gcsPlots.reset();
    for (let j = first; j < k; j += step) gcsPlots.update(frameAt(j * tl.dt_s));
  }

  // ---------------------------------------------------------------- drawing and controls
  function show(t, scrubbed) {
    const tl = state.timeline;
    state.t = Math.min(Math.max(t, 0), tl.duration_s);
    const frame = frameAt(state.t);
    if (scrubbed) rebuildPlots(state.t);
    gcsMap.resetTrails(trailsAt(frame));
    gcsMap.render(frame);
    state.drawn = performance.now();
    const scrubber = document.getElementById("replay-scrubber");
    if (document.activeElement !== scrubber || !scrubbed) scrubber.value = String(state.t);
    document.getElementById("replay-time").textContent = `t ${state.t.toFixed(1)} s · ${wallTime(frame.unix_s)}`;
    document.getElementById("replay-play").textContent = state.playing ? "❚❚ pause" : "▶ play";
  }

  function tick(now) {
    state.pending = false;
    if (!state.playing) return;
    const elapsed = state.last === null ? 0 : (now - state.last) / 1000;
    state.last = now;
    const t = state.t + elapsed * state.speed;
    if (t >= state.timeline.duration_s) state.playing = false;
    if (!state.playing || now - state.drawn >= FRAME_MS) show(t, false);
    else state.t = t;
    schedule();
  }

  function schedule() {
    if (state.playing && !state.pending) { state.pending = true; requestAnimationFrame(tick); }
  }

  function play() {
    if (!state.timeline) return;
    if (state.t >= state.timeline.duration_s) show(0, true);
    state.playing = true;
    state.last = null;
    show(state.t, false);
    schedule();
  }

  function pause() { state.playing = false; if (state.timeline) show(state.t, false); }

  function setSpeed(speed) {
    state.speed = Number(speed);
    document.getElementById("replay-speed").value = String(state.speed);
  }

  function buildBar() {
    const speed = element("select", { id: "replay-speed", title: "replay speed" },
      SPEEDS.map((s) => element("option", { value: String(s), textContent: `${s}x` })));
    speed.addEventListener("change", () => setSpeed(speed.value));
    const scrubber = element("input", { id: "replay-scrubber", type: "range", min: "0", max: "0", step: "0.1", value: "0" });
    scrubber.setAttribute("aria-label", "replay instant, scenario seconds");
    scrubber.addEventListener("input", () => { if (state.timeline) show(Number(scrubber.value), true); });
    const button = element("button", { id: "replay-play", type: "button", textContent: "▶ play" });
    button.addEventListener("click", () => (state.playing ? pause() : play()));
    const parts = [button, scrubber, element("span", { id: "replay-time", textContent: "loading the flight" }),
      element("label", { textContent: "speed " }, [speed])];
    if (!serverFlight) {
      const live = element("a", { id: "replay-live", href: "#", textContent: "back to live", title: "the live map" });
      live.addEventListener("click", (event) => {
        event.preventDefault();
        location.hash = `token=${encodeURIComponent(token())}`;
        location.reload();
      });
      parts.push(live);
    }
    document.getElementById("map").after(element("div", { id: "replay-bar" }, parts));
  }

  function hideLiveControls() { // nothing to command in the past (and no plan was recorded)
    document.body.classList.add("replay");
    for (const id of ["formation-form", "avoid-form", "send-rtl", "command-status"]) {
      const node = id === "send-rtl" ? document.getElementById(id).parentElement : document.getElementById(id);
      node.hidden = true;
      const heading = node.previousElementSibling;
      if (heading && heading.tagName === "H2") heading.hidden = true;
    }
  }

  async function load() {
    setStatus(`replay: loading ${wanted}`, false);
    const response = await fetch(`/api/replay/flights/${encodeURIComponent(wanted)}`, { headers: authorization() });
    if (!response.ok) {
      setStatus(response.status === 401 ? "replay: the token is needed" : `replay: ${wanted} (${response.status})`, false);
      return;
    }
    const tl = await response.json();
    state.timeline = tl;
    const scrubber = document.getElementById("replay-scrubber");
    scrubber.max = String(tl.duration_s);
    scrubber.step = String(Math.min(0.1, tl.dt_s));
    setStatus(`replay: ${tl.name}`, true);
    show(firstFix(tl) * tl.dt_s, true); // where the first position is known (the map fits it once) ...
    gcsMap.fitTo(extent(tl)); // ... then the whole flight in view, not only where it began
  }

  function firstFix(tl) { // the first sample at which some aircraft has a position
    let first = tl.count - 1;
    for (const a of tl.aircraft) {
      const k = a.x_m.findIndex((x, j) => finite(x) && finite(a.y_m[j]));
      if (k >= 0) first = Math.min(first, k);
    }
    return first;
  }

  function extent(tl) { // the corners of every position the flight has
    let west = Infinity, south = Infinity, east = -Infinity, north = -Infinity;
    for (const a of tl.aircraft) {
      a.x_m.forEach((x, k) => {
        const y = a.y_m[k];
        if (!finite(x) || !finite(y)) return;
        west = Math.min(west, x); east = Math.max(east, x); south = Math.min(south, y); north = Math.max(north, y);
      });
    }
    return finite(west) ? [[west, south], [east, north]] : [];
  }

  // ---------------------------------------------------------------- the list of flights
  async function listFlights() {
    const list = document.getElementById("replay-flights");
    if (!token()) { list.replaceChildren(element("li", { textContent: "the token is needed" })); return; }
    const response = await fetch("/api/replay/flights", { headers: authorization() });
    if (!response.ok) {
      list.replaceChildren(element("li", { textContent: `not available (${response.status})` }));
      return;
    }
    const flights = await response.json();
    const items = flights.slice().reverse().map((f) => {
      const link = element("a", { href: "#", textContent: f.name, className: f.flight === wanted ? "shown" : "" });
      link.dataset.flight = f.flight;
      link.addEventListener("click", (event) => {
        event.preventDefault();
        location.hash = `replay=${encodeURIComponent(f.flight)}&token=${encodeURIComponent(token())}`;
        location.reload();
      });
      const detail = ` · ${wallTime(f.start_unix_s)} · ${duration(f.duration_s)} · ${f.aircraft.length} aircraft`;
      return element("li", {}, [link, detail]);
    });
    list.replaceChildren(...(items.length ? items : [element("li", { textContent: "no recorded flight yet" })]));
  }

  function buildList() {
    const refresh = element("button", { id: "replay-refresh", type: "button", textContent: "refresh" });
    refresh.addEventListener("click", () => listFlights().catch((e) => console.warn("flight list failed", e)));
    const heading = element("h2", { textContent: "Replay " }, [refresh]);
    document.querySelector("aside").append(heading, element("ul", { id: "replay-flights" }));
    document.getElementById("token").addEventListener("change", () => {
      listFlights().catch((e) => console.warn("flight list failed", e));
      if (wanted && !state.timeline) load().catch((e) => setStatus(`replay: ${e.message}`, false));
    });
    listFlights().catch((e) => console.warn("flight list failed", e));
  }

  buildList();
  if (wanted) {
    hideLiveControls();
    buildBar();
    load().catch((error) => setStatus(`replay: ${error.message}`, false));
    window.addEventListener("hashchange", () => {
      if ((fragment().get("replay") || "") !== wanted && !serverFlight) location.reload();
    });
  }

  window.gcsReplay = {
    get timeline() { return state.timeline; },
    get t() { return state.t; },
    get playing() { return state.playing; },
    get speed() { return state.speed; },
    seek: (t) => show(t, true),
    play,
    pause,
    setSpeed,
    frameAt,
  };
})();
