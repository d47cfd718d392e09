// The operator's console of `smesc serve --plant`: start the scenario in the editor on a live
// plant picked by its name, watch it (inputs, y and the best y, faults), pause, resume, go to
// the best input, stop to an input; one page holds the control lease, others watch.
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);
  // For tests: the console's state.
  const C = window.smescConsole = {
    plant: null, lease: null, epoch: null, status: null, run: null, source: null,
    data: null, charts: [], pending: null, readOnly: true, ended: false,
    // How often the page is told and draws: status messages received, plot redraws made.
    statusEvents: 0, redraws: 0,
  };
  const COLORS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

  function num(v) {
    if (v === null || v === undefined) return "—";
    if (typeof v !== "number") return String(v);
    if (v === 0) return "0";
    const a = Math.abs(v);
    return a >= 1e5 || a < 1e-3 ? v.toExponential(3) : String(Number(v.toPrecision(4)));
  }
  // Text from a plant or a file, made safe to put into HTML.
  function esc(v) {
    return String(v ?? "").replace(/[&<>"']/g, (c) =>
      ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
  }
  function vec(v) { return v ? `[${v.map(num).join(", ")}]` : "—"; }
  function list(text) {
    const t = text.trim();
    if (!t) return undefined;
    return t.split(",").map((s) => {
      const x = s.trim();
      return x === "" || x === "-" ? null : Number(x);
    });
  }
  function leaseKey(plant) { return `smesc-lease-${plant}`; }

  function strip(text, state) {
    const el = $("c-status");
    el.textContent = text;
    el.dataset.state = state || "";
  }

  async function api(path, body) {
    const init = body === undefined ? {} : {
      method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body),
    };
    const r = await fetch(path, init);
    let data = null;
    try { data = await r.json(); } catch (_) { data = { error: `HTTP ${r.status}` }; }
    return { ok: r.ok, status: r.status, data };
  }

  // ------------------------------------------------------------------------- plots

  function chart(el, title, labels, colors, opts = {}) {
    const series = [{ label: "t (s)" }];
    labels.forEach((l, i) => series.push({
      label: l, stroke: colors[i], width: 1.25, points: { show: false },
      paths: opts.stepped ? uPlot.paths.stepped({ align: 1 }) : undefined,
      value: (u, v) => num(v),
    }));
    const u = new uPlot({
      title, width: Math.max(240, el.clientWidth), height: 150,
      scales: { x: { time: false } },
      axes: [{ size: 30 }, { size: 56, values: (u, vals) => vals.map(num) }],
      legend: { live: true }, series,
    }, [[], ...labels.map(() => [])], el);
    new ResizeObserver(() => {
      const w = Math.max(240, el.clientWidth);
      if (Math.abs(w - u.width) > 2) u.setSize({ width: w, height: u.height });
    }).observe(el);
    return u;
  }

  function makeCharts(hello) {
    for (const el of ["c-chart-x", "c-chart-y", "c-chart-f"]) $(el).innerHTML = "";
    const names = hello.inputs || [];
    C.data = { t: [], y: [], best: [], x: names.map(() => []), faults: [], held: [], nf: 0 };
    C.charts = [
      chart($("c-chart-x"), "inputs", names, names.map((_, i) => COLORS[i % COLORS.length])),
      chart($("c-chart-y"), "y and the best y", ["y", "best y"], ["#d62728", "#ff7f0e"]),
      chart($("c-chart-f"), "faults (count) and held samples", ["faults", "held"],
        ["#b3261e", "#7f7f7f"], { stepped: true }),
    ];
  }

  function append(b) {
    const d = C.data;
    if (!d) return;
    for (let i = 0; i < b.t.length; i++) {
      d.t.push(b.t[i]);
      d.y.push(b.y[i]);
      d.best.push(b.best[i]);
      b.x.forEach((col, j) => d.x[j] && d.x[j].push(col[i]));
      d.nf += b.fault[i];
      d.faults.push(d.nf);
      d.held.push(b.held[i]);
    }
    // A long run: keep every other point past 20000.
    if (d.t.length > 20000) {
      const half = (a) => a.filter((_, i) => i % 2 === 0);
      d.t = half(d.t); d.y = half(d.y); d.best = half(d.best); d.faults = half(d.faults);
      d.held = half(d.held); d.x = d.x.map(half);
    }
    redraw();
  }

  let redrawTimer = null;
  function redraw() {
    if (redrawTimer) return;
    redrawTimer = setTimeout(() => {
      redrawTimer = null;
      const d = C.data;
      if (!d || !C.charts.length) return;
      C.redraws += 1;
      C.charts[0].setData([d.t, ...d.x]);
      C.charts[1].setData([d.t, d.y, d.best]);
      C.charts[2].setData([d.t, d.faults, d.held]);
    }, 100);
  }

  // ------------------------------------------------------------------------- the run

  function showHello(run) {
    const h = run.hello || {};
    const units = h.units || [];
    const rows = (h.inputs || []).map((name, i) => `<tr><td>${esc(name)}</td><td>${esc(units[i])}</td>` +
      `<td id="c-x-${i}">${num((run.status.x || [])[i] ?? h.values[i])}</td>` +
      `<td>${num(h.values[i])}</td><td>${num(h.lower[i])}</td><td>${num(h.upper[i])}</td></tr>`);
    $("c-hello").innerHTML = `<p class="muted">${esc(h.name || "the plant")} at ${esc(h.endpoint)}: ` +
      `run ${run.run}, ${esc(run.scenario)}, ${esc(run.method)}` +
      (run.resumed_at !== null && run.resumed_at !== undefined
        ? `, resumed at step ${run.resumed_at}` : "") +
      `; files in <code>${esc(run.dir)}</code>` +
      (run.archive_id ? ` (in the History as ${esc(run.archive_id)})` : "") + "</p>" +
      `<table class="summary"><tr><td>input</td><td>unit</td><td>now</td><td>at the start</td><td>plant min</td>` +
      `<td>plant max</td></tr>${rows.join("")}</table>`;
  }

  function setButtons() {
    const st = C.status;
    const live = !!(st && !st.stopped && C.run);
    const ctl = live && !C.readOnly;
    $("c-start").disabled = live;
    $("c-pause").disabled = !ctl || st.mode !== "running";
    $("c-resume").disabled = !ctl || st.mode === "running";
    $("c-best").disabled = !ctl || !st.best_x;
    $("c-stop").disabled = !ctl;
    $("c-take").hidden = !(live && C.readOnly);
    $("console").dataset.control = !live ? "none" : C.readOnly ? "read-only" : "control";
  }

  function showStatus(st) {
    C.status = st;
    if (C.lease && C.epoch !== null && st.lease_epoch !== C.epoch) {
      C.readOnly = true;
      C.lease = null;
    }
    (st.x || []).forEach((v, i) => { const el = $(`c-x-${i}`); if (el) el.textContent = num(v); });
    let text;
    if (st.stopped) {
      text = `stopped (${st.stop_reason}): ${st.stop_detail}; the plant was left at ` +
        `${vec(st.stop_inputs)} (stop ${st.stop_status})`;
    } else {
      const mode = st.mode || "starting";
      text = `${mode}: ${st.samples} samples, t = ${num(st.t)} s, y = ${num(st.y)}, best y = ` +
        `${num(st.best_y)} at ${vec(st.best_x)}, x = ${vec(st.x)}; faults ${st.faults_total} ` +
        `(${st.faults_in_a_row} in a row), late ${st.late}, ${st.pacing}` +
        (st.stop_requested ? `; stopping to ${st.stop_requested}` : "");
    }
    if (st.last_fault && !(st.stopped && st.stop_detail === st.last_fault)) {
      text += ` — last fault: ${st.last_fault}`;
    }
    text += C.readOnly && !st.stopped ? " — read-only: another page has the control" : "";
    strip(text, st.stopped ? (["faults", "plant-lost", "write-failed"].includes(st.stop_reason)
      ? "fault" : "stopped") : st.mode);
    setButtons();
  }

  function watch(plant) {
    if (C.source) C.source.close();
    C.ended = false;
    const src = new EventSource(`/api/plants/${encodeURIComponent(plant)}/events`);
    C.source = src;
    src.addEventListener("run", (ev) => {
      const run = JSON.parse(ev.data);
      C.run = run;
      makeCharts(run.hello || {});
      showHello(run);
    });
    src.addEventListener("samples", (ev) => append(JSON.parse(ev.data)));
    src.addEventListener("status", (ev) => { C.statusEvents += 1; showStatus(JSON.parse(ev.data)); });
    src.addEventListener("end", (ev) => {
      const run = JSON.parse(ev.data);
      C.run = run;
      C.ended = true;
      showStatus(run.status);
      const out = run.outcome || {};
      if (out.error) strip(`the run failed: ${out.error}`, "fault");
      src.close();
    });
  }

  async function openPlant(plant) {
    C.plant = plant;
    C.lease = sessionStorage.getItem(leaseKey(plant));
    C.readOnly = !C.lease;
    C.run = null;
    C.status = null;
    $("c-hello").innerHTML = "";
    const r = await api(`/api/plants/${encodeURIComponent(plant)}/run`);
    if (r.ok) {
      C.epoch = C.lease ? Number(sessionStorage.getItem(leaseKey(plant) + "-epoch")) : null;
      if (C.lease && r.data.status.lease_epoch !== C.epoch) { C.lease = null; C.readOnly = true; }
      watch(plant);
    } else {
      strip(`plant ${plant}: no run yet; Start runs the scenario in the editor on it`, "");
      setButtons();
    }
  }

  function keepLease(lease, epoch) {
    C.lease = lease;
    C.epoch = epoch;
    C.readOnly = false;
    sessionStorage.setItem(leaseKey(C.plant), lease);
    sessionStorage.setItem(leaseKey(C.plant) + "-epoch", String(epoch));
  }

  async function start() {
    const body = {
      toml: $("toml").value, file: "scenario.toml",
      on_stop: $("c-on-stop").value,
      sets: $("c-sets").value.split("\n").map((s) => s.trim()).filter(Boolean),
    };
    for (const k of ["lower", "upper", "max_rate"]) {
      const v = list($(`c-${k}`).value);
      if (v) body[k] = v;
    }
    strip(`starting on ${C.plant}: the plant's handshake ...`, "starting");
    const r = await api(`/api/plants/${encodeURIComponent(C.plant)}/start`, body);
    if (!r.ok) {
      strip(`not started: ${r.data.error}`, "fault");
      return;
    }
    keepLease(r.data.lease, 1);
    C.run = r.data;
    watch(C.plant);
  }

  // Resumes run `id` of the archive (a loop run with a checkpoint) on plant `plant`, from the
  // History: the console shows that plant, and this page holds the new run's lease.
  async function resumeRun(id, plant) {
    const sel = $("c-plant");
    if (sel.value !== plant) {
      sel.value = plant;
      await openPlant(plant);
    }
    strip(`resuming run ${id} on ${plant}: the plant's handshake ...`, "starting");
    const r = await api(`/api/plants/${encodeURIComponent(plant)}/resume`, { run: id });
    if (!r.ok) {
      strip(`not resumed: ${r.data.error}`, "fault");
      return r;
    }
    keepLease(r.data.lease, 1);
    C.run = r.data;
    watch(plant);
    return r;
  }
  C.resumeRun = (id, plant) => {
    document.getElementById("tab-run").click();
    confirmThen(`Resume run ${id} on plant ${plant}, from its checkpoint (the inputs ramp in ` +
      "at the rate limits from where the plant is)?", () => resumeRun(id, plant));
  };

  async function act(action, to) {
    const r = await api(`/api/plants/${encodeURIComponent(C.plant)}/control`,
      { lease: C.lease || "", action, to });
    if (!r.ok) strip(`${action} refused: ${r.data.error}`, "fault");
    else showStatus(r.data);
  }

  async function take() {
    const r = await api(`/api/plants/${encodeURIComponent(C.plant)}/lease`, {});
    if (r.ok) keepLease(r.data.lease, r.data.lease_epoch);
    setButtons();
  }

  // Every action is confirmed in the page before it is sent.
  function confirmThen(words, fn) {
    C.pending = fn;
    $("c-confirm-text").textContent = words;
    $("c-confirm").hidden = false;
  }
  function confirmed(yes) {
    $("c-confirm").hidden = true;
    const fn = C.pending;
    C.pending = null;
    if (yes && fn) fn();
  }

  async function init() {
    const r = await api("/api/plants");
    if (!r.ok || !Array.isArray(r.data) || r.data.length === 0) return;
    const sel = $("c-plant");
    for (const p of r.data) {
      const o = document.createElement("option");
      o.value = p.name;
      o.textContent = p.run && !p.run.stopped ? `${p.name} (live: run ${p.run.run})` : p.name;
      sel.appendChild(o);
    }
    $("console").hidden = false;
    sel.addEventListener("change", () => openPlant(sel.value));
    $("c-start").addEventListener("click", () =>
      confirmThen(`Start the scenario in the editor on plant ${C.plant}?`, start));
    $("c-pause").addEventListener("click", () =>
      confirmThen(`Pause plant ${C.plant}: hold its inputs where they are?`, () => act("pause")));
    $("c-resume").addEventListener("click", () =>
      confirmThen(`Resume the controller on plant ${C.plant}?`, () => act("resume")));
    $("c-best").addEventListener("click", () =>
      confirmThen(`Move plant ${C.plant} to the best input ${vec(C.status && C.status.best_x)} ` +
        "at the rate limits, then hold?", () => act("go-to-best")));
    $("c-stop").addEventListener("click", () => {
      const to = $("c-stop-to").value;
      confirmThen(`Stop plant ${C.plant} and leave it at the ${to} input?`, () => act("stop", to));
    });
    $("c-take").addEventListener("click", () =>
      confirmThen(`Take the control of plant ${C.plant} from the page that has it?`, take));
    $("c-yes").addEventListener("click", () => confirmed(true));
    $("c-no").addEventListener("click", () => confirmed(false));
    openPlant(sel.value);
  }

  init();
})();
