// The campaign view: many runs of one or more gyros (and optionally a
// manifest) → per gyro the scale factor, nonlinearity, asymmetry,
// temperature coefficient and the pooled repeatability of the paper's
// terms, with its figures; across gyros the control charts. The files are
// analysed in a Web Worker (www/campaign_worker.js), one at a time, with
// progress and Cancel; the worker keeps the campaign and draws its figures
// (ImageBitmaps drawn here on canvases). Every number comes from Rust
// already labelled and rounded (the campaign's view model, Campaign.viewJson).
// Downloads: the campaign JSON, the fleet table (one row per run) as CSV
// and as Parquet (the file `rlg-sfc campaign --parquet` writes) and the
// HTML report.
//
// Other code may start a campaign with
//   document.dispatchEvent(new CustomEvent('rlg-sfc:campaign', { detail: { files, manifest } }))
// (files: File[], manifest: File | null): the view shows, takes the files
// and analyses them.
import { isCampaignManifest } from './protocol.js';

const $ = (id) => document.getElementById(id);
const darkQuery = window.matchMedia('(prefers-color-scheme: dark)');

/** Says `message` once through the page's one polite live region. */
function announce(message) {
  const region = $('announce');
  if (region && message) region.textContent = message;
}

function text(tag, content, className) {
  const el = document.createElement(tag);
  el.textContent = content;
  if (className) el.className = className;
  return el;
}

function download(name, type, content) {
  const url = URL.createObjectURL(new Blob([content], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

function row(cells, header = false) {
  const tr = document.createElement('tr');
  cells.forEach((c, k) => tr.append(text(header ? 'th' : 'td', c, !header && k > 0 ? 'v' : '')));
  return tr;
}

/** A numbers table in its own horizontal scroller (a wide table never
 * widens the page). */
function table(head, rows, caption) {
  const t = document.createElement('table');
  t.className = 'numbers';
  if (caption) t.append(text('caption', caption));
  const thead = document.createElement('thead');
  thead.append(row(head, true));
  const tbody = document.createElement('tbody');
  rows.forEach((r) => tbody.append(row(r)));
  t.append(thead, tbody);
  const box = document.createElement('div');
  box.className = 'campaign-table';
  box.append(t);
  return box;
}

const labelled = (label, unit) => (unit ? `${label} (${unit})` : label);

function figureCard(gyro, card) {
  const figure = document.createElement('figure');
  figure.className = 'campaign-figure';
  figure.dataset.figure = card.id;
  figure.append(text('figcaption', card.title));
  if (!card.drawn) {
    figure.append(text('p', card.note, 'hint'));
    figure.dataset.drawn = 'false';
    return figure;
  }
  const canvas = document.createElement('canvas');
  canvas.className = 'campaign-plot';
  canvas.setAttribute('role', 'img');
  canvas.setAttribute('aria-label', card.alt);
  canvas.dataset.gyro = String(gyro);
  canvas.dataset.figure = card.id;
  figure.append(canvas);
  return figure;
}

function gyroSection(g, k) {
  const section = document.createElement('section');
  section.className = 'campaign-gyro';
  section.setAttribute('aria-labelledby', `campaign-gyro-${k}`);
  const h = text('h3', g.title);
  h.id = `campaign-gyro-${k}`;
  section.append(h, text('p', g.facts, 'hint'));
  section.append(table(['quantity', 'value', '± 1σ', '95% interval'],
    g.quantities.map((q) => [labelled(q.label, q.unit), q.value, q.sigma, q.interval])));
  const figures = document.createElement('div');
  figures.className = 'campaign-figures';
  g.figures.forEach((card) => figures.append(figureCard(k, card)));
  section.append(figures);
  section.append(table(['term', 'pooled', '± 1σ', '95% (Knapp–Hartung)', 'between-run sd', 'within-run sd', 'I²', 'runs pooled'],
    g.pooled.map((p) => [labelled(p.label, p.unit), p.value, p.sigma, p.interval, p.between_run_sd, p.within_run_sd, p.i2, p.runs]),
    'Repeatability of the terms (random effects)'));
  section.append(text('p', 'α and 1/α are one pool of ln α (each run\'s σ of ln α is σ_α/α), so both hold the same runs and 1/α is α\'s reciprocal; a run whose weight is under 1% of the largest is left out of a pool.', 'hint'));
  const runs = document.createElement('details');
  runs.append(text('summary', `Runs of gyro ${g.serial} (${g.runs.length})`));
  runs.append(table(['file', 'K − K_n (ppm)', '± 1σ (ppm)', 'rate (deg/s)', 'direction', 'soak (°C)', 'turn-on'],
    g.runs.map((r) => [r.file, r.error_ppm, r.sigma_ppm, r.rate_deg_s, r.direction, r.soak_c, r.turn_on])));
  section.append(runs);
  return section;
}

function chartsSection(view) {
  const section = document.createElement('section');
  section.className = 'campaign-charts';
  section.append(text('h3', 'Across gyros: control charts'));
  if (view.charts_note) section.append(text('p', view.charts_note, 'hint'));
  section.append(table(['quantity', 'centre (median)', 'lower limit', 'upper limit', 'gyros', 'outside'],
    view.charts.map((c) => [labelled(c.label, c.unit) + (c.note ? `, ${c.note}` : ''), c.center, c.lower, c.upper, c.points.join('; '), c.outside.length ? c.outside.join(', ') : 'none'])));
  if (view.flagged.length) section.append(text('p', `Outside the control limits: ${view.flagged.join('; ')}`, 'hint warn'));
  return section;
}

function render(view) {
  const out = $('campaign-result');
  out.replaceChildren();
  view.gyros.forEach((g, k) => out.append(gyroSection(g, k)));
  if (view.charts.length) out.append(chartsSection(view));
  if (view.file_notes.length) {
    const ul = document.createElement('ul');
    view.file_notes.forEach((n) => ul.append(text('li', n)));
    out.append(text('h3', 'Notes on the files'), ul);
  }
  if (view.errors.length) {
    const ul = document.createElement('ul');
    ul.className = 'warnings';
    view.errors.forEach((e) => ul.append(text('li', e)));
    out.append(text('h3', 'Errors'), ul);
  }
}

function setUp() {
  const section = $('campaign');
  if (!section) return;
  // A module worker needs an http(s) origin: from file:// (the single file)
  // the campaign view stays hidden.
  if (typeof Worker === 'undefined' || location.protocol === 'file:') return;
  section.hidden = false;
  let worker = null;
  let last = null;
  let analysing = false;
  const status = $('campaign-status');
  const bar = $('campaign-progress');
  const downloads = $('campaign-downloads');
  const zone = $('campaign-drop');
  const filesInput = $('campaign-files');
  const manifestInput = $('campaign-manifest');
  const submit = $('campaign-form').querySelector('button[type="submit"]');
  const cancel = $('campaign-cancel');
  const describe = () => {
    const n = filesInput.files.length;
    const m = manifestInput.files[0];
    zone.textContent = n
      ? `${n} run file${n === 1 ? '' : 's'} chosen${m ? `, manifest ${m.name}` : ''}`
      : 'Drop the campaign\'s run files here, with its manifest (or choose them below)';
  };
  const setFiles = (files, manifest) => {
    const dt = new DataTransfer();
    files.forEach((f) => dt.items.add(f));
    filesInput.files = dt.files;
    const dm = new DataTransfer();
    if (manifest) dm.items.add(manifest);
    manifestInput.files = dm.files;
    describe();
  };
  const isRun = (f) => /\.(csv|txt|dat|tsv)$/i.test(f.name);
  // Drops here are the campaign's, not the single-run view's.
  for (const kind of ['dragenter', 'dragover']) zone.addEventListener(kind, (e) => { e.preventDefault(); e.stopPropagation(); });
  zone.addEventListener('drop', (e) => {
    e.preventDefault();
    e.stopPropagation();
    const files = [...(e.dataTransfer?.files ?? [])];
    const manifest = files.find(isCampaignManifest) ?? manifestInput.files[0] ?? null;
    setFiles(files.filter((f) => !isCampaignManifest(f) && isRun(f)), manifest);
  });
  filesInput.addEventListener('change', describe);
  manifestInput.addEventListener('change', describe);

  // The figures: drawn by the worker at the canvas's width, redrawn when
  // the width or the colour scheme changes.
  let drawn = new Map();
  const canvases = () => [...$('campaign-result').querySelectorAll('canvas.campaign-plot')];
  const drawFigures = () => {
    if (!worker || !last) return;
    const ratio = window.devicePixelRatio || 1;
    const dark = darkQuery.matches;
    const requests = canvases()
      .map((c) => ({ key: `${c.dataset.gyro}/${c.dataset.figure}`, gyro: Number(c.dataset.gyro), figure: c.dataset.figure, width: Math.round(c.clientWidth || c.parentElement.clientWidth) }))
      .filter((r) => r.width > 0 && drawn.get(r.key) !== `${r.width}/${ratio}/${dark}`);
    requests.forEach((r) => drawn.set(r.key, `${r.width}/${ratio}/${dark}`));
    if (requests.length) worker.postMessage({ type: 'draw', requests, ratio, dark });
  };
  const showFigure = ({ key, bitmap, height, error }) => {
    const canvas = canvases().find((c) => `${c.dataset.gyro}/${c.dataset.figure}` === key);
    if (!canvas) { bitmap?.close(); return; }
    if (error) {
      canvas.replaceWith(text('p', `The figure could not be drawn: ${error}`, 'error'));
      return;
    }
    canvas.width = bitmap.width;
    canvas.height = bitmap.height;
    canvas.style.height = `${height}px`;
    canvas.getContext('2d').drawImage(bitmap, 0, 0);
    bitmap.close();
    canvas.dataset.drawn = 'true';
    const all = canvases();
    if (all.every((c) => c.dataset.drawn === 'true')) section.dataset.figures = String(all.length);
  };
  let resizeTimer = 0;
  new ResizeObserver(() => { clearTimeout(resizeTimer); resizeTimer = setTimeout(drawFigures, 150); }).observe($('campaign-result'));
  darkQuery.addEventListener('change', drawFigures);

  const finish = () => {
    analysing = false;
    bar.hidden = true;
    cancel.hidden = true;
    submit.disabled = false;
  };
  const start = () => {
    const files = [...filesInput.files];
    if (!files.length) { status.textContent = 'Choose or drop the run files first.'; return; }
    const latitudeText = $('campaign-latitude').value.trim();
    const latitude = latitudeText === '' ? undefined : Number(latitudeText.replace(',', '.'));
    if (latitude !== undefined && !(Number.isFinite(latitude) && Math.abs(latitude) <= 90)) {
      status.textContent = `Latitude "${latitudeText}": expected degrees from −90 to 90, or empty for each file's "# latitude" line.`;
      return;
    }
    worker?.terminate();
    worker = new Worker(new URL('./campaign_worker.js', import.meta.url), { type: 'module' });
    last = null;
    drawn = new Map();
    delete section.dataset.runs;
    delete section.dataset.figures;
    bar.max = files.length;
    bar.value = 0;
    bar.hidden = false;
    cancel.hidden = false;
    submit.disabled = true;
    analysing = true;
    downloads.hidden = true;
    status.textContent = `Analysing ${files.length} runs…`;
    let failed = 0;
    worker.onmessage = ({ data }) => {
      if (data.type === 'progress') {
        bar.value = data.done;
        failed += data.error ? 1 : 0;
        status.textContent = `Analysed ${data.done} of ${data.total} runs (${data.name}${data.error ? ': error' : ''})${failed ? `, ${failed} error(s)` : ''}…`;
      } else if (data.type === 'done') {
        last = data;
        finish();
        const view = JSON.parse(data.view);
        last.serials = view.gyros.map((g) => String(g.serial));
        status.textContent = `Campaign analysed: ${view.summary} ${(data.ms / 1000).toFixed(1)} s.`;
        announce(status.textContent);
        render(view);
        section.dataset.runs = String(JSON.parse(data.json).runs.length);
        downloads.hidden = false;
        requestAnimationFrame(drawFigures);
      } else if (data.type === 'figure') {
        showFigure(data);
      } else if (data.type === 'failed') {
        finish();
        status.textContent = `The campaign could not be analysed: ${data.message}`;
        announce(status.textContent);
      }
    };
    worker.onerror = (event) => { finish(); status.textContent = `The campaign worker failed: ${event.message ?? 'unknown error'}`; };
    worker.postMessage({ type: 'start', files, manifest: manifestInput.files[0] ?? null, latitude, kn: undefined });
  };
  $('campaign-form').addEventListener('submit', (e) => { e.preventDefault(); start(); });
  cancel.addEventListener('click', () => {
    if (!analysing) return;
    worker?.terminate();
    worker = null;
    const done = bar.value;
    finish();
    status.textContent = `Analysis cancelled after ${done} of ${bar.max} runs; nothing was kept.`;
    announce(status.textContent);
    submit.focus();
  });
  document.addEventListener('rlg-sfc:campaign', (event) => {
    const files = [...(event.detail?.files ?? [])];
    const manifest = event.detail?.manifest ?? files.find(isCampaignManifest) ?? null;
    setFiles(files.filter((f) => f !== manifest && !isCampaignManifest(f) && isRun(f)), manifest);
    section.scrollIntoView({ block: 'start' });
    $('h-campaign').focus({ preventScroll: true });
    start();
  });
  // Named from the gyros' serials and the UTC date: SIM-001+2_2026-12-25-campaign.json.
  const named = (what) => {
    const serials = last?.serials ?? [];
    const safe = (t) => t.replace(/[^A-Za-z0-9._-]+/g, '_').replace(/^_+|_+$/g, '').slice(0, 40);
    const who = serials.length ? `${safe(serials[0]) || 'gyro'}${serials.length > 1 ? `+${serials.length - 1}` : ''}` : 'campaign';
    return `${who}_${new Date().toISOString().slice(0, 10)}-${what}`;
  };
  $('campaign-json').addEventListener('click', () => last && download(named('campaign.json'), 'application/json', last.json));
  $('campaign-csv').addEventListener('click', () => last && download(named('fleet.csv'), 'text/csv', last.csv));
  $('campaign-parquet').addEventListener('click', () => {
    if (!last) return;
    if (last.parquet) download(named('fleet.parquet'), 'application/vnd.apache.parquet', last.parquet);
    else announce(last.parquetError ?? 'The Parquet file could not be written.');
  });
  $('campaign-html').addEventListener('click', () => last && download(named('campaign.html'), 'text/html', last.html));
  describe();
}

setUp();
