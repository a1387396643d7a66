// The JSON API as the dashboard uses it: the tab's token, problem messages, live events
// read from a fetch() stream (so that they carry the same Authorization header as every
// other request: no token in URLs or cookies), uploads with progress, and downloads.

const TOKEN_KEY = 'lgsf.token';

/** The statuses a job ends in. */
export const TERMINAL = ['succeeded', 'failed', 'canceled'];

/** The token this tab was given, or null. */
export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

/** Keeps `value` as this tab's token (null forgets it). */
export function setToken(value) {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
}

/** An error answer of the API (RFC 9457 problem), or a network failure (status 0). */
export class ApiError extends Error {
  constructor(status, code, detail) {
    super(detail);
    this.status = status;
    this.code = code;
  }

  /** True when the request needs a (different) token. */
  get unauthorized() {
    return this.status === 401;
  }
}

function headers(extra = {}) {
  const t = token();
  return t ? { ...extra, Authorization: `Bearer ${t}` } : extra;
}

async function problem(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // not a problem document
  }
  const detail = body?.detail || body?.title || `${response.status} ${response.statusText}`;
  return new ApiError(response.status, body?.code || 'http_error', detail);
}

/** Sends a request; resolves to the parsed JSON (null for 204), rejects with ApiError. */
export async function request(path, { method = 'GET', signal } = {}) {
  let response;
  try {
    response = await fetch(path, { method, headers: headers({ Accept: 'application/json' }), signal });
  } catch (e) {
    if (e.name === 'AbortError') throw e;
    throw new ApiError(0, 'network', `the server did not answer (${e.message})`);
  }
  if (!response.ok) throw await problem(response);
  return response.status === 204 ? null : response.json();
}

/** A result file's bytes, as an ArrayBuffer. */
export async function resultBytes(path, signal) {
  const response = await fetch(path, { headers: headers(), signal });
  if (!response.ok) throw await problem(response);
  return response.arrayBuffer();
}

/**
 * Saves a result file. Without a token the browser downloads the link itself; with one,
 * the file is fetched with the token and handed to the browser as a blob (held in memory
 * until saved: for files of gigabytes, use the API with the token instead).
 */
export async function download(path, name) {
  if (!token()) {
    window.location.assign(path);
    return;
  }
  const response = await fetch(path, { headers: headers() });
  if (!response.ok) throw await problem(response);
  const url = URL.createObjectURL(await response.blob());
  const link = Object.assign(document.createElement('a'), { href: url, download: name });
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/**
 * Submits a job: `form` is a FormData with `file` and `params`; `onProgress(sent, total)`
 * follows the upload. Resolves to the new job, rejects with ApiError.
 */
export function submit(form, onProgress) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open('POST', '/jobs');
    for (const [name, value] of Object.entries(headers({ Accept: 'application/json' }))) xhr.setRequestHeader(name, value);
    xhr.upload.onprogress = (e) => onProgress(e.loaded, e.lengthComputable ? e.total : null);
    xhr.onerror = () => reject(new ApiError(0, 'network', 'the upload was cut off before the server answered'));
    xhr.onload = () => {
      let body = null;
      try {
        body = JSON.parse(xhr.responseText);
      } catch {
        // handled below
      }
      if (xhr.status >= 200 && xhr.status < 300 && body) resolve(body);
      else reject(new ApiError(xhr.status, body?.code || 'http_error', body?.detail || body?.title || `${xhr.status} ${xhr.statusText}`));
    };
    xhr.send(form);
  });
}

/** Splits a Server-Sent-Events text stream into events {event, id, data}. */
export function sseParser(onEvent) {
  let buffer = '';
  let event = { event: 'message', id: null, data: [] };
  return (chunk) => {
    buffer += chunk;
    const lines = buffer.split(/\r\n|\r|\n/);
    buffer = lines.pop();
    for (const line of lines) {
      if (line === '') {
        if (event.data.length) onEvent({ event: event.event, id: event.id, data: event.data.join('\n') });
        event = { event: 'message', id: event.id, data: [] };
      } else if (!line.startsWith(':')) {
        const colon = line.indexOf(':');
        const field = colon < 0 ? line : line.slice(0, colon);
        const value = colon < 0 ? '' : line.slice(colon + 1).replace(/^ /, '');
        if (field === 'event') event.event = value;
        else if (field === 'data') event.data.push(value);
        else if (field === 'id') event.id = value;
      }
    }
  };
}

/** The names of a job's last event. */
export const FINAL_EVENTS = new Set(['completed', 'failed', 'canceled']);

/**
 * Follows a job's events (GET /jobs/{id}/events) until its final event, reconnecting with
 * Last-Event-ID after a cut; `onEvent(name, data)` for each, `onEnd(error)` once when it
 * stops by itself (error null after the final event, or the ApiError that ended it: 401,
 * 404). Returns a function that stops it (then `onEnd` is not called).
 */
export function followJob(id, onEvent, onEnd = () => {}) {
  const controller = new AbortController();
  let lastId = null;
  let delay = 1000;
  (async () => {
    while (!controller.signal.aborted) {
      let ended = false;
      try {
        const extra = { Accept: 'text/event-stream' };
        if (lastId !== null) extra['Last-Event-ID'] = lastId;
        const response = await fetch(`/jobs/${encodeURIComponent(id)}/events`, { headers: headers(extra), signal: controller.signal });
        if (response.status === 204) {
          onEnd(null);
          return;
        }
        if (!response.ok) throw await problem(response);
        delay = 1000;
        const parse = sseParser((e) => {
          lastId = e.id ?? lastId;
          let data = null;
          try {
            data = JSON.parse(e.data);
          } catch {
            return;
          }
          onEvent(e.event, data);
          if (FINAL_EVENTS.has(e.event)) ended = true;
        });
        const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
        while (!ended) {
          const { value, done } = await reader.read();
          if (done) break;
          parse(value);
        }
        reader.cancel().catch(() => {});
        if (ended) {
          onEnd(null);
          return;
        }
      } catch (e) {
        if (controller.signal.aborted) return;
        if (e instanceof ApiError && (e.unauthorized || e.status === 404)) {
          onEnd(e);
          return;
        }
      }
      await new Promise((resolve) => setTimeout(resolve, delay));
      delay = Math.min(delay * 2, 15000);
    }
  })();
  return () => controller.abort();
}
