// The campaign view: many runs of one or more gyros (and optionally a
// manifest) → per gyro the scale factor, nonlinearity, asymmetry,
// temperature coefficient and the pooled repeatability of the paper's
// terms; across gyros the control-chart flags. The files are analysed in
// a Web Worker (www/campaign_worker.js), one at a time, with progress.
// Downloads: the campaign JSON, the fleet table (one row per run) as CSV
// and as Parquet (the file `rlg-sfc campaign --parquet` writes) and the
// HTML report.

const $ = (id) => document.getElementById(id);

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

function sig(v, digits = 4) {
  if (v === null || v === undefined || !Number.isFinite(v)) return '–';
  return Number(v.toPrecision(digits)).toString();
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

function table(head, rows) {
  const t = document.createElement('table');
  t.className = 'numbers';
  const thead = document.createElement('thead');
  thead.append(row(head, true));
  const tbody = document.createElement('tbody');
  rows.forEach((r) => tbody.append(row(r)));
  t.append(thead, tbody);
  return t;
}

function estimateCells(e) {
  return e ? [sig(e.value, 5), sig(e.stderr, 2), `${sig(e.ci95[0], 3)} … ${sig(e.ci95[1], 3)}`] : ['–', '', ''];
}

function render(doc) {
  const out = $('campaign-result');
  out.replaceChildren();
  out.append(text('p', `${doc.gyros.length} gyro(s), ${doc.runs.length} runs, ${doc.errors.length} error(s).`, 'hint'));
  for (const g of doc.gyros) {
    const section = document.createElement('section');
    section.className = 'campaign-gyro';
    section.append(text('h3', `Gyro ${g.serial} — ${g.runs.length} runs`));
    const k = g.scale_factor_pulse_per_arcsec;
    section.append(table(['quantity', 'value', '± 1σ', '95% interval'], [
      ['scale factor (pulse/arcsec)', k ? sig(k.value, 11) : '–', k ? sig(k.stderr, 2) : '', ''],
      ['nonlinearity (ppm)', ...estimateCells(g.nonlinearity_ppm)],
      ['asymmetry cw − ccw (ppm)', ...estimateCells(g.asymmetry_ppm)],
      ['temperature coefficient (ppm/°C)', ...estimateCells(g.temperature_coefficient_ppm_per_c)],
      ['run-to-run σ (ppm)', ...estimateCells(g.between_run_sd_ppm)],
    ]));
    const rep = Object.entries(g.repeatability).map(([term, p]) => (p
      ? [term, sig(p.pooled, 5), `${sig(p.ci95[0], 3)} … ${sig(p.ci95[1], 3)}`, sig(p.between_run_sd, 3), sig(p.within_run_sd, 3), `${Math.round(100 * p.i2)}%`]
      : [term, '–', '', '', '', '']));
    section.append(table(['term', 'pooled', '95% (Knapp–Hartung)', 'between-run sd', 'within-run sd', 'I²'], rep));
    out.append(section);
  }
  const flagged = doc.charts.flatMap((c) => c.points.filter((p) => p.outlier).map((p) => `${p.serial}: ${c.term} = ${sig(p.value, 8)}`));
  if (doc.charts.length) {
    const unflagged = doc.charts.some((c) => !c.flags_outliers);
    const verdict = flagged.length
      ? `Outside the control limits (median ± 3 robust σ across gyros): ${flagged.join('; ')}`
      : unflagged
        ? `With ${doc.gyros.length} gyros no gyro is flagged: the robust σ of so few is too uncertain, so the control limits are drawn for reference only.`
        : 'No gyro outside the control limits.';
    out.append(text('p', verdict, 'hint'));
  }
  if (doc.errors.length) {
    const ul = document.createElement('ul');
    ul.className = 'warnings';
    doc.errors.forEach((e) => ul.append(text('li', `${e.file}${e.line ? `, line ${e.line}` : ''}: ${e.expected}${e.value !== null && e.value !== undefined ? ` (found "${e.value}")` : ''}`)));
    out.append(ul);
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
  const status = $('campaign-status');
  const bar = $('campaign-progress');
  const downloads = $('campaign-downloads');
  const zone = $('campaign-drop');
  let dropped = [];
  const chosenFiles = () => (dropped.length ? dropped : [...$('campaign-files').files]);
  const describe = () => {
    const n = chosenFiles().length;
    zone.textContent = n ? `${n} run file(s) chosen` : 'Drop the campaign\'s run files here (or choose them below)';
  };
  // Drops here are the campaign's, not the single-run view's.
  for (const kind of ['dragenter', 'dragover']) zone.addEventListener(kind, (e) => { e.preventDefault(); e.stopPropagation(); });
  zone.addEventListener('drop', (e) => {
    e.preventDefault();
    e.stopPropagation();
    const files = [...(e.dataTransfer?.files ?? [])];
    const manifest = files.find((f) => /manifest\.(csv|json)$/i.test(f.name));
    dropped = files.filter((f) => f !== manifest && /\.(csv|txt|dat|tsv)$/i.test(f.name));
    if (manifest) { const dt = new DataTransfer(); dt.items.add(manifest); $('campaign-manifest').files = dt.files; }
    describe();
  });
  $('campaign-files').addEventListener('change', () => { dropped = []; describe(); });
  $('campaign-form').addEventListener('submit', (e) => {
    e.preventDefault();
    const files = chosenFiles();
    if (!files.length) { status.textContent = 'Choose or drop the run files first.'; return; }
    const latitudeText = $('campaign-latitude').value.trim();
    const latitude = latitudeText === '' ? undefined : Number(latitudeText.replace(',', '.'));
    if (latitude !== undefined && !(Number.isFinite(latitude) && Math.abs(latitude) <= 90)) {
      status.textContent = `Latitude "${latitudeText}": expected degrees from −90 to 90, or empty for each file's "# latitude" line.`;
      return;
    }
    worker?.terminate();
    worker = new Worker(new URL('./campaign_worker.js', import.meta.url), { type: 'module' });
    bar.max = files.length;
    bar.value = 0;
    bar.hidden = false;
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
        bar.hidden = true;
        const doc = JSON.parse(data.json);
        status.textContent = `Campaign analysed: ${doc.runs.length} runs in ${(data.ms / 1000).toFixed(1)} s.`;
        announce(status.textContent);
        section.dataset.runs = String(doc.runs.length);
        render(doc);
        downloads.hidden = false;
      } else if (data.type === 'failed') {
        bar.hidden = true;
        status.textContent = `The campaign could not be analysed: ${data.message}`;
        announce(status.textContent);
      }
    };
    worker.onerror = (event) => { status.textContent = `The campaign worker failed: ${event.message ?? 'unknown error'}`; };
    worker.postMessage({ type: 'start', files, manifest: $('campaign-manifest').files[0] ?? null, latitude, kn: undefined });
  });
  $('campaign-json').addEventListener('click', () => last && download('rlg-sfc-campaign.json', 'application/json', last.json));
  $('campaign-csv').addEventListener('click', () => last && download('rlg-sfc-fleet.csv', 'text/csv', last.csv));
  $('campaign-parquet').addEventListener('click', () => {
    if (!last) return;
    if (last.parquet) download('rlg-sfc-fleet.parquet', 'application/vnd.apache.parquet', last.parquet);
    else announce(last.parquetError ?? 'The Parquet file could not be written.');
  });
  $('campaign-html').addEventListener('click', () => last && download('rlg-sfc-campaign.html', 'text/html', last.html));
}

setUp();
