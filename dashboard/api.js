// The dashboard's access to icart-server: REST calls with the bearer token,
// and the Server-Sent Events stream read through fetch().
//
// Why fetch() and not EventSource: EventSource cannot send an Authorization
// header, and putting the token in the URL would leave it in access logs,
// proxies and the browser history. fetch() sends the same bearer header as
// every REST call and streams the text/event-stream body, which is parsed
// here (event:, data:, comments); on any end of the stream it reconnects
// with a growing delay, and the caller resynchronises from REST.

const TOKEN_KEY = 'icart.token';

export function getToken() {
  try {
    return localStorage.getItem(TOKEN_KEY) || '';
  } catch {
    return '';
  }
}

export function setToken(token) {
  try {
    if (token) localStorage.setItem(TOKEN_KEY, token);
    else localStorage.removeItem(TOKEN_KEY);
  } catch {
    // storage disabled: the token lives for this page only
  }
}

export class ApiError extends Error {
  constructor(status, body) {
    const e = body && body.error ? body.error : null;
    super(e ? `${status} ${e.code}${e.field ? ` (${e.field})` : ''}: ${e.message}` : `HTTP ${status}`);
    this.status = status;
    this.code = e ? e.code : '';
    this.field = e ? e.field : '';
  }
}

function headers(extra = {}) {
  const h = { Accept: 'application/json', ...extra };
  const t = getToken();
  if (t) h.Authorization = `Bearer ${t}`;
  return h;
}

/** One REST call; resolves to the parsed JSON body, rejects with ApiError. */
export async function api(path, { method = 'GET', body } = {}) {
  const init = { method, headers: headers(), cache: 'no-store' };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const text = await res.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = null;
    }
  }
  if (!res.ok) throw new ApiError(res.status, data);
  return data;
}

/** Parses one SSE block ("event: x\ndata: {...}") into {type, data}; null for comments. */
export function parseSseBlock(block) {
  let type = 'message';
  const data = [];
  for (const line of block.split('\n')) {
    if (line === '' || line.startsWith(':')) continue;
    const i = line.indexOf(':');
    const field = i < 0 ? line : line.slice(0, i);
    let value = i < 0 ? '' : line.slice(i + 1);
    if (value.startsWith(' ')) value = value.slice(1);
    if (field === 'event') type = value;
    else if (field === 'data') data.push(value);
  }
  if (data.length === 0) return null;
  return { type, data: data.join('\n') };
}

/**
 * Follows GET /api/v1/events. onEvent(type, object) for each event;
 * onState('connecting' | 'open' | 'closed' | 'denied', detail).
 * Returns {close()}.
 */
export function followEvents({ onEvent, onState }) {
  let stopped = false;
  let ctrl = null;
  let delay = 1000;
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

  async function once() {
    ctrl = new AbortController();
    onState('connecting');
    const res = await fetch('/api/v1/events', {
      headers: headers({ Accept: 'text/event-stream' }),
      signal: ctrl.signal,
      cache: 'no-store',
    });
    if (!res.ok) {
      let body = null;
      try {
        body = await res.json();
      } catch {
        body = null;
      }
      const err = new ApiError(res.status, body);
      onState(res.status === 401 || res.status === 403 ? 'denied' : 'closed', err.message);
      return res.status === 401 || res.status === 403 ? 30000 : 0;
    }
    onState('open');
    delay = 1000;
    const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
    let buf = '';
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buf += value.replace(/\r\n?/g, '\n');
      let i;
      while ((i = buf.indexOf('\n\n')) >= 0) {
        const block = buf.slice(0, i);
        buf = buf.slice(i + 2);
        const ev = parseSseBlock(block);
        if (!ev) continue;
        let obj = null;
        try {
          obj = JSON.parse(ev.data);
        } catch {
          continue;
        }
        onEvent(ev.type, obj);
      }
    }
    onState('closed', 'stream ended');
    return 0;
  }

  (async () => {
    while (!stopped) {
      let wait = 0;
      try {
        wait = await once();
      } catch (e) {
        if (stopped) return;
        onState('closed', String(e && e.message ? e.message : e));
      }
      if (stopped) return;
      await sleep(Math.max(wait, delay));
      delay = Math.min(delay * 2, 15000);
    }
  })();

  return {
    close() {
      stopped = true;
      if (ctrl) ctrl.abort();
    },
  };
}
