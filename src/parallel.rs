//! Two independent pieces of work at once where the platform has threads.
//!
//! The command line runs them on two threads (`std::thread::scope`); the
//! page's WebAssembly has no threads (and the single offline file could not
//! have them: shared memory needs cross-origin isolation headers), so there
//! they run one after the other. The results are the same either way.
//!
//! `RLG_SFC_THREADS=1` in the environment makes the command line run them
//! in turn too (the benchmark's single-thread column).

/// Runs `a` and `b` and returns both results; `b` on a second thread when
/// there is one. A panic in either is passed on, as if it ran here.
pub fn join<A: Send, B: Send>(
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    #[cfg(not(target_arch = "wasm32"))]
    {
        static ONE_THREAD: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        if *ONE_THREAD
            .get_or_init(|| std::env::var("RLG_SFC_THREADS").is_ok_and(|v| v.trim() == "1"))
        {
            return (a(), b());
        }
        std::thread::scope(|scope| {
            let second = scope.spawn(b);
            let first = a();
            match second.join() {
                Ok(second) => (first, second),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        })
    }
    #[cfg(target_arch = "wasm32")]
    {
        (a(), b())
    }
}
