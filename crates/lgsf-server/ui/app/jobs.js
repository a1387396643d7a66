// The job list (`/`): the upload form, a status filter, the newest jobs a page at a time
// (the API's cursor), live progress of the unfinished ones from their event streams, and
// cancel / delete.

import { ApiError, FINAL_EVENTS, TERMINAL, followJob, request, submit } from './api.js';
import { between, bytes, confirmButton, count, duration, el, progressBar, statusBadge, when } from './dom.js';

const STATUSES = ['enqueued', 'processing', 'succeeded', 'failed', 'canceled'];
// A browser opens at most six HTTP/1.1 connections to a server, for all its tabs: keep
// most of them for requests and other pages.
const MAX_STREAMS = 3;
const FORMATS = '.ply,.xyz,.xyzn,.txt,.pts,.asc,.las,.laz,.e57,.pcd';

/** Renders the list view into `main`; returns its teardown. */
export function showJobs(main, unauthorized) {
  const query = new URLSearchParams(window.location.search);
  const limit = Number(query.get('limit'));
  const state = {
    status: STATUSES.includes(query.get('status')) ? query.get('status') : '',
    cursor: query.get('from') || null,
    pageSize: Number.isInteger(limit) && limit >= 1 && limit <= 100 ? limit : 20,
    earlier: [],
    streams: new Map(),
    rows: new Map(),
    generation: 0,
    stopped: false,
  };
  const announce = el('p', { class: 'sr-only', role: 'status', 'aria-live': 'polite' });
  const tableBody = el('tbody');
  const pager = el('nav', { class: 'pager', 'aria-label': 'Job pages' });
  const listError = el('p', { class: 'error', role: 'alert', hidden: true });
  const filter = el(
    'select',
    { id: 'status-filter', onchange: () => load(filter.value, null, []) },
    el('option', { value: '' }, 'all'),
    STATUSES.map((s) => el('option', { value: s, selected: s === state.status }, s)),
  );

  const fail = (e) => {
    if (e instanceof ApiError && e.unauthorized) {
      unauthorized();
      return true;
    }
    listError.textContent = e.message;
    listError.hidden = false;
    return false;
  };

  function stopStreams() {
    for (const stop of state.streams.values()) stop();
    state.streams.clear();
  }

  /** Opens event streams for unfinished jobs on the page, running ones first, up to MAX_STREAMS at once. */
  function follow() {
    const waiting = [...state.rows.values()]
      .filter((row) => !TERMINAL.includes(row.job.status) && !state.streams.has(row.job.id))
      .sort((a, b) => Number(b.job.status === 'processing') - Number(a.job.status === 'processing'));
    for (const row of waiting.slice(0, Math.max(0, MAX_STREAMS - state.streams.size))) {
      const { id } = row.job;
      const stop = followJob(
        id,
        (name, data) => {
          if (name === 'progress') row.update({ ...row.job, progress: data });
          else if (name === 'snapshot') row.update(data);
          else if (name === 'status') row.update({ ...row.job, ...data });
          else if (FINAL_EVENTS.has(name)) {
            row.update(data);
            announce.textContent = `Job ${row.job.input.name} ${data.status}.`;
          }
        },
        (error) => {
          state.streams.delete(id);
          if (error?.unauthorized) unauthorized();
          else if (!state.stopped) follow();
        },
      );
      state.streams.set(id, stop);
    }
  }

  function jobRow(job) {
    const bar = progressBar(`progress of ${job.input.name}`);
    const cells = {
      status: el('td'),
      progress: el('td', {}, bar.node),
      wait: el('td', { class: 'num' }),
      fit: el('td', { class: 'num' }),
    };
    // made once: a button rebuilt on every event would lose focus and clicks
    const cancel = el('button', { type: 'button', 'aria-label': `Cancel ${job.input.name}`, onclick: () => act('POST', `/jobs/${job.id}/cancel`) }, 'Cancel');
    const remove = confirmButton('Delete', { 'aria-label': `Delete ${job.input.name}` }, () => act('DELETE', `/jobs/${job.id}`));
    const link = el('a', { href: `/ui/jobs/${encodeURIComponent(job.id)}` }, job.input.name);
    const tr = el(
      'tr',
      { 'data-job': job.id },
      el('td', {}, link, el('div', { class: 'muted mono' }, job.id.slice(0, 8))),
      cells.status,
      cells.progress,
      el('td', { class: 'num' }, count(job.input.points)),
      cells.wait,
      cells.fit,
      el('td', {}, when(job.enqueued_at)),
      el('td', { class: 'actions' }, cancel, remove),
    );
    const row = {
      tr,
      job,
      update(next) {
        row.job = next;
        tr.dataset.status = next.status;
        cells.status.replaceChildren(statusBadge(next.status), next.cancel_requested && next.status === 'processing' ? el('div', { class: 'muted' }, 'cancel requested') : '');
        const terminal = TERMINAL.includes(next.status);
        bar.update(next);
        cells.wait.textContent = duration(between(next.enqueued_at, next.started_at));
        cells.fit.textContent = next.started_at ? duration(between(next.started_at, next.finished_at)) : '–';
        cancel.hidden = terminal;
        cancel.disabled = Boolean(next.cancel_requested);
        remove.hidden = !terminal;
      },
    };
    row.update(job);
    return row;
  }

  async function act(method, path) {
    try {
      await request(path, { method });
    } catch (e) {
      // gone already (deleted elsewhere, or expired): the reload below shows it
      if (!(e instanceof ApiError && e.status === 404)) fail(e);
    }
    await load(state.status, state.cursor, state.earlier);
  }

  async function load(status, cursor, earlier) {
    const params = new URLSearchParams({ limit: String(state.pageSize) });
    if (status) params.set('status', status);
    if (cursor) params.set('from', cursor);
    state.generation += 1;
    const generation = state.generation;
    let page;
    try {
      page = await request(`/jobs?${params}`);
    } catch (e) {
      if (generation === state.generation) fail(e);
      return;
    }
    // a later load (another filter, page or action) wins over this one
    if (state.stopped || generation !== state.generation) return;
    listError.hidden = true;
    Object.assign(state, { status, cursor, earlier });
    const shown = new URLSearchParams();
    if (status) shown.set('status', status);
    if (cursor) shown.set('from', cursor);
    if (state.pageSize !== 20) shown.set('limit', String(state.pageSize));
    window.history.replaceState(null, '', shown.size ? `/?${shown}` : '/');
    stopStreams();
    state.rows.clear();
    tableBody.replaceChildren();
    for (const job of page.jobs) {
      const row = jobRow(job);
      state.rows.set(job.id, row);
      tableBody.append(row.tr);
    }
    if (!page.jobs.length) tableBody.append(el('tr', {}, el('td', { colSpan: 8, class: 'muted' }, status ? `No ${status} jobs.` : 'No jobs yet: upload a cloud above.')));
    pager.replaceChildren(
      el('button', { type: 'button', disabled: !cursor, onclick: () => load(status, earlier.at(-1) ?? null, earlier.slice(0, -1)) }, 'Newer'),
      el('button', { type: 'button', disabled: !page.next, onclick: () => load(status, page.next, [...earlier, cursor]) }, 'Older'),
    );
    follow();
  }

  main.append(
    uploadForm(fail),
    el(
      'section',
      { class: 'card', 'aria-labelledby': 'jobs-title' },
      el('div', { class: 'row' }, el('h2', { id: 'jobs-title' }, 'Jobs'), el('label', { for: 'status-filter', class: 'inline' }, 'Status ', filter)),
      listError,
      el(
        'div',
        { class: 'table-wrap' },
        el(
          'table',
          { class: 'jobs' },
          el('thead', {}, el('tr', {}, ['Cloud', 'Status', 'Progress', 'Points', 'Queue wait', 'Fit time', 'Submitted', ''].map((h) => el('th', { scope: 'col' }, h)))),
          tableBody,
        ),
      ),
      pager,
      announce,
    ),
  );
  load(state.status, state.cursor, []);
  return () => {
    state.stopped = true;
    stopStreams();
  };
}

/** The upload form: file (drop or pick), preset, tasks, optional parameters. */
function uploadForm(fail) {
  const file = el('input', { type: 'file', id: 'upload-file', name: 'file', accept: FORMATS, required: true, class: 'sr-only' });
  const chosen = el('span', { class: 'muted', id: 'upload-chosen' }, 'no file chosen');
  const drop = el(
    'label',
    { for: 'upload-file', class: 'drop', 'aria-describedby': 'upload-chosen' },
    el('strong', {}, 'Drop a point cloud here'),
    el('span', {}, ' or click to choose one (PLY, XYZ, LAS/LAZ, E57, PCD)'),
  );
  const preset = el('select', { id: 'upload-preset', name: 'preset' }, ['default', 'fast', 'paper', 'tiny'].map((p) => el('option', { value: p }, p)));
  const tasks = ['normals', 'denoise', 'mesh'].map((t) => el('input', { type: 'checkbox', id: `task-${t}`, name: 'tasks', value: t, checked: t === 'normals' }));
  const extra = el('textarea', { id: 'upload-params', name: 'params', rows: 2, placeholder: '{"max_iter": 2000}', spellcheck: false });
  const submitButton = el('button', { type: 'submit', id: 'upload-submit' }, 'Upload and fit');
  const status = el('p', { class: 'muted', role: 'status', 'aria-live': 'polite' });
  const error = el('p', { class: 'error', role: 'alert', hidden: true });
  const bar = el('progress', { id: 'upload-progress', max: 1, value: 0, hidden: true, 'aria-label': 'upload progress' });

  const pick = (files) => {
    if (!files?.length) return;
    const transfer = new DataTransfer();
    transfer.items.add(files[0]);
    file.files = transfer.files;
    chosen.textContent = `${files[0].name} (${bytes(files[0].size)})`;
  };
  file.addEventListener('change', () => file.files.length && (chosen.textContent = `${file.files[0].name} (${bytes(file.files[0].size)})`));
  drop.addEventListener('dragover', (e) => {
    e.preventDefault();
    drop.classList.add('over');
  });
  drop.addEventListener('dragleave', () => drop.classList.remove('over'));
  drop.addEventListener('drop', (e) => {
    e.preventDefault();
    drop.classList.remove('over');
    pick(e.dataTransfer.files);
  });

  const form = el(
    'form',
    {
      class: 'card upload',
      'aria-labelledby': 'upload-title',
      onsubmit: async (e) => {
        e.preventDefault();
        error.hidden = true;
        let params = {};
        if (extra.value.trim()) {
          try {
            params = JSON.parse(extra.value);
          } catch (err) {
            error.textContent = `The parameters are not JSON: ${err.message}`;
            error.hidden = false;
            extra.focus();
            return;
          }
          if (typeof params !== 'object' || Array.isArray(params) || params === null) {
            error.textContent = 'The parameters must be a JSON object, e.g. {"max_iter": 2000}.';
            error.hidden = false;
            return;
          }
        }
        if (!file.files.length) {
          error.textContent = 'Choose a point cloud first.';
          error.hidden = false;
          return;
        }
        const picked = tasks.filter((t) => t.checked).map((t) => t.value);
        const body = new FormData();
        body.append('file', file.files[0]);
        body.append('params', JSON.stringify({ preset: preset.value, tasks: picked, ...params }));
        submitButton.disabled = true;
        bar.hidden = false;
        try {
          const job = await submit(body, (sent, total) => {
            bar.value = total ? sent / total : 0;
            status.textContent = total ? `Uploading ${bytes(sent)} of ${bytes(total)}` : `Uploading ${bytes(sent)}`;
          });
          status.textContent = 'Uploaded.';
          window.history.pushState(null, '', `/ui/jobs/${encodeURIComponent(job.id)}`);
          window.dispatchEvent(new PopStateEvent('popstate'));
        } catch (err) {
          bar.hidden = true;
          status.textContent = '';
          if (!fail(err)) {
            error.textContent = `The server refused the upload: ${err.message}`;
            error.hidden = false;
          }
        } finally {
          submitButton.disabled = false;
        }
      },
    },
    el('h2', { id: 'upload-title' }, 'New job'),
    file,
    drop,
    chosen,
    el(
      'div',
      { class: 'fields' },
      el('div', {}, el('label', { for: 'upload-preset' }, 'Preset'), preset),
      el('fieldset', {}, el('legend', {}, 'Tasks'), tasks.map((t) => el('label', { class: 'inline', for: t.id }, t, ` ${t.value}`))),
      el('div', { class: 'grow' }, el('label', { for: 'upload-params' }, 'More parameters (JSON, optional)'), extra),
    ),
    el('div', { class: 'row' }, submitButton, bar, status),
    error,
  );
  return form;
}
