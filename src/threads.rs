//! Running work on a rayon pool of a chosen size: `--threads` reaches the derive, the
//! mesher and the exporter as a count, and each runs its parallel part through [`in_pool`].
//! A leaf: it knows nothing of fnt's other modules.

/// Runs `f` on a rayon pool of `threads` threads: on the current pool for 0 or when it
/// already has that many (or when a pool cannot be made, so a failure to start threads
/// costs speed, never the result); otherwise on a pool made for the call.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    if threads == 0 || threads == rayon::current_num_threads() {
        return f();
    }
    match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_work_runs_on_a_pool_of_the_size_asked() {
        assert_eq!(in_pool(3, rayon::current_num_threads), 3);
        assert_eq!(in_pool(1, rayon::current_num_threads), 1);
        let here = rayon::current_num_threads();
        assert_eq!(in_pool(0, rayon::current_num_threads), here);
    }
}
