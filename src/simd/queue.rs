//! The runs of one lane-engine batch of one shape: the batch's instances longest first, and
//! ahead of them the follow-ups that runs ending on the lanes asked for
//! ([`crate::batch::FollowUps`]), so that a refinement's next rung starts while the batch's
//! other runs still hold the lanes instead of waiting for the next batch.

use crate::batch::FollowUps;
use crate::error::Result;
use crate::simulate::{Instance, Outcome};
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// The (rollers, threads) of an instance: instances of different shapes never share a vector.
pub(super) type Shape = (usize, usize);

/// The shape of `inst`.
pub(super) fn shape(inst: &Instance) -> Shape {
    (inst.derived.rollers, inst.derived.threads)
}

/// A run to start.
pub(super) struct Run<'a> {
    /// Its tag in the batch.
    pub tag: usize,
    /// The batch's instance, or a follow-up's or spare run's own.
    pub inst: Cow<'a, Instance>,
    /// A spare run's flag ([`crate::batch::Spare`]): set, the run stops without an outcome.
    pub dropped: Option<Arc<AtomicBool>>,
}

/// One shape's queue of a batch.
pub(super) struct Queue<'a> {
    shape: Shape,
    batch: &'a [Instance],
    /// (predicted steps, position in `batch`) of the instances without and with a negative
    /// clearance, each longest first (ties by position).
    order: [Vec<(u64, usize)>; 2],
    next: [AtomicUsize; 2],
    /// Follow-ups of this shape not started yet: started before the rest of `order`, since a
    /// finer rung is longer than what is left of a longest-first queue.
    follow_ups: Mutex<Vec<(usize, Instance)>>,
    /// The length of `follow_ups`, read without its lock.
    waiting: AtomicUsize,
    /// Follow-ups of another shape, for after this queue.
    other: &'a Mutex<Vec<(usize, Instance)>>,
    sink: &'a dyn FollowUps,
    /// Per kind of vector (without, with the far flanks): the sink's
    /// [`FollowUps::spare_offers`] when it last had no spare run for it.
    no_spare: [AtomicU64; 2],
}

impl<'a> Queue<'a> {
    /// The runs of `shape` among `batch`, longest first; outcomes go to `sink`, and follow-ups
    /// of another shape to `other`.
    pub(super) fn new(
        shape: Shape,
        batch: &'a [Instance],
        sink: &'a dyn FollowUps,
        other: &'a Mutex<Vec<(usize, Instance)>>,
    ) -> Self {
        let class = |interferes: bool| {
            let mut order: Vec<(u64, usize)> = (0..batch.len())
                .filter(|&i| self::shape(&batch[i]) == shape)
                .filter(|&i| batch[i].interferes() == interferes)
                .map(|i| (batch[i].expected_steps(), i))
                .collect();
            // Longest first (ties by position): the last lanes to run are the short ones.
            order.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
            order
        };
        Queue {
            shape,
            batch,
            order: [class(false), class(true)],
            next: [AtomicUsize::new(0), AtomicUsize::new(0)],
            follow_ups: Mutex::new(Vec::new()),
            waiting: AtomicUsize::new(0),
            other,
            sink,
            no_spare: [AtomicU64::new(0), AtomicU64::new(0)],
        }
    }

    /// A queue of follow-ups alone (`runs`, of one shape, not empty), for those whose shape's
    /// queue had ended when they were asked for.
    pub(super) fn of_follow_ups(
        runs: Vec<(usize, Instance)>,
        sink: &'a dyn FollowUps,
        other: &'a Mutex<Vec<(usize, Instance)>>,
    ) -> Self {
        Queue {
            shape: shape(&runs[0].1),
            batch: &[],
            order: [Vec::new(), Vec::new()],
            next: [AtomicUsize::new(0), AtomicUsize::new(0)],
            waiting: AtomicUsize::new(runs.len()),
            follow_ups: Mutex::new(runs),
            other,
            sink,
            no_spare: [AtomicU64::new(0), AtomicU64::new(0)],
        }
    }

    /// Runs of the batch in this queue (follow-ups not counted).
    pub(super) fn len(&self) -> usize {
        self.order[0].len() + self.order[1].len()
    }

    /// Follow-ups waiting to start.
    pub(super) fn waiting(&self) -> usize {
        self.waiting.load(Ordering::Acquire)
    }

    /// The next run to start in a vector that holds an instance with a negative clearance
    /// (`interfering`) or none: a follow-up if one waits, else the batch's next.
    ///
    /// A vector evaluates the far flanks of all its lanes while one of them interferes, so
    /// the interfering instances gather in as few vectors as they can: a vector that holds one
    /// takes the next of them first; one that holds none takes the longer of the two heads
    /// (the batch stays longest first), then the others.
    pub(super) fn pop(&self, interfering: bool) -> Option<Run<'a>> {
        // An idle lane asks at every step: without a lock while no follow-up waits.
        if self.waiting.load(Ordering::Acquire) > 0 {
            let mut f = lock(&self.follow_ups);
            if let Some((tag, inst)) = f.pop() {
                self.waiting.store(f.len(), Ordering::Release);
                return Some(Run {
                    tag,
                    inst: Cow::Owned(inst),
                    dropped: None,
                });
            }
        }
        let head = |k: usize| Some(self.order[k].get(self.next[k].load(Ordering::Relaxed))?.0);
        let first = match (head(0), head(1)) {
            (_, Some(_)) if interfering => 1,
            (Some(p), Some(f)) if f > p => 1,
            (None, _) => 1,
            _ => 0,
        };
        // Another worker may take the head just seen: then the next, or the other order's.
        for k in [first, 1 - first] {
            if self.next[k].load(Ordering::Relaxed) >= self.order[k].len() {
                continue;
            }
            if let Some(&(_, i)) = self.order[k].get(self.next[k].fetch_add(1, Ordering::Relaxed)) {
                return Some(Run {
                    tag: i,
                    inst: Cow::Borrowed(&self.batch[i]),
                    dropped: None,
                });
            }
        }
        None
    }

    /// A spare run of the sink's ([`FollowUps::spare`]) for a lane that [`Queue::pop`] left
    /// idle, in a vector that evaluates the far flanks (`far_flanks`) or not. Between two moves
    /// of [`FollowUps::spare_offers`], the sink is asked once for each kind of vector.
    pub(super) fn spare(&self, far_flanks: bool) -> Option<Run<'a>> {
        let offers = self.sink.spare_offers();
        let none_at = &self.no_spare[usize::from(far_flanks)];
        if offers == 0 || none_at.load(Ordering::Acquire) == offers {
            return None;
        }
        let Some(s) = self.sink.spare(self.shape.0, self.shape.1, far_flanks) else {
            none_at.store(offers, Ordering::Release);
            return None;
        };
        Some(Run {
            tag: s.tag,
            inst: Cow::Owned(s.inst),
            dropped: Some(s.dropped),
        })
    }

    /// Run `tag` ended with `outcome`: to the sink, and its follow-ups into the queues.
    pub(super) fn ended(&self, tag: usize, outcome: Outcome) -> Result<()> {
        let more = self.sink.ended(tag, outcome)?;
        if more.is_empty() {
            return Ok(());
        }
        let (mine, theirs): (Vec<_>, Vec<_>) =
            more.into_iter().partition(|(_, i)| shape(i) == self.shape);
        let mut f = lock(&self.follow_ups);
        f.extend(mine);
        self.waiting.store(f.len(), Ordering::Release);
        drop(f);
        lock(self.other).extend(theirs);
        Ok(())
    }
}

/// `m`'s data; a worker that panicked while holding it has already failed the batch.
pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The [`FollowUps`] of a batch without follow-ups: each outcome by its tag.
pub(super) struct Collect(pub(super) Mutex<Vec<Option<Outcome>>>);

impl FollowUps for Collect {
    fn ended(&self, tag: usize, outcome: Outcome) -> Result<Vec<(usize, Instance)>> {
        lock(&self.0)[tag] = Some(outcome);
        Ok(Vec::new())
    }
}
