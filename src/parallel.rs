//! Two independent pieces of work at once where the platform has threads.
//!
//! The command line runs them on two threads (`std::thread::scope`); the
//! page's WebAssembly has no threads (and the single offline file could not
//! have them: shared memory needs cross-origin isolation headers), so there
//! they run one after the other. The results are the same either way.
//!
//! `RLG_SFC_THREADS=1` in the environment makes the command line run them
//! in turn too (the benchmark's single-thread column).
//!
//! Many files ([`map_in_order`]) are spread over the cores, one file a
//! thread at a time; within such a thread [`join`] runs its two pieces in
//! turn, so that two files do not ask for four threads of two cores.

#[cfg(not(target_arch = "wasm32"))]
fn one_thread() -> bool {
    static ONE_THREAD: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ONE_THREAD.get_or_init(|| std::env::var("RLG_SFC_THREADS").is_ok_and(|v| v.trim() == "1"))
}

#[cfg(not(target_arch = "wasm32"))]
thread_local! {
    /// Set in the threads of [`map_in_order`]: the cores are taken.
    static IN_A_FILE_THREAD: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// `f` of every item, in the items' order, the items spread over the
/// machine's cores (at most one thread a core, one item a thread at a
/// time, the next item to the first thread free). One item, one core, the
/// page's wasm or `RLG_SFC_THREADS=1`: here, in turn. A panic is passed on.
pub fn map_in_order<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    #[cfg(not(target_arch = "wasm32"))]
    {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = cores.min(items.len());
        if threads > 1 && !one_thread() && !IN_A_FILE_THREAD.with(|c| c.get()) {
            return spread(items, &f, threads);
        }
    }
    items.iter().map(f).collect()
}

#[cfg(not(target_arch = "wasm32"))]
fn spread<T: Sync, R: Send>(items: &[T], f: &(impl Fn(&T) -> R + Sync), threads: usize) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, R)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    IN_A_FILE_THREAD.with(|c| c.set(true));
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(item) = items.get(k) else { break mine };
                        mine.push((k, f(item)));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| {
                w.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    done.sort_unstable_by_key(|(k, _)| *k);
    done.into_iter().map(|(_, r)| r).collect()
}

/// Runs `a` and `b` and returns both results; `b` on a second thread when
/// there is one. A panic in either is passed on, as if it ran here.
pub fn join<A: Send, B: Send>(
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    #[cfg(not(target_arch = "wasm32"))]
    {
        if one_thread() || IN_A_FILE_THREAD.with(|c| c.get()) {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Uneven work, so that the threads finish out of order.
    fn work(k: u64) -> u64 {
        (0..(k * 7919) % 5000).fold(k, |acc, i| acc.wrapping_mul(31).wrapping_add(i))
    }

    #[test]
    fn many_items_come_back_in_their_order_whichever_thread_took_them() {
        let items: Vec<u64> = (0..200).collect();
        let out = map_in_order(&items, |&k| work(k));
        assert_eq!(out, items.iter().map(|&k| work(k)).collect::<Vec<_>>());
        assert!(map_in_order(&[] as &[u64], |&k| k).is_empty());
    }

    #[test]
    fn a_join_inside_a_file_thread_still_gives_both_results() {
        let items = [1, 2, 3, 4];
        let out = map_in_order(&items, |&k| join(|| k * 2, || k * 3));
        assert_eq!(out, vec![(2, 3), (4, 6), (6, 9), (8, 12)]);
    }
}
