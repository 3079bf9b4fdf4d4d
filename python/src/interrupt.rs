//! Long work without the GIL that Ctrl-C interrupts: the work runs on a worker thread while
//! the calling thread, with the GIL released, waits for it and every [`POLL`] checks Python's
//! signals; a pending `KeyboardInterrupt` (or any exception a signal handler raises) cancels
//! the work, waits for it to stop and is raised.

use crossbeam_channel as mpsc;
use std::time::Duration;

use pyo3::prelude::*;

/// How often the waiting thread checks for signals: well inside the 0.2 s that Ctrl-C may
/// take, and cheap (one GIL round trip).
pub const POLL: Duration = Duration::from_millis(20);

/// Runs `work` on a worker thread without the GIL; `cancel` is called once if a signal
/// handler raises meanwhile (the work must then stop soon), and that exception is returned
/// after the work has stopped. A panic in `work` is resumed here (PyO3 turns it into
/// `PanicException`).
pub fn run<T: Send>(
    py: Python<'_>,
    cancel: &(dyn Fn() + Sync),
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::bounded::<()>(1);
        let handle = s.spawn(move || {
            let r = work();
            let _ = tx.send(());
            r
        });
        let mut raised = None;
        loop {
            let waited = py.detach(|| rx.recv_timeout(POLL));
            if !matches!(waited, Err(mpsc::RecvTimeoutError::Timeout)) {
                break;
            }
            if raised.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel();
                    raised = Some(e);
                }
            }
        }
        let result = py.detach(|| handle.join());
        let value = match result {
            Ok(v) => v,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        match raised {
            Some(e) => Err(e),
            None => Ok(value),
        }
    })
}

/// Waits on `rx` without the GIL, checking signals every [`POLL`]; `cancel` is called and the
/// exception returned if a signal handler raises. `Ok(None)` when the sender is gone.
pub fn recv<T: Send>(
    py: Python<'_>,
    rx: &mpsc::Receiver<T>,
    cancel: &(dyn Fn() + Sync),
) -> PyResult<Option<T>> {
    loop {
        match py.detach(|| rx.recv_timeout(POLL)) {
            Ok(v) => return Ok(Some(v)),
            Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(None),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(e) = py.check_signals() {
                    cancel();
                    return Err(e);
                }
            }
        }
    }
}
