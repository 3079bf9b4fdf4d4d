//! [`MpiExchange`]: binary swap's partials as MPI messages (the compositing phase of the rank
//! protocol, [`crate::protocol`]).

use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use crate::composite::Partial;
use crate::error::MpiError;
use crate::exchange::Exchange;
use crate::rect::Rect;

/// Partials as MPI messages: two messages with the same tag (MPI keeps their order between
/// one sender and one receiver), the rectangle (`[x0, y0, x1, y1]`, `u32`) and the values,
/// sent from the partial's own buffer where the part is whole rows of it.
pub(crate) struct MpiExchange<'a> {
    pub(crate) world: &'a SimpleCommunicator,
}

fn rect_message(r: &Rect) -> [u32; 4] {
    [r.x0, r.y0, r.x1, r.y1]
}

/// The partial of a received rectangle and values, checked against each other.
fn received(r: &[u32], data: Vec<f32>, k: usize, from: usize) -> Result<Partial, MpiError> {
    let bad = || MpiError::Internal(format!("a partial from rank {from} is malformed"));
    let [x0, y0, x1, y1] = <[u32; 4]>::try_from(r).map_err(|_| bad())?;
    let rect = Rect { x0, y0, x1, y1 };
    let rect = if rect.is_empty() {
        Rect::default()
    } else {
        rect
    };
    if data.len() != rect.area() * k {
        return Err(bad());
    }
    Ok(Partial { rect, k, data })
}

impl Exchange for MpiExchange<'_> {
    fn send(&mut self, to: usize, tag: i32, p: &Partial) -> Result<(), MpiError> {
        let peer = self.world.process_at_rank(to as i32);
        peer.send_with_tag(&rect_message(&p.rect)[..], tag);
        peer.send_with_tag(&p.data[..], tag);
        Ok(())
    }

    fn recv(&mut self, from: usize, tag: i32, k: usize) -> Result<Partial, MpiError> {
        let peer = self.world.process_at_rank(from as i32);
        let (r, _) = peer.receive_vec_with_tag::<u32>(tag);
        let (data, _) = peer.receive_vec_with_tag::<f32>(tag);
        received(&r, data, k, from)
    }

    fn exchange(
        &mut self,
        with: usize,
        tag: i32,
        p: &Partial,
        part: &Rect,
    ) -> Result<Partial, MpiError> {
        let part = p.rect.intersect(part);
        let copy;
        let values: &[f32] = match p.rows(&part) {
            Some(rows) => rows,
            None => {
                copy = p.clip(&part);
                &copy.data
            }
        };
        let head = rect_message(&part);
        let peer = self.world.process_at_rank(with as i32);
        let (r, data) = mpi::request::scope(|scope| {
            let a = peer.immediate_send_with_tag(scope, &head[..], tag);
            let b = peer.immediate_send_with_tag(scope, values, tag);
            let (r, _) = peer.receive_vec_with_tag::<u32>(tag);
            let (data, _) = peer.receive_vec_with_tag::<f32>(tag);
            a.wait();
            b.wait();
            (r, data)
        });
        received(&r, data, p.k, with)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn received_partials_are_checked() {
        let r = Rect {
            x0: 3,
            y0: 1,
            x1: 5,
            y1: 2,
        };
        let p = received(&rect_message(&r), vec![0.1, 0.2, 0.3, 0.4], 2, 1).unwrap();
        assert_eq!((p.rect, p.data.len()), (r, 4));
        assert_eq!(
            received(&[0, 0, 0, 0], vec![], 4, 1).unwrap(),
            Partial::empty(4)
        );
        assert!(received(&rect_message(&r), vec![0.0; 3], 2, 1).is_err());
        assert!(received(&[0], vec![], 1, 1).is_err());
    }
}
