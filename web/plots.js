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
    legend: { show: cases.length > 1, live: false }, // one case: the title says it all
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
  const finite = (v) => v != null && Number.isFinite(v);
  if (!spec.series.some((s) => (s.values || []).some(finite))) {
    // an empty frame looks broken: say why there is nothing to draw
    wrap.dataset.points = "0";
    wrap.append(h("div", { class: "u-title" }, spec.title),
      h("p", { class: "muted plot-empty" }, spec.empty || "no values in this run"));
    return null;
  }
  const w = width || Math.max(360, wrap.clientWidth - 12);
  const opts = {
    title: spec.title, width: w, height: 220,
    scales: { x: { time: false } },
    axes: [{ label: spec.xlabel }, { size: 70 }],
    series: [{ label: spec.xlabel }, ...spec.series.map((s, i) => ({
      label: s.label, stroke: COLOURS[i % COLOURS.length], width: 1.5, spanGaps: !spec.gaps, points: { show: !!spec.gaps },
    }))],
    legend: { show: spec.series.length > 1, live: false },
  };
  const plot = new uPlot(opts, [spec.x, ...spec.series.map((s) => s.values)], wrap);
  wrap.dataset.points = String(spec.x.length);
  return plot;
}

// A final metric against one swept parameter: each point's value, and where several points share the
// parameter's value (seeds, another swept parameter) their mean with the lowest and highest.
// points: [{point: {...}, value}] (value null where the case has not succeeded); key: the parameter.
export function sweepPlot(container, points, key, metricLabel, width) {
  const wrap = h("div", { class: "plot", "data-plot": "sweep" });
  container.append(wrap);
  const raw = [...new Set(points.map((p) => p.point[key]))];
  const numeric = raw.every((v) => typeof v === "number");
  const xs = numeric ? raw.slice().sort((a, b) => a - b) : raw;
  const xOf = (v) => (numeric ? v : xs.indexOf(v));
  const groups = xs.map((v) => points.filter((p) => p.point[key] === v && p.value != null).map((p) => p.value));
  const stat = (f) => groups.map((g) => (g.length ? f(g) : null));
  const mean = stat((g) => g.reduce((a, b) => a + b, 0) / g.length);
  const lo = stat((g) => Math.min(...g)), hi = stat((g) => Math.max(...g));
  const spread = groups.some((g) => g.length > 1);
  const dots = { show: true, size: 7 };
  const series = [{ label: key },
    { label: spread ? `${metricLabel}, mean` : metricLabel, stroke: COLOURS[0], width: 1.5, points: dots, spanGaps: true }];
  const data = [xs.map(xOf), mean];
  if (spread) {
    series.push({ label: "lowest", stroke: COLOURS[0], dash: [4, 4], width: 1, points: { show: true, size: 4 }, spanGaps: true },
      { label: "highest", stroke: COLOURS[0], dash: [4, 4], width: 1, points: { show: true, size: 4 }, spanGaps: true });
    data.push(lo, hi);
  }
  const axisX = { label: key };
  if (!numeric) { axisX.values = (u, ticks) => ticks.map((t) => (Number.isInteger(t) && xs[t] !== undefined ? String(xs[t]) : "")); axisX.incrs = [1]; }
  const opts = {
    title: `${metricLabel} against ${key}`, width: width || Math.max(360, wrap.clientWidth - 12), height: 260,
    scales: { x: { time: false } }, axes: [axisX, { size: 70 }], series,
    legend: { show: spread }, // one series needs no legend: the title names it
  };
  const plot = new uPlot(opts, data, wrap);
  wrap.dataset.points = String(groups.reduce((n, g) => n + g.length, 0));
  return plot;
}
