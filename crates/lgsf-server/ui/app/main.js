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
  teardown = view(main, askForToken) || (() => {});
}

function route() {
  forget.hidden = !token();
  const job = window.location.pathname.match(/^\/ui\/jobs\/([^/]+)$/);
  if (job) show((node, unauthorized) => showJob(node, decodeURIComponent(job[1]), unauthorized));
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
