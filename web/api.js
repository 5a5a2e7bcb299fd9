// Small helpers: the REST API under /api/v1, DOM building, formatting.
export const API = "/api/v1";

// An API token (docs/service.md "Access"), typed once in the header's field and kept in localStorage;
// sent as "Authorization: Bearer ..." with every API call when there is one.
const TOKEN_KEY = "rubble.token";
export function token() { try { return localStorage.getItem(TOKEN_KEY) || ""; } catch { return ""; } }
const tokenField = typeof document !== "undefined" && document.getElementById("token");
if (tokenField) {
  tokenField.value = token();
  tokenField.addEventListener("change", () => {
    const t = tokenField.value.trim();
    try { if (t) localStorage.setItem(TOKEN_KEY, t); else localStorage.removeItem(TOKEN_KEY); } catch { /* private mode */ }
  });
}

export async function api(path, opts = {}) {
  const auth = token() ? { authorization: `Bearer ${token()}` } : {};
  const init = { ...opts, headers: { accept: "application/json", ...auth, ...(opts.headers || {}) } };
  if (opts.json !== undefined) {
    init.method = init.method || "POST";
    init.body = JSON.stringify(opts.json);
    init.headers["content-type"] = "application/json";
  }
  const r = await fetch(API + path, init);
  const text = await r.text();
  const body = text ? JSON.parse(text) : null;
  if (!r.ok) {
    const err = new Error((body && (body.detail || body.title)) || `HTTP ${r.status}`);
    err.status = r.status; err.body = body;
    throw err;
  }
  return body;
}

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") el.className = v;
    else if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "style" && typeof v === "object") Object.assign(el.style, v);
    else el.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function fmt(v, digits = 3) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (typeof v !== "number") return String(v);
  if (Number.isInteger(v) && Math.abs(v) < 1e7) return v.toLocaleString("en");
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e6)) return v.toExponential(digits - 1);
  return v.toPrecision(digits).replace(/\.?0+$/, "");
}

export function duration(s) {
  if (s === null || s === undefined) return "–";
  s = Math.max(0, Math.round(s));
  if (s < 60) return `${s} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${s % 60} s`;
  return `${Math.floor(s / 3600)} h ${Math.floor((s % 3600) / 60)} min`;
}

export function badge(status) {
  return h("span", { class: `badge s-${status}`, "data-status": status }, status);
}

export function bar(fraction, big = false) {
  const pct = Math.round(100 * (fraction || 0));
  return h("span", { class: big ? "bar big" : "bar", title: `${pct} %`, "data-pct": pct },
    h("span", { style: { width: `${pct}%` } }));
}

export function setBar(el, fraction) {
  const pct = Math.round(100 * (fraction || 0));
  el.dataset.pct = pct; el.title = `${pct} %`;
  el.firstChild.style.width = `${pct}%`;
}

export const METRICS = {
  z_max: { label: "z_max", unit: "m" },
  z_min: { label: "z_min", unit: "m" },
  sum_abs_dz: { label: "Σ|Δz|", unit: "m" },
  broken_bonds: { label: "broken bonds", unit: "" },
  force_x: { label: "cone force Fx", unit: "N" },
  force_z: { label: "cone force Fz", unit: "N" },
};

// The keys of a case's final_metrics as a person reads them: GET /final-metrics (engine.results.FINAL_METRIC_LABELS
// is their one home), read once as the viewer loads, so that no page waits for it; a key stands for itself if it
// cannot be read.
export const FINAL_METRICS = await api("/final-metrics").catch(() => ({}));
