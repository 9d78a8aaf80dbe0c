// rlg-sfc engine: owns the Rust session and the figures' OffscreenCanvases.
// It runs in a Web Worker (www/worker.js), so reading, parsing and fitting
// never block the page; where a module worker cannot start (the single-file
// build opened from disk) the page runs it on its own thread, unchanged.
//
// The messages in and out are www/protocol.js's: one table, both directions.
// Every update computes the views once (`state`) and draws from them.
import init, { Session } from './pkg/rlg_sfc.js';
import { checked, fromEngine, toEngine } from './protocol.js';

const CHUNK_REPORT_MS = 60;

// Revolutions per part of a series CSV download (about 10 MB of text): a
// long run's series is larger than one JavaScript string can be.
const SERIES_ROWS_PER_PART = 50_000;

// Files up to this size are hashed by the browser (SHA-256 of WebCrypto, on
// its own thread while the chunks are parsed; in WebAssembly the hash is
// about a fifth of a large file's reading time); larger ones chunk by chunk
// in the engine, so that the page never holds a large file whole.
const BROWSER_DIGEST_MAX_BYTES = 64 * 1024 * 1024;

// The SHA-256 of `file` in hex by the browser, or null (no WebCrypto here,
// a large file, or a failed read: the engine hashes it instead).
function browserDigest(file) {
  const subtle = globalThis.crypto?.subtle;
  if (!subtle || file.size > BROWSER_DIGEST_MAX_BYTES) return null;
  return file
    .arrayBuffer()
    .then((bytes) => subtle.digest('SHA-256', bytes))
    .then((digest) => Array.from(new Uint8Array(digest), (b) => b.toString(16).padStart(2, '0')).join(''))
    .catch(() => null);
}

// A PNG with iTXt chunks (UTF-8 `[keyword, text]` pairs) before its IEND.
const CRC_TABLE = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});

function crc32(bytes) {
  let c = 0xffffffff;
  for (const b of bytes) c = CRC_TABLE[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

export async function withPngText(blob, entries) {
  const png = new Uint8Array(await blob.arrayBuffer());
  const utf8 = new TextEncoder();
  const chunks = entries.map(([keyword, text]) => {
    const body = new Uint8Array([...utf8.encode('iTXt'), ...utf8.encode(keyword), 0, 0, 0, 0, 0, ...utf8.encode(text)]);
    const chunk = new Uint8Array(body.length + 8);
    const view = new DataView(chunk.buffer);
    view.setUint32(0, body.length - 4);
    chunk.set(body, 4);
    view.setUint32(body.length + 4, crc32(body));
    return chunk;
  });
  const iend = png.length - 12; // IEND: length, type, CRC, no data
  return new Blob([png.subarray(0, iend), ...chunks, png.subarray(iend)], { type: 'image/png' });
}

export function createEngine(post) {
  let session = null;
  // The series CSV of run `id` as a Blob of parts, never one string.
  function seriesBlob(id) {
    const parts = [session.seriesCsvBegin(id)];
    for (let part; (part = session.seriesCsvNext(SERIES_ROWS_PER_PART)) !== undefined; ) parts.push(new Blob([part]));
    return new Blob(parts, { type: 'text/csv' });
  }
  const canvases = new Map(); // key -> OffscreenCanvas
  let sizes = {}; // key -> [css width, css height]
  let ratio = 1;
  let dark = false;
  let selected = null;
  // The drops (their batch numbers) whose first good file has been shown.
  const dropsShown = new Set();
  let windowH = null; // [t0, t1] in hours, or null for the whole run
  const queue = []; // { key, file, state, fraction }
  const cancelled = new Set();
  let working = false;
  let userFilesSeen = false;
  // The views of the last full state: what `draw` draws from, so that an
  // update computes each view (a model view corrects the whole run) once.
  let views = { run: null, view: null, model: null, comparisonRuns: 0, plan: null };
  // The plan panel's targets while it is open ({term key: text}), else null.
  let planTargets = null;

  const postQueue = () => post(fromEngine.queue(queue.map(({ key, file, state, fraction }) => ({ key, name: file.name, size: file.size, state, fraction }))));

  function firstGood() {
    const good = session.list().find((r) => r.ok);
    return good ? good.id : null;
  }

  function state(reason) {
    let view = selected === null ? null : session.runView(selected) ?? null;
    if (!view) {
      selected = firstGood();
      view = selected === null ? null : session.runView(selected) ?? null;
    }
    const model = selected === null ? null : session.modelView(selected) ?? null;
    const comparison = session.comparison();
    views = { run: view ? selected : null, view, model, comparisonRuns: comparison.rows.length, plan: views.plan };
    return fromEngine.state({ reason, selected, window: windowH, list: session.list(), view, comparison, model });
  }

  function draw() {
    const started = performance.now();
    const errors = [];
    const layouts = {}; // key -> where its panels and legend are (CSS px)
    const size = (key) => sizes[key] ?? [640, 380];
    const run = views.run;
    for (const [key, canvas] of canvases) {
      const [w, h] = size(key);
      if (w < 10 || h < 10) continue;
      try {
        if (key.startsWith('fig-') && run !== null) {
          layouts[key] = session.draw(run, key.slice(4), canvas, w, h, ratio, dark, windowH?.[0], windowH?.[1]);
        } else if (key === 'compare' && views.comparisonRuns >= 2) {
          layouts[key] = session.drawComparison(canvas, w, h, ratio, dark);
        } else if (key === 'model-allan' && run !== null && views.model && !views.model.error) {
          session.drawModelAllan(run, canvas, w, h, ratio, dark);
        } else if (key === 'plan' && planTargets !== null && views.plan?.ok) {
          layouts[key] = session.drawPlan(canvas, w, h, ratio, dark);
        }
      } catch (e) {
        errors.push(`${key}: ${e.message ?? e}`);
      }
    }
    const backing = [...canvases].map(([key, c]) => [key, c.width, c.height]);
    post(fromEngine.drawn(performance.now() - started, errors, backing, layouts));
  }

  // The plan of the selected run for the open panel's targets.
  function planNow() {
    if (planTargets === null) return;
    views.plan = views.run === null ? null : session.planView(views.run, planTargets);
    post(fromEngine.plan(views.plan));
  }

  function publish(reason) {
    post(state(reason));
    postExports();
    planNow();
    draw();
  }

  // The downloads the page starts within the click (a download after a
  // round trip to the worker is outside the user's gesture, which Chrome
  // throttles): the JSON report and the selected run's model, made now.
  let seq = 0; // the last page message handled
  function postExports() {
    let model = null;
    try {
      if (views.run !== null) model = session.modelJson(views.run);
    } catch {
      model = null;
    }
    post(fromEngine.exports(seq, session.reportJson(), model, views.view?.name ?? 'run'));
  }

  async function readInto(entry) {
    const { file } = entry;
    if (cancelled.has(entry.key)) return false;
    entry.digest = browserDigest(file);
    if (entry.digest) session.uploadBeginUnhashed(file.name, file.size);
    else session.uploadBegin(file.name, file.size);
    const reader = file.stream().getReader();
    let read = 0;
    let lastReport = 0;
    for (;;) {
      if (cancelled.has(entry.key)) {
        await reader.cancel();
        session.uploadCancel();
        return false;
      }
      const { done, value } = await reader.read();
      if (done) break;
      if (!session.uploadChunk(value)) {
        // Not plain numeric CSV (or an error to report by line): uploadFinish
        // says so and the file is read whole.
        await reader.cancel();
        break;
      }
      read += value.length;
      const now = performance.now();
      if (now - lastReport > CHUNK_REPORT_MS) {
        entry.fraction = file.size ? read / file.size : 1;
        postQueue();
        lastReport = now;
      }
    }
    return true;
  }

  // A trap of the wasm module (a panic, memory exhausted) leaves it unusable:
  // say so once, with the file being worked on, and take no more messages;
  // the page starts a new engine without that file.
  let dead = false;
  const isTrap = (e) => e instanceof WebAssembly.RuntimeError || /unreachable|RuntimeError|memory access out of bounds/i.test(String(e?.message ?? e));
  function died(e) {
    if (dead) return;
    dead = true;
    const entry = queue[0];
    post(fromEngine.crashed(String(e?.message ?? e), entry ? entry.key : null, entry ? entry.file.name : null));
  }

  async function work() {
    try {
      await workBatch();
    } catch (e) {
      working = false;
      if (isTrap(e)) died(e);
      else post(fromEngine.error(e.message ?? String(e)));
    }
  }

  async function workBatch() {
    if (working) return;
    working = true;
    const started = performance.now();
    let analysed = 0;
    let failed = 0;
    // Where the batch's time went (ms), for the status line's tooltip and the tests.
    const phases = { reading: 0, analysing: 0, views: 0, drawing: 0 };
    const since = (t) => performance.now() - t;
    while (queue.length) {
      const entry = queue[0];
      if (!cancelled.has(entry.key)) {
        entry.state = 'reading';
        entry.fraction = 0;
        postQueue();
        let complete = false;
        const readStarted = performance.now();
        if (session.refuseIfTooLarge(entry.file.name, entry.file.size) !== undefined) {
          // Listed with its error, like any file that fails; nothing is read.
          failed++;
          cancelled.add(entry.key);
        }
        try {
          complete = await readInto(entry);
        } catch (e) {
          post(fromEngine.error(`${entry.file.name}: ${e.message ?? e}`));
          failed++;
        }
        phases.reading += since(readStarted);
        if (complete && !cancelled.has(entry.key)) {
          const analysisStarted = performance.now();
          entry.state = 'analysing';
          entry.fraction = 1;
          postQueue();
          if (!userFilesSeen) {
            session.removeExamples();
            userFilesSeen = true;
            selected = null;
          }
          // A file the browser could not hash is read whole and hashed here.
          const digest = entry.digest ? await entry.digest : undefined;
          let id = digest === undefined ? session.uploadFinish(entry.file.name) : session.uploadFinishHashed(entry.file.name, digest ?? '');
          if (id === undefined) {
            id = session.addFile(entry.file.name, new Uint8Array(await entry.file.arrayBuffer()));
          }
          phases.analysing += since(analysisStarted);
          const viewsStarted = performance.now();
          const list = session.list();
          const isOk = (runId) => list.some((r) => r.id === runId && r.ok);
          const ok = isOk(id);
          const before = selected;
          // The first good file of each drop is shown: the run just handed over.
          if (ok && (!dropsShown.has(entry.batch) || selected === null || !isOk(selected))) selected = id;
          if (ok) dropsShown.add(entry.batch);
          ok ? analysed++ : failed++;
          // The run list follows every file, the selected run's numbers when
          // the selection changes; the comparison and the figures come at the
          // end of the batch (all of them for every file of a batch of 50 had
          // been a sixth of its time).
          post(selected !== before ? state('file') : fromEngine.state({ reason: 'file', partial: true, selected, window: windowH, list }));
          phases.views += since(viewsStarted);
        }
      }
      cancelled.delete(entry.key);
      queue.shift();
      postQueue();
      // Let messages (cancel, select, resize) in between files.
      await new Promise((resolve) => setTimeout(resolve, 0));
    }
    working = false;
    windowH = null;
    const viewsStarted = performance.now();
    post(state('batch'));
    postExports();
    phases.views += since(viewsStarted);
    const drawStarted = performance.now();
    draw();
    phases.drawing += since(drawStarted);
    post(fromEngine.batch(performance.now() - started, analysed, failed, phases));
  }

  async function handle(msg) {
    if (dead) return;
    if (typeof msg?.seq === 'number') seq = msg.seq;
    switch (checked(toEngine, msg).type) {
      case 'init':
        try {
          await init(msg.wasm ? { module_or_path: await msg.wasm } : undefined);
        } catch (e) {
          // The module uses WebAssembly SIMD: a browser without it fails here.
          throw new Error(`this browser cannot run rlg-sfc's WebAssembly module (it needs WebAssembly SIMD: Chrome or Edge 91+, Firefox 89+, Safari 16.4+): ${e.message ?? e}`);
        }
        session = new Session();
        post(fromEngine.figures(Session.figures()));
        break;
      case 'canvases': {
        for (const [key, canvas] of msg.canvases) canvases.set(key, canvas);
        sizes = msg.sizes;
        ratio = msg.ratio;
        dark = msg.dark;
        const started = performance.now();
        selected = session.addExample();
        publish('example');
        post(fromEngine.ready(performance.now() - started));
        break;
      }
      case 'files':
        for (const [k, file] of msg.files.entries()) queue.push({ key: `${msg.batch}-${k}`, batch: msg.batch, file, state: 'waiting', fraction: 0 });
        postQueue();
        work();
        break;
      case 'cancel':
        for (const entry of queue) if (msg.all || entry.key === msg.key) cancelled.add(entry.key);
        break;
      case 'remove':
        session.remove(msg.id);
        if (selected === msg.id) selected = null;
        publish('remove');
        break;
      case 'select':
        selected = msg.id;
        windowH = null;
        publish('select');
        break;
      case 'settings':
        try {
          const problem = Session.checkSettings(msg.kn, msg.theta, msg.latitude, msg.lockIn);
          if (problem) {
            post(fromEngine.error(problem.message, problem.field));
            break;
          }
          const started = performance.now();
          session.setSettings(msg.kn, msg.theta, msg.estimator, msg.latitude, msg.lockIn);
          publish('settings');
          post(fromEngine.settings(performance.now() - started, msg.kn, msg.theta, msg.estimator, msg.latitude, msg.lockIn));
        } catch (e) {
          post(fromEngine.error(e.message ?? String(e), 'settings'));
        }
        break;
      case 'resize':
        sizes = { ...sizes, ...msg.sizes };
        ratio = msg.ratio ?? ratio;
        draw();
        break;
      case 'theme':
        dark = msg.dark;
        draw();
        break;
      case 'window': {
        // A window the run cannot show is said at the window form; the
        // figures stay as they were.
        const problem = msg.window && views.run !== null ? session.windowProblem(views.run, msg.window[0], msg.window[1]) : undefined;
        if (problem) {
          post(fromEngine.error(problem, 'window'));
          break;
        }
        windowH = msg.window;
        publish('window');
        break;
      }
      case 'fitWindow': {
        if (views.run === null || !windowH) break;
        try {
          selected = session.fitWindow(views.run, windowH[0], windowH[1]);
          windowH = null;
          publish('fit');
        } catch (e) {
          post(fromEngine.error(e.message ?? String(e), 'window'));
        }
        break;
      }
      case 'readout':
        post(fromEngine.readout(views.run === null ? null : session.readout(views.run, msg.hours) ?? null));
        break;
      case 'export': {
        const id = selected;
        const name = views.view?.name ?? 'run';
        try {
          const text = {
            json: () => session.reportJson(),
            html: () => session.htmlReport(),
            csv: () => seriesBlob(id),
            model: () => session.modelJson(id),
          }[msg.kind]();
          post(fromEngine.export(msg.kind, name, text));
        } catch (e) {
          post(fromEngine.error(e.message ?? String(e)));
        }
        break;
      }
      case 'png': {
        // At the print size (1600 × 1000 px), light, with the figure's
        // title, the run's name and the provenance drawn and in the file.
        if (views.run === null || !msg.key.startsWith('fig-')) break;
        const canvas = new OffscreenCanvas(1, 1);
        const text = session.drawExport(views.run, msg.key.slice(4), canvas, windowH?.[0], windowH?.[1]);
        const blob = await canvas.convertToBlob({ type: 'image/png' });
        post(fromEngine.png(msg.key, views.view?.name ?? 'run', await withPngText(blob, text)));
        break;
      }
      case 'record':
        session.setRecord(msg.gyroSerial, msg.operator);
        postExports();
        break;
      case 'model':
        try {
          session.setModel(msg.name, msg.text);
          publish('model');
        } catch (e) {
          post(fromEngine.error(e.message ?? String(e), 'model'));
        }
        break;
      case 'clearModel':
        session.clearModel();
        publish('model');
        break;
      case 'failed':
        session.addFailed(msg.name, msg.message);
        break;
      case 'plan':
        planTargets = msg.targets;
        planNow();
        draw();
        break;
      case 'crashTest':
        session.crashForTest();
        break;
      default:
        post(fromEngine.error(`message ${msg.type} is in the protocol but not handled`));
    }
  }

  // One message at a time, in order (the wasm module must be ready before
  // the canvases arrive); a long batch runs in `work` between messages.
  let chain = Promise.resolve();
  return {
    handle(msg) {
      chain = chain.then(() => handle(msg)).catch((e) => (isTrap(e) ? died(e) : post(fromEngine.error(e.message ?? String(e)))));
      return chain;
    },
  };
}
