//! Cancelling frames: a token the caller holds, and the flag a running frame polls.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, Weak};

/// A cancel token: cloned handles share it; [`CancelToken::cancel`] stops every frame rendering
/// with it (within milliseconds: the frame returns [`crate::ExecError::Interrupted`], never a
/// partial image), and frames started with an already cancelled token stop at once. A token
/// stays cancelled. Thread-safe; cheap to clone.
#[derive(Clone, Debug, Default)]
pub struct CancelToken {
    inner: Arc<TokenState>,
}

#[derive(Debug, Default)]
struct TokenState {
    cancelled: AtomicBool,
    /// The stop flags of the frames running with this token.
    frames: Mutex<Vec<Weak<AtomicBool>>>,
}

impl CancelToken {
    /// A token that is not cancelled.
    pub fn new() -> CancelToken {
        CancelToken::default()
    }

    /// Stops every frame rendering with this token, now and later.
    pub fn cancel(&self) {
        self.inner.cancelled.store(true, Ordering::SeqCst);
        let frames = self.inner.frames.lock().unwrap_or_else(|p| p.into_inner());
        for f in frames.iter().filter_map(Weak::upgrade) {
            f.store(true, Ordering::SeqCst);
        }
    }

    /// Whether [`CancelToken::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.inner.cancelled.load(Ordering::SeqCst)
    }

    /// Links a running frame's stop flag to this token (set now if already cancelled).
    pub(crate) fn link(&self, stop: &Arc<AtomicBool>) {
        let mut frames = self.inner.frames.lock().unwrap_or_else(|p| p.into_inner());
        frames.retain(|w| w.strong_count() > 0);
        frames.push(Arc::downgrade(stop));
        drop(frames);
        if self.is_cancelled() {
            stop.store(true, Ordering::SeqCst);
        }
    }
}
