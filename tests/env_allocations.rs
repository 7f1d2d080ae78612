//! The env allocates nothing per step: a counting global allocator sees no
//! allocation across whole episodes of `Env::step` on every shipped task
//! (after the reset).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use crto::sim::{Env, Model, TaskKind};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is System's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_step_allocates_nothing() {
    let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for kind in TaskKind::ALL {
        let model = Arc::new(Model::from_xml(scenes.join(kind.scene_file())).unwrap());
        let mut env = Env::new(model, kind.spec()).unwrap();
        let horizon = env.spec().horizon;
        for seed in [1, 2] {
            env.reset(seed);
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            let mut last = None;
            for t in 0..horizon {
                let a = (t as f64 * 0.37).sin();
                last = Some(env.step([a, -a, 0.5 * a, a]).unwrap());
            }
            let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
            std::hint::black_box(last);
            assert_eq!(
                during, 0,
                "{kind}, seed {seed}: {during} allocations in {horizon} steps"
            );
        }
    }
}
