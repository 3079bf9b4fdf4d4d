//! [`Local`]: the ranks of a distributed frame as threads of one process, messages over
//! channels — what the test suite and the compositing benchmark run binary swap on.

use std::collections::HashMap;
use std::sync::mpsc::{channel, Receiver, Sender};

use crate::composite::Partial;
use crate::error::MpiError;
use crate::exchange::Exchange;
use crate::rect::Rect;

type Message = (usize, i32, Partial);

/// One thread's end of the channels (unbounded: a send never blocks, as MPI's buffered
/// sends; messages that arrive before they are asked for are kept).
pub struct Local {
    me: usize,
    to: Vec<Sender<Message>>,
    rx: Receiver<Message>,
    early: HashMap<(usize, i32), Vec<Partial>>,
    /// Values sent by this rank.
    pub sent: usize,
}

impl Local {
    /// The ends of `n` ranks, index = rank.
    pub fn ranks(n: usize) -> Vec<Local> {
        let (txs, rxs): (Vec<_>, Vec<_>) = (0..n).map(|_| channel()).unzip();
        rxs.into_iter()
            .enumerate()
            .map(|(me, rx)| Local {
                me,
                to: txs.clone(),
                rx,
                early: HashMap::new(),
                sent: 0,
            })
            .collect()
    }
}

impl Exchange for Local {
    fn send(&mut self, to: usize, tag: i32, p: &Partial) -> Result<(), MpiError> {
        self.sent += p.data.len();
        self.to[to]
            .send((self.me, tag, p.clone()))
            .map_err(|_| MpiError::Internal(format!("rank {to} has gone")))
    }

    fn recv(&mut self, from: usize, tag: i32, _k: usize) -> Result<Partial, MpiError> {
        if let Some(v) = self.early.get_mut(&(from, tag)) {
            if !v.is_empty() {
                return Ok(v.remove(0));
            }
        }
        loop {
            let (f, t, p) = self
                .rx
                .recv()
                .map_err(|_| MpiError::Internal(format!("rank {from} has gone")))?;
            if (f, t) == (from, tag) {
                return Ok(p);
            }
            self.early.entry((f, t)).or_default().push(p);
        }
    }

    fn exchange(
        &mut self,
        with: usize,
        tag: i32,
        p: &Partial,
        part: &Rect,
    ) -> Result<Partial, MpiError> {
        self.send(with, tag, &p.clip(part))?;
        self.recv(with, tag, p.k)
    }
}
