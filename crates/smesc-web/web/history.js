// The History view of the smesc serve page: the archive's runs in a table (/api/history), one
// or two opened side by side with their plots drawn from their trace CSV, and their files to
// download; a live plant's run with a checkpoint resumes on a plant of the console.
"use strict";

(() => {
  const byId = (id) => document.getElementById(id);
  const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
    "#7f7f7f", "#bcbd22", "#17becf"];
  // Runs opened side by side, at most two: their ids.
  let opened = [];
  let entries = [];
  // The server's live plants (`/api/plants`), on which a loop run with a checkpoint resumes.
  let plants = [];
  // For tests and the console.
  window.smescHistory = { entries: () => entries, opened: () => opened.slice() };

  // 4 significant digits, as `smesc run` prints a result; "—" for none.
  function num(v) {
    if (v === null || v === undefined) return "—";
    if (v === 0 || !Number.isFinite(v)) return String(v);
    const a = Math.abs(v);
    if (a >= 1e-3 && a < 1e5) return v.toFixed(Math.max(0, 3 - Math.floor(Math.log10(a))));
    return v.toExponential(3).replace("e+", "e");
  }

  function text(tag, content, cls) {
    const el = document.createElement(tag);
    if (content !== undefined && content !== null) el.textContent = content;
    if (cls) el.className = cls;
    return el;
  }

  function link(href, label, download) {
    const a = text("a", label);
    a.href = href;
    if (download) a.setAttribute("download", download);
    return a;
  }

  function show(view) {
    const history = view === "history";
    byId("history").hidden = !history;
    document.querySelector("main").hidden = history;
    byId("tab-run").setAttribute("aria-pressed", String(!history));
    byId("tab-history").setAttribute("aria-pressed", String(history));
    if (history) refresh();
  }

  async function refresh() {
    const status = byId("history-status");
    status.textContent = "loading…";
    let list;
    try {
      const r = await fetch("/api/history");
      list = await r.json();
      if (!r.ok) throw new Error(list.error || r.statusText);
    } catch (e) {
      status.textContent = "cannot list the archive: " + e.message;
      return;
    }
    entries = list.entries;
    try {
      const p = await fetch("/api/plants");
      plants = p.ok ? (await p.json()).map((x) => x.name) : [];
    } catch (_) {
      plants = [];
    }
    const body = byId("history-rows");
    body.innerHTML = "";
    for (const e of entries) body.appendChild(row(e));
    if (list.root === null) {
      status.textContent = "this server keeps no archive (start it with --archive DIR)";
    } else {
      const more = list.left_off > 0 ? `, ${list.left_off} older not listed` : "";
      status.textContent = `${entries.length} run${entries.length === 1 ? "" : "s"} in ` +
        `${list.root}${more}; tick two to see them side by side`;
    }
    document.body.dataset.history = "listed";
  }

  function row(e) {
    const tr = document.createElement("tr");
    tr.id = "history-" + e.id;
    tr.dataset.status = e.status;
    const pick = document.createElement("input");
    pick.type = "checkbox";
    pick.checked = opened.includes(e.id);
    pick.disabled = e.trace === null;
    pick.title = "open beside the other ticked run";
    pick.addEventListener("change", () => toggle(e.id, pick.checked));
    const tdPick = document.createElement("td");
    tdPick.appendChild(pick);
    tr.appendChild(tdPick);
    const plant = e.console_plant && e.plant ? `${e.plant}, on ${e.console_plant}` : (e.plant || e.console_plant);
    const what = plant && e.scenario ? `${e.scenario} (${plant})` : (e.scenario || plant);
    const length = e.samples !== null ? `${e.samples} samples`
      : e.steps !== null ? `${e.steps} steps` : "—";
    const cells = [e.when, what, e.method, e.stop_reason, num(e.best_y), length];
    for (const c of cells) tr.appendChild(text("td", c === null || c === undefined ? "—" : c));
    const status = text("td", e.status, "status-" + e.status);
    if (e.reason) status.appendChild(text("div", e.reason, "reason"));
    if (e.kind === "loop") status.appendChild(text("div", "live plant", "muted"));
    tr.appendChild(status);
    const files = document.createElement("td");
    files.className = "files";
    const base = "/api/history/" + encodeURIComponent(e.id) + "/";
    if (e.trace === "trace.csv") {
      const open = text("button", "open");
      open.type = "button";
      open.addEventListener("click", () => { opened = [e.id]; syncTicks(); draw(); });
      files.appendChild(open);
      files.appendChild(link(base + "trace.csv", "trace.csv", e.id + ".csv"));
    }
    if (e.status !== "running" && !(e.reason || "").startsWith("no summary")) {
      files.appendChild(link(base + "summary.json", "summary.json", e.id + "-summary.json"));
    }
    if (e.has_scenario) files.appendChild(link(base + "scenario.toml", "scenario.toml", e.id + ".toml"));
    if (e.kind === "loop" && e.checkpoint && e.status !== "running" && plants.length > 0 &&
        window.smescConsole && window.smescConsole.resumeRun) {
      const on = document.createElement("select");
      on.className = "resume-plant";
      on.title = "the plant to resume the run on";
      for (const name of plants) on.appendChild(text("option", name));
      if (plants.includes(e.console_plant)) on.value = e.console_plant;
      const resume = text("button", "resume", "resume");
      resume.type = "button";
      resume.title = "continue this run from its checkpoint on the plant chosen, in the console";
      resume.addEventListener("click", () => window.smescConsole.resumeRun(e.id, on.value));
      files.appendChild(on);
      files.appendChild(resume);
    }
    tr.appendChild(files);
    return tr;
  }

  function syncTicks() {
    for (const e of entries) {
      const box = document.querySelector(`#${CSS.escape("history-" + e.id)} input`);
      if (box) box.checked = opened.includes(e.id);
    }
  }

  function toggle(id, on) {
    opened = opened.filter((o) => o !== id);
    if (on) opened.push(id);
    if (opened.length > 2) opened = opened.slice(-2);
    syncTicks();
    draw();
  }

  // The rows of a CSV text (RFC 4180: a field in double quotes may hold commas, quotes doubled
  // and line breaks), each an array of its fields.
  function csvRows(text) {
    const rows = [];
    let row = [], field = "", quoted = false;
    for (let i = 0; i < text.length; i++) {
      const c = text[i];
      if (quoted) {
        if (c === '"' && text[i + 1] === '"') { field += '"'; i++; }
        else if (c === '"') quoted = false;
        else field += c;
      } else if (c === '"') quoted = true;
      else if (c === ",") { row.push(field); field = ""; }
      else if (c === "\n" || c === "\r") {
        if (c === "\r" && text[i + 1] === "\n") i++;
        row.push(field); field = "";
        rows.push(row); row = [];
      } else field += c;
    }
    if (field !== "" || row.length > 0) { row.push(field); rows.push(row); }
    return rows.filter((r) => !(r.length === 1 && r[0] === ""));
  }

  // A trace CSV as columns: { names, cols }, numbers (empty, NaN or text cells as null).
  function parseCsv(csv) {
    const lines = csvRows(csv);
    const names = lines[0];
    const cols = names.map(() => []);
    for (let i = 1; i < lines.length; i++) {
      const cells = lines[i];
      for (let j = 0; j < names.length; j++) {
        const v = Number(cells[j]);
        cols[j].push(cells[j] === undefined || cells[j] === "" || !Number.isFinite(v) ? null : v);
      }
    }
    return { names, cols };
  }

  // At most about this many points a plot: every k-th row, the last one kept.
  const MAX_POINTS = 4000;

  function thin(cols) {
    const n = cols[0].length;
    const k = Math.max(1, Math.ceil(n / MAX_POINTS));
    if (k === 1) return cols;
    return cols.map((c) => c.filter((_, i) => i % k === 0 || i === n - 1));
  }

  function chart(el, title, t, series, labels) {
    const width = Math.max(260, el.clientWidth || 400);
    const plot = new uPlot({
      title,
      width,
      height: 150,
      scales: { x: { time: false } },
      axes: [{ size: 30, label: "t", labelSize: 18 }, { size: 56, values: (u, vals) => vals.map(num) }],
      legend: { live: true },
      series: [{ label: "t" }, ...labels.map((l, i) => ({
        label: l, stroke: COLORS[i % COLORS.length], width: 1.25, points: { show: false },
        value: (u, v) => num(v),
      }))],
    }, [t, ...series], el);
    // The panels share the row: follow the width each is given.
    new ResizeObserver(() => {
      const w = Math.max(260, el.clientWidth);
      if (Math.abs(w - plot.width) > 2) plot.setSize({ width: w, height: plot.height });
    }).observe(el);
    return plot;
  }

  // An empty panel for run `id`, in place before any is drawn so that each chart gets its
  // final width.
  function panel(id) {
    const e = entries.find((x) => x.id === id);
    const div = text("div", null, "panel history-panel");
    div.id = "history-panel-" + id;
    div.appendChild(text("h2", e ? `${e.scenario || "?"} — ${e.method || "?"}` : id));
    div.appendChild(text("p", e ? `${e.when} · ${e.stop_reason || e.status} · best y ${num(e.best_y)}` : "", "muted"));
    byId("history-panels").appendChild(div);
    return div;
  }

  // Draws run `id`'s plots from its trace into `div`.
  async function fill(id, div) {
    let csv;
    try {
      const r = await fetch("/api/history/" + encodeURIComponent(id) + "/trace.csv");
      if (!r.ok) throw new Error((await r.json()).error || r.statusText);
      csv = await r.text();
    } catch (err) {
      div.appendChild(text("p", "cannot read the trace: " + err.message, "error"));
      return;
    }
    const { names, cols } = parseCsv(csv);
    const c = thin(cols);
    const col = (name) => c[names.indexOf(name)];
    const t = col("t");
    const pick = (re) => names.filter((n) => re.test(n));
    const plots = [
      ["y and its reference", ["y", "r"].filter((n) => names.includes(n))],
      ["inputs x", pick(/^x\d+$/)],
      ["rates u", pick(/^u\d+$/)],
      ["signal", pick(/^(phi|sigma|grad_norm|phase)$/)],
    ];
    for (const [title, labels] of plots) {
      if (labels.length === 0) continue;
      const el = text("div", null, "chart");
      div.appendChild(el);
      chart(el, title, t, labels.map(col), labels);
    }
    div.dataset.rows = String(cols[0].length);
    div.dataset.drawn = "true";
  }

  async function draw() {
    const panels = byId("history-panels");
    panels.innerHTML = "";
    const divs = opened.map((id) => [id, panel(id)]);
    for (const [id, div] of divs) await fill(id, div);
    document.body.dataset.historyOpened = String(opened.length);
  }

  document.addEventListener("DOMContentLoaded", () => {
    byId("tab-run").addEventListener("click", () => show("run"));
    byId("tab-history").addEventListener("click", () => show("history"));
    byId("history-refresh").addEventListener("click", refresh);
    if (new URLSearchParams(location.search).get("view") === "history") show("history");
  });
})();
