// rlg-sfc page: wires DOM events to the engine (www/engine.js), which owns
// the Rust session and draws the figures, in a Web Worker when it can. The
// numbers, tables and figures all come from Rust; this file only moves them
// into the page, always as text (never as HTML), so file contents cannot run
// as code.
import { createEngine } from './engine.js';
import { checked, fromEngine, isCampaignManifest, toEngine } from './protocol.js';

const $ = (id) => document.getElementById(id);
const statusLine = $('status');
const darkQuery = window.matchMedia('(prefers-color-scheme: dark)');
let engine = null;
let selectedId = null;
let current = null; // last state from the engine
let batchStarted = 0;
let batch = 0;
// The JSON report and the selected run's model as of the engine's last
// update (`exports`), so that their downloads start within the click.
// They are current when the engine has handled every message that changes
// them (`seq`); otherwise the download asks the engine.
let latestExports = null;
let changesSent = 0;
const CHANGES = new Set(['files', 'cancel', 'remove', 'select', 'settings', 'window', 'fitWindow', 'record', 'model', 'clearModel', 'failed', 'canvases']);

// The one polite live region: each message is said once, when it is new
// (the run list, cards and warnings are rebuilt on every update and are
// not live themselves).
let lastAnnounced = '';
function announce(text) {
  if (!text || text === lastAnnounced) return;
  lastAnnounced = text;
  $('announce').textContent = text;
}

// The short status line above the results; red only when rlg-sfc itself
// cannot go on (a file's problem is shown at the file, in the run list).
function setStatus(text, bad = false) {
  statusLine.textContent = text;
  statusLine.classList.toggle('bad', bad);
  announce(text);
}

// The status line for the runs as they are now.
function runsStatus() {
  const list = current?.list ?? [];
  const good = list.filter((r) => r.ok).length;
  const bad = list.length - good;
  if (!list.length) return 'No runs loaded: drop CSV runs anywhere on the page.';
  return `${good} run${good === 1 ? '' : 's'} analysed${bad ? `; ${bad} file${bad === 1 ? '' : 's'} not analysed (the reason is in the run list)` : ''}.`;
}

// Restores the keyboard focus after a list is rebuilt: to the control with
// the same `data-focus` key, or (its run removed) to the one now in its place.
function keepFocus(container, rebuild) {
  const active = document.activeElement;
  const key = container.contains(active) ? active?.dataset?.focus : undefined;
  const all = () => [...container.querySelectorAll('[data-focus]')];
  const index = key ? all().findIndex((n) => n.dataset.focus === key) : -1;
  rebuild();
  if (!key) return;
  const same = all().find((n) => n.dataset.focus === key);
  if (same) { same.focus(); return; }
  const kind = key.split(':')[0];
  const peers = all().filter((n) => n.dataset.focus.startsWith(kind + ':'));
  const next = peers[Math.min(Math.max(0, Math.floor(index / 2)), peers.length - 1)] ?? all()[0];
  (next ?? $('file-input')).focus();
}

globalThis.rlgSfcPanic = (message) => setStatus(message, true);

function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(props)) {
    if (key === 'class') node.className = value;
    else if (key === 'dataset') Object.assign(node.dataset, value);
    else if (key.startsWith('on')) node.addEventListener(key.slice(2), value);
    else if (value !== undefined && value !== null) node.setAttribute(key, value);
  }
  for (const child of children) {
    if (child === null || child === undefined) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

function downloadBlob(filename, blob) {
  const url = URL.createObjectURL(blob);
  const a = el('a', { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

function stem(name) {
  return name.replace(/\.[^.]*$/, '').replace(/[^A-Za-z0-9._-]+/g, '_').slice(0, 80) || 'run';
}

// ---- the engine -------------------------------------------------------------

// Each message carries the number of the last change sent (see latestExports).
function numbered(message) {
  if (CHANGES.has(message.type)) changesSent++;
  return { ...message, seq: changesSent };
}

// A download's name says whose record it is: the gyro's serial (when
// given), the run (and how many more the report holds) and the UTC date,
// e.g. RLG-0042_run-7_2026-12-25-report.json.
function recordStem(name, whole) {
  const serial = stem($('gyro-serial').value.trim()).replace(/^_+|_+$/g, '').slice(0, 40);
  const more = whole ? (current?.list ?? []).filter((r) => r.ok).length - 1 : 0;
  const run = more > 0 ? `${stem(name)}+${more}` : stem(name);
  return [serial, run, new Date().toISOString().slice(0, 10)].filter(Boolean).join('_');
}
const exportNames = (kind, name) => ({
  json: `${recordStem(name, true)}-report.json`, html: `${recordStem(name, true)}-report.html`,
  csv: `${recordStem(name, false)}-series.csv`, model: `${recordStem(name, false)}-model.json`,
})[kind];
const exportTypes = { json: 'application/json', html: 'text/html', csv: 'text/csv', model: 'application/json' };

// A download started within the click from the texts the page holds, or
// (not yet current, or another kind) asked of the engine.
function download(kind) {
  const ready = latestExports && latestExports.seq === changesSent ? latestExports[kind] : null;
  if (typeof ready === 'string') {
    downloadBlob(exportNames(kind, latestExports.name), new Blob([ready], { type: exportTypes[kind] }));
  } else {
    engine.post(toEngine.export(kind));
  }
}

function startEngine(onMessage) {
  // A module worker needs an http(s) origin; from file:// (the single-file
  // build) the engine runs on this thread.
  if (typeof Worker !== 'undefined' && location.protocol !== 'file:') {
    const worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    worker.onmessage = (event) => onMessage(event.data);
    worker.onerror = (event) => onMessage(fromEngine.crashed(event.message ?? 'the analysis worker failed', null, null));
    return { post: (message, transfer) => worker.postMessage(numbered(message), transfer ?? []), inWorker: true, terminate: () => worker.terminate() };
  }
  const local = createEngine((message) => setTimeout(() => onMessage(message), 0));
  return { post: (message) => local.handle(numbered(message)), inWorker: false, terminate: () => {} };
}

// ---- figures ------------------------------------------------------------------

const canvasKeys = new Map(); // canvas element -> engine key

function cssSize(canvas) {
  const r = canvas.getBoundingClientRect();
  return [Math.round(r.width), Math.round(r.height)];
}

let resizeObserver = null;

const figureTitles = new Map(); // figure id -> title

function buildFigures(figures) {
  const box = $('figures');
  for (const [id, title] of figures) {
    figureTitles.set(id, title);
    const canvas = el('canvas', { class: 'plot', id: `fig-${id}`, role: 'img', 'aria-label': title });
    const png = el('button', { type: 'button', class: 'png', 'aria-label': `Download PNG: ${title}`, onclick: () => engine.post(toEngine.png(`fig-${id}`)) }, 'PNG');
    const canvasBox = el('div', { class: 'canvas-box', dataset: { key: `fig-${id}` } }, canvas);
    box.append(el('figure', { class: 'figure' }, el('figcaption', {}, el('span', {}, title), png), canvasBox));
    canvasKeys.set(canvas, `fig-${id}`);
    wirePointer(canvasBox);
  }
  canvasKeys.set($('compare-canvas'), 'compare');
  canvasKeys.set($('model-allan'), 'model-allan');
  canvasKeys.set($('plan-canvas'), 'plan');
  let pending = {};
  let frame = 0;
  resizeObserver = new ResizeObserver((entries) => {
    for (const entry of entries) {
      const key = canvasKeys.get(entry.target);
      const [w, h] = cssSize(entry.target);
      if (key && w > 0 && h > 0) pending[key] = [w, h];
    }
    cancelAnimationFrame(frame);
    frame = requestAnimationFrame(() => {
      if (Object.keys(pending).length) engine.post(toEngine.resize(pending, window.devicePixelRatio || 1));
      pending = {};
    });
  });
  for (const canvas of canvasKeys.keys()) resizeObserver.observe(canvas);
  darkQuery.addEventListener('change', () => engine.post(toEngine.theme(darkQuery.matches)));
  handOverCanvases();
}

// Gives the engine the figures' canvases. A canvas hands its drawing over
// only once, so a restarted engine gets fresh canvases in their places.
function handOverCanvases(fresh = false) {
  if (fresh) {
    for (const [canvas, key] of [...canvasKeys]) {
      const replacement = canvas.cloneNode(false);
      canvas.replaceWith(replacement);
      canvasKeys.delete(canvas);
      canvasKeys.set(replacement, key);
      resizeObserver?.unobserve(canvas);
      resizeObserver?.observe(replacement);
    }
  }
  const transfer = [];
  const list = [];
  const sizes = {};
  for (const [canvas, key] of canvasKeys) {
    sizes[key] = cssSize(canvas);
    const offscreen = canvas.transferControlToOffscreen();
    list.push([key, offscreen]);
    transfer.push(offscreen);
  }
  engine.post(toEngine.canvases(list, sizes, window.devicePixelRatio || 1, darkQuery.matches), transfer);
}

// ---- zoom by drag, readout on hover --------------------------------------------

const layouts = new Map(); // engine key -> the figure's layout (CSS px), as last drawn

// The time-axis panel of a figure under a pointer at CSS x, y of its canvas.
function timePanel(key, x, y) {
  return layouts.get(key)?.panels.find((p) => p.time_axis && x >= p.rect[0] && x <= p.rect[2] && y >= p.rect[1] - 4 && y <= p.rect[3] + 40);
}

const hoursAt = (p, x) => p.x_range[0] + ((x - p.rect[0]) / (p.rect[2] - p.rect[0])) * (p.x_range[1] - p.x_range[0]);

let readoutFor = null; // the figure key whose readout is awaited
let readoutFrame = 0;

// Each time figure's crosshair and floating readout, by engine key: the
// pointer over one time axis shows the same instant in every time figure.
const pointerMarks = new Map(); // key -> { cursor, readout }

// Shows the crosshair at `hours` in every time figure (none for null);
// the figure under the pointer has it at the pointer's x already.
function showCrosshairs(hours, exceptKey) {
  for (const [key, { cursor, readout }] of pointerMarks) {
    if (key === exceptKey) continue;
    readout.hidden = true;
    const panel = hours === null ? null : layouts.get(key)?.panels.find((p) => p.time_axis);
    const [t0, t1] = panel?.x_range ?? [0, 0];
    cursor.hidden = !panel || hours < t0 || hours > t1;
    if (!cursor.hidden) cursor.style.left = `${panel.rect[0] + ((hours - t0) / (t1 - t0)) * (panel.rect[2] - panel.rect[0])}px`;
  }
}

// The readout floats beside the pointer, on the side with room.
function placeReadout(readout, box, x, y) {
  const width = box.clientWidth;
  readout.style.left = x < width * 0.6 ? `${x + 14}px` : '';
  readout.style.right = x < width * 0.6 ? '' : `${width - x + 14}px`;
  readout.style.top = `${Math.max(0, y - 44)}px`;
}

function wirePointer(box) {
  const key = box.dataset.key;
  const selection = el('div', { class: 'selection', hidden: '' });
  const cursor = el('div', { class: 'cursor', hidden: '' });
  const readout = el('p', { class: 'readout', id: `readout-${key.replace(/^fig-/, '')}`, hidden: '', 'aria-hidden': 'true' });
  box.append(selection, cursor, readout);
  pointerMarks.set(key, { cursor, readout });
  let drag = null; // { panel, x0 }
  const local = (e) => { const r = box.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
  box.addEventListener('pointerdown', (e) => {
    const [x, y] = local(e);
    const panel = timePanel(key, x, y);
    if (!panel || e.button !== 0) return;
    drag = { panel, x0: x };
    box.setPointerCapture(e.pointerId);
    e.preventDefault();
  });
  box.addEventListener('pointermove', (e) => {
    const [x, y] = local(e);
    if (drag) {
      const [a, b] = [Math.max(drag.panel.rect[0], Math.min(drag.x0, x)), Math.min(drag.panel.rect[2], Math.max(drag.x0, x))];
      selection.hidden = false;
      selection.style.left = `${a}px`;
      selection.style.width = `${b - a}px`;
    }
    const panel = drag?.panel ?? timePanel(key, x, y);
    cursor.hidden = !panel;
    if (!panel) { readout.hidden = true; showCrosshairs(null); return; }
    const cx = Math.max(panel.rect[0], Math.min(panel.rect[2], x));
    cursor.style.left = `${cx}px`;
    placeReadout(readout, box, cx, y);
    showCrosshairs(hoursAt(panel, cx), key);
    readoutFor = key;
    cancelAnimationFrame(readoutFrame);
    readoutFrame = requestAnimationFrame(() => engine.post(toEngine.readout(hoursAt(panel, cx))));
  });
  const end = (e) => {
    if (!drag) return;
    const [x] = local(e);
    const { panel, x0 } = drag;
    drag = null;
    selection.hidden = true;
    if (Math.abs(x - x0) < 5) return;
    const clamp = (v) => Math.max(panel.rect[0], Math.min(panel.rect[2], v));
    zoomTo([hoursAt(panel, clamp(Math.min(x0, x))), hoursAt(panel, clamp(Math.max(x0, x)))]);
  };
  box.addEventListener('pointerup', end);
  box.addEventListener('pointercancel', () => { drag = null; selection.hidden = true; });
  box.addEventListener('pointerleave', () => {
    if (drag) return;
    cursor.hidden = true;
    readout.hidden = true;
    readoutFor = null;
    showCrosshairs(null);
  });
  box.addEventListener('dblclick', () => zoomTo(null));
}

function zoomTo(hours) {
  $('window-error').textContent = '';
  engine.post(toEngine.window(hours));
}

function showReadout(r) {
  const box = readoutFor && pointerMarks.get(readoutFor)?.readout;
  if (!box || !r || pointerMarks.get(readoutFor).cursor.hidden) return;
  const n = (v, d) => Number(v).toFixed(d);
  box.textContent = `rev. ${r.revolution} · t = ${n(r.t_h, 4)} h · ω = ${n(r.rate_deg_h, 3)} deg/h · Θ = ${n(r.theta_arcsec, 3)} arcsec · residual ${n(r.residual_arcsec, 4)} arcsec · corrected ω ${n(r.corrected_rate_deg_h, 3)} deg/h`;
  box.hidden = false;
}

// ---- recovery -------------------------------------------------------------------

// Every file given to the engine, in order, so that a restarted engine gets
// them again (all but the one it failed on, and those the user removed).
const sentFiles = []; // { key, file, removed }
let lastModel = null; // { name, text } of the saved model applied, if any
let restarting = null; // { key, name, message } while a new engine starts

let restartTimes = [];

function restartEngine(msg) {
  restartTimes = [...restartTimes.filter((t) => performance.now() - t < 60_000), performance.now()];
  if (!engine.inWorker || restartTimes.length > 3) {
    setStatus(`rlg-sfc failed (${msg.message}); reload the page to go on.`, true);
    return;
  }
  // A failure outside any file (drawing a run's figures) is blamed on the
  // run shown, so that the restarted engine does not meet it again.
  if (msg.key === null && current?.view?.name) {
    const shown = sentFiles.find((s) => !s.removed && s.file.name === current.view.name);
    if (shown) msg = { ...msg, key: shown.key, name: shown.file.name };
  }
  engine.terminate();
  restarting = msg;
  setStatus(`rlg-sfc failed${msg.name ? ` on ${msg.name}` : ''} and is restarting without it…`, true);
  engine = startEngine(onMessage);
  engine.post(toEngine.init(globalThis.rlgSfcWasm));
}

// After the restarted engine has analysed its example: the settings as
// shown, the failed file with its error, then every other file again.
function resumeAfterRestart() {
  const failed = restarting;
  restarting = null;
  postSettings();
  const again = sentFiles.filter((s) => !s.removed && s.key !== failed.key);
  if (failed.key !== null) {
    const entry = sentFiles.find((s) => s.key === failed.key);
    if (entry) entry.removed = true;
  }
  if (lastModel) engine.post(toEngine.model(lastModel.name, lastModel.text));
  if ($('gyro-serial').value || $('operator').value) engine.post(toEngine.record($('gyro-serial').value, $('operator').value));
  if (failed.name) engine.post(toEngine.failed(failed.name, failed.message));
  if (again.length) {
    totalInBatch = again.length;
    batchStarted = performance.now();
    document.body.dataset.state = 'busy';
    engine.post(toEngine.files(again.map((s) => s.file), ++batch));
    again.forEach((s, k) => { s.key = `${batch}-${k}`; });
  }
  document.body.dataset.restarts = String(Number(document.body.dataset.restarts ?? 0) + 1);
}

function markRemoved(name) {
  const entry = sentFiles.find((s) => !s.removed && s.file.name === name);
  if (entry) entry.removed = true;
}

// ---- views --------------------------------------------------------------------

function renderList(state, queueItems = lastQueue) {
  const list = $('run-list');
  keepFocus(list, () => fillList(list, state, queueItems));
}

// The run list's items by key, with what they show: a redraw (once a frame
// while a batch is read) replaces only the items that changed, so that a
// drop of hundreds of files does not rebuild and re-lay out hundreds of
// items every frame.
const listItems = new Map();

function listItem(key, shown, make) {
  const have = listItems.get(key);
  if (have && have.shown === shown) return have.node;
  const node = make();
  listItems.set(key, { shown, node });
  return node;
}

function fillList(list, state, queueItems) {
  const wanted = [];
  for (const run of state.list) {
    const selected = run.id === state.selected;
    const shown = JSON.stringify([run.name, run.ok, selected, run.summary, run.error, run.warning]);
    wanted.push(listItem(`run:${run.id}`, shown, () => runItem(run, selected)));
  }
  for (const q of queueItems) {
    const label = q.state === 'reading' ? `reading ${Math.round(100 * q.fraction)}%` : q.state === 'analysing' ? 'analysing…' : 'waiting';
    wanted.push(listItem(`pending:${q.key}`, JSON.stringify([q.name, q.size, label]), () => pendingItem(q, label)));
  }
  const keep = new Set(wanted);
  for (const [key, { node }] of listItems) if (!keep.has(node)) listItems.delete(key);
  // Put the wanted items in order, moving only those out of place.
  let at = list.firstChild;
  for (const node of wanted) {
    if (node === at) at = at.nextSibling;
    else list.insertBefore(node, at);
  }
  while (at) {
    const next = at.nextSibling;
    at.remove();
    at = next;
  }
}

function runItem(run, selected) {
  const item = el('li', { class: 'run-item' + (selected ? ' selected' : ''), dataset: { runId: run.id, ok: run.ok } });
  const select = el('button', {
    type: 'button', class: 'select ' + (run.ok ? 'mark-ok' : 'mark-bad'),
    'aria-current': selected ? 'true' : 'false',
    dataset: { focus: `select:${run.id}` },
    onclick: () => engine.post(toEngine.select(run.id)),
  }, run.name);
  const remove = el('button', {
    type: 'button', class: 'remove', 'aria-label': `Remove ${run.name}`, title: 'Remove this run',
    dataset: { focus: `remove:${run.id}` },
    onclick: () => { markRemoved(run.name); engine.post(toEngine.remove(run.id)); },
  }, '×');
  item.append(select, remove, el('span', { class: 'meta' }, run.summary));
  if (run.error) item.append(el('span', { class: 'err' }, run.error));
  if (run.warning) item.append(el('span', { class: 'warn' }, run.warning));
  return item;
}

function pendingItem(q, label) {
  return el('li', { class: 'run-item pending', dataset: { pending: q.key } },
    el('span', { class: 'select' }, q.name),
    el('button', { type: 'button', class: 'remove', 'aria-label': `Cancel ${q.name}`, title: 'Cancel', onclick: () => { const e = sentFiles.find((s) => s.key === q.key); if (e) e.removed = true; engine.post(toEngine.cancel(q.key)); } }, '×'),
    el('span', { class: 'meta' }, `${(q.size / 1e6).toFixed(1)} MB · ${label}`));
}

function renderRun(view) {
  $('run-view').hidden = !view;
  if (!view) return;
  $('run-name').textContent = view.name;
  $('example-badge').hidden = !view.example;
  // The temperature figure, for runs with a temperature column only.
  const temperatureFigure = $('fig-temperature')?.closest('figure');
  if (temperatureFigure) temperatureFigure.hidden = !view.has_temperature;
  lastKnNote = view.kn_warning ? `${view.kn_note}. Warning: ${view.kn_warning}.` : view.kn_note;
  lastKnWarn = Boolean(view.kn_warning);
  if (!settingsProblem) showKnNote(lastKnNote, lastKnWarn);
  if (view.kn_warning) announce(`K_n warning: ${view.kn_warning}`);
  $('warnings').replaceChildren(...view.warnings.map((w) => el('li', {}, w)));
  $('terms').replaceChildren(...view.cards.map(term));
  $('cards').replaceChildren(...view.cards.map(card));
  for (const [id, text] of view.figure_text) {
    const canvas = [...canvasKeys].find(([, k]) => k === `fig-${id}`)?.[0];
    if (canvas) canvas.setAttribute('aria-label', `${figureTitles.get(id) ?? id}. ${text}`);
  }
  $('numbers').tBodies[0].replaceChildren(...view.rows.map((r) =>
    el('tr', {}, el('td', {}, r.quantity), el('td', { class: 'v' }, r.value), el('td', {}, r.unit), el('td', { class: 'unc' }, r.uncertainty))));
  $('verdicts').replaceChildren(...view.verdicts.map((v) => el('li', {}, v)), el('li', {}, view.noise));
  $('notes').replaceChildren(...view.notes.map((n) => el('li', {}, n)));
}

const VERDICT_FLAGS = { not_supported: 'not supported', not_identifiable: 'not identifiable', doubtful: 'doubtful' };

// A headline number: value and unit inside the card, rounded to its
// uncertainty; a number from a term the run does not support (or an α it
// cannot identify) is marked, with the reason.
function card(c) {
  const flag = VERDICT_FLAGS[c.verdict];
  return el('div', { class: flag ? 'card unsure' : 'card', role: 'listitem', dataset: { verdict: c.verdict } },
    el('div', { class: 'label' }, el('span', {}, c.label), flag ? el('span', { class: 'flag' }, flag) : null),
    el('div', { class: 'value' }, el('span', { class: 'num' }, c.value), el('span', { class: 'unit' }, c.unit)),
    c.plus_minus ? el('div', { class: 'pm' }, `${c.plus_minus} ${c.unit}`) : null,
    flag ? el('div', { class: 'reason' }, c.reason) : null,
    el('div', { class: 'detail' }, c.interval || c.detail),
    c.interval ? el('div', { class: 'detail' }, c.detail) : null,
    c.other ? el('div', { class: 'detail other' }, c.other) : null);
}

// A term on one line of the strip: symbol, value ± σ, unit and verdict. A
// value its verdict does not support is shown small and grey, flagged; the
// reasons are in the cards of the disclosure below.
function term(c) {
  const flag = VERDICT_FLAGS[c.verdict];
  const said = flag ? `${flag}: ${c.reason}` : 'supported by the run';
  return el('li', { class: flag ? 'term unsure' : 'term', dataset: { verdict: c.verdict }, title: `${c.label}: ${said}` },
    el('span', { class: 'sym' }, c.symbol),
    el('span', { class: 'num' }, c.value),
    c.plus_minus ? el('span', { class: 'pm' }, c.plus_minus) : null,
    el('span', { class: 'unit' }, c.unit),
    el('span', { class: flag ? 'mark bad' : 'mark ok' }, flag ?? '✓'),
    el('span', { class: 'visually-hidden' }, ` (${c.label}; ${said})`));
}

let lastKnNote = '';
let lastKnWarn = false;
let settingsProblem = null; // the field whose value cannot be used, if any

function showKnNote(text, warn) {
  $('kn-note').textContent = text;
  $('kn-note').classList.toggle('warn', warn);
}

function renderModel(view) {
  $('model-view').hidden = !view;
  $('clear-model').hidden = !view;
  if (!view) return;
  $('model-source').textContent = view.error ? `${view.source}: ${view.error}` : view.source;
  $('model-warnings').replaceChildren(...view.warnings.map((w) => el('li', {}, w)));
  $('model-table').tBodies[0].replaceChildren(...view.rows.map(([q, before, after, unit]) =>
    el('tr', {}, el('td', {}, q), el('td', { class: 'v' }, before), el('td', { class: 'v' }, after), el('td', {}, unit))));
}

function renderComparison(cmp, selected) {
  const show = cmp.rows.length >= 2;
  $('comparison').hidden = !show;
  document.body.classList.toggle('comparing', show);
  if (!show) return;
  const table = $('compare-table');
  table.tHead.replaceChildren(el('tr', {}, el('th', { scope: 'col' }, '#'), ...cmp.columns.map((c, i) => el('th', { scope: 'col', class: i ? 'v' : '' }, c))));
  const rows = cmp.rows.map((r) => el('tr', { class: r.id === selected ? 'selected' : '', dataset: { runId: r.id } },
    el('td', {}, el('span', { class: `swatch c${(r.number - 1) % 7} ${['', 'ring', 'cross'][Math.min(2, Math.floor((r.number - 1) / 7))]}`, 'aria-hidden': 'true' }), String(r.number)),
    el('th', { scope: 'row' }, el('button', {
      type: 'button', class: 'select-run', 'aria-current': r.id === selected ? 'true' : 'false', title: r.name,
      dataset: { focus: `cmp:${r.id}` }, onclick: () => engine.post(toEngine.select(r.id)),
    }, r.name)),
    ...r.cells.map((c) => el('td', { class: c.verdict === 'ok' ? 'v' : 'v unsure', title: c.reason || null }, c.text,
      c.verdict === 'ok' ? null : el('span', { class: 'visually-hidden' }, ` (${VERDICT_FLAGS[c.verdict]}: ${c.reason})`)))));
  const foot = (cells) => el('tr', {}, ...cells.map((c, i) => el(i ? 'td' : 'th', i ? { class: 'v' } : { scope: 'row', colspan: '2' }, c)));
  keepFocus(table, () => {
    table.tBodies[0].replaceChildren(...rows);
    table.tFoot.replaceChildren(...cmp.footer.map(foot));
  });
}

function renderWindow(win) {
  // To a thousandth of the window's width: 0.310 h, not 0.310205.
  const decimals = win ? Math.max(0, Math.min(6, Math.ceil(-Math.log10(Math.max(win[1] - win[0], 1e-9) / 1000)))) : 0;
  const h = (v) => v.toFixed(decimals);
  $('window-from').value = win ? h(win[0]) : '';
  $('window-to').value = win ? h(win[1]) : '';
  $('window-fit').disabled = !win;
  $('window-note').textContent = win ? `Figures zoomed to ${h(win[0])} … ${h(win[1])} h (double-click a figure or choose "Whole run" to undo); the numbers are the whole run's.` : '';
}

function render(state) {
  if (state.partial) {
    // The run list only (a file of a batch): the rest stays as it is, and
    // the list is redrawn with the queue, at most once a frame.
    current = { ...(current ?? { view: null, comparison: null, model: null }), list: state.list, selected: state.selected };
    selectedId = state.selected;
    renderQueue(lastQueue);
    document.body.dataset.runs = String(state.list.length);
    return;
  }
  current = state;
  selectedId = state.selected;
  renderList(state);
  renderRun(state.view);
  renderModel(state.model);
  renderComparison(state.comparison, state.selected);
  renderWindow(state.window);
  document.body.dataset.runs = String(state.list.length);
  if (state.reason === 'remove') setStatus(runsStatus());
  if (state.reason === 'fit') setStatus(`${runsStatus()} The window fit is shown: ${state.view?.name ?? ''}.`);
  if (state.reason === 'select' || state.reason === 'window') $('window-error').textContent = '';
}

// ---- progress -------------------------------------------------------------------

let lastQueue = [];

// The queue changes with every chunk read: the page redraws it (and the run
// list it is part of) at most once a frame, so that a drop of hundreds of
// files does not rebuild hundreds of list items hundreds of times.
let queueFrame = 0;
function renderQueue(items) {
  lastQueue = items;
  if (!queueFrame) queueFrame = requestAnimationFrame(() => { queueFrame = 0; drawQueue(lastQueue); });
}

function drawQueue(items) {
  const box = $('progress');
  box.hidden = items.length === 0;
  if (current) renderList(current, items);
  if (!items.length) return;
  const total = totalInBatch || items.length;
  const done = Math.max(0, total - items.length);
  const head = items[0];
  const fraction = (done + (head.state === 'analysing' ? 0.95 : head.fraction * 0.9)) / total;
  $('progress-bar').value = Math.min(1, fraction);
  $('progress-text').textContent = `${head.state === 'analysing' ? 'Analysing' : head.state === 'reading' ? 'Reading' : 'Waiting for'} ${head.name}` +
    (total > 1 ? ` (${done + 1} of ${total})` : '') + (head.state === 'reading' ? ` — ${Math.round(100 * head.fraction)}%` : '');
}

let totalInBatch = 0;

// ---- messages from the engine -------------------------------------------------

function onMessage(msg) {
  switch (checked(fromEngine, msg).type) {
    case 'figures':
      if (canvasKeys.size) handOverCanvases(true);
      else buildFigures(msg.figures);
      break;
    case 'crashed':
      restartEngine(msg);
      break;
    case 'ready':
      if (restarting) {
        resumeAfterRestart();
        break;
      }
      document.body.dataset.state = 'ready';
      statusLine.title = `Example analysed in ${Math.round(msg.ms)} ms${engine.inWorker ? ' in a background worker' : ''}.`;
      setStatus('Showing a simulated example run. Drop your own CSV runs anywhere on the page.');
      break;
    case 'state':
      render(msg);
      break;
    case 'queue':
      renderQueue(msg.items);
      break;
    case 'drawn':
      if (msg.errors.length) setStatus(`A figure could not be drawn: ${msg.errors.join('; ')}`);
      // The backing-store size of each figure (CSS size × devicePixelRatio),
      // and where its panels are (for zoom and readout, and the tests).
      for (const [key, w, h] of msg.backing) {
        const canvas = [...canvasKeys].find(([, k]) => k === key)?.[0];
        if (canvas) canvas.dataset.backing = `${w}x${h}`;
      }
      for (const [key, layout] of Object.entries(msg.layouts ?? {})) {
        layouts.set(key, layout);
        const canvas = [...canvasKeys].find(([, k]) => k === key)?.[0];
        if (canvas) canvas.dataset.layout = JSON.stringify(layout);
      }
      document.body.dataset.drawn = String(Number(document.body.dataset.drawn ?? 0) + 1);
      break;
    case 'batch': {
      const ms = Math.round(performance.now() - batchStarted);
      totalInBatch = 0;
      document.body.dataset.lastMs = String(ms);
      document.body.dataset.phasesMs = JSON.stringify(Object.fromEntries(Object.entries(msg.phases ?? {}).map(([k, v]) => [k, Math.round(v)])));
      document.body.dataset.state = 'ready';
      statusLine.title = `The last ${msg.analysed + msg.failed} file${msg.analysed + msg.failed === 1 ? '' : 's'} read, analysed and drawn in ${ms} ms.`;
      setStatus(runsStatus());
      break;
    }
    case 'settings':
      showSettingsProblem(null, '');
      setStatus(`Re-analysed with ${msg.kn === undefined ? 'K_n from each file' : `K_n = ${msg.kn}`}, θ = ${msg.theta}° and the ${msg.estimator === 'ml' ? 'maximum-likelihood' : 'paper\'s'} estimate.`);
      break;
    case 'readout':
      showReadout(msg.readout);
      break;
    case 'plan':
      showPlan(msg.view);
      break;
    case 'export':
      downloadBlob(exportNames(msg.kind, msg.name), new Blob([msg.text], { type: exportTypes[msg.kind] }));
      break;
    case 'exports':
      latestExports = msg;
      break;
    case 'png':
      downloadBlob(`${stem(msg.name)}-${msg.key.replace(/^fig-/, '')}.png`, msg.blob);
      break;
    case 'error':
      if (['kn', 'theta', 'latitude', 'lock_in', 'settings'].includes(msg.where)) showSettingsProblem(msg.where, msg.message);
      else if (msg.where === 'window') { $('window-error').textContent = msg.message; announce(msg.message); }
      else if (msg.where === 'model') { $('model-error').textContent = msg.message; announce(msg.message); }
      else setStatus(msg.message, true);
      break;
    default:
      break;
  }
}

// ---- plan the next run --------------------------------------------------------------

const planInputs = () => [...$('plan-form').querySelectorAll('input[data-term]')];

// The panel's targets as typed ({term key: text}); the engine checks them.
function planTargets() {
  return Object.fromEntries(planInputs().map((input) => [input.dataset.term, input.value]));
}

function sendPlan() {
  engine?.post($('plan-box').open ? toEngine.plan(planTargets()) : toEngine.plan(null));
}

function showPlan(view) {
  const result = $('plan-result');
  const error = $('plan-error');
  for (const input of planInputs()) input.removeAttribute('aria-invalid');
  if (!view) {
    result.textContent = '';
    error.textContent = '';
    return;
  }
  result.textContent = view.ok ? view.text : '';
  error.textContent = view.ok ? '' : view.text;
  if (!view.ok && view.field) $(`plan-${view.field}`)?.setAttribute('aria-invalid', 'true');
  document.body.dataset.planH = view.recommended_h ?? '';
  if (view.ok) $('plan-canvas').setAttribute('aria-label', view.figure_label);
  announce(view.text);
}

$('plan-box').addEventListener('toggle', sendPlan);
$('plan-form').addEventListener('submit', (event) => {
  event.preventDefault();
  sendPlan();
});
$('plan-form').addEventListener('change', sendPlan);

// ---- input ------------------------------------------------------------------------

function addFiles(fileList) {
  const files = [...fileList];
  if (!files.length) return;
  batchStarted = performance.now();
  totalInBatch += files.length;
  document.body.dataset.state = 'busy';
  setStatus(`Reading ${files.length} file${files.length > 1 ? 's' : ''}…`);
  engine.post(toEngine.files(files, ++batch));
  files.forEach((file, k) => sentFiles.push({ key: `${batch}-${k}`, file, removed: false }));
}

function parseNumber(text) {
  const t = text.trim().replace(',', '.');
  if (t === '') return undefined;
  const v = Number(t);
  return Number.isFinite(v) ? v : NaN;
}

// K_n and θ as typed; the engine checks them (rlg_sfc::settings, the one
// check) and answers with an error at the field that cannot be used.
let settingsTimer = 0;
function onSettings() {
  clearTimeout(settingsTimer);
  settingsTimer = setTimeout(() => {
    postSettings();
  }, 200);
}

// The Parameters panel's settings as typed: K_n, θ, the estimator, the
// latitude and the lock-in threshold (empty fields are `undefined`).
function postSettings() {
  const theta = parseNumber($('theta-deg').value);
  engine.post(toEngine.settings(
    parseNumber($('kn').value),
    theta === undefined ? NaN : theta,
    $('estimator').value,
    parseNumber($('latitude-deg').value),
    parseNumber($('lock-in-deg-h').value),
  ));
}

// A setting that cannot be used: said at its field, once; the numbers stay
// those of the last usable settings, and the K_n note and the status say so.
function showSettingsProblem(field, message) {
  settingsProblem = field;
  $('param-error').textContent = message;
  if (field) {
    showKnNote(`Not applied: the numbers shown are from the last usable settings (${lastKnNote}).`, true);
    setStatus('Settings not applied: see the message under Parameters.');
    announce(message);
  } else {
    showKnNote(lastKnNote, lastKnWarn);
  }
  $('kn').setAttribute('aria-invalid', String(field === 'kn'));
  $('theta-deg').setAttribute('aria-invalid', String(field === 'theta'));
  $('latitude-deg').setAttribute('aria-invalid', String(field === 'latitude'));
  $('lock-in-deg-h').setAttribute('aria-invalid', String(field === 'lock_in'));
}

function onWindow(event) {
  event.preventDefault();
  const from = parseNumber($('window-from').value);
  const to = parseNumber($('window-to').value);
  if (from === undefined && to === undefined) return zoomTo(null);
  if (!(Number.isFinite(from) && Number.isFinite(to) && to > from)) {
    $('window-error').textContent = 'The time window needs two numbers in hours, "from" below "to".';
    return announce($('window-error').textContent);
  }
  zoomTo([from, to]);
}

function wireDragAndDrop() {
  const overlay = $('drop-overlay');
  let depth = 0;
  const hasFiles = (e) => [...(e.dataTransfer?.types ?? [])].includes('Files');
  window.addEventListener('dragenter', (e) => { if (hasFiles(e)) { depth++; overlay.hidden = false; } });
  window.addEventListener('dragleave', () => { depth = Math.max(0, depth - 1); if (!depth) overlay.hidden = true; });
  window.addEventListener('dragover', (e) => { if (hasFiles(e)) e.preventDefault(); });
  window.addEventListener('drop', (e) => {
    e.preventDefault();
    depth = 0;
    overlay.hidden = true;
    // Entries are taken within the event (they are gone after it); a
    // folder is read through, its files in name order.
    const entries = [...(e.dataTransfer?.items ?? [])].map((item) => item.webkitGetAsEntry?.()).filter(Boolean);
    if (entries.some((entry) => entry.isDirectory)) {
      filesOfEntries(entries).then(route, (err) => setStatus(`The dropped folder could not be read: ${err.message ?? err}`, true));
    } else if (e.dataTransfer?.files?.length) {
      route([...e.dataTransfer.files]);
    }
  });
}

// Every file under the dropped entries (folders read through).
async function filesOfEntries(entries) {
  const files = [];
  const readAll = (reader) => new Promise((resolve, reject) => {
    const all = [];
    const next = () => reader.readEntries((batch) => (batch.length ? (all.push(...batch), next()) : resolve(all)), reject);
    next();
  });
  const visit = async (entry) => {
    if (entry.isFile) files.push(await new Promise((resolve, reject) => entry.file(resolve, reject)));
    else if (entry.isDirectory) for (const child of await readAll(entry.createReader())) await visit(child);
  };
  for (const entry of entries) await visit(entry);
  return files.sort((a, b) => a.name.localeCompare(b.name, undefined, { numeric: true }));
}

// Runs go to the run view; files with a manifest are a test campaign,
// and go to the campaign view (www/campaign.js listens).
function route(files) {
  const manifest = files.find(isCampaignManifest);
  if (!manifest) { addFiles(files); return; }
  const runs = files.filter((f) => f !== manifest && !isCampaignManifest(f));
  if ($('campaign').hidden) {
    setStatus(`${manifest.name} is a campaign manifest, but the campaign view needs the page served (make serve), not opened as a file: the runs are analysed one by one.`, true);
    addFiles(runs);
    return;
  }
  setStatus(`${manifest.name} is a campaign manifest: ${runs.length} run file${runs.length === 1 ? '' : 's'} went to the test campaign below.`);
  document.dispatchEvent(new CustomEvent('rlg-sfc:campaign', { detail: { files: runs, manifest } }));
}

function wireControls() {
  $('file-input').addEventListener('change', (e) => { route([...e.target.files]); e.target.value = ''; });
  // The views at the top: the campaign's heading takes the focus.
  $('nav-campaign').addEventListener('click', (e) => {
    e.preventDefault();
    if ($('campaign').hidden) { setStatus('The campaign view needs the page served (make serve), not opened as a file.', true); return; }
    $('campaign').scrollIntoView({ block: 'start' });
    const heading = $('h-campaign');
    heading.tabIndex = -1;
    heading.focus({ preventScroll: true });
  });
  $('kn').addEventListener('input', onSettings);
  $('theta-deg').addEventListener('input', onSettings);
  $('latitude-deg').addEventListener('input', onSettings);
  $('lock-in-deg-h').addEventListener('input', onSettings);
  $('estimator').addEventListener('change', onSettings);
  $('window-form').addEventListener('submit', onWindow);
  $('window-reset').addEventListener('click', () => zoomTo(null));
  $('window-fit').addEventListener('click', () => { $('window-error').textContent = ''; engine.post(toEngine.fitWindow()); });
  // Printed in the light theme, whatever the screen's.
  window.addEventListener('beforeprint', () => engine.post(toEngine.theme(false)));
  window.addEventListener('afterprint', () => engine.post(toEngine.theme(darkQuery.matches)));
  $('cancel').addEventListener('click', () => {
    for (const q of lastQueue) { const e = sentFiles.find((s) => s.key === q.key); if (e) e.removed = true; }
    engine.post(toEngine.cancel());
  });
  $('download-json').addEventListener('click', () => download('json'));
  $('download-csv').addEventListener('click', () => engine.post(toEngine.export('csv')));
  $('download-html').addEventListener('click', () => engine.post(toEngine.export('html')));
  $('save-model').addEventListener('click', () => download('model'));
  let recordTimer = 0;
  const onRecord = () => {
    clearTimeout(recordTimer);
    recordTimer = setTimeout(() => engine.post(toEngine.record($('gyro-serial').value, $('operator').value)), 150);
  };
  $('gyro-serial').addEventListener('input', onRecord);
  $('operator').addEventListener('input', onRecord);
  $('model-input').addEventListener('change', async (e) => {
    const file = e.target.files?.[0];
    e.target.value = '';
    if (!file) return;
    $('model-error').textContent = '';
    $('model-note').textContent = `Model ${file.name} applied to every run; see "Corrected with a saved model" above the figures.`;
    lastModel = { name: file.name, text: await file.text() };
    engine.post(toEngine.model(lastModel.name, lastModel.text));
  });
  $('clear-model').addEventListener('click', () => { lastModel = null; $('model-error').textContent = ''; engine.post(toEngine.clearModel()); });
}

function main() {
  // The end-to-end test's handle on the restart (only with #test-hooks).
  if (location.hash === '#test-hooks') globalThis.rlgSfcTestHooks = { crash: () => engine.post(toEngine.crashTest()) };
  engine = startEngine(onMessage);
  wireDragAndDrop();
  wireControls();
  // The single-file build carries the wasm module inline.
  engine.post(toEngine.init(globalThis.rlgSfcWasm));
}

main();
