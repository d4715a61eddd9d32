// iCART Garage dashboard: the live garage (map, jobs, robots) and a page per
// job (#/jobs/ID) with its transport telemetry.
import { api, ApiError, followEvents, getToken, setToken } from './api.js';
import { GarageMap, compose, inverse } from './map.js';
import { drawPlot } from './plot.js';

const $ = (sel) => document.querySelector(sel);
const TERMINAL = new Set(['done', 'failed', 'cancelled']);
const CARRIED = new Set(['lifting', 'transporting', 'lowering']);
const BEFORE_LIFT = new Set(['queued', 'planning', 'approaching', 'docking']);
const DEFAULT_CAR = { length_m: 4.5, width_m: 1.8 };

const state = {
  garage: null,
  slots: [],
  jobs: new Map(),
  robots: new Map(),
  plans: new Map(), // job id -> plan (or null when none is served)
  stream: null,
  view: 'garage',
  jobView: null, // {id, timer}
};

const map = new GarageMap($('#map'));

// ---------------------------------------------------------------- helpers

function banner(msg, kind = 'error') {
  const b = $('#banner');
  if (!msg) {
    b.hidden = true;
    return;
  }
  b.textContent = msg;
  b.className = kind;
  b.hidden = false;
}

function streamStatus(text, cls) {
  const s = $('#stream-status');
  s.textContent = text;
  s.className = `pill ${cls}`;
  s.dataset.state = cls;
}

function text(parent, tag, content, cls) {
  const e = document.createElement(tag);
  if (content !== undefined && content !== null) e.textContent = String(content);
  if (cls) e.className = cls;
  parent.appendChild(e);
  return e;
}

function debounce(fn, ms) {
  let t = null;
  return () => {
    if (t) return;
    t = setTimeout(() => {
      t = null;
      fn();
    }, ms);
  };
}

function fmtTime(ms) {
  return ms ? new Date(ms).toLocaleTimeString() : '';
}

// ---------------------------------------------------------------- loading

async function loadAllJobs() {
  const jobs = new Map();
  let cursor = null;
  for (let page = 0; page < 20; ++page) {
    const q = cursor === null ? '' : `&cursor=${cursor}`;
    const p = await api(`/api/v1/jobs?limit=500${q}`);
    for (const j of p.jobs) jobs.set(j.id, j);
    if (p.next_cursor === null || p.next_cursor === undefined) break;
    cursor = p.next_cursor;
  }
  return jobs;
}

async function loadSlots() {
  state.slots = (await api('/api/v1/slots')).slots;
  map.setSlots(state.slots);
  const c = { free: 0, reserved: 0, occupied: 0 };
  for (const s of state.slots) c[s.state] = (c[s.state] || 0) + 1;
  $('#slot-counts').textContent = `${c.free} free · ${c.reserved} reserved · ${c.occupied} occupied`;
  fillSlotSelect();
  renderCars();
}
const reloadSlots = debounce(() => loadSlots().catch(onError), 250);

async function resync() {
  const [garage, robots, jobs] = await Promise.all([
    state.garage ? Promise.resolve(state.garage) : api('/api/v1/garage'),
    api('/api/v1/robots'),
    loadAllJobs(),
  ]);
  if (!state.garage) {
    state.garage = garage;
    map.setGarage(garage);
    $('#garage-name').textContent = `· ${garage.name}`;
    fillBaySelect();
  }
  state.robots = new Map(robots.robots.map((r) => [r.id, r]));
  state.jobs = jobs;
  await loadSlots();
  renderRobots();
  renderJobs();
  refreshPlans();
  banner(null);
}

// ---------------------------------------------------------------- live events

function connect() {
  if (state.stream) state.stream.close();
  state.stream = null;
  if (!getToken()) {
    streamStatus('no token', 'off');
    banner('Enter a viewer (or operator) token to see the garage.', 'info');
    return;
  }
  state.stream = followEvents({
    onEvent(type, ev) {
      if (type === 'job' && ev.job) onJob(ev.job);
      else if (type === 'robot' && ev.robot) onRobot(ev.robot);
    },
    onState(s, detail) {
      if (s === 'open') {
        streamStatus('live', 'live');
        // Events may have been missed while disconnected: reload everything.
        resync().catch(onError);
      } else if (s === 'connecting') {
        streamStatus('connecting…', 'wait');
      } else if (s === 'denied') {
        streamStatus('denied', 'off');
        banner(`The server refused the token: ${detail}`);
      } else {
        streamStatus('reconnecting', 'wait');
      }
    },
  });
}

function onJob(j) {
  const old = state.jobs.get(j.id);
  state.jobs.set(j.id, j);
  renderJobs();
  if (!old || old.state !== j.state) {
    reloadSlots();
    refreshPlans();
  }
  renderCars();
  if (state.jobView && state.jobView.id === j.id) renderJobFacts(j);
}

function onRobot(r) {
  state.robots.set(r.id, r);
  renderRobots();
  renderCars();
}

// ---------------------------------------------------------------- garage view

function renderRobots() {
  const robots = [...state.robots.values()].sort((a, b) => a.id.localeCompare(b.id));
  map.setRobots(robots);
  const tb = $('#robots tbody');
  tb.replaceChildren();
  for (const r of robots) {
    const tr = text(tb, 'tr');
    tr.dataset.robotId = r.id;
    text(tr, 'td', r.id);
    text(tr, 'td', r.status, `status ${r.status}`);
    text(tr, 'td', r.pose.x.toFixed(2));
    text(tr, 'td', r.pose.y.toFixed(2));
    text(tr, 'td', ((r.pose.theta * 180) / Math.PI).toFixed(0));
    const td = text(tr, 'td');
    if (r.job_id) {
      const a = text(td, 'a', `#${r.job_id}${r.role ? ` ${r.role}` : ''}`);
      a.href = `#/jobs/${r.job_id}`;
    }
  }
}

function renderJobs() {
  const tb = $('#jobs tbody');
  tb.replaceChildren();
  const jobs = [...state.jobs.values()].sort((a, b) => b.id - a.id).slice(0, 100);
  for (const j of jobs) {
    const tr = text(tb, 'tr');
    tr.dataset.jobId = j.id;
    tr.dataset.state = j.state;
    const a = text(text(tr, 'td'), 'a', `#${j.id}`);
    a.href = `#/jobs/${j.id}`;
    text(tr, 'td', j.kind);
    text(tr, 'td', j.plate);
    const st = text(tr, 'td', j.state, `state ${j.state}`);
    if (j.reason) st.title = j.reason;
    const p = text(text(tr, 'td'), 'progress');
    p.max = 1;
    p.value = j.progress || 0;
    p.title = `${Math.round((j.progress || 0) * 100)} %`;
    text(tr, 'td', j.slot || '');
    text(tr, 'td', j.leader ? `${j.leader} / ${j.follower}` : '');
  }
}

function jobCar(j) {
  return j.car && j.car.length_m > 0 ? j.car : DEFAULT_CAR;
}

/** Where each car is, from the slots, the jobs and the robots' poses. */
function renderCars() {
  if (!state.garage) return;
  const bays = new Map(state.garage.bays.map((b) => [b.id, b]));
  const slots = new Map(state.slots.map((s) => [s.id, s]));
  const byPlate = new Map();
  const jobs = [...state.jobs.values()].sort((a, b) => a.id - b.id);
  const lastJob = new Map();
  for (const j of jobs) lastJob.set(j.plate, j);
  for (const s of state.slots) {
    if (s.state === 'occupied' && s.plate) {
      const j = lastJob.get(s.plate);
      byPlate.set(s.plate, { plate: s.plate, pose: s.pose, ...(j ? jobCar(j) : DEFAULT_CAR), state: 'parked' });
    }
  }
  // The last delivered car of each exit bay, until a later job uses the bay.
  const atBay = new Map();
  for (const j of jobs) {
    if (j.kind === 'retrieve' && j.state === 'done') atBay.set(j.bay, j);
    else if (atBay.has(j.bay) && j.id > atBay.get(j.bay).id) atBay.delete(j.bay);
  }
  for (const [bay, j] of atBay) {
    const b = bays.get(bay);
    if (b && lastJob.get(j.plate) === j) byPlate.set(j.plate, { plate: j.plate, pose: b.pose, ...jobCar(j), state: 'delivered' });
  }
  for (const j of jobs) {
    if (TERMINAL.has(j.state)) continue;
    const dims = jobCar(j);
    let pose = null;
    let st = 'waiting';
    if (CARRIED.has(j.state)) {
      const l = state.robots.get(j.leader);
      const f = state.robots.get(j.follower);
      const plan = state.plans.get(j.id);
      if (l && plan && plan.leader_dock_offset) pose = compose(l.pose, inverse(plan.leader_dock_offset));
      else if (l && f) pose = { x: (l.pose.x + f.pose.x) / 2, y: (l.pose.y + f.pose.y) / 2, theta: l.pose.theta };
      st = 'carried';
    } else if (j.kind === 'park' && BEFORE_LIFT.has(j.state)) {
      const b = bays.get(j.bay);
      if (b) pose = b.pose;
    } else if (j.state === 'returning') {
      if (j.kind === 'park') {
        const s = slots.get(j.slot);
        if (s) pose = s.pose;
        st = 'parked';
      } else {
        const b = bays.get(j.bay);
        if (b) pose = b.pose;
        st = 'delivered';
      }
    }
    if (pose) byPlate.set(j.plate, { plate: j.plate, pose, ...dims, state: st });
  }
  map.setCars([...byPlate.values()]);
}

/** Fetches the planned paths of the jobs under way (once per job and state). */
const refreshPlans = debounce(async () => {
  const paths = [];
  for (const j of state.jobs.values()) {
    if (TERMINAL.has(j.state) || j.state === 'queued' || j.state === 'planning') {
      state.plans.delete(j.id);
      continue;
    }
    if (!state.plans.has(j.id)) {
      try {
        state.plans.set(j.id, await api(`/api/v1/jobs/${j.id}/plan`));
      } catch (e) {
        if (!(e instanceof ApiError)) throw e;
        state.plans.set(j.id, null); // not served (yet): the map shows no path
      }
    }
    const plan = state.plans.get(j.id);
    if (!plan) continue;
    const current = { approaching: 'approach', docking: 'dock', transporting: 'transport', returning: 'return' }[j.state];
    for (const p of plan.paths || []) {
      paths.push({ job_id: j.id, step: p.step, robot: p.robot, points: p.points, current: p.step === current });
    }
  }
  map.setPaths(paths);
  renderCars();
}, 200);

function fillBaySelect() {
  const sel = $('#job-bay');
  const kind = $('#job-kind').value;
  const want = kind === 'park' ? ['entry', 'both'] : ['exit', 'both'];
  sel.replaceChildren();
  for (const b of (state.garage ? state.garage.bays : []).filter((x) => want.includes(x.kind))) {
    const o = text(sel, 'option', `${b.id} (${b.kind})`);
    o.value = b.id;
  }
  for (const e of document.querySelectorAll('.park-only')) e.hidden = kind !== 'park';
}

function fillSlotSelect() {
  const sel = $('#job-slot');
  const keep = sel.value;
  sel.replaceChildren();
  text(sel, 'option', 'nearest free').value = '';
  for (const s of state.slots.filter((x) => x.state === 'free')) text(sel, 'option', s.id).value = s.id;
  sel.value = [...sel.options].some((o) => o.value === keep) ? keep : '';
}

async function submitJob(ev) {
  ev.preventDefault();
  const out = $('#job-result');
  const kind = $('#job-kind').value;
  const plate = $('#job-plate').value.trim();
  const body = { kind, plate };
  if (kind === 'park') {
    body.car = { length_m: Number($('#job-length').value), width_m: Number($('#job-width').value) };
    if ($('#job-mass').value !== '') body.car.mass_kg = Number($('#job-mass').value);
    body.entry_bay = $('#job-bay').value;
    if ($('#job-slot').value) body.slot = $('#job-slot').value;
  } else {
    body.exit_bay = $('#job-bay').value;
  }
  out.className = '';
  out.textContent = 'submitting…';
  $('#job-submit').disabled = true;
  try {
    const j = await api('/api/v1/jobs', { method: 'POST', body });
    state.jobs.set(j.id, j);
    renderJobs();
    out.className = 'ok';
    out.replaceChildren();
    out.append(`${j.kind} of ${j.plate} accepted as `);
    const a = text(out, 'a', `job #${j.id}`);
    a.href = `#/jobs/${j.id}`;
    out.dataset.jobId = j.id;
  } catch (e) {
    out.className = 'error';
    out.textContent = e instanceof ApiError ? e.message : String(e);
  } finally {
    $('#job-submit').disabled = false;
  }
}

// ---------------------------------------------------------------- job page

function renderJobFacts(j) {
  $('#job-title').textContent = `Job #${j.id}: ${j.kind} ${j.plate}`;
  const dl = $('#job-facts');
  dl.replaceChildren();
  const facts = [
    ['state', j.state],
    ['reason', j.reason],
    ['progress', `${Math.round((j.progress || 0) * 100)} %`],
    ['bay', j.bay],
    ['slot', j.slot],
    ['car', j.car ? `${j.car.length_m} × ${j.car.width_m} m` : ''],
    ['mass', j.car && j.car.mass_kg > 0 ? `${Math.round(j.car.mass_kg)} kg` : ''],
    ['leader', j.leader],
    ['follower', j.follower],
    ['created', fmtTime(j.created_ms)],
    ['updated', fmtTime(j.updated_ms)],
  ];
  for (const [k, v] of facts) {
    if (v === '' || v === undefined || v === null) continue;
    text(dl, 'dt', k);
    const dd = text(dl, 'dd', v);
    if (k === 'state') {
      dd.className = `state ${v}`;
      dd.id = 'job-state';
    }
  }
}

function renderTelemetry(t) {
  const leader = t.leader ? t.leader.samples : [];
  const follower = t.follower ? t.follower.samples : [];
  const t0 = Math.min(leader.length ? leader[0][0] : Infinity, follower.length ? follower[0][0] : Infinity);
  const rel = (rows, col, scale = 1) => rows.map((r) => [r[0] - t0, r[col] * scale]);
  const forces = (rows) => [
    { name: 'fx (N)', color: '#d9480f', points: rel(rows, 1) },
    { name: 'fy (N)', color: '#1971c2', points: rel(rows, 2) },
    { name: 'mz (N m)', color: '#2f9e44', points: rel(rows, 3) },
  ];
  const who = (side, role) => (side ? `${role} ${side.robot}` : role);
  drawPlot($('#plot-leader'), { series: forces(leader), xlabel: 's since the transport began', ylabel: who(t.leader, 'leader'), empty: 'no leader telemetry yet' });
  drawPlot($('#plot-follower'), { series: forces(follower), xlabel: 's since the transport began', ylabel: who(t.follower, 'follower'), empty: 'no follower telemetry yet' });
  const e = t.error || [];
  drawPlot($('#plot-error'), {
    series: [
      { name: 'ex (mm)', color: '#d9480f', points: e.map((r) => [r[0] - t0, r[1] * 1000]) },
      { name: 'ey (mm)', color: '#1971c2', points: e.map((r) => [r[0] - t0, r[2] * 1000]) },
      { name: 'eθ (mrad)', color: '#2f9e44', points: e.map((r) => [r[0] - t0, r[3] * 1000]) },
    ],
    xlabel: 's since the transport began',
    ylabel: 'x_ef − r',
    empty: 'no estimation error yet (needs leader and follower samples)',
  });
  let maxErr = 0;
  for (const r of e) maxErr = Math.max(maxErr, Math.hypot(r[1], r[2]));
  $('#telemetry-note').textContent = leader.length + follower.length
    ? `${leader.length} leader / ${follower.length} follower samples; max |e_xy| ${(maxErr * 1000).toFixed(1)} mm`
    : '';
}

async function loadJobPage(id) {
  const d = await api(`/api/v1/jobs/${id}`); // the job's fields and its events
  const job = d.job || d;
  renderJobFacts(job);
  state.jobs.set(job.id, job);
  const ol = $('#job-events');
  ol.replaceChildren();
  for (const e of d.events || []) {
    const li = text(ol, 'li');
    text(li, 'time', fmtTime(e.at_ms));
    li.append(` ${e.from ? `${e.from} → ` : ''}${e.to}${e.reason ? `: ${e.reason}` : ''}`);
  }
  const t = await api(`/api/v1/jobs/${id}/telemetry`);
  renderTelemetry(t);
  return job;
}

function showJob(id) {
  stopJobView();
  state.view = 'job';
  $('#view-garage').hidden = true;
  $('#view-job').hidden = false;
  $('#job-title').textContent = `Job #${id}`;
  for (const s of ['#plot-leader', '#plot-follower', '#plot-error']) $(s).replaceChildren();
  const jv = { id, timer: null };
  state.jobView = jv;
  const tick = async () => {
    try {
      const j = await loadJobPage(id);
      banner(null);
      if (state.jobView === jv && !TERMINAL.has(j.state)) jv.timer = setTimeout(tick, 2000);
    } catch (e) {
      onError(e);
      if (state.jobView === jv) jv.timer = setTimeout(tick, 5000);
    }
  };
  tick();
}

function stopJobView() {
  if (state.jobView && state.jobView.timer) clearTimeout(state.jobView.timer);
  state.jobView = null;
}

function showGarage() {
  stopJobView();
  state.view = 'garage';
  $('#view-job').hidden = true;
  $('#view-garage').hidden = false;
}

function route() {
  const m = /^#\/jobs\/(\d+)$/.exec(location.hash);
  if (m) showJob(Number(m[1]));
  else showGarage();
}

function onError(e) {
  if (e instanceof ApiError && (e.status === 401 || e.status === 403)) banner(`The server refused the token: ${e.message}`);
  else banner(String(e && e.message ? e.message : e));
}

// ---------------------------------------------------------------- start

$('#token-input').value = getToken();
$('#token-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  setToken($('#token-input').value.trim());
  banner(null);
  connect();
  route();
});
$('#token-forget').addEventListener('click', () => {
  setToken('');
  $('#token-input').value = '';
  connect();
});
$('#job-kind').addEventListener('change', fillBaySelect);
$('#job-form').addEventListener('submit', submitJob);
window.addEventListener('hashchange', route);
fillBaySelect();
connect();
if (getToken()) route();
