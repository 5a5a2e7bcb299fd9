// rubble viewer: a hash-routed single page (#/cases, #/submit, #/case/ID, #/compare?ids=A,B, #/sweep/ID).
import { api, API, h, fmt, duration, badge, bar, setBar, METRICS, FINAL_METRICS } from "./api.js";
import { metricPlots, xyPlot, sweepPlot, COLOURS } from "./plots.js";

const app = document.getElementById("app");
let cleanup = [];
const onLeave = (fn) => cleanup.push(fn);

function route() {
  cleanup.forEach((fn) => { try { fn(); } catch (e) { console.error(e); } });
  cleanup = [];
  const [path, qs] = (location.hash.slice(1) || "/cases").split("?");
  const params = new URLSearchParams(qs || "");
  const parts = path.split("/").filter(Boolean);
  document.querySelectorAll("header nav a").forEach((a) => a.classList.toggle("active", a.dataset.nav === parts[0]));
  app.replaceChildren();
  document.title = `rubble · ${parts[0] || "cases"}`;
  const page = { cases: casesPage, submit: submitPage, case: casePage, compare: comparePage, sweep: sweepPage }[parts[0]];
  (page || casesPage)(parts.slice(1), params).catch((e) => app.append(h("p", { class: "error" }, String(e.message || e))));
}
window.addEventListener("hashchange", route);

function every(ms, fn) { const t = setInterval(fn, ms); onLeave(() => clearInterval(t)); }

// ---------------------------------------------------------------------------------------- cases list
// The final metrics the case list shows, and those a sweep's grid can colour by.
const LIST_METRICS = ["z_max_m", "z_min_m", "sum_abs_dz_m", "broken_bonds", "peak_force_x_n"];
const SWEEP_METRICS = [...LIST_METRICS, "fragments", "pile_height_m"];

async function casesPage(_, params) {
  const status = params.get("status") || "", preset = params.get("preset") || "";
  const presets = await api("/presets");
  const sel = (name, values, cur) => h("select", { name, onchange: applyFilters },
    ...values.map(([v, l]) => h("option", { value: v, selected: v === cur }, l)));
  function applyFilters() {
    const q = new URLSearchParams();
    const s = filt.querySelector("[name=status]").value, p = filt.querySelector("[name=preset]").value;
    if (s) q.set("status", s); if (p) q.set("preset", p);
    location.hash = "#/cases" + (q.toString() ? "?" + q : "");
  }
  const filt = h("div", { class: "filters" },
    h("label", {}, "status", sel("status", [["", "any"], ...["queued", "running", "succeeded", "failed", "cancelled"].map((s) => [s, s])], status)),
    h("label", {}, "preset", sel("preset", [["", "any"], ...presets.map((p) => [p.name, p.name])], preset)),
    h("button", { id: "compare-selected", onclick: () => {
      const ids = [...app.querySelectorAll("input.pick:checked")].map((c) => c.value);
      location.hash = "#/compare?ids=" + ids.join(",");
    } }, "Compare selected"),
    h("a", { href: "#/submit" }, "+ new case"),
    h("span", { class: "muted", id: "total" }));
  const tbody = h("tbody");
  app.append(h("h1", {}, "Cases"), filt, h("table", { id: "cases" },
    h("thead", {}, h("tr", {}, h("th", {}, ""), h("th", {}, "case"), h("th", {}, "preset"), h("th", {}, "status"),
      h("th", {}, "progress"), h("th", { class: "num" }, "ETA"),
      ...LIST_METRICS.map((k) => h("th", { class: "num" }, FINAL_METRICS[k] || k)), h("th", {}, "created"))), tbody));
  const checked = new Set();
  async function load() {
    const q = new URLSearchParams({ limit: "100" });
    if (status) q.set("status", status); if (preset) q.set("preset", preset);
    const list = await api("/cases?" + q);
    app.querySelector("#total").textContent = `${list.total} case(s)`;
    app.querySelectorAll("input.pick:checked").forEach((c) => checked.add(c.value));
    tbody.replaceChildren(...list.items.map((c) => {
      const fm = c.final_metrics || {};
      return h("tr", { "data-id": c.id, "data-status": c.status },
        h("td", {}, h("input", { type: "checkbox", class: "pick", value: c.id, checked: checked.has(c.id),
          onchange: (e) => { if (!e.target.checked) checked.delete(c.id); } })),
        h("td", {}, h("a", { href: `#/case/${c.id}` }, c.name), h("div", { class: "muted" }, c.id)),
        h("td", {}, c.preset || "–"), h("td", {}, badge(c.status)),
        h("td", {}, bar(c.status === "succeeded" ? 1 : c.progress.fraction), " ",
          h("span", { class: "muted" }, `${Math.round(100 * (c.status === "succeeded" ? 1 : c.progress.fraction))} %`)),
        h("td", { class: "num" }, c.status === "running" ? duration(c.progress.eta_s) : "–"),
        ...LIST_METRICS.map((k) => h("td", { class: "num" }, fmt(fm[k]))),
        h("td", { class: "muted" }, new Date(c.created_at).toLocaleString()));
    }));
  }
  await load();
  every(2000, load);
}

function presetSummary(sp) {
  const upper = sp.cone.upper_slope_deg ? `/${sp.cone.upper_slope_deg}°` : "";
  return `${sp.bonds.enabled ? "bonded" : "unbonded"}, ${sp.sheet.thickness_m} m × ${sp.sheet.layers} layer(s), ` +
    `${sp.sheet.length_m}×${sp.sheet.width_m} m, cone ${sp.cone.slope_deg}°${upper} at ${sp.motion.cone_speed_m_s} m/s, ${sp.numerics.duration_s} s`;
}

// ---------------------------------------------------------------------------------------- submit
// What an engineer sets first; the rest of the spec is under "advanced".
const BASIC_FIELDS = ["sheet.length_m", "sheet.width_m", "sheet.thickness_m", "sheet.layers", "bonds.enabled",
  "bonds.sigma_max_pa", "bonds.tau_max_pa", "cone.slope_deg", "motion.cone_speed_m_s", "numerics.duration_s", "numerics.dt_s"];
// The spec's fields carry their SI unit in their name's suffix (engine/spec.py).
const UNITS = [["_kg_m3", "kg/m³"], ["_m_s", "m/s"], ["_pa_s", "Pa·s"], ["_pa_m", "Pa/m"], ["_pa", "Pa"], ["_deg", "°"],
  ["_wall_s", "s of wall time"], ["_m", "m"], ["_s", "s"], ["_d", "particle diameters"]];
function unitOf(key) { const u = UNITS.find(([suf]) => key.endsWith(suf)); return u ? u[1] : ""; }
function labelOf(key) { const u = UNITS.find(([suf]) => key.endsWith(suf)); return (u ? key.slice(0, -u[0].length) : key).replaceAll("_", " "); }
// The JSON Schema of a dotted path (through $ref and anyOf-with-a-$ref, as pydantic writes them).
function schemaAt(schema, path) {
  let node = schema;
  const deref = (n) => {
    if (n && n.$ref) return schema.$defs[n.$ref.split("/").pop()];
    const ref = n && (n.anyOf || n.allOf || []).find((a) => a.$ref);
    return ref ? schema.$defs[ref.$ref.split("/").pop()] : n;
  };
  for (const k of path.split(".")) { node = deref(node); node = node && node.properties && node.properties[k]; }
  return node;
}
async function submitPage(_, params) {
  const [presets, schema] = await Promise.all([api("/presets"), api("/spec-schema")]);
  let base = null, baseKind = "preset", basePreset = params.get("preset") || "T61";
  const form = h("div", { class: "fields", id: "fields" });
  const report = h("div", { class: "card report", id: "report" }, h("span", { class: "muted" }, "Validating…"));
  const nameIn = h("input", { type: "text", name: "name", placeholder: "(the preset's name)", size: 30 });
  // the reference's cases and the field cases (calibrated field strength) in groups of their own
  const option = (p) => h("option", { value: p.name, selected: p.name === basePreset }, `${p.name} — ${p.description || presetSummary(p.spec)}`);
  const group = (kind, label) => h("optgroup", { label, "data-kind": kind }, ...presets.filter((p) => (p.kind || "reference") === kind).map(option));
  const presetSel = h("select", { name: "preset", onchange: () => usePreset(presetSel.value) },
    group("reference", "Reference cases (Table 2, the reference's protocol)"),
    group("field", "Field cases (Confederation Bridge cone, calibrated strength; docs/loads.md)"));
  const specText = h("textarea", { name: "spec-json", rows: 4, cols: 60, placeholder: "…or paste a whole spec (JSON) and press Load" });
  const submitBtn = h("button", { class: "primary", id: "submit", onclick: submit }, "Queue the case");
  const result = h("div", { id: "submit-result" });
  document.body.append(h("datalist", { id: "auto-choice" }, h("option", { value: "auto" })));
  let lastEstimate = null;
  app.append(h("h1", {}, "Submit a case"),
    h("div", { class: "card row" }, h("label", {}, "preset", presetSel), h("label", {}, "name", nameIn)),
    h("div", { class: "card row" }, specText, h("button", { id: "load-spec", onclick: loadSpec }, "Load spec")),
    h("div", { class: "grid2", style: { gridTemplateColumns: "minmax(0,2fr) minmax(0,1fr)" } }, form,
      h("div", {}, report, h("div", { class: "row" }, submitBtn), result)));

  function usePreset(name) {
    baseKind = "preset"; basePreset = name;
    base = presets.find((p) => p.name === name).spec;
    renderFields(base);
  }
  function loadSpec() {
    try { base = JSON.parse(specText.value); } catch (e) { result.replaceChildren(h("p", { class: "error" }, "not JSON: " + e.message)); return; }
    baseKind = "spec"; renderFields(base);
  }
  // The form: the fields an engineer sets first, then every other one under "advanced", each with its
  // unit and its description from the spec's JSON Schema; fixed choices as dropdowns.
  function renderFields(spec) {
    form.replaceChildren();
    const basic = h("fieldset", { id: "basic" }, h("legend", {}, "basic"));
    for (const path of BASIC_FIELDS) {
      const v = getPath(spec, path);
      if (v !== undefined) basic.append(field(path, v));
    }
    const inner = h("div", { class: "fieldsets" });
    const advanced = h("details", { id: "advanced" }, h("summary", {}, "advanced: every other field"), inner);
    function fieldset(title, vals, prefix) {
      const fs = h("fieldset", {}, h("legend", {}, title));
      for (const [k, v] of Object.entries(vals)) {
        const path = `${prefix}.${k}`;
        if (v && typeof v === "object" && !Array.isArray(v)) { fs.append(fieldset(k, v, path)); continue; }
        if (!BASIC_FIELDS.includes(path)) fs.append(field(path, v));
      }
      return fs;
    }
    for (const [section, vals] of Object.entries(spec)) {
      if (!vals || typeof vals !== "object" || Array.isArray(vals)) continue;
      inner.append(fieldset(section, vals, section));
    }
    form.append(basic, advanced);
    validate();
  }
  function field(path, v) {
    const sch = schemaAt(schema, path) || {};
    const choices = sch.enum || (sch.const !== undefined ? [sch.const] : null);
    const key = path.split(".").pop();
    let input;
    if (typeof v === "boolean") input = h("input", { type: "checkbox", checked: v, "data-path": path, "data-kind": "bool", onchange: changed });
    else if (choices) {
      input = h("select", { "data-path": path, "data-kind": "string", onchange: changed, disabled: choices.length < 2 },
        ...choices.map((c) => h("option", { value: c, selected: c === v }, c)));
    } else {
      const auto = (sch.anyOf || []).some((a) => a.const === "auto");
      input = h("input", { type: "text", value: v === null ? "" : String(v), placeholder: v === null ? "(none)" : "",
        list: auto ? "auto-choice" : null, "data-path": path, "data-kind": typeof v === "number" || v === null ? "number" : "string", oninput: changed });
    }
    const unit = unitOf(key);
    return h("div", { class: "field", "data-field": path, title: sch.description || "" },
      h("label", { for: path }, labelOf(key), unit ? h("span", { class: "unit" }, ` (${unit})`) : null), input,
      h("span", { class: "msg" }), sch.description ? h("small", { class: "help" }, sch.description) : null);
  }
  const getPath = (obj, path) => path.split(".").reduce((o, k) => (o == null ? undefined : o[k]), obj);
  function setPath(obj, path, v) {
    const keys = path.split("."), last = keys.pop();
    keys.reduce((o, k) => o[k], obj)[last] = v;
  }
  function values() {
    const spec = structuredClone(base), overrides = {};
    for (const inp of form.querySelectorAll("input[data-path], select[data-path]")) {
      const path = inp.dataset.path;
      let v;
      if (inp.dataset.kind === "bool") v = inp.checked;
      else if (inp.dataset.kind === "number") v = inp.value.trim() === "" ? null : (isNaN(Number(inp.value)) ? inp.value : Number(inp.value));
      else v = inp.value;
      const changedV = JSON.stringify(v) !== JSON.stringify(getPath(base, path));
      inp.closest(".field").classList.toggle("changed", changedV);
      if (changedV) overrides[path] = v;
      setPath(spec, path, v);
    }
    return { spec, overrides };
  }
  function body() {
    const { spec, overrides } = values();
    const b = baseKind === "preset" ? { preset: basePreset, overrides } : { spec };
    if (nameIn.value.trim()) b.name = nameIn.value.trim();
    return b;
  }
  let timer = null;
  function changed() { clearTimeout(timer); timer = setTimeout(validate, 300); }
  let seq = 0;
  async function validate() {
    const my = ++seq;
    let rep;
    try { rep = await api("/cases:validate", { json: body() }); }
    catch (e) { rep = { valid: false, errors: (e.body && e.body.errors || [{ field: "(request)", message: e.message }]).map((x) => ({ ...x, severity: "error" })), warnings: [] }; }
    if (my !== seq) return;
    form.querySelectorAll(".field").forEach((f) => { f.classList.remove("err", "warn"); f.querySelector(".msg").textContent = ""; });
    const unplaced = [];
    for (const is of [...rep.errors, ...rep.warnings]) {
      const field = is.field.replace(/^spec\./, "").replace(/^overrides\./, "");
      const f = form.querySelector(`.field[data-field="${CSS.escape(field)}"]`);
      if (f) { f.classList.add(is.severity === "error" ? "err" : "warn"); f.querySelector(".msg").textContent = is.message; }
      else unplaced.push(is);
    }
    const adv = form.querySelector("#advanced");
    if (adv && adv.querySelector(".field.err")) adv.open = true; // an error must not hide in a closed group
    // the last estimate stays in view while a field is invalid, marked as such
    const est = rep.estimate || lastEstimate;
    if (rep.estimate) lastEstimate = rep.estimate;
    report.replaceChildren(...[
      h("h2", { style: { marginTop: 0 } }, rep.valid ? "✓ valid" : "✗ invalid"),
      ...unplaced.map((is) => h("div", { class: is.severity === "error" ? "err" : "warn" }, `${is.field}: ${is.message}`)),
      rep.warnings.length ? h("div", { class: "warn" }, `${rep.warnings.length} warning(s)`) : null,
      rep.errors.length ? h("div", { class: "err" }, `${rep.errors.length} error(s)`) : null,
      est ? h("div", { id: "estimate" }, h("h2", {}, "Cost estimate"),
        rep.estimate ? null : h("p", { class: "muted", id: "estimate-stale" }, "from the last valid values"), h("dl", { class: "kv" },
        h("dt", {}, "particles"), h("dd", {}, fmt(est.particles)), h("dt", {}, "bonds"), h("dd", {}, fmt(est.bonds)),
        h("dt", {}, "steps"), h("dd", {}, fmt(est.steps)), h("dt", {}, "ranks"), h("dd", {}, est.ranks),
        h("dt", {}, "particle-steps"), h("dd", {}, fmt(est.particle_steps)),
        h("dt", {}, "estimated wall time"), h("dd", { "data-wall": est.wall_s }, duration(est.wall_s)),
        h("dt", {}, "time limit"), h("dd", {}, duration(est.time_limit_s)))) : null,
      rep.derived && rep.derived.dt_bounds_s ? timestepTable(rep.derived) : null,
      rep.derived ? h("details", {}, h("summary", {}, "derived values"),
        h("dl", { class: "kv" }, ...Object.entries(rep.derived).flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, typeof v === "object" ? JSON.stringify(v) : fmt(v, 4))]))) : null,
    ].filter(Boolean));
    submitBtn.disabled = !rep.valid;
  }
  async function submit() {
    submitBtn.disabled = true;
    try {
      const c = await api("/cases", { json: body() });
      result.replaceChildren(h("p", {}, c.cached ? "An identical case exists: " : "Queued: ", h("a", { href: `#/case/${c.id}` }, c.id)));
      location.hash = `#/case/${c.id}`;
    } catch (e) {
      result.replaceChildren(h("p", { class: "error" }, e.message));
      submitBtn.disabled = false;
    }
  }
  usePreset(presets.some((p) => p.name === basePreset) ? basePreset : presets[0].name);
}

// ---------------------------------------------------------------------------------------- case page
async function casePage([id]) {
  let c = await api(`/cases/${id}`);
  document.title = `rubble · ${c.name}`; // the case's own name, whatever preset it started from
  const head = h("div", { class: "card", id: "case-head" });
  const plots = h("div", { class: "plots", id: "plots" }, h("p", { class: "muted" }, "Plots appear when the case has succeeded."));
  const log = h("pre", { class: "log", id: "log" }, "…");
  const previews = h("div", { class: "card preview", id: "previews" });
  const view = h("div", { class: "card", id: "view" }, h("p", { class: "muted" }, "The 3D view appears when the case has succeeded."));
  const downloads = h("div", { class: "card", id: "downloads" });
  const analysis = h("div", { class: "card", id: "analysis" }, h("p", { class: "muted" }, "Loads and pile geometry appear when the case has succeeded."));
  app.append(h("h1", {}, `Case ${c.name} `, h("span", { class: "muted" }, id)), head,
    h("h2", {}, "Metrics"), plots, h("h2", {}, "Ice loads, pile and events"), analysis, h("h2", {}, "3D view"), view,
    h("h2", {}, "Previews"), previews, h("h2", {}, "Log (tail)"), log, h("h2", {}, "Downloads"), downloads);
  const bigBar = bar(0, true);
  function renderHead() {
    const p = c.progress, frac = c.status === "succeeded" ? 1 : p.fraction;
    setBar(bigBar, frac);
    head.replaceChildren(
      h("div", { class: "row" }, badge(c.status), h("span", { id: "pct" }, `${Math.round(100 * frac)} %`),
        c.status === "running" ? h("span", {}, `ETA ${duration(p.eta_s)}`) : null,
        ["queued", "running"].includes(c.status) ? h("button", { onclick: async () => { c = await api(`/cases/${id}/cancel`, { method: "POST" }); renderHead(); } }, "Cancel") : null,
        h("a", { href: `#/compare?ids=${id}` }, "compare…")),
      h("div", { style: { margin: "8px 0" } }, bigBar),
      h("dl", { class: "kv" },
        h("dt", {}, "preset"), h("dd", {}, c.preset || "–"),
        h("dt", {}, "simulated"), h("dd", {}, `${fmt(p.sim_time_s)} s of ${fmt(c.spec?.numerics?.duration_s ?? (p.total_steps * (c.spec?.numerics?.dt_s || 0)))} s (step ${fmt(p.step)} / ${fmt(p.total_steps)})`),
        h("dt", {}, "wall"), h("dd", {}, duration(p.wall_s)),
        h("dt", {}, "estimate"), h("dd", {}, c.estimate ? `${fmt(c.estimate.particles)} particles, ${fmt(c.estimate.bonds)} bonds, ~${duration(c.estimate.wall_s)}` : "–"),
        h("dt", {}, "worker"), h("dd", {}, c.worker || "–"),
        h("dt", {}, "attempts"), h("dd", {}, c.attempts),
        c.error ? [h("dt", {}, "error"), h("dd", { class: "error" }, c.error)] : null,
        c.note ? [h("dt", {}, "note"), h("dd", {}, c.note)] : null,
        c.final_metrics ? [h("dt", {}, "final"), h("dd", { id: "final-metrics" }, Object.entries(c.final_metrics).map(([k, v]) => `${FINAL_METRICS[k] || k}: ${fmt(v)}`).join(" · "))] : null));
  }
  renderHead();
  function placeholders() {
    if (!["failed", "cancelled"].includes(c.status)) return;
    const why = `No metrics: the case ${c.status}${c.error ? " (" + c.error + ")" : ""}; its folder's files are below.`;
    plots.replaceChildren(h("p", { class: "muted" }, why));
    view.replaceChildren(h("p", { class: "muted" }, "No 3D view: results.h5 is written when a case succeeds."));
  }
  placeholders();
  let loaded = false;
  async function onDone() {
    if (loaded || c.status !== "succeeded") return;
    loaded = true;
    const m = await api(`/cases/${id}/metrics`);
    metricPlots(plots, [{ label: c.name, metrics: m }]);
    showAnalysis(analysis, await api(`/cases/${id}/analysis`));
    await show3d(view, id);
  }
  async function refreshFiles() {
    try {
      const r = await fetch(`${API}/cases/${id}/artifacts/log`, { headers: { Range: "bytes=-6000" } });
      log.textContent = r.ok ? (await r.text()).split("\n").slice(-40).join("\n") : "(no log yet)";
      log.scrollTop = log.scrollHeight;
    } catch { log.textContent = "(no log yet)"; }
    const [arts, prevs] = await Promise.all([api(`/cases/${id}/artifacts`), api(`/cases/${id}/previews`).catch(() => ({ items: [] }))]).then(([a, p]) => [a.items, p.items]);
    const rendered = arts.some((a) => a.name === "render.json");
    downloads.replaceChildren(h("ul", { id: "download-list" },
      c.status === "succeeded" ? h("li", {}, h("a", { href: `${API}/cases/${id}/metrics?format=csv` }, "metrics.csv"), h("span", { class: "muted" }, " — the metric series as CSV, with units")) : null,
      rendered ? h("li", {}, h("a", { href: `${API}/cases/${id}/artifacts/vtk.zip`, download: "vtk.zip", id: "vtk-zip" }, "vtk.zip"), h("span", { class: "muted" }, " — particles, bonds and the cone per frame for ParaView (open particles.pvd)")) : null,
      ...arts.map((a) => h("li", {}, h("a", { href: a.href, download: a.name }, a.name), h("span", { class: "muted" }, ` ${fmt(a.size)} B${a.description ? " — " + a.description : ""}`))),
      prevs.length ? h("li", {}, `previews/: ${prevs.length} image(s) — `, ...prevs.filter((a) => !/\d+\.png$/i.test(a.name)).map((a) => h("a", { href: a.href, download: a.name, style: { marginRight: "8px" } }, a.name))) : null));
    showPreviews(previews, [...prevs, ...arts].filter((a) => /\.(png|gif|jpe?g|webp)$/i.test(a.name)));
  }
  // live: server-sent events, polling as a fallback
  if (!["succeeded", "failed", "cancelled"].includes(c.status)) {
    const es = new EventSource(`${API}/cases/${id}/events`);
    onLeave(() => es.close());
    const onEvent = (e) => { c = { ...c, ...JSON.parse(e.data), spec: c.spec }; renderHead(); };
    es.addEventListener("progress", onEvent);
    es.addEventListener("end", (e) => { onEvent(e); es.close(); placeholders(); refreshFiles(); onDone(); });
    es.onerror = () => { es.close(); every(2000, async () => { c = await api(`/cases/${id}`); renderHead(); onDone(); }); };
    every(3000, refreshFiles);
  }
  await refreshFiles();
  await onDone();
}

// Loads on the cone (simulated statistics beside ISO 19906 and Ralston), the pile's height profile around
// the cone, ride-up and porosity over time, the fragment sizes and the formation events (GET /analysis).
function showAnalysis(el, an) {
  const parts = [];
  const L = an.loads || {};
  // one row per series; u: the unit suffix of its keys (mean_n, peak_1s_m3, ...)
  const row = (name, s, u) => h("tr", {}, h("td", {}, name), ...["mean", "peak", "peak_1s", "std"].map((k) => h("td", {}, fmt(s?.[`${k}_${u}`]))),
    h("td", {}, fmt(s?.dominant_frequency_hz)));
  const analytic = Object.values(L.analytic || {});
  parts.push(h("table", { class: "bounds", id: "loads-table" },
    h("thead", {}, h("tr", {}, ...["from first contact", "mean", "peak", "peak of the 1 s mean", "std", "dominant frequency, Hz"].map((t) => h("th", {}, t)))),
    h("tbody", {}, row("horizontal load, N (simulated)", L.horizontal, "n"), row("vertical load, N (simulated)", L.vertical, "n"),
      row("ride-up height, m", L.ride_up, "m"), row("rubble volume (solid), m³", L.rubble_volume, "m3"),
      ...analytic.map((a) => h("tr", { class: "analytic" }, h("td", {}, `horizontal load, N, ${a.method}`), h("td", {}, "–"), h("td", {}, fmt(a.horizontal_n)), h("td", {}, "–"), h("td", {}, "–"), h("td", {}, "–"))))));
  parts.push(h("p", { class: "muted" }, `From the first contact at ${fmt(L.first_contact_s)} s.` +
    (analytic.length ? ` Analytic loads with rubble height ${fmt(analytic[0].rubble_height_m)} m.` : " Give analysis.flexural_strength_pa for the ISO 19906 and Ralston loads.")));
  const P = an.pile || {};
  const plotsEl = h("div", { class: "plots" });
  parts.push(plotsEl);
  el.replaceChildren(...parts);
  if (P.sector_deg) {
    // centred on the direction of travel (0 deg: ahead of the cone, ±180: behind it); no line across
    // sectors without ice
    const around = P.sector_deg.map((a, i) => [((a + 180) % 360) - 180, P.height_profile_last[i]]).sort((a, b) => a[0] - b[0]);
    xyPlot(plotsEl, { id: "pile-profile", title: "pile height around the cone, last frame (m)",
      xlabel: "angle from the direction of travel (deg; 0 = ahead)", gaps: true,
      x: around.map((p) => p[0]), series: [{ label: "height (m)", values: around.map((p) => p[1]) }] });
    xyPlot(plotsEl, { id: "ride-up", title: "ride-up on the cone (m)", xlabel: "time (s)",
      x: P.time_s, series: [{ label: "ride-up (m)", values: P.ride_up }],
      empty: "no ice on the cone's face yet" });
    xyPlot(plotsEl, { id: "porosity", title: "porosity of the pile (–)", xlabel: "time (s)",
      x: P.time_s, series: [{ label: "porosity", values: P.porosity }],
      empty: "no pile yet: porosity is measured once ice has piled against the cone" });
  }
  const S = an.slabs || {};
  if (S.size_bins) {
    el.append(h("p", { id: "fragment-sizes" }, "Fragments by size (last frame): ",
      ...S.size_bins.map((b, i) => h("span", { style: { marginRight: "10px" } }, `${b}${i + 1 < S.size_bins.length ? "–" + (S.size_bins[i + 1] - 1) : "+"}: ${S.size_distribution_last[i]}`))));
  }
  const ev = an.events || [];
  el.append(h("div", { id: "events" }, h("strong", {}, `Formation events (${ev.length})`),
    ev.length ? h("ul", {}, ...ev.map((e) => h("li", {}, `${fmt(e.time_s)} s — ${e.kind}: ${fmt(e.value)} (${e.detail})`)))
      : h("p", { class: "muted" }, "No rotation, sliding or collapse event detected.")));
}

// Preview images: the renderer's previews/ folder (GET /previews) and any image at the top of the case
// folder (GET /artifacts). Numbered files (oblique_height_0003.png) form series with a frame slider;
// the rest (contact_sheet.png, timelapse.gif) are shown as they are.
function showPreviews(el, images) {
  const key = images.map((a) => a.href + a.etag).join();
  if (el.dataset.key === key) return;
  el.dataset.key = key;
  if (!images.length) { el.replaceChildren(h("p", { class: "muted", id: "no-previews" }, "No preview images in the case folder (yet).")); return; }
  const series = new Map(), stills = [];
  for (const a of images) {
    const m = a.name.match(/^(.*?)[_-]?(\d+)\.(png|jpe?g|webp)$/i);
    if (m) { const k = m[1] || "frame"; if (!series.has(k)) series.set(k, []); series.get(k).push({ ...a, k: +m[2] }); }
    else stills.push(a);
  }
  for (const list of series.values()) list.sort((a, b) => a.k - b.k);
  const parts = [];
  if (series.size) {
    const rank = (n) => (n.startsWith("oblique") ? 0 : n.startsWith("bonds") ? 2 : 1);
    const names = [...series.keys()].sort((a, b) => rank(a) - rank(b) || a.localeCompare(b));
    const pick = h("select", { id: "preview-series", onchange: () => { slider.max = series.get(pick.value).length - 1; slider.value = Math.min(+slider.value, +slider.max); showOne(); } },
      ...names.map((n) => h("option", { value: n }, n)));
    const img = h("img", { id: "preview-img" });
    const label = h("span", { class: "muted" });
    const last = series.get(names[0]).length - 1; // open on the last frame, as the 3D view
    const slider = h("input", { type: "range", id: "preview-slider", min: 0, max: last, value: last, oninput: () => showOne() });
    function showOne() { const a = series.get(pick.value)[+slider.value]; img.src = a.href; img.alt = a.name; label.textContent = a.name; }
    parts.push(h("div", { class: "row", style: { marginBottom: "6px" } }, names.length > 1 ? pick : null, "frame", slider, label), img);
    showOne();
  }
  if (stills.length) parts.push(h("div", { class: "row", style: { marginTop: "8px", alignItems: "flex-start" } },
    ...stills.map((a) => h("figure", { style: { margin: 0, maxWidth: "48%" } }, h("a", { href: a.href, target: "_blank" }, h("img", { src: a.href, alt: a.name, class: "still" })), h("figcaption", { class: "muted" }, a.name)))));
  el.replaceChildren(...parts);
}

async function show3d(el, id) {
  const list = await api(`/cases/${id}/frames`);
  if (!list.count) { el.replaceChildren(h("p", { class: "muted" }, "No frames.")); return; }
  const { FrameView } = await import("./view3d.js");
  const canvas = h("canvas", { id: "view3d" });
  const info = h("span", { class: "muted", id: "frame-info" });
  const slider = h("input", { type: "range", id: "frame-slider", min: 0, max: list.count - 1, value: list.count - 1, oninput: load });
  const mode = h("select", { id: "colour-mode", onchange: load },
    h("option", { value: "height" }, "colour: height"), h("option", { value: "fragment" }, "colour: fragment"),
    h("option", { value: "bonds" }, "colour: intact bonds"));
  const legend = h("div", { class: "legend3d", id: "legend3d" });
  el.replaceChildren(h("div", { class: "row", style: { marginBottom: "6px" } }, "frame", slider, info, mode,
    h("span", { class: "muted" }, "drag to orbit, wheel to zoom")), canvas, legend);
  const fv = new FrameView(canvas);
  window.rubbleView = fv;
  const cache = new Map();
  const frame = async (k) => { if (!cache.has(k)) cache.set(k, await api(`/cases/${id}/frames/${k}`)); return cache.get(k); };
  // the bonds colour's top: the most bonds a particle had at the start (6 in one layer, 12 in several)
  const maxBonds = Math.max(1, ...(await frame(0)).bond_count);
  let seq = 0;
  async function load() {
    const k = +slider.value, my = ++seq;
    const fr = await frame(k);
    if (my !== seq) return;
    const r = fv.show(fr, mode.value, maxBonds);
    info.textContent = `t = ${fmt(fr.time_s)} s · ${fr.particles} particles · ${fr.fragments} fragments · z ${fmt(r.zmin)}…${fmt(r.zmax)} m`;
    canvas.dataset.frame = String(k);
    legend.replaceChildren(...legend3d(mode.value, r, fr));
  }
  await load();
}

// The 3D view's legend: what the colours mean, with units, and how long the white ruler is.
function legend3d(mode, r, fr) {
  const hsl = (hues) => `linear-gradient(to right, ${hues.map((x) => `hsl(${x}, 80%, 50%)`).join(", ")})`;
  const ramp = (hues, lo, hi, what) => [h("span", {}, lo), h("span", { class: "ramp", style: { background: hsl(hues) } }), h("span", {}, hi), h("span", { class: "muted" }, what)];
  const parts = mode === "height" ? ramp([238, 178, 119, 59, 0], `${fmt(r.zmin)} m`, `${fmt(r.zmax)} m`, "height of the particle centres above the waterline")
    : mode === "bonds" ? ramp([0, 56, 112, 168, 223], "0", String(r.maxBonds), `intact bonds per particle (of ${r.maxBonds} in the intact sheet)`)
      : [h("span", { class: "muted" }, `${fr.fragments} fragments, one colour each (10 colours, repeated)`)];
  return [...parts, h("span", { class: "scale" }, `white ruler: ${fmt(r.scale_m)} m`)];
}

// ---------------------------------------------------------------------------------------- compare
async function comparePage(_, params) {
  const ids = (params.get("ids") || "").split(",").filter(Boolean);
  const done = await api("/cases?status=succeeded&limit=200");
  const picker = h("div", { class: "card" }, h("p", { class: "muted" }, "Pick succeeded cases to overlay (e.g. T52 vs T61, T56 vs T65):"),
    h("div", { class: "row" }, ...done.items.map((c) => h("label", {}, h("input", { type: "checkbox", class: "cmp", value: c.id, checked: ids.includes(c.id) }), `${c.name} (${c.preset || c.id.slice(0, 6)})`))),
    h("div", { style: { marginTop: "8px" } }, h("button", { class: "primary", id: "compare-go", onclick: () => {
      location.hash = "#/compare?ids=" + [...picker.querySelectorAll("input.cmp:checked")].map((c) => c.value).join(",");
    } }, "Overlay")));
  // the reference's pairs (Figures 3-5): the newest succeeded case of each preset
  const newest = (preset) => done.items.find((c) => c.preset === preset);
  const pairs = [["T52", "T61"], ["T56", "T65"], ["T53", "T62"], ["T61", "T70"]];
  picker.append(h("div", { class: "row", style: { marginTop: "8px" } }, h("span", { class: "muted" }, "reference pairs:"),
    ...pairs.map(([a, b]) => h("button", { disabled: !(newest(a) && newest(b)), title: newest(a) && newest(b) ? "" : "run both presets first",
      onclick: () => { location.hash = `#/compare?ids=${newest(a).id},${newest(b).id}`; } }, `${a} vs ${b}`))));
  const plots = h("div", { class: "plots", id: "plots" });
  const legend = h("div", { class: "row", id: "legend" });
  const diffs = h("div", { class: "card", id: "spec-diff" });
  app.append(h("h1", {}, "Compare cases"), picker, legend, h("h2", {}, "How their specs differ"), diffs, plots);
  if (!ids.length) return;
  const cases = await Promise.all(ids.map(async (cid) => {
    const c = await api(`/cases/${cid}`);
    const metrics = await api(`/cases/${cid}/metrics`);
    return { label: `${c.name}${c.preset && c.preset !== c.name ? " (" + c.preset + ")" : ""} ${cid.slice(0, 6)}`, metrics, id: cid, spec: c.spec };
  }));
  legend.replaceChildren(...cases.map((c, i) => h("span", {}, h("span", { class: "legend-swatch", style: { background: COLOURS[i % COLOURS.length] } }), h("a", { href: `#/case/${c.id}` }, c.label))));
  diffs.replaceChildren(specDiff(cases));
  metricPlots(plots, cases);
}

// The fields whose values differ between the cases' specs, side by side (the name aside).
function specDiff(cases) {
  const flat = (o, pre = "", out = {}) => {
    for (const [k, v] of Object.entries(o || {})) {
      if (v && typeof v === "object" && !Array.isArray(v)) flat(v, `${pre}${k}.`, out); else out[`${pre}${k}`] = v;
    }
    return out;
  };
  const specs = cases.map((c) => flat(c.spec));
  const paths = [...new Set(specs.flatMap((f) => Object.keys(f)))].filter((p) => p !== "name")
    .filter((p) => new Set(specs.map((f) => JSON.stringify(f[p]))).size > 1).sort();
  if (!paths.length) return h("p", { class: "muted" }, "The specs are the same but for their names (seeds included).");
  return h("table", { class: "bounds", id: "spec-diff-table" },
    h("thead", {}, h("tr", {}, h("th", {}, "field"), ...cases.map((c, i) => h("th", { style: { color: COLOURS[i % COLOURS.length] } }, c.label)))),
    h("tbody", {}, ...paths.map((p) => h("tr", { "data-path": p }, h("td", {}, p),
      ...specs.map((f) => h("td", {}, f[p] === undefined ? "–" : typeof f[p] === "number" ? fmt(f[p]) : String(f[p])))))));
}

// ---------------------------------------------------------------------------------------- sweep
async function sweepPage([sid], params) {
  const input = h("input", { type: "text", id: "sweep-id", value: sid || "", placeholder: "sweep id", size: 24 });
  const metric = h("select", { id: "sweep-metric", onchange: () => render() },
    ...SWEEP_METRICS.map((k) => h("option", { value: k, selected: k === (params.get("metric") || "z_max_m") }, FINAL_METRICS[k] || k)));
  const out = h("div", { id: "sweep" });
  const show = h("button", { onclick: () => { location.hash = `#/sweep/${input.value.trim()}`; } }, "Show");
  if (!sid) {
    app.append(h("h1", {}, "Sweeps"), h("div", { class: "card row" }, input, show), out);
    await sweepList(out);
    return;
  }
  const against = h("select", { id: "sweep-against", onchange: () => render() });
  app.append(h("h1", {}, "Sweep"), h("div", { class: "card row" }, input, show, h("label", {}, "metric", metric),
    h("label", {}, "against", against)), out);
  let sw = null;
  const finals = new Map();
  async function load() {
    sw = await api(`/sweeps/${sid}`);
    for (const p of sw.points) if (p.status === "succeeded" && !finals.has(p.case_id)) finals.set(p.case_id, (await api(`/cases/${p.case_id}`)).final_metrics || {});
    render();
  }
  function render() {
    if (!sw) return;
    const keys = [...new Set(sw.points.flatMap((p) => Object.keys(p.point)))];
    const unit = (metric.options[metric.selectedIndex].textContent.match(/\(([^)]+)\)/) || [])[1];
    const cell = (p) => h("td", { class: "cell", "data-status": p.status }, badge(p.status), h("br"),
      p.status === "succeeded" ? h("span", { class: "value" }, h("b", {}, fmt(finals.get(p.case_id)?.[metric.value])), unit ? ` ${unit}` : "") : bar(p.fraction),
      h("br"), h("a", { href: `#/case/${p.case_id}`, class: "muted" }, p.case_id.slice(0, 8)));
    let table;
    if (keys.length === 2) { // a 2-D grid: rows x columns
      const [kr, kc] = keys;
      const rv = [...new Set(sw.points.map((p) => JSON.stringify(p.point[kr])))], cv = [...new Set(sw.points.map((p) => JSON.stringify(p.point[kc])))];
      table = h("table", { class: "sweepgrid" }, h("tr", {}, h("th", {}, `${kr} \\ ${kc}`), ...cv.map((v) => h("th", {}, v))),
        ...rv.map((r) => h("tr", {}, h("th", {}, r), ...cv.map((cc) => {
          const p = sw.points.find((q) => JSON.stringify(q.point[kr]) === r && JSON.stringify(q.point[kc]) === cc);
          return p ? cell(p) : h("td", {});
        }))));
    } else {
      table = h("table", { class: "sweepgrid" }, h("tr", {}, h("th", {}, "#"), ...keys.map((k) => h("th", {}, k)), h("th", {}, "case")),
        ...sw.points.map((p) => h("tr", {}, h("td", {}, p.index), ...keys.map((k) => h("td", {}, JSON.stringify(p.point[k]))), cell(p))));
    }
    if (against.options.length !== keys.length) {
      against.replaceChildren(...keys.map((k) => h("option", { value: k, selected: k === params.get("against") }, k)));
    }
    const plotBox = h("div", { class: "card", id: "sweep-plot" });
    out.replaceChildren(h("div", { class: "card row" }, h("b", {}, sw.name), bar(sw.fraction), `${Math.round(100 * sw.fraction)} %`,
      Object.entries(sw.counts).filter(([, n]) => n).map(([s, n]) => h("span", {}, badge(s), ` ${n}`)),
      sw.eta_s ? h("span", {}, `ETA ${duration(sw.eta_s)}`) : null,
      h("a", { href: "#/compare?ids=" + sw.points.filter((p) => p.status === "succeeded").map((p) => p.case_id).join(",") }, "overlay the succeeded cases")),
      plotBox, table);
    if (keys.length && against.value) {
      const label = metric.options[metric.selectedIndex].textContent;
      const pts = sw.points.map((p) => ({ point: p.point, value: p.status === "succeeded" ? finals.get(p.case_id)?.[metric.value] ?? null : null }));
      sweepPlot(plotBox, pts, against.value, label);
    }
  }
  await load();
  every(3000, () => { if (!sw || !sw.done) load(); });
}

// The sweeps, newest first: each a link to its page, with its cases' counts by status.
async function sweepList(out) {
  const tbody = h("tbody");
  out.append(h("table", { id: "sweeps" },
    h("thead", {}, h("tr", {}, h("th", {}, "sweep"), h("th", { class: "num" }, "points"), h("th", {}, "cases by status"),
      h("th", {}, "done"), h("th", {}, "created"))), tbody));
  async function load() {
    const list = await api("/sweeps?limit=100");
    tbody.replaceChildren(...list.items.map((sw) => h("tr", { "data-sweep": sw.id },
      h("td", {}, h("a", { href: `#/sweep/${sw.id}` }, sw.name), h("span", { class: "muted" }, ` ${sw.id.slice(0, 8)}`)),
      h("td", { class: "num" }, sw.total),
      h("td", {}, ...Object.entries(sw.counts).filter(([, n]) => n).map(([st, n]) => h("span", {}, badge(st), ` ${n} `))),
      h("td", {}, sw.done ? "yes" : "no"),
      h("td", {}, new Date(sw.created_at).toLocaleString()))));
    if (!list.items.length) tbody.append(h("tr", {}, h("td", { colspan: 5, class: "muted" }, "No sweeps yet: rubble sweep, or POST /api/v1/sweeps.")));
    return list.items.every((sw) => sw.done);
  }
  let done = await load();
  every(3000, async () => { if (!done) done = await load(); });
}

async function health() {
  try { const r = await fetch(`${API}/health`); const b = await r.json(); document.getElementById("health").textContent = `${b.status} · ${b.workers.length} worker(s)`; }
  catch { document.getElementById("health").textContent = "API unreachable"; }
}
health(); setInterval(health, 15000);
window.rubbleReady = true;
route();

// The time step in use, every stability bound behind it (engine/timestep.py, the governing one
// marked) and the accuracy limits auto also keeps to (engine/spec.py accuracy_limits).
function timestepTable(der) {
  const bounds = Object.entries(der.dt_bounds_s).sort((a, b) => a[1] - b[1]);
  const limits = Object.entries(der.dt_accuracy_s || {});
  const isAuto = Math.abs(der.dt_s - der.dt_auto_s) <= 1e-12 * der.dt_auto_s;
  const by = limits.some(([name]) => name === der.dt_auto_by)
    ? `the ${der.dt_auto_by} accuracy limit` : `a fraction of the ${der.dt_governing} bound`;
  const row = (name, b, kind, marked) => h("tr", { class: marked ? "governs" : "" },
    h("td", {}, name + (marked ? (kind === "critical" ? " (governs)" : " (sets auto)") : "")),
    h("td", {}, kind), h("td", {}, fmt(b)),
    h("td", { class: der.dt_s > b ? (kind === "critical" ? "err" : "warn") : "" }, fmt(der.dt_s / b, 2)));
  return h("div", { id: "timestep" }, h("h2", {}, "Time step"),
    h("p", {}, `dt = ${fmt(der.dt_s)} s${isAuto ? " (auto)" : ""}; auto = ${fmt(der.dt_auto_s)} s, ${by}`),
    h("table", { class: "bounds" },
      h("thead", {}, h("tr", {}, h("th", {}, "bound"), h("th", {}, "kind"), h("th", {}, "step, s"),
        h("th", {}, "dt / bound"))),
      h("tbody", {},
        ...limits.map(([name, b]) => row(name, b, "accuracy", name === der.dt_auto_by)),
        ...bounds.map(([name, b]) => row(name, b, "critical", name === der.dt_governing)))));
}
