// Tiny SVG line charts for place-web's pages (no library, no build step).
"use strict";
const COLORS = { demo: "#98a2b3", initial: "#f79009", learned: "#1f5fbf", cost: "#1f5fbf", best: "#067647", share: "#1f5fbf" };

function svgEl(name, attrs) {
  const el = document.createElementNS("http://www.w3.org/2000/svg", name);
  for (const [k, v] of Object.entries(attrs || {})) el.setAttribute(k, v);
  return el;
}

// series: [{name, xs, ys}] drawn on shared axes; returns an <svg>.
function lineChart(series, { title = "", width = 340, height = 190, xLabel = "", logY = false } = {}) {
  const pad = { l: 52, r: 8, t: 18, b: 28 };
  const svg = svgEl("svg", { width, height, viewBox: `0 0 ${width} ${height}`, role: "img", "aria-label": title });
  const f = (y) => (logY ? Math.log10(Math.max(y, 1e-9)) : y);
  const pts = series.flatMap((s) => s.xs.map((x, i) => [x, s.ys[i]])).filter(([, y]) => y !== null && Number.isFinite(y));
  if (!pts.length) return svg;
  let [x0, x1] = [Math.min(...pts.map((p) => p[0])), Math.max(...pts.map((p) => p[0]))];
  let [y0, y1] = [Math.min(...pts.map((p) => f(p[1]))), Math.max(...pts.map((p) => f(p[1])))];
  if (x1 === x0) x1 = x0 + 1;
  if (y1 === y0) { y0 -= 0.5; y1 += 0.5; }
  const sx = (x) => pad.l + ((x - x0) / (x1 - x0)) * (width - pad.l - pad.r);
  const sy = (y) => height - pad.b - ((f(y) - y0) / (y1 - y0)) * (height - pad.t - pad.b);
  svg.append(svgEl("rect", { x: pad.l, y: pad.t, width: width - pad.l - pad.r, height: height - pad.t - pad.b, fill: "none", stroke: "#d0d5dd" }));
  const label = (x, y, text, anchor) => { const t = svgEl("text", { x, y, "text-anchor": anchor }); t.textContent = text; svg.append(t); };
  const fmt = (v) => (logY ? (10 ** v).toPrecision(2) : Math.abs(v) < 1e-3 && v !== 0 ? v.toExponential(1) : (+v.toPrecision(3)).toString());
  label(pad.l - 4, pad.t + 8, fmt(y1), "end");
  label(pad.l - 4, height - pad.b, fmt(y0), "end");
  label(pad.l, height - 8, (+x0.toPrecision(3)).toString(), "start");
  label(width - pad.r, height - 8, `${(+x1.toPrecision(3))} ${xLabel}`, "end");
  label(pad.l + 4, 12, title, "start");
  for (const s of series) {
    const d = s.xs.map((x, i) => [x, s.ys[i]]).filter(([, y]) => y !== null && Number.isFinite(y))
      .map(([x, y], i) => `${i ? "L" : "M"}${sx(x).toFixed(1)},${sy(y).toFixed(1)}`).join("");
    if (d) svg.append(svgEl("path", { d, fill: "none", stroke: COLORS[s.name] || "#344054", "stroke-width": 1.6, "data-series": s.name }));
    if (s.xs.length <= 40) {  // few points (a cost curve's first iterations): mark each
      s.xs.forEach((x, i) => {
        const y = s.ys[i];
        if (y !== null && Number.isFinite(y)) svg.append(svgEl("circle", { cx: sx(x).toFixed(1), cy: sy(y).toFixed(1), r: 2.5, fill: COLORS[s.name] || "#344054" }));
      });
    }
  }
  return svg;
}
