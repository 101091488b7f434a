// Live plots under the map: formation error and the closest pair's separation for the command
// being flown (the frame's `figures`, measured by the ground station each tick), altitude and link
// health (age of the newest message) per aircraft (the frame's `aircraft` rows). One sample per
// frame at most every MIN_GAP_S, the last WINDOW_S kept, redrawn at most every REDRAW_MS.
// Our own small canvas line chart: no dependency to serve (a plotting library's bundle is
// megabytes) and nothing fetched, so it works offline like the rest of the page.
// window.gcsPlots = { update(frame), reset(), series() }: map.js feeds every frame it renders;
// a replay calls reset() and then update() with the frames it synthesizes.
"use strict";

(() => {
  const WINDOW_S = 600; // samples kept: the last 10 minutes
  const MIN_GAP_S = 0.25; // a frame closer than this to the last sample adds none
  const REDRAW_MS = 300; // charts redrawn at most this often
  const MARGIN = { left: 50, right: 10, top: 8, bottom: 20 };
  // one colour per aircraft id, the same in every chart (Tableau 10 and two more)
  const PALETTE = ["#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948",
    "#b07aa1", "#ff9da7", "#9c755f", "#79706e", "#1f3f9f", "#7f2f00"];
  const H_COLOUR = "#1f5fbf", V_COLOUR = "#d97706";

  const finite = (v) => typeof v === "number" && Number.isFinite(v);
  const value = (v) => (finite(v) ? v : null); // anything else leaves a gap
  const colourOf = (id) => PALETTE[(((Number(id) - 1) % PALETTE.length) + PALETTE.length) % PALETTE.length];

  const samples = []; // { t, formation_error_max_m, ..., altitude_m: {id: v}, link_age_s: {id: v} }
  let drawTimer = null;
  let lastDrawMs = -Infinity;

  // ---------------------------------------------------------------- data
  function frameTime(frame) {
    if (finite(frame.swarm_s)) return frame.swarm_s;
    return finite(frame.unix_s) ? frame.unix_s : null;
  }

  function sampleOf(frame, t) {
    const f = frame.figures || {};
    const pair = Array.isArray(f.closest_pair) ? f.closest_pair.slice(0, 2) : null;
    const sample = {
      t,
      formation_error_max_m: value(f.formation_error_max_m),
      formation_error_rms_m: value(f.formation_error_rms_m),
      horizontal_m: value(f.horizontal_m),
      vertical_m: value(f.vertical_m),
      safe_distance_m: value(f.safe_distance_m),
      vertical_separation_m: value(f.vertical_separation_m),
      ratio: value(f.ratio),
      closest_pair: pair,
      command_id: finite(f.command_id) ? f.command_id : null,
      altitude_m: {},
      link_age_s: {},
    };
    for (const a of frame.aircraft || []) {
      if (!a || !finite(a.id)) continue;
      sample.altitude_m[a.id] = value(a.alt_m);
      sample.link_age_s[a.id] = value(a.last_seen_s);
    }
    return sample;
  }

  function update(frame) {
    if (!frame) return;
    const t = frameTime(frame);
    if (t === null) return;
    const last = samples[samples.length - 1];
    if (last && t < last.t) samples.length = 0; // the clock went back (a restarted ground station)
    else if (last && t - last.t < MIN_GAP_S) return;
    samples.push(sampleOf(frame, t));
    while (samples[0].t < t - WINDOW_S) samples.shift();
    schedule();
  }

  function reset() {
    samples.length = 0;
    schedule();
  }

  function aircraftIds() {
    const ids = new Set();
    for (const s of samples) for (const id of Object.keys(s.altitude_m)) ids.add(Number(id));
    return [...ids].sort((a, b) => a - b);
  }

  function perAircraft(key, ids) {
    const out = {};
    for (const id of ids) out[id] = samples.map((s) => (id in s[key] ? s[key][id] : null));
    return out;
  }

  // What is plotted, sample for sample (t: the frames' swarm_s, else unix_s).
  function series() {
    const column = (key) => samples.map((s) => s[key]);
    const ids = aircraftIds();
    return {
      t: column("t"),
      formation_error_max_m: column("formation_error_max_m"),
      formation_error_rms_m: column("formation_error_rms_m"),
      horizontal_m: column("horizontal_m"),
      vertical_m: column("vertical_m"),
      safe_distance_m: column("safe_distance_m"),
      vertical_separation_m: column("vertical_separation_m"),
      ratio: column("ratio"),
      closest_pair: samples.map((s) => (s.closest_pair ? s.closest_pair.slice() : null)),
      command_id: column("command_id"),
      altitude_m: perAircraft("altitude_m", ids),
      link_age_s: perAircraft("link_age_s", ids),
    };
  }

  // ---------------------------------------------------------------- the chart
  function niceStep(span, count) {
    const raw = span / Math.max(count, 1);
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const m = raw / p;
    return (m <= 1 ? 1 : m <= 2 ? 2 : m <= 5 ? 5 : 10) * p;
  }

  function decimals(step) { return Math.max(0, -Math.floor(Math.log10(step) + 1e-9)); }

  function timeLabel(r, step) { // seconds before the latest sample
    if (r === 0) return "0";
    return step >= 60 && r % 60 === 0 ? `${r / 60} min` : `${r.toFixed(decimals(step))} s`;
  }

  // The y range over the finite values shown, on tick boundaries; `zero` keeps 0 in it and
  // `minSpan` keeps a quiet signal from filling the whole height.
  function yRange(lines, options) {
    let lo = Infinity, hi = -Infinity;
    for (const line of lines) for (const v of line.values) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (lo > hi) { lo = 0; hi = options.minSpan || 1; }
    if (options.zero) { lo = Math.min(lo, 0); hi = Math.max(hi, 0); }
    const minSpan = options.minSpan || 1;
    if (hi - lo < minSpan) {
      const mid = (hi + lo) / 2;
      [lo, hi] = options.zero && lo >= 0 ? [0, Math.max(hi, minSpan)] : [mid - minSpan / 2, mid + minSpan / 2];
    }
    const step = niceStep(hi - lo, 4);
    return { lo: Math.floor(lo / step) * step, hi: Math.ceil((hi + step * 0.05) / step) * step, step };
  }

  class LineChart {
    constructor(parent, title, yTitle, options = {}) {
      this.options = options;
      this.yTitle = yTitle;
      const figure = document.createElement("figure");
      figure.className = "plot";
      figure.id = `plot-${options.name}`;
      this.caption = document.createElement("figcaption");
      this.title = title;
      this.caption.textContent = title;
      this.canvas = document.createElement("canvas");
      this.canvas.setAttribute("role", "img");
      this.canvas.setAttribute("aria-label", title);
      this.legend = document.createElement("div");
      this.legend.className = "legend";
      this.legendKey = null;
      figure.append(this.caption, this.canvas, this.legend);
      parent.appendChild(figure);
    }

    setCaption(text) { this.caption.textContent = text ? `${this.title} · ${text}` : this.title; }

    setLegend(lines) {
      const key = JSON.stringify(lines.map((l) => [l.label, l.colour, Boolean(l.dash)]));
      if (key === this.legendKey) return;
      this.legendKey = key;
      this.legend.replaceChildren(...lines.map((l) => {
        const entry = document.createElement("span");
        entry.className = "key";
        entry.dataset.label = l.label;
        const swatch = document.createElement("i");
        swatch.className = l.dash ? "dash" : "";
        swatch.style.borderColor = l.colour;
        entry.append(swatch, document.createTextNode(l.label));
        return entry;
      }));
    }

    // ts: sample times; lines: [{label, colour, values (null: a gap), dash?}]; marks: [{t, label}]
    draw(ts, lines, marks = []) {
      this.setLegend(lines);
      const canvas = this.canvas, dpr = window.devicePixelRatio || 1;
      const w = canvas.clientWidth, h = canvas.clientHeight;
      if (!w || !h) return;
      if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
        canvas.width = Math.round(w * dpr);
        canvas.height = Math.round(h * dpr);
      }
      const ctx = canvas.getContext("2d");
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.fillStyle = "#fff";
      ctx.fillRect(0, 0, w, h);
      const left = MARGIN.left, right = w - MARGIN.right, top = MARGIN.top, bottom = h - MARGIN.bottom;
      const tEnd = ts.length ? ts[ts.length - 1] : 0;
      const span = Math.max(ts.length ? tEnd - ts[0] : 0, 10); // at least 10 s across
      const y = yRange(lines, this.options);
      const px = (t) => right - ((tEnd - t) / span) * (right - left);
      const py = (v) => bottom - ((v - y.lo) / (y.hi - y.lo)) * (bottom - top);

      ctx.font = "10px system-ui, sans-serif";
      ctx.lineWidth = 1;
      ctx.strokeStyle = "#e3e6ea";
      ctx.fillStyle = "#555";
      ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      const yDigits = decimals(y.step);
      for (let v = y.lo; v <= y.hi + y.step * 1e-6; v += y.step) {
        const yy = Math.round(py(v)) + 0.5;
        ctx.beginPath(); ctx.moveTo(left, yy); ctx.lineTo(right, yy); ctx.stroke();
        ctx.fillText(v.toFixed(yDigits), left - 4, yy);
      }
      const xStep = niceStep(span, 5);
      ctx.textAlign = "center";
      ctx.textBaseline = "top";
      for (let r = 0; r >= -span; r -= xStep) {
        const xx = Math.round(px(tEnd + r)) + 0.5;
        ctx.beginPath(); ctx.moveTo(xx, top); ctx.lineTo(xx, bottom); ctx.stroke();
        ctx.fillText(timeLabel(r, xStep), Math.min(Math.max(xx, left + 12), right - 8), bottom + 4);
      }
      ctx.strokeStyle = "#8a93a0";
      ctx.beginPath(); ctx.moveTo(left + 0.5, top); ctx.lineTo(left + 0.5, bottom + 0.5); ctx.lineTo(right, bottom + 0.5); ctx.stroke();
      ctx.save(); // the y axis's title and unit, along it
      ctx.translate(10, (top + bottom) / 2);
      ctx.rotate(-Math.PI / 2);
      ctx.textBaseline = "middle";
      ctx.fillText(this.yTitle, 0, 0);
      ctx.restore();

      ctx.save();
      ctx.beginPath(); ctx.rect(left, top - 1, right - left, bottom - top + 2); ctx.clip();
      ctx.strokeStyle = "#9aa3ad";
      ctx.setLineDash([2, 3]);
      ctx.fillStyle = "#555";
      ctx.textAlign = "left";
      for (const m of marks) { // a new command in effect
        const xx = Math.round(px(m.t)) + 0.5;
        ctx.beginPath(); ctx.moveTo(xx, top); ctx.lineTo(xx, bottom); ctx.stroke();
        ctx.fillText(m.label, xx + 2, top + 1);
      }
      ctx.lineJoin = "round";
      for (const line of lines) {
        ctx.strokeStyle = line.colour;
        ctx.lineWidth = line.dash ? 1.25 : 1.75;
        ctx.setLineDash(line.dash ? [6, 4] : []);
        ctx.beginPath();
        let run = 0; // points since the last gap
        line.values.forEach((v, i) => {
          if (v === null) { run = 0; return; }
          const xx = px(ts[i]), yy = py(v);
          if (run === 0) ctx.moveTo(xx, yy); else ctx.lineTo(xx, yy);
          run += 1;
          const next = line.values[i + 1];
          if (run === 1 && (next === null || next === undefined)) ctx.lineTo(xx + 1, yy); // a lone point shows
        });
        ctx.stroke();
      }
      ctx.restore();
    }
  }

  // ---------------------------------------------------------------- the panel
  const panel = document.getElementById("plots-panel");
  const box = document.getElementById("plots");
  const charts = box && {
    formation: new LineChart(box, "Formation error", "error (m)", { name: "formation", zero: true, minSpan: 5 }),
    separation: new LineChart(box, "Closest pair", "distance (m)", { name: "separation", zero: true, minSpan: 10 }),
    altitude: new LineChart(box, "Altitude above home", "altitude (m)", { name: "altitude", minSpan: 10 }),
    link: new LineChart(box, "Link health: age of the newest message", "age (s)", { name: "link", zero: true, minSpan: 1 }),
  };

  function commandMarks(data) {
    const marks = [];
    data.command_id.forEach((id, i) => {
      if (id !== null && (i === 0 || id !== data.command_id[i - 1])) marks.push({ t: data.t[i], label: `#${id}` });
    });
    return marks;
  }

  function drawAll() {
    if (!charts || (panel && !panel.open)) return;
    const data = series();
    const lastOf = (values) => { for (let i = values.length - 1; i >= 0; i--) if (values[i] !== null) return values[i]; return null; };
    const marks = commandMarks(data);
    const command = data.command_id.length ? data.command_id[data.command_id.length - 1] : null;
    const measured = lastOf(data.formation_error_max_m.slice(-1)) !== null;
    charts.formation.setCaption(command === null ? "" : `command #${command}${measured ? "" : ": no formation to hold"}`);
    charts.formation.draw(data.t, [
      { label: "max", colour: "#b91c1c", values: data.formation_error_max_m },
      { label: "RMS", colour: "#1f5fbf", values: data.formation_error_rms_m },
    ], marks);
    const pair = data.closest_pair[data.closest_pair.length - 1];
    charts.separation.setCaption(pair ? `aircraft ${pair[0]} and ${pair[1]}` : "");
    charts.separation.draw(data.t, [
      { label: "horizontal", colour: H_COLOUR, values: data.horizontal_m },
      { label: "vertical", colour: V_COLOUR, values: data.vertical_m },
      { label: "min horizontal", colour: H_COLOUR, values: data.safe_distance_m, dash: true },
      { label: "min vertical", colour: V_COLOUR, values: data.vertical_separation_m, dash: true },
    ], marks);
    const perAircraftLines = (values) => Object.keys(values).map((id) => ({ label: `${id}`, colour: colourOf(id), values: values[id] }));
    charts.altitude.draw(data.t, perAircraftLines(data.altitude_m));
    charts.link.draw(data.t, perAircraftLines(data.link_age_s));
  }

  function schedule() {
    if (drawTimer !== null) return;
    const wait = Math.max(0, lastDrawMs + REDRAW_MS - performance.now());
    drawTimer = setTimeout(() => {
      drawTimer = null;
      lastDrawMs = performance.now();
      drawAll();
    }, wait);
  }

  if (panel) {
    panel.addEventListener("toggle", () => {
      if (window.gcsMap) window.gcsMap.map.invalidateSize(); // the map gains or gives the room
      schedule();
    });
  }
  window.addEventListener("resize", schedule);
  window.gcsPlots = { update, reset, series };
})();
