// Entry point: picks the view from the address (`/` the job list, `/ui/jobs/{id}` a job),
// and asks for a token whenever the API answers 401, showing no job data until one works.

import { setToken, token } from './api.js';
import { el } from './dom.js';
import { showJobs } from './jobs.js';
import { showJob } from './job.js';

const main = document.getElementById('main');
const forget = document.getElementById('forget-token');
let teardown = () => {};

/** Replaces the main view; `view(main, onUnauthorized)` may return a teardown function. */
function show(view) {
  teardown();
  main.replaceChildren();
  document.title = 'lgsf';
  teardown = view(main, askForToken) || (() => {});
  // a screen reader starts reading the new view, a keyboard user tabs from it
  main.focus({ preventScroll: true });
}

/** The job id in a `/ui/jobs/{id}` address, or null. */
function jobInPath(path) {
  const match = path.match(/^\/ui\/jobs\/([^/]+)$/);
  if (!match) return null;
  try {
    return decodeURIComponent(match[1]);
  } catch {
    return match[1];
  }
}

function route() {
  forget.hidden = !token();
  const id = jobInPath(window.location.pathname);
  if (id !== null) show((node, unauthorized) => showJob(node, id, unauthorized));
  else show(showJobs);
}

/** Forgets every shown job and asks for a token; `rejected` when the last one was refused. */
function askForToken() {
  const rejected = Boolean(token());
  setToken(null);
  forget.hidden = true;
  show((node) => {
    const input = el('input', { type: 'password', id: 'token', name: 'token', autocomplete: 'current-password', required: true });
    const form = el(
      'form',
      {
        class: 'card token-form',
        'aria-labelledby': 'token-title',
        onsubmit: (e) => {
          e.preventDefault();
          setToken(input.value.trim());
          route();
        },
      },
      el('h1', { id: 'token-title' }, 'This server needs an API token'),
      el('p', {}, 'Enter one of the tokens the server was started with (--api-tokens). It is kept for this tab only.'),
      rejected ? el('p', { class: 'error', role: 'alert' }, 'That token was not accepted.') : null,
      el('label', { for: 'token' }, 'API token'),
      input,
      el('button', { type: 'submit' }, 'Continue'),
    );
    node.append(form);
    input.focus();
  });
}

forget.addEventListener('click', () => {
  setToken(null);
  route();
});
window.addEventListener('popstate', route);
route();
