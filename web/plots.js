// Time-series plots with uPlot: one plot per metric, one or several cases overlaid.
import uPlot from "uplot";
import { h, METRICS } from "./api.js";

export const COLOURS = ["#2563eb", "#dc2626", "#16a34a", "#9333ea", "#ea580c", "#0891b2", "#4b5563", "#ca8a04"];

// Merge several (time, values) series onto one sorted time axis (uPlot needs a shared x).
function align(seriesList) {
  const xs = Array.from(new Set(seriesList.flatMap((s) => s.time))).sort((a, b) => a - b);
  const out = [xs];
  for (const s of seriesList) {
    const idx = new Map(s.time.map((t, i) => [t, i]));
    out.push(xs.map((t) => (idx.has(t) ? s.values[idx.get(t)] : null)));
  }
  return out;
}

// cases: [{label, metrics: {series: {time, z_max, ...}}}]; key: the metric name.
export function metricPlot(container, key, cases, width) {
  const m = METRICS[key] || { label: key, unit: "" };
  const wrap = h("div", { class: "plot", "data-metric": key });
  container.append(wrap);
  const data = align(cases.map((c) => ({ time: c.metrics.series.time, values: c.metrics.series[key] || [] })));
  const w = width || Math.max(360, wrap.clientWidth - 12);
  const opts = {
    title: m.unit ? `${m.label} (${m.unit})` : m.label,
    width: w,
    height: 230,
    scales: { x: { time: false } },
    axes: [{ label: "time (s)" }, { size: 70 }],
    series: [{ label: "t (s)" }, ...cases.map((c, i) => ({
      label: c.label, stroke: COLOURS[i % COLOURS.length], width: 1.5, spanGaps: true,
    }))],
    cursor: { drag: { x: true, y: false } },
  };
  const plot = new uPlot(opts, data, wrap);
  wrap.dataset.points = String(data[0].length);
  return plot;
}

export function metricPlots(container, cases, keys = Object.keys(METRICS)) {
  container.replaceChildren();
  return keys.map((k) => metricPlot(container, k, cases));
}

// A plot of any y series against one x series (pile profile against angle, ride-up against time).
// spec: {id, title, xlabel, x: [...], series: [{label, values: [...]}]}
export function xyPlot(container, spec, width) {
  const wrap = h("div", { class: "plot", "data-plot": spec.id });
  container.append(wrap);
  const w = width || Math.max(360, wrap.clientWidth - 12);
  const opts = {
    title: spec.title, width: w, height: 220,
    scales: { x: { time: false } },
    axes: [{ label: spec.xlabel }, { size: 70 }],
    series: [{ label: spec.xlabel }, ...spec.series.map((s, i) => ({ label: s.label, stroke: COLOURS[i % COLOURS.length], width: 1.5, spanGaps: true }))],
  };
  const plot = new uPlot(opts, [spec.x, ...spec.series.map((s) => s.values)], wrap);
  wrap.dataset.points = String(spec.x.length);
  return plot;
}
