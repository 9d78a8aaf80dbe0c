// The messages between the page (www/app.js) and the engine (www/engine.js,
// in a Web Worker or on the page's thread), both directions in one table.
// Each side builds its messages only through these constructors, so a
// message type or field exists in one place; `checked` refuses anything else.

/** Page → engine. */
export const toEngine = Object.freeze({
  /** Load the wasm module (`wasm`: a promise of its bytes, inline in the single file). */
  init: (wasm) => ({ type: 'init', wasm }),
  /** The figures' canvases (transferred), their CSS sizes, devicePixelRatio and theme; analyses the example. */
  canvases: (canvases, sizes, ratio, dark) => ({ type: 'canvases', canvases, sizes, ratio, dark }),
  /** Files to read and analyse, in order; `batch` numbers the drop. */
  files: (files, batch) => ({ type: 'files', files, batch }),
  /** Stop reading or waiting for one queued file (`key`), or all of them. */
  cancel: (key) => ({ type: 'cancel', key: key ?? null, all: key === undefined }),
  /** Remove a run from the session. */
  remove: (id) => ({ type: 'remove', id }),
  /** Show a run. */
  select: (id) => ({ type: 'select', id }),
  /** K_n (pulse/arcsec, `undefined` for each file's), θ (deg) as typed (the engine checks them), the estimator ('paper' | 'ml'), the latitude (deg, `undefined` for each file's) and the lock-in threshold (deg/h, `undefined` for none). */
  settings: (kn, theta, estimator, latitude, lockIn) => ({ type: 'settings', kn, theta, estimator, latitude, lockIn }),
  /** New CSS sizes ({key: [w, h]}) and devicePixelRatio. */
  resize: (sizes, ratio) => ({ type: 'resize', sizes, ratio }),
  /** Dark or light figures. */
  theme: (dark) => ({ type: 'theme', dark }),
  /** Draw the figures over [t0, t1] hours, or the whole run (`null`). */
  window: (hours) => ({ type: 'window', window: hours }),
  /** A download: 'json' | 'html' | 'csv' | 'model'. */
  export: (kind) => ({ type: 'export', kind }),
  /** Analyse the selected run's revolutions within the window shown as a new run (a window fit). */
  fitWindow: () => ({ type: 'fitWindow' }),
  /** The values of the selected run's revolution nearest to `hours` (the hover readout). */
  readout: (hours) => ({ type: 'readout', hours }),
  /** One figure as PNG. */
  png: (key) => ({ type: 'png', key }),
  /** The record's optional gyro serial number and operator (every export carries them). */
  record: (gyroSerial, operator) => ({ type: 'record', gyroSerial, operator }),
  /** A saved model's text, to correct every run with. */
  model: (name, text) => ({ type: 'model', name, text }),
  /** Stop correcting with a saved model. */
  clearModel: () => ({ type: 'clearModel' }),
  /** List a file on which a previous engine failed, with that failure. */
  failed: (name, message) => ({ type: 'failed', name, message }),
  /** Plan the next run from the selected run: targets {term key: σ as typed}; `null` closes the panel. */
  plan: (targets) => ({ type: 'plan', targets }),
  /** Make the engine fail (the end-to-end test's check of the restart; sent only with #test-hooks). */
  crashTest: () => ({ type: 'crashTest' }),
});

/** Engine → page. */
export const fromEngine = Object.freeze({
  /** Figure ids and titles, in page order (after `init`). */
  figures: (figures) => ({ type: 'figures', figures }),
  /** The example is analysed and drawn, in `ms`. */
  ready: (ms) => ({ type: 'ready', ms }),
  /** The run list, and unless `partial` the selected run's views, the comparison and the model view. */
  state: (fields) => ({ type: 'state', ...fields }),
  /** Files waiting or being read: [{key, name, size, state, fraction}]. */
  queue: (items) => ({ type: 'queue', items }),
  /** Figures drawn in `ms`; errors per figure; each canvas's backing-store size; where each figure's panels and legend are ({key: layout}, CSS px). */
  drawn: (ms, errors, backing, layouts) => ({ type: 'drawn', ms, errors, backing, layouts }),
  /** The hover readout: {revolution, t_h, rate_deg_h, theta_arcsec, residual_arcsec, corrected_rate_deg_h}, or null. */
  readout: (readout) => ({ type: 'readout', readout }),
  /** A batch of files is done. */
  batch: (ms, analysed, failed, phases) => ({ type: 'batch', ms, analysed, failed, phases }),
  /** Settings applied and every run analysed again. */
  settings: (ms, kn, theta, estimator, latitude, lockIn) => ({ type: 'settings', ms, kn, theta, estimator, latitude, lockIn }),
  /** A download: its text, or a Blob (the series CSV, made in parts). */
  export: (kind, name, text) => ({ type: 'export', kind, name, text }),
  /** The JSON report and the selected run's model, ready for a download within the click; `seq` is the last page message handled. */
  exports: (seq, json, model, name) => ({ type: 'exports', seq, json, model, name }),
  /** A figure's PNG. */
  png: (key, name, blob) => ({ type: 'png', key, name, blob }),
  /** The "Plan the next run" panel: {ok, text, field, recommended_h, limited_by, identifiable_from_h, run_duration_h, figure_label}. */
  plan: (view) => ({ type: 'plan', view }),
  /** The engine's wasm module trapped (a bug): it takes no more messages; `key`/`name`: the file it was working on, if any. */
  crashed: (message, key, name) => ({ type: 'crashed', message, key, name }),
  /** Something failed; `where` names the control it belongs to ('kn', 'theta', 'latitude', 'lock_in', 'settings', 'model', 'window') when there is one. */
  error: (message, where) => ({ type: 'error', message, where: where ?? null }),
});

/** `msg` when its type is one of `table`'s, else an Error naming it. */
export function checked(table, msg) {
  if (!msg || typeof msg.type !== 'string' || !Object.hasOwn(table, msg.type)) {
    throw new Error(`unknown message ${JSON.stringify(msg?.type)}`);
  }
  return msg;
}

/** The page's hand-over to the campaign view (the `rlg-sfc:campaign`
 * event, www/campaign.js): which of the files given is the campaign's
 * manifest: a JSON file, or a CSV named as one. Both views use this rule. */
export const isCampaignManifest = (file) => /\.json$/i.test(file.name) || /manifest.*\.csv$/i.test(file.name);
