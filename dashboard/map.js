// The garage map as SVG. World frame: x to the right, y up, theta
// counter-clockwise; SVG's y points down, so every y is negated and every
// angle turned the other way. One user unit is one metre.

const NS = 'http://www.w3.org/2000/svg';
const DEG = 180 / Math.PI;

function el(name, attrs = {}, parent = null) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (parent) parent.appendChild(e);
  return e;
}

function placement(pose) {
  return `translate(${pose.x.toFixed(3)} ${(-pose.y).toFixed(3)}) rotate(${(-pose.theta * DEG).toFixed(2)})`;
}

/** A length x width rectangle centred on pose, long side along the heading. */
function box(parent, pose, length, width, cls, extra = {}) {
  return el('rect', {
    x: -length / 2, y: -width / 2, width: length, height: width,
    transform: placement(pose), class: cls, ...extra,
  }, parent);
}

function label(parent, x, y, text, cls = 'label') {
  const t = el('text', { x: x.toFixed(3), y: (-y).toFixed(3), class: cls }, parent);
  t.textContent = text;
  return t;
}

export function compose(a, b) {
  const c = Math.cos(a.theta), s = Math.sin(a.theta);
  return { x: a.x + c * b.x - s * b.y, y: a.y + s * b.x + c * b.y, theta: a.theta + b.theta };
}

export function inverse(p) {
  const c = Math.cos(p.theta), s = Math.sin(p.theta);
  return { x: -(c * p.x + s * p.y), y: -(-s * p.x + c * p.y), theta: -p.theta };
}

export class GarageMap {
  constructor(svg) {
    this.svg = svg;
    this.robotSize = { length_m: 2.3, width_m: 1.0 };
    this.layers = {};
    this.robots = new Map();
    this.cars = new Map();
  }

  /** Static geometry from GET /api/v1/garage. */
  setGarage(g) {
    const svg = this.svg;
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    const o = g.outline || { min: [0, 0], max: [g.length_m || 10, g.width_m || 10], wall_thickness_m: 0.3 };
    const t = o.wall_thickness_m || 0.3;
    const [x0, y0] = o.min;
    const [x1, y1] = o.max;
    const pad = t + 0.8;
    svg.setAttribute('viewBox', `${x0 - pad} ${-(y1 + pad)} ${x1 - x0 + 2 * pad} ${y1 - y0 + 2 * pad}`);
    svg.setAttribute('preserveAspectRatio', 'xMidYMid meet');
    if (g.robot_size && g.robot_size.length_m > 0) this.robotSize = g.robot_size;
    for (const name of ['floor', 'slots', 'bays', 'static', 'homes', 'paths', 'cars', 'robots']) {
      this.layers[name] = el('g', { class: `layer-${name}` }, svg);
    }
    el('rect', { x: x0, y: -y1, width: x1 - x0, height: y1 - y0, class: 'floor' }, this.layers.floor);
    el('rect', {
      x: x0 - t / 2, y: -y1 - t / 2, width: x1 - x0 + t, height: y1 - y0 + t,
      class: 'outer-wall', 'stroke-width': t,
    }, this.layers.static);
    for (const w of g.walls || []) box(this.layers.static, w.pose, w.length_m, w.width_m, 'wall');
    for (const p of g.pillars || []) box(this.layers.static, p.pose, p.length_m, p.width_m, 'pillar');
    for (const n of g.no_go || []) box(this.layers.static, n.pose, n.length_m, n.width_m, 'no-go');
    for (const b of g.bays || []) {
      const len = b.length_m || 5.5, wid = b.width_m || 2.6;
      box(this.layers.bays, b.pose, len, wid, `bay bay-${b.kind}`, { 'data-id': b.id });
      label(this.layers.bays, b.pose.x, b.pose.y, `${b.id} (${b.kind})`, 'label bay-label');
    }
    for (const h of g.homes || []) {
      const c = el('g', { transform: placement(h.pose), class: 'home' }, this.layers.homes);
      el('path', { d: 'M -0.4 -0.4 L 0.4 0.4 M -0.4 0.4 L 0.4 -0.4' }, c);
    }
    this.slotEls = new Map();
  }

  /** Slots from GET /api/v1/slots, coloured by state. */
  setSlots(slots) {
    if (!this.layers.slots) return;
    for (const s of slots) {
      let e = this.slotEls.get(s.id);
      if (!e) {
        const g = el('g', { 'data-id': s.id, class: 'slot' }, this.layers.slots);
        e = { g, rect: box(g, s.pose, s.length_m, s.width_m, 'slot-rect') };
        label(g, s.pose.x, s.pose.y, s.id, 'label slot-label');
        const title = el('title', {}, g);
        e.title = title;
        this.slotEls.set(s.id, e);
      }
      e.g.setAttribute('class', `slot ${s.state}`);
      e.g.dataset.state = s.state;
      e.title.textContent = `${s.id}: ${s.state}${s.plate ? ` (${s.plate})` : ''}`;
    }
  }

  /** Robots: [{id, status, pose, job_id, role}]. */
  setRobots(robots) {
    if (!this.layers.robots) return;
    const { length_m: L, width_m: W } = this.robotSize;
    for (const r of robots) {
      let e = this.robots.get(r.id);
      if (!e) {
        const g = el('g', { class: 'robot', 'data-id': r.id }, this.layers.robots);
        el('rect', { x: -L / 2, y: -W / 2, width: L, height: W, rx: 0.15, class: 'robot-body' }, g);
        el('path', { d: `M ${L / 2 - 0.5} -0.3 L ${L / 2 - 0.1} 0 L ${L / 2 - 0.5} 0.3 Z`, class: 'robot-heading' }, g);
        const t = el('text', { x: 0, y: 0.25, class: 'robot-label' }, g);
        t.textContent = r.id;
        e = { g };
        this.robots.set(r.id, e);
      }
      const p = r.pose || { x: 0, y: 0, theta: 0 };
      e.g.setAttribute('transform', placement(p));
      e.g.dataset.x = p.x.toFixed(3);
      e.g.dataset.y = p.y.toFixed(3);
      e.g.dataset.theta = p.theta.toFixed(4);
      e.g.dataset.status = r.status;
      e.g.setAttribute('class', `robot ${r.status}${r.role ? ` ${r.role}` : ''}`);
    }
  }

  /** Cars: [{plate, pose, length_m, width_m, state}] (state: parked, waiting, carried, delivered). */
  setCars(cars) {
    if (!this.layers.cars) return;
    const seen = new Set();
    for (const c of cars) {
      seen.add(c.plate);
      let e = this.cars.get(c.plate);
      if (!e) {
        const g = el('g', { class: 'car', 'data-plate': c.plate }, this.layers.cars);
        const body = el('rect', { rx: 0.4, class: 'car-body' }, g);
        const t = el('text', { x: 0, y: 0.2, class: 'car-label' }, g);
        t.textContent = c.plate;
        e = { g, body };
        this.cars.set(c.plate, e);
      }
      const L = c.length_m || 4.5, W = c.width_m || 1.8;
      e.body.setAttribute('x', -L / 2);
      e.body.setAttribute('y', -W / 2);
      e.body.setAttribute('width', L);
      e.body.setAttribute('height', W);
      e.g.setAttribute('transform', placement(c.pose));
      e.g.setAttribute('class', `car ${c.state}`);
      e.g.dataset.x = c.pose.x.toFixed(3);
      e.g.dataset.y = c.pose.y.toFixed(3);
    }
    for (const [plate, e] of this.cars) {
      if (!seen.has(plate)) {
        e.g.remove();
        this.cars.delete(plate);
      }
    }
  }

  /** Planned paths: [{job_id, step, robot, points: [[x, y, theta], ...]}]. */
  setPaths(paths) {
    const layer = this.layers.paths;
    if (!layer) return;
    while (layer.firstChild) layer.removeChild(layer.firstChild);
    for (const p of paths) {
      if (!p.points || p.points.length < 2) continue;
      const pts = p.points.map((q) => `${q[0].toFixed(2)},${(-q[1]).toFixed(2)}`).join(' ');
      el('polyline', {
        points: pts, class: `planned ${p.step} ${p.robot === 'car' ? 'car-path' : 'robot-path'}${p.current ? ' current' : ''}`,
        'data-job': p.job_id, 'data-step': p.step, 'data-robot': p.robot,
      }, layer);
    }
  }
}
