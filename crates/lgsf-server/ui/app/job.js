// One job (`/ui/jobs/{id}`): status, stage and steps with a live loss curve while it fits,
// the attempt history, stage times and the noise ratio from summary.json, every result to
// download, and the 3D view of its preview and mesh.

import { ApiError, FINAL_EVENTS, TERMINAL, download, followJob, request, resultBytes } from './api.js';
import { between, bytes, confirmButton, count, duration, el, progressBar, statusBadge, svg, when } from './dom.js';
const RESULT_LABELS = {
  normals: 'Oriented normals (PLY)',
  denoised: 'Denoised cloud (PLY)',
  mesh: 'Mesh (PLY)',
  mesh_obj: 'Mesh (OBJ)',
  field: 'Fitted field (safetensors)',
  summary: 'Summary (JSON)',
  preview: '3D preview cloud (PLY)',
};

/** Renders job `id` into `main`; returns its teardown. */
export function showJob(main, id, unauthorized) {
  const teardowns = [];
  // set on teardown: work that resolves later must not touch the page or open anything
  const controller = new AbortController();
  const { signal } = controller;
  const loss = lossCurve();
  const bar = progressBar('fit progress');
  const header = el('div', { class: 'row' });
  const facts = el('dl', { class: 'facts' });
  const attempts = el('section', { class: 'card', 'aria-labelledby': 'attempts-title' });
  const summary = el('section', { class: 'card', 'aria-labelledby': 'summary-title', hidden: true });
  const results = el('section', { class: 'card', 'aria-labelledby': 'results-title', hidden: true });
  const viewerCard = el('section', { class: 'card', 'aria-labelledby': 'view-title', hidden: true });
  const error = el('p', { class: 'error', role: 'alert', hidden: true });
  const live = el('p', { class: 'sr-only', role: 'status', 'aria-live': 'polite' });
  let job = null;
  let finished = false;

  const fail = (e) => {
    if (signal.aborted || e.name === 'AbortError') return null;
    if (e instanceof ApiError && e.unauthorized) return unauthorized();
    error.textContent = e instanceof ApiError && e.status === 404 ? `There is no job ${id} (it may have been deleted or expired).` : e.message;
    error.hidden = false;
    return null;
  };

  // made once: a button rebuilt on every event would lose focus and clicks
  const title = el('h1', { id: 'job-title' });
  const cancel = el('button', { type: 'button', onclick: () => act('POST', `/jobs/${encodeURIComponent(id)}/cancel`) }, 'Cancel job');
  const removeButton = confirmButton('Delete job', {}, () => remove());
  header.append(title, el('div', {}, cancel, removeButton));

  function render(next) {
    if (signal.aborted) return;
    job = next;
    document.title = `${job.input.name} · ${job.status} · lgsf`;
    const terminal = TERMINAL.includes(job.status);
    title.replaceChildren(job.input.name, ' ', statusBadge(job.status));
    cancel.hidden = terminal;
    cancel.disabled = Boolean(job.cancel_requested);
    cancel.textContent = job.cancel_requested ? 'Cancel requested' : 'Cancel job';
    removeButton.hidden = !terminal;
    bar.update(job);
    const params = Object.entries(job.params).map(([k, v]) => `${k}: ${JSON.stringify(v)}`).join(', ') || 'defaults';
    facts.replaceChildren(
      ...fact('Job', el('span', { class: 'mono' }, job.id)),
      ...fact('Input', `${count(job.input.points)} points, ${bytes(job.input.bytes)}`),
      ...fact('Parameters', params),
      ...fact('Attempt', `${job.attempt} of at most ${job.max_attempts}`),
      ...fact('Submitted', when(job.enqueued_at)),
      ...fact('Queue wait', duration(between(job.enqueued_at, job.started_at))),
      ...fact('Fit time', job.started_at ? duration(between(job.started_at, job.finished_at)) : '–'),
      ...(job.progress?.stop_reason ? fact('Stopped by', job.progress.stop_reason) : []),
      ...(job.error ? fact('Error', el('span', { class: 'error' }, job.error)) : []),
    );
    if (job.attempts) renderAttempts(attempts, job.attempts);
  }

  async function act(method, path) {
    try {
      await request(path, { method, signal });
      render(await request(`/jobs/${encodeURIComponent(id)}`, { signal }));
    } catch (e) {
      fail(e);
    }
  }

  async function remove() {
    try {
      await request(`/jobs/${encodeURIComponent(id)}`, { method: 'DELETE', signal });
    } catch (e) {
      // already gone (deleted elsewhere, or expired) is what was asked for
      if (!(e instanceof ApiError && e.status === 404)) {
        fail(e);
        return;
      }
    }
    window.history.pushState(null, '', '/');
    window.dispatchEvent(new PopStateEvent('popstate'));
  }

  async function finish() {
    if (finished) return;
    finished = true;
    try {
      render(await request(`/jobs/${encodeURIComponent(id)}`, { signal }));
    } catch (e) {
      fail(e);
      return;
    }
    if (signal.aborted) return;
    live.textContent = `The job ${job.status}.`;
    if (job.status !== 'succeeded') return;
    renderResults(results, job);
    if (job.results.summary) {
      try {
        const fitted = await request(job.results.summary, { signal });
        if (!signal.aborted) renderSummary(summary, fitted);
      } catch (e) {
        fail(e);
      }
    }
    if (signal.aborted) return;
    if (job.results.preview) {
      viewerCard.hidden = false;
      try {
        const { showViewer } = await import('./viewer.js');
        const stop = await showViewer(viewerCard, job, (path) => resultBytes(path, signal));
        if (signal.aborted) stop();
        else teardowns.push(stop);
      } catch (e) {
        if (signal.aborted || e.name === 'AbortError') return;
        if (e instanceof ApiError && e.unauthorized) return unauthorized();
        viewerCard.append(el('p', { class: 'error', role: 'alert' }, `The 3D view could not be shown: ${e.message}`));
      }
    } else {
      viewerCard.hidden = false;
      viewerCard.append(el('h2', { id: 'view-title' }, '3D view'), el('p', { class: 'muted' }, 'This job has no preview.ply (it finished before the server made previews).'));
    }
  }

  main.append(
    el('p', {}, el('a', { href: '/' }, '← All jobs')),
    el('section', { class: 'card', 'aria-labelledby': 'job-title' }, header, error, el('div', { class: 'job-progress' }, bar.node), loss.node, facts),
    live,
    viewerCard,
    summary,
    results,
    attempts,
  );

  request(`/jobs/${encodeURIComponent(id)}`, { signal })
    .then((first) => {
      if (signal.aborted) return null;
      render(first);
      if (TERMINAL.includes(first.status)) return finish();
      if (first.progress?.loss != null) loss.add(first.progress);
      teardowns.push(
        followJob(
          id,
          (name, data) => {
            if (name === 'progress') {
              render({ ...job, progress: data });
              loss.add(data);
            } else if (name === 'snapshot') render({ ...data, attempts: job.attempts });
            else if (name === 'status') render({ ...job, ...data });
            else if (FINAL_EVENTS.has(name)) finish();
          },
          (error) => (error ? fail(error) : finish()),
        ),
      );
      return null;
    })
    .catch(fail);
  return () => {
    controller.abort();
    teardowns.forEach((stop) => stop());
  };
}

function fact(term, value) {
  return [el('dt', {}, term), el('dd', {}, value)];
}

function renderAttempts(section, attempts) {
  const rows = attempts.length
    ? attempts.map((a) => el('tr', {}, el('td', { class: 'num' }, String(a.attempt)), el('td', {}, a.outcome), el('td', {}, when(a.started_at)), el('td', {}, when(a.ended_at)), el('td', {}, a.error || '')))
    : [el('tr', {}, el('td', { colSpan: 5, class: 'muted' }, 'No attempt has ended yet.'))];
  section.replaceChildren(
    el('h2', { id: 'attempts-title' }, 'Attempts'),
    el('div', { class: 'table-wrap' }, el('table', {}, el('thead', {}, el('tr', {}, ['#', 'Outcome', 'Started', 'Ended', 'Error'].map((h) => el('th', { scope: 'col' }, h)))), el('tbody', {}, rows))),
  );
}

function renderSummary(section, s) {
  const stages = new Map();
  for (const [stage, seconds] of s.stage_seconds || []) stages.set(stage, (stages.get(stage) || 0) + seconds);
  const total = [...stages.values()].reduce((a, b) => a + b, 0);
  section.hidden = false;
  section.replaceChildren(
    el('h2', { id: 'summary-title' }, 'Summary'),
    el(
      'dl',
      { class: 'facts' },
      ...fact('Noise ratio', `${Number(s.noise_ratio).toFixed(4)}${s.noisy_profile ? ' (noisy profile)' : ''}`),
      ...fact('Training steps', `${count(s.steps_run)} (${s.stop_reason})`),
      ...fact('Points fitted', `${count(s.fit_points)} of ${count(s.input_points)}; ${count(s.outlier_points)} outliers`),
      ...fact('Orientation', `${s.orientation_source}${s.orientation_inverted ? ', turned outward' : ''}; mean confidence ${Number(s.mean_confidence).toFixed(3)}`),
      ...fact('Local fits', `${count(s.local_fit_points)} plane, ${count(s.jet_points)} jet`),
    ),
    el('h3', {}, 'Stage times'),
    el(
      'table',
      { class: 'stages' },
      el('thead', {}, el('tr', {}, el('th', { scope: 'col' }, 'Stage'), el('th', { scope: 'col' }, 'Time'), el('th', { scope: 'col' }, 'Share'))),
      el(
        'tbody',
        {},
        [...stages].map(([stage, seconds]) => el('tr', {}, el('td', {}, stage), el('td', { class: 'num' }, duration(seconds)), el('td', { class: 'num' }, total ? `${((100 * seconds) / total).toFixed(0)}%` : '–'))),
      ),
    ),
  );
}

function renderResults(section, job) {
  section.hidden = false;
  const items = Object.entries(job.results).map(([key, path]) => {
    const name = path.split('/').pop();
    const size = el('span', { class: 'muted' }, job.result_bytes?.[key] != null ? ` ${bytes(job.result_bytes[key])}` : '');
    const link = el('a', { href: path, download: name, 'data-result': key }, RESULT_LABELS[key] || name);
    link.addEventListener('click', (e) => {
      e.preventDefault();
      download(path, name).catch((err) => (size.textContent = ` download failed: ${err.message}`));
    });
    return el('li', {}, link, ' ', el('code', {}, name), size);
  });
  section.replaceChildren(el('h2', { id: 'results-title' }, 'Results'), el('ul', { class: 'results' }, items));
}

/** The live loss curve: total loss (log scale) against training steps, all rounds in a row. */
function lossCurve() {
  const points = [];
  let offset = 0;
  let last = null;
  const line = svg('polyline', { fill: 'none', class: 'loss-line', 'stroke-width': '2', 'vector-effect': 'non-scaling-stroke' });
  const labels = { max: svg('text', { x: '4', y: '14', class: 'axis' }), min: svg('text', { x: '4', y: '136', class: 'axis' }), steps: svg('text', { x: '596', y: '136', class: 'axis', 'text-anchor': 'end' }) };
  const plot = svg('svg', { viewBox: '0 0 600 140', preserveAspectRatio: 'none', role: 'img', 'aria-label': 'training loss' }, line, labels.max, labels.min, labels.steps);
  const node = el('figure', { class: 'loss', hidden: true }, plot, el('figcaption', {}, 'Training loss (log scale) while the field fits'));
  return {
    node,
    add(progress) {
      if (progress.loss == null || !(progress.loss > 0) || progress.stage !== 'fitting') return;
      if (last && progress.step < last.step) offset += last.step;
      if (last && progress.step === last.step && progress.loss === last.loss) return;
      last = progress;
      points.push([offset + progress.step, Math.log10(progress.loss)]);
      node.hidden = false;
      const xs = points.map((p) => p[0]);
      const ys = points.map((p) => p[1]);
      const [x0, x1] = [Math.min(...xs), Math.max(...xs, Math.min(...xs) + 1)];
      const [y0, y1] = [Math.min(...ys), Math.max(...ys, Math.min(...ys) + 1e-6)];
      line.setAttribute('points', points.map(([x, y]) => `${(4 + (592 * (x - x0)) / (x1 - x0)).toFixed(1)},${(20 + (100 * (y1 - y)) / (y1 - y0)).toFixed(1)}`).join(' '));
      labels.max.textContent = `${(10 ** y1).toPrecision(3)}`;
      labels.min.textContent = `${(10 ** y0).toPrecision(3)}`;
      labels.steps.textContent = `step ${count(x1)}`;
    },
  };
}
