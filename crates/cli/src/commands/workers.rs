//! A small work queue for the benchmarks: items handed out to `jobs` scoped threads as each
//! finishes its last (scenes and trials take very different times), results back in item order.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// `work` on every item, on at most `jobs` threads; the results in the items' order.
pub fn in_parallel<T: Sync, R: Send>(items: &[T], jobs: usize, work: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(items.len()));
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1).min(items.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                let r = work(item);
                results.lock().expect("a worker panicked").push((k, r));
            });
        }
    });
    let mut results = results.into_inner().expect("a worker panicked");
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
}
