//! wasm bindings (pending).
