//! `step`, `predict`, the cooperation model's load and `plan` allocate nothing: a counting global allocator sees no
//! allocation during them.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use predictor_core::host::{coop_blob_len, encode_coop};
use predictor_core::planner::load_coop;
use predictor_core::{Anticipator, Candidates, CoopDims, CoopModel, Dims, IntentionTracker, Model, ModelKind, plan};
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
fn step_predict_and_plan_do_not_allocate() {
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

    let cd = CoopDims { states: 3, human: 11, robot: 3, initial: 1 };
    let next: Vec<u8> = (0..cd.table_len()).map(|i| (i % 3) as u8).collect();
    let reward: Vec<f32> = (0..cd.table_len()).map(|i| (i % 7) as f32 - 3.0).collect();
    let mut blob = vec![0u8; coop_blob_len(&cd)];
    encode_coop(&CoopModel::new(cd, &next, &reward).unwrap(), &mut blob).unwrap();
    let (mut nb, mut rb) = (vec![0u8; cd.table_len()], vec![0.0f32; cd.table_len()]);

    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let coop = load_coop(&blob, &mut nb, &mut rb).unwrap();
    let mut mass = 0.0;
    let mut plans = 0;
    for _ in 0..5 {
        ant.step(&frame).unwrap();
        it.step(&frame).unwrap();
        let pred = ant.predict(8, 11, None).unwrap();
        mass += pred.mass;
        plans += plan(&coop, 1, &pred.beams, Candidates::All { horizon: 4 }).unwrap().candidate;
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations during step/predict/plan");
    assert!(mass > 0.0);
    assert!(plans < 5 * 81);
}
