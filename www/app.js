// rlg-sfc page: wires DOM events to the Rust session (www/pkg). The numbers,
// tables and figures all come from Rust; this file only moves them into the
// page, always as text (never as HTML), so file contents cannot run as code.
import init, { Session } from './pkg/rlg_sfc.js';

const $ = (id) => document.getElementById(id);
const statusLine = $('status');
let session = null;
let selectedId = null;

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

const darkQuery = window.matchMedia('(prefers-color-scheme: dark)');

function download(filename, text, type) {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = el('a', { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

function stem(name) {
  return name.replace(/\.[^.]*$/, '').replace(/[^A-Za-z0-9._-]+/g, '_').slice(0, 80) || 'run';
}

// ---- runs -----------------------------------------------------------------

function renderList() {
  const list = $('run-list');
  list.replaceChildren();
  for (const run of session.list()) {
    const item = el('li', { class: 'run-item' + (run.id === selectedId ? ' selected' : ''), dataset: { runId: run.id, ok: run.ok } });
    const select = el('button', {
      type: 'button', class: 'select ' + (run.ok ? 'mark-ok' : 'mark-bad'),
      'aria-current': run.id === selectedId ? 'true' : 'false',
      onclick: () => { selectedId = run.id; renderAll(); },
    }, run.name);
    if (!run.ok) select.disabled = false;
    const remove = el('button', {
      type: 'button', class: 'remove', 'aria-label': `Remove ${run.name}`, title: 'Remove this run',
      onclick: () => { session.remove(run.id); if (selectedId === run.id) selectedId = null; renderAll(); },
    }, '×');
    item.append(select, remove, el('span', { class: 'meta' }, run.summary));
    if (run.error) item.append(el('span', { class: 'err', role: 'alert' }, run.error));
    if (run.warning) item.append(el('span', { class: 'warn' }, run.warning));
    list.append(item);
  }
}

function firstGoodId() {
  const good = session.list().find((r) => r.ok);
  return good ? good.id : null;
}

// ---- the selected run -------------------------------------------------------

const figureCanvases = new Map();

function buildFigures() {
  const box = $('figures');
  for (const [id, title] of Session.figures()) {
    const canvas = el('canvas', { class: 'plot', id: `fig-${id}`, role: 'img', 'aria-label': title });
    const png = el('button', { type: 'button', class: 'png', 'aria-label': `Download PNG: ${title}`, onclick: () => savePng(canvas, id) }, 'PNG');
    box.append(el('figure', { class: 'figure' }, el('figcaption', {}, el('span', {}, title), png), canvas));
    figureCanvases.set(id, canvas);
  }
}

function savePng(canvas, id) {
  canvas.toBlob((blob) => {
    if (!blob) return;
    const url = URL.createObjectURL(blob);
    const name = session.runView(selectedId)?.name ?? 'run';
    const a = el('a', { href: url, download: `${stem(name)}-${id}.png` });
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
  }, 'image/png');
}

function renderRun() {
  const view = selectedId === null ? null : session.runView(selectedId);
  $('run-view').hidden = !view;
  if (!view) return;
  $('run-name').textContent = view.name;
  $('example-badge').hidden = !view.example;
  $('kn-note').textContent = view.kn_note;
  $('warnings').replaceChildren(...view.warnings.map((w) => el('li', { role: 'alert' }, w)));
  $('cards').replaceChildren(...view.cards.map((c) => el('div', { class: 'card', title: c.interval || c.detail, tabindex: '0' },
    el('div', { class: 'label' }, c.label),
    el('div', { class: 'value' }, c.value, el('span', { class: 'unit' }, c.unit)),
    c.plus_minus ? el('div', { class: 'pm' }, `${c.plus_minus} ${c.unit}`) : null,
    el('div', { class: 'detail' }, c.interval || c.detail),
    c.interval ? el('div', { class: 'detail' }, c.detail) : null)));
  $('numbers').tBodies[0].replaceChildren(...view.rows.map((r) =>
    el('tr', {}, el('td', {}, r.quantity), el('td', { class: 'v' }, r.value), el('td', {}, r.unit), el('td', { class: 'unc' }, r.uncertainty))));
  $('verdicts').replaceChildren(...view.verdicts.map((v) => el('li', {}, v)), el('li', {}, view.noise));
  $('notes').replaceChildren(...view.notes.map((n) => el('li', {}, n)));
}

function drawFigures() {
  if (selectedId === null || !session.runView(selectedId)) return;
  const dark = darkQuery.matches;
  for (const [id, canvas] of figureCanvases) {
    try {
      session.draw(selectedId, id, canvas, dark);
    } catch (e) {
      setStatus(`Figure ${id}: ${e.message ?? e}`, true);
    }
  }
}

function renderModel() {
  const view = selectedId === null ? null : session.modelView(selectedId);
  $('model-view').hidden = !view;
  $('clear-model').hidden = !view;
  if (!view) return;
  $('model-source').textContent = view.error ? `${view.source}: ${view.error}` : view.source;
  $('model-warnings').replaceChildren(...view.warnings.map((w) => el('li', { role: 'alert' }, w)));
  $('model-table').tBodies[0].replaceChildren(...view.rows.map(([q, before, after, unit]) =>
    el('tr', {}, el('td', {}, q), el('td', { class: 'v' }, before), el('td', { class: 'v' }, after), el('td', {}, unit))));
  if (!view.error) {
    try {
      session.drawModelAllan(selectedId, $('model-allan'), darkQuery.matches);
    } catch (e) {
      setStatus(`Saved-model figure: ${e.message ?? e}`, true);
    }
  }
}

function renderComparison() {
  const cmp = session.comparison();
  const show = cmp.rows.length >= 2;
  $('comparison').hidden = !show;
  if (!show) return;
  const table = $('compare-table');
  table.tHead.replaceChildren(el('tr', {}, ...cmp.columns.map((c, i) => el('th', { scope: 'col', class: i ? 'v' : '' }, c))));
  const row = (cells) => el('tr', {}, ...cells.map((c, i) => el('td', { class: i ? 'v' : '' }, c)));
  table.tBodies[0].replaceChildren(...cmp.rows.map(row));
  table.tFoot.replaceChildren(...cmp.footer.map(row));
  try {
    session.drawComparison($('compare-canvas'), darkQuery.matches);
  } catch (e) {
    setStatus(`Comparison figure: ${e.message ?? e}`, true);
  }
}

function renderAll() {
  if (selectedId === null || !session.runView(selectedId)) selectedId = firstGoodId();
  renderList();
  renderRun();
  drawFigures();
  renderModel();
  renderComparison();
  const runs = session.list();
  const bad = runs.filter((r) => !r.ok).length;
  document.body.dataset.runs = String(runs.length);
  return { runs: runs.length, bad };
}

// ---- input ------------------------------------------------------------------

async function addFiles(fileList) {
  const files = [...fileList];
  if (!files.length) return;
  const started = performance.now();
  document.body.dataset.state = 'busy';
  session.removeExamples();
  let firstNew = null;
  for (const [k, file] of files.entries()) {
    setStatus(`Reading ${file.name} (${k + 1} of ${files.length})…`);
    await new Promise((r) => setTimeout(r, 0)); // let the status paint
    let bytes;
    try {
      bytes = new Uint8Array(await file.arrayBuffer());
    } catch (e) {
      setStatus(`${file.name}: cannot read the file (${e.message ?? e})`, true);
      continue;
    }
    setStatus(`Analysing ${file.name} (${k + 1} of ${files.length})…`);
    await new Promise((r) => setTimeout(r, 0));
    const id = session.addFile(file.name, bytes);
    if (firstNew === null && session.runView(id)) firstNew = id;
  }
  if (firstNew !== null) selectedId = firstNew;
  const { runs, bad } = renderAll();
  const ms = Math.round(performance.now() - started);
  document.body.dataset.lastMs = String(ms);
  document.body.dataset.state = 'ready';
  setStatus(`${files.length} file${files.length > 1 ? 's' : ''} analysed and drawn in ${ms} ms; ${runs - bad} of ${runs} runs OK${bad ? ` — ${bad} could not be analysed (see the run list)` : ''}.`, bad > 0);
}

function parseNumber(text) {
  const t = text.trim().replace(',', '.');
  if (t === '') return undefined;
  const v = Number(t);
  return Number.isFinite(v) ? v : NaN;
}

let settingsTimer = 0;
function onSettings() {
  clearTimeout(settingsTimer);
  settingsTimer = setTimeout(() => {
    const kn = parseNumber($('kn').value);
    const theta = parseNumber($('theta-deg').value);
    const problems = [];
    if (Number.isNaN(kn) || (kn !== undefined && kn <= 0)) problems.push('K_n must be a positive number in pulse/arcsec, e.g. 2.1442501069 (or empty to use each file\'s # kn line).');
    if (theta === undefined || Number.isNaN(theta) || theta === 0 || Math.abs(theta) >= 90) problems.push('θ must be a non-zero angle in degrees between −90 and 90 (the paper uses 1).');
    $('param-error').textContent = problems.join(' ');
    $('kn').setAttribute('aria-invalid', String(problems.some((p) => p.startsWith('K_n'))));
    $('theta-deg').setAttribute('aria-invalid', String(problems.some((p) => p.startsWith('θ'))));
    if (problems.length) return;
    try {
      const started = performance.now();
      session.setSettings(kn, theta);
      renderAll();
      setStatus(`Re-analysed with ${kn === undefined ? 'K_n from each file' : `K_n = ${kn}`} and θ = ${theta}° in ${Math.round(performance.now() - started)} ms.`);
    } catch (e) {
      $('param-error').textContent = e.message ?? String(e);
    }
  }, 200);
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

function wireExports() {
  $('download-json').addEventListener('click', () => download('rlg-sfc-report.json', session.reportJson(), 'application/json'));
  $('download-csv').addEventListener('click', () => {
    if (selectedId === null) return setStatus('No analysed run to export.', true);
    const name = session.runView(selectedId)?.name ?? 'run';
    download(`${stem(name)}-series.csv`, session.seriesCsv(selectedId), 'text/csv');
  });
  $('download-html').addEventListener('click', () => download('rlg-sfc-report.html', session.htmlReport(), 'text/html'));
  $('save-model').addEventListener('click', () => {
    if (selectedId === null) return setStatus('No analysed run to save a model of.', true);
    const name = session.runView(selectedId)?.name ?? 'run';
    download(`${stem(name)}-model.json`, session.modelJson(selectedId), 'application/json');
  });
  $('model-input').addEventListener('change', async (e) => {
    const file = e.target.files?.[0];
    e.target.value = '';
    if (!file) return;
    try {
      session.setModel(file.name, await file.text());
      $('model-note').textContent = `Model ${file.name} applied to every run; see "Corrected with a saved model" above the figures.`;
      renderAll();
      setStatus(`Saved model ${file.name} applied.`);
    } catch (err) {
      setStatus(err.message ?? String(err), true);
    }
  });
  $('clear-model').addEventListener('click', () => { session.clearModel(); renderAll(); setStatus('Saved model removed.'); });
}

async function main() {
  try {
    // The single-file build (rlg-sfc.html) carries the module inline.
    await init(globalThis.rlgSfcWasm ? { module_or_path: globalThis.rlgSfcWasm } : undefined);
  } catch (e) {
    setStatus(`The analysis module could not be loaded: ${e.message ?? e}`, true);
    return;
  }
  session = new Session();
  buildFigures();
  wireDragAndDrop();
  wireExports();
  $('file-input').addEventListener('change', (e) => { addFiles(e.target.files); e.target.value = ''; });
  $('kn').addEventListener('input', onSettings);
  $('theta-deg').addEventListener('input', onSettings);
  const started = performance.now();
  selectedId = session.addExample();
  renderAll();
  let resizeFrame = 0;
  new ResizeObserver(() => {
    cancelAnimationFrame(resizeFrame);
    resizeFrame = requestAnimationFrame(() => { drawFigures(); renderComparison(); });
  }).observe($('figures'));
  darkQuery.addEventListener('change', () => { drawFigures(); renderComparison(); });
  document.body.dataset.state = 'ready';
  setStatus(`Example analysed in ${Math.round(performance.now() - started)} ms. Drop your own CSV runs anywhere on the page.`);
}

main();
