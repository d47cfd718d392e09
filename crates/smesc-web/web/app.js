// The smesc serve page: pick or edit a scenario, run it with live plots (uPlot), download the
// trace CSV and the scenario TOML.
"use strict";

const $ = (id) => document.getElementById(id);
// Filled from /api/methods: every method the simulator knows, in its order.
let METHODS = [];
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
  "#7f7f7f", "#bcbd22", "#17becf"];
const METHOD_COLORS = ["#d62728", "#ff7f0e", "#e377c2", "#17becf", "#8c564b", "#bcbd22", "#7f7f7f"];
const METHOD_COLOR = {};
// Scenario keys (as error messages name them) -> the form field that edits them.
const KEY_FIELD = {
  "t_end": "t_end", "dt": "dt", "plant.x0": "x0", "plant.objective": "objective",
  "plant.optimum": "optimum",
  "plant.map": "objective", "noise.std": "noise", "noise": "noise", "controller.method": "methods",
  "methods": "methods", "speed": "speed",
};
const FIELDS = ["objective", "optimum", "x0", "t_end", "dt", "noise", "methods", "speed"];
// The keys of a built-in map, which an objective expression replaces.
const MAP_KEYS = ["map", "hessian", "peak"];

let currentFile = "scenario.toml";
// What the scenario came with, as opened: its objective, optimum (a TOML literal) and
// description. The optimum and the description belong to that objective: typing another one
// removes them, typing it back restores them.
let loaded = { objective: null, optimum: null, description: null, listed: "" };
const EDITED_NOTE = "edited objective: the scenario's description and optimum were of the one it " +
  "came with, so they were removed; give the new optimum under Quick edits for the error metrics";
let checkTimer = null;
let checkSeq = 0;
let active = null; // the run under way: { abort, panels, ... }
// For tests and the console: the last run's panels (data and charts) and the trajectory plot.
window.smesc = { lastRun: null, traj: null };

// ---------------------------------------------------------------------------------------------
// Minimal line-based TOML editing for the quick-edit fields. The server parses the real thing.

function lineSection(line) {
  const m = /^\s*\[([^\[\]]+)\]\s*(#.*)?$/.exec(line);
  return m ? m[1].trim() : null;
}

function bracketDepth(s) {
  let depth = 0, inStr = false;
  for (let i = 0; i < s.length; i++) {
    const c = s[i];
    if (inStr) { if (c === "\\") i++; else if (c === '"') inStr = false; continue; }
    if (c === '"') inStr = true;
    else if (c === "#") break;
    else if (c === "[") depth++;
    else if (c === "]") depth--;
  }
  return depth;
}

// Lines [start, end) of `key` in `section` ("" for the top level), or null.
function findKey(lines, section, key) {
  let sec = "";
  const re = new RegExp("^\\s*" + key.replace(/[.*+?^${}()|[\]\\]/g, "\\$&") + "\\s*=");
  for (let i = 0; i < lines.length; i++) {
    const s = lineSection(lines[i]);
    if (s !== null) { sec = s; continue; }
    if (sec === section && re.test(lines[i])) {
      let end = i + 1, depth = bracketDepth(lines[i].slice(lines[i].indexOf("=") + 1));
      while (depth > 0 && end < lines.length) depth += bracketDepth(lines[end++]);
      return [i, end];
    }
  }
  return null;
}

function getKey(text, section, key) {
  const lines = text.split("\n");
  const at = findKey(lines, section, key);
  if (!at) return null;
  let v = lines.slice(at[0], at[1]).join("\n");
  v = v.slice(v.indexOf("=") + 1).trim();
  if (v.startsWith('"')) {
    try { return JSON.parse(v.slice(0, v.lastIndexOf('"') + 1)); } catch (_) { return v; }
  }
  const hash = v.indexOf("#");
  return (hash >= 0 ? v.slice(0, hash) : v).trim();
}

// Sets `key = value` (a TOML literal), or removes the key when value is null.
function setKey(text, section, key, value) {
  const lines = text.split("\n");
  const at = findKey(lines, section, key);
  if (at) {
    lines.splice(at[0], at[1] - at[0], ...(value === null ? [] : [`${key} = ${value}`]));
    return lines.join("\n");
  }
  if (value === null) return text;
  const line = `${key} = ${value}`;
  if (section === "") {
    const first = lines.findIndex((l) => lineSection(l) !== null);
    let pos = first < 0 ? lines.length : first;
    while (pos > 0 && lines[pos - 1].trim() === "") pos--;
    lines.splice(pos, 0, line);
    return lines.join("\n");
  }
  const header = lines.findIndex((l) => lineSection(l) === section);
  if (header < 0) return text.replace(/\s*$/, "") + `\n\n[${section}]\n${line}\n`;
  lines.splice(header + 1, 0, line);
  return lines.join("\n");
}

function removeSection(text, section) {
  const lines = text.split("\n");
  const start = lines.findIndex((l) => lineSection(l) === section);
  if (start < 0) return text;
  let end = start + 1;
  while (end < lines.length && lineSection(lines[end]) === null) end++;
  lines.splice(start, end - start);
  return lines.join("\n");
}

// The dotted key on a given line (1-based) of the text, for parse errors that give a line.
function keyAtLine(text, lineNo) {
  const lines = text.split("\n");
  let sec = "";
  for (let i = 0; i < Math.min(lineNo, lines.length); i++) {
    const s = lineSection(lines[i]);
    if (s !== null) sec = s;
  }
  const m = /^\s*([A-Za-z0-9_-]+)\s*=/.exec(lines[lineNo - 1] || "");
  if (!m) return null;
  return sec ? `${sec}.${m[1]}` : m[1];
}

// ---------------------------------------------------------------------------------------------
// Fields <-> TOML

function tomlString(s) { return JSON.stringify(s); }

function fieldsFromToml() {
  const text = $("toml").value;
  const set = (id, v) => { if (document.activeElement !== $(id)) $(id).value = v ?? ""; };
  set("f-objective", getKey(text, "plant", "objective"));
  const map = getKey(text, "plant", "map");
  $("f-objective").placeholder = map ? `built-in map: ${map}` : "an expression over x1..xn and the time t";
  set("f-x0", getKey(text, "plant", "x0"));
  set("f-optimum", getKey(text, "plant", "optimum"));
  set("f-t_end", getKey(text, "", "t_end"));
  set("f-dt", getKey(text, "", "dt"));
  set("f-noise", getKey(text, "noise", "std"));
}

function methodFromToml() {
  const m = getKey($("toml").value, "controller", "method");
  for (const name of METHODS) $("m-" + name).checked = name === m;
  if (!METHODS.includes(m)) $("m-monitoring").checked = true;
}

function selectedMethods() {
  return METHODS.filter((m) => $("m-" + m).checked);
}

function editToml(fn) {
  $("toml").value = fn($("toml").value);
  scheduleCheck();
}

async function loadMethods() {
  const list = await (await fetch("/api/methods")).json();
  METHODS = list.map((m) => m.name);
  const boxes = $("method-boxes");
  boxes.innerHTML = "";
  list.forEach((m, i) => {
    METHOD_COLOR[m.name] = METHOD_COLORS[i % METHOD_COLORS.length];
    const label = document.createElement("label");
    label.innerHTML = `<input type="checkbox" id="m-${m.name}" value="${m.name}"> ${m.name}`;
    boxes.appendChild(label);
  });
}

function wireFields() {
  // An objective replaces a built-in map: the map's keys go, or the scenario would give both.
  $("f-objective").addEventListener("input", (ev) => editToml((t) => {
    const v = ev.target.value.trim();
    if (!v) {
      t = setKey(t, "plant", "objective", null);
    } else {
      for (const key of MAP_KEYS) t = setKey(t, "plant", key, null);
      ev.target.placeholder = "an expression over x1..xn and the time t";
      t = setKey(t, "plant", "objective", tomlString(v));
    }
    // The optimum and the description were of the objective the scenario came with.
    const own = loaded.objective !== null && v === loaded.objective.trim();
    t = setKey(t, "plant", "optimum", own ? loaded.optimum : null);
    t = setKey(t, "", "description", own && loaded.description !== null ? tomlString(loaded.description) : null);
    $("f-optimum").value = own ? loaded.optimum || "" : "";
    $("scenario-description").textContent = own ? loaded.listed : EDITED_NOTE;
    return t;
  }));
  $("f-optimum").addEventListener("input", (ev) => editToml((t) => {
    let v = ev.target.value.trim();
    if (v && !v.startsWith("[")) v = `[${v}]`;
    return setKey(t, "plant", "optimum", v || null);
  }));
  $("f-x0").addEventListener("input", (ev) => editToml((t) => {
    let v = ev.target.value.trim();
    if (v && !v.startsWith("[")) v = `[${v}]`;
    return setKey(t, "plant", "x0", v || "[]");
  }));
  $("f-t_end").addEventListener("input", (ev) => editToml((t) =>
    setKey(t, "", "t_end", ev.target.value.trim() || '""')));
  $("f-dt").addEventListener("input", (ev) => editToml((t) =>
    setKey(t, "", "dt", ev.target.value.trim() || null)));
  $("f-noise").addEventListener("input", (ev) => editToml((t) => {
    const v = ev.target.value.trim();
    return v ? setKey(t, "noise", "std", v) : removeSection(t, "noise");
  }));
  for (const m of METHODS) {
    $("m-" + m).addEventListener("change", () => {
      const first = selectedMethods()[0];
      if (first) editToml((t) => setKey(t, "controller", "method", tomlString(first)));
      else scheduleCheck();
    });
  }
  for (const id of ["pace-fast", "pace-realtime", "f-speed"]) {
    $(id).addEventListener("input", scheduleCheck);
  }
  $("toml").addEventListener("input", () => { fieldsFromToml(); scheduleCheck(); });
}

// ---------------------------------------------------------------------------------------------
// Errors next to the fields

function clearErrors() {
  $("toml-error").textContent = "";
  $("toml").classList.remove("invalid");
  for (const f of FIELDS) {
    $("err-" + f).textContent = "";
    const input = $("f-" + f);
    if (input) input.classList.remove("invalid");
    if (f === "methods" || f === "speed") $(f === "methods" ? "methods" : "pacing").classList.remove("invalid");
  }
}

function showError(message, key) {
  clearErrors();
  $("toml-error").textContent = message;
  $("toml").classList.add("invalid");
  if (!key) {
    const m = /at line (\d+)/.exec(message);
    if (m) key = keyAtLine($("toml").value, Number(m[1]));
  }
  const field = key && KEY_FIELD[key];
  if (field) {
    $("err-" + field).textContent = message;
    const input = $("f-" + field);
    if (input) input.classList.add("invalid");
    else $(field === "methods" ? "methods" : "pacing").classList.add("invalid");
  }
}

function request() {
  return {
    toml: $("toml").value,
    file: currentFile,
    methods: selectedMethods(),
    realtime: $("pace-realtime").checked,
    speed: Number($("f-speed").value),
  };
}

function scheduleCheck() {
  clearTimeout(checkTimer);
  checkTimer = setTimeout(check, 300);
}

// The server's verdict on the scenario as edited; null when it does not load. A check that a
// later one overtook is dropped, unless a run waits for it (`forRun`).
async function check(forRun = false) {
  const seq = ++checkSeq;
  if (selectedMethods().length === 0) {
    showError("select at least one method", "methods");
    return null;
  }
  try {
    const resp = await fetch("/api/check", {
      method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(request()),
    });
    const body = await resp.json();
    const stale = seq !== checkSeq;
    if (stale && !forRun) return null;
    if (!resp.ok) { if (!stale) showError(body.error, body.key); return null; }
    if (!stale) clearErrors();
    if (!active) {
      setStatus(`ready: ${body.name}, n = ${body.n}, ${body.steps} steps per method`);
    }
    return body;
  } catch (e) {
    if (seq === checkSeq) showError(`cannot reach the server: ${e}`, null);
    return null;
  }
}

function setStatus(text, state) {
  $("status").textContent = text;
  if (state) document.body.dataset.run = state;
}

// ---------------------------------------------------------------------------------------------
// Scenarios

async function loadScenarios() {
  const resp = await fetch("/api/scenarios");
  const list = await resp.json();
  const sel = $("scenario-select");
  sel.innerHTML = "";
  for (const s of list) {
    const opt = document.createElement("option");
    opt.value = s.file;
    opt.textContent = s.n ? `${s.name} (n = ${s.n}, ${s.method})` : `${s.name} (does not load as shipped)`;
    opt.dataset.description = s.description || s.error || "";
    sel.appendChild(opt);
  }
  const custom = document.createElement("option");
  custom.value = "";
  custom.textContent = "(empty: write your own)";
  sel.appendChild(custom);
  const asked = new URLSearchParams(location.search).get("scenario");
  const preferred = list.find((s) => s.file === asked) ||
    list.find((s) => s.file === "thesis-fig-2.8.toml") || list[0];
  if (preferred) sel.value = preferred.file;
  await openScenario(sel.value);
}

const EMPTY_SCENARIO = `name = "my-scenario"
t_end = 20.0
dt = 1e-4

[plant]
kind = "static"
objective = "-(x1^2 + x2^2)"
x0 = [1.0, -1.0]
optimum = [0.0, 0.0]

[controller]
method = "monitoring"
`;

async function openScenario(file) {
  const opt = $("scenario-select").selectedOptions[0];
  $("scenario-description").textContent = opt ? opt.dataset.description || "" : "";
  if (!file) {
    currentFile = "scenario.toml";
    $("toml").value = EMPTY_SCENARIO;
  } else {
    const resp = await fetch("/api/scenarios/" + encodeURIComponent(file));
    $("toml").value = await resp.text();
    currentFile = file;
  }
  const text = $("toml").value;
  loaded = {
    objective: getKey(text, "plant", "objective"),
    optimum: getKey(text, "plant", "optimum"),
    description: getKey(text, "", "description"),
    listed: $("scenario-description").textContent,
  };
  fieldsFromToml();
  methodFromToml();
  await check();
}

function downloadToml() {
  const text = $("toml").value;
  const name = (getKey(text, "", "name") || currentFile.replace(/\.toml$/, "") || "scenario")
    .replace(/[^A-Za-z0-9._-]/g, "_");
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "application/toml" }));
  a.download = name + ".toml";
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

// ---------------------------------------------------------------------------------------------
// Plots

function fmt(v) {
  if (v === null || v === undefined || Number.isNaN(v)) return "—";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(3);
  return String(Number(v.toPrecision(5)));
}

// A result to the 4 significant digits that `smesc run` prints (fixed point from 1e-3 to 1e5,
// else exponent form), so that a final value reads -0.02575, not -0.02574999999991551. The
// text is also a JSON number; null (a value that was not finite) stays null.
function fmtNum(v) {
  if (v === null || v === undefined) return "null";
  if (v === 0 || !Number.isFinite(v)) return String(v);
  const a = Math.abs(v);
  if (a >= 1e-3 && a < 1e5) return v.toFixed(Math.max(0, 3 - Math.floor(Math.log10(a))));
  return v.toExponential(3).replace("e+", "e");
}

function fmtResult(v) { return v === null || v === undefined ? "—" : fmtNum(v); }

function chartWidth(el) { return Math.max(200, el.clientWidth); }

// A quantity as an axis reads it: `power (W)`, or its name alone without a unit.
function qlabel(q) { return q.unit ? `${q.name} (${q.unit})` : q.name; }

function makeChart(el, title, labels, tEnd, opts = {}) {
  const tLabel = opts.tLabel || "t (s)";
  const series = [{ label: tLabel }];
  labels.forEach((l, i) => series.push({
    label: l,
    stroke: opts.colors ? opts.colors[i] : PALETTE[i % PALETTE.length],
    width: 1.25,
    dash: opts.dash && opts.dash[i] ? opts.dash[i] : undefined,
    paths: opts.stepped ? uPlot.paths.stepped({ align: 1 }) : undefined,
    points: { show: false },
    value: (u, v) => fmt(v),
  }));
  const chart = new uPlot({
    title,
    width: chartWidth(el),
    height: opts.height || 150,
    scales: { x: { time: false, range: () => [0, tEnd] } },
    axes: [{ size: 30, label: tLabel, labelSize: 18 },
      { size: 56, label: opts.yLabel, labelSize: opts.yLabel ? 18 : 0, values: (u, vals) => vals.map(fmt) }],
    legend: { live: true },
    cursor: { drag: { x: true, y: false } },
    series,
  }, [[], ...labels.map(() => [])], el);
  new ResizeObserver(() => {
    const w = chartWidth(el);
    if (Math.abs(w - chart.width) > 2) chart.setSize({ width: w, height: chart.height });
  }).observe(el);
  return chart;
}

function newPanel(method, idx, info) {
  const n = info.n;
  const signal = info.signals[idx];
  const panel = document.createElement("div");
  panel.className = "panel";
  panel.id = "panel-" + method;
  panel.innerHTML = `
    <h2 style="color:${METHOD_COLOR[method]}">${method}</h2>
    <table class="summary">
      <tr><td>final x</td><td><code id="final-x-${method}"></code></td></tr>
      <tr><td>‖x − x*‖</td><td id="error-final-${method}">—</td></tr>
      <tr><td>y final</td><td id="y-final-${method}">—</td></tr>
      <tr><td>reach time</td><td id="reach-${method}">—</td></tr>
      <tr><td>progress</td><td><span id="steps-${method}">waiting</span>
        <progress id="bar-${method}" max="1" value="0"></progress></td></tr>
      <tr><td>wall time</td><td id="wall-${method}">—</td></tr>
      <tr><td>trace</td><td><a id="csv-${method}" hidden>trace CSV</a>
        <span id="csv-note-${method}" class="muted">after the run</span></td></tr>
    </table>
    <div class="error" id="error-${method}"></div>
    <div class="warning" id="warn-${method}"></div>
    <div class="chart" id="chart-${method}-y"></div>
    <div class="chart" id="chart-${method}-x"></div>
    <div class="chart" id="chart-${method}-u"></div>
    <div class="chart" id="chart-${method}-s"></div>`;
  $("panels").appendChild(panel);
  // Each input by its quantity when the plant names one (`x1 voltage (V)`), else `x1`.
  const q = info.quantities;
  const xs = q.inputs.map((qi, i) => qi.name === `x${i + 1}` ? qi.name : `x${i + 1} ${qlabel(qi)}`);
  const us = q.inputs.map((qi, i) => `u${i + 1}` + (qi.unit ? ` (${qi.unit}/${q.time.unit})` : ""));
  const data = {
    t: [], y: [], r: [], e: [], abse: [], s: [],
    x: Array.from({ length: n }, () => []), u: Array.from({ length: n }, () => []),
  };
  return {
    method, idx, signal, panel, data, charts: null, dirty: false, rows: 0, xs, us, tEnd: info.t_end,
    quantities: q, warnings: [],
  };
}

// Charts are made once every panel is in the page, so that each knows its share of the width.
function makeCharts(p) {
  const { method, signal, xs, us, tEnd, quantities: q } = p;
  const tLabel = `${q.time.name} (${q.time.unit})`;
  const out = q.output.name === "y" ? null : qlabel(q.output);
  // One axis label for the inputs when they share a quantity's unit (a string's voltages).
  const units = [...new Set(q.inputs.map((qi) => qi.unit))];
  const xLabel = units.length === 1 && units[0] ? (q.inputs.length === 1 ? qlabel(q.inputs[0]) : units[0]) : null;
  p.charts = {
    y: makeChart($(`chart-${method}-y`), out ? `y = ${out} and the reference r` : "y and the reference r",
      ["y", "r"], tEnd, { colors: ["#1f77b4", "#d62728"], dash: [null, [5, 3]], tLabel, yLabel: out }),
    x: makeChart($(`chart-${method}-x`), "inputs x_i", xs, tEnd, { tLabel, yLabel: xLabel }),
    u: makeChart($(`chart-${method}-u`), "rates u_i", us, tEnd, { stepped: true, tLabel }),
    s: signal === "phi"
      ? makeChart($(`chart-${method}-s`), "monitoring function φ and |e|", ["φ", "|e|"], tEnd,
        { colors: ["#9467bd", "#2ca02c"] })
      : signal === "sigma"
        ? makeChart($(`chart-${method}-s`), "sliding variable σ", ["σ"], tEnd, { colors: ["#9467bd"] })
        : makeChart($(`chart-${method}-s`), signal, [signal], tEnd, { colors: ["#9467bd"] }),
  };
}

function append(p, b) {
  const d = p.data;
  for (let k = 0; k < b.t.length; k++) {
    d.t.push(b.t[k]);
    d.y.push(b.y[k]);
    d.r.push(b.r[k]);
    d.e.push(b.e[k]);
    d.abse.push(b.e[k] === null ? null : Math.abs(b.e[k]));
    d.s.push(b.s[k]);
    for (let i = 0; i < d.x.length; i++) { d.x[i].push(b.x[i][k]); d.u[i].push(b.u[i][k]); }
  }
  p.dirty = true;
}

function redrawPanel(p) {
  const d = p.data;
  p.charts.y.setData([d.t, d.y, d.r]);
  p.charts.x.setData([d.t, ...d.x]);
  p.charts.u.setData([d.t, ...d.u]);
  p.charts.s.setData(p.signal === "phi" ? [d.t, d.s, d.abse] : [d.t, d.s]);
  p.dirty = false;
}

// Level sets and trajectories for n = 2: the map on a grid, drawn as bands of equal value (a
// quantile colouring) beneath the trajectories of every method.

const HEAT_BANDS = 14;

function heatColor(q) {
  // q in [0, 1], 1 = the best values: dark blue-grey to near white.
  const lo = [38, 70, 110], hi = [248, 250, 252];
  return lo.map((c, i) => Math.round(c + (hi[i] - c) * Math.pow(q, 0.8)));
}

function heatImage(grid, goal) {
  const { nx, ny, values } = grid;
  const finite = values.filter((v) => v !== null && Number.isFinite(v)).sort((a, b) => a - b);
  const cuts = [];
  for (let k = 1; k < HEAT_BANDS; k++) cuts.push(finite[Math.floor((finite.length - 1) * k / HEAT_BANDS)]);
  const canvas = document.createElement("canvas");
  canvas.width = nx;
  canvas.height = ny;
  const ctx = canvas.getContext("2d");
  const img = ctx.createImageData(nx, ny);
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const v = values[j * nx + i];
      const o = ((ny - 1 - j) * nx + i) * 4; // row 0 of the image is the top (x2 max)
      if (v === null || !Number.isFinite(v)) { img.data[o + 3] = 0; continue; }
      let band = 0;
      while (band < cuts.length && v > cuts[band]) band++;
      let q = band / (HEAT_BANDS - 1);
      if (goal === "min") q = 1 - q;
      const [r, g, b] = heatColor(q);
      img.data[o] = r; img.data[o + 1] = g; img.data[o + 2] = b; img.data[o + 3] = 255;
    }
  }
  ctx.putImageData(img, 0, 0);
  return canvas;
}

const traj = {
  chart: null, bounds: null, grid: null, image: null, info: null, panels: [],
  fetching: false, wanted: false,
};

function axisName(info, i) {
  const qi = info.quantities.inputs[i];
  return qi.name === `x${i + 1}` ? qi.name : `x${i + 1} ${qlabel(qi)}`;
}

function squareBounds(lo1, hi1, lo2, hi2, margin) {
  const half = Math.max(hi1 - lo1, hi2 - lo2, 0.2) / 2 * margin;
  const c1 = (lo1 + hi1) / 2, c2 = (lo2 + hi2) / 2;
  return [c1 - half, c1 + half, c2 - half, c2 + half];
}

function setupTrajectory(info, panels) {
  $("traj").innerHTML = "";
  traj.chart = null;
  traj.panels = panels;
  traj.info = info;
  traj.image = null;
  if (info.n !== 2) { $("traj-panel").hidden = true; return; }
  $("traj-panel").hidden = false;
  const pts = [info.x0, ...(info.optimum ? [info.optimum] : [])];
  traj.bounds = squareBounds(
    Math.min(...pts.map((p) => p[0])), Math.max(...pts.map((p) => p[0])),
    Math.min(...pts.map((p) => p[1])), Math.max(...pts.map((p) => p[1])), 1.5);
  const B = () => traj.bounds;
  const size = 420;
  traj.chart = new uPlot({
    width: size, height: size,
    scales: {
      x: { time: false, auto: false, range: () => [B()[0], B()[1]] },
      y: { auto: false, range: () => [B()[2], B()[3]] },
    },
    axes: [{ label: axisName(info, 0), size: 40 }, { label: axisName(info, 1), size: 50, values: (u, v) => v.map(fmt) }],
    legend: { show: false },
    cursor: { show: false },
    series: [{}, { stroke: "transparent", points: { show: false } }],
    hooks: { drawClear: [drawHeat], draw: [drawTrajectories] },
  }, [[B()[0], B()[1]], [null, null]], $("traj"));
  window.smesc.traj = traj;
  const legend = document.createElement("div");
  legend.className = "muted";
  legend.innerHTML = panels.map((p) =>
    `<span style="color:${METHOD_COLOR[p.method]}">━ ${p.method}</span>`).join(" &nbsp; ") +
    " &nbsp; ○ x0 &nbsp; ✕ optimum &nbsp; lighter = better";
  $("traj").appendChild(legend);
  fetchGrid();
}

async function fetchGrid() {
  if (traj.fetching) { traj.wanted = true; return; }
  traj.fetching = true;
  const bounds = traj.bounds.slice();
  try {
    const resp = await fetch("/api/grid", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ toml: traj.info.toml, file: traj.info.file, bounds, nx: 160, ny: 160 }),
    });
    if (resp.ok) {
      traj.grid = await resp.json();
      traj.image = heatImage(traj.grid, traj.info.goal);
      if (traj.chart) traj.chart.redraw(false);
    }
  } finally {
    traj.fetching = false;
    if (traj.wanted) { traj.wanted = false; fetchGrid(); }
  }
}

function withPlotClip(u, fn) {
  const ctx = u.ctx;
  ctx.save();
  ctx.beginPath();
  ctx.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
  ctx.clip();
  fn(ctx);
  ctx.restore();
}

function drawHeat(u) {
  if (!traj.image || !traj.grid) return;
  const [a, b, c, d] = traj.grid.bounds;
  withPlotClip(u, (ctx) => {
    const x0 = u.valToPos(a, "x", true), x1 = u.valToPos(b, "x", true);
    const y0 = u.valToPos(d, "y", true), y1 = u.valToPos(c, "y", true);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(traj.image, x0, y0, x1 - x0, y1 - y0);
  });
}

function drawTrajectories(u) {
  const px = (v) => u.valToPos(v, "x", true), py = (v) => u.valToPos(v, "y", true);
  const dpr = window.devicePixelRatio || 1;
  withPlotClip(u, (ctx) => {
    for (const p of traj.panels) {
      const [x1, x2] = p.data.x;
      if (x1.length === 0) continue;
      ctx.beginPath();
      ctx.strokeStyle = METHOD_COLOR[p.method];
      ctx.lineWidth = 1.6 * dpr;
      let pen = false;
      for (let k = 0; k < x1.length; k++) {
        if (x1[k] === null || x2[k] === null) { pen = false; continue; }
        if (pen) ctx.lineTo(px(x1[k]), py(x2[k])); else ctx.moveTo(px(x1[k]), py(x2[k]));
        pen = true;
      }
      ctx.stroke();
      const k = x1.length - 1;
      ctx.fillStyle = METHOD_COLOR[p.method];
      ctx.beginPath();
      ctx.arc(px(x1[k]), py(x2[k]), 3.5 * dpr, 0, 2 * Math.PI);
      ctx.fill();
    }
    const info = traj.info;
    ctx.strokeStyle = "#111";
    ctx.lineWidth = 1.5 * dpr;
    ctx.beginPath();
    ctx.arc(px(info.x0[0]), py(info.x0[1]), 5 * dpr, 0, 2 * Math.PI);
    ctx.stroke();
    if (info.optimum) {
      const [ox, oy] = [px(info.optimum[0]), py(info.optimum[1])], r = 5 * dpr;
      ctx.beginPath();
      ctx.moveTo(ox - r, oy - r); ctx.lineTo(ox + r, oy + r);
      ctx.moveTo(ox - r, oy + r); ctx.lineTo(ox + r, oy - r);
      ctx.stroke();
    }
  });
}

// Widen the view (and fetch a new grid) when a trajectory leaves it.
function fitTrajectory() {
  if (!traj.chart) return;
  let [lo1, hi1, lo2, hi2] = traj.bounds;
  const inside = [lo1, hi1, lo2, hi2];
  for (const p of traj.panels) {
    const [x1, x2] = p.data.x;
    for (let k = 0; k < x1.length; k++) {
      if (x1[k] === null || x2[k] === null || !Number.isFinite(x1[k]) || !Number.isFinite(x2[k])) continue;
      lo1 = Math.min(lo1, x1[k]); hi1 = Math.max(hi1, x1[k]);
      lo2 = Math.min(lo2, x2[k]); hi2 = Math.max(hi2, x2[k]);
    }
  }
  if (lo1 < inside[0] || hi1 > inside[1] || lo2 < inside[2] || hi2 > inside[3]) {
    traj.bounds = squareBounds(lo1, hi1, lo2, hi2, 1.15);
    traj.chart.setScale("x", { min: traj.bounds[0], max: traj.bounds[1] });
    traj.chart.setScale("y", { min: traj.bounds[2], max: traj.bounds[3] });
    fetchGrid();
  }
  traj.chart.redraw(false);
}

let frameQueued = false;
let lastFrame = 0;
function scheduleRedraw() {
  if (frameQueued) return;
  frameQueued = true;
  const wait = Math.max(0, 80 - (performance.now() - lastFrame));
  setTimeout(() => requestAnimationFrame(() => {
    frameQueued = false;
    lastFrame = performance.now();
    if (!active) return;
    for (const p of active.panels) if (p.dirty) redrawPanel(p);
    fitTrajectory();
  }), wait);
}

// ---------------------------------------------------------------------------------------------
// Runs

function handleEvent(run, name, data) {
  if (name === "start") {
    const info = { ...data.scenario, toml: run.toml, goal: getKey(run.toml, "controller", "goal") || "max" };
    $("panels").innerHTML = "";
    run.panels = info.methods.map((m, i) => newPanel(m, i, info));
    for (const p of run.panels) makeCharts(p);
    run.info = info;
    run.id = data.run;
    setupTrajectory(info, run.panels);
    const pace = data.realtime ? `paced at ${data.speed}× real time` : "as fast as possible";
    setStatus(`running run ${data.run}: ${info.name}, ${info.methods.join(", ")}, ${pace}`, "running");
    if (data.note) for (const m of info.methods) $(`csv-note-${m}`).textContent = data.note;
  } else if (name === "samples") {
    const p = run.panels[data.m];
    append(p, data);
    p.rows += data.t.length;
    const last = data.t[data.t.length - 1];
    $(`steps-${p.method}`).textContent =
      `t = ${fmt(last)} / ${fmt(p.tEnd)} s (${Math.floor(100 * last / p.tEnd)}%)`;
    $(`bar-${p.method}`).value = Math.min(1, last / p.tEnd);
    scheduleRedraw();
  } else if (name === "done") {
    const p = run.panels[data.m];
    const s = data.summary;
    const finalX = $(`final-x-${p.method}`);
    finalX.textContent = `[${s.x_final.map(fmtNum).join(", ")}]`;
    finalX.title = JSON.stringify(s.x_final);
    $(`error-final-${p.method}`).textContent = fmtResult(s.error_final);
    $(`y-final-${p.method}`).textContent = fmtResult(s.y_final);
    $(`reach-${p.method}`).textContent = s.optimum === null ? "— (no optimum given)"
      : s.reach_time === null ? "not reached" : `${fmtResult(s.reach_time)} s`;
    $(`steps-${p.method}`).textContent = `${s.steps} steps` +
      (s.cancelled ? ` (stopped at t = ${fmt(s.t_end)} / ${fmt(p.tEnd)} s)` : "") + `, ${s.switches} switchings`;
    $(`bar-${p.method}`).value = Math.min(1, s.t_end / p.tEnd);
    $(`wall-${p.method}`).textContent = `${fmt(s.wall_time_s)} s`;
    p.warnings = [...(s.warnings || []), ...(s.discretization ? [s.discretization.message] : [])];
    $(`warn-${p.method}`).textContent = p.warnings.map((w) => "warning: " + w).join("\n");
    p.panel.dataset.warnings = String(p.warnings.length);
    p.panel.dataset.done = "true";
    p.dirty = true;
    scheduleRedraw();
  } else if (name === "failed") {
    const p = run.panels[data.m];
    $(`error-${p.method}`).textContent = data.error;
    p.panel.dataset.done = "failed";
    showError(data.error, data.key);
  } else if (name === "end") {
    data.csv.forEach((url, i) => {
      const m = run.panels[i].method;
      if (url) {
        const a = $(`csv-${m}`);
        a.href = url;
        a.hidden = false;
        $(`csv-note-${m}`).textContent = "";
      } else if (!$(`csv-note-${m}`).textContent.includes("too large")) {
        $(`csv-note-${m}`).textContent = "not kept";
      }
    });
    run.ended = true;
    const warned = run.panels.filter((p) => p.warnings.length > 0);
    const warning = warned.length
      ? ` — warning (${warned.map((p) => p.method).join(", ")}): ${warned[0].warnings[0]}` : "";
    document.body.dataset.warn = warned.length ? "true" : "false";
    setStatus((data.timed_out ? `run ${data.run}: ${data.timed_out}`
      : run.stopping ? `run ${data.run} stopped: its summary and trace so far are kept`
        : data.cancelled ? `run ${data.run} was cancelled` : `run ${data.run} done`) + warning,
    data.cancelled ? "stopped" : "done");
  }
}

async function startRun() {
  if (active) return;
  // The run checks the scenario as it is now; a check still waiting for the edits would only
  // repeat it.
  clearTimeout(checkTimer);
  if (!(await check(true))) return;
  const controller = new AbortController();
  const run = { abort: controller, panels: [], toml: $("toml").value, ended: false, stopping: false };
  document.body.dataset.warn = "false";
  active = run;
  window.smesc.lastRun = run;
  $("run").disabled = true;
  $("stop").disabled = false;
  setStatus("starting…", "starting");
  try {
    const resp = await fetch("/api/run", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify(request()), signal: controller.signal,
    });
    if (!resp.ok) {
      const body = await resp.json();
      showError(body.error, body.key);
      setStatus(body.error, "refused");
      return;
    }
    const reader = resp.body.getReader();
    const decoder = new TextDecoder();
    let buf = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buf += decoder.decode(value, { stream: true });
      let cut;
      while ((cut = buf.indexOf("\n\n")) >= 0) {
        const block = buf.slice(0, cut);
        buf = buf.slice(cut + 2);
        let name = "message";
        const data = [];
        for (const line of block.split("\n")) {
          if (line.startsWith("event:")) name = line.slice(6).trim();
          else if (line.startsWith("data:")) data.push(line.slice(5).replace(/^ /, ""));
        }
        if (data.length) handleEvent(run, name, JSON.parse(data.join("\n")));
      }
    }
    if (!run.ended) setStatus("the server closed the run before it ended", "stopped");
  } catch (e) {
    if (e.name === "AbortError") setStatus("stopped", "stopped");
    else setStatus(`the run failed: ${e}`, "stopped");
  } finally {
    for (const p of run.panels) if (p.dirty) redrawPanel(p);
    fitTrajectory();
    active = null;
    $("run").disabled = false;
    $("stop").disabled = true;
  }
}

// Stop asks the server to end the run: it sends each method's summary so far and keeps the
// trace for download. Before the run has an id (or if the server cannot be asked), the stream
// is closed instead, which cancels the run and keeps nothing.
async function stopRun() {
  const run = active;
  if (!run) return;
  $("stop").disabled = true;
  if (run.id !== undefined) {
    run.stopping = true;
    setStatus(`stopping run ${run.id}…`);
    try {
      const resp = await fetch(`/api/runs/${run.id}/stop`, {
        method: "POST", headers: { "content-type": "application/json" }, body: "{}",
      });
      if (resp.ok || run.ended) return;
    } catch (_) { /* closing the stream below stops it too */ }
    run.stopping = false;
  }
  run.abort.abort();
}

async function showLimits() {
  try {
    const l = await (await fetch("/api/limits")).json();
    $("limits").textContent =
      `caps: ${l.max_steps.toExponential(1)} steps per run, ${l.max_concurrent_runs} runs at once`;
  } catch (_) { /* the header line is only informative */ }
}

async function init() {
  await loadMethods();
  wireFields();
  showLimits();
  await loadScenarios();
  // `?scenario=FILE&methods=a,b&run=1` opens a scenario, ticks methods and starts the run.
  const params = new URLSearchParams(location.search);
  const methods = (params.get("methods") || "").split(",").filter((m) => METHODS.includes(m));
  if (methods.length) {
    for (const m of METHODS) $("m-" + m).checked = methods.includes(m);
    editToml((t) => setKey(t, "controller", "method", tomlString(methods[0])));
  }
  if (params.get("run") === "1") startRun();
}

$("scenario-select").addEventListener("change", (ev) => openScenario(ev.target.value));
$("run").addEventListener("click", startRun);
$("stop").addEventListener("click", stopRun);
$("dl-toml").addEventListener("click", downloadToml);
init();
