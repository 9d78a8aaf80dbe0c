// The campaign view's Web Worker: its own wasm instance of the campaign's
// module (pkg/rlg_sfc_campaign.js, the run view's module with the campaign
// and the Parquet writer, fetched only when a campaign starts); reads and analyses
// the campaign's files one at a time and says after each how far it is,
// then keeps the campaign and draws its figures on request (each an
// OffscreenCanvas sent back as an ImageBitmap). Cancel terminates it.
import init, { Campaign } from './pkg/rlg_sfc_campaign.js';

let ready = null;
let campaign = null;

async function start({ files, manifest, latitude, kn }) {
  ready ??= init();
  await ready;
  campaign?.free();
  campaign = new Campaign(latitude, kn);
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
  const done = { type: 'done', json: campaign.json(), view: campaign.viewJson(), csv: campaign.csv(), html: campaign.html(), parquet, parquetError, ms: performance.now() - t0 };
  self.postMessage(done, parquet ? [parquet.buffer] : []);
}

function draw({ requests, ratio, dark }) {
  for (const r of requests) {
    try {
      const canvas = new OffscreenCanvas(1, 1);
      const height = campaign.drawFigure(r.gyro, r.figure, canvas, r.width, ratio, dark);
      const bitmap = canvas.transferToImageBitmap();
      self.postMessage({ type: 'figure', key: r.key, bitmap, height }, [bitmap]);
    } catch (e) {
      self.postMessage({ type: 'figure', key: r.key, error: String(e?.message ?? e) });
    }
  }
}

self.onmessage = async ({ data }) => {
  try {
    if (data.type === 'start') await start(data);
    else if (data.type === 'draw' && campaign) draw(data);
  } catch (e) {
    self.postMessage({ type: 'failed', message: String(e?.message ?? e) });
  }
};
