//! A small work queue for the benchmarks: items handed out to `jobs` scoped threads as each
//! finishes its last (scenes and trials take very different times); each result is handed to
//! the caller's thread as soon as it is done, so it can be written down at once.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// `work` on every item, on at most `jobs` threads; `done(index, result)` on the calling thread
/// as each finishes, in the order they finish.
pub fn each_in_parallel<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    work: impl Fn(&T) -> R + Sync,
    mut done: impl FnMut(usize, R),
) {
    let next = AtomicUsize::new(0);
    let (send, receive) = mpsc::channel::<(usize, R)>();
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1).min(items.len().max(1)) {
            let send = send.clone();
            let (next, work) = (&next, &work);
            scope.spawn(move || loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                if send.send((k, work(item))).is_err() {
                    break;
                }
            });
        }
        drop(send);
        for (k, r) in receive {
            done(k, r);
        }
    });
}

/// `work` on every item, on at most `jobs` threads; the results in the items' order.
pub fn in_parallel<T: Sync, R: Send>(items: &[T], jobs: usize, work: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let mut results: Vec<(usize, R)> = Vec::with_capacity(items.len());
    each_in_parallel(items, jobs, work, |k, r| results.push((k, r)));
    results.sort_by_key(|(k, _)| *k);
    results.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn results_come_back_in_item_order_whatever_finishes_first() {
        let items: Vec<u64> = (0..12).collect();
        let out = super::in_parallel(&items, 3, |&k| {
            std::thread::sleep(std::time::Duration::from_millis((12 - k) * 2));
            k * 10
        });
        assert_eq!(out, (0..12).map(|k| k * 10).collect::<Vec<_>>());
        assert!(super::in_parallel(&[] as &[u64], 2, |&k| k).is_empty());
    }

    #[test]
    fn each_result_reaches_the_caller_once_as_it_finishes() {
        let items: Vec<u64> = (0..8).collect();
        let mut seen = Vec::new();
        super::each_in_parallel(&items, 2, |&k| k + 1, |k, r| seen.push((k, r)));
        seen.sort();
        assert_eq!(seen, (0..8).map(|k| (k as usize, k + 1)).collect::<Vec<_>>());
    }
}
