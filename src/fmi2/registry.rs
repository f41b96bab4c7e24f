//! Which component pointers are live instances, and who is calling each one, without a lock.
//!
//! An importer may hand back any pointer: a freed instance, another FMU's, garbage. A component
//! pointer is the address of an entry in one static table (`TABLE`, [`CAPACITY`] entries of one
//! cache line each) plus the entry's generation modulo 64 in the address's low bits. So a
//! pointer is recognised by arithmetic alone: one outside the table, or whose low bits are not
//! the generation the entry has now (a freed instance, a pointer into an instance, a shifted
//! one) is refused without reading anything it points to. The table is never freed, so even a
//! stale pointer reads only an atomic word of ours. Entries are taken round-robin, so a freed
//! entry is reused only after every other one, and then with the next generation: a stale
//! pointer names a new instance only after 64 x 4096 instantiations.
//!
//! FMI 2.0 forbids calling one instance from two threads at once, but an importer that does
//! must get fmi2Error, not a corrupted heap: the entry's state word holds a busy bit that a call
//! takes (one compare-and-swap, which also checks that the entry is live and of this
//! generation) before it touches the instance, and gives back when it returns (one store). A
//! second, concurrent caller finds the bit taken and is refused; freeing takes the bit too, so
//! an instance is never freed under a running call.
//!
//! One binary serves several models (the quarter car, the vehicle body), so every entry also
//! records its model's [`Tagged::TAG`] in the state word: the compare-and-swap that takes the
//! busy bit ([`acquire`]) also yields the model, and a [`Held`] entry becomes a typed [`Lease`]
//! only for the model it was registered as, so a pointer of another model is never
//! reinterpreted. The exported functions dispatch on that tag, so a call reads the state word
//! once.
//!
//! Only the rare paths take a lock (`SLOW`): freeing, and the log line of a refused concurrent
//! call, which needs the instance's header while another thread may be about to free it.
//!
//! Reads need not take the busy bit: beside the table is one [`Published`] block per entry
//! ([`super::published`]), also never freed, into which the instance holding the entry writes
//! the values a read would give; [`get_published`] reads them under the block's sequence
//! lock, checking the pointer's generation and model against the block's stamp (a freed
//! instance's block is empty, a new instance's starts empty).

use std::cell::UnsafeCell;
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use fmi::fmi2::binding::fmi2Component;

use super::instance::{Header, Instance};
use super::model_api::FmuModel;
use super::published::{self, Published, identity};

/// Where a refused call's log line goes: the instance's logger, reachable without the instance
/// (another thread may be using it, or freeing it).
pub trait RefusalLog: Send + Sync {
    fn log_refusal(&self, message: &str);
}

impl RefusalLog for Header {
    fn log_refusal(&self, message: &str) {
        Header::log_refusal(self, message);
    }
}

/// An instance type other than FMI 2.0's that the registry also holds (the FMI 3.0 instance),
/// with its tag: distinct from every [`Tagged::TAG`] and from every other such type's (the
/// exports assert it at compile time), since the tag is what lets [`Held::lease_as`] give out
/// a `&mut Self` for an entry.
pub trait Registered {
    /// 1 to 15.
    const TAG: u8;
    /// Given its entry's (reset) [`Published`] block and its [`identity`] at registration,
    /// if it publishes values.
    fn attach(&mut self, _block: &'static Published, _identity: u64) {}
}

/// Live instances at once; fmi2Instantiate refuses one more with a log line that says so.
pub const CAPACITY: usize = 4096;
/// Bytes per entry: one cache line, so that instances on different threads share none, and
/// room for the generation in a pointer's low bits.
const ENTRY_BYTES: usize = 64;

// The state word of an entry.
const LIVE: u64 = 1;
const BUSY: u64 = 1 << 1;
/// Taken by fmi2Instantiate while it fills a free entry.
const CLAIMED: u64 = 1 << 2;
const MODEL_SHIFT: u32 = 4;
const MODEL_MASK: u64 = 0xF << MODEL_SHIFT;
/// The generation counts the instances the entry has held (bits 8 and up).
const GENERATION_SHIFT: u32 = 8;
/// The part of the generation a pointer carries.
const POINTER_GENERATION: usize = ENTRY_BYTES - 1;

/// A model this binary serves, with the tag its entries carry. Every model's tag must differ
/// from every other's (`exports.rs` asserts it at compile time for the models it registers):
/// the tag is what lets [`Held::lease`] give out a `&mut Instance<M>` for an entry.
pub trait Tagged: FmuModel {
    /// 1 to 15.
    const TAG: u8;
}

/// One entry: the state word, and what `register` wrote before it set LIVE: the instance (a
/// `Box<Instance<M>>` with `M` the entry's model) and a copy of its header for log lines.
#[repr(C, align(64))]
struct Entry {
    state: AtomicU64,
    instance: UnsafeCell<*mut ()>,
    header: UnsafeCell<Option<Arc<dyn RefusalLog>>>,
}

// SAFETY: `instance` and `header` are written only by the thread that holds the entry CLAIMED
// (register) or BUSY and under `SLOW` (free), and read only by a thread that holds it BUSY
// (lease) or holds `SLOW` and has seen it LIVE (busy refusal); the state word orders them
// (Release when LIVE is set, Acquire when BUSY is taken).
unsafe impl Sync for Entry {}

impl Entry {
    const fn new() -> Self {
        Entry {
            state: AtomicU64::new(0),
            instance: UnsafeCell::new(std::ptr::null_mut()),
            header: UnsafeCell::new(None),
        }
    }
}

const _: () = assert!(std::mem::size_of::<Entry>() == ENTRY_BYTES);
const _: () = assert!(POINTER_GENERATION == (1 << published::GENERATION_BITS) - 1);

static TABLE: [Entry; CAPACITY] = [const { Entry::new() }; CAPACITY];
/// Each entry's published values ([`super::published`]), beside the table: a reader without
/// the busy bit reads only these atomics, which are never freed.
static PUBLISHED: [Published; CAPACITY] = [const { Published::new() }; CAPACITY];
/// Where the search for a free entry starts: round-robin.
static NEXT: AtomicUsize = AtomicUsize::new(0);
/// Serialises the rare paths: freeing, busy refusals.
static SLOW: Mutex<()> = Mutex::new(());

/// A call's exclusive access to one live entry, of a model not yet known to the type system
/// (see [`Held::tag`]); gives the busy bit back when dropped.
pub struct Held {
    entry: &'static Entry,
    /// The state word as it is while this call holds it (BUSY set).
    held: u64,
}

/// A call's exclusive access to one instance of model `M`; gives the busy bit back when
/// dropped.
pub struct Lease<M: FmuModel> {
    held: Held,
    instance: *mut Instance<M>,
}

/// A call's exclusive access to one instance of a [`Registered`] type; gives the busy bit back
/// when dropped.
pub struct LeaseAs<T: Registered> {
    held: Held,
    instance: *mut T,
}

/// Why a component pointer was refused.
pub enum Refusal {
    /// Null, freed, foreign or an instance of another model: nothing can be logged (there is
    /// no logger to reach without reading the pointee as the wrong type).
    Unknown,
    /// A live instance that another call is using right now (its header, kept alive for the
    /// log line even if the instance is freed meanwhile).
    Busy(Arc<dyn RefusalLog>),
}

/// The entry `c` names and the generation its low bits carry, if it points into the table.
#[inline(always)]
fn entry_of(c: fmi2Component) -> Option<(&'static Entry, usize)> {
    entry_at(c).map(|(entry, _, generation)| (entry, generation))
}

/// The index of `entry` in the table.
fn index_of(entry: &'static Entry) -> usize {
    (entry as *const Entry as usize - TABLE.as_ptr() as usize) / ENTRY_BYTES
}

/// [`entry_of`] with the entry's index.
#[inline(always)]
fn entry_at(c: fmi2Component) -> Option<(&'static Entry, usize, usize)> {
    let base = TABLE.as_ptr() as usize;
    let offset = (c as usize).wrapping_sub(base);
    // One comparison for both sides: below the table, the difference wraps to a huge number.
    let index = offset / ENTRY_BYTES;
    let entry = TABLE.get(index)?;
    Some((entry, index, offset % ENTRY_BYTES))
}

/// Reads `vrs` into `out` (of the same length) from the [`Published`] block of the entry `c`
/// names, without the busy bit: the block, if it holds them for the instance `c` names (its
/// generation and a model `accept`s, by tag, are in the block's stamp: a freed instance's
/// block is empty) and nothing changed while they were read; else None, with `out` perhaps
/// partly written. Only that block is read and nothing is written: a null, foreign or freed
/// pointer reads only our static atomics.
#[cfg(test)]
pub fn read_published(
    c: fmi2Component,
    accept: impl FnOnce(u8) -> bool,
    vrs: &[u32],
    out: &mut [f64],
) -> Option<&'static Published> {
    let (_, index, generation) = entry_at(c)?;
    let block = PUBLISHED.get(index)?;
    block
        .read_for(generation, accept, || (vrs, out))
        .then_some(block)
}

/// fmi2GetReal / fmi3GetFloat64 of `n` values from the block of the instance `c` names, of a
/// model `accept`s (one value, or up to [`published::SLOTS`]): true if it answered (the block
/// is marked read); false, with `value` perhaps partly written, for the guarded call to answer.
/// The arrays are read only once `c` is known to name an instance whose block holds values, as
/// the guarded call reads them only for a live instance.
///
/// # Safety
/// `vr` and `value` point to `n` elements each, unless null.
#[inline(always)]
pub unsafe fn get_published(
    c: fmi2Component,
    accept: impl FnOnce(u8) -> bool,
    vr: *const u32,
    n: usize,
    value: *mut f64,
) -> bool {
    if vr.is_null() || value.is_null() {
        return false;
    }
    let Some((_, index, generation)) = entry_at(c) else {
        return false;
    };
    let Some(block) = PUBLISHED.get(index) else {
        return false;
    };
    let answered = if n == 1 {
        // SAFETY: the caller's contract: one element each, neither null.
        let read = block.read_one_for(generation, accept, || unsafe { *vr });
        // SAFETY: as above.
        read.map(|v| unsafe { *value = v }).is_some()
    } else if (2..=published::SLOTS).contains(&n) {
        // SAFETY: the caller's contract: n elements each, neither null.
        block.read_for(generation, accept, || unsafe {
            (
                std::slice::from_raw_parts(vr, n),
                std::slice::from_raw_parts_mut(value, n),
            )
        })
    } else {
        false
    };
    if answered {
        block.mark_read();
    }
    answered
}

/// Whether `state` is a live instance of the generation a pointer carries.
#[inline(always)]
fn is_live_as(state: u64, pointer_generation: usize) -> bool {
    state & LIVE != 0
        && (state >> GENERATION_SHIFT) as usize & POINTER_GENERATION == pointer_generation
}

/// Boxes `instance`, registers it and returns the component pointer; null, with a log line to
/// the instance's logger, if `CAPACITY` instances are live.
pub fn register<M: Tagged>(instance: Instance<M>) -> fmi2Component {
    const { assert!(M::TAG >= 1 && M::TAG <= 15, "a model tag is 1 to 15") };
    let header = Arc::clone(&instance.header);
    match register_entry(
        Box::new(instance),
        M::TAG,
        header,
        |instance, block, who| {
            instance.publisher.attach(block, who);
        },
    ) {
        Ok(address) => address as fmi2Component,
        Err(instance) => {
            refused_full(&*instance.header, "fmi2Instantiate", "fmi2FreeInstance");
            std::ptr::null_mut()
        }
    }
}

/// [`register`] for a [`Registered`] type: the pointer, or `instance` back if `CAPACITY`
/// instances are live (then `log` has said so, naming `instantiate` and `free`).
pub fn register_as<T: Registered>(
    instance: T,
    log: Arc<dyn RefusalLog>,
    (instantiate, free): (&str, &str),
) -> Result<*mut std::ffi::c_void, T> {
    const { assert!(T::TAG >= 1 && T::TAG <= 15, "a model tag is 1 to 15") };
    match register_entry(Box::new(instance), T::TAG, Arc::clone(&log), T::attach) {
        Ok(address) => Ok(address as *mut std::ffi::c_void),
        Err(instance) => {
            refused_full(&*log, instantiate, free);
            Err(*instance)
        }
    }
}

#[cold]
fn refused_full(log: &dyn RefusalLog, instantiate: &str, free: &str) {
    log.log_refusal(&format!(
        "{instantiate}: {CAPACITY} instances of this FMU are live in this process, the most it \
         holds at once; free one with {free} first"
    ));
}

/// Takes a free entry for `instance`, of the model tagged `tag`: the address the importer
/// gets, or the instance back if `CAPACITY` instances are live. `prepare` gets the instance
/// and the entry's (reset) [`Published`] block before the entry becomes live.
fn register_entry<T>(
    mut instance: Box<T>,
    tag: u8,
    header: Arc<dyn RefusalLog>,
    prepare: impl FnOnce(&mut T, &'static Published, u64),
) -> Result<usize, Box<T>> {
    let start = NEXT.fetch_add(1, Ordering::Relaxed);
    for k in 0..CAPACITY {
        let index = start.wrapping_add(k) % CAPACITY;
        let (Some(entry), Some(block)) = (TABLE.get(index), PUBLISHED.get(index)) else {
            continue;
        };
        let state = entry.state.load(Ordering::Relaxed);
        if state & (LIVE | BUSY | CLAIMED) != 0
            || entry
                .state
                .compare_exchange(state, state | CLAIMED, Ordering::Acquire, Ordering::Relaxed)
                .is_err()
        {
            continue;
        }
        let generation = (state >> GENERATION_SHIFT).wrapping_add(1);
        // Empty (its last instance's free emptied it too), for the instance of this identity.
        block.reset();
        prepare(
            &mut instance,
            block,
            identity(generation as usize & POINTER_GENERATION, tag),
        );
        // SAFETY: CLAIMED is ours: no other thread reads or writes these cells until LIVE is
        // set below (acquire needs LIVE, a busy refusal needs LIVE, free needs BUSY).
        unsafe {
            *entry.instance.get() = Box::into_raw(instance).cast();
            *entry.header.get() = Some(header);
        }
        entry.state.store(
            generation << GENERATION_SHIFT | u64::from(tag) << MODEL_SHIFT | LIVE,
            Ordering::Release,
        );
        return Ok(entry as *const Entry as usize + (generation as usize & POINTER_GENERATION));
    }
    Err(instance)
}

/// The header of the live entry for the log line of a refused call, read under `SLOW` so that
/// it cannot be freed meanwhile; None if the entry is no longer that instance.
#[cold]
#[inline(never)]
fn header_of(entry: &Entry, generation: usize) -> Option<Arc<dyn RefusalLog>> {
    let _slow = SLOW.lock().unwrap_or_else(PoisonError::into_inner);
    if !is_live_as(entry.state.load(Ordering::Acquire), generation) {
        return None;
    }
    // SAFETY: LIVE with this generation while SLOW is held: the header was written before LIVE
    // was set (Release, seen by the Acquire load) and free takes it only under SLOW.
    unsafe { (*entry.header.get()).clone() }
}

/// Why taking the busy bit failed: busy, or freed (and perhaps reused) since the load; the
/// header says which.
#[cold]
#[inline(never)]
fn refusal(entry: &Entry, generation: usize) -> Refusal {
    match header_of(entry, generation) {
        Some(header) => Refusal::Busy(header),
        None => Refusal::Unknown,
    }
}

/// Takes the busy bit of the entry `c` names if it is a live, idle instance (of any model:
/// [`Held::lease`] checks which). One load and one compare-and-swap.
#[inline(always)]
pub fn acquire(c: fmi2Component) -> Result<Held, Refusal> {
    let Some((entry, generation)) = entry_of(c) else {
        return Err(Refusal::Unknown);
    };
    let state = entry.state.load(Ordering::Relaxed);
    if !is_live_as(state, generation) {
        return Err(Refusal::Unknown);
    }
    let idle = state & !BUSY;
    match entry
        .state
        .compare_exchange(idle, idle | BUSY, Ordering::Acquire, Ordering::Relaxed)
    {
        Ok(_) => Ok(Held {
            entry,
            held: idle | BUSY,
        }),
        Err(_) => Err(refusal(entry, generation)),
    }
}

impl Held {
    /// The [`Tagged::TAG`] of the model the entry was registered as.
    #[inline(always)]
    pub fn tag(&self) -> u8 {
        ((self.held & MODEL_MASK) >> MODEL_SHIFT) as u8
    }

    /// The held entry as an instance of `M`, if it was registered as `M`; else the entry back,
    /// still held.
    #[inline(always)]
    pub fn lease<M: Tagged>(self) -> Result<Lease<M>, Held> {
        if self.tag() != M::TAG {
            return Err(self);
        }
        // SAFETY: BUSY is ours (Acquire): the pointer register wrote before LIVE is visible,
        // and no one else reads or writes the cell until we give BUSY back.
        let instance = unsafe { *self.entry.instance.get() }.cast::<Instance<M>>();
        Ok(Lease {
            held: self,
            instance,
        })
    }
}

impl Held {
    /// The held entry as an instance of `T`, if it was registered as `T`; else the entry back,
    /// still held.
    #[inline(always)]
    pub fn lease_as<T: Registered>(self) -> Result<LeaseAs<T>, Held> {
        if self.tag() != T::TAG {
            return Err(self);
        }
        // SAFETY: as in `lease`: BUSY is ours, and the cell was written before LIVE was set.
        let instance = unsafe { *self.entry.instance.get() }.cast::<T>();
        Ok(LeaseAs {
            held: self,
            instance,
        })
    }
}

impl<T: Registered> LeaseAs<T> {
    /// The instance; only one lease exists per instance at a time.
    #[allow(clippy::mut_from_ref)]
    #[inline(always)]
    pub fn instance(&self) -> &mut T {
        // SAFETY: the entry was registered as T (its tag, checked in `Held::lease_as`, is T's
        // and no other type's), so the pointer came from Box::into_raw(Box<T>) in
        // `register_as::<T>`; this lease holds the busy bit, so the box is not freed and no
        // other reference to the instance exists while the caller uses this one.
        unsafe { &mut *self.instance }
    }

    /// Frees the instance, as [`Lease::free`].
    pub fn free(self) {
        let this = ManuallyDrop::new(self);
        let instance = release_entry(&this.held);
        // SAFETY: registered as T (checked in `Held::lease_as`), hence a Box<T> from
        // `register_as`; the entry no longer points to it, so no other call can reach it.
        drop(unsafe { Box::from_raw(instance.cast::<T>()) });
    }
}

/// Empties the held entry (not live, not busy, no model; the generation stays until the next
/// register increments it, so the pointer is refused from now on) and returns what it held.
fn release_entry(held: &Held) -> *mut () {
    let entry = held.entry;
    let (instance, header) = {
        let _slow = SLOW.lock().unwrap_or_else(PoisonError::into_inner);
        // SAFETY: BUSY is ours and SLOW is held: no lease and no busy refusal reads the cells.
        let taken = unsafe {
            (
                std::mem::replace(&mut *entry.instance.get(), std::ptr::null_mut()),
                (*entry.header.get()).take(),
            )
        };
        // Readers of the values it published fail from now on.
        if let Some(block) = PUBLISHED.get(index_of(entry)) {
            block.reset();
        }
        entry
            .state
            .store(held.held & !(LIVE | BUSY | MODEL_MASK), Ordering::Release);
        taken
    };
    drop(header);
    instance
}

impl Drop for Held {
    #[inline(always)]
    fn drop(&mut self) {
        // While BUSY is held no other thread changes the word (every change is a
        // compare-and-swap from an idle state), so a plain store gives it back.
        self.entry.state.store(self.held & !BUSY, Ordering::Release);
    }
}

/// Exclusive access to the instance behind `c`, if it is a live instance of `M` not in use.
#[cfg(test)]
pub fn lease<M: Tagged>(c: fmi2Component) -> Result<Lease<M>, Refusal> {
    acquire(c)?.lease::<M>().map_err(|_| Refusal::Unknown)
}

impl<M: FmuModel> Lease<M> {
    /// The instance; only one lease exists per instance at a time.
    #[allow(clippy::mut_from_ref)]
    #[inline(always)]
    pub fn instance(&self) -> &mut Instance<M> {
        // SAFETY: the entry was registered as model M (its tag, checked in `Held::lease`, is
        // M's and no other model's), so the pointer came from Box::into_raw(Box<Instance<M>>)
        // in `register::<M>`; this lease holds the busy bit, so the box is not freed and no
        // other reference to the instance exists; callers take one `&mut` at a time (the
        // guard re-borrows only after the first ended).
        unsafe { &mut *self.instance }
    }

    /// Frees the instance: the entry becomes free (its generation stays until the next
    /// register increments it, so the pointer is refused from now on).
    pub fn free(self) {
        let this = ManuallyDrop::new(self);
        let instance = release_entry(&this.held);
        // SAFETY: registered as M (checked in `Held::lease`), hence a Box<Instance<M>> from
        // `register`; the entry no longer points to it, so no other call can reach it.
        drop(unsafe { Box::from_raw(instance.cast::<Instance<M>>()) });
    }
}

/// Frees the instance behind `c` if it is a live, idle instance of `M`; a busy instance is not
/// freed (the call in progress still uses it) and the refusal is logged.
#[cfg(test)]
pub fn free<M: Tagged>(c: fmi2Component) {
    match acquire(c) {
        Ok(held) => {
            if let Ok(lease) = held.lease::<M>() {
                lease.free();
            }
        }
        Err(Refusal::Unknown) => {}
        Err(Refusal::Busy(header)) => refused_free(&*header),
    }
}

/// The log line of an fmi2FreeInstance refused because another call is running.
#[cold]
pub fn refused_free(header: &dyn RefusalLog) {
    header.log_refusal(
        "fmi2FreeInstance: another call on this instance is running (FMI 2.0 forbids \
         concurrent calls on one instance); the instance was not freed",
    );
}

#[cfg(test)]
pub fn is_live(c: fmi2Component) -> bool {
    entry_of(c).is_some_and(|(entry, generation)| {
        is_live_as(entry.state.load(Ordering::Acquire), generation)
    })
}
