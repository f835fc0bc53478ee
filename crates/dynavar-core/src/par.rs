//! Parallel building blocks of the engines: jobs of tasks on the rayon pool with a scratch block
//! per job ([`run_jobs`]), a pointer for disjoint writes from parallel tasks ([`Shared`]), and a
//! value per worker thread ([`PerThread`]).

use crate::control::Control;
use rayon::prelude::*;

/// Runs `f(task, buf)` for the task indices of every job (the jobs in parallel; a job's tasks
/// in its order on one thread, with one scratch block `buf` of `scratch` values) and returns the values by task
/// index. The jobs choose an order for the caches; what the caller sums afterwards, and in
/// what order, does not depend on them. Once `ctl` is cancelled the remaining tasks are
/// skipped (their values are 0: the caller checks `ctl` before it uses them).
pub(crate) fn run_jobs(n_tasks: usize, jobs: &[Vec<usize>], scratch: usize, ctl: &Control, f: impl Fn(usize, &mut [f64]) -> f64 + Sync) -> Vec<f64> {
    let done: Vec<Vec<(usize, f64)>> = jobs
        .par_iter()
        .map_init(|| vec![0.0f64; scratch], |w, job| job.iter().map(|&t| (t, if ctl.is_cancelled() { 0.0 } else { f(t, w) })).collect())
        .collect();
    let mut values = vec![0.0f64; n_tasks];
    for (t, v) in done.into_iter().flatten() {
        values[t] = v;
    }
    values
}


/// A pointer for disjoint access from parallel tasks.
#[derive(Clone, Copy)]
pub(crate) struct Shared<T>(*mut T);
// SAFETY: only used through `write`/`read`, whose callers touch disjoint elements.
unsafe impl<T: Send> Send for Shared<T> {}
unsafe impl<T: Send> Sync for Shared<T> {}

impl<T: Copy> Shared<T> {
    pub(crate) fn new(v: &mut [T]) -> Self {
        Shared(v.as_mut_ptr())
    }

    /// # Safety
    /// `i` lies inside the slice this was made from, and no other task touches element `i`
    /// until the parallel section ends.
    #[inline(always)]
    pub(crate) unsafe fn write(self, i: usize, v: T) {
        // SAFETY: guaranteed by the caller.
        unsafe { self.0.add(i).write(v) }
    }

    /// # Safety
    /// As for [`Shared::write`].
    #[inline(always)]
    pub(crate) unsafe fn read(self, i: usize) -> T {
        // SAFETY: guaranteed by the caller.
        unsafe { self.0.add(i).read() }
    }
}

/// One value per worker thread (and one for a caller outside the pool), each on its own cache
/// lines: buffers made once per thread for a whole run, not once per task.
pub(crate) struct PerThread<W>(Vec<Padded<std::sync::Mutex<W>>>);

#[repr(align(128))]
struct Padded<T>(T);

impl<W> PerThread<W> {
    pub(crate) fn new(init: impl Fn() -> W) -> Self {
        PerThread((0..=rayon::current_num_threads()).map(|_| Padded(std::sync::Mutex::new(init()))).collect())
    }

    /// This thread's value (uncontended: no other thread uses its slot).
    pub(crate) fn get(&self) -> std::sync::MutexGuard<'_, W> {
        let slot = rayon::current_thread_index().map_or(self.0.len() - 1, |i| i.min(self.0.len() - 1));
        self.0[slot].0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

