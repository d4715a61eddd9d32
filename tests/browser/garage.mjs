// Starts a real garage on 127.0.0.1 for the browser tests: icart-server
// (--plan-clock robots), icart-sim --garage (lockstep) and one icart-agent
// per robot of the garage, as tests/robot_agent/garage_job_test.cpp does.
// Every child is killed when the test process exits.
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import readline from 'node:readline';

export const SRC = process.env.ICART_SOURCE_DIR || path.resolve(path.dirname(new URL(import.meta.url).pathname), '../..');
export const BIN = process.env.ICART_BIN_DIR || path.join(SRC, 'build/bin');

const children = new Set();
function killAll() {
  for (const c of children) {
    try {
      c.kill('SIGKILL');
    } catch {
      // already gone
    }
  }
  children.clear();
}
process.on('exit', killAll);
for (const sig of ['SIGINT', 'SIGTERM']) {
  process.on(sig, () => {
    killAll();
    process.exit(1);
  });
}

export function bin(name) {
  return path.join(BIN, name);
}

export function tempDir(tag) {
  return fs.mkdtempSync(path.join(os.tmpdir(), `icart-${tag}-`));
}

/** Runs a program to its end; returns stdout. Throws on a non-zero exit. */
export function run(program, args) {
  const r = spawnSync(program, args, { encoding: 'utf8', timeout: 30000 });
  if (r.status !== 0) throw new Error(`${program} ${args.join(' ')} exited ${r.status}: ${r.stderr}`);
  return r.stdout;
}

/**
 * Starts a program; its stderr goes to errFile. Returns {proc, waitLine(re, ms)}:
 * waitLine resolves with the regex match of the first stdout line that matches.
 */
export function start(program, args, errFile) {
  const err = fs.openSync(errFile, 'w');
  const proc = spawn(program, args, { stdio: ['ignore', 'pipe', err] });
  children.add(proc);
  proc.on('exit', () => children.delete(proc));
  const lines = [];
  const waiters = [];
  const rl = readline.createInterface({ input: proc.stdout });
  rl.on('line', (line) => {
    lines.push(line);
    if (lines.length > 2000) lines.shift();
    for (const w of [...waiters]) {
      const m = w.re.exec(line);
      if (m) {
        waiters.splice(waiters.indexOf(w), 1);
        clearTimeout(w.timer);
        w.resolve(m);
      }
    }
  });
  proc.on('exit', (code, sig) => {
    for (const w of waiters.splice(0)) {
      clearTimeout(w.timer);
      w.reject(new Error(`${path.basename(program)} exited (${code ?? sig}) before printing ${w.re}; see ${errFile}`));
    }
  });
  return {
    proc,
    lines,
    waitLine(re, ms) {
      for (const l of lines) {
        const m = re.exec(l);
        if (m) return Promise.resolve(m);
      }
      return new Promise((resolve, reject) => {
        const w = { re, resolve, reject };
        w.timer = setTimeout(() => {
          waiters.splice(waiters.indexOf(w), 1);
          reject(new Error(`${path.basename(program)} printed no ${re} within ${ms} ms; see ${errFile}`));
        }, ms);
        waiters.push(w);
      });
    },
  };
}

/** icart-server alone on a fresh database; returns {http, tcp, robots, token, dir, server}. */
export async function startServer({ extraArgs = [], robots = [], role = 'operator', tag = 'server' } = {}) {
  const dir = tempDir(tag);
  const db = path.join(dir, 'garage.db');
  for (const id of robots) {
    run(bin('icart-server'), ['robot', 'add', '--id', id, '--db', db, '--secret-file', path.join(dir, `${id}.secret`)]);
  }
  const token = run(bin('icart-server'), ['token', 'create', '--role', role, '--db', db, '--label', 'browser-test'])
    .split('\n')
    .find((l) => l.startsWith('icart_'));
  if (!token) throw new Error('icart-server token create printed no token');
  const server = start(bin('icart-server'), [
    '--garage', path.join(SRC, 'garages/demo.json'), '--db', db, '--bind', '127.0.0.1',
    '--http', '0', '--tcp', '0', '--robots', '0', ...extraArgs,
  ], path.join(dir, 'server.err'));
  const m = await server.waitLine(/listening http=(\d+) tcp=(\d+) robots=(\d+)/, 20000);
  return { http: Number(m[1]), tcp: Number(m[2]), robots: Number(m[3]), token, dir, server };
}

/** Server + simulator (lockstep, a car at IN1) + one agent per robot. */
export async function startGarage({ car = 'C1@IN1' } = {}) {
  const garage = JSON.parse(fs.readFileSync(path.join(SRC, 'garages/demo.json'), 'utf8'));
  // Every robot of the garage, or those named in ICART_TEST_ROBOTS (e.g. "R1,R2").
  const ids = process.env.ICART_TEST_ROBOTS ? process.env.ICART_TEST_ROBOTS.split(',') : garage.robots.map((r) => r.id);
  const s = await startServer({ extraArgs: ['--plan-clock', 'robots'], robots: ids, tag: 'dashboard' });
  const sim = start(bin('icart-sim'), ['--garage', path.join(SRC, 'garages/demo.json'), '--car', car, '--status-every', '0'],
    path.join(s.dir, 'sim.err'));
  const lm = await sim.waitLine(/^\{.*"event"\s*:\s*"listening".*$/, 15000);
  const ev = JSON.parse(lm[0]);
  const agents = ids.map((id) => start(bin('icart-agent'), [
    '--id', id, '--hardware', `sim://127.0.0.1:${ev.port}`, '--server', `127.0.0.1:${s.robots}`,
    '--secret-file', path.join(s.dir, `${id}.secret`),
  ], path.join(s.dir, `${id}.err`)));
  await Promise.all(agents.map((a) => a.waitLine(/configured/, 20000)));
  return { ...s, sim, agents, robotIds: ids, simPort: ev.port, simControl: ev.control_port };
}

export function stopAll() {
  killAll();
}
