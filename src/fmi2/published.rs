//! Values an instance publishes for fmi2GetReal (and fmi3GetFloat64) to read without taking
//! the busy bit.
//!
//! Why: the busy bit ([`super::registry`]) is one compare-and-swap per call, and on x86 a
//! locked instruction waits for the store buffer to drain. In a master's loop of one-value
//! fmi2GetReal calls it is two thirds of the call (measured here: 12.9 ns a call with it,
//! 4.5 ns with a plain store in its place; docs/performance.md, "Issue 15, sixth session"),
//! against the target of 10 ns a value. A read changes nothing, so it need not exclude other
//! calls: it needs only to see values that no call was changing while it read them.
//!
//! How: a sequence lock (Boehm, "Can seqlocks get along with programming language memory
//! models?", MSPC 2012). Each registry entry has one [`Published`] block, in a static table
//! beside the registry's that is never freed, so a reader holding a stale or foreign pointer
//! reads only atomics of ours. The instance that holds the entry (and its busy bit) writes
//! into it the values of up to [`SLOTS`] variables the importer read last ([`Publisher`]),
//! at the end of a step after which something was read, and at a guarded read, when a read
//! would give exactly those values (Co-Simulation, StepComplete, outputs up to date, no call
//! logging). Every other call that may change a read withdraws them before it runs (calls that
//! only read, such as fmi2GetInteger and the status getters, leave them unless they fail:
//! `super::calls::Call::reads_only`), freeing an instance empties its
//! block, and a new instance starts with it empty. The block's stamp carries, besides the
//! change count, the pointer generation and model tag of the instance that published, so a
//! reader checks the pointer it was given against the stamp alone: it takes the stamp, reads
//! the values, and checks that the stamp did not change; anything else falls back to the
//! guarded call. Every shared access is atomic, so there is no data race and no `unsafe`
//! here; on x86 each one is a plain load or store.
//!
//! A read that overlaps another call on the instance (which FMI forbids) is answered only if
//! it read the values that call's withdrawal had not yet removed: the values as they were
//! before the call, as if the read had come first.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering, fence};

/// Variables a block holds at most: four, so that the block is one cache line (a master
/// that does other work between its calls finds the line cold: each line costs a miss in the
/// step that publishes and in the read). Reads of more values per call are cheap per value
/// through the guarded call (1.7 ns a value for ten).
pub const SLOTS: usize = 4;

// The stamp: bit 0 set while the owner writes; bits 1-4 the number of values held (0: none,
// the block holds nothing to read); bits 5-14 the publishing instance's identity (the
// pointer's generation bits, then the model tag); bits 16 and up count the changes, so that
// a reader sees any change between its two loads of the stamp.
const WRITING: u64 = 1;
const COUNT_SHIFT: u32 = 1;
const COUNT_MASK: u64 = 0xF;
const IDENTITY_SHIFT: u32 = 5;
const IDENTITY_MASK: u64 = 0x3FF;
/// Bits of the pointer's generation in an identity (the registry's `POINTER_GENERATION`).
pub const GENERATION_BITS: u32 = 6;
const CHANGE: u64 = 1 << 16;
const _: () = assert!(SLOTS as u64 <= COUNT_MASK);
const _: () = assert!(IDENTITY_MASK << IDENTITY_SHIFT < CHANGE);

/// Who published: the generation a pointer to the instance carries and the model's tag.
pub const fn identity(pointer_generation: usize, tag: u8) -> u64 {
    (pointer_generation as u64 | (tag as u64) << GENERATION_BITS) & IDENTITY_MASK
}

/// One entry's published values.
#[repr(C, align(64))]
pub struct Published {
    stamp: AtomicU64,
    /// A reader read the block since the owner last looked (the owner's `outputs_read`).
    read: AtomicBool,
    vrs: [AtomicU32; SLOTS],
    /// f64 bits.
    values: [AtomicU64; SLOTS],
}

const _: () = assert!(std::mem::size_of::<Published>() == 64);

impl Published {
    pub const fn new() -> Self {
        Published {
            stamp: AtomicU64::new(0),
            read: AtomicBool::new(false),
            vrs: [const { AtomicU32::new(0) }; SLOTS],
            values: [const { AtomicU64::new(0) }; SLOTS],
        }
    }

    /// The values of `vrs` into `out` (of the same length; `arrays` gives them, and is called
    /// only once the stamp shows a publication of that instance), if the block holds them for
    /// the instance that a pointer with `pointer_generation` names, of a model `accept`s (by
    /// its tag), and nothing changed while they were read; false, with `out` perhaps partly
    /// written, otherwise.
    #[inline(always)]
    pub fn read_for<'a>(
        &self,
        pointer_generation: usize,
        accept: impl FnOnce(u8) -> bool,
        arrays: impl FnOnce() -> (&'a [u32], &'a mut [f64]),
    ) -> bool {
        let stamp = self.stamp.load(Ordering::Acquire);
        let count = (stamp >> COUNT_SHIFT & COUNT_MASK) as usize;
        let who = stamp >> IDENTITY_SHIFT & IDENTITY_MASK;
        if stamp & WRITING != 0
            || count == 0
            || who & ((1 << GENERATION_BITS) - 1) != pointer_generation as u64
            || !accept((who >> GENERATION_BITS) as u8)
        {
            return false;
        }
        // The caller's arrays are read only now, for an instance that published.
        let (vrs, out) = arrays();
        for (k, (&vr, slot)) in vrs.iter().zip(out.iter_mut()).enumerate() {
            // A master that reads the same variables every time finds each in its own place.
            let at = if self.holds_at(k, count, vr) {
                k
            } else {
                match (0..count).find(|&i| self.holds_at(i, count, vr)) {
                    Some(i) => i,
                    None => return false,
                }
            };
            let Some(value) = self.values.get(at) else {
                return false;
            };
            *slot = f64::from_bits(value.load(Ordering::Relaxed));
        }
        fence(Ordering::Acquire);
        self.stamp.load(Ordering::Relaxed) == stamp
    }

    /// [`Self::read_for`] of one variable (a master's most common read), its value.
    #[inline(always)]
    pub fn read_one_for(
        &self,
        pointer_generation: usize,
        accept: impl FnOnce(u8) -> bool,
        vr: impl FnOnce() -> u32,
    ) -> Option<f64> {
        let stamp = self.stamp.load(Ordering::Acquire);
        let count = (stamp >> COUNT_SHIFT & COUNT_MASK) as usize;
        let who = stamp >> IDENTITY_SHIFT & IDENTITY_MASK;
        if stamp & WRITING != 0
            || who & ((1 << GENERATION_BITS) - 1) != pointer_generation as u64
            || !accept((who >> GENERATION_BITS) as u8)
        {
            return None;
        }
        // The caller's array is read only now, for an instance that published.
        let vr = vr();
        let at = (0..count).find(|&i| self.holds_at(i, count, vr))?;
        let value = f64::from_bits(self.values.get(at)?.load(Ordering::Relaxed));
        fence(Ordering::Acquire);
        (self.stamp.load(Ordering::Relaxed) == stamp).then_some(value)
    }

    /// Whether slot `i` of the `count` held is `vr`'s.
    #[inline(always)]
    fn holds_at(&self, i: usize, count: usize, vr: u32) -> bool {
        i < count
            && self
                .vrs
                .get(i)
                .is_some_and(|v| v.load(Ordering::Relaxed) == vr)
    }

    /// After a read that counted: the owner's next step computes its outputs in the step (as
    /// after a guarded read) and publishes them again.
    #[inline(always)]
    pub fn mark_read(&self) {
        if !self.read.load(Ordering::Relaxed) {
            self.read.store(true, Ordering::Relaxed);
        }
    }

    /// Empty, unread: for a new instance, and when one is freed (the registry calls it while
    /// it holds the entry claimed or busy).
    pub fn reset(&self) {
        self.withdraw();
        self.read.store(false, Ordering::Relaxed);
    }

    /// Holds nothing from now on; readers in progress see the change.
    #[inline(always)]
    fn withdraw(&self) {
        let stamp = self.stamp.load(Ordering::Relaxed);
        self.stamp.store(next(stamp), Ordering::Release);
    }
}

impl Default for Published {
    fn default() -> Self {
        Self::new()
    }
}

/// The stamp after `stamp`, holding nothing.
#[inline(always)]
fn next(stamp: u64) -> u64 {
    (stamp & !(CHANGE - 1)).wrapping_add(CHANGE)
}

/// The owner's side of its entry's block: which variables to publish, and whether the block
/// holds anything now. Only the thread that holds the entry's busy bit uses it.
pub struct Publisher {
    block: Option<&'static Published>,
    /// The instance's [`identity`], shifted into place in the stamp.
    identity: u64,
    wanted: [u32; SLOTS],
    count: usize,
    /// The block holds values (so the next call must withdraw them).
    holds: bool,
}

impl Publisher {
    /// Not attached to any block: publishes nothing (an instance outside the registry).
    pub const fn detached() -> Self {
        Publisher {
            block: None,
            identity: 0,
            wanted: [0; SLOTS],
            count: 0,
            holds: false,
        }
    }

    /// Attached to its entry's block, which the registry has just reset, for the instance of
    /// this [`identity`].
    pub fn attach(&mut self, block: &'static Published, identity: u64) {
        *self = Publisher {
            block: Some(block),
            identity: (identity & IDENTITY_MASK) << IDENTITY_SHIFT,
            ..Publisher::detached()
        };
    }

    /// Before any call changes or may change what a read gives (every call, since a guarded
    /// read publishes again at its end): readers fall back to the guarded call.
    #[inline(always)]
    pub fn withdraw(&mut self) {
        if self.holds {
            self.holds = false;
            if let Some(block) = self.block {
                block.withdraw();
            }
        }
    }

    /// Whether a reader read the block since the last call to this; clears the mark.
    #[inline(always)]
    pub fn take_read(&self) -> bool {
        match self.block {
            Some(block) if block.read.load(Ordering::Relaxed) => {
                block.read.store(false, Ordering::Relaxed);
                true
            }
            _ => false,
        }
    }

    /// Whether there is anything to publish.
    #[inline(always)]
    pub fn wants_any(&self) -> bool {
        self.count != 0
    }

    /// Adds `vrs` (variables just read through the guarded call, each one the model's table
    /// answers) to the variables to publish. When they do not fit with those already there,
    /// they replace them; when they do not fit at all, nothing is published.
    #[inline]
    pub fn want(&mut self, vrs: &[u32]) {
        // The common case: the same variables as last time.
        if self.wanted.get(..vrs.len()).is_some_and(|w| w == vrs) && vrs.len() <= self.count {
            return;
        }
        self.want_more(vrs);
    }

    #[inline(never)]
    fn want_more(&mut self, vrs: &[u32]) {
        if self.block.is_none() {
            return;
        }
        let wanted = |p: &Self, vr: u32| p.wanted.iter().take(p.count).any(|&w| w == vr);
        let new = vrs.iter().filter(|&&vr| !wanted(self, vr)).count();
        if self.count + new > SLOTS {
            self.count = 0;
            if vrs.len() > SLOTS {
                return;
            }
        }
        for &vr in vrs {
            if !wanted(self, vr)
                && let Some(slot) = self.wanted.get_mut(self.count)
            {
                *slot = vr;
                self.count += 1;
            }
        }
    }

    /// Writes the wanted variables' values into the block; `value_of` gives each one (as a
    /// read now would). A variable it does not answer leaves the block empty.
    #[inline]
    pub fn publish(&mut self, value_of: impl Fn(u32) -> Option<f64>) {
        let Some(block) = self.block else {
            return;
        };
        let base = next(block.stamp.load(Ordering::Relaxed)) | self.identity;
        block.stamp.store(base | WRITING, Ordering::Relaxed);
        fence(Ordering::Release);
        let mut count = 0;
        for ((&vr, v), value) in self
            .wanted
            .iter()
            .zip(&block.vrs)
            .zip(&block.values)
            .take(self.count)
        {
            let Some(x) = value_of(vr) else {
                count = 0;
                break;
            };
            v.store(vr, Ordering::Relaxed);
            value.store(x.to_bits(), Ordering::Relaxed);
            count += 1;
        }
        block.stamp.store(
            base.wrapping_add(CHANGE) | (count as u64) << COUNT_SHIFT,
            Ordering::Release,
        );
        self.holds = count != 0;
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    /// A block and its publisher, for the instance of pointer generation 5 and tag 1.
    fn attached() -> (&'static Published, Publisher) {
        let block = Box::leak(Box::new(Published::new()));
        let mut p = Publisher::detached();
        p.attach(block, identity(5, 1));
        (block, p)
    }

    fn read(block: &Published, vrs: &[u32], out: &mut [f64]) -> bool {
        block.read_for(5, |tag| tag == 1, || (vrs, out))
    }

    fn values(table: &[(u32, f64)]) -> impl Fn(u32) -> Option<f64> + '_ {
        |vr| table.iter().find(|(v, _)| *v == vr).map(|&(_, x)| x)
    }

    #[test]
    fn a_block_gives_what_was_published_and_nothing_else() {
        let (block, mut p) = attached();
        let mut out = [0.0; 2];
        assert!(
            !read(block, &[3], &mut out[..1]),
            "an empty block gives nothing"
        );
        p.want(&[3, 7]);
        p.publish(values(&[(3, 1.5), (7, -2.0)]));
        assert!(read(block, &[7, 3], &mut out));
        assert_eq!(out, [-2.0, 1.5]);
        assert!(!read(block, &[3, 4], &mut out), "4 was not published");
        p.withdraw();
        assert!(!read(block, &[3], &mut out[..1]), "withdrawn");
        p.publish(values(&[(3, 1.0)]));
        assert!(
            !read(block, &[3], &mut out[..1]),
            "7 unanswered: nothing published"
        );
        p.publish(values(&[(3, 1.0), (7, 2.0)]));
        assert!(read(block, &[3], &mut out[..1]));
        block.reset();
        assert!(
            !read(block, &[3], &mut out[..1]),
            "reset (the instance was freed)"
        );
    }

    #[test]
    fn only_a_pointer_to_the_publishing_instance_reads() {
        let (block, mut p) = attached();
        p.want(&[3]);
        p.publish(values(&[(3, 1.5)]));
        let mut out = [0.0];
        assert!(read(block, &[3], &mut out));
        for generation in [0, 4, 6, 5 + 64] {
            assert!(
                !block.read_for(generation, |tag| tag == 1, || (&[3], &mut out)),
                "{generation}"
            );
        }
        assert!(
            !block.read_for(5, |tag| tag == 2, || (&[3], &mut out)),
            "another model"
        );
        // A new instance of the entry: the next generation.
        block.reset();
        p.attach(block, identity(6, 1));
        p.want(&[3]);
        p.publish(values(&[(3, 2.5)]));
        assert!(!read(block, &[3], &mut out), "the old pointer");
        assert!(block.read_for(6, |tag| tag == 1, || (&[3], &mut out)) && out == [2.5]);
    }

    #[test]
    fn wanted_variables_accumulate_up_to_the_slots() {
        let (block, mut p) = attached();
        let table: Vec<(u32, f64)> = (0..20).map(|vr| (vr, f64::from(vr) * 0.5)).collect();
        p.want(&[1, 2]);
        p.want(&[2, 3]);
        p.want(&[1]);
        assert_eq!(&p.wanted[..p.count], &[1, 2, 3]);
        p.want(&[10, 11]);
        assert_eq!(
            &p.wanted[..p.count],
            &[10, 11],
            "two more do not fit with three: they replace them"
        );
        p.want(&[12, 13]);
        p.publish(values(&table));
        let mut out = [0.0; 4];
        assert!(read(block, &[13, 12, 11, 10], &mut out));
        assert_eq!(out, [6.5, 6.0, 5.5, 5.0]);
        let nine: Vec<u32> = (0..9).collect();
        p.want(&nine);
        assert!(!p.wants_any(), "nine never fit");
    }

    #[test]
    fn a_reader_marks_the_block_read_once() {
        let (block, p) = attached();
        assert!(!p.take_read());
        block.mark_read();
        block.mark_read();
        assert!(p.take_read());
        assert!(!p.take_read(), "taking clears it");
    }

    #[test]
    fn a_block_being_written_gives_nothing() {
        let (block, mut p) = attached();
        p.want(&[5]);
        p.publish(values(&[(5, 1.0)]));
        let stamp = block.stamp.load(Ordering::Relaxed);
        block.stamp.store(stamp | WRITING, Ordering::Relaxed);
        let mut out = [0.0];
        assert!(!read(block, &[5], &mut out));
    }

    #[test]
    fn readers_in_other_threads_see_only_whole_publications() {
        // The owner publishes (k, -k) for k = 0, 1, ...; readers must never see a mix.
        let (block, mut p) = attached();
        p.want(&[1, 2]);
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let readers: Vec<_> = (0..2)
            .map(|_| {
                let stop = std::sync::Arc::clone(&stop);
                std::thread::spawn(move || {
                    let mut out = [0.0; 2];
                    while !stop.load(Ordering::Relaxed) {
                        if read(block, &[1, 2], &mut out) {
                            assert_eq!(out[0], -out[1], "a torn publication");
                        }
                    }
                })
            })
            .collect();
        for k in 0..200_000 {
            let x = f64::from(k);
            p.withdraw();
            p.publish(|vr| Some(if vr == 1 { x } else { -x }));
        }
        stop.store(true, Ordering::Relaxed);
        for r in readers {
            assert!(r.join().is_ok(), "a reader saw a torn publication");
        }
    }
}
