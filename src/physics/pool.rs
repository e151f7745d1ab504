//! A fork-join helper of at most two threads for the fluid solve and the IB transfers (beneath
//! both [`crate::physics::fluid`] and [`crate::physics::ib`]): one persistent worker thread,
//! started with the solver, so that running a job allocates nothing (the no-allocation tests
//! count every thread's allocations).
//!
//! [`Pool::run`] calls `job(0)` on the calling thread and, with two threads, `job(1)` on the
//! worker, and returns when both have finished. Which part of the work a thread index does is up
//! to the job; the solver partitions its work so that every value is computed by the same code
//! whatever the thread count, so results are bitwise identical for one and two threads.

use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

/// The number of threads the solver uses by default: the available parallelism, at most 2.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(2))
}

/// A borrowed job, its lifetime erased; [`Pool::run`] waits for the worker to finish with it
/// before the borrow ends.
#[derive(Clone, Copy)]
struct Job(*const (dyn Fn(usize) + Sync + 'static));

// SAFETY: the pointee is Sync, and the pointer is only dereferenced while `Pool::run` keeps the
// borrow alive.
unsafe impl Send for Job {}

#[derive(Default)]
struct Slot {
    job: Option<Job>,
    done: bool,
    panicked: bool,
    quit: bool,
}

struct Shared {
    slot: Mutex<Slot>,
    wake: Condvar,
    /// Jobs posted and jobs finished, changed under the lock and mirrored here so that a thread
    /// can spin on them briefly before it sleeps (a solve runs a few short jobs back to back).
    posted: AtomicUsize,
    finished: AtomicUsize,
}

/// How long a thread spins before it sleeps on the condition variable.
const SPIN: std::time::Duration = std::time::Duration::from_micros(20);

/// Spins until `ready()` or for `SPIN`; true if ready.
fn spin(ready: impl Fn() -> bool) -> bool {
    let start = std::time::Instant::now();
    loop {
        for _ in 0..32 {
            if ready() {
                return true;
            }
            std::hint::spin_loop();
        }
        if start.elapsed() > SPIN {
            return ready();
        }
    }
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// One or two threads; see the module documentation.
pub struct Pool {
    worker: Option<(Arc<Shared>, JoinHandle<()>)>,
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool")
            .field("threads", &self.threads())
            .finish()
    }
}

impl Pool {
    /// A pool of `threads` threads, 1 or 2 (0 is taken as 1, more than 2 as 2).
    pub fn new(threads: usize) -> Pool {
        if threads <= 1 {
            return Pool { worker: None };
        }
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot::default()),
            wake: Condvar::new(),
            posted: AtomicUsize::new(0),
            finished: AtomicUsize::new(0),
        });
        let theirs = Arc::clone(&shared);
        let handle = std::thread::Builder::new()
            .name("whirl-fluid".into())
            .spawn(move || worker(&theirs))
            .expect("cannot start the fluid worker thread");
        let pool = Pool {
            worker: Some((shared, handle)),
        };
        // The worker's own start-up (thread-local storage) allocates; let it finish here.
        pool.run(&|_| {});
        pool
    }

    /// 1 or 2.
    pub fn threads(&self) -> usize {
        if self.worker.is_some() {
            2
        } else {
            1
        }
    }

    /// Runs `job(t)` for every thread index t in 0..threads, concurrently, and returns when all
    /// have finished. A panic in either is propagated.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        let Some((shared, _)) = &self.worker else {
            job(0);
            return;
        };
        // SAFETY: only the lifetime is changed; the worker is done with the job before this
        // function returns (it waits for `done` even if the local part panics).
        let erased: *const (dyn Fn(usize) + Sync + 'static) = unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(job)
        };
        let target = {
            let mut slot = shared.lock();
            slot.job = Some(Job(erased));
            slot.done = false;
            shared.posted.fetch_add(1, Ordering::Release) + 1
        };
        shared.wake.notify_all();
        let local = catch_unwind(AssertUnwindSafe(|| job(0)));
        spin(|| shared.finished.load(Ordering::Acquire) == target);
        let mut slot = shared.lock();
        while !slot.done {
            slot = shared.wake.wait(slot).unwrap_or_else(|e| e.into_inner());
        }
        let panicked = std::mem::take(&mut slot.panicked);
        drop(slot);
        if let Err(payload) = local {
            resume_unwind(payload);
        }
        assert!(!panicked, "the fluid worker thread panicked");
    }
}

fn worker(shared: &Shared) {
    let mut seen = 0;
    loop {
        spin(|| shared.posted.load(Ordering::Acquire) != seen);
        let mut slot = shared.lock();
        let job = loop {
            if slot.quit {
                return;
            }
            if let Some(job) = slot.job.take() {
                break job;
            }
            slot = shared.wake.wait(slot).unwrap_or_else(|e| e.into_inner());
        };
        seen = shared.posted.load(Ordering::Acquire);
        drop(slot);
        // SAFETY: `Pool::run` keeps the job alive until `done` is set below.
        let result = catch_unwind(AssertUnwindSafe(|| unsafe { (*job.0)(1) }));
        let mut slot = shared.lock();
        slot.done = true;
        slot.panicked = result.is_err();
        shared.finished.store(seen, Ordering::Release);
        drop(slot);
        shared.wake.notify_all();
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        if let Some((shared, handle)) = self.worker.take() {
            shared.lock().quit = true;
            shared.wake.notify_all();
            let _ = handle.join();
        }
    }
}

/// The part `t` of `n` items when split into `threads` contiguous parts.
pub fn part(n: usize, t: usize, threads: usize) -> std::ops::Range<usize> {
    n * t / threads..n * (t + 1) / threads
}

/// A mutable slice shared between the threads of one [`Pool::run`], each writing a disjoint set
/// of elements.
pub struct SharedSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: access goes through the unsafe methods, whose callers guarantee disjointness.
unsafe impl<T: Send> Sync for SharedSlice<'_, T> {}
unsafe impl<T: Send> Send for SharedSlice<'_, T> {}

impl<'a, T> SharedSlice<'a, T> {
    /// Shares `slice`.
    pub fn new(slice: &'a mut [T]) -> Self {
        SharedSlice {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _borrow: std::marker::PhantomData,
        }
    }

    /// The elements `range`.
    ///
    /// # Safety
    /// No other thread may access any of these elements while the returned slice lives.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn slice(&self, range: std::ops::Range<usize>) -> &mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }

    /// The element `i`.
    ///
    /// # Safety
    /// No other thread may access element `i` while the returned reference lives.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn at(&self, i: usize) -> &mut T {
        assert!(i < self.len);
        unsafe { &mut *self.ptr.add(i) }
    }
}
