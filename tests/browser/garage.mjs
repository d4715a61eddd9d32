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

/**
 * The demo garage through the launcher (icart-browser-garage, over
 * icart::launch::Garage): server (--plan-clock robots), simulator (lockstep,
 * a car at IN1) and one agent per robot, every robot idle. Returns
 * {http, token, viewerToken, robotIds, url, proc}; closing the helper's
 * stdin (or this process ending) stops the garage.
 */
export async function startGarage({ car = 'C1@IN1' } = {}) {
  const dir = tempDir('dashboard');
  const err = fs.openSync(path.join(dir, 'garage.err'), 'w');
  const proc = spawn(bin('icart-browser-garage'), [path.join(SRC, 'garages/demo.json'), '--car', car],
    { stdio: ['pipe', 'pipe', err] });
  children.add(proc);
  proc.on('exit', () => children.delete(proc));
  const rl = readline.createInterface({ input: proc.stdout });
  const ready = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`the garage was not up within 120 s; see ${dir}/garage.err`)), 120000);
    rl.on('line', (line) => {
      let j = null;
      try {
        j = JSON.parse(line);
      } catch {
        return;
      }
      if (j.event === 'ready') {
        clearTimeout(timer);
        resolve(j);
      } else if (j.event === 'end') {
        proc.endReport = j;
      }
    });
    proc.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`icart-browser-garage exited (${code}); see ${dir}/garage.err`));
    });
  });
  return { http: ready.http, token: ready.operator_token, viewerToken: ready.viewer_token, robotIds: ready.robots,
    url: ready.url, runDir: ready.run_dir, proc };
}

/** Stops a garage from startGarage in order; resolves with the simulator's end report. */
export function stopGarage(g, ms = 30000) {
  return new Promise((resolve) => {
    const timer = setTimeout(() => resolve(null), ms);
    g.proc.on('exit', () => {
      clearTimeout(timer);
      resolve(g.proc.endReport || null);
    });
    g.proc.stdin.end();
  });
}

export function stopAll() {
  killAll();
}
