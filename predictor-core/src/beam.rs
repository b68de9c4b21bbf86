//! Decoding the future: beam search over action sequences and greedy decoding (beam width 1, the same search);
//! [`crate::Anticipator`] runs it on the encoder's context, and [`crate::host::exhaustive()`] is its reference in the tests.
//!
//! # Beam search
//! Hypotheses are action prefixes scored by their summed log-probability, `score = score_parent + log p(a | prefix)`
//! (one f32 addition per step, in step order). At each step every live hypothesis is expanded by every action and the
//! best `K` candidates are kept. A hypothesis that has emitted END (when the model has one) is finished: END is
//! absorbing, so it has a single continuation, END, with probability 1 and its score unchanged. A hypothesis whose
//! score is already below the last of `K` candidates found so far is not expanded (its children cannot score more than
//! it): the beams are those of the full expansion, and a decoder step that would have overflowed there is not run.
//!
//! **Tie-break** (deterministic, the same on every target): candidate `a` ranks before `b` when
//! `a.score > b.score`; on equal scores, when `a`'s parent ranked higher; then when `a`'s own step log-probability is
//! higher; then when `a`'s action id is lower. With width 1 this is exactly greedy decoding: the argmax of each step's
//! distribution, the lowest id on ties.
//!
//! # Memory
//! `K` decoder states, updated in place. The children of one hypothesis start from the same state, so they share its
//! slot and the decoder's preparation for that state (the float model's recurrent product, one matrix-vector
//! product per parent instead of one per child); at each step the last of them advances in the slot itself, the
//! others from it into slots that no live hypothesis needs any more (the decoder reads the parent's state where it
//! is: no copy).
//!
//! # One search, two schedules
//! The search is written once (`search`); how a step runs the decoder over its live hypotheses is a `Schedule`.
//! Every decoder runs one hypothesis at a time (`OneByOne`), skipping those that cannot place a child as the bar
//! rises. The x86-64 AVX2 host's column decoder runs each step in stages across all its hypotheses, so that the
//! processor overlaps their independent work (`columns.rs`). Both offer the same children in the same order, so the
//! beams are the same bits.

use crate::capacity::MAX_VOCAB;
use crate::decoder::Decoder;
use crate::error::{Error, Field};
use crate::prediction::{Beam, Prediction, Score};
use heapless::Vec;

/// The slot of a hypothesis without a state (a finished one): no slot index, K <= 255.
pub(crate) const NO_SLOT: u8 = u8::MAX;

#[derive(Clone, Copy, Debug)]
pub(crate) struct Hyp<const N: usize, S> {
    pub(crate) actions: [u8; N],
    pub(crate) score: S,
    /// The slot of the state before this hypothesis's next step (its parent's state after its own step); `NO_SLOT`
    /// once finished.
    pub(crate) slot: u8,
    pub(crate) finished: bool,
}

#[derive(Clone, Copy, Debug)]
struct Candidate<S> {
    parent: u8,
    action: u8,
    score: S,
    step: S,
}

impl<S: Score> Candidate<S> {
    /// The module's tie-break order.
    #[inline(always)]
    fn ranks_before(&self, other: &Candidate<S>) -> bool {
        if self.score != other.score {
            return self.score > other.score;
        }
        if self.parent != other.parent {
            return self.parent < other.parent;
        }
        if self.step != other.step {
            return self.step > other.step;
        }
        self.action < other.action
    }
}

/// The best candidates of a step, at most `K`, best first: their scores in one array, which an insertion's walk
/// compares in order, and the rest of each in another, moved along with them.
pub(crate) struct Cands<S, const K: usize> {
    score: [S; K],
    rest: [Rest<S>; K],
    len: usize,
}

/// A candidate without its score: its step's log-probability and `parent | action << 8` in one word (no padding,
/// so that an insertion's walk moves it as two words).
#[derive(Clone, Copy, Debug)]
struct Rest<S> {
    step: S,
    tag: u32,
}

impl<S: Score> Candidate<S> {
    /// The candidate of `score` and `rest`.
    #[inline(always)]
    fn of(score: S, rest: Rest<S>) -> Self {
        Candidate { parent: rest.tag as u8, action: (rest.tag >> 8) as u8, score, step: rest.step }
    }

    /// [`Candidate::ranks_before`] the candidate of `score` and `rest`, the scores compared first: one comparison
    /// when `self` scores higher (an insertion's usual step), the rest of the order only on equal scores.
    #[inline(always)]
    fn ranks_before_parts(&self, score: S, rest: &Rest<S>) -> bool {
        if self.score > score {
            return true;
        }
        self.score == score && self.ranks_before(&Candidate::of(score, *rest))
    }
}

impl<S: Score, const K: usize> Cands<S, K> {
    /// An empty list.
    pub(crate) fn new() -> Self {
        Cands { score: [S::ZERO; K], rest: [Rest { step: S::ZERO, tag: 0 }; K], len: 0 }
    }

    /// Empties the list.
    #[inline(always)]
    pub(crate) fn clear(&mut self) {
        self.len = 0;
    }

    /// The last kept candidate's score when `width` are kept, else [`Score::MIN`]: a candidate below it cannot enter.
    #[inline(always)]
    pub(crate) fn bar(&self, width: usize) -> S {
        match self.score.get(self.len.wrapping_sub(1)) {
            Some(&s) if self.len >= width => s,
            _ => S::MIN,
        }
    }

    /// The candidates best first.
    fn iter(&self) -> impl Iterator<Item = Candidate<S>> + '_ {
        self.score.iter().zip(self.rest.iter()).take(self.len).map(|(&s, &r)| Candidate::of(s, r))
    }

    /// Keeps `c` if it is among the best `width` (at most K): a full list's last entry is dropped for it. Its rank is
    /// found from the end, moving each entry it passes one place back (one comparison of scores per rank, the rest
    /// of the order only on a tie). Out of line (one copy of its code): the expansion loop calls it only for
    /// candidates at or above the bar. Returns the new bar.
    #[inline(never)]
    fn offer(&mut self, c: Candidate<S>, width: usize) -> S {
        self.insert(c, width);
        self.bar(width)
    }

    /// [`Cands::offer`]'s insertion.
    #[inline(always)]
    fn insert(&mut self, c: Candidate<S>, width: usize) {
        let width = width.min(K);
        let mut hole = self.len;
        if hole >= width {
            // Full: `c` takes the last one's place if it ranks before it.
            hole = width.wrapping_sub(1);
            match (self.score.get(hole), self.rest.get(hole)) {
                (Some(&s), Some(r)) if c.ranks_before_parts(s, r) => {}
                _ => return,
            }
        } else {
            self.len += 1;
        }
        while let Some(prev) = hole.checked_sub(1) {
            let (Some(&s), Some(&r)) = (self.score.get(prev), self.rest.get(prev)) else { break };
            if !c.ranks_before_parts(s, &r) {
                break;
            }
            if let (Some(ds), Some(dr)) = (self.score.get_mut(hole), self.rest.get_mut(hole)) {
                (*ds, *dr) = (s, r);
            }
            hole = prev;
        }
        if let (Some(ds), Some(dr)) = (self.score.get_mut(hole), self.rest.get_mut(hole)) {
            *ds = c.score;
            *dr = Rest { step: c.step, tag: u32::from(c.parent) | u32::from(c.action) << 8 };
        }
    }
}

/// `(&slots[from], &mut slots[to])` for distinct indices in range, else `None`.
fn split_pair<S>(slots: &mut [S], from: usize, to: usize) -> Option<(&S, &mut S)> {
    if from == to {
        return None;
    }
    let (lo, hi) = slots.split_at_mut_checked(from.max(to))?;
    let (a, b) = (lo.get_mut(from.min(to))?, hi.first_mut()?);
    Some(if from < to { (a, b) } else { (b, a) })
}

/// Checks a (horizon, width) request against the capacities `N`, `K`.
pub(crate) fn check_request<const K: usize, const N: usize>(horizon: usize, width: usize) -> Result<(), Error> {
    if horizon == 0 || horizon > N {
        return Err(Error::OutOfRange { field: Field::Horizon, value: horizon, max: N });
    }
    if width == 0 || width > K || width > usize::from(u8::MAX) {
        return Err(Error::OutOfRange { field: Field::Beams, value: width, max: K.min(255) });
    }
    Ok(())
}

/// Beam search of width `width` over `horizon` steps from the decoder state `context`, with `K` state slots.
///
/// `slots` is the workspace (its content on entry is irrelevant). Returns the beams, most probable first.
pub fn beam_search<D: Decoder, const K: usize, const N: usize>(
    model: &D,
    context: &D::State,
    first: usize,
    horizon: usize,
    width: usize,
    slots: &mut [D::State; K],
) -> Result<Prediction<K, N, D::Score>, Error> {
    if let Some(s) = slots.first_mut() {
        *s = *context;
    }
    search_from_slot0(model, first, horizon, width, slots)
}

/// [`beam_search`] with the context already in `slots[0]`, one hypothesis at a time ([`OneByOne`]).
#[inline(always)]
pub(crate) fn search_from_slot0<D: Decoder, const K: usize, const N: usize>(
    model: &D,
    first: usize,
    horizon: usize,
    width: usize,
    slots: &mut [D::State; K],
) -> Result<Prediction<K, N, D::Score>, Error> {
    search::<D, OneByOne, K, N>(model, first, horizon, width, slots)
}

/// A search step's live hypotheses and what their decoder steps write, as the search hands them to a [`Schedule`].
pub(crate) struct Step<'s, const K: usize, const N: usize, S> {
    /// The step's hypotheses.
    pub(crate) hyps: &'s Vec<Hyp<N, S>, K>,
    /// The live ones, grouped by the slot of their state ([`Groups::order`]).
    pub(crate) order: &'s [u8],
    /// The slots live hypotheses hold ([`Groups::held`]): a child that does not step in its parent's slot takes a
    /// free one from here ([`take_free`]).
    pub(crate) held: &'s mut [bool; K],
    /// The slot each hypothesis's step wrote its state into, by hypothesis index ([`NO_SLOT`] when it did not step).
    pub(crate) dst: &'s mut [u8; K],
    /// The step's candidates, which the children of every stepped hypothesis are offered to ([`expand`]).
    pub(crate) cands: &'s mut Cands<S, K>,
    /// The step's index.
    pub(crate) t: usize,
    /// The decoder's first input.
    pub(crate) first: usize,
    /// The beam width.
    pub(crate) width: usize,
    /// The vocabulary V: the number of log-probabilities a step writes.
    pub(crate) vocab: usize,
}

/// How a search step runs the decoder `D` over its live hypotheses: the one part of the search a decoder may do its
/// own way. Every schedule steps at least each live hypothesis that can place a child, from its parent's state, writes where
/// its state went into [`Step::dst`] and offers its children to [`Step::cands`] in the order of [`Step::order`];
/// so the candidates, and the beams, are the same whatever the schedule.
pub(crate) trait Schedule<D: Decoder, const K: usize> {
    /// The schedule's workspace, made once per search.
    type Work;
    /// The workspace's initial value (its contents do not matter).
    const WORK: Self::Work;
    /// Runs one search step's decoder work and offers the children.
    fn step<const N: usize>(
        model: &D,
        step: Step<'_, K, N, D::Score>,
        slots: &mut [D::State; K],
        work: &mut Self::Work,
    ) -> Result<(), Error>;
}

/// The schedule of any [`Decoder`]: one hypothesis at a time, each step followed by its children's candidates, so
/// that a hypothesis below the bar its predecessors raised is skipped without a decoder step.
pub(crate) enum OneByOne {}

/// [`OneByOne`]'s workspace: the decoder's preparation for one state, and one step's log-probabilities.
pub(crate) struct OneByOneWork<D: Decoder> {
    shared: D::Shared,
    lp: [D::Score; MAX_VOCAB],
}

impl<D: Decoder, const K: usize> Schedule<D, K> for OneByOne {
    type Work = OneByOneWork<D>;
    const WORK: OneByOneWork<D> = OneByOneWork { shared: D::SHARED, lp: [<D::Score as Score>::ZERO; MAX_VOCAB] };

    /// The groups' states share the decoder's preparation ([`Decoder::share`]); a group's last member's step
    /// overwrites the slot, the others step from it into free slots (held by no live hypothesis).
    #[inline(always)]
    fn step<const N: usize>(
        model: &D,
        step: Step<'_, K, N, D::Score>,
        slots: &mut [D::State; K],
        work: &mut OneByOneWork<D>,
    ) -> Result<(), Error> {
        let Step { hyps, order, held, dst, cands, t, first, width, vocab: v } = step;
        let OneByOneWork { shared, lp } = work;
        let mut prev = NO_SLOT;
        for (i, &q) in order.iter().enumerate() {
            let Some(hyp) = hyps.get(usize::from(q)) else { continue };
            // A hypothesis below a full list's last score cannot place a child (a step's log-probability is at most
            // zero, so a child scores at most its parent): skipped without a decoder step, the same result.
            if hyp.score < cands.bar(width) {
                continue;
            }
            let src = usize::from(hyp.slot);
            if hyp.slot != prev {
                let Some(state) = slots.get(src) else { continue };
                model.share(state, shared);
                prev = hyp.slot;
            }
            let last = last_of_group(hyps, order, i, hyp.slot);
            let slot = if last {
                src
            } else {
                let Some(free) = take_free(held) else { continue };
                free
            };
            if let Some(d) = dst.get_mut(usize::from(q)) {
                *d = slot as u8; // slot < K <= 255
            }
            let input = input_of(hyp, t, first);
            // The last member steps in place; the others from the parent's slot into a free one (no copy).
            if last {
                let Some(state) = slots.get_mut(slot) else { continue };
                model.decode(shared, input, None, state, lp)?;
            } else {
                let Some((parent, state)) = split_pair(slots, src, slot) else { continue };
                model.decode(shared, input, Some(parent), state, lp)?;
            }
            expand(cands, q, hyp.score, lp.get(..v).unwrap_or(&[]), width);
        }
        Ok(())
    }
}

/// The beam search, written once: each step offers the finished hypotheses' continuations, groups the live ones by
/// the slot of their state, lets the schedule step them and offer their children, and keeps the best `width`.
/// Out of line: its frame (hypotheses, candidates, the schedule's workspace) then never stacks on top of the
/// encoder's, which a prediction runs first. The decoder is an argument of its own, not a field of the schedule:
/// through a reference argument the compiler knows the model does not change during the search, and keeps what
/// the steps read from it (dimensions, slices) out of the loop.
#[inline(never)]
pub(crate) fn search<D: Decoder, Sc: Schedule<D, K>, const K: usize, const N: usize>(
    model: &D,
    first: usize,
    horizon: usize,
    width: usize,
    slots: &mut [D::State; K],
) -> Result<Prediction<K, N, D::Score>, Error> {
    let (v, end) = (model.vocab(), model.end_action());
    check_search::<K, N>(v, first, horizon, width)?;
    let mut hyps = root::<K, N, D::Score>();
    let mut work = Sc::WORK;
    // One list for every step, emptied at each: zeroing its arrays once per search, not once per step.
    let mut cands: Cands<D::Score, K> = Cands::new();
    for t in 0..horizon {
        cands.clear();
        // Finished hypotheses have one continuation, END, and no state.
        offer_finished(&mut cands, &hyps, end, width);
        // The live ones grouped by the slot that holds their state before this step (the children of one parent
        // share it).
        let mut groups = Groups::<K>::EMPTY;
        group_by_slot(&hyps, &mut groups);
        let Groups { order, live, held } = &mut groups;
        let order = order.get(..usize::from(*live)).unwrap_or(&[]);
        let mut dst = [NO_SLOT; K];
        let step = Step { hyps: &hyps, order, held, dst: &mut dst, cands: &mut cands, t, first, width, vocab: v };
        Sc::step(model, step, slots, &mut work)?;
        hyps = next_hypotheses(&hyps, &cands, &dst, t, end);
    }
    Ok(beams_of(&hyps, horizon))
}

/// Checks a search's request: the horizon and width against the capacities, the first input against the
/// decoder's vocabulary `v` (an action, or START = `v`).
#[inline(always)]
fn check_search<const K: usize, const N: usize>(
    v: usize,
    first: usize,
    horizon: usize,
    width: usize,
) -> Result<(), Error> {
    check_request::<K, N>(horizon, width)?;
    if first > v {
        return Err(Error::ActionOutOfRange { action: first, vocab: v + 1 });
    }
    Ok(())
}

/// The search's first hypothesis: the empty prefix, its state in slot 0.
#[inline(always)]
fn root<const K: usize, const N: usize, S: Score>() -> Vec<Hyp<N, S>, K> {
    let mut hyps = Vec::new();
    let _ = hyps.push(Hyp { actions: [0; N], score: S::ZERO, slot: 0, finished: false });
    hyps
}

/// Offers the finished hypotheses' single continuations (END, score unchanged) to a step's candidates.
#[inline(always)]
fn offer_finished<const K: usize, const N: usize, S: Score>(
    cands: &mut Cands<S, K>,
    hyps: &[Hyp<N, S>],
    end: Option<u8>,
    width: usize,
) {
    for (p, hyp) in hyps.iter().enumerate() {
        if hyp.finished {
            let c = Candidate { parent: p as u8, action: end.unwrap_or(0), score: hyp.score, step: S::ZERO };
            let _ = cands.offer(c, width);
        }
    }
}

/// The live hypotheses of a step grouped by the slot of their state.
struct Groups<const K: usize> {
    /// Hypothesis indices, each group's members together, groups in the order of their first member, members in
    /// rank order.
    order: [u8; K],
    /// Number of live hypotheses (the used part of `order`).
    live: u8,
    /// The slots live hypotheses hold (the others are free for children).
    held: [bool; K],
}

impl<const K: usize> Groups<K> {
    /// No hypotheses.
    const EMPTY: Self = Groups { order: [0; K], live: 0, held: [false; K] };
}

/// [`Groups`] into `out` (empty) by counting: each slot's group in the order of first appearance (rank order), the
/// groups' sizes, their first positions, then every live hypothesis at its group's next position (a stable sort by
/// group). Finished hypotheses hold no slot (`NO_SLOT`). Written through `out` (the search's own value), which on the Cortex-M4F takes fewer instructions than a
/// returned one.
#[inline(always)]
fn group_by_slot<const K: usize, const N: usize, S>(hyps: &[Hyp<N, S>], out: &mut Groups<K>) {
    let held = &mut out.held;
    let mut group = [NO_SLOT; K];
    let mut size = [0u8; K];
    let mut groups = 0u8;
    for hyp in hyps.iter() {
        let (Some(h), Some(g)) = (held.get_mut(usize::from(hyp.slot)), group.get_mut(usize::from(hyp.slot))) else {
            continue; // finished: no slot
        };
        *h = true;
        if *g == NO_SLOT {
            *g = groups;
            groups += 1;
        }
        if let Some(n) = size.get_mut(usize::from(*g)) {
            *n += 1;
        }
    }
    let mut next_at = [0u8; K];
    let mut live = 0u8;
    for (at, &n) in next_at.iter_mut().zip(size.iter()).take(usize::from(groups)) {
        *at = live;
        live += n;
    }
    for (p, hyp) in hyps.iter().enumerate() {
        let Some(&g) = group.get(usize::from(hyp.slot)) else { continue };
        if let Some(at) = next_at.get_mut(usize::from(g)) {
            if let Some(o) = out.order.get_mut(usize::from(*at)) {
                *o = p as u8; // p < K <= 255
            }
            *at += 1;
        }
    }
    out.live = live;
}

/// Whether `order[i]`, whose state is in `slot`, is the last of its group (its step then runs in the slot).
#[inline(always)]
pub(crate) fn last_of_group<const N: usize, S>(hyps: &[Hyp<N, S>], order: &[u8], i: usize, slot: u8) -> bool {
    order.get(i + 1).and_then(|&n| hyps.get(usize::from(n))).is_none_or(|n| n.slot != slot)
}

/// The first free slot, now held.
#[inline(always)]
pub(crate) fn take_free(held: &mut [bool]) -> Option<usize> {
    let free = held.iter().position(|&h| !h)?;
    if let Some(h) = held.get_mut(free) {
        *h = true;
    }
    Some(free)
}

/// The decoder input of a hypothesis's step `t`: `first` at the first step, else its last action.
#[inline(always)]
pub(crate) fn input_of<const N: usize, S>(hyp: &Hyp<N, S>, t: usize, first: usize) -> usize {
    if t == 0 { first } else { usize::from(hyp.actions.get(t - 1).copied().unwrap_or(0)) }
}

/// Offers the children of hypothesis `q` (score `base`, next-step log-probabilities `lp`): a full list's last
/// score rejects a candidate below it with one comparison (most are).
#[inline(always)]
pub(crate) fn expand<const K: usize, S: Score>(cands: &mut Cands<S, K>, q: u8, base: S, lp: &[S], width: usize) {
    let mut bar = cands.bar(width);
    for (a, &step) in lp.iter().enumerate() {
        let score = base.extend(step);
        if score < bar {
            continue;
        }
        bar = cands.offer(Candidate { parent: q, action: a as u8, score, step }, width);
    }
}

/// The hypotheses after step `t`: the kept candidates in rank order, each with its parent's actions and its own,
/// in the slot its parent stepped into (`dst`), or none once finished.
#[inline(always)]
fn next_hypotheses<const K: usize, const N: usize, S: Score>(
    hyps: &[Hyp<N, S>],
    cands: &Cands<S, K>,
    dst: &[u8; K],
    t: usize,
    end: Option<u8>,
) -> Vec<Hyp<N, S>, K> {
    let mut next = Vec::new();
    for c in cands.iter() {
        let Some(parent) = hyps.get(usize::from(c.parent)) else { continue };
        let mut actions = parent.actions;
        if let Some(a) = actions.get_mut(t) {
            *a = c.action;
        }
        let finished = parent.finished || Some(c.action) == end;
        let slot = if finished { NO_SLOT } else { dst.get(usize::from(c.parent)).copied().unwrap_or(NO_SLOT) };
        let _ = next.push(Hyp { actions, score: c.score, slot, finished });
    }
    next
}

/// The prediction of the final hypotheses (their first `horizon` actions, most probable first). Out of line: the
/// result is built in the caller's return slot, not in a copy on the search's frame.
#[inline(never)]
fn beams_of<const K: usize, const N: usize, S: Score>(hyps: &[Hyp<N, S>], horizon: usize) -> Prediction<K, N, S> {
    let mut out = Prediction::new();
    for hyp in hyps.iter() {
        let prob = hyp.score.prob();
        let actions = Vec::from_slice(hyp.actions.get(..horizon).unwrap_or(&[])).unwrap_or_default();
        let _ = out.beams.push(Beam { actions, log_prob: hyp.score, prob });
        out.mass = out.mass.add_prob(prob);
    }
    out
}
