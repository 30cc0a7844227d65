//! `softbody._core.FairLock`: the lock `softbody.Simulation` serialises its calls with.
//!
//! Fair: waiting threads are served in the order they came, so a thread that calls
//! `step()` back to back cannot take the lock again and again while a reader on another
//! thread waits (`threading.RLock` lets it: a reader waited behind 116-203 calls).
//! Native: taking the lock and recording its owner happen inside one call, as in
//! `threading.RLock`. A lock written in Python has a gap between the two in which a
//! Ctrl-C leaves it held by nobody, and every later call hangs.
//! Reentrant, and Ctrl-C while waiting raises `KeyboardInterrupt` holding nothing.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Duration;

use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::py_errors::StateError;

/// Python's thread identifier (`threading.get_ident()`): cheaper than Rust's
/// `thread::current()`, which clones a handle on every call.
type ThreadIdent = std::os::raw::c_ulong;

fn current_thread() -> ThreadIdent {
    // SAFETY: reads the calling thread's identifier; no state, any thread may call it.
    unsafe { pyo3::ffi::PyThread_get_thread_ident() }
}

/// How often a waiting thread looks for Ctrl-C (it must be answered within 0.2 s).
const SIGNAL_POLL: Duration = Duration::from_millis(10);

#[derive(Default)]
struct State {
    owner: Option<ThreadIdent>,
    depth: usize,
    /// Tickets of the waiting threads, first come first.
    waiting: VecDeque<u64>,
    next_ticket: u64,
}

impl State {
    /// Takes the lock for `me` if it is free and nobody waits ahead of `ticket`.
    fn take(&mut self, me: ThreadIdent, ticket: Option<u64>) -> bool {
        let my_turn = self.waiting.front().copied() == ticket;
        if self.owner.is_some() || !my_turn {
            return false;
        }
        if ticket.is_some() {
            self.waiting.pop_front();
        }
        self.owner = Some(me);
        self.depth = 1;
        true
    }
}

#[pyclass(module = "softbody._core", frozen)]
pub struct FairLock {
    state: Mutex<State>,
    released: Condvar,
}

impl FairLock {
    fn state(&self) -> MutexGuard<'_, State> {
        // Nothing panics while holding it; a poisoned guard is still consistent.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Waits for `ticket`'s turn with the GIL released, looking for Ctrl-C in between.
    fn wait(&self, py: Python<'_>, me: ThreadIdent, ticket: u64) -> PyResult<()> {
        loop {
            let taken = py.detach(|| {
                let s = self.state();
                let (mut s, _) = self
                    .released
                    .wait_timeout_while(s, SIGNAL_POLL, |s| {
                        s.owner.is_some() || s.waiting.front() != Some(&ticket)
                    })
                    .unwrap_or_else(|e| e.into_inner());
                s.take(me, Some(ticket))
            });
            if taken {
                return Ok(());
            }
            if let Err(interrupt) = py.check_signals() {
                let mut s = self.state();
                s.waiting.retain(|&t| t != ticket);
                drop(s);
                self.released.notify_all(); // the next in line may be free to go now
                return Err(interrupt);
            }
        }
    }
}

#[pymethods]
impl FairLock {
    #[new]
    fn new() -> Self {
        FairLock {
            state: Mutex::new(State::default()),
            released: Condvar::new(),
        }
    }

    /// Takes the lock, waiting behind every thread that came before; reentrant.
    fn acquire(&self, py: Python<'_>) -> PyResult<bool> {
        let me = current_thread();
        let mut s = self.state();
        if s.owner == Some(me) {
            s.depth += 1;
            return Ok(true);
        }
        if s.take(me, None) {
            return Ok(true);
        }
        let ticket = s.next_ticket;
        s.next_ticket += 1;
        s.waiting.push_back(ticket);
        drop(s);
        self.wait(py, me, ticket)?;
        Ok(true)
    }

    /// Gives one level back; `StateError` from a thread that does not hold the lock.
    fn release(&self) -> PyResult<()> {
        let mut s = self.state();
        if s.owner != Some(current_thread()) {
            return Err(StateError::new_err(
                "cannot release a FairLock this thread does not hold",
            ));
        }
        s.depth -= 1;
        if s.depth == 0 {
            s.owner = None;
            // A wake-up is a system call: only when somebody waits.
            let wake = !s.waiting.is_empty();
            drop(s);
            if wake {
                self.released.notify_all();
            }
        }
        Ok(())
    }

    fn __enter__(&self, py: Python<'_>) -> PyResult<bool> {
        self.acquire(py)
    }

    #[pyo3(signature = (*_exc))]
    fn __exit__(&self, _exc: &Bound<'_, PyTuple>) -> PyResult<()> {
        self.release()
    }
}
