//! A spinner on stderr for long builds: it names the stage running (deriving, meshing,
//! writing) and appears only once the build has run for a second, so quick builds print
//! nothing extra. Off when stderr is not a terminal, and always left off for output meant
//! for programs.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long a build runs before the spinner shows: a second, or `FNT_PROGRESS_DELAY_MS`
/// milliseconds (for tests, which cannot count on a build taking a second).
fn delay() -> Duration {
    std::env::var("FNT_PROGRESS_DELAY_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .map_or(Duration::from_secs(1), |ms| Duration::from_millis(ms.min(60_000)))
}

/// The spinner running now, if any, so that lines printed meanwhile go above it.
static RUNNING: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Runs `f` (which writes a line to stderr, such as a rule file's `print`) with the spinner
/// cleared, and draws the spinner again after it: the line stands above it instead of being
/// written over by it.
pub fn above<R>(f: impl FnOnce() -> R) -> R {
    let bar = RUNNING.lock().ok().and_then(|b| b.clone());
    match bar {
        Some(b) => b.suspend(f),
        None => f(),
    }
}

/// A stage spinner; [`Progress::finish`] (or dropping it) clears it.
pub struct Progress {
    bar: Option<(ProgressBar, Arc<AtomicBool>)>,
}

impl Progress {
    /// A spinner starting at stage `first`, shown if `enabled` and stderr is a terminal.
    pub fn start(enabled: bool, first: &str) -> Progress {
        use std::io::IsTerminal;
        if !enabled || !std::io::stderr().is_terminal() {
            return Progress { bar: None };
        }
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
            bar.set_style(style);
        }
        bar.set_message(first.to_string());
        let done = Arc::new(AtomicBool::new(false));
        let (b, d, wait) = (bar.clone(), done.clone(), delay());
        std::thread::spawn(move || {
            std::thread::sleep(wait);
            if !d.load(Ordering::Acquire) {
                b.set_draw_target(ProgressDrawTarget::stderr());
                b.enable_steady_tick(Duration::from_millis(120));
            }
        });
        if let Ok(mut running) = RUNNING.lock() {
            *running = Some(bar.clone());
        }
        Progress { bar: Some((bar, done)) }
    }

    /// Names the stage now running.
    pub fn stage(&self, name: &str) {
        if let Some((bar, _)) = &self.bar {
            bar.set_message(name.to_string());
        }
    }

    /// Removes the spinner (before the final report line).
    pub fn finish(&self) {
        if let Some((bar, done)) = &self.bar {
            done.store(true, Ordering::Release);
            if let Ok(mut running) = RUNNING.lock() {
                *running = None;
            }
            bar.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
