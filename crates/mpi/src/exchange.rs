//! [`Exchange`]: how binary swap moves partials between ranks — over MPI
//! (`crate::protocol`) or over channels between threads (`crate::local`).

use crate::composite::Partial;
use crate::error::MpiError;
use crate::rect::Rect;

/// Point-to-point transfer of partials between ranks.
pub trait Exchange {
    /// Sends `p` to rank `to` (may return before it is received).
    fn send(&mut self, to: usize, tag: i32, p: &Partial) -> Result<(), MpiError>;
    /// Receives the partial of `k` values per pixel that rank `from` sent with `tag`.
    fn recv(&mut self, from: usize, tag: i32, k: usize) -> Result<Partial, MpiError>;
    /// Sends the part of `p` inside `part` to `with` and receives `with`'s partial, without
    /// deadlock when both call it.
    fn exchange(
        &mut self,
        with: usize,
        tag: i32,
        p: &Partial,
        part: &Rect,
    ) -> Result<Partial, MpiError>;
}
