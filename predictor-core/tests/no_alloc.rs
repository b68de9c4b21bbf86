//! `step` and `predict` allocate nothing: a counting global allocator sees no allocation during them.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use predictor_core::{Anticipator, Dims, IntentionTracker, Model, ModelKind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_and_predict_do_not_allocate() {
    let d = Dims::paper_anticipation(32, 11);
    let params: Vec<f32> = (0..d.param_count()).map(|i| ((i % 17) as f32 - 8.0) * 0.02).collect();
    let frame: Vec<f32> = (0..32).map(|i| i as f32 * 0.05).collect();
    let model = Model::new(d, &params).unwrap();
    let mut ant: Anticipator<'_, 3, 11, 8> = Anticipator::new(model).unwrap();
    let mut id = d;
    id.kind = ModelKind::Intention;
    id.has_end = false;
    let iparams: Vec<f32> = params[..id.param_count()].to_vec();
    let imodel = Model::new(id, &iparams).unwrap();
    let mut it: IntentionTracker<'_, 3> = IntentionTracker::new(imodel).unwrap();

    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut mass = 0.0;
    for _ in 0..5 {
        ant.step(&frame).unwrap();
        it.step(&frame).unwrap();
        mass += ant.predict(8, 11, None).unwrap().mass;
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations during step/predict");
    assert!(mass > 0.0);
}
