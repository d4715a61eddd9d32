// Line plots drawn as SVG: axes with rounded ticks, grid, one polyline per
// series, a legend. No library.

const NS = 'http://www.w3.org/2000/svg';

function el(name, attrs = {}, parent = null, text = null) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text !== null) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}

/** About n rounded tick values covering [lo, hi]. */
export function ticks(lo, hi, n = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

function fmt(v) {
  const a = Math.abs(v);
  if (a === 0) return '0';
  if (a >= 1000 || a < 0.01) return v.toExponential(1);
  return Number(v.toPrecision(3)).toString();
}

/**
 * series: [{name, color, points: [[x, y], ...]}]. Draws into svg (its
 * content is replaced). The svg gets data-points (all points drawn) and
 * data-series (series with at least one point).
 */
export function drawPlot(svg, { series, xlabel = '', ylabel = '', empty = 'no data' }) {
  const W = 640, H = 230, L = 58, R = 12, T = 26, B = 36;
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const all = series.flatMap((s) => s.points);
  svg.dataset.points = String(all.length);
  svg.dataset.series = String(series.filter((s) => s.points.length > 0).length);
  if (all.length === 0) {
    el('text', { x: W / 2, y: H / 2, class: 'plot-empty' }, svg, empty);
    return;
  }
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const [x, y] of all) {
    if (x < x0) x0 = x;
    if (x > x1) x1 = x;
    if (y < y0) y0 = y;
    if (y > y1) y1 = y;
  }
  if (x1 === x0) x1 = x0 + 1;
  if (y1 === y0) {
    y0 -= 1;
    y1 += 1;
  }
  const padY = (y1 - y0) * 0.05;
  y0 -= padY;
  y1 += padY;
  const sx = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - R);
  const sy = (y) => T + (1 - (y - y0) / (y1 - y0)) * (H - T - B);
  const grid = el('g', { class: 'plot-grid' }, svg);
  for (const v of ticks(x0, x1, 8)) {
    el('line', { x1: sx(v), x2: sx(v), y1: T, y2: H - B }, grid);
    el('text', { x: sx(v), y: H - B + 14, class: 'tick tick-x' }, svg, fmt(v));
  }
  for (const v of ticks(y0, y1, 5)) {
    el('line', { x1: L, x2: W - R, y1: sy(v), y2: sy(v) }, grid);
    el('text', { x: L - 6, y: sy(v) + 4, class: 'tick tick-y' }, svg, fmt(v));
  }
  if (y0 < 0 && y1 > 0) el('line', { x1: L, x2: W - R, y1: sy(0), y2: sy(0), class: 'plot-zero' }, svg);
  el('rect', { x: L, y: T, width: W - L - R, height: H - T - B, class: 'plot-frame' }, svg);
  el('text', { x: (L + W - R) / 2, y: H - 4, class: 'axis-label' }, svg, xlabel);
  el('text', { x: 12, y: (T + H - B) / 2, class: 'axis-label', transform: `rotate(-90 12 ${(T + H - B) / 2})` }, svg, ylabel);
  let lx = L;
  for (const s of series) {
    if (s.points.length > 0) {
      // At most ~2 points per horizontal pixel: keep each bucket's first point.
      const pts = [];
      let lastPx = -Infinity;
      for (const [x, y] of s.points) {
        const px = sx(x);
        if (px - lastPx >= 0.5) {
          pts.push(`${px.toFixed(1)},${sy(y).toFixed(1)}`);
          lastPx = px;
        }
      }
      el('polyline', { points: pts.join(' '), class: 'series', stroke: s.color, 'data-name': s.name }, svg);
    }
    el('rect', { x: lx, y: 8, width: 12, height: 4, fill: s.color }, svg);
    const t = el('text', { x: lx + 16, y: 14, class: 'legend-text' }, svg, s.name);
    lx += 24 + 7 * s.name.length;
    void t;
  }
}
