// The campaign view's Web Worker: its own wasm instance; reads and analyses
// the campaign's files one at a time and says after each how far it is.
import init, { Campaign } from './pkg/rlg_sfc.js';

let ready = null;

self.onmessage = async (event) => {
  const { type, files, manifest, latitude, kn } = event.data;
  if (type !== 'start') return;
  try {
    ready ??= init();
    await ready;
    const campaign = new Campaign(latitude, kn);
    if (manifest) campaign.setManifest(manifest.name, new Uint8Array(await manifest.arrayBuffer()));
    const t0 = performance.now();
    for (let k = 0; k < files.length; k++) {
      const file = files[k];
      const error = campaign.addFile(file.name, new Uint8Array(await file.arrayBuffer()));
      self.postMessage({ type: 'progress', done: k + 1, total: files.length, name: file.name, error: error ?? null });
    }
    let parquet = null;
    let parquetError = null;
    try {
      parquet = campaign.parquet();
    } catch (e) {
      parquetError = String(e?.message ?? e);
    }
    self.postMessage({ type: 'done', json: campaign.json(), csv: campaign.csv(), html: campaign.html(), parquet, parquetError, ms: performance.now() - t0 }, parquet ? [parquet.buffer] : []);
    campaign.free();
  } catch (e) {
    self.postMessage({ type: 'failed', message: String(e?.message ?? e) });
  }
};
