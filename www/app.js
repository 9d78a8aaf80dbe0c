// rlg-sfc page: wires DOM events to the engine (www/engine.js), which owns
// the Rust session and draws the figures, in a Web Worker when it can. The
// numbers, tables and figures all come from Rust; this file only moves them
// into the page, always as text (never as HTML), so file contents cannot run
// as code.
import { createEngine } from './engine.js';
import { checked, fromEngine, toEngine } from './protocol.js';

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
const CHANGES = new Set(['files', 'cancel', 'remove', 'select', 'settings', 'window', 'record', 'model', 'clearModel', 'failed', 'canvases']);

function setStatus(text, bad = false) {
  statusLine.textContent = text;
  statusLine.classList.toggle('bad', bad);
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

const exportNames = (kind, name) => ({ json: 'rlg-sfc-report.json', html: 'rlg-sfc-report.html', csv: `${stem(name)}-series.csv`, model: `${stem(name)}-model.json` })[kind];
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

function buildFigures(figures) {
  const box = $('figures');
  for (const [id, title] of figures) {
    const canvas = el('canvas', { class: 'plot', id: `fig-${id}`, role: 'img', 'aria-label': title });
    const png = el('button', { type: 'button', class: 'png', 'aria-label': `Download PNG: ${title}`, onclick: () => engine.post(toEngine.png(`fig-${id}`)) }, 'PNG');
    box.append(el('figure', { class: 'figure' }, el('figcaption', {}, el('span', {}, title), png), canvas));
    canvasKeys.set(canvas, `fig-${id}`);
  }
  canvasKeys.set($('compare-canvas'), 'compare');
  canvasKeys.set($('model-allan'), 'model-allan');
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
  list.replaceChildren();
  for (const run of state.list) {
    const item = el('li', { class: 'run-item' + (run.id === state.selected ? ' selected' : ''), dataset: { runId: run.id, ok: run.ok } });
    const select = el('button', {
      type: 'button', class: 'select ' + (run.ok ? 'mark-ok' : 'mark-bad'),
      'aria-current': run.id === state.selected ? 'true' : 'false',
      onclick: () => engine.post(toEngine.select(run.id)),
    }, run.name);
    const remove = el('button', {
      type: 'button', class: 'remove', 'aria-label': `Remove ${run.name}`, title: 'Remove this run',
      onclick: () => { markRemoved(run.name); engine.post(toEngine.remove(run.id)); },
    }, '×');
    item.append(select, remove, el('span', { class: 'meta' }, run.summary));
    if (run.error) item.append(el('span', { class: 'err', role: 'alert' }, run.error));
    if (run.warning) item.append(el('span', { class: 'warn' }, run.warning));
    list.append(item);
  }
  for (const q of queueItems) {
    const label = q.state === 'reading' ? `reading ${Math.round(100 * q.fraction)}%` : q.state === 'analysing' ? 'analysing…' : 'waiting';
    list.append(el('li', { class: 'run-item pending', dataset: { pending: q.key } },
      el('span', { class: 'select' }, q.name),
      el('button', { type: 'button', class: 'remove', 'aria-label': `Cancel ${q.name}`, title: 'Cancel', onclick: () => { const e = sentFiles.find((s) => s.key === q.key); if (e) e.removed = true; engine.post(toEngine.cancel(q.key)); } }, '×'),
      el('span', { class: 'meta' }, `${(q.size / 1e6).toFixed(1)} MB · ${label}`)));
  }
}

function renderRun(view) {
  $('run-view').hidden = !view;
  if (!view) return;
  $('run-name').textContent = view.name;
  $('example-badge').hidden = !view.example;
  // The temperature figure, for runs with a temperature column only.
  const temperatureFigure = $('fig-temperature')?.closest('figure');
  if (temperatureFigure) temperatureFigure.hidden = !view.has_temperature;
  $('kn-note').textContent = view.kn_warning ? `${view.kn_note}. Warning: ${view.kn_warning}.` : view.kn_note;
  $('kn-note').classList.toggle('warn', Boolean(view.kn_warning));
  $('warnings').replaceChildren(...view.warnings.map((w) => el('li', { role: 'alert' }, w)));
  $('cards').replaceChildren(...view.cards.map((c) => el('div', { class: 'card', title: c.interval || c.detail, tabindex: '0' },
    el('div', { class: 'label' }, c.label),
    el('div', { class: 'value' }, c.value, el('span', { class: 'unit' }, c.unit)),
    c.plus_minus ? el('div', { class: 'pm' }, `${c.plus_minus} ${c.unit}`) : null,
    el('div', { class: 'detail' }, c.interval || c.detail),
    c.interval ? el('div', { class: 'detail' }, c.detail) : null,
    c.other ? el('div', { class: 'detail other' }, c.other) : null)));
  $('numbers').tBodies[0].replaceChildren(...view.rows.map((r) =>
    el('tr', {}, el('td', {}, r.quantity), el('td', { class: 'v' }, r.value), el('td', {}, r.unit), el('td', { class: 'unc' }, r.uncertainty))));
  $('verdicts').replaceChildren(...view.verdicts.map((v) => el('li', {}, v)), el('li', {}, view.noise));
  $('notes').replaceChildren(...view.notes.map((n) => el('li', {}, n)));
}

function renderModel(view) {
  $('model-view').hidden = !view;
  $('clear-model').hidden = !view;
  if (!view) return;
  $('model-source').textContent = view.error ? `${view.source}: ${view.error}` : view.source;
  $('model-warnings').replaceChildren(...view.warnings.map((w) => el('li', { role: 'alert' }, w)));
  $('model-table').tBodies[0].replaceChildren(...view.rows.map(([q, before, after, unit]) =>
    el('tr', {}, el('td', {}, q), el('td', { class: 'v' }, before), el('td', { class: 'v' }, after), el('td', {}, unit))));
}

function renderComparison(cmp) {
  const show = cmp.rows.length >= 2;
  $('comparison').hidden = !show;
  if (!show) return;
  const table = $('compare-table');
  table.tHead.replaceChildren(el('tr', {}, ...cmp.columns.map((c, i) => el('th', { scope: 'col', class: i ? 'v' : '' }, c))));
  const row = (cells) => el('tr', {}, ...cells.map((c, i) => el('td', { class: i ? 'v' : '' }, c)));
  table.tBodies[0].replaceChildren(...cmp.rows.map(row));
  table.tFoot.replaceChildren(...cmp.footer.map(row));
}

function renderWindow(win) {
  $('window-from').value = win ? String(win[0]) : '';
  $('window-to').value = win ? String(win[1]) : '';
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
  renderComparison(state.comparison);
  renderWindow(state.window);
  document.body.dataset.runs = String(state.list.length);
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
      setStatus(`Example analysed in ${Math.round(msg.ms)} ms${engine.inWorker ? ' (in a background worker)' : ''}. Drop your own CSV runs anywhere on the page.`);
      break;
    case 'state':
      render(msg);
      break;
    case 'queue':
      renderQueue(msg.items);
      break;
    case 'drawn':
      if (msg.errors.length) setStatus(`Figures: ${msg.errors.join('; ')}`, true);
      // The backing-store size of each figure (CSS size × devicePixelRatio).
      for (const [key, w, h] of msg.backing) {
        const canvas = [...canvasKeys].find(([, k]) => k === key)?.[0];
        if (canvas) canvas.dataset.backing = `${w}x${h}`;
      }
      break;
    case 'batch': {
      const ms = Math.round(performance.now() - batchStarted);
      totalInBatch = 0;
      document.body.dataset.lastMs = String(ms);
      document.body.dataset.phasesMs = JSON.stringify(Object.fromEntries(Object.entries(msg.phases ?? {}).map(([k, v]) => [k, Math.round(v)])));
      document.body.dataset.state = 'ready';
      const runs = current?.list.length ?? 0;
      const bad = current?.list.filter((r) => !r.ok).length ?? 0;
      setStatus(`${msg.analysed + msg.failed} file${msg.analysed + msg.failed === 1 ? '' : 's'} analysed and drawn in ${ms} ms; ${runs - bad} of ${runs} runs OK${bad ? ` — ${bad} could not be analysed (see the run list)` : ''}.`, bad > 0);
      break;
    }
    case 'settings':
      showSettingsProblem(null, '');
      setStatus(`Re-analysed with ${msg.kn === undefined ? 'K_n from each file' : `K_n = ${msg.kn}`}, θ = ${msg.theta}° and the ${msg.estimator === 'ml' ? 'maximum-likelihood' : 'paper\'s'} estimate in ${Math.round(msg.ms)} ms.`);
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
      else setStatus(msg.message, true);
      break;
    default:
      break;
  }
}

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

function showSettingsProblem(field, message) {
  $('param-error').textContent = message;
  $('kn').setAttribute('aria-invalid', String(field === 'kn'));
  $('theta-deg').setAttribute('aria-invalid', String(field === 'theta'));
  $('latitude-deg').setAttribute('aria-invalid', String(field === 'latitude'));
  $('lock-in-deg-h').setAttribute('aria-invalid', String(field === 'lock_in'));
}

function onWindow(event) {
  event.preventDefault();
  const from = parseNumber($('window-from').value);
  const to = parseNumber($('window-to').value);
  if (from === undefined && to === undefined) return engine.post(toEngine.window(null));
  if (!(Number.isFinite(from) && Number.isFinite(to) && to > from)) {
    return setStatus('The time window needs two numbers in hours, "from" below "to".', true);
  }
  engine.post(toEngine.window([from, to]));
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
    if (e.dataTransfer?.files?.length) addFiles(e.dataTransfer.files);
  });
}

function wireControls() {
  $('file-input').addEventListener('change', (e) => { addFiles(e.target.files); e.target.value = ''; });
  $('kn').addEventListener('input', onSettings);
  $('theta-deg').addEventListener('input', onSettings);
  $('latitude-deg').addEventListener('input', onSettings);
  $('lock-in-deg-h').addEventListener('input', onSettings);
  $('estimator').addEventListener('change', onSettings);
  $('window-form').addEventListener('submit', onWindow);
  $('window-reset').addEventListener('click', () => engine.post(toEngine.window(null)));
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
    $('model-note').textContent = `Model ${file.name} applied to every run; see "Corrected with a saved model" above the figures.`;
    lastModel = { name: file.name, text: await file.text() };
    engine.post(toEngine.model(lastModel.name, lastModel.text));
  });
  $('clear-model').addEventListener('click', () => { lastModel = null; engine.post(toEngine.clearModel()); });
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
