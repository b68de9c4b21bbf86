//! Built-in seeded synthetic data sets shaped like CAD-120 and ACTICIPATE, for tests, demos and experiments that must
//! run without the real recordings.
//!
//! Every generator is a pure function of its config: the same seed gives the same bits on every platform (all
//! randomness comes from [`crate::rng::Rng`], and the only transcendental functions used come from `libm`).

use super::cad120::{Cad120Segment, Cad120Video, JOINTS, ORIENTED_JOINTS, SUB_ACTIVITIES};
use super::{Dataset, Sequence, Step};
use crate::data::acticipate::ACTIONS;
use crate::rng::Rng;

// Sub-activity ids, in [`SUB_ACTIVITIES`] order.
const REACHING: u16 = 0;
const MOVING: u16 = 1;
const POURING: u16 = 2;
const EATING: u16 = 3;
const DRINKING: u16 = 4;
const OPENING: u16 = 5;
const PLACING: u16 = 6;
const CLOSING: u16 = 7;
const NULL: u16 = 8;
const CLEANING: u16 = 9;

/// The ten CAD-120 high-level activities, each scripted as a stochastic grammar over sub-activities.
pub const ACTIVITIES: [&str; 10] = [
    "making_cereal",
    "taking_medicine",
    "stacking_objects",
    "unstacking_objects",
    "microwaving_food",
    "picking_objects",
    "cleaning_objects",
    "taking_food",
    "arranging_objects",
    "having_meal",
];

/// A state of an activity script: the sub-activity it performs and the states that may follow, with probabilities.
/// Different states may perform the same sub-activity with different successors, so the future depends on more
/// than the current label.
struct State {
    label: u16,
    next: &'static [(usize, f32)],
}

const fn s(label: u16, next: &'static [(usize, f32)]) -> State {
    State { label, next }
}

/// The activity scripts, in [`ACTIVITIES`] order. Each starts in state 0 and loops (a person handles object after
/// object) until the sequence is long enough. Branch points have two or three successors with probabilities like
/// 0.5/0.3/0.2, so the next sub-activity is genuinely uncertain. No transition repeats its state's label, so label
/// changes are exactly segment boundaries.
const SCRIPTS: [&[State]; 10] = [
    // making_cereal: reach, move, then pour, open (the milk) or place.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.6), (4, 0.4)]),
        s(MOVING, &[(3, 0.5), (4, 0.3), (5, 0.2)]),
        s(POURING, &[(6, 0.6), (5, 0.4)]),
        s(OPENING, &[(1, 0.6), (3, 0.4)]),
        s(PLACING, &[(1, 0.7), (0, 0.3)]),
        s(MOVING, &[(5, 1.0)]),
    ],
    // taking_medicine: open the bottle, take a pill, drink, close.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.6), (3, 0.4)]),
        s(MOVING, &[(3, 0.7), (6, 0.3)]),
        s(OPENING, &[(4, 0.5), (5, 0.5)]),
        s(EATING, &[(5, 0.6), (7, 0.4)]),
        s(REACHING, &[(7, 0.6), (2, 0.4)]),
        s(PLACING, &[(1, 0.6), (0, 0.4)]),
        s(DRINKING, &[(6, 0.5), (8, 0.5)]),
        s(CLOSING, &[(6, 0.6), (0, 0.4)]),
    ],
    // stacking_objects: reach, move, place, again; sometimes a pause.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.85), (0, 0.15)]),
        s(MOVING, &[(3, 0.8), (1, 0.2)]),
        s(PLACING, &[(1, 0.7), (0, 0.3)]),
    ],
    // unstacking_objects: like stacking, with re-grasps.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 1.0)]),
        s(MOVING, &[(3, 0.75), (1, 0.25)]),
        s(PLACING, &[(1, 0.6), (0, 0.4)]),
    ],
    // microwaving_food: open the door or move the food first; place; close or fetch more.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.5), (3, 0.5)]),
        s(OPENING, &[(4, 1.0)]),
        s(MOVING, &[(5, 0.6), (6, 0.4)]),
        s(REACHING, &[(3, 1.0)]),
        s(PLACING, &[(7, 0.6), (4, 0.4)]),
        s(OPENING, &[(5, 1.0)]),
        s(CLOSING, &[(0, 0.5), (4, 0.5)]),
    ],
    // picking_objects: reach (or hesitate), move, place or put down.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.7), (0, 0.3)]),
        s(MOVING, &[(3, 0.6), (0, 0.4)]),
        s(PLACING, &[(1, 0.6), (0, 0.4)]),
    ],
    // cleaning_objects: reach the cloth, move, clean, place or close.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.6), (3, 0.4)]),
        s(MOVING, &[(4, 0.7), (5, 0.3)]),
        s(OPENING, &[(6, 1.0)]),
        s(CLEANING, &[(5, 0.5), (2, 0.3), (7, 0.2)]),
        s(PLACING, &[(0, 0.5), (6, 0.5)]),
        s(REACHING, &[(2, 0.7), (4, 0.3)]),
        s(CLOSING, &[(0, 0.6), (6, 0.4)]),
    ],
    // taking_food: open the fridge or move the food; place; close.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.5), (3, 0.5)]),
        s(OPENING, &[(4, 1.0)]),
        s(MOVING, &[(5, 0.6), (6, 0.4)]),
        s(REACHING, &[(3, 1.0)]),
        s(PLACING, &[(6, 0.5), (0, 0.5)]),
        s(CLOSING, &[(0, 0.7), (4, 0.3)]),
    ],
    // arranging_objects: reach, move or slide into place, with re-grasps and pauses.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.8), (3, 0.2)]),
        s(MOVING, &[(3, 0.6), (1, 0.2), (0, 0.2)]),
        s(PLACING, &[(1, 0.6), (0, 0.4)]),
    ],
    // having_meal: eat and drink in any order, move and place the cup.
    &[
        s(NULL, &[(1, 1.0)]),
        s(REACHING, &[(2, 0.4), (3, 0.4), (4, 0.2)]),
        s(EATING, &[(1, 0.5), (5, 0.3), (3, 0.2)]),
        s(DRINKING, &[(6, 0.5), (1, 0.3), (2, 0.2)]),
        s(MOVING, &[(2, 0.5), (6, 0.5)]),
        s(NULL, &[(1, 1.0)]),
        s(PLACING, &[(1, 0.5), (5, 0.5)]),
    ],
];

/// Segment duration range in steps, per sub-activity (at 5 Hz: 0.4 to 1.2 s).
const DURATIONS: [(usize, usize); 10] = [
    (2, 4), // reaching
    (2, 5), // moving
    (3, 6), // pouring
    (3, 6), // eating
    (3, 6), // drinking
    (2, 5), // opening
    (2, 4), // placing
    (2, 4), // closing
    (2, 6), // null
    (3, 6), // cleaning
];

/// Configuration of [`cad120_like`].
#[derive(Clone, Debug, PartialEq)]
pub struct Cad120LikeConfig {
    /// Seed of every random draw (default 0).
    pub seed: u64,
    /// Number of subjects, the sequence groups `subject1` .. (default 4).
    pub subjects: usize,
    /// Sequences per subject and activity (default 3); there are 10 activities.
    pub repetitions: usize,
    /// Shortest sequence in steps (default 15).
    pub min_steps: usize,
    /// Longest sequence in steps (default 40).
    pub max_steps: usize,
    /// Features per step, named `f0` .. (default 32).
    pub num_features: usize,
    /// Recorded step rate in Hz (default 5). Segment durations are in steps (see the generator docs), so this only
    /// labels the data.
    pub rate_hz: f32,
    /// Standard deviation of the per-step, per-feature Gaussian noise (default 1.5; the label prototypes have unit
    /// variance per feature).
    pub noise: f32,
    /// Standard deviation of each subject's fixed per-feature offset (default 0.3).
    pub subject_offset: f32,
    /// How many final steps of a segment drift toward the next sub-activity's prototype (default 2).
    pub drift_steps: usize,
    /// The next prototype's weight in the mean of a segment's last step (default 0.4; below 0.5 the current
    /// sub-activity still dominates).
    pub drift_weight: f32,
}

impl Default for Cad120LikeConfig {
    fn default() -> Self {
        Cad120LikeConfig {
            seed: 0,
            subjects: 4,
            repetitions: 3,
            min_steps: 15,
            max_steps: 40,
            num_features: 32,
            rate_hz: 5.0,
            noise: 1.5,
            subject_offset: 0.3,
            drift_steps: 2,
            drift_weight: 0.4,
        }
    }
}

/// A scripted segment: sub-activity and duration in steps.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Scripted {
    label: u16,
    /// Steps in the sequence (the last segment may be cut short).
    steps: usize,
    /// Steps the segment would have had uncut: the drift toward the next segment follows the uncut length, so a cut
    /// segment does not pretend to end.
    full: usize,
}

/// Uniform integer in `lo..=hi` (the bounds in either order).
fn between(rng: &mut Rng, lo: usize, hi: usize) -> usize {
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    lo + rng.below(hi - lo + 1)
}

/// The index drawn from a discrete distribution given as `(index, probability)` pairs.
fn choose(rng: &mut Rng, options: &[(usize, f32)]) -> usize {
    let total: f32 = options.iter().map(|o| o.1).sum();
    let mut u = rng.next_f32() * total;
    for &(i, p) in options {
        if u < p {
            return i;
        }
        u -= p;
    }
    options[options.len() - 1].0
}

/// Runs an activity script until `steps` steps are covered; the last segment is cut to fit. Also returns the
/// sub-activity that would come next, so the last steps can drift toward it like every other segment.
fn run_script(script: &[State], steps: usize, rng: &mut Rng) -> (Vec<Scripted>, u16) {
    let mut segments = Vec::new();
    let mut state = 0;
    let mut covered = 0;
    loop {
        let label = script[state].label;
        let (lo, hi) = DURATIONS[usize::from(label)];
        let len = between(rng, lo, hi);
        state = choose(rng, script[state].next);
        let take = len.min(steps - covered);
        segments.push(Scripted { label, steps: take, full: len });
        covered += take;
        if covered == steps {
            return (segments, script[state].label);
        }
    }
}

/// A standard normal draw as `f32`, scaled.
fn gauss(rng: &mut Rng, sd: f32) -> f32 {
    (rng.normal() * f64::from(sd)) as f32
}

/// The fixed per-sub-activity mean vectors of [`cad120_like`] (standard normal per feature).
fn prototypes(root: &Rng, num_features: usize) -> Vec<Vec<f32>> {
    let mut rng = root.fork(1);
    (0..SUB_ACTIVITIES.len()).map(|_| (0..num_features).map(|_| gauss(&mut rng, 1.0)).collect()).collect()
}

/// A CAD-120-like data set of sub-activity sequences with multi-modal futures.
///
/// There is one sequence per subject, activity ([`ACTIVITIES`]) and repetition, ordered that way, with id
/// `subject<k>_<activity>_<r>` and group `subject<k>` (`k`, `r` from 1). The labels are [`SUB_ACTIVITIES`].
///
/// Labels: each activity is a stochastic grammar over sub-activities (an automaton whose states perform a
/// sub-activity and branch with probabilities like 0.5/0.3/0.2, see the source), run from its start state, usually a
/// leading `null`. Segment durations are uniform in a per-sub-activity range of 2 to 6 steps. A sequence's length
/// is uniform in `min_steps..=max_steps`; the segment in progress at the end is cut.
///
/// Features: each sub-activity has a fixed prototype vector (standard normal per feature) and each subject a fixed
/// offset (normal, `subject_offset`). A step's mean is its sub-activity's prototype plus the subject's offset, except
/// that over the last `drift_steps` steps of a segment the mean moves linearly toward the next sub-activity's
/// prototype, the cue that makes transitions anticipable: on the `d`-th step from the segment's end (`d = 1` on
/// the last) the next prototype's weight is `drift_weight * (drift_steps + 1 - d) / drift_steps`, 0.2 then 0.4 with
/// the defaults. Independent Gaussian noise of sd `noise` is added to every value.
/// With the defaults the current label is well but not perfectly recognisable from a single step (a nearest-prototype
/// classifier gets about 85 % of single steps right).
pub fn cad120_like(cfg: &Cad120LikeConfig) -> Dataset {
    let root = Rng::new(cfg.seed);
    let f = cfg.num_features;
    let prototypes = prototypes(&root, f);
    let min_steps = cfg.min_steps.min(cfg.max_steps).max(1);
    let max_steps = cfg.max_steps.max(min_steps);
    let drift = cfg.drift_steps;
    let mut sequences = Vec::with_capacity(cfg.subjects * ACTIVITIES.len() * cfg.repetitions);
    for subject in 0..cfg.subjects {
        let mut offset_rng = root.fork(0x100 + subject as u64);
        let offset: Vec<f32> = (0..f).map(|_| gauss(&mut offset_rng, cfg.subject_offset)).collect();
        for (activity, script) in SCRIPTS.iter().enumerate() {
            for rep in 0..cfg.repetitions {
                let index = (subject * ACTIVITIES.len() + activity) * cfg.repetitions + rep;
                let mut rng = root.fork(0x1_0000 + index as u64);
                let steps = between(&mut rng, min_steps, max_steps);
                let (segments, after) = run_script(script, steps, &mut rng);
                let mut seq = Sequence {
                    id: format!("subject{}_{}_{}", subject + 1, ACTIVITIES[activity], rep + 1),
                    group: Some(format!("subject{}", subject + 1)),
                    features: Vec::with_capacity(steps * f),
                    labels: Vec::with_capacity(steps),
                    observed: None,
                };
                for (k, seg) in segments.iter().enumerate() {
                    let next = segments.get(k + 1).map_or(after, |n| n.label);
                    let (cur, nxt) = (&prototypes[usize::from(seg.label)], &prototypes[usize::from(next)]);
                    for i in 0..seg.steps {
                        let remaining = seg.full - i; // 1 on the segment's (uncut) last step
                        let w = if remaining <= drift {
                            cfg.drift_weight * (drift + 1 - remaining) as f32 / drift as f32
                        } else {
                            0.0
                        };
                        for j in 0..f {
                            let mean = (1.0 - w) * cur[j] + w * nxt[j] + offset[j];
                            seq.features.push(mean + gauss(&mut rng, cfg.noise));
                        }
                        seq.labels.push(seg.label);
                    }
                }
                sequences.push(seq);
            }
        }
    }
    Dataset {
        name: "cad120-like".into(),
        step: Step::frames(cfg.rate_hz),
        feature_names: (0..f).map(|j| format!("f{j}")).collect(),
        label_names: SUB_ACTIVITIES.iter().map(|s| s.to_string()).collect(),
        sequences,
    }
}

/// Configuration of [`cad120_pose_like`].
#[derive(Clone, Debug, PartialEq)]
pub struct Cad120PoseLikeConfig {
    /// Seed of every random draw (default 0).
    pub seed: u64,
    /// Number of subjects, `Subject1` .. (default 4).
    pub subjects: usize,
    /// Videos per subject and activity (default 1).
    pub repetitions: usize,
    /// Shortest video in 5 Hz steps (default 15).
    pub min_steps: usize,
    /// Longest video in 5 Hz steps (default 40).
    pub max_steps: usize,
    /// Recorded frames per step (default 6: 30 Hz recordings of 5 Hz steps).
    pub frames_per_step: usize,
    /// Standard deviation of the joint position noise in mm (default 8).
    pub noise_mm: f64,
}

impl Default for Cad120PoseLikeConfig {
    fn default() -> Self {
        Cad120PoseLikeConfig {
            seed: 0,
            subjects: 4,
            repetitions: 1,
            min_steps: 15,
            max_steps: 40,
            frames_per_step: 6,
            noise_mm: 8.0,
        }
    }
}

/// Objects named in `activityLabel.txt`, per activity.
const OBJECTS: [&[&str]; 10] = [
    &["bowl", "milk", "box"],
    &["medcinebox", "cup"],
    &["plate", "plate", "plate"],
    &["bowl", "bowl", "bowl"],
    &["microwave", "bowl"],
    &["box", "cup"],
    &["microwave", "cloth"],
    &["box", "bowl"],
    &["plate", "cup", "bowl"],
    &["cup", "bowl"],
];

/// The rest skeleton in mm relative to the torso (Kinect axes: x right, y up, z away from the camera), in [`JOINTS`]
/// order.
const REST_POSE: [[f64; 3]; 15] = [
    [0.0, 450.0, 0.0],
    [0.0, 300.0, 0.0],
    [0.0, 0.0, 0.0],
    [-180.0, 280.0, 0.0],
    [-230.0, 20.0, 0.0],
    [180.0, 280.0, 0.0],
    [230.0, 20.0, 0.0],
    [-100.0, -200.0, 0.0],
    [-110.0, -600.0, 0.0],
    [100.0, -200.0, 0.0],
    [110.0, -600.0, 0.0],
    [-230.0, -230.0, 0.0],
    [230.0, -230.0, 0.0],
    [-120.0, -1000.0, 0.0],
    [120.0, -1000.0, 0.0],
];
const L_ELBOW: usize = 4;
const R_ELBOW: usize = 6;
const L_HAND: usize = 11;
const R_HAND: usize = 12;

/// Rounds to a multiple of `10^-decimals` (files carry few decimals, and the printed value then reads back exactly).
fn round_to(v: f64, decimals: i32) -> f64 {
    let scale = libm::pow(10.0, f64::from(decimals));
    libm::round(v * scale) / scale
}

/// CAD-120-like videos as skeleton recordings, in the units and layout of the real files, for exercising
/// [`crate::data::cad120::load_cad120_skeleton`] end to end (write them with
/// [`crate::data::cad120::write_cad120_skeleton`]).
///
/// The sub-activity sequences come from the same activity grammars as [`cad120_like`] (one video per subject,
/// activity and repetition; ids are ten digits from `1100000000`). Each 5 Hz step is `frames_per_step` recorded
/// frames. Each sub-activity has a fixed random target for each hand relative to the torso (`null` is the rest
/// pose); the hands approach the current target with a time constant of about five frames, the elbows follow the
/// hands, the body sways slowly, and every joint gets Gaussian noise (`noise_mm`). Subjects differ in size and
/// where they stand. Positions are rounded to 0.01 mm and orientations (a slow yaw) to 4 decimals. The skeleton
/// rows start at frame 1; the first labelled segment starts 0 to 3 frames later, and segments are contiguous.
pub fn cad120_pose_like(cfg: &Cad120PoseLikeConfig) -> Vec<Cad120Video> {
    let root = Rng::new(cfg.seed);
    let fps = cfg.frames_per_step.max(1);
    let min_steps = cfg.min_steps.min(cfg.max_steps).max(1);
    let max_steps = cfg.max_steps.max(min_steps);
    let mut target_rng = root.fork(2);
    // Per sub-activity: (right hand, left hand) offsets from their rest positions, mm.
    let targets: Vec<([f64; 3], [f64; 3])> = (0..SUB_ACTIVITIES.len())
        .map(|label| {
            let mut r = || target_rng.next_f64();
            let right = [r() * 300.0 - 80.0, r() * 500.0 - 150.0, -(r() * 350.0 + 150.0)];
            let left = [r() * 200.0 - 50.0, r() * 300.0 - 100.0, -(r() * 250.0)];
            if label == usize::from(NULL) { ([0.0; 3], [0.0; 3]) } else { (right, left) }
        })
        .collect();
    let mut videos = Vec::new();
    for subject in 0..cfg.subjects {
        let mut body_rng = root.fork(0x100 + subject as u64);
        let size = 0.9 + 0.2 * body_rng.next_f64();
        let stand = [
            body_rng.next_f64() * 400.0 - 200.0,
            body_rng.next_f64() * 200.0 - 100.0,
            2300.0 + body_rng.next_f64() * 500.0,
        ];
        for (activity, script) in SCRIPTS.iter().enumerate() {
            for rep in 0..cfg.repetitions {
                let index = (subject * ACTIVITIES.len() + activity) * cfg.repetitions + rep;
                let mut rng = root.fork(0x2_0000 + index as u64);
                let steps = between(&mut rng, min_steps, max_steps);
                let (script_segments, _) = run_script(script, steps, &mut rng);
                let lead_in = rng.below(4) as u64;
                let mut segments = Vec::with_capacity(script_segments.len());
                let mut start = 1 + lead_in;
                for seg in &script_segments {
                    let end = start + (seg.steps * fps) as u64 - 1;
                    segments.push(Cad120Segment { start, end, label: seg.label });
                    start = end + 1;
                }
                let frames = lead_in as usize + steps * fps;
                let rest: Vec<[f64; 3]> = REST_POSE.iter().map(|p| p.map(|v| v * size)).collect();
                let (mut right, mut left) = (rest[R_HAND], rest[L_HAND]);
                let mut positions = Vec::with_capacity(frames);
                let mut orientations = Vec::with_capacity(frames);
                for t in 0..frames {
                    let frame = 1 + t as u64;
                    let label = segments.iter().find(|s| s.start <= frame && frame <= s.end).map_or(NULL, |s| s.label);
                    let (dr, dl) = targets[usize::from(label)];
                    for c in 0..3 {
                        right[c] += 0.2 * (rest[R_HAND][c] + dr[c] * size - right[c]);
                        left[c] += 0.2 * (rest[L_HAND][c] + dl[c] * size - left[c]);
                    }
                    let phase = 2.0 * core::f64::consts::PI * t as f64;
                    let torso = [
                        stand[0] + 15.0 * libm::sin(phase / 90.0),
                        stand[1],
                        stand[2] + 10.0 * libm::sin(phase / 150.0),
                    ];
                    let mut pose = [[0.0; 3]; 15];
                    for (j, p) in pose.iter_mut().enumerate() {
                        let local = match j {
                            R_HAND => right,
                            L_HAND => left,
                            // Elbows halfway between shoulder and hand, pushed out and down.
                            R_ELBOW => [0, 1, 2].map(|c| (rest[5][c] + right[c]) / 2.0 + [60.0, -60.0, 30.0][c] * size),
                            L_ELBOW => [0, 1, 2].map(|c| (rest[3][c] + left[c]) / 2.0 + [-60.0, -60.0, 30.0][c] * size),
                            _ => rest[j],
                        };
                        *p = [0, 1, 2].map(|c| round_to(torso[c] + local[c] + cfg.noise_mm * rng.normal(), 2));
                    }
                    positions.push(pose);
                    let yaw = 0.1 * libm::sin(phase / 120.0);
                    let mut ori = [[0.0; 9]; ORIENTED_JOINTS];
                    for (j, o) in ori.iter_mut().enumerate() {
                        let (sn, cs) = (libm::sin(yaw + 0.02 * j as f64), libm::cos(yaw + 0.02 * j as f64));
                        *o = [cs, 0.0, sn, 0.0, 1.0, 0.0, -sn, 0.0, cs].map(|v| round_to(v, 4));
                    }
                    orientations.push(ori);
                }
                videos.push(Cad120Video {
                    id: format!("{:010}", 1_100_000_000 + index),
                    activity: ACTIVITIES[activity].to_string(),
                    subject: format!("Subject{}", subject + 1),
                    objects: OBJECTS[activity].iter().map(|o| o.to_string()).collect(),
                    first_frame: 1,
                    positions,
                    orientations,
                    segments,
                });
            }
        }
    }
    debug_assert!(videos.iter().all(|v| v.positions.iter().all(|p| p.len() == JOINTS.len())));
    videos
}

/// Configuration of [`acticipate_like`]. Frame counts are at `rate_hz`.
#[derive(Clone, Debug, PartialEq)]
pub struct ActicipateLikeConfig {
    /// Seed of every random draw (default 0).
    pub seed: u64,
    /// Number of trials (default 120).
    pub trials: usize,
    /// Number of subjects, the trial groups `subject1` .. (default 8).
    pub subjects: usize,
    /// Frame rate in Hz (default 120).
    pub rate_hz: f32,
    /// Trial length range in frames (default 200..=240, about 1.8 s).
    pub frames: (usize, usize),
    /// Movement onset range in frames: the hand starts toward the target at a frame uniform in this range
    /// (default 40..=80). Raised to at least `gaze_lead_frames`.
    pub onset: (usize, usize),
    /// How many frames the gaze shift starts before the hand movement (default 11, about 92 ms at 120 Hz).
    pub gaze_lead_frames: usize,
    /// Duration range of the reach in frames (default 72..=96, 0.6 to 0.8 s).
    pub reach_frames: (usize, usize),
    /// Duration of the gaze shift in frames; 0 (the default) gives it the trial's reach duration, so that the gaze
    /// follows the hand's time course shifted `gaze_lead_frames` earlier (see [`acticipate_like_with_truth`]).
    pub gaze_shift_frames: usize,
    /// Standard deviation of the joint position noise in metres (default 0.004); head angles get the same number in
    /// radians.
    pub joint_noise: f32,
    /// Standard deviation of the gaze angle noise in radians (default 0.004, about 0.23 degrees: the noise of the
    /// head angles). With it, and the default gaze time course, the gaze tells the actions apart after its onset as
    /// well as the body does after the hand onset, so the decision lead a recogniser measures is the planted lead;
    /// see [`acticipate_like_with_truth`].
    pub gaze_noise: f32,
}

impl Default for ActicipateLikeConfig {
    fn default() -> Self {
        ActicipateLikeConfig {
            seed: 0,
            trials: 120,
            subjects: 8,
            rate_hz: 120.0,
            frames: (200, 240),
            onset: (40, 80),
            gaze_lead_frames: 11,
            reach_frames: (72, 96),
            gaze_shift_frames: 0,
            joint_noise: 0.004,
            gaze_noise: 0.004,
        }
    }
}

/// What [`acticipate_like_with_truth`] planted in one trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrialTruth {
    /// The action id (into [`ACTIONS`]).
    pub action: u16,
    /// Subject index (0-based; the group is `subject<subject + 1>`).
    pub subject: usize,
    /// The last frame at which the gaze is at rest; it departs from frame `gaze_onset + 1` on.
    pub gaze_onset: usize,
    /// The last frame at which the hand (and the rest of the body) is at rest; it departs from `hand_onset + 1` on.
    /// Always `gaze_onset + gaze_lead_frames`.
    pub hand_onset: usize,
    /// Duration of the reach in frames.
    pub reach_frames: usize,
}

/// Minimum-jerk position profile: 0 at `tau <= 0`, 1 at `tau >= 1`, zero velocity and acceleration at both ends.
fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

type Vec3 = [f64; 3];

fn lerp3(a: Vec3, b: Vec3, s: f64) -> Vec3 {
    [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s, a[2] + (b[2] - a[2]) * s]
}

/// Yaw (to the right of straight ahead) and pitch (up) of the direction from `eye` to `p`, in radians.
fn angles(eye: Vec3, p: Vec3) -> (f64, f64) {
    let (dx, dy, dz) = (p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]);
    (libm::atan2(dx, dy), libm::atan2(dz, libm::sqrt(dx * dx + dy * dy)))
}

// Scene geometry in metres: x to the actor's right, y forward, z up; the actor stands at the origin.
const HEAD: Vec3 = [0.0, 0.0, 1.62];
const SHOULDER: Vec3 = [0.18, 0.0, 1.40];
const ELBOW: Vec3 = [0.24, 0.08, 1.12];
/// The right wrist at rest, holding the object in front of the body.
const WRIST: Vec3 = [0.12, 0.32, 1.00];
/// Hand targets: three places on the table, then three receivers' hands (farther and higher).
const HAND_TARGETS: [Vec3; 6] = [
    [-0.35, 0.50, 0.80],
    [0.00, 0.55, 0.80],
    [0.35, 0.50, 0.80],
    [-0.40, 0.80, 1.05],
    [0.00, 0.85, 1.05],
    [0.40, 0.80, 1.05],
];
/// Gaze targets: the place itself, or the receiver's face.
const GAZE_TARGETS: [Vec3; 6] = [
    [-0.35, 0.50, 0.80],
    [0.00, 0.55, 0.80],
    [0.35, 0.50, 0.80],
    [-0.60, 1.30, 1.60],
    [0.00, 1.35, 1.60],
    [0.60, 1.30, 1.60],
];
/// Fraction of the gaze direction change the head follows.
const HEAD_FOLLOW: f64 = 0.4;

/// One trial's geometry, from which [`Scene::frame`] computes the noise-free features of a frame.
struct Scene {
    head: Vec3,
    shoulder: Vec3,
    elbow: Vec3,
    /// The wrist at rest.
    wrist: Vec3,
    hand_target: Vec3,
    /// Gaze yaw and pitch at rest (toward the wrist) and on the target.
    rest_gaze: (f64, f64),
    target_gaze: (f64, f64),
    /// Height of the lift common to every action.
    lift: f64,
}

impl Scene {
    /// The noise-free body (11) and gaze (3) features at reach phase `tau_hand` (0 at the hand onset, 1 at the end of
    /// the reach; clamped) and gaze shift progress `s_gaze` (0 at rest, 1 on the target).
    fn frame(&self, tau_hand: f64, s_gaze: f64) -> ([f64; 11], [f64; 3]) {
        let (wrist, elbow, shoulder) = (self.wrist, self.elbow, self.shoulder);
        let (rest_gaze, target_gaze) = (self.rest_gaze, self.target_gaze);
        let s_hand = min_jerk(tau_hand);
        let mut w = lerp3(wrist, self.hand_target, s_hand);
        // A lift common to every action: 0 at rest and on arrival, smooth at both ends.
        let tau = tau_hand.clamp(0.0, 1.0);
        w[2] += self.lift * 0.5 * (1.0 - libm::cos(2.0 * core::f64::consts::PI * tau));
        let moved = [w[0] - wrist[0], w[1] - wrist[1], w[2] - wrist[2]];
        let e = [elbow[0] + 0.55 * moved[0], elbow[1] + 0.55 * moved[1], elbow[2] + 0.55 * moved[2]];
        let sh = [shoulder[0] + 0.15 * moved[0], shoulder[1] + 0.15 * moved[1], shoulder[2] + 0.15 * moved[2]];
        let head_yaw = HEAD_FOLLOW * (target_gaze.0 - rest_gaze.0) * s_hand;
        let head_pitch = HEAD_FOLLOW * (target_gaze.1 - rest_gaze.1) * s_hand;
        let gaze = (
            rest_gaze.0 + (target_gaze.0 - rest_gaze.0) * s_gaze,
            rest_gaze.1 + (target_gaze.1 - rest_gaze.1) * s_gaze,
        );
        let hand_dir = angles(self.head, w);
        let gaze_hand = libm::sqrt((gaze.0 - hand_dir.0).powi(2) + (gaze.1 - hand_dir.1).powi(2));
        ([w[0], w[1], w[2], e[0], e[1], e[2], sh[0], sh[1], sh[2], head_yaw, head_pitch], [gaze.0, gaze.1, gaze_hand])
    }
}

/// The feature names of [`acticipate_like`]: 11 body features, then 3 gaze features.
const ACTICIPATE_FEATURES: [&str; 14] = [
    "joint_wrist_x",
    "joint_wrist_y",
    "joint_wrist_z",
    "joint_elbow_x",
    "joint_elbow_y",
    "joint_elbow_z",
    "joint_shoulder_x",
    "joint_shoulder_y",
    "joint_shoulder_z",
    "joint_head_yaw",
    "joint_head_pitch",
    "gaze_x",
    "gaze_y",
    "gaze_hand_dist",
];

/// An ACTICIPATE-like data set; see [`acticipate_like_with_truth`].
pub fn acticipate_like(cfg: &ActicipateLikeConfig) -> Dataset {
    acticipate_like_with_truth(cfg).0
}

/// An ACTICIPATE-like data set and, per trial, the planted onsets.
///
/// Trial `i` (id `trial<i>`, from 0, zero-padded to 3 digits) performs action `i mod 6` of [`ACTIONS`], and every
/// frame is labelled with it; the subjects take consecutive blocks of trials (trial `i` is by subject
/// `i * subjects / trials`, group `subject<k>` with `k` from 1), so both are balanced when the counts divide. Lengths
/// are uniform in `frames`.
///
/// Features, in metres and radians, from an actor at the origin facing +y (x right, z up): the right wrist, elbow
/// and shoulder positions (`joint_wrist_x/y/z`, `joint_elbow_*`, `joint_shoulder_*`), head yaw and pitch
/// (`joint_head_yaw/pitch`), the gaze direction's yaw and pitch (`gaze_x`, `gaze_y`) and the angle between the gaze
/// and the direction to the wrist (`gaze_hand_dist`).
///
/// How the lead is planted, exactly: the hand onset `h` is uniform in `onset` and the gaze onset is
/// `g = h - gaze_lead_frames`. Up to and including frame `g` the gaze points at the held object (the wrist's rest
/// position); from `g` it turns to the action's gaze target (the place on the table, or the receiver's face) along a
/// minimum-jerk profile over `gaze_shift_frames` frames (by default the trial's reach duration), so its noise-free
/// value first differs from rest at frame `g + 1`. Likewise the wrist moves from its rest position to the action's hand target along a minimum-jerk
/// profile over the trial's reach duration starting at frame `h` (plus a lift of the object that is the same for
/// every action), and the elbow, shoulder and head (which turns 40 % of the way toward the gaze target) move
/// with it from `h`. The noise-free lead between first departures is therefore exactly `gaze_lead_frames`. The
/// minimum-jerk start makes early hand motion small against the noise, so the direction is discernible only
/// gradually. The gaze follows the same time course by default, so what a recogniser can read from it becomes
/// available exactly `gaze_lead_frames` earlier than the same information in the hand: a fast gaze shift (a few
/// frames) would be read almost at once while the reach is read only about 15 frames after its onset, and the
/// decision lead would then exceed the planted onset lead by that difference. Targets are jittered per trial (2 cm,
/// about 1 degree) and scaled by a per-subject body size (0.9 to 1.1); Gaussian noise (`joint_noise`, `gaze_noise`)
/// is added to every frame.
///
/// The same time course is not enough: the groups must also carry the same information along it. The body has 11
/// features (the wrist, the elbow and shoulder moving with it, and the head turning toward the gaze target), the
/// gaze 3. For an ideal observer of the noise-free trajectories (each action against its nearest other action,
/// separation in noise standard deviations accumulated since the cue's onset), a gaze noise of 0.008 rad makes the
/// gaze separate the actions 2 to 3 frames later after its onset than the body after the hand onset, and intention
/// models trained to convergence read it 3.2 frames later on average (data seeds 0 to 2), so the measured lead
/// falls short of the planted one by that much. The default 0.004 rad, the head angles' noise, brings the ideal
/// observer's gaze within a frame of the body (half a frame earlier) and the trained models' within one (half a
/// frame later); the test `the_gaze_tells_the_actions_apart_as_soon_after_its_onset_as_the_body_after_its_own`
/// computes the ideal observer.
pub fn acticipate_like_with_truth(cfg: &ActicipateLikeConfig) -> (Dataset, Vec<TrialTruth>) {
    let root = Rng::new(cfg.seed);
    let subjects = cfg.subjects.max(1);
    let lead = cfg.gaze_lead_frames;
    let onset = (cfg.onset.0.min(cfg.onset.1).max(lead), cfg.onset.0.max(cfg.onset.1).max(lead));
    let reach = (cfg.reach_frames.0.min(cfg.reach_frames.1).max(1), cfg.reach_frames.0.max(cfg.reach_frames.1).max(1));
    let sizes: Vec<f64> = (0..subjects).map(|k| 0.9 + 0.2 * root.fork(0x100 + k as u64).next_f64()).collect();
    let f = ACTICIPATE_FEATURES.len();
    let mut sequences = Vec::with_capacity(cfg.trials);
    let mut truths = Vec::with_capacity(cfg.trials);
    for i in 0..cfg.trials {
        let mut rng = root.fork(0x1_0000 + i as u64);
        let subject = i * subjects / cfg.trials;
        let action = i % ACTIONS.len();
        let size = sizes[subject];
        let scale = |p: Vec3| p.map(|v| v * size);
        let jitter = |rng: &mut Rng, p: Vec3| p.map(|v| v + 0.02 * rng.normal());
        let (head, shoulder, elbow, wrist) = (scale(HEAD), scale(SHOULDER), scale(ELBOW), scale(WRIST));
        let hand_target = jitter(&mut rng, scale(HAND_TARGETS[action]));
        let gaze_target = jitter(&mut rng, scale(GAZE_TARGETS[action]));
        let hand_onset = between(&mut rng, onset.0, onset.1);
        let gaze_onset = hand_onset - lead;
        let reach_frames = between(&mut rng, reach.0, reach.1);
        let shift = if cfg.gaze_shift_frames == 0 { reach_frames } else { cfg.gaze_shift_frames } as f64;
        // Make room for the whole reach even if the configured lengths are too short for it.
        let len = between(&mut rng, cfg.frames.0, cfg.frames.1).max(hand_onset + reach_frames + 1);
        let rest_gaze = angles(head, wrist);
        let target_gaze = angles(head, gaze_target);
        let lift = 0.05 * size;
        let mut seq = Sequence {
            id: format!("trial{i:03}"),
            group: Some(format!("subject{}", subject + 1)),
            features: Vec::with_capacity(len * f),
            labels: vec![action as u16; len],
            observed: None,
        };
        let scene = Scene { head, shoulder, elbow, wrist, hand_target, rest_gaze, target_gaze, lift };
        let jn = f64::from(cfg.joint_noise);
        let gn = f64::from(cfg.gaze_noise);
        for t in 0..len {
            let tau_hand = (t as f64 - hand_onset as f64) / reach_frames as f64;
            let s_gaze = min_jerk((t as f64 - gaze_onset as f64) / shift);
            let (body, gaze) = scene.frame(tau_hand, s_gaze);
            for v in body {
                seq.features.push((v + jn * rng.normal()) as f32);
            }
            for v in gaze {
                seq.features.push((v + gn * rng.normal()) as f32);
            }
        }
        sequences.push(seq);
        truths.push(TrialTruth { action: action as u16, subject, gaze_onset, hand_onset, reach_frames });
    }
    let ds = Dataset {
        name: "acticipate-like".into(),
        step: Step::frames(cfg.rate_hz),
        feature_names: ACTICIPATE_FEATURES.iter().map(|s| s.to_string()).collect(),
        label_names: ACTIONS.iter().map(|s| s.to_string()).collect(),
        sequences,
    };
    (ds, truths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::csv::{CsvOptions, read_csv, write_csv};
    use crate::data::fsutil::TempDir;
    use std::collections::BTreeMap;

    #[test]
    fn scripts_are_well_formed() {
        for (a, script) in SCRIPTS.iter().enumerate() {
            for (i, state) in script.iter().enumerate() {
                let total: f32 = state.next.iter().map(|n| n.1).sum();
                assert!((total - 1.0).abs() < 1e-6, "{} state {i} sums to {total}", ACTIVITIES[a]);
                for &(n, p) in state.next {
                    assert!(n < script.len() && p > 0.0, "{} state {i}", ACTIVITIES[a]);
                    assert_ne!(script[n].label, state.label, "{} state {i} repeats its label", ACTIVITIES[a]);
                }
            }
        }
    }

    #[test]
    fn min_jerk_profile_values() {
        assert_eq!(min_jerk(-1.0), 0.0);
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(0.5), 0.5);
        assert_eq!(min_jerk(1.0), 1.0);
        assert_eq!(min_jerk(2.0), 1.0);
        // 0.1^3 (10 - 1.5 + 0.06) = 0.00856
        assert!((min_jerk(0.1) - 0.00856).abs() < 1e-15);
    }

    #[test]
    fn cad120_like_structure() {
        let ds = cad120_like(&Cad120LikeConfig::default());
        ds.validate().unwrap();
        assert_eq!(ds.name, "cad120-like");
        assert_eq!(ds.step, Step::frames(5.0));
        assert_eq!(ds.sequences.len(), 120);
        assert_eq!(ds.num_features(), 32);
        assert_eq!((ds.feature_names[0].as_str(), ds.feature_names[31].as_str()), ("f0", "f31"));
        assert_eq!(ds.label_names, SUB_ACTIVITIES);
        assert_eq!(ds.groups(), ["subject1", "subject2", "subject3", "subject4"]);
        assert_eq!(ds.sequences[0].id, "subject1_making_cereal_1");
        assert_eq!(ds.sequences[119].id, "subject4_having_meal_3");
        assert!(ds.sequences.iter().all(|s| (15..=40).contains(&s.len())));
        let mut used = [0usize; 10];
        for s in &ds.sequences {
            for &l in &s.labels {
                used[usize::from(l)] += 1;
            }
        }
        assert!(used.iter().all(|&n| n > 0), "every sub-activity occurs: {used:?}");
        // Four subjects and k = 4 give one subject per fold.
        let folds = ds.folds(4, 0).unwrap();
        assert!(folds.iter().all(|f| f.len() == 30));
        // Every segment but a cut last one lasts 2 to 6 steps.
        for s in &ds.sequences {
            let mut runs = Vec::new();
            let mut start = 0;
            for t in 1..=s.len() {
                if t == s.len() || s.labels[t] != s.labels[start] {
                    runs.push(t - start);
                    start = t;
                }
            }
            let (last, whole) = runs.split_last().unwrap();
            assert!(whole.iter().all(|r| (2..=6).contains(r)), "{}: {runs:?}", s.id);
            assert!((1..=6).contains(last));
        }
    }

    #[test]
    fn cad120_like_is_deterministic_per_seed() {
        let a = cad120_like(&Cad120LikeConfig::default());
        let b = cad120_like(&Cad120LikeConfig::default());
        assert_eq!(a, b);
        let bits =
            |d: &Dataset| d.sequences.iter().flat_map(|s| s.features.iter().map(|v| v.to_bits())).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        let c = cad120_like(&Cad120LikeConfig { seed: 1, ..Cad120LikeConfig::default() });
        assert_ne!(a.sequences[0].features, c.sequences[0].features);
        assert_ne!(
            a.sequences.iter().map(|s| s.labels.clone()).collect::<Vec<_>>(),
            c.sequences.iter().map(|s| s.labels.clone()).collect::<Vec<_>>()
        );
    }

    /// Empirical distribution of the next segment's sub-activity after each sub-activity, over the whole data set.
    fn successor_counts(ds: &Dataset) -> BTreeMap<u16, BTreeMap<u16, usize>> {
        let mut counts: BTreeMap<u16, BTreeMap<u16, usize>> = BTreeMap::new();
        for s in &ds.sequences {
            for w in s.labels.windows(2) {
                if w[0] != w[1] {
                    *counts.entry(w[0]).or_default().entry(w[1]).or_default() += 1;
                }
            }
        }
        counts
    }

    #[test]
    fn cad120_like_futures_are_multimodal() {
        let ds = cad120_like(&Cad120LikeConfig::default());
        let counts = successor_counts(&ds);
        // Sub-activities after which at least two different sub-activities each follow at least 15 % of the time.
        let branching: Vec<&str> = counts
            .iter()
            .filter(|(_, next)| {
                let total: usize = next.values().sum();
                next.values().filter(|&&n| n as f64 >= 0.15 * total as f64).count() >= 2 && total >= 10
            })
            .map(|(&l, _)| SUB_ACTIVITIES[usize::from(l)])
            .collect();
        for label in ["reaching", "placing"] {
            assert!(branching.contains(&label), "{label} should branch: {counts:?}");
        }
        // Even the most predictable frequent transition, reaching -> moving, leaves over a quarter to the others.
        let reaching = &counts[&REACHING];
        let total: usize = reaching.values().sum();
        assert!(reaching[&MOVING] as f64 <= 0.75 * total as f64, "{reaching:?}");
    }

    /// Share of steps whose label is that of the nearest class mean (means estimated from the data itself).
    fn nearest_mean_accuracy(ds: &Dataset) -> f64 {
        let f = ds.num_features();
        let k = ds.label_names.len();
        let mut sums = vec![vec![0.0f64; f]; k];
        let mut counts = vec![0usize; k];
        for s in &ds.sequences {
            for (t, &l) in s.labels.iter().enumerate() {
                counts[usize::from(l)] += 1;
                for (acc, &v) in sums[usize::from(l)].iter_mut().zip(s.frame(t, f)) {
                    *acc += f64::from(v);
                }
            }
        }
        let means: Vec<Vec<f64>> =
            sums.iter().zip(&counts).map(|(s, &n)| s.iter().map(|v| v / n.max(1) as f64).collect()).collect();
        let (mut right, mut total) = (0, 0);
        for s in &ds.sequences {
            for (t, &l) in s.labels.iter().enumerate() {
                let x = s.frame(t, f);
                let best = (0..k)
                    .min_by(|&a, &b| {
                        let d = |m: &Vec<f64>| x.iter().zip(m).map(|(&v, m)| (f64::from(v) - m).powi(2)).sum::<f64>();
                        d(&means[a]).total_cmp(&d(&means[b]))
                    })
                    .unwrap();
                right += usize::from(best == usize::from(l));
                total += 1;
            }
        }
        right as f64 / total as f64
    }

    #[test]
    fn cad120_like_current_label_is_recognisable_but_not_trivially() {
        let acc = nearest_mean_accuracy(&cad120_like(&Cad120LikeConfig::default()));
        assert!((0.75..0.97).contains(&acc), "nearest-mean accuracy {acc}");
        let clean =
            Cad120LikeConfig { noise: 0.05, subject_offset: 0.0, drift_steps: 0, ..Cad120LikeConfig::default() };
        assert_eq!(nearest_mean_accuracy(&cad120_like(&clean)), 1.0);
    }

    #[test]
    fn cad120_like_means_drift_toward_the_next_prototype() {
        // Without noise or subject offsets every step is exactly a blend of two prototypes.
        let cfg = Cad120LikeConfig { noise: 0.0, subject_offset: 0.0, ..Cad120LikeConfig::default() };
        let ds = cad120_like(&cfg);
        let protos = prototypes(&Rng::new(cfg.seed), cfg.num_features);
        let f = ds.num_features();
        let mut checked = 0;
        for s in &ds.sequences {
            // Segment boundaries are label changes; the last (possibly cut) segment is skipped.
            let mut bounds: Vec<usize> = (1..s.len()).filter(|&t| s.labels[t] != s.labels[t - 1]).collect();
            bounds.insert(0, 0);
            for w in bounds.windows(3) {
                let (start, next_start) = (w[0], w[1]);
                let (cur, next) = (usize::from(s.labels[start]), usize::from(s.labels[next_start]));
                for t in start..next_start {
                    let d = next_start - t;
                    let wgt = match d {
                        1 => 0.4,
                        2 => 0.2,
                        _ => 0.0,
                    };
                    for ((&got, &a), &b) in s.frame(t, f).iter().zip(&protos[cur]).zip(&protos[next]) {
                        let want = (1.0 - wgt) * a + wgt * b;
                        assert!((got - want).abs() < 1e-6, "{} step {t}", s.id);
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }

    fn roundtrip(ds: &Dataset) {
        let dir = TempDir::new("synth");
        let path = dir.path().join(format!("{}.csv", ds.name));
        write_csv(ds, &path).unwrap();
        let back = read_csv(&path, &CsvOptions::default()).unwrap();
        assert_eq!(&back, ds);
        let bits =
            |d: &Dataset| d.sequences.iter().flat_map(|s| s.features.iter().map(|v| v.to_bits())).collect::<Vec<_>>();
        assert!(bits(&back) == bits(ds), "feature bits differ after the round trip");
    }

    #[test]
    fn generated_sets_round_trip_through_csv_bit_identically() {
        roundtrip(&cad120_like(&Cad120LikeConfig::default()));
        roundtrip(&acticipate_like(&ActicipateLikeConfig::default()));
    }

    #[test]
    fn acticipate_like_structure_and_determinism() {
        let (ds, truth) = acticipate_like_with_truth(&ActicipateLikeConfig::default());
        ds.validate().unwrap();
        assert_eq!((ds.name.as_str(), ds.step), ("acticipate-like", Step::frames(120.0)));
        assert_eq!(ds.sequences.len(), 120);
        assert_eq!(truth.len(), 120);
        assert_eq!(ds.label_names, ACTIONS);
        assert_eq!(ds.feature_groups(), ["joint_", "gaze_"]);
        assert_eq!(ds.select_features(&["gaze_".into()]).unwrap().num_features(), 3);
        assert_eq!(ds.groups().len(), 8);
        assert!(ds.sequences.iter().all(|s| (200..=240).contains(&s.len())));
        let mut per_action = [0usize; 6];
        for (s, t) in ds.sequences.iter().zip(&truth) {
            assert!(s.labels.iter().all(|&l| l == t.action));
            assert_eq!(s.group.as_deref(), Some(format!("subject{}", t.subject + 1).as_str()));
            assert!((40..=80).contains(&t.hand_onset));
            assert_eq!(t.hand_onset - t.gaze_onset, 11);
            per_action[usize::from(t.action)] += 1;
        }
        assert_eq!(per_action, [20; 6]);
        assert_eq!(acticipate_like(&ActicipateLikeConfig::default()), ds);
        let other = acticipate_like(&ActicipateLikeConfig { seed: 5, ..ActicipateLikeConfig::default() });
        assert_ne!(other.sequences[0].features, ds.sequences[0].features);
    }

    /// The first frame at which any of `columns` differs from its frame-0 value.
    fn first_departure(ds: &Dataset, s: &Sequence, columns: &[&str]) -> usize {
        let f = ds.num_features();
        let idx: Vec<usize> = columns.iter().map(|c| ds.feature_names.iter().position(|n| n == c).unwrap()).collect();
        let rest = s.frame(0, f);
        (1..s.len()).find(|&t| idx.iter().any(|&i| s.frame(t, f)[i] != rest[i])).unwrap()
    }

    #[test]
    fn planted_gaze_lead_is_measured_exactly_without_noise() {
        for lead in [11, 30] {
            let cfg = ActicipateLikeConfig {
                gaze_lead_frames: lead,
                joint_noise: 0.0,
                gaze_noise: 0.0,
                ..ActicipateLikeConfig::default()
            };
            let (ds, truth) = acticipate_like_with_truth(&cfg);
            let body: Vec<&str> = ACTICIPATE_FEATURES[..11].to_vec();
            for (s, t) in ds.sequences.iter().zip(&truth) {
                let gaze = first_departure(&ds, s, &["gaze_x", "gaze_y"]);
                let hand = first_departure(&ds, s, &["joint_wrist_x", "joint_wrist_y", "joint_wrist_z"]);
                assert_eq!(gaze, t.gaze_onset + 1, "{}", s.id);
                assert_eq!(hand, t.hand_onset + 1, "{}", s.id);
                assert_eq!(hand - gaze, lead);
                // No body feature moves before the hand does.
                assert_eq!(first_departure(&ds, s, &body), hand, "{}", s.id);
            }
        }
    }

    #[test]
    fn gaze_departs_before_the_wrist_in_noisy_data() {
        let (ds, truth) = acticipate_like_with_truth(&ActicipateLikeConfig::default());
        let f = ds.num_features();
        let col = |name: &str| ds.feature_names.iter().position(|n| n == name).unwrap();
        let (gx, gy, wx, wy, wz) =
            (col("gaze_x"), col("gaze_y"), col("joint_wrist_x"), col("joint_wrist_y"), col("joint_wrist_z"));
        // Departure: the first frame whose distance from the mean of frames 0..30 exceeds 0.04 rad of gaze or 2 cm
        // of wrist (10 and 5 noise sds), with the distance taken over the listed columns.
        let departure = |s: &Sequence, cols: &[usize], threshold: f32| {
            let rest: Vec<f32> = cols.iter().map(|&c| (0..30).map(|t| s.frame(t, f)[c]).sum::<f32>() / 30.0).collect();
            (30..s.len())
                .find(|&t| {
                    let d2: f32 = cols.iter().zip(&rest).map(|(&c, r)| (s.frame(t, f)[c] - r).powi(2)).sum();
                    d2.sqrt() > threshold
                })
                .unwrap()
        };
        let mut gaze_ok = 0;
        let mut leads = Vec::new();
        for (s, t) in ds.sequences.iter().zip(&truth) {
            let g = departure(s, &[gx, gy], 0.04);
            let h = departure(s, &[wx, wy, wz], 0.02);
            // The gaze has the reach's time course: it is seen to depart within the first half of it, as the wrist.
            gaze_ok += usize::from((t.gaze_onset..=t.gaze_onset + t.reach_frames / 2).contains(&g));
            assert!(h > t.hand_onset && h <= t.hand_onset + t.reach_frames / 2, "{}: wrist departs at {h}", s.id);
            leads.push(h as i64 - g as i64);
        }
        assert!(gaze_ok >= 114, "gaze departure found within the shift in only {gaze_ok} of 120 trials");
        leads.sort_unstable();
        let median = leads[leads.len() / 2];
        // Both start slowly and are seen a similar number of frames after their onsets: the threshold lead is near
        // the planted 11 frames.
        assert!((5..=17).contains(&median), "median measured lead {median}: {leads:?}");
        // A threshold on single noisy frames can see the slow start of either late: the gaze leads in all but a few.
        assert!(leads.iter().filter(|&&l| l <= 0).count() <= 3, "the gaze must lead in almost every trial: {leads:?}");
    }

    /// How many frames after its onset one cue alone tells the actions apart, for an ideal observer of the
    /// noise-free trajectories: per action, the first frame (interpolated) at which the distance from the
    /// action's trajectory since the onset to the nearest other action's reaches `threshold` noise standard
    /// deviations (each feature divided by its noise), averaged over the actions. The body is read from the hand
    /// onset with the gaze on its target; the gaze from the gaze onset with the body at rest. Canonical geometry:
    /// body size 1, no target jitter, a reach (and gaze shift) of 84 frames.
    fn ideal_latency(cfg: &ActicipateLikeConfig, body: bool, threshold: f64) -> f64 {
        const REACH: f64 = 84.0;
        let scenes: Vec<Scene> = (0..ACTIONS.len())
            .map(|a| Scene {
                head: HEAD,
                shoulder: SHOULDER,
                elbow: ELBOW,
                wrist: WRIST,
                hand_target: HAND_TARGETS[a],
                rest_gaze: angles(HEAD, WRIST),
                target_gaze: angles(HEAD, GAZE_TARGETS[a]),
                lift: 0.05,
            })
            .collect();
        let features = |a: usize, k: usize| -> Vec<f64> {
            let tau = k as f64 / REACH;
            if body {
                let noise = f64::from(cfg.joint_noise);
                scenes[a].frame(tau, 1.0).0.iter().map(|v| v / noise).collect()
            } else {
                let noise = f64::from(cfg.gaze_noise);
                scenes[a].frame(0.0, min_jerk(tau)).1.iter().map(|v| v / noise).collect()
            }
        };
        let v = ACTIONS.len();
        let mut latencies = Vec::new();
        for a in 0..v {
            let mut d2 = vec![0.0f64; v];
            let mut previous = 0.0;
            for k in 1..=REACH as usize {
                let x = features(a, k);
                for (b, d) in d2.iter_mut().enumerate() {
                    *d += x.iter().zip(features(b, k)).map(|(p, q)| (p - q) * (p - q)).sum::<f64>();
                }
                let nearest = (0..v).filter(|&b| b != a).map(|b| d2[b].sqrt()).fold(f64::INFINITY, f64::min);
                if nearest >= threshold {
                    latencies.push(k as f64 - 1.0 + (threshold - previous) / (nearest - previous));
                    break;
                }
                previous = nearest;
            }
        }
        assert_eq!(latencies.len(), v, "a cue never separates the actions");
        latencies.iter().sum::<f64>() / v as f64
    }

    #[test]
    fn the_gaze_tells_the_actions_apart_as_soon_after_its_onset_as_the_body_after_its_own() {
        // With the default noises the gaze, 3 features, carries what the body, 11 features (the wrist, the elbow and
        // shoulder moving with it, and the head turning toward the gaze target), carries: an ideal observer reads
        // both about as many frames after their onsets, so the planted onset lead is also the lead of information.
        // With the gaze twice as noisy the gaze is read 2 to 3 frames later than the body.
        let default = ActicipateLikeConfig::default();
        let noisy_gaze = ActicipateLikeConfig { gaze_noise: 0.008, ..ActicipateLikeConfig::default() };
        for threshold in [3.0, 5.0, 8.0] {
            let body = ideal_latency(&default, true, threshold);
            let gaze = ideal_latency(&default, false, threshold);
            assert!((gaze - body).abs() < 1.0, "threshold {threshold}: gaze {gaze:.2}, body {body:.2} frames");
            assert!((8.0..20.0).contains(&body), "threshold {threshold}: body {body:.2} frames");
            let later = ideal_latency(&noisy_gaze, false, threshold) - body;
            assert!((2.0..3.5).contains(&later), "threshold {threshold}: the noisier gaze is {later:.2} frames later");
        }
    }

    #[test]
    fn reach_direction_emerges_gradually() {
        // Shortly after onset the noise-free wrist of a left and a right trial are still close; near the end they
        // are far apart.
        let cfg = ActicipateLikeConfig { joint_noise: 0.0, gaze_noise: 0.0, ..ActicipateLikeConfig::default() };
        let (ds, truth) = acticipate_like_with_truth(&cfg);
        let f = ds.num_features();
        let x_at = |i: usize, after: usize| ds.sequences[i].frame(truth[i].hand_onset + after, f)[0];
        // Trials 0 and 2 are place_left and place_right by subject 1.
        assert_eq!((truth[0].action, truth[2].action, truth[0].subject, truth[2].subject), (0, 2, 0, 0));
        let early = (x_at(0, 5) - x_at(2, 5)).abs();
        let late = (x_at(0, 70) - x_at(2, 70)).abs();
        assert!(early < 0.1 * late, "early {early} late {late}");
    }

    #[test]
    fn pose_like_videos_round_trip_through_the_cad120_files() {
        use crate::data::cad120::{Cad120Options, load_cad120_skeleton, write_cad120_skeleton};
        let cfg = Cad120PoseLikeConfig { subjects: 2, ..Cad120PoseLikeConfig::default() };
        let videos = cad120_pose_like(&cfg);
        assert_eq!(videos, cad120_pose_like(&cfg));
        assert_eq!(videos.len(), 20);
        let dir = TempDir::new("synth");
        write_cad120_skeleton(&videos, dir.path()).unwrap();
        let first = dir.path().join("Subject1_annotations/making_cereal");
        let skeleton = std::fs::read_to_string(first.join(format!("{}.txt", videos[0].id))).unwrap();
        assert!(
            skeleton.lines().next().unwrap().starts_with("1,") && skeleton.lines().next().unwrap().ends_with(",1,")
        );
        assert!(skeleton.ends_with("\nEND\n"));
        assert_eq!(
            std::fs::read_to_string(first.join("activityLabel.txt")).unwrap(),
            format!("{},making_cereal,Subject1,1:bowl,2:milk,3:box,\n", videos[0].id)
        );

        let opts = Cad120Options { orientations: true, ..Cad120Options::default() };
        let ds = load_cad120_skeleton(dir.path(), &opts).unwrap();
        ds.validate().unwrap();
        assert_eq!(ds.sequences.len(), videos.len());
        assert_eq!(ds.groups(), ["Subject1", "Subject2"]);
        // The expected data set, computed directly from the videos: every 6th frame from frame 1, dropped before
        // the first segment, torso-relative metres, then orientations.
        for v in &videos {
            let seq = ds.sequences.iter().find(|s| s.id == v.id).unwrap();
            assert_eq!(seq.group.as_deref(), Some(v.subject.as_str()));
            let (mut features, mut labels) = (Vec::new(), Vec::new());
            for t in (0..v.positions.len()).step_by(6) {
                let frame = v.first_frame + t as u64;
                let Some(seg) = v.segments.iter().find(|s| s.start <= frame && frame <= s.end) else { continue };
                let pose = &v.positions[t];
                for (_, p) in pose.iter().enumerate().filter(|&(j, _)| j != 2) {
                    features.extend((0..3).map(|c| ((p[c] - pose[2][c]) / 1000.0) as f32));
                }
                features.extend(v.orientations[t].iter().flatten().map(|&o| o as f32));
                labels.push(seg.label);
            }
            assert_eq!(seq.labels, labels, "{}", v.id);
            assert_eq!(seq.features, features, "{}", v.id);
        }
    }

    #[test]
    fn pose_like_labels_follow_the_grammars() {
        let videos = cad120_pose_like(&Cad120PoseLikeConfig::default());
        assert_eq!(videos.len(), 40);
        for v in &videos {
            let frames = v.positions.len() as u64;
            let (first, last) = (v.segments[0], v.segments[v.segments.len() - 1]);
            assert!((1..=4).contains(&first.start));
            assert_eq!(last.end, frames);
            assert!(v.segments.windows(2).all(|w| w[1].start == w[0].end + 1 && w[1].label != w[0].label));
            let steps = (frames - first.start + 1) / 6;
            assert!((15..=40).contains(&steps), "{}: {steps} steps", v.id);
        }
    }

    #[test]
    fn generators_are_fast_enough() {
        // Far below a second in release; generous for unoptimised test builds on a shared machine.
        let start = std::time::Instant::now();
        let _ = cad120_like(&Cad120LikeConfig::default());
        let _ = acticipate_like(&ActicipateLikeConfig::default());
        assert!(start.elapsed().as_secs_f64() < 5.0);
    }

    #[test]
    fn degenerate_configs_do_not_panic() {
        let ds = cad120_like(&Cad120LikeConfig { subjects: 0, ..Cad120LikeConfig::default() });
        assert!(ds.sequences.is_empty());
        let ds = cad120_like(&Cad120LikeConfig {
            min_steps: 0,
            max_steps: 0,
            repetitions: 1,
            ..Cad120LikeConfig::default()
        });
        assert!(ds.sequences.iter().all(|s| s.len() == 1));
        let cfg = ActicipateLikeConfig {
            subjects: 0,
            trials: 3,
            frames: (10, 5),
            onset: (2, 1),
            gaze_lead_frames: 20,
            reach_frames: (0, 0),
            gaze_shift_frames: 0,
            ..ActicipateLikeConfig::default()
        };
        let (ds, truth) = acticipate_like_with_truth(&cfg);
        ds.validate().unwrap();
        for (s, t) in ds.sequences.iter().zip(&truth) {
            assert_eq!((t.gaze_onset, t.hand_onset), (0, 20));
            assert!(s.len() > t.hand_onset + t.reach_frames);
        }
    }
}
