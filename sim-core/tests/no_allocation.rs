//! The training hot path allocates nothing: stepping a batch of environments (simulator step,
//! observation, reward, termination, automatic reset) is counted by a global allocator.

// A global allocator must implement an unsafe trait; it only forwards to `System`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use sim_core::task::{Environment, TaskEnv, VectorEnv, load_scenario};

/// Counts allocations of this test binary.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged and only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_a_batch_allocates_nothing() {
    for scenario in ["walk_torque", "walk_muscle", "pendulum"] {
        let config = load_scenario(scenario).unwrap();
        let envs = TaskEnv::batch(&config, 4).unwrap();
        let mut batch = VectorEnv::new(envs, 5, 0);
        let space = batch.envs()[0].action_space().clone();
        let mut actions = vec![0.0; batch.len() * space.len()];
        for (k, a) in actions.iter_mut().enumerate() {
            let i = k % space.len();
            *a = space.low[i] + 0.3 * (space.high[i] - space.low[i]);
        }
        batch.step(&actions);
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let mut ended = 0;
        for _ in 0..300 {
            batch.step(&actions);
            ended += batch
                .steps
                .iter()
                .filter(|s| s.result.status.is_done())
                .count();
        }
        let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
        println!(
            "{scenario}: 300 batch steps of 4 envs, {ended} episodes reset, {allocations} allocations"
        );
        assert!(ended > 0, "{scenario}: the resets were exercised");
        assert_eq!(allocations, 0, "{scenario}");
    }
}
