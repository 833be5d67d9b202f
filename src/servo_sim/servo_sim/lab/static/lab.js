// servo-sim lab: the page's logic (no framework; uPlot for the plots, served locally).
"use strict";

const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
const HISTORY_OVERLAY = 3;
const PLOTS = [
  { id: "theta", title: "angle θ [rad]", series: ["theta", "theta_ref"], overlay: "theta" },
  { id: "omega", title: "speed ω [rad/s]", series: ["omega", "omega_ref"], overlay: "omega" },
  { id: "voltage", title: "applied voltage u [V]", series: ["voltage"], overlay: "voltage" },
  { id: "signals", title: "controller signals: e, e', s, Ĵ",
    series: ["error", "error_rate", "sliding_surface", "inertia_estimate"] },
];
const LABELS = { theta: "θ", theta_ref: "θ_d (reference)", omega: "ω", omega_ref: "ω_d (reference)",
  voltage: "u", error: "e", error_rate: "e'", sliding_surface: "s", inertia_estimate: "Ĵ" };

const state = { catalog: null, scenario: null, kind: null, gains: {}, invalid: {},
  busy: false, form: 0, current: null, runs: [], plots: {} };

const $ = (id) => document.getElementById(id);

// An element with a class and children (text as text: never parsed as HTML).
function element(tag, className, ...children) {
  const e = document.createElement(tag);
  if (className) e.className = className;
  e.append(...children);
  return e;
}

async function api(path, body) {
  const init = body === undefined ? {} : { method: "POST", body: JSON.stringify(body),
    headers: { "Content-Type": "application/json" } };
  const response = await fetch(path, init);
  const data = await response.json();
  if (!response.ok) throw new Error(data.error || response.statusText);
  return data;
}

function number(text) {
  const t = String(text).trim().toLowerCase();
  if (["inf", "+inf", ".inf", "infinity"].includes(t)) return "inf";
  if (["-inf", "-.inf", "-infinity"].includes(t)) return "-inf";
  return Number(t);
}

function scenarioGains() {
  const c = state.scenario.controllers[0];
  const fields = state.catalog.controllers[state.kind];
  const base = c && c.kind === state.kind ? c.gains : {};
  const out = {};
  for (const f of fields) out[f.name] = f.name in base ? base[f.name] : f.default;
  return out;
}

function changedGains() {
  const c = state.scenario.controllers[0];
  if (!c) return {};
  if (c.kind !== state.kind) return { ...state.gains };
  const out = {};
  for (const [k, v] of Object.entries(state.gains)) if (c.gains[k] !== v) out[k] = v;
  return out;
}

function renderGains() {
  const box = $("gains");
  box.innerHTML = "";
  state.invalid = {};
  state.form += 1;
  if (!state.kind) { box.innerHTML = "<p class='note'>open loop: no controller</p>"; return; }
  for (const f of state.catalog.controllers[state.kind]) {
    const value = state.gains[f.name];
    const div = document.createElement("div");
    div.className = "gain";
    div.dataset.name = f.name;
    const range = f.min !== undefined ? `declared range [${f.min} .. ${f.max}]` : "";
    const text = f.description.replaceAll("``", "");
    div.append(element("div", "", element("span", "name", f.name), " ", element("span", "range", range)),
      element("div", "note", text));
    div.lastChild.title = text;
    const field = document.createElement("input");
    field.type = "text";
    field.name = f.name;
    field.value = value;
    div.appendChild(field);
    if (f.type === "float" && typeof value === "number") {
      const span = Math.abs(value) || 1;
      const lo = f.min !== undefined ? f.min : value - 2 * span;
      const hi = f.min !== undefined ? Math.min(f.max, value + 9 * span) : value + 2 * span;
      const slider = document.createElement("input");
      slider.type = "range";
      slider.min = lo; slider.max = hi; slider.step = (hi - lo) / 200; slider.value = value;
      slider.addEventListener("input", () => { field.value = Number(slider.value); });
      slider.addEventListener("change", () => changeGain(f, field.value, div));
      div.appendChild(slider);
    }
    const msg = document.createElement("div");
    msg.className = "message";
    div.appendChild(msg);
    field.addEventListener("change", () => changeGain(f, field.value, div));
    box.appendChild(div);
  }
}

async function changeGain(f, text, div) {
  const listed = f.type === "tuple" || f.type === "list";  // coefficients: "1, 0.5"
  const value = listed ? String(text).split(",").map(number)
    : f.type === "float" || f.type === "int" ? number(text) : text;
  const msg = div.querySelector(".message");
  const running = state.current && state.current.status === "running" ? state.current.id : null;
  const form = state.form;
  let answer;
  try {
    answer = await api("/api/gain", { kind: state.kind, gains: state.gains, name: f.name,
      value: Number.isNaN(value) || (listed && value.some(Number.isNaN)) ? text : value,
      run_id: running });
  } catch (err) {
    answer = { ok: false, message: err.message };
  }
  if (form !== state.form) return;  // the scenario or controller changed meanwhile
  if (answer.ok) {
    state.gains[f.name] = value;
    if (f.name === "model_file") showController();
    delete state.invalid[f.name];
    div.classList.remove("invalid");
    msg.className = "message ok";
    msg.textContent = running && state.current.mode === "ros" ? answer.message : "";
  } else {
    state.invalid[f.name] = answer.message;
    div.classList.add("invalid");
    msg.className = "message error";
    msg.textContent = answer.message;
  }
  validateForm();
}

// Why Run cannot start now ("" when it can): a refused gain, a bad duration or plant value,
// or an in-process run still going. Called after every change of the form, so the button never
// keeps a reason that no longer holds.
function blockers() {
  const out = [];
  if (state.busy) out.push("a run is going (in-process runs one at a time)");
  const bad = Object.keys(state.invalid);
  if (bad.length) out.push(`refused gain${bad.length > 1 ? "s" : ""}: ${bad.join(", ")}`);
  const duration = Number($("duration").value);
  if (!(Number.isFinite(duration) && duration > 0)) out.push("the duration must be a number > 0");
  const plant = state.scenario ? state.scenario.plant.filter((p) => {
    const input = document.querySelector(`#plant input[name="${p.name}"]`);
    return input && !Number.isFinite(Number(input.value));
  }).map((p) => p.name.replace("model.", "")) : [];
  if (plant.length) out.push(`plant parameter${plant.length > 1 ? "s" : ""} not a number: ${plant.join(", ")}`);
  return out.join("; ");
}

function validateForm() {
  const reason = blockers();
  const button = $("run");
  button.disabled = reason !== "";
  button.title = reason ? `Run is disabled: ${reason}` : "start a run of this scenario";
  $("run-reason").textContent = reason ? `Run is disabled: ${reason}` : "";
  document.body.dataset.runBlocked = reason ? "1" : "0";
}

function renderPlant() {
  const box = $("plant");
  box.innerHTML = "";
  for (const p of state.scenario.plant) {
    const label = document.createElement("label");
    label.title = p.description;
    label.textContent = `${p.name.replace("model.", "")} [${p.unit}]`;
    const input = document.createElement("input");
    input.type = "number"; input.step = "any"; input.name = p.name; input.value = p.value;
    input.addEventListener("input", validateForm);
    label.appendChild(input);
    box.appendChild(label);
  }
}

function plantChanges() {
  const out = {};
  for (const p of state.scenario.plant) {
    const v = Number(document.querySelector(`#plant input[name="${p.name}"]`).value);
    if (v !== p.value) out[p.name] = v;
  }
  return out;
}

function selectScenario(name) {
  state.scenario = state.catalog.scenarios.find((s) => s.name === name);
  $("scenario-description").textContent = state.scenario.description;
  const kinds = $("kind");
  kinds.innerHTML = "";
  const first = state.scenario.controllers[0];
  for (const k of first ? Object.keys(state.catalog.controllers) : []) {
    kinds.add(new Option(k.toUpperCase(), k, false, k === first.kind));
  }
  kinds.disabled = !first;
  state.kind = first ? first.kind : null;
  state.gains = first ? scenarioGains() : {};
  $("duration").value = state.scenario.duration;
  renderGains();
  renderPlant();
  showModel("", state.scenario.model_file);
  showController();
  validateForm();
}

function showModel(prefix, file) {
  const q = `model=${encodeURIComponent(file)}`;
  $(`${prefix}graph`).src = `/api/diagram.png?${q}&view=bond_graph`;
  $(`${prefix}block-diagram`).src = `/api/diagram.png?${q}&view=block_diagram`;
  fetch(`/api/equations?${q}`)
    .then(async (r) => (r.ok ? r.text() : `no equations: ${(await r.json()).error}`))
    .then((t) => { $(`${prefix}equations`).textContent = t; });
}

function showController() {
  // A bond-graph controller is a model too: its pictures beside the plant's.
  const file = state.kind === "bond_graph" ? state.gains.model_file : "";
  $("controller-model").hidden = !file;
  if (file) showModel("controller-", file);
}

function columnData(run, name) {
  const i = run.columns.indexOf(name);
  return i < 0 ? null : run.rows.map((r) => r[i]);
}

function buildPlots(run) {
  const box = $("plots");
  box.innerHTML = "";
  state.plots = {};
  const previous = $("overlay").checked
    ? state.runs.filter((r) => r.id !== run.id && r.status === "done").slice(-HISTORY_OVERLAY) : [];
  for (const plot of PLOTS) {
    const names = plot.series.filter((s) => run.columns.includes(s));
    if (!names.length) continue;
    const div = document.createElement("div");
    div.className = "plot";
    div.id = `plot-${plot.id}`;
    div.innerHTML = `<h3>${plot.title}</h3>`;
    box.appendChild(div);
    const series = [{ label: "t [s]" }];
    names.forEach((s, i) => series.push({ label: `${LABELS[s]} (run ${run.id})`, stroke: COLORS[i],
      width: 1.5, dash: s.endsWith("_ref") ? [6, 4] : undefined, spanGaps: true }));
    const others = plot.overlay ? previous : [];
    others.forEach((r, j) => series.push({ label: `${LABELS[plot.overlay]} (run ${r.id}: ${r.label})`,
      stroke: COLORS[(names.length + j) % COLORS.length], width: 1, spanGaps: true }));
    const opts = { width: Math.max(320, div.clientWidth - 10), height: 220, series,
      scales: { x: { time: false } }, legend: { live: false } };
    const u = new uPlot(opts, [[]].concat(series.slice(1).map(() => [])), div);
    state.plots[plot.id] = { u, names, others };
  }
}

function updatePlots(run) {
  const t = columnData(run, "t");
  for (const plot of Object.values(state.plots)) {
    const own = [t, ...plot.names.map((n) => columnData(run, n))];
    let data = own;
    if (plot.others.length) {
      const tables = [own, ...plot.others.map((r) => [columnData(r, "t"), columnData(r, plotKey(plot))])];
      data = uPlot.join(tables);
    }
    plot.u.setData(data);
  }
}

function plotKey(plot) {
  const p = PLOTS.find((q) => state.plots[q.id] === plot);
  return p.overlay;
}

function renderMetrics(run) {
  const m = run.metrics || {};
  const rows = Object.entries(m).filter(([, v]) => typeof v === "number" || v === null);
  $("metrics").innerHTML = rows.length
    ? "<table id='metrics-table'><tr><th>metric</th><th>value</th></tr>" + rows.map(([k, v]) =>
        `<tr><td style="text-align:left">${k}</td><td>${v === null ? "–" : Number(v).toPrecision(4)}</td></tr>`).join("") + "</table>"
    : "<p class='note'>no metrics</p>";
  $("downloads").innerHTML = `<a id="download-bag" href="/api/runs/${run.id}/bag.zip">download the bag (zip)</a> ·
    <a id="download-csv" href="/api/runs/${run.id}/run.csv">download the CSV</a>`;
}

function renderHistory() {
  $("history").replaceChildren(...state.runs.slice().reverse().map((r) =>
    element("li", "", `run ${r.id}: ${r.label} (${r.mode}) – ${r.status}`)));
}

async function poll(run) {
  const snap = await api(`/api/runs/${run.id}?since=${run.rows.length}`);
  run.rows.push(...snap.rows);
  run.status = snap.status;
  run.mode = snap.mode;
  run.columns = snap.columns;
  if (snap.status === "running") {
    updatePlots(run);
    $("status").textContent = `running (${run.mode}): t = ${run.rows.length ? run.rows[run.rows.length - 1][0].toFixed(3) : 0} s`;
    setTimeout(() => poll(run), 150);
    return;
  }
  if (snap.status === "done") {
    const full = await api(`/api/runs/${run.id}?since=0`);
    run.rows = full.rows;
    run.metrics = full.metrics;
    updatePlots(run);
    renderMetrics(run);
  }
  $("status").textContent = `${snap.status}: ${snap.message}`;
  $("status").className = snap.status === "done" ? "note" : "error";
  if (run === state.current) { state.busy = false; $("stop").hidden = true; }
  validateForm();
  document.body.dataset.runStatus = snap.status;
  renderHistory();
}

async function startRun() {
  const mode = document.querySelector("input[name=mode]:checked").value;
  const label = state.kind
    ? `${state.kind} ${Object.entries(changedGains()).map(([k, v]) => `${k}=${v}`).join(" ")}`.trim()
    : "open loop";
  $("status").className = "note";
  document.body.dataset.runStatus = "starting";
  try {
    const answer = await api("/api/runs", { scenario: state.scenario.name, kind: state.kind,
      gains: changedGains(), plant: plantChanges(), duration: Number($("duration").value), mode, label });
    const run = { id: answer.id, label, mode, status: "running", columns: [], rows: [] };
    const snap = await api(`/api/runs/${run.id}?since=0`);
    run.columns = snap.columns;
    state.runs.push(run);
    state.current = run;
    buildPlots(run);
    renderHistory();
    state.busy = mode === "in-process";
    $("stop").hidden = false;
    validateForm();
    poll(run);
  } catch (err) {
    $("status").textContent = err.message;
    $("status").className = "error";
    document.body.dataset.runStatus = "refused";
  }
}

async function main() {
  state.catalog = await api("/api/catalog");
  const select = $("scenario");
  for (const s of state.catalog.scenarios) select.add(new Option(s.title, s.name));
  select.addEventListener("change", () => selectScenario(select.value));
  $("kind").addEventListener("change", () => {
    state.kind = $("kind").value; state.gains = scenarioGains(); renderGains(); showController();
    validateForm();
  });
  $("run").addEventListener("click", startRun);
  $("stop").addEventListener("click", () => {
    if (state.current) api(`/api/runs/${state.current.id}/stop`, {}).catch(() => {});
  });
  $("duration").addEventListener("input", validateForm);
  selectScenario(select.value);
  document.body.dataset.ready = "1";
}

main();
