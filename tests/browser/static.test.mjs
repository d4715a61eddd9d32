// icart-server serves the dashboard: content types, caching headers, HEAD,
// 304, and no way out of the web root (.., encoded .., hidden files,
// backslashes, NUL, a symlink pointing outside). No browser needed.
import assert from 'node:assert/strict';
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';
import { test, after } from 'node:test';
import { SRC, startServer, stopAll } from './garage.mjs';

after(stopAll);

function get(port, target, { method = 'GET', headers = {} } = {}) {
  return new Promise((resolve, reject) => {
    // path is sent as written: node does not normalise it.
    const req = http.request({ host: '127.0.0.1', port, method, path: target, headers }, (res) => {
      const chunks = [];
      res.on('data', (c) => chunks.push(c));
      res.on('end', () => resolve({ status: res.statusCode, headers: res.headers, body: Buffer.concat(chunks).toString('utf8') }));
    });
    req.on('error', reject);
    req.setTimeout(10000, () => req.destroy(new Error(`timeout on ${target}`)));
    req.end();
  });
}

test('the dashboard is served from the default web root with the right types and caching', async () => {
  const s = await startServer({ tag: 'static' });
  const index = await get(s.http, '/');
  assert.equal(index.status, 200);
  assert.equal(index.headers['content-type'], 'text/html; charset=utf-8');
  assert.match(index.body, /<title>iCART Garage<\/title>/);
  assert.match(index.headers['content-security-policy'], /default-src 'self'/);
  assert.equal(index.headers['x-content-type-options'], 'nosniff');
  assert.equal(index.headers['cache-control'], 'no-cache');
  assert.ok(index.headers.etag, 'an ETag');
  const same = await get(s.http, '/index.html');
  assert.equal(same.body, index.body);

  const types = { '/app.js': 'text/javascript; charset=utf-8', '/api.js': 'text/javascript; charset=utf-8',
    '/style.css': 'text/css; charset=utf-8', '/favicon.svg': 'image/svg+xml' };
  for (const [p, type] of Object.entries(types)) {
    const r = await get(s.http, p);
    assert.equal(r.status, 200, p);
    assert.equal(r.headers['content-type'], type, p);
    assert.equal(r.body, fs.readFileSync(path.join(SRC, 'dashboard', p)).toString('utf8'), p);
  }
  const cached = await get(s.http, '/', { headers: { 'If-None-Match': index.headers.etag } });
  assert.equal(cached.status, 304);
  assert.equal(cached.body, '');
  const head = await get(s.http, '/app.js', { method: 'HEAD' });
  assert.equal(head.status, 200);
  assert.equal(head.body, '');
  assert.equal(Number(head.headers['content-length']), fs.statSync(path.join(SRC, 'dashboard/app.js')).size);

  // The API is untouched.
  const api = await get(s.http, '/api/v1/nope');
  assert.equal(api.status, 404);
  assert.equal(api.headers['content-type'], 'application/json');
  assert.equal((await get(s.http, '/healthz')).status, 200);
  assert.equal((await get(s.http, '/nope.js')).status, 404);
  assert.equal((await get(s.http, '/', { method: 'POST' })).status, 404);
});

test('no path leaves the web root', async () => {
  // A copy of the dashboard with a symlink to a file outside it.
  const s0 = await startServer({ tag: 'static-root' });
  const root = path.join(s0.dir, 'web');
  fs.cpSync(path.join(SRC, 'dashboard'), root, { recursive: true });
  fs.writeFileSync(path.join(s0.dir, 'secret.txt'), 'TOP-SECRET\n');
  fs.symlinkSync(path.join(s0.dir, 'secret.txt'), path.join(root, 'leak.txt'));
  fs.writeFileSync(path.join(root, '.hidden'), 'TOP-SECRET\n');
  s0.server.proc.kill('SIGKILL');
  const s = await startServer({ tag: 'static-trav', extraArgs: ['--web-root', root] });
  assert.equal((await get(s.http, '/')).status, 200);
  const attempts = [
    '/../secret.txt', '/..%2fsecret.txt', '/%2e%2e/secret.txt', '/%2E%2E%2Fsecret.txt',
    '/a/../../secret.txt', '/./index.html', '//secret.txt', '/leak.txt', '/.hidden', '/%2ehidden',
    '/..%5csecret.txt', '/%00', '/index.html%00.js', '/%zz', '/../../../../etc/passwd',
    '/%2e%2e%2f%2e%2e%2f%2e%2e%2fetc%2fpasswd', '/....//secret.txt',
  ];
  for (const a of attempts) {
    const r = await get(s.http, a);
    assert.ok(r.status === 404 || r.status === 400, `${a} answered ${r.status}`);
    assert.doesNotMatch(r.body, /TOP-SECRET|root:/, a);
    assert.equal(r.headers['content-type'], 'application/json', a);
  }
});
