//! Loaders for the CAD-120 data set (Koppula, Gupta and Saxena, "Learning human activities and object affordances
//! from RGB-D videos", IJRR 2013) in its published file formats.
//!
//! Two views of the same videos are supported:
//!
//! * [`load_cad120_skeleton`]: per-frame skeleton poses from the annotation folders (`labeling.txt`,
//!   `activityLabel.txt` and one `<video_id>.txt` skeleton file per video), resampled to a fixed rate and labelled
//!   per frame with the sub-activity.
//! * [`load_cad120_segments`]: Koppula's per-segment features (`features_binary_svm_format`), one step per
//!   ground-truth segment, labelled with the segment's sub-activity.
//!
//! Both use the label vocabulary [`SUB_ACTIVITIES`] (ids 0..9 in that order) and, when the subject is known from an
//! `activityLabel.txt`, make it the sequence's group so cross-validation can hold out whole subjects.
//!
//! [`read_cad120_annotations`] reads a whole annotation tree (every `activityLabel.txt` and `labeling.txt`: subject,
//! activity, objects and segments per video, with the real release's quirks recorded), and
//! [`cross_check_segments`] compares a segment data set such as `segments.csv` with it, naming the videos that
//! differ. [`find_activity_labels`] looks for the annotations next to a segment feature folder.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use super::{DEFAULT_MAX_INPUT_BYTES, DataError, Dataset, Sequence, Step, fsutil};

pub mod annotations;
pub(crate) use annotations::annotations_from_texts;
pub use annotations::{
    ACTIVITY_LABEL_FILE, AnnotationQuirk, Cad120AnnotatedVideo, Cad120Annotations, LABELING_FILE, QuirkKind,
    SegmentCrossCheck, SegmentDifference, VideoDifference, cross_check_segments, read_cad120_annotations,
};

/// The ten CAD-120 sub-activities; a label id is an index into this list.
pub const SUB_ACTIVITIES: [&str; 10] =
    ["reaching", "moving", "pouring", "eating", "drinking", "opening", "placing", "closing", "null", "cleaning"];

/// The fifteen skeleton joints in file order. The first [`ORIENTED_JOINTS`] also carry an orientation.
pub const JOINTS: [&str; 15] = [
    "HEAD",
    "NECK",
    "TORSO",
    "L_SHOULDER",
    "L_ELBOW",
    "R_SHOULDER",
    "R_ELBOW",
    "L_HIP",
    "L_KNEE",
    "R_HIP",
    "R_KNEE",
    "L_HAND",
    "R_HAND",
    "L_FOOT",
    "R_FOOT",
];

/// Number of joints (the first ones in [`JOINTS`]) that carry a 3x3 orientation in skeleton files.
pub const ORIENTED_JOINTS: usize = 11;

/// Index of the torso in [`JOINTS`]: positions are expressed relative to it.
const TORSO: usize = 2;

/// Values in one skeleton row: the frame number, 11 joints x (9 orientation + CONF + x, y, z + CONF), 4 joints x
/// (x, y, z + CONF).
const SKELETON_ROW_VALUES: usize = 1 + ORIENTED_JOINTS * 14 + (JOINTS.len() - ORIENTED_JOINTS) * 4;

/// Options for [`load_cad120_skeleton`].
#[derive(Clone, Debug, PartialEq)]
pub struct Cad120Options {
    /// Where the `<video_id>.txt` skeleton files are. `None` (the default): next to each `labeling.txt`, as in the
    /// published `Subject<N>_annotations/<activity>/` folders.
    pub skeleton_dir: Option<PathBuf>,
    /// The recording rate of the skeleton files in Hz (30 in CAD-120).
    pub source_rate_hz: f32,
    /// The rate to resample to in Hz (default 5).
    pub rate_hz: f32,
    /// Also emit the 11 joint orientations as features `orient_<JOINT>_<row><col>` (default false).
    pub orientations: bool,
    /// Data set name (default `cad120-skeleton`).
    pub name: String,
    /// The largest file read (each `labeling.txt`, `activityLabel.txt` and skeleton file), in bytes (default
    /// [`DEFAULT_MAX_INPUT_BYTES`], 64 MiB; a skeleton file of CAD-120's longest video is about 3 MiB).
    pub max_input_bytes: u64,
}

impl Default for Cad120Options {
    fn default() -> Self {
        Cad120Options {
            skeleton_dir: None,
            source_rate_hz: 30.0,
            rate_hz: 5.0,
            orientations: false,
            name: "cad120-skeleton".into(),
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
        }
    }
}

/// Which per-segment features [`load_cad120_segments`] keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SegmentFeatures {
    /// The 630 skeleton-node features, named `skel_1` .. `skel_630` (the file's 1-based indices).
    #[default]
    Skeleton,
    /// The skeleton features followed by the 180 object-node features of each object slot `k` in 1..=max_objects,
    /// named `obj<k>_1` .. `obj<k>_180`. The object with id `k` fills slot `k`; absent objects are zeros.
    SkeletonAndObjects,
}

/// Options for [`load_cad120_segments`].
#[derive(Clone, Debug, PartialEq)]
pub struct Cad120SegmentOptions {
    /// The feature set (default skeleton only).
    pub features: SegmentFeatures,
    /// Object slots for [`SegmentFeatures::SkeletonAndObjects`] (default 5, the most objects a CAD-120 video has).
    pub max_objects: usize,
    /// An `activityLabel.txt` file, or a directory searched for them (as the annotation folders), giving each video's
    /// subject as its group. `None` (the default): no groups.
    pub activity_labels: Option<PathBuf>,
    /// Data set name (default `cad120-segments`).
    pub name: String,
    /// The largest file read (each segment feature file and `activityLabel.txt`), in bytes (default
    /// [`DEFAULT_MAX_INPUT_BYTES`], 64 MiB).
    pub max_input_bytes: u64,
}

impl Default for Cad120SegmentOptions {
    fn default() -> Self {
        Cad120SegmentOptions {
            features: SegmentFeatures::Skeleton,
            max_objects: 5,
            activity_labels: None,
            name: "cad120-segments".into(),
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
        }
    }
}

/// One `labeling.txt` segment: a 1-based inclusive frame range and its sub-activity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cad120Segment {
    /// First frame (1-based).
    pub start: u64,
    /// Last frame, inclusive.
    pub end: u64,
    /// Sub-activity id (an index into [`SUB_ACTIVITIES`]).
    pub label: u16,
}

/// Folders deeper than this below the root are not searched (the published layout needs two levels).
const MAX_DEPTH: usize = 4;

/// The sub-activity id of a name from CAD-120 files (compared case-insensitively).
fn sub_activity_id(name: &str) -> Option<u16> {
    SUB_ACTIVITIES.iter().position(|s| s.eq_ignore_ascii_case(name)).map(|i| i as u16)
}

/// The comma-separated fields of a line, trimmed, without the empty field a trailing comma leaves.
fn fields(line: &str) -> Vec<&str> {
    let mut f: Vec<&str> = line.split(',').map(str::trim).collect();
    if f.last().is_some_and(|s| s.is_empty()) {
        f.pop();
    }
    f
}

/// Directories at or below `root` (breadth-limited to [`MAX_DEPTH`]) that contain a file called `file`, sorted.
fn dirs_containing(root: &Path, file: &str) -> Result<Vec<PathBuf>, DataError> {
    let mut found = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0)];
    while let Some((dir, depth)) = stack.pop() {
        if dir.join(file).is_file() {
            found.push(dir.clone());
        }
        if depth < MAX_DEPTH {
            for entry in fsutil::sorted_entries(&dir)? {
                if entry.is_dir() {
                    stack.push((entry, depth + 1));
                }
            }
        }
    }
    found.sort();
    Ok(found)
}

/// The error for `-` given as a folder: a folder of files cannot come from standard input.
fn no_stdin_folder(what: &str) -> DataError {
    DataError::new(format!("a CAD-120 {what} folder cannot be read from standard input: give its directory"))
        .at_path(fsutil::STDIO_PATH)
}

/// Parses `labeling.txt`: `video_id,start_frame,end_frame,sub_activity,affordances...`. Returns the videos in order
/// of first appearance with their segments.
fn parse_labeling(path: &Path, limit: u64) -> Result<Vec<(String, Vec<Cad120Segment>)>, DataError> {
    parse_labeling_text(&fsutil::read_text(path, limit)?, path)
}

/// [`parse_labeling`] on text already read; `path` names it in errors.
pub(crate) fn parse_labeling_text(text: &str, path: &Path) -> Result<Vec<(String, Vec<Cad120Segment>)>, DataError> {
    let mut videos: Vec<(String, Vec<Cad120Segment>)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let f = fields(line);
        if f.is_empty() || f == [""] || f == ["END"] {
            continue;
        }
        let segment = parse_labeling_row(&f, path, i + 1)?;
        match videos.iter_mut().find(|(v, _)| v == f[0]) {
            Some((_, segs)) => segs.push(segment),
            None => videos.push((f[0].to_string(), vec![segment])),
        }
    }
    Ok(videos)
}

/// One `labeling.txt` row's segment, `f` its fields: at least 4, a non-empty video id, 1-based frames with the end
/// not before the start, a known sub-activity. Errors name `path`, the 1-based `line` and the field. Shared by the
/// skeleton loader and the annotation reader.
pub(crate) fn parse_labeling_row(f: &[&str], path: &Path, line: usize) -> Result<Cad120Segment, DataError> {
    let err = |msg: String, field: &str| DataError::new(msg).at_path(path).at_line(line).at_field(field);
    if f.len() < 4 {
        return Err(err(
            format!("expected `video_id,start_frame,end_frame,sub_activity,...`, found {} fields", f.len()),
            "line",
        ));
    }
    if f[0].is_empty() {
        return Err(err("empty video_id".into(), "video_id"));
    }
    let frame = |s: &str, field: &str| {
        s.parse::<u64>().ok().filter(|&v| v >= 1).ok_or_else(|| err(format!("`{s}` is not a frame number"), field))
    };
    let start = frame(f[1], "start_frame")?;
    let end = frame(f[2], "end_frame")?;
    if end < start {
        return Err(err(format!("segment ends (frame {end}) before it starts (frame {start})"), "end_frame"));
    }
    let label = sub_activity_id(f[3]).ok_or_else(|| {
        err(format!("unknown sub-activity `{}` (known: {})", f[3], SUB_ACTIVITIES.join(", ")), "sub_activity")
    })?;
    Ok(Cad120Segment { start, end, label })
}

/// Parses `activityLabel.txt`: `video_id,activity,subject,objects...,`, returning video id -> subject.
fn parse_activity_labels(path: &Path, into: &mut HashMap<String, String>, limit: u64) -> Result<(), DataError> {
    parse_activity_labels_text(&fsutil::read_text(path, limit)?, path, into)
}

/// [`parse_activity_labels`] on text already read; `path` names it in errors.
pub(crate) fn parse_activity_labels_text(
    text: &str,
    path: &Path,
    into: &mut HashMap<String, String>,
) -> Result<(), DataError> {
    for (i, line) in text.lines().enumerate() {
        let f = fields(line);
        if f.is_empty() || f == [""] || f == ["END"] {
            continue;
        }
        let err = |msg: String| DataError::new(msg).at_path(path).at_line(i + 1);
        if f.len() < 3 || f[2].is_empty() {
            return Err(err("expected `video_id,activity,subject,...`".into()).at_field("subject"));
        }
        if let Some(previous) = into.insert(f[0].to_string(), f[2].to_string())
            && previous != f[2]
        {
            return Err(err(format!("video `{}` is listed for both {previous} and {}", f[0], f[2])).at_field("subject"));
        }
    }
    Ok(())
}

/// Reads every `activityLabel.txt` at `path` (a file, standard input for `-`, or a directory searched like the
/// annotation folders), each file of at most `limit` bytes.
fn subjects_from(path: &Path, limit: u64) -> Result<HashMap<String, String>, DataError> {
    let mut subjects = HashMap::new();
    if fsutil::is_stdio(path) || path.is_file() {
        parse_activity_labels(path, &mut subjects, limit)?;
    } else {
        let dirs = dirs_containing(path, "activityLabel.txt")?;
        if dirs.is_empty() {
            return Err(DataError::new("no activityLabel.txt found").at_path(path));
        }
        for dir in dirs {
            parse_activity_labels(&dir.join("activityLabel.txt"), &mut subjects, limit)?;
        }
    }
    Ok(subjects)
}

/// Folder levels [`find_activity_labels`] searches below the segment folder and its parent, and below its
/// grandparent: the released layout `Subject<N>_annotations/<activity>/activityLabel.txt` needs two.
const FIND_DEPTHS: [usize; 3] = [3, 3, 2];

/// The most folders [`find_activity_labels`] lists, so a guess next to a large folder tree stays quick.
const FIND_BUDGET: usize = 2048;

/// Where the activity labels of a segment feature folder probably are: the first of `segment_dir` (resolved to an
/// absolute path), its parent and its grandparent that has an `activityLabel.txt` at most three, three and two folder
/// levels below it; `None` when none has one within 2 048 folders listed, or `segment_dir` does not resolve.
///
/// The released archives unpack to `features_cad120_ground_truth_segmentation/features_binary_svm_format/` beside
/// `Subject<N>_annotations/`, so the grandparent of the segment folder holds the annotations. The result is meant for
/// [`Cad120SegmentOptions::activity_labels`] (which searches four levels below it). Unreadable folders are skipped.
pub fn find_activity_labels(segment_dir: &Path) -> Option<PathBuf> {
    fn has_below(dir: &Path, depth: usize, budget: &mut usize) -> bool {
        if dir.join(annotations::ACTIVITY_LABEL_FILE).is_file() {
            return true;
        }
        if depth == 0 || *budget == 0 {
            return false;
        }
        *budget -= 1;
        let Ok(entries) = fsutil::sorted_entries(dir) else { return false };
        entries.iter().any(|e| e.is_dir() && has_below(e, depth - 1, budget))
    }
    if fsutil::is_stdio(segment_dir) {
        return None;
    }
    let dir = std::fs::canonicalize(segment_dir).ok()?;
    let mut budget = FIND_BUDGET;
    dir.ancestors().zip(FIND_DEPTHS).find(|&(d, depth)| has_below(d, depth, &mut budget)).map(|(d, _)| d.to_path_buf())
}

/// One skeleton frame: its number, joint positions in mm and the orientations of the first 11 joints.
pub(crate) struct Pose {
    pub(crate) frame: u64,
    pub(crate) positions: [[f64; 3]; JOINTS.len()],
    pub(crate) orientations: [[f64; 9]; ORIENTED_JOINTS],
}

/// Parses a skeleton file (see the module docs of the published format: a frame number, per-joint orientation and
/// position blocks with confidences, a trailing comma, and a final `END`). Confidences are not used.
fn parse_skeleton(path: &Path, limit: u64) -> Result<Vec<Pose>, DataError> {
    parse_skeleton_text(&fsutil::read_text(path, limit)?, path)
}

/// [`parse_skeleton`] on text already read; `path` names it in errors.
pub(crate) fn parse_skeleton_text(text: &str, path: &Path) -> Result<Vec<Pose>, DataError> {
    let mut poses: Vec<Pose> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let err = |msg: String| DataError::new(msg).at_path(path).at_line(i + 1);
        let f = fields(line);
        if f == ["END"] {
            break;
        }
        if f.is_empty() || f == [""] {
            continue;
        }
        if f.len() != SKELETON_ROW_VALUES {
            return Err(err(format!("expected {SKELETON_ROW_VALUES} values in a skeleton row, found {}", f.len())));
        }
        let frame =
            f[0].parse::<u64>().map_err(|_| err(format!("`{}` is not a frame number", f[0])).at_field("frame"))?;
        if let Some(last) = poses.last().filter(|p| p.frame >= frame) {
            return Err(err(format!("frame {frame} does not follow frame {}", last.frame)).at_field("frame"));
        }
        let value = |k: usize| -> Result<f64, DataError> {
            f[k].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(format!("`{}` is not a finite number", f[k])).at_field(format!("value {}", k + 1)))
        };
        let mut pose = Pose { frame, positions: [[0.0; 3]; JOINTS.len()], orientations: [[0.0; 9]; ORIENTED_JOINTS] };
        let mut k = 1;
        for j in 0..JOINTS.len() {
            if j < ORIENTED_JOINTS {
                for (r, o) in pose.orientations[j].iter_mut().enumerate() {
                    *o = value(k + r)?;
                }
                k += 10; // 9 orientation values and their CONF
            }
            for (c, p) in pose.positions[j].iter_mut().enumerate() {
                *p = value(k + c)?;
            }
            k += 4; // x, y, z and CONF
        }
        poses.push(pose);
    }
    if poses.is_empty() {
        return Err(DataError::new("skeleton file has no frames").at_path(path));
    }
    Ok(poses)
}

/// The feature names of the skeleton view: torso-relative positions of every joint but the torso, then optionally
/// the orientations.
fn skeleton_feature_names(orientations: bool) -> Vec<String> {
    let mut names = Vec::new();
    for (j, joint) in JOINTS.iter().enumerate() {
        if j != TORSO {
            names.extend(["x", "y", "z"].iter().map(|a| format!("joint_{joint}_{a}")));
        }
    }
    if orientations {
        for joint in &JOINTS[..ORIENTED_JOINTS] {
            for r in 0..3 {
                names.extend((0..3).map(|c| format!("orient_{joint}_{r}{c}")));
            }
        }
    }
    names
}

/// The label of source frame `frame`: the covering segment that starts last (so a frame shared by two touching
/// segments goes to the later one), or `None` outside every segment.
fn label_at(segments: &[Cad120Segment], frame: u64) -> Option<u16> {
    segments.iter().filter(|s| s.start <= frame && frame <= s.end).max_by_key(|s| s.start).map(|s| s.label)
}

/// Loads CAD-120 skeleton videos as a per-frame data set.
///
/// `dir` is either one annotation folder (holding `labeling.txt`, optionally `activityLabel.txt`, and by default
/// the skeleton files) or any folder above such folders, e.g. the published `Subject1_annotations/<activity>/`
/// tree; every folder with a `labeling.txt` (searched up to four levels deep, in sorted path order) contributes the
/// videos it labels, in order of first appearance. A video's group is its subject from the `activityLabel.txt` in
/// the same folder; when that folder has none, its videos have no group.
///
/// Per output frame the features are the positions of the 14 non-torso joints relative to the torso, in metres
/// (`joint_<JOINT>_x/y/z`), optionally followed by the 11 orientation matrices, row-major (`orient_<JOINT>_<r><c>`).
/// The confidence values are not used.
///
/// Resampling from `source_rate_hz` to `rate_hz` picks, for each output instant `k`, the recorded frame whose
/// number is nearest to `first + k * source_rate_hz / rate_hz` (`first` and `last` = the skeleton file's first and
/// last frame numbers; instants run up to `last`; ties go to the earlier frame); an instant with no recorded frame
/// within half an output interval (a hole in the recording) is skipped. Picking
/// rather than averaging keeps each output frame's label that of a real frame. An output frame takes the label of
/// the `labeling.txt` segment covering its source frame; output frames outside every segment (before the first,
/// in gaps, after the last) are dropped rather than invented as `null`.
pub fn load_cad120_skeleton(dir: &Path, opts: &Cad120Options) -> Result<Dataset, DataError> {
    for (rate, field) in [(opts.source_rate_hz, "source_rate_hz"), (opts.rate_hz, "rate_hz")] {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(DataError::new(format!("rate must be positive and finite, not {rate}")).at_field(field));
        }
    }
    for (d, what) in [(Some(dir), "annotation"), (opts.skeleton_dir.as_deref(), "skeleton")] {
        if d.is_some_and(fsutil::is_stdio) {
            return Err(no_stdin_folder(what));
        }
    }
    let limit = opts.max_input_bytes;
    let sets = dirs_containing(dir, "labeling.txt")?;
    if sets.is_empty() {
        return Err(DataError::new("no labeling.txt found in this folder or below").at_path(dir));
    }
    let step = f64::from(opts.source_rate_hz) / f64::from(opts.rate_hz);
    let tolerance = step.max(1.0) / 2.0;
    let feature_names = skeleton_feature_names(opts.orientations);
    let mut sequences = Vec::new();
    let mut seen: HashMap<String, PathBuf> = HashMap::new();
    for set in sets {
        let labeling = set.join("labeling.txt");
        let activity = set.join("activityLabel.txt");
        let subjects = if activity.is_file() { Some(subjects_from(&activity, limit)?) } else { None };
        for (video, segments) in parse_labeling(&labeling, limit)? {
            if let Some(other) = seen.insert(video.clone(), labeling.clone()) {
                return Err(DataError::new(format!("video `{video}` is also labelled in {}", other.display()))
                    .at_path(&labeling));
            }
            let group = match &subjects {
                None => None,
                Some(s) => Some(s.get(&video).cloned().ok_or_else(|| {
                    DataError::new(format!("video `{video}` (from {}) is not listed", labeling.display()))
                        .at_path(&activity)
                })?),
            };
            let skeleton = opts.skeleton_dir.as_deref().unwrap_or(&set).join(format!("{video}.txt"));
            let poses = parse_skeleton(&skeleton, limit)?;
            let mut seq =
                Sequence { id: video.clone(), group, features: Vec::new(), labels: Vec::new(), observed: None };
            let first = poses[0].frame as f64;
            let last = poses[poses.len() - 1].frame as f64;
            for k in 0.. {
                let instant = first + k as f64 * step;
                if instant > last {
                    break;
                }
                // The nearest recorded frame: the first at or after the instant, or the one before it.
                let after = poses.partition_point(|p| (p.frame as f64) < instant);
                let nearest =
                    [after.checked_sub(1), Some(after)].into_iter().flatten().filter(|&i| i < poses.len()).min_by(
                        |&a, &b| {
                            let da = (poses[a].frame as f64 - instant).abs();
                            let db = (poses[b].frame as f64 - instant).abs();
                            da.total_cmp(&db)
                        },
                    );
                let Some(pose) = nearest.map(|i| &poses[i]) else { continue };
                if (pose.frame as f64 - instant).abs() > tolerance {
                    continue;
                }
                let Some(label) = label_at(&segments, pose.frame) else { continue };
                push_pose_features(&mut seq.features, pose, opts.orientations);
                seq.labels.push(label);
            }
            if seq.is_empty() {
                return Err(DataError::new(format!(
                    "video `{video}`: no resampled frame falls inside a labelled segment of {}",
                    labeling.display()
                ))
                .at_path(&skeleton));
            }
            sequences.push(seq);
        }
    }
    Ok(Dataset {
        name: opts.name.clone(),
        step: Step::frames(opts.rate_hz),
        feature_names,
        label_names: SUB_ACTIVITIES.iter().map(|s| s.to_string()).collect(),
        sequences,
    })
}

/// Appends one pose's features: torso-relative positions in metres, then optionally the orientations.
fn push_pose_features(out: &mut Vec<f32>, pose: &Pose, orientations: bool) {
    let torso = pose.positions[TORSO];
    for (j, p) in pose.positions.iter().enumerate() {
        if j != TORSO {
            out.extend((0..3).map(|c| ((p[c] - torso[c]) / 1000.0) as f32));
        }
    }
    if orientations {
        for o in &pose.orientations {
            out.extend(o.iter().map(|&v| v as f32));
        }
    }
}

/// One CAD-120 video at its recording rate, in the units of the skeleton files: the input of
/// [`write_cad120_skeleton`].
#[derive(Clone, Debug, PartialEq)]
pub struct Cad120Video {
    /// Video id (CAD-120 uses ten digits), also the skeleton file's stem.
    pub id: String,
    /// High-level activity, the name of the annotation folder (`making_cereal`, ...).
    pub activity: String,
    /// Subject (`Subject1`, ...), the `<subject>_annotations` folder and the fold group.
    pub subject: String,
    /// Object names listed in `activityLabel.txt` as `1:<name>`, `2:<name>`, ...
    pub objects: Vec<String>,
    /// Number of the first skeleton row; rows are numbered consecutively from it.
    pub first_frame: u64,
    /// Per frame, the positions of the 15 [`JOINTS`] in millimetres.
    pub positions: Vec<[[f64; 3]; 15]>,
    /// Per frame, the row-major orientations of the first [`ORIENTED_JOINTS`] joints.
    pub orientations: Vec<[[f64; 9]; ORIENTED_JOINTS]>,
    /// The labelled segments for `labeling.txt`.
    pub segments: Vec<Cad120Segment>,
}

/// Rejects names that would corrupt a comma-separated file or escape the output folder.
fn check_name(name: &str, what: &str, video: &str) -> Result<(), DataError> {
    if name.is_empty() || name.contains([',', '\n', '\r', '/', '\\']) || name == "." || name == ".." {
        return Err(
            DataError::new(format!("video `{video}`: {what} {name:?} cannot be written")).at_field(what.to_string())
        );
    }
    Ok(())
}

/// Writes videos in the published CAD-120 annotation layout: `dir/<subject>_annotations/<activity>/` holding
/// `labeling.txt`, `activityLabel.txt` and one `<video_id>.txt` skeleton file per video (with confidences 1,
/// trailing commas and a final `END`), so [`load_cad120_skeleton`] reads them back. Numbers are printed in Rust's
/// shortest round-trip form; each file is written atomically.
pub fn write_cad120_skeleton(videos: &[Cad120Video], dir: &Path) -> Result<(), DataError> {
    use std::fmt::Write as _;
    // Folder -> (labeling.txt, activityLabel.txt) contents, in first-appearance order.
    let mut folders: Vec<(PathBuf, String, String)> = Vec::new();
    let mut ids = std::collections::HashSet::new();
    for v in videos {
        check_name(&v.id, "id", &v.id)?;
        check_name(&v.activity, "activity", &v.id)?;
        check_name(&v.subject, "subject", &v.id)?;
        for o in &v.objects {
            check_name(o, "object", &v.id)?;
        }
        if !ids.insert(v.id.as_str()) {
            return Err(DataError::new(format!("video `{}` appears twice", v.id)).at_field("id"));
        }
        if v.positions.is_empty() || v.positions.len() != v.orientations.len() {
            return Err(DataError::new(format!(
                "video `{}`: {} position frames and {} orientation frames",
                v.id,
                v.positions.len(),
                v.orientations.len()
            )));
        }
        let mut values = v.positions.iter().flatten().flatten().chain(v.orientations.iter().flatten().flatten());
        if values.any(|x| !x.is_finite()) {
            return Err(DataError::new(format!("video `{}` has a non-finite value", v.id)));
        }
        if let Some(bad) =
            v.segments.iter().find(|s| s.start == 0 || s.end < s.start || usize::from(s.label) >= SUB_ACTIVITIES.len())
        {
            return Err(DataError::new(format!("video `{}`: invalid segment {bad:?}", v.id)).at_field("segments"));
        }
        let folder = dir.join(format!("{}_annotations", v.subject)).join(&v.activity);
        let index = match folders.iter().position(|f| f.0 == folder) {
            Some(i) => i,
            None => {
                folders.push((folder.clone(), String::new(), String::new()));
                folders.len() - 1
            }
        };
        let (_, labeling, activity) = &mut folders[index];
        for seg in &v.segments {
            // Affordance columns follow in the real files; one per object keeps the shape.
            let _ = write!(labeling, "{},{},{},{}", v.id, seg.start, seg.end, SUB_ACTIVITIES[usize::from(seg.label)]);
            for _ in &v.objects {
                labeling.push_str(",stationary");
            }
            labeling.push('\n');
        }
        let _ = write!(activity, "{},{},{},", v.id, v.activity, v.subject);
        for (k, o) in v.objects.iter().enumerate() {
            let _ = write!(activity, "{}:{o},", k + 1);
        }
        activity.push('\n');

        let mut text = String::with_capacity(v.positions.len() * SKELETON_ROW_VALUES * 8);
        for (t, (pos, ori)) in v.positions.iter().zip(&v.orientations).enumerate() {
            let _ = write!(text, "{}", v.first_frame + t as u64);
            for (j, p) in pos.iter().enumerate() {
                if j < ORIENTED_JOINTS {
                    for x in &ori[j] {
                        let _ = write!(text, ",{x}");
                    }
                    text.push_str(",1");
                }
                let _ = write!(text, ",{},{},{},1", p[0], p[1], p[2]);
            }
            text.push_str(",\n");
        }
        text.push_str("END\n");
        std::fs::create_dir_all(&folder)
            .map_err(|e| DataError::new(format!("cannot create folder: {e}")).at_path(&folder))?;
        fsutil::write_atomic(&folder.join(format!("{}.txt", v.id)), text.as_bytes())?;
    }
    for (folder, labeling, activity) in folders {
        fsutil::write_atomic(&folder.join("labeling.txt"), labeling.as_bytes())?;
        fsutil::write_atomic(&folder.join("activityLabel.txt"), activity.as_bytes())?;
    }
    Ok(())
}

/// Number of features in an object-node block.
pub(crate) const OBJECT_FEATURES: usize = 180;
/// Number of features in the skeleton-node block.
pub(crate) const SKELETON_FEATURES: usize = 630;
/// Number of features in an object-object edge block.
const OBJECT_OBJECT_FEATURES: usize = 200;
/// Number of features in a skeleton-object edge block.
const SKELETON_OBJECT_FEATURES: usize = 400;

/// A token of a segment feature file with its 1-based line: a number (or other word) or a colon.
struct Tokens<'a> {
    tokens: Vec<(&'a str, usize)>,
    pos: usize,
    path: &'a Path,
}

impl<'a> Tokens<'a> {
    /// Splits on white space (line breaks included) and around `:`, so `3:0.5`, `3 : 0.5` and `3:` newline `0.5`
    /// are the same pair.
    fn new(text: &'a str, path: &'a Path) -> Self {
        let mut tokens = Vec::new();
        for (i, line) in text.lines().enumerate() {
            for word in line.split_whitespace() {
                let mut rest = word;
                while let Some(c) = rest.find(':') {
                    if c > 0 {
                        tokens.push((&rest[..c], i + 1));
                    }
                    tokens.push((":", i + 1));
                    rest = &rest[c + 1..];
                }
                if !rest.is_empty() {
                    tokens.push((rest, i + 1));
                }
            }
        }
        Tokens { tokens, pos: 0, path }
    }

    fn error(&self, msg: String, field: &str) -> DataError {
        let line = self.tokens.get(self.pos).or(self.tokens.last()).map_or(1, |t| t.1);
        DataError::new(msg).at_path(self.path).at_line(line).at_field(field.to_string())
    }

    fn peek(&self, ahead: usize) -> Option<&'a str> {
        self.tokens.get(self.pos + ahead).map(|t| t.0)
    }

    /// The next token as a non-negative integer that is not the index of a pair.
    fn integer(&mut self, field: &str) -> Result<u64, DataError> {
        let Some(tok) = self.peek(0) else {
            return Err(self.error(format!("file ends where {field} was expected"), field));
        };
        if self.peek(1) == Some(":") {
            return Err(self.error(
                format!("found feature `{tok}:` where {field} was expected (too few values in a header?)"),
                field,
            ));
        }
        let v = tok.parse::<u64>().map_err(|_| self.error(format!("`{tok}` is not a non-negative integer"), field))?;
        self.pos += 1;
        Ok(v)
    }

    /// The `index:value` pairs that follow, into a dense block of `size` values (missing indices are zero).
    fn pairs(&mut self, size: usize, field: &str) -> Result<Vec<f32>, DataError> {
        let mut values = vec![0.0f32; size];
        let mut seen = vec![false; size];
        while self.peek(1) == Some(":") {
            let index_tok = self.peek(0).unwrap_or_default();
            let index = index_tok
                .parse::<usize>()
                .ok()
                .filter(|i| (1..=size).contains(i))
                .ok_or_else(|| self.error(format!("feature index `{index_tok}` is not in 1..={size}"), field))?;
            if seen[index - 1] {
                return Err(self.error(format!("feature index {index} appears twice"), field));
            }
            self.pos += 2;
            let Some(value_tok) = self.peek(0).filter(|t| *t != ":") else {
                return Err(self.error(format!("feature {index} has no value"), field));
            };
            let value =
                value_tok.parse::<f32>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    self.error(format!("feature {index}: `{value_tok}` is not a finite number"), field)
                })?;
            seen[index - 1] = true;
            values[index - 1] = value;
            self.pos += 1;
        }
        Ok(values)
    }
}

/// The parts of one segment file that the loader keeps.
pub(crate) struct SegmentFile {
    /// Sub-activity id (0-based) from the skeleton block.
    pub(crate) label: u16,
    /// The skeleton-node features.
    pub(crate) skeleton: Vec<f32>,
    /// (object id, object-node features).
    pub(crate) objects: Vec<(u64, Vec<f32>)>,
}

/// Parses one segment feature file (block structure in [`load_cad120_segments`]).
pub(crate) fn parse_segment_file(text: &str, path: &Path) -> Result<SegmentFile, DataError> {
    let mut t = Tokens::new(text, path);
    let objects = t.integer("N1 (object count)")?;
    let object_edges = t.integer("E1 (object-object edge count)")?;
    let skeleton_edges = t.integer("E2 (skeleton-object edge count)")?;
    t.integer("K1 (affordance class count)")?;
    t.integer("K2 (sub-activity class count)")?;
    t.integer("FN (segment number)")?;
    let mut parsed = SegmentFile { label: 0, skeleton: Vec::new(), objects: Vec::new() };
    for k in 1..=objects {
        let field = format!("object block {k}");
        t.integer(&field)?; // affordance class
        let id = t.integer(&field)?;
        parsed.objects.push((id, t.pairs(OBJECT_FEATURES, &field)?));
    }
    let field = "skeleton block";
    let sub_activity = t.integer(field)?;
    if !(1..=SUB_ACTIVITIES.len() as u64).contains(&sub_activity) {
        t.pos -= 1;
        return Err(t.error(format!("sub-activity class {sub_activity} is not in 1..={}", SUB_ACTIVITIES.len()), field));
    }
    parsed.label = (sub_activity - 1) as u16;
    t.integer(field)?; // skeleton id
    parsed.skeleton = t.pairs(SKELETON_FEATURES, field)?;
    for k in 1..=object_edges {
        let field = format!("object-object edge block {k}");
        for _ in 0..4 {
            t.integer(&field)?;
        }
        t.pairs(OBJECT_OBJECT_FEATURES, &field)?;
    }
    for k in 1..=skeleton_edges {
        let field = format!("skeleton-object edge block {k}");
        for _ in 0..3 {
            t.integer(&field)?;
        }
        t.pairs(SKELETON_OBJECT_FEATURES, &field)?;
    }
    if let Some(tok) = t.peek(0) {
        return Err(t.error(format!("unexpected `{tok}` after the last block announced by the header"), "end of file"));
    }
    Ok(parsed)
}

/// Splits a segment file stem `<video_id>_<segment>` into its parts; `None` for other names, including the
/// temporal-edge files `<video_id>_<segment>_<segment>`.
fn segment_file_name(stem: &str) -> Option<(&str, u64)> {
    let is_number = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let (video, segment) = stem.rsplit_once('_')?;
    if video.is_empty() || !is_number(segment) {
        return None;
    }
    if video.rsplit_once('_').is_some_and(|(v, s)| !v.is_empty() && is_number(s)) {
        return None; // a temporal-edge file between two segments
    }
    segment.parse().ok().map(|s| (video, s))
}

/// Loads Koppula's per-segment CAD-120 features (`features_binary_svm_format`) as a data set with one step per
/// segment.
///
/// `dir` holds one file per segment, `<video_id>_<segment>.txt`; a video is its segments in increasing segment
/// number, and videos are ordered by id. Other files, including the temporal-edge files
/// `<video_id>_<s1>_<s2>.txt`, are ignored (so video ids must not end in `_<digits>`).
///
/// A segment file is a sequence of tokens separated by any white space, line breaks included: the header
/// `N1 E1 E2 K1 K2 FN` (object nodes, object-object edges, skeleton-object edges, affordance classes, sub-activity
/// classes, segment number); N1 object blocks `affordance obj_id` + 180 `index:value` pairs; the skeleton block
/// `sub_activity skel_id` + 630 pairs; E1 object-object blocks `aff1 aff2 obj1 obj2` + 200 pairs; E2
/// skeleton-object blocks `aff sub_activity obj_id` + 400 pairs. Indices are 1-based within a block and missing
/// indices are zero. The step's label is the skeleton block's sub-activity, 1..=10 in [`SUB_ACTIVITIES`] order.
/// Edge blocks are checked but not used.
pub fn load_cad120_segments(dir: &Path, opts: &Cad120SegmentOptions) -> Result<Dataset, DataError> {
    let with_objects = opts.features == SegmentFeatures::SkeletonAndObjects;
    if with_objects && opts.max_objects == 0 {
        return Err(DataError::new("max_objects must be at least 1 to include objects").at_field("max_objects"));
    }
    if fsutil::is_stdio(dir) {
        return Err(no_stdin_folder("segment feature"));
    }
    let limit = opts.max_input_bytes;
    let subjects = opts.activity_labels.as_deref().map(|p| subjects_from(p, limit)).transpose()?;
    // video id -> segment number -> (path, parsed segment)
    let mut videos: BTreeMap<String, BTreeMap<u64, (PathBuf, SegmentFile)>> = BTreeMap::new();
    for path in fsutil::sorted_entries(dir)? {
        if !path.is_file() || path.extension().is_none_or(|e| e != "txt") {
            continue;
        }
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let Some((video, number)) = segment_file_name(&stem) else { continue };
        let parsed = parse_segment_file(&fsutil::read_text(&path, limit)?, &path)?;
        let segments = videos.entry(video.to_string()).or_default();
        if let Some((other, _)) = segments.get(&number) {
            return Err(DataError::new(format!("segment {number} of video `{video}` is also in {}", other.display()))
                .at_path(&path));
        }
        segments.insert(number, (path, parsed));
    }
    if videos.is_empty() {
        return Err(DataError::new("no segment feature files `<video_id>_<segment>.txt` found").at_path(dir));
    }

    let mut feature_names: Vec<String> = (1..=SKELETON_FEATURES).map(|i| format!("skel_{i}")).collect();
    if with_objects {
        for k in 1..=opts.max_objects {
            feature_names.extend((1..=OBJECT_FEATURES).map(|i| format!("obj{k}_{i}")));
        }
    }
    let mut sequences = Vec::with_capacity(videos.len());
    for (video, segments) in videos {
        let group = match &subjects {
            None => None,
            Some(s) => Some(s.get(&video).cloned().ok_or_else(|| {
                let from = opts.activity_labels.as_deref().unwrap_or(dir);
                DataError::new(format!("video `{video}` has no subject in the activity labels")).at_path(from)
            })?),
        };
        let mut seq = Sequence { id: video, group, features: Vec::new(), labels: Vec::new(), observed: None };
        for (path, segment) in segments.values() {
            seq.features.extend_from_slice(&segment.skeleton);
            if with_objects {
                let mut slots = vec![0.0f32; opts.max_objects * OBJECT_FEATURES];
                let mut filled = vec![false; opts.max_objects];
                for (id, features) in &segment.objects {
                    let slot =
                        usize::try_from(*id).ok().filter(|i| (1..=opts.max_objects).contains(i)).ok_or_else(|| {
                            DataError::new(format!("object id {id} is not in 1..={}", opts.max_objects))
                                .at_path(path)
                                .at_field("obj_id")
                        })?;
                    if std::mem::replace(&mut filled[slot - 1], true) {
                        return Err(DataError::new(format!("object id {id} has two object blocks"))
                            .at_path(path)
                            .at_field("obj_id"));
                    }
                    slots[(slot - 1) * OBJECT_FEATURES..slot * OBJECT_FEATURES].copy_from_slice(features);
                }
                seq.features.extend_from_slice(&slots);
            }
            seq.labels.push(segment.label);
        }
        sequences.push(seq);
    }
    Ok(Dataset {
        name: opts.name.clone(),
        step: Step::Segment,
        feature_names,
        label_names: SUB_ACTIVITIES.iter().map(|s| s.to_string()).collect(),
        sequences,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fsutil::TempDir;
    use std::fs;

    fn fixtures() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cad120")
    }

    fn annotations() -> PathBuf {
        fixtures().join("annotations")
    }

    /// The fixture skeletons place joint `j` (1-based) of frame `f` at
    /// (100j + jf + 0.25(j mod 3), -50j + 3f + 0.5, 2500 + 7j - (j mod 4) f) mm.
    fn fixture_position(j: u64, f: u64) -> [f64; 3] {
        let (jf, ff) = (j as f64, f as f64);
        [
            100.0 * jf + jf * ff + 0.25 * (j % 3) as f64,
            -50.0 * jf + 3.0 * ff + 0.5,
            2500.0 + 7.0 * jf - (j % 4) as f64 * ff,
        ]
    }

    fn position(ds: &Dataset, seq: usize, t: usize, joint: &str) -> [f32; 3] {
        let f = ds.num_features();
        let i = ds.feature_names.iter().position(|n| *n == format!("joint_{joint}_x")).unwrap();
        let row = ds.sequences[seq].frame(t, f);
        [row[i], row[i + 1], row[i + 2]]
    }

    #[test]
    fn skeleton_videos_resampled_labelled_and_grouped() {
        let ds = load_cad120_skeleton(&annotations(), &Cad120Options::default()).unwrap();
        ds.validate().unwrap();
        assert_eq!(ds.step, Step::frames(5.0));
        assert_eq!(ds.label_names, SUB_ACTIVITIES);
        assert_eq!(ds.num_features(), 42);
        assert_eq!(ds.feature_names[..3], ["joint_HEAD_x", "joint_HEAD_y", "joint_HEAD_z"]);
        assert_eq!(ds.feature_names[3..6], ["joint_NECK_x", "joint_NECK_y", "joint_NECK_z"]);
        assert_eq!(ds.feature_names[6], "joint_L_SHOULDER_x"); // the torso is skipped
        assert_eq!(ds.feature_names[41], "joint_R_FOOT_z");
        // Sorted folder order: Subject1 before Subject3.
        assert_eq!(ds.sequences.len(), 2);
        let (a, b) = (&ds.sequences[0], &ds.sequences[1]);
        assert_eq!((a.id.as_str(), a.group.as_deref()), ("1204142858", Some("Subject1")));
        assert_eq!((b.id.as_str(), b.group.as_deref()), ("1130144242", Some("Subject3")));
        // Video A, frames 1..=32 sampled every 6th frame from frame 1: 1, 7, 13, 19, 25, 31. Frame 1 precedes the
        // first segment (3-10) and frame 13 is in the gap 13-16, so both are dropped; the short `moving` segment
        // 11-12 holds no sampled frame.
        assert_eq!(a.labels, [0, 2, 2, 6]); // reaching (7), pouring (19, 25), placing (31)
        // Video B starts at frame 4: samples 4 (null), 10 (eating), 16 (drinking).
        assert_eq!(b.labels, [8, 3, 4]);
    }

    #[test]
    fn skeleton_positions_are_torso_relative_metres() {
        let ds = load_cad120_skeleton(&annotations(), &Cad120Options::default()).unwrap();
        // Frame 7 of video A: HEAD (107.25, -28.5, 2500) mm, TORSO (321, -128.5, 2500) mm.
        assert_eq!(position(&ds, 0, 0, "HEAD"), [-0.21375, 0.1, 0.0]);
        // Frame 31: R_FOOT (1965, -656.5, 2512) mm, TORSO (393, -56.5, 2428) mm.
        assert_eq!(position(&ds, 0, 3, "R_FOOT"), [1.572, -0.6, 0.084]);
        // Every value matches the fixture formula at the sampled frames.
        for (seq, frames) in [(0, [7u64, 19, 25, 31].as_slice()), (1, [4, 10, 16].as_slice())] {
            for (t, &f) in frames.iter().enumerate() {
                let torso = fixture_position(3, f);
                for (j, joint) in JOINTS.iter().enumerate().filter(|&(j, _)| j != TORSO) {
                    let p = fixture_position(j as u64 + 1, f);
                    let want = [0, 1, 2].map(|c| ((p[c] - torso[c]) / 1000.0) as f32);
                    assert_eq!(position(&ds, seq, t, joint), want, "seq {seq} frame {f} {joint}");
                }
            }
        }
    }

    #[test]
    fn skeleton_orientations_optional() {
        let opts = Cad120Options { orientations: true, ..Cad120Options::default() };
        let ds = load_cad120_skeleton(&annotations(), &opts).unwrap();
        assert_eq!(ds.num_features(), 42 + 99);
        assert_eq!(ds.feature_names[42], "orient_HEAD_00");
        assert_eq!(ds.feature_names[46], "orient_HEAD_11");
        assert_eq!(ds.feature_names[140], "orient_R_KNEE_22");
        // Entry k of joint j at frame f is ((9j + k + f) mod 19 - 9) / 10: HEAD at frame 7 starts 0.7, 0.8, 0.9, -0.9.
        let row = ds.sequences[0].frame(0, ds.num_features());
        assert_eq!(row[42..46], [0.7, 0.8, 0.9, -0.9]);
        // R_KNEE (j = 11) entry 8 at frame 7: (99 + 8 + 7) mod 19 = 0 -> -0.9.
        assert_eq!(row[140], -0.9);
    }

    #[test]
    fn other_rates_and_a_separate_skeleton_folder() {
        // A flat folder with concatenated label files and the skeletons elsewhere.
        let tmp = TempDir::new("cad120");
        let (labels, skeletons) = (tmp.path().join("labels"), tmp.path().join("skeletons"));
        fs::create_dir_all(&labels).unwrap();
        fs::create_dir_all(&skeletons).unwrap();
        let a = annotations().join("Subject1_annotations/making_cereal");
        let b = annotations().join("Subject3_annotations/having_meal");
        for name in ["labeling.txt", "activityLabel.txt"] {
            let text = fs::read_to_string(a.join(name)).unwrap() + &fs::read_to_string(b.join(name)).unwrap();
            fs::write(labels.join(name), text).unwrap();
        }
        fs::copy(a.join("1204142858.txt"), skeletons.join("1204142858.txt")).unwrap();
        fs::copy(b.join("1130144242.txt"), skeletons.join("1130144242.txt")).unwrap();
        let opts = Cad120Options { skeleton_dir: Some(skeletons.clone()), rate_hz: 10.0, ..Cad120Options::default() };
        let ds = load_cad120_skeleton(&labels, &opts).unwrap();
        assert_eq!(ds.step, Step::frames(10.0));
        // Every 3rd frame of A from 1: 1 (dropped) 4 7 10 (reaching) 13 16 (gap) 19 22 25 (pouring) 28 31 (placing).
        assert_eq!(ds.sequences[0].labels, [0, 0, 0, 2, 2, 2, 6, 6]);
        assert_eq!(ds.sequences[1].group.as_deref(), Some("Subject3"));
        // Without the skeleton folder the files are looked for next to labeling.txt.
        let err = load_cad120_skeleton(&labels, &Cad120Options::default()).unwrap_err();
        assert_eq!(err.path, Some(labels.join("1204142858.txt")));
        // 7 Hz from 30 Hz: the nearest-frame rule copes with non-integer ratios too.
        let opts = Cad120Options { skeleton_dir: Some(skeletons), rate_hz: 7.0, ..Cad120Options::default() };
        let ds = load_cad120_skeleton(&labels, &opts).unwrap();
        // step 30/7 = 4.2857: instants 1, 5.29, 9.57, 13.86, 18.14, 22.43, 26.71, 31 -> frames 1 5 10 14 18 22 27 31.
        assert_eq!(ds.sequences[0].labels, [0, 0, 2, 2, 6, 6]);
    }

    /// Writes a one-folder CAD-120 set with the given file contents and returns the error of loading it.
    fn load_err(labeling: &str, activity: Option<&str>, skeleton: &str) -> DataError {
        let tmp = TempDir::new("cad120");
        fs::write(tmp.path().join("labeling.txt"), labeling).unwrap();
        if let Some(a) = activity {
            fs::write(tmp.path().join("activityLabel.txt"), a).unwrap();
        }
        fs::write(tmp.path().join("v1.txt"), skeleton).unwrap();
        let mut err = load_cad120_skeleton(tmp.path(), &Cad120Options::default()).unwrap_err();
        // Keep only the file name so assertions do not depend on the temporary folder.
        err.path = err.path.and_then(|p| p.file_name().map(PathBuf::from));
        err
    }

    fn skeleton_row(frame: u64) -> String {
        let mut row = frame.to_string();
        for _ in 1..SKELETON_ROW_VALUES {
            row.push_str(",1");
        }
        row + ",\n"
    }

    #[test]
    fn bad_skeleton_inputs_are_located() {
        let good = skeleton_row(1) + &skeleton_row(2) + "END\n";
        let lab = "v1,1,2,reaching,x\n";
        let e = load_err("v1,1,2,running,x\n", None, &good);
        assert_eq!((e.path, e.line, e.field.as_deref()), (Some("labeling.txt".into()), Some(1), Some("sub_activity")));
        let e = load_err("v1,0,2,reaching\n", None, &good);
        assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("start_frame")));
        let e = load_err("\nv1,5,2,reaching\n", None, &good);
        assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("end_frame")));
        let e = load_err("v1,1,2\n", None, &good);
        assert_eq!(e.line, Some(1));
        let e = load_err(lab, Some("v2,act,Subject1,\n"), &good);
        assert_eq!(e.path, Some("activityLabel.txt".into()));
        assert!(e.message.contains("`v1`"), "{e}");
        let e = load_err(lab, Some("v1,act\n"), &good);
        assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("subject")));
        let e = load_err(lab, None, &(skeleton_row(1) + "1,2,3\n"));
        assert_eq!((e.path.clone(), e.line), (Some("v1.txt".into()), Some(2)));
        assert!(e.message.contains("expected 171 values"), "{e}");
        let e = load_err(lab, None, &(skeleton_row(2) + &skeleton_row(2)));
        assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("frame")));
        let e = load_err(lab, None, &skeleton_row(1).replacen(",1", ",nan", 5));
        assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("value 2")));
        let e = load_err(lab, None, &skeleton_row(1).replacen("1,", "x,", 1));
        assert_eq!(e.field.as_deref(), Some("frame"));
        let e = load_err(lab, None, "END\n");
        assert!(e.message.contains("no frames"), "{e}");
        let e = load_err("v1,100,200,reaching\n", None, &good);
        assert!(e.message.contains("no resampled frame"), "{e}");
        let tmp = TempDir::new("cad120");
        let e = load_cad120_skeleton(tmp.path(), &Cad120Options::default()).unwrap_err();
        assert!(e.message.contains("no labeling.txt"), "{e}");
        let e = load_cad120_skeleton(&annotations(), &Cad120Options { rate_hz: 0.0, ..Cad120Options::default() });
        assert_eq!(e.unwrap_err().field.as_deref(), Some("rate_hz"));
    }

    #[test]
    fn holes_in_a_recording_skip_instants() {
        let tmp = TempDir::new("cad120");
        fs::write(tmp.path().join("labeling.txt"), "v1,1,30,reaching\n").unwrap();
        let rows: String = [1, 2, 3, 20, 21].iter().map(|&f| skeleton_row(f)).collect();
        fs::write(tmp.path().join("v1.txt"), rows + "END\n").unwrap();
        let ds = load_cad120_skeleton(tmp.path(), &Cad120Options::default()).unwrap();
        // Instants 1, 7, 13, 19: 7 and 13 have no frame within 3 (nearest 3 and 20), 19 takes frame 20.
        assert_eq!(ds.sequences[0].labels, [0, 0]);
        assert_eq!(ds.sequences[0].group, None);
    }

    #[test]
    fn touching_segments_give_the_shared_frame_to_the_later_one() {
        let segs = [Cad120Segment { start: 1, end: 10, label: 0 }, Cad120Segment { start: 10, end: 20, label: 1 }];
        assert_eq!(label_at(&segs, 9), Some(0));
        assert_eq!(label_at(&segs, 10), Some(1));
        assert_eq!(label_at(&segs, 21), None);
    }

    fn segment_opts(features: SegmentFeatures) -> Cad120SegmentOptions {
        Cad120SegmentOptions { features, activity_labels: Some(annotations()), ..Cad120SegmentOptions::default() }
    }

    #[test]
    fn segment_skeleton_features() {
        let ds = load_cad120_segments(&fixtures().join("segments"), &segment_opts(SegmentFeatures::Skeleton)).unwrap();
        ds.validate().unwrap();
        assert_eq!(ds.num_features(), 630);
        assert_eq!((ds.feature_names[0].as_str(), ds.feature_names[629].as_str()), ("skel_1", "skel_630"));
        assert_eq!(ds.sequences.len(), 2);
        let (b, a) = (&ds.sequences[0], &ds.sequences[1]); // sorted by video id
        assert_eq!((b.id.as_str(), b.group.as_deref()), ("1130144242", Some("Subject3")));
        assert_eq!((a.id.as_str(), a.group.as_deref()), ("1204142858", Some("Subject1")));
        // Segments 1, 2, 10 in numeric order: reaching, moving, pouring.
        assert_eq!(a.labels, [0, 1, 2]);
        assert_eq!(b.labels, [8, 4]); // null, drinking
        // Segment 1 of A lists all 630 values, (i mod 7) / 4, wrapped over lines.
        let s1 = a.frame(0, 630);
        assert_eq!((s1[0], s1[5], s1[6], s1[628], s1[629]), (0.25, 1.5, 0.0, 1.5, 0.0));
        assert!(s1.iter().enumerate().all(|(i, &v)| v == ((i + 1) % 7) as f32 / 4.0));
        // Segment 2 names only indices 1 and 630.
        let s2 = a.frame(1, 630);
        assert_eq!((s2[0], s2[629]), (1.0, 2.5));
        assert_eq!(s2[1..629].iter().filter(|&&v| v != 0.0).count(), 0);
        assert_eq!(b.frame(0, 630)[..3], [0.5, 1.0, 0.0]);
        assert_eq!(b.frame(1, 630)[628], 1.0);
    }

    #[test]
    fn segment_object_features_by_object_id() {
        let ds = load_cad120_segments(&fixtures().join("segments"), &segment_opts(SegmentFeatures::SkeletonAndObjects))
            .unwrap();
        assert_eq!(ds.num_features(), 630 + 5 * 180);
        let col = |name: &str| ds.feature_names.iter().position(|n| n == name).unwrap();
        assert_eq!(col("obj1_1"), 630);
        assert_eq!(col("obj5_180"), 1529);
        let a = &ds.sequences[1];
        let at = |t: usize, name: &str| a.frame(t, ds.num_features())[col(name)];
        // Segment 1 lists object 2 (sparse), object 1 (full: 1 at multiples of 3), object 3 (split over lines).
        assert_eq!((at(0, "obj1_3"), at(0, "obj1_4"), at(0, "obj1_180")), (1.0, 0.0, 1.0));
        assert_eq!((at(0, "obj2_1"), at(0, "obj2_2"), at(0, "obj2_3"), at(0, "obj2_180")), (1.0, 0.5, 0.0, 1.0));
        assert_eq!((at(0, "obj3_5"), at(0, "obj3_7"), at(0, "obj3_6")), (1.0, 0.25, 0.0));
        assert_eq!((at(1, "obj1_4"), at(1, "obj2_6"), at(1, "obj3_8")), (1.0, 1.0, 1.0));
        assert_eq!((at(2, "obj3_2"), at(2, "obj1_3"), at(2, "obj2_1")), (1.0, 1.0, 0.75));
        // Objects 4 and 5 are absent in every segment: zeros.
        let row = a.frame(0, ds.num_features());
        assert!(row[col("obj4_1")..].iter().all(|&v| v == 0.0));
        // Video B has one object.
        let b = &ds.sequences[0];
        assert_eq!(b.frame(0, ds.num_features())[col("obj1_10")], 1.0);
        assert!(b.frame(0, ds.num_features())[col("obj2_1")..].iter().all(|&v| v == 0.0));
        // Fewer slots than object ids is an error naming the file.
        let opts = Cad120SegmentOptions { max_objects: 2, ..segment_opts(SegmentFeatures::SkeletonAndObjects) };
        let err = load_cad120_segments(&fixtures().join("segments"), &opts).unwrap_err();
        assert_eq!(err.field.as_deref(), Some("obj_id"));
        assert!(err.path.unwrap().ends_with("1204142858_1.txt"));
    }

    #[test]
    fn segment_groups_are_optional() {
        let opts = Cad120SegmentOptions::default();
        let ds = load_cad120_segments(&fixtures().join("segments"), &opts).unwrap();
        assert!(ds.sequences.iter().all(|s| s.group.is_none()));
        let file = annotations().join("Subject1_annotations/making_cereal/activityLabel.txt");
        let opts = Cad120SegmentOptions { activity_labels: Some(file.clone()), ..opts };
        let err = load_cad120_segments(&fixtures().join("segments"), &opts).unwrap_err();
        assert!(err.message.contains("1130144242"), "{err}");
        assert_eq!(err.path, Some(file));
    }

    #[test]
    fn segment_file_names() {
        assert_eq!(segment_file_name("1204142858_10"), Some(("1204142858", 10)));
        assert_eq!(segment_file_name("1204142858_1_2"), None);
        assert_eq!(segment_file_name("readme"), None);
        assert_eq!(segment_file_name("_3"), None);
        assert_eq!(segment_file_name("a_b"), None);
    }

    fn parse_err(text: &str) -> DataError {
        match parse_segment_file(text, Path::new("v_1.txt")) {
            Ok(_) => panic!("must fail: {text:?}"),
            Err(e) => e,
        }
    }

    #[test]
    fn bad_segment_files_are_located() {
        let e = parse_err("1 0 0 12 10\n");
        assert!(e.message.contains("file ends"), "{e}");
        assert_eq!(e.field.as_deref(), Some("FN (segment number)"));
        let e = parse_err("1 0 0 12 10 1\n3 1 1:1\n2 1 1:1 2:x\n");
        assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("skeleton block")));
        assert!(e.message.contains("`x` is not a finite number"), "{e}");
        let e = parse_err("0 0 0 12 10 1\n2 1 631:1\n");
        assert!(e.message.contains("not in 1..=630"), "{e}");
        let e = parse_err("0 0 0 12 10 1\n2 1 0:1\n");
        assert!(e.message.contains("not in 1..=630"), "{e}");
        let e = parse_err("0 0 0 12 10 1\n2 1 5:1 5:0\n");
        assert!(e.message.contains("appears twice"), "{e}");
        let e = parse_err("0 0 0 12 10 1\n11 1\n");
        assert!(e.message.contains("sub-activity class 11"), "{e}");
        assert_eq!(e.line, Some(2));
        let e = parse_err("0 0 0 12 10 1\n0 1\n");
        assert!(e.message.contains("sub-activity class 0"), "{e}");
        let e = parse_err("0 0 0 12 10 1\n2 1 5:1\n\n7\n");
        assert_eq!((e.line, e.field.as_deref()), (Some(4), Some("end of file")));
        let e = parse_err("0 0 0 12 10 1\n2 1 5:\n");
        assert!(e.message.contains("no value"), "{e}");
        let e = parse_err("0 1 0 12 10 1\n2 1\n1 2 1:1\n");
        assert_eq!(e.field.as_deref(), Some("object-object edge block 1"));
        assert!(e.message.contains("too few values"), "{e}");
        let e = parse_err("0 0 0 12 -10 1\n");
        assert!(e.message.contains("not a non-negative integer"), "{e}");
        // Tolerated: tokens split over lines and spaces around colons.
        let ok = parse_segment_file("0\n0 0\n12 10 1 2\n1 3\n:\n0.5 4 :1", Path::new("v_1.txt")).unwrap();
        assert_eq!((ok.label, ok.skeleton[2], ok.skeleton[3]), (1, 0.5, 1.0));
    }

    #[test]
    fn missing_segment_folder_and_empty_folder() {
        let tmp = TempDir::new("cad120");
        let e = load_cad120_segments(&tmp.path().join("none"), &Cad120SegmentOptions::default()).unwrap_err();
        assert!(e.message.contains("cannot list"), "{e}");
        let e = load_cad120_segments(tmp.path(), &Cad120SegmentOptions::default()).unwrap_err();
        assert!(e.message.contains("no segment feature files"), "{e}");
    }

    #[test]
    fn every_file_read_is_bounded_and_folders_are_not_standard_input() {
        assert_eq!(Cad120Options::default().max_input_bytes, DEFAULT_MAX_INPUT_BYTES);
        assert_eq!(Cad120SegmentOptions::default().max_input_bytes, DEFAULT_MAX_INPUT_BYTES);
        // The fixtures read within their sizes; one byte less than the largest file is refused naming it.
        let largest = |dir: &Path| {
            let mut files: Vec<(u64, PathBuf)> = Vec::new();
            let mut stack = vec![dir.to_path_buf()];
            while let Some(d) = stack.pop() {
                for p in fsutil::sorted_entries(&d).unwrap() {
                    if p.is_dir() {
                        stack.push(p);
                    } else if p.extension().is_some_and(|e| e == "txt") {
                        files.push((fs::metadata(&p).unwrap().len(), p));
                    }
                }
            }
            files.into_iter().max().unwrap()
        };
        let (len, file) = largest(&annotations());
        let opts = Cad120Options { max_input_bytes: len, ..Cad120Options::default() };
        load_cad120_skeleton(&annotations(), &opts).unwrap();
        let opts = Cad120Options { max_input_bytes: len - 1, ..Cad120Options::default() };
        let e = load_cad120_skeleton(&annotations(), &opts).unwrap_err();
        assert_eq!(e.path.as_deref(), Some(file.as_path()));
        assert!(e.message.contains("--max-input-mib"), "{e}");

        let segments = fixtures().join("segments");
        if segments.is_dir() {
            let (len, file) = largest(&segments);
            let opts = Cad120SegmentOptions { max_input_bytes: len - 1, ..Cad120SegmentOptions::default() };
            let e = load_cad120_segments(&segments, &opts).unwrap_err();
            assert_eq!(e.path.as_deref(), Some(file.as_path()));
        }

        let dash = Path::new("-");
        let e = load_cad120_skeleton(dash, &Cad120Options::default()).unwrap_err().to_string();
        assert!(e.starts_with("<stdin>: a CAD-120 annotation folder cannot be read from standard input"), "{e}");
        let opts = Cad120Options { skeleton_dir: Some(dash.into()), ..Cad120Options::default() };
        let e = load_cad120_skeleton(&annotations(), &opts).unwrap_err().to_string();
        assert!(e.contains("skeleton folder cannot be read from standard input"), "{e}");
        let e = load_cad120_segments(dash, &Cad120SegmentOptions::default()).unwrap_err().to_string();
        assert!(e.contains("segment feature folder cannot be read from standard input"), "{e}");
    }
}
