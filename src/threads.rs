//! Running work on a rayon pool of a chosen size: `--threads` reaches the derive, the
//! mesher and the exporter as a count, and each runs its parallel part through [`in_pool`].
//! A leaf: it knows nothing of fnt's other modules.

/// The most threads a pool is made with. More gain nothing on any machine fnt runs on, and
/// each costs a stack: `--threads 1000000` would spend minutes starting threads.
pub const MAX_THREADS: usize = 256;

/// Reads a `--threads` value: 0 (one per core) up to [`MAX_THREADS`]; the error says
/// which numbers are accepted.
pub fn parse_count(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n <= MAX_THREADS => Ok(n),
        Ok(_) => Err(format!("at most {MAX_THREADS} threads (0 means one per core)")),
        Err(_) => Err(format!("`{s}` is not a number of threads: write 0 (one per core) up to {MAX_THREADS}")),
    }
}

/// Runs `f` on a rayon pool of `threads` threads (at most [`MAX_THREADS`]): on the current
/// pool for 0 or when it already has that many (or when a pool cannot be made, so a
/// failure to start threads costs speed, never the result); otherwise on a pool made for
/// the call.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    let threads = threads.min(MAX_THREADS);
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
        assert_eq!(in_pool(usize::MAX, rayon::current_num_threads), MAX_THREADS);
    }

    #[test]
    fn a_thread_count_is_refused_past_the_most_with_words() {
        assert_eq!(parse_count("0"), Ok(0));
        assert_eq!(parse_count("256"), Ok(256));
        assert!(parse_count("257").unwrap_err().contains("at most 256"));
        assert!(parse_count("-1").unwrap_err().contains("not a number of threads"));
        assert!(parse_count("99999999999999999999999").is_err());
    }
}
