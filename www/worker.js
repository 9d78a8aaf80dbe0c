// The page's Web Worker: its own wasm instance, running the engine.
import { createEngine } from './engine.js';

const engine = createEngine((message, transfer) => self.postMessage(message, transfer ?? []));
self.onmessage = (event) => engine.handle(event.data);
