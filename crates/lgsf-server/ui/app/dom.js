// Small helpers shared by the views: building elements and formatting numbers and times.

/**
 * Creates an element: `attrs` are properties (`class`, `for`, `aria-*` and `data-*` become
 * attributes, `on*` functions listeners), `children` strings or nodes (null skipped).
 */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === null || value === undefined || value === false) continue;
    if (key.startsWith('on') && typeof value === 'function') node.addEventListener(key.slice(2), value);
    else if (key === 'class' || key === 'for' || key.startsWith('aria-') || key.startsWith('data-') || key === 'role') node.setAttribute(key, value);
    else node[key] = value;
  }
  node.append(...children.flat().filter((c) => c !== null && c !== undefined && c !== false));
  return node;
}

/** An SVG element with attributes. */
export function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS('http://www.w3.org/2000/svg', tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
  node.append(...children);
  return node;
}

/** Seconds as "850 ms", "12.3 s", "4 min 05 s" or "1 h 02 min". */
export function duration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return '–';
  if (seconds < 1) return `${Math.round(seconds * 1000)} ms`;
  if (seconds < 60) return `${seconds.toFixed(1)} s`;
  if (seconds < 3600) return `${Math.floor(seconds / 60)} min ${String(Math.round(seconds % 60)).padStart(2, '0')} s`;
  return `${Math.floor(seconds / 3600)} h ${String(Math.floor((seconds % 3600) / 60)).padStart(2, '0')} min`;
}

/** Seconds between two RFC 3339 times (the second defaults to now), or null. */
export function between(from, to) {
  if (!from) return null;
  const end = to ? Date.parse(to) : Date.now();
  return Math.max(0, (end - Date.parse(from)) / 1000);
}

/** Bytes as "512 B", "3.4 MB". */
export function bytes(n) {
  if (n === null || n === undefined) return '–';
  const units = ['B', 'KB', 'MB', 'GB'];
  let i = 0;
  while (n >= 1000 && i < units.length - 1) {
    n /= 1000;
    i += 1;
  }
  return `${i ? n.toFixed(1) : n} ${units[i]}`;
}

/** A count with thousands separators. */
export function count(n) {
  return n === null || n === undefined ? '–' : Number(n).toLocaleString('en-US');
}

/** A local date and time, short. */
export function when(time) {
  return time ? new Date(time).toLocaleString(undefined, { dateStyle: 'short', timeStyle: 'medium' }) : '–';
}

/** A job's progress as {fraction, text}, from its `progress` object (or null). */
function progressOf(progress) {
  if (!progress) return { fraction: 0, text: 'waiting' };
  if (progress.stage === 'done') return { fraction: 1, text: 'done' };
  const total = Math.max(1, progress.total_steps);
  const fraction = Math.min(1, progress.step / total);
  return { fraction, text: `${progress.stage} ${count(progress.step)} / ${count(progress.total_steps)}` };
}

/** The status badge of a job. */
export function statusBadge(status) {
  return el('span', { class: `status status-${status}` }, status);
}

/** A progress bar element with an accessible value; `update(job)` moves it (full once the job succeeded). */
export function progressBar(label) {
  const fill = el('span', { class: 'fill' });
  const text = el('span', { class: 'progress-text' });
  const bar = el('span', { class: 'progress', role: 'progressbar', 'aria-label': label, 'aria-valuemin': '0', 'aria-valuemax': '100' }, fill);
  const node = el('span', { class: 'progress-cell' }, bar, text);
  return {
    node,
    update(job) {
      const { fraction, text: words } = progressOf(job.status === 'succeeded' ? { stage: 'done', step: 1, total_steps: 1 } : job.progress);
      fill.style.width = `${(fraction * 100).toFixed(1)}%`;
      bar.setAttribute('aria-valuenow', String(Math.round(fraction * 100)));
      bar.setAttribute('aria-valuetext', words);
      text.textContent = words;
    },
  };
}

/**
 * A button that acts on a second click within 5 s (the first asks "Confirm …"); made once,
 * so that focus and a click survive re-renders around it.
 */
export function confirmButton(label, attrs, onConfirm) {
  let pending = null;
  const button = el('button', { type: 'button', class: 'danger', ...attrs }, label);
  button.addEventListener('click', () => {
    if (!pending) {
      button.textContent = `Confirm ${label.toLowerCase()}`;
      pending = setTimeout(() => {
        button.textContent = label;
        pending = null;
      }, 5000);
      return;
    }
    clearTimeout(pending);
    pending = null;
    button.textContent = label;
    onConfirm();
  });
  return button;
}
