//! The CAD-120 annotation tree as released, read whole: every `activityLabel.txt` and `labeling.txt` below a folder
//! ([`read_cad120_annotations`]), and a cross-check of a segment data set such as `segments.csv` against it
//! ([`cross_check_segments`]).
//!
//! What the real release holds (`../shared/data/cad120-real/annotations`, counted from the files) and so what the
//! reader accepts:
//!
//! * 40 folders `Subject{1,3,4,5}_annotations/<activity>/`, each with one `activityLabel.txt` and one `labeling.txt`
//!   listing the same videos in the same order; 124 videos, 1 191 segments; every video in exactly one folder.
//! * `activityLabel.txt` rows `video,activity,subject,1:<object>,2:<object>,...,` end in a comma; the activity
//!   names are the release's short ones (`cereal`, `takeout`, `bending`, ...), not the folder names
//!   (`making_cereal`, ...), and the subjects are written in lower case (`subject1`).
//! * `labeling.txt` rows `video,start,end,sub_activity,<one affordance per object>` have no trailing comma; the
//!   affordance count always equals the video's object count. 167 segments are labelled `null`.
//! * 28 videos start their first segment after frame 1 (the frames before it are unlabelled; not recorded).
//! * 5 videos have a gap between two segments (frames no segment covers): 1204142616, 0510142336, 1204174554 (100
//!   frames), 1204175712, 0510172333. Recorded as [`QuirkKind::Gap`].
//! * 1 video has two segments sharing a frame: 1130151154, `123,151,placing` then `151,169,null`. Recorded as
//!   [`QuirkKind::SharedFrame`] (the skeleton loader gives such a frame to the later segment).
//! * No video is listed twice, no segments are out of order or overlap by more than one frame, no labelled video is
//!   missing from the activity labels. Video 0505003751, which the README says has no subject in the packed source
//!   of `segments.csv`, is not in these annotation files either.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

use super::{Cad120Segment, SUB_ACTIVITIES, dirs_containing, fields, no_stdin_folder, parse_labeling_row};
use crate::data::{DataError, Dataset, Sequence, fsutil};

/// The annotation file of the high-level activity, subject and objects of each video.
pub const ACTIVITY_LABEL_FILE: &str = "activityLabel.txt";
/// The annotation file of each video's segments.
pub const LABELING_FILE: &str = "labeling.txt";

/// One video of an annotation tree: what its `activityLabel.txt` row and its `labeling.txt` rows say.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cad120AnnotatedVideo {
    /// Video id (ten digits in CAD-120, leading zero kept).
    pub id: String,
    /// Subject as written in `activityLabel.txt` (`subject1` in the release); `None` when no `activityLabel.txt`
    /// lists the video ([`QuirkKind::NoActivityLabel`]).
    pub subject: Option<String>,
    /// High-level activity as written in `activityLabel.txt` (`cereal`, `takeout`, ...); `None` as for `subject`.
    pub activity: Option<String>,
    /// Object names, in id order: `objects[k - 1]` is the `k:<name>` field (object `k` fills slot `k` of the
    /// segment features). Empty when the video is in no `activityLabel.txt`.
    pub objects: Vec<String>,
    /// The segments in file order (which the reader checks is increasing frame order).
    pub segments: Vec<Cad120Segment>,
    /// Per segment, the affordance columns that follow the sub-activity in `labeling.txt` (one per object in the
    /// release: `reachable`, `stationary`, ...), as written. `affordances[i]` belongs to `segments[i]`.
    pub affordances: Vec<Vec<String>>,
    /// The `activityLabel.txt` that lists the video, if any.
    pub activity_label_file: Option<PathBuf>,
    /// The `labeling.txt` that holds its segments, if any.
    pub labeling_file: Option<PathBuf>,
}

/// Something the reader accepted but a user of the annotations may want to know, with where it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AnnotationQuirk {
    /// The file.
    pub path: PathBuf,
    /// 1-based line in it.
    pub line: usize,
    /// The video.
    pub video: String,
    /// What it is.
    pub kind: QuirkKind,
}

/// The kinds of [`AnnotationQuirk`]. Segment numbers are 1-based, in the video's order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum QuirkKind {
    /// Frames `from..=to` between segment `segment - 1` and `segment` belong to no segment.
    Gap {
        /// The later of the two segments.
        segment: usize,
        /// First unlabelled frame.
        from: u64,
        /// Last unlabelled frame.
        to: u64,
    },
    /// Segment `segment` starts on the last frame of segment `segment - 1`.
    SharedFrame {
        /// The later of the two segments.
        segment: usize,
        /// The shared frame.
        frame: u64,
    },
    /// Segment `segment` has `affordances` affordance columns, the video `objects` objects.
    AffordanceCount {
        /// The segment.
        segment: usize,
        /// Affordance columns found.
        affordances: usize,
        /// Objects listed in `activityLabel.txt`.
        objects: usize,
    },
    /// The video has segments but no `activityLabel.txt` lists it: it has no subject, activity or objects.
    NoActivityLabel,
    /// An `activityLabel.txt` lists the video but no `labeling.txt` has segments of it.
    NoSegments,
    /// The video is listed again, with the same data, after `path`:`line`; the repetition is ignored.
    Repeated {
        /// The first listing's file.
        path: PathBuf,
        /// The first listing's line.
        line: usize,
    },
}

/// Every video of an annotation tree, sorted by id, with what the reader accepted and recorded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cad120Annotations {
    /// The folder read.
    pub root: PathBuf,
    /// Every `activityLabel.txt` read, sorted.
    pub activity_label_files: Vec<PathBuf>,
    /// Every `labeling.txt` read, sorted.
    pub labeling_files: Vec<PathBuf>,
    /// The videos, sorted by id, each once.
    pub videos: Vec<Cad120AnnotatedVideo>,
    /// The quirks, sorted by file and line.
    pub quirks: Vec<AnnotationQuirk>,
}

impl Cad120Annotations {
    /// The video called `id`, if any.
    pub fn video(&self, id: &str) -> Option<&Cad120AnnotatedVideo> {
        self.videos.binary_search_by(|v| v.id.as_str().cmp(id)).ok().map(|i| &self.videos[i])
    }

    /// The number of segments of all videos.
    pub fn num_segments(&self) -> usize {
        self.videos.iter().map(|v| v.segments.len()).sum()
    }
}

/// An `activityLabel.txt` row.
struct ActivityRow {
    activity: String,
    subject: String,
    objects: Vec<String>,
    path: PathBuf,
    line: usize,
}

/// A video's rows in one `labeling.txt`.
struct LabelingRows {
    path: PathBuf,
    segments: Vec<Cad120Segment>,
    affordances: Vec<Vec<String>>,
    lines: Vec<usize>,
}

/// Reads every `activityLabel.txt` and `labeling.txt` at or below `root` (searched four folder levels deep, in
/// sorted path order; the released layout is `Subject<N>_annotations/<activity>/`), each file of at most
/// `max_input_bytes`, and joins them by video id: a video's subject, activity and objects come from the
/// `activityLabel.txt` that lists it, its segments from the `labeling.txt` that labels it, wherever the two are.
///
/// Lines: blank lines and `END` lines are skipped; fields are trimmed (so CRLF line ends are fine) and one trailing
/// empty field (a trailing comma) is dropped. Affordance columns are kept as written, not checked against a list.
///
/// Refused, with the file, line and field: a row with too few fields or an empty id, activity or subject; an object
/// field that is not `<k>:<name>` with `k` its position (1, 2, ...); a frame number that is not an integer of at
/// least 1; a segment that ends before it starts; a sub-activity outside [`SUB_ACTIVITIES`] (any letter case); a
/// segment that does not start after the start of the video's previous segment (out of order), or that starts
/// before the previous one ends (an overlap of two frames or more); a video listed twice, in one file or two, with
/// different data (`activityLabel.txt`: activity, subject or objects; `labeling.txt`: its segments, in two files).
/// A video's rows in one `labeling.txt` need not be contiguous: they are its segments in file order.
///
/// Accepted and recorded in [`Cad120Annotations::quirks`] (see [`QuirkKind`]), because the real release has some
/// or because they lose nothing: a gap between segments, a segment starting on its predecessor's last frame, an
/// affordance count other than the object count, a video with segments but no `activityLabel.txt` entry (no
/// subject), a video listed but without segments, and a listing repeated with identical data.
///
/// A `root` that is not a folder, has neither file below it, or is `-` is an error.
pub fn read_cad120_annotations(root: &Path, max_input_bytes: u64) -> Result<Cad120Annotations, DataError> {
    if fsutil::is_stdio(root) {
        return Err(no_stdin_folder("annotation"));
    }
    let mut texts = [Vec::new(), Vec::new()];
    for (file, texts) in [ACTIVITY_LABEL_FILE, LABELING_FILE].into_iter().zip(&mut texts) {
        for dir in dirs_containing(root, file)? {
            let path = dir.join(file);
            let text = fsutil::read_text(&path, max_input_bytes)?;
            texts.push((path, text));
        }
    }
    let [activity_labels, labelings] = texts;
    if activity_labels.is_empty() && labelings.is_empty() {
        return Err(DataError::new(format!(
            "no {LABELING_FILE} or {ACTIVITY_LABEL_FILE} found in this folder or below"
        ))
        .at_path(root));
    }
    annotations_from_texts(root, &activity_labels, &labelings)
}

/// [`read_cad120_annotations`] on files already read: `(path, text)` of each `activityLabel.txt` and `labeling.txt`,
/// in the order to read them (the paths name them in errors and in the result).
pub(crate) fn annotations_from_texts(
    root: &Path,
    activity_labels: &[(PathBuf, String)],
    labelings: &[(PathBuf, String)],
) -> Result<Cad120Annotations, DataError> {
    let mut quirks = Vec::new();
    let mut listed: BTreeMap<String, ActivityRow> = BTreeMap::new();
    for (path, text) in activity_labels {
        parse_activity_file(text, path, &mut listed, &mut quirks)?;
    }
    let mut labelled: BTreeMap<String, LabelingRows> = BTreeMap::new();
    for (path, text) in labelings {
        for (video, rows) in parse_labeling_file(text, path, &mut quirks)? {
            match labelled.get(&video) {
                None => {
                    labelled.insert(video, rows);
                }
                Some(first) if first.segments == rows.segments && first.affordances == rows.affordances => {
                    let (path, line) = (first.path.clone(), first.lines[0]);
                    quirks.push(AnnotationQuirk {
                        path: rows.path,
                        line: rows.lines[0],
                        video,
                        kind: QuirkKind::Repeated { path, line },
                    });
                }
                Some(first) => {
                    return Err(DataError::new(format!(
                        "video `{video}` is also labelled in {} (line {}), with other segments",
                        first.path.display(),
                        first.lines[0]
                    ))
                    .at_path(&rows.path)
                    .at_line(rows.lines[0])
                    .at_field("video_id"));
                }
            }
        }
    }

    let ids: BTreeSet<&String> = listed.keys().chain(labelled.keys()).collect();
    let mut videos = Vec::with_capacity(ids.len());
    for id in ids {
        let row = listed.get(id);
        let rows = labelled.get(id);
        let mut video = Cad120AnnotatedVideo {
            id: id.clone(),
            subject: row.map(|r| r.subject.clone()),
            activity: row.map(|r| r.activity.clone()),
            objects: row.map(|r| r.objects.clone()).unwrap_or_default(),
            segments: Vec::new(),
            affordances: Vec::new(),
            activity_label_file: row.map(|r| r.path.clone()),
            labeling_file: rows.map(|r| r.path.clone()),
        };
        let quirk = |path: &Path, line: usize, kind: QuirkKind| AnnotationQuirk {
            path: path.to_path_buf(),
            line,
            video: id.clone(),
            kind,
        };
        match (row, rows) {
            (Some(row), None) => quirks.push(quirk(&row.path, row.line, QuirkKind::NoSegments)),
            (None, Some(rows)) => quirks.push(quirk(&rows.path, rows.lines[0], QuirkKind::NoActivityLabel)),
            (Some(row), Some(rows)) => {
                for (i, (affordances, &line)) in rows.affordances.iter().zip(&rows.lines).enumerate() {
                    if affordances.len() != row.objects.len() {
                        let kind = QuirkKind::AffordanceCount {
                            segment: i + 1,
                            affordances: affordances.len(),
                            objects: row.objects.len(),
                        };
                        quirks.push(quirk(&rows.path, line, kind));
                    }
                }
            }
            (None, None) => {}
        }
        if let Some(rows) = rows {
            video.segments = rows.segments.clone();
            video.affordances = rows.affordances.clone();
        }
        videos.push(video);
    }
    quirks.sort_by(|a, b| (&a.path, a.line, &a.video).cmp(&(&b.path, b.line, &b.video)));
    let files = |texts: &[(PathBuf, String)]| {
        let mut paths: Vec<PathBuf> = texts.iter().map(|(p, _)| p.clone()).collect();
        paths.sort();
        paths
    };
    Ok(Cad120Annotations {
        root: root.to_path_buf(),
        activity_label_files: files(activity_labels),
        labeling_files: files(labelings),
        videos,
        quirks,
    })
}

/// Parses one `activityLabel.txt` into `listed` (see [`read_cad120_annotations`] for what is refused).
fn parse_activity_file(
    text: &str,
    path: &Path,
    listed: &mut BTreeMap<String, ActivityRow>,
    quirks: &mut Vec<AnnotationQuirk>,
) -> Result<(), DataError> {
    for (i, line) in text.lines().enumerate() {
        let f = fields(line);
        if f.is_empty() || f == [""] || f == ["END"] {
            continue;
        }
        let err = |msg: String, field: &str| DataError::new(msg).at_path(path).at_line(i + 1).at_field(field);
        if f.len() < 3 {
            return Err(err(
                format!("expected `video_id,activity,subject,1:<object>,...`, found {} fields", f.len()),
                "subject",
            ));
        }
        for (k, field) in [(0, "video_id"), (1, "activity"), (2, "subject")] {
            if f[k].is_empty() {
                return Err(err(format!("empty {field}"), field));
            }
        }
        let mut objects = Vec::with_capacity(f.len() - 3);
        for (k, o) in f[3..].iter().enumerate() {
            let name = o
                .split_once(':')
                .filter(|(n, name)| n.trim().parse::<usize>().ok() == Some(k + 1) && !name.trim().is_empty())
                .map(|(_, name)| name.trim().to_string())
                .ok_or_else(|| err(format!("object {}: expected `{}:<name>`, found `{o}`", k + 1, k + 1), "objects"))?;
            objects.push(name);
        }
        let row = ActivityRow {
            activity: f[1].to_string(),
            subject: f[2].to_string(),
            objects,
            path: path.to_path_buf(),
            line: i + 1,
        };
        match listed.get(f[0]) {
            None => {
                listed.insert(f[0].to_string(), row);
            }
            Some(first)
                if (&first.activity, &first.subject, &first.objects) == (&row.activity, &row.subject, &row.objects) =>
            {
                let kind = QuirkKind::Repeated { path: first.path.clone(), line: first.line };
                quirks.push(AnnotationQuirk { path: path.to_path_buf(), line: i + 1, video: f[0].to_string(), kind });
            }
            Some(first) => {
                return Err(err(
                    format!(
                        "video `{}` is also listed in {} (line {}) as {}, {} with {} objects",
                        f[0],
                        first.path.display(),
                        first.line,
                        first.activity,
                        first.subject,
                        first.objects.len()
                    ),
                    "video_id",
                ));
            }
        }
    }
    Ok(())
}

/// Parses one `labeling.txt`: each video's rows in file order (see [`read_cad120_annotations`]), videos in order of
/// first appearance. Gaps and shared frames go to `quirks`.
fn parse_labeling_file(
    text: &str,
    path: &Path,
    quirks: &mut Vec<AnnotationQuirk>,
) -> Result<Vec<(String, LabelingRows)>, DataError> {
    let mut videos: Vec<(String, LabelingRows)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let f = fields(line);
        if f.is_empty() || f == [""] || f == ["END"] {
            continue;
        }
        let err = |msg: String, field: &str| DataError::new(msg).at_path(path).at_line(i + 1).at_field(field);
        let Cad120Segment { start, end, label } = parse_labeling_row(&f, path, i + 1)?;
        let index = match videos.iter().position(|(v, _)| v == f[0]) {
            Some(index) => index,
            None => {
                let rows = LabelingRows {
                    path: path.to_path_buf(),
                    segments: Vec::new(),
                    affordances: Vec::new(),
                    lines: Vec::new(),
                };
                videos.push((f[0].to_string(), rows));
                videos.len() - 1
            }
        };
        let rows = &mut videos[index].1;
        let segment = rows.segments.len() + 1;
        if let (Some(prev), Some(&prev_line)) = (rows.segments.last(), rows.lines.last()) {
            let previous = format!(
                "segment {} of video `{}` (line {prev_line}, frames {}-{})",
                segment - 1,
                f[0],
                prev.start,
                prev.end
            );
            let quirk = |kind| AnnotationQuirk { path: path.to_path_buf(), line: i + 1, video: f[0].to_string(), kind };
            if start <= prev.start {
                return Err(err(
                    format!(
                        "segment (frames {start}-{end}) does not start after the start of {previous}: out of order"
                    ),
                    "start_frame",
                ));
            } else if start < prev.end {
                return Err(err(
                    format!("segment (frames {start}-{end}) overlaps {previous} by {} frames", prev.end - start + 1),
                    "start_frame",
                ));
            } else if start == prev.end {
                quirks.push(quirk(QuirkKind::SharedFrame { segment, frame: start }));
            } else if start > prev.end + 1 {
                quirks.push(quirk(QuirkKind::Gap { segment, from: prev.end + 1, to: start - 1 }));
            }
        }
        rows.segments.push(Cad120Segment { start, end, label });
        rows.affordances.push(f[4..].iter().map(|s| s.to_string()).collect());
        rows.lines.push(i + 1);
    }
    Ok(videos)
}

impl fmt::Display for QuirkKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QuirkKind::Gap { segment, from, to } => write!(
                f,
                "frames {from}-{to} between segments {} and {segment} belong to no segment",
                segment.saturating_sub(1)
            ),
            QuirkKind::SharedFrame { segment, frame } => {
                write!(f, "segments {} and {segment} share frame {frame}", segment.saturating_sub(1))
            }
            QuirkKind::AffordanceCount { segment, affordances, objects } => {
                write!(f, "segment {segment} has {affordances} affordance columns for {objects} objects")
            }
            QuirkKind::NoActivityLabel => {
                write!(f, "has segments but no {ACTIVITY_LABEL_FILE} lists it (no subject, activity or objects)")
            }
            QuirkKind::NoSegments => write!(f, "is listed but no {LABELING_FILE} has segments of it"),
            QuirkKind::Repeated { path, line } => {
                write!(f, "is listed again with the same data as {}:{line} (ignored)", path.display())
            }
        }
    }
}

impl fmt::Display for AnnotationQuirk {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: video {} {}", self.path.display(), self.line, self.video, self.kind)
    }
}

/// A summary line (videos, segments, files, subjects), then one line per quirk.
impl fmt::Display for Cad120Annotations {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let subjects: BTreeSet<&str> = self.videos.iter().filter_map(|v| v.subject.as_deref()).collect();
        writeln!(
            f,
            "{}: {} videos, {} segments, {} subjects, from {} {LABELING_FILE} and {} {ACTIVITY_LABEL_FILE} files",
            self.root.display(),
            self.videos.len(),
            self.num_segments(),
            subjects.len(),
            self.labeling_files.len(),
            self.activity_label_files.len()
        )?;
        match self.quirks.len() {
            0 => writeln!(f, "no quirks"),
            n => {
                writeln!(f, "{n} quirks (accepted):")?;
                self.quirks.iter().try_for_each(|q| writeln!(f, "  {q}"))
            }
        }
    }
}

/// How a segment data set (one sequence per video, one step per segment) compares with the annotations:
/// [`cross_check_segments`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SegmentCrossCheck {
    /// Videos in the annotations.
    pub videos_annotated: usize,
    /// Distinct sequence ids in the data set.
    pub videos_with_features: usize,
    /// Videos in both.
    pub videos_in_both: usize,
    /// Segments of all annotated videos.
    pub segments_annotated: usize,
    /// Steps of all sequences of the data set.
    pub segments_with_features: usize,
    /// Segments compared: per video in both, the smaller of its two segment counts.
    pub segments_compared: usize,
    /// Compared segments with the same label on both sides.
    pub segments_matched: usize,
    /// The videos that differ, sorted by id, each once.
    pub differences: Vec<VideoDifference>,
}

impl SegmentCrossCheck {
    /// True when no video differs.
    pub fn is_consistent(&self) -> bool {
        self.differences.is_empty()
    }

    /// The text of [`fmt::Display`]: the totals, then one line per differing video naming it.
    pub fn report(&self) -> String {
        self.to_string()
    }
}

/// A video whose annotations and segment data differ, and how.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VideoDifference {
    /// The video id.
    pub video: String,
    /// What differs, in the order subject, segment count, labels.
    pub differences: Vec<SegmentDifference>,
}

/// One way a video differs. Segment numbers are 1-based: segment `n` is the annotation's `n`-th segment and the
/// sequence's step `n - 1` (the `frame` column of `segments.csv`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SegmentDifference {
    /// The video is annotated (with this many segments) but not in the data set.
    AnnotationsOnly {
        /// Its annotated segments.
        segments: usize,
    },
    /// The data set has the video (with this many segments) but the annotations do not.
    FeaturesOnly {
        /// Its steps in the data set.
        segments: usize,
    },
    /// The data set holds this many sequences with the video's id; the first is compared.
    RepeatedInFeatures {
        /// How many.
        times: usize,
    },
    /// The subjects differ (compared ignoring letter case; `None`: no subject, no group).
    Subject {
        /// The `activityLabel.txt` subject.
        annotated: Option<String>,
        /// The sequence's group.
        with_features: Option<String>,
    },
    /// The segment counts differ; `extra` are the labels of the longer side's last segments, which the other side
    /// lacks.
    SegmentCount {
        /// Annotated segments.
        annotated: usize,
        /// Steps in the data set.
        with_features: usize,
        /// Labels of the segments beyond the shorter count.
        extra: Vec<String>,
    },
    /// Segment `segment` has another label in the data set (compared by name, ignoring letter case).
    Label {
        /// The segment (1-based).
        segment: usize,
        /// Its annotated sub-activity.
        annotated: String,
        /// Its label in the data set.
        with_features: String,
    },
}

/// The name of annotated label `label`, or `label id N` for an id outside [`SUB_ACTIVITIES`].
fn annotated_name(label: u16) -> String {
    SUB_ACTIVITIES.get(usize::from(label)).map_or_else(|| format!("label id {label}"), |s| s.to_string())
}

/// The name of data set label `label`, or `label id N` for an id without a name.
fn data_name(ds: &Dataset, label: u16) -> String {
    ds.label_names.get(usize::from(label)).cloned().unwrap_or_else(|| format!("label id {label}"))
}

/// Compares a segment data set with annotations, video by video (matched by id): that each video is on both sides,
/// once in the data set; its subject (the sequence's group, ignoring letter case, so the release's `subject1` and a
/// loader's `Subject1` agree); its number of segments; and each segment's label, by position (step `t` of the
/// sequence is the annotation's segment `t + 1`, as `segments.csv` numbers its `frame`s from 0; labels compared by
/// name, ignoring letter case). Frame ranges are not compared: a data set does not keep them. A segment missing in
/// the middle of a video shows as a shorter count and mismatched labels from there on.
///
/// Any data set is accepted, valid or not (a label id without a name shows as `label id N`); this does not panic.
pub fn cross_check_segments(ds: &Dataset, ann: &Cad120Annotations) -> SegmentCrossCheck {
    let mut sequences: BTreeMap<&str, Vec<&Sequence>> = BTreeMap::new();
    for s in &ds.sequences {
        sequences.entry(s.id.as_str()).or_default().push(s);
    }
    let annotated: BTreeMap<&str, &Cad120AnnotatedVideo> = ann.videos.iter().map(|v| (v.id.as_str(), v)).collect();
    let mut check = SegmentCrossCheck {
        videos_annotated: annotated.len(),
        videos_with_features: sequences.len(),
        videos_in_both: 0,
        segments_annotated: annotated.values().map(|v| v.segments.len()).sum(),
        segments_with_features: ds.sequences.iter().map(Sequence::len).sum(),
        segments_compared: 0,
        segments_matched: 0,
        differences: Vec::new(),
    };
    let ids: BTreeSet<&str> = annotated.keys().chain(sequences.keys()).copied().collect();
    for id in ids {
        let mut differences = Vec::new();
        match (annotated.get(id), sequences.get(id)) {
            (Some(video), None) => {
                differences.push(SegmentDifference::AnnotationsOnly { segments: video.segments.len() })
            }
            (None, Some(seqs)) => differences.push(SegmentDifference::FeaturesOnly { segments: seqs[0].len() }),
            (Some(video), Some(seqs)) => {
                check.videos_in_both += 1;
                if seqs.len() > 1 {
                    differences.push(SegmentDifference::RepeatedInFeatures { times: seqs.len() });
                }
                let seq = seqs[0];
                let same_subject = match (&video.subject, &seq.group) {
                    (Some(a), Some(b)) => a.eq_ignore_ascii_case(b),
                    (a, b) => a.is_none() && b.is_none(),
                };
                if !same_subject {
                    differences.push(SegmentDifference::Subject {
                        annotated: video.subject.clone(),
                        with_features: seq.group.clone(),
                    });
                }
                let (a, f) = (video.segments.len(), seq.labels.len());
                if a != f {
                    let extra = if a > f {
                        video.segments[f..].iter().map(|s| annotated_name(s.label)).collect()
                    } else {
                        seq.labels[a..].iter().map(|&l| data_name(ds, l)).collect()
                    };
                    differences.push(SegmentDifference::SegmentCount { annotated: a, with_features: f, extra });
                }
                for (i, (segment, &label)) in video.segments.iter().zip(&seq.labels).enumerate() {
                    check.segments_compared += 1;
                    let (theirs, ours) = (annotated_name(segment.label), data_name(ds, label));
                    if theirs.eq_ignore_ascii_case(&ours) {
                        check.segments_matched += 1;
                    } else {
                        differences.push(SegmentDifference::Label {
                            segment: i + 1,
                            annotated: theirs,
                            with_features: ours,
                        });
                    }
                }
            }
            (None, None) => {}
        }
        if !differences.is_empty() {
            check.differences.push(VideoDifference { video: id.to_string(), differences });
        }
    }
    check
}

impl fmt::Display for SegmentDifference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let or_none = |s: &Option<String>| s.clone().unwrap_or_else(|| "none".into());
        match self {
            SegmentDifference::AnnotationsOnly { segments } => {
                write!(f, "in the annotations only ({segments} segments)")
            }
            SegmentDifference::FeaturesOnly { segments } => write!(f, "in the segment data only ({segments} segments)"),
            SegmentDifference::RepeatedInFeatures { times } => {
                write!(f, "{times} sequences of this id in the segment data (the first compared)")
            }
            SegmentDifference::Subject { annotated, with_features } => write!(
                f,
                "subject {} in the annotations, group {} in the segment data",
                or_none(annotated),
                or_none(with_features)
            ),
            SegmentDifference::SegmentCount { annotated, with_features, extra } => {
                write!(f, "{annotated} segments annotated, {with_features} with features")?;
                let (n, side) = (extra.len(), if annotated > with_features { "annotated" } else { "with features" });
                let labels = extra.join(", ");
                let missing = if annotated > with_features { "no features" } else { "no annotation" };
                match n {
                    1 => write!(f, " (the last {side}, {labels}, has {missing})"),
                    n => write!(f, " (the last {n} {side}, {labels}, have {missing})"),
                }
            }
            SegmentDifference::Label { segment, annotated, with_features } => {
                write!(f, "segment {segment} is {annotated} in the annotations, {with_features} in the segment data")
            }
        }
    }
}

impl fmt::Display for VideoDifference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.video)?;
        for (i, d) in self.differences.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

/// Two lines of totals, then `N videos differ:` and one line per video (or `no video differs`).
impl fmt::Display for SegmentCrossCheck {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "annotations: {} videos, {} segments; segment data: {} videos, {} segments",
            self.videos_annotated, self.segments_annotated, self.videos_with_features, self.segments_with_features
        )?;
        writeln!(
            f,
            "in both: {} videos; {} of {} compared segments have the same label",
            self.videos_in_both, self.segments_matched, self.segments_compared
        )?;
        match self.differences.len() {
            0 => writeln!(f, "no video differs"),
            n => {
                writeln!(f, "{n} video{} differ{}:", if n == 1 { "" } else { "s" }, if n == 1 { "s" } else { "" })?;
                self.differences.iter().try_for_each(|d| writeln!(f, "  {d}"))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::cad120::{Cad120SegmentOptions, SegmentFeatures, find_activity_labels, load_cad120_segments};
    use crate::data::fsutil::TempDir;
    use std::fs;

    fn fixtures() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cad120")
    }

    /// Writes `files` (path relative to the folder, contents) into a fresh temporary folder.
    fn tree(files: &[(&str, &str)]) -> TempDir {
        let tmp = TempDir::new("cad120-annotations");
        for (rel, text) in files {
            let path = tmp.path().join(rel);
            fs::create_dir_all(path.parent().unwrap()).unwrap();
            fs::write(path, text).unwrap();
        }
        tmp
    }

    const S1: &str = "Subject1_annotations/making_cereal";
    const S3: &str = "Subject3_annotations/having_meal";

    /// A tree with one of each quirk, hand-written: see [`a_tree_with_every_quirk_is_read`] for what it holds.
    fn quirky_tree() -> TempDir {
        tree(&[
            (&format!("{S1}/activityLabel.txt"), "v1,cereal,subject1,1:bowl,2:milk,\nv2,cereal,subject1,1:box,\n"),
            (
                &format!("{S1}/labeling.txt"),
                "v1,1,10,reaching,reachable,stationary\n\
                 v1,11,20,moving,movable,stationary\n\
                 v1,25,30,pouring,pourable,pourto\n\
                 v2,5,9,null,stationary\n\
                 v2,9,12,placing,placeable\n\
                 v2,13,15,Closing\n",
            ),
            (
                &format!("{S3}/activityLabel.txt"),
                "v3,eating,subject3,1:cup,\r\nv4,eating,subject3,1:cup,\r\n\r\nEND\r\n",
            ),
            (
                &format!("{S3}/labeling.txt"),
                "v3,1,5,eating,drinkable\r\nv5,1,4,drinking,drinkable\r\nv3,6,8,drinking,drinkable\r\n",
            ),
            ("extra/activityLabel.txt", "v1, cereal, subject1, 1:bowl, 2:milk\n"),
        ])
    }

    #[test]
    fn a_tree_with_every_quirk_is_read() {
        let tmp = quirky_tree();
        let root = tmp.path();
        let ann = read_cad120_annotations(root, 1 << 20).unwrap();
        let (s1, s3, extra) = (root.join(S1), root.join(S3), root.join("extra"));
        assert_eq!(
            ann.activity_label_files,
            [s1.join("activityLabel.txt"), s3.join("activityLabel.txt"), extra.join("activityLabel.txt")]
        );
        assert_eq!(ann.labeling_files, [s1.join("labeling.txt"), s3.join("labeling.txt")]);
        let ids: Vec<&str> = ann.videos.iter().map(|v| v.id.as_str()).collect();
        assert_eq!(ids, ["v1", "v2", "v3", "v4", "v5"]);
        assert_eq!(ann.num_segments(), 9); // v1 3, v2 3, v3 2, v4 none, v5 1

        let v1 = ann.video("v1").unwrap();
        assert_eq!((v1.subject.as_deref(), v1.activity.as_deref()), (Some("subject1"), Some("cereal")));
        assert_eq!(v1.objects, ["bowl", "milk"]);
        let seg = |start, end, label| Cad120Segment { start, end, label };
        assert_eq!(v1.segments, [seg(1, 10, 0), seg(11, 20, 1), seg(25, 30, 2)]);
        assert_eq!(v1.affordances[2], ["pourable", "pourto"]);
        assert_eq!(v1.activity_label_file.as_deref(), Some(s1.join("activityLabel.txt").as_path()));
        assert_eq!(v1.labeling_file.as_deref(), Some(s1.join("labeling.txt").as_path()));
        let v2 = ann.video("v2").unwrap();
        assert_eq!(v2.segments, [seg(5, 9, 8), seg(9, 12, 6), seg(13, 15, 7)]); // `Closing`: any letter case
        assert!(v2.affordances[2].is_empty());
        // v3's rows are not contiguous in its labeling.txt (CRLF): still its segments in file order.
        assert_eq!(ann.video("v3").unwrap().segments, [seg(1, 5, 3), seg(6, 8, 4)]);
        let v4 = ann.video("v4").unwrap();
        assert_eq!((v4.subject.as_deref(), v4.segments.len(), v4.labeling_file.as_ref()), (Some("subject3"), 0, None));
        let v5 = ann.video("v5").unwrap();
        assert_eq!((v5.subject.as_ref(), v5.activity.as_ref(), v5.objects.len()), (None, None, 0));
        assert_eq!(v5.segments, [seg(1, 4, 4)]);
        assert!(ann.video("v6").is_none());

        let q = |path: PathBuf, line, video: &str, kind| AnnotationQuirk { path, line, video: video.into(), kind };
        assert_eq!(
            ann.quirks,
            [
                q(s1.join("labeling.txt"), 3, "v1", QuirkKind::Gap { segment: 3, from: 21, to: 24 }),
                q(s1.join("labeling.txt"), 5, "v2", QuirkKind::SharedFrame { segment: 2, frame: 9 }),
                q(
                    s1.join("labeling.txt"),
                    6,
                    "v2",
                    QuirkKind::AffordanceCount { segment: 3, affordances: 0, objects: 1 }
                ),
                q(s3.join("activityLabel.txt"), 2, "v4", QuirkKind::NoSegments),
                q(s3.join("labeling.txt"), 2, "v5", QuirkKind::NoActivityLabel),
                q(
                    extra.join("activityLabel.txt"),
                    1,
                    "v1",
                    QuirkKind::Repeated { path: s1.join("activityLabel.txt"), line: 1 }
                ),
            ]
        );
        let text = ann.to_string().replace(&format!("{}/", root.display()), "");
        assert_eq!(
            text,
            format!(
                "{}: 5 videos, 9 segments, 2 subjects, from 2 labeling.txt and 3 activityLabel.txt files\n\
                 6 quirks (accepted):\n  \
                 {S1}/labeling.txt:3: video v1 frames 21-24 between segments 2 and 3 belong to no segment\n  \
                 {S1}/labeling.txt:5: video v2 segments 1 and 2 share frame 9\n  \
                 {S1}/labeling.txt:6: video v2 segment 3 has 0 affordance columns for 1 objects\n  \
                 {S3}/activityLabel.txt:2: video v4 is listed but no labeling.txt has segments of it\n  \
                 {S3}/labeling.txt:2: video v5 has segments but no activityLabel.txt lists it (no subject, activity \
                 or objects)\n  \
                 extra/activityLabel.txt:1: video v1 is listed again with the same data as \
                 {S1}/activityLabel.txt:1 (ignored)\n",
                root.display()
            )
        );
    }

    /// A data set of one feature per step with the given sequences `(id, group, labels)` named in `label_names`.
    fn dataset(label_names: &[&str], sequences: &[(&str, Option<&str>, &[u16])]) -> Dataset {
        Dataset {
            name: "test".into(),
            step: crate::data::Step::Segment,
            feature_names: vec!["f".into()],
            label_names: label_names.iter().map(|s| s.to_string()).collect(),
            sequences: sequences
                .iter()
                .map(|(id, group, labels)| Sequence {
                    id: id.to_string(),
                    group: group.map(str::to_string),
                    features: vec![0.0; labels.len()],
                    labels: labels.to_vec(),
                    observed: None,
                })
                .collect(),
        }
    }

    #[test]
    fn the_cross_check_names_each_differing_video() {
        let tmp = quirky_tree();
        let ann = read_cad120_annotations(tmp.path(), 1 << 20).unwrap();
        // Another label order and letter case than SUB_ACTIVITIES: labels are compared by name.
        let names = ["Reaching", "moving", "pouring", "eating", "drinking", "placing", "closing", "NULL"];
        let ds = dataset(
            &names,
            &[
                ("v1", Some("Subject1"), &[0, 1]),    // the last annotated segment (pouring) missing
                ("v2", Some("subject2"), &[7, 5, 6]), // null, placing, closing: the labels agree, the subject not
                ("v3", Some("subject3"), &[3, 2]),    // segment 2: drinking annotated, pouring here
                ("v5", None, &[4]),                   // no subject on both sides: the same
                ("v6", Some("subject1"), &[0]),       // not annotated
            ],
        );
        let check = cross_check_segments(&ds, &ann);
        let d = |video: &str, differences| VideoDifference { video: video.into(), differences };
        assert_eq!(
            check,
            SegmentCrossCheck {
                videos_annotated: 5,
                videos_with_features: 5,
                videos_in_both: 4,
                segments_annotated: 9,
                segments_with_features: 9,
                segments_compared: 2 + 3 + 2 + 1,
                segments_matched: 2 + 3 + 1 + 1,
                differences: vec![
                    d(
                        "v1",
                        vec![SegmentDifference::SegmentCount {
                            annotated: 3,
                            with_features: 2,
                            extra: vec!["pouring".into()]
                        }]
                    ),
                    d(
                        "v2",
                        vec![SegmentDifference::Subject {
                            annotated: Some("subject1".into()),
                            with_features: Some("subject2".into())
                        }]
                    ),
                    d(
                        "v3",
                        vec![SegmentDifference::Label {
                            segment: 2,
                            annotated: "drinking".into(),
                            with_features: "pouring".into()
                        }]
                    ),
                    d("v4", vec![SegmentDifference::AnnotationsOnly { segments: 0 }]),
                    d("v6", vec![SegmentDifference::FeaturesOnly { segments: 1 }]),
                ],
            }
        );
        assert!(!check.is_consistent());
        assert_eq!(
            check.report(),
            "annotations: 5 videos, 9 segments; segment data: 5 videos, 9 segments\n\
             in both: 4 videos; 7 of 8 compared segments have the same label\n\
             5 videos differ:\n  \
             v1: 3 segments annotated, 2 with features (the last annotated, pouring, has no features)\n  \
             v2: subject subject1 in the annotations, group subject2 in the segment data\n  \
             v3: segment 2 is drinking in the annotations, pouring in the segment data\n  \
             v4: in the annotations only (0 segments)\n  \
             v6: in the segment data only (1 segments)\n"
        );

        // A data set that agrees: only v4 (no segments) is left.
        let ds = dataset(
            &SUB_ACTIVITIES,
            &[
                ("v1", Some("subject1"), &[0, 1, 2]),
                ("v2", Some("subject1"), &[8, 6, 7]),
                ("v3", Some("SUBJECT3"), &[3, 4]),
                ("v5", None, &[4]),
            ],
        );
        let check = cross_check_segments(&ds, &ann);
        assert_eq!((check.segments_compared, check.segments_matched), (9, 9));
        assert_eq!(check.differences, [d("v4", vec![SegmentDifference::AnnotationsOnly { segments: 0 }])]);
        assert!(check.report().ends_with("1 video differs:\n  v4: in the annotations only (0 segments)\n"));
    }

    #[test]
    fn the_cross_check_takes_any_data_set_without_panicking() {
        let tmp = quirky_tree();
        let ann = read_cad120_annotations(tmp.path(), 1 << 20).unwrap();
        // Labels without names, an empty sequence, an id twice, no label names at all, a longer sequence.
        let ds = dataset(&["reaching"], &[("v1", None, &[0, 200, 1, 0, 0]), ("v1", None, &[]), ("v3", None, &[])]);
        let check = cross_check_segments(&ds, &ann);
        let v1 = &check.differences[0];
        assert_eq!(v1.video, "v1");
        assert_eq!(
            v1.differences,
            [
                SegmentDifference::RepeatedInFeatures { times: 2 },
                SegmentDifference::Subject { annotated: Some("subject1".into()), with_features: None },
                SegmentDifference::SegmentCount {
                    annotated: 3,
                    with_features: 5,
                    extra: vec!["reaching".into(), "reaching".into()]
                },
                SegmentDifference::Label {
                    segment: 2,
                    annotated: "moving".into(),
                    with_features: "label id 200".into()
                },
                SegmentDifference::Label {
                    segment: 3,
                    annotated: "pouring".into(),
                    with_features: "label id 1".into()
                },
            ]
        );
        assert!(
            v1.to_string()
                .contains("5 with features (the last 2 with features, reaching, reaching, have no annotation)"),
            "{v1}"
        );
        assert_eq!(check.segments_with_features, 5);
        let empty = dataset(&[], &[]);
        let check = cross_check_segments(&empty, &ann);
        assert_eq!((check.videos_in_both, check.differences.len()), (0, 5));
        let none = Cad120Annotations {
            root: PathBuf::new(),
            activity_label_files: vec![],
            labeling_files: vec![],
            videos: vec![Cad120AnnotatedVideo {
                id: "x".into(),
                subject: None,
                activity: None,
                objects: vec![],
                segments: vec![Cad120Segment { start: 1, end: 1, label: 99 }],
                affordances: vec![],
                activity_label_file: None,
                labeling_file: None,
            }],
            quirks: vec![],
        };
        let check = cross_check_segments(&dataset(&["a"], &[("x", None, &[0])]), &none);
        assert!(check.report().contains("x: segment 1 is label id 99 in the annotations, a in the segment data"));
    }

    /// The error of reading `activityLabel.txt` and `labeling.txt` texts (each `(file name, text)`), with the path
    /// cut to its file name.
    fn texts_err(activity: &[(&str, &str)], labeling: &[(&str, &str)]) -> DataError {
        let own = |t: &[(&str, &str)]| t.iter().map(|(p, s)| (PathBuf::from(p), s.to_string())).collect::<Vec<_>>();
        match annotations_from_texts(Path::new("root"), &own(activity), &own(labeling)) {
            Ok(_) => panic!("must fail: {activity:?} {labeling:?}"),
            Err(e) => e,
        }
    }

    fn at(e: &DataError) -> (Option<&str>, Option<usize>, Option<&str>) {
        (e.path.as_deref().and_then(|p| p.to_str()), e.line, e.field.as_deref())
    }

    #[test]
    fn bad_annotations_are_refused_naming_file_line_and_field() {
        let act = |text| texts_err(&[("a.txt", text)], &[]);
        assert_eq!(at(&act("\nv1,act\n")), (Some("a.txt"), Some(2), Some("subject")));
        assert_eq!(at(&act("v1,,s1,\n")), (Some("a.txt"), Some(1), Some("activity")));
        assert_eq!(at(&act(",a,s1,\n")), (Some("a.txt"), Some(1), Some("video_id")));
        assert_eq!(at(&act("v1,a, ,\n")), (Some("a.txt"), Some(1), Some("subject")));
        let e = act("v1,a,s1,2:cup,\n");
        assert_eq!(at(&e), (Some("a.txt"), Some(1), Some("objects")));
        assert!(e.message.contains("object 1: expected `1:<name>`, found `2:cup`"), "{e}");
        assert_eq!(at(&act("v1,a,s1,1:cup,2:,\n")).2, Some("objects"));
        assert_eq!(at(&act("v1,a,s1,1:cup,,2:box\n")).2, Some("objects"));
        assert_eq!(at(&act("v1,a,s1,cup\n")).2, Some("objects"));
        // Listed twice with other data: in one file, and in two.
        let e = act("v1,a,s1,1:cup,\nv1,a,s1,1:bowl,\n");
        assert_eq!(at(&e), (Some("a.txt"), Some(2), Some("video_id")));
        assert!(e.message.contains("also listed in a.txt (line 1) as a, s1 with 1 objects"), "{e}");
        let e = texts_err(&[("a.txt", "v1,a,s1,\n"), ("b.txt", "\nv1,a,s2,\n")], &[]);
        assert_eq!(at(&e), (Some("b.txt"), Some(2), Some("video_id")));

        let lab = |text| texts_err(&[], &[("l.txt", text)]);
        assert_eq!(at(&lab("v1,1,2\n")), (Some("l.txt"), Some(1), Some("line")));
        assert_eq!(at(&lab("v1,0,2,reaching\n")), (Some("l.txt"), Some(1), Some("start_frame")));
        assert_eq!(at(&lab("v1,1,x,reaching\n")), (Some("l.txt"), Some(1), Some("end_frame")));
        assert_eq!(at(&lab("v1,5,2,reaching\n")), (Some("l.txt"), Some(1), Some("end_frame")));
        assert_eq!(at(&lab("v1,1,2,running\n")), (Some("l.txt"), Some(1), Some("sub_activity")));
        assert_eq!(at(&lab(",1,2,reaching\n")), (Some("l.txt"), Some(1), Some("video_id")));
        // Out of order (also an equal start), and an overlap of two frames or more.
        for text in ["v1,10,20,reaching\nv2,1,5,null\nv1,5,8,moving\n", "v1,10,20,reaching\nv1,10,25,moving\n"] {
            let e = lab(text);
            assert_eq!(e.field.as_deref(), Some("start_frame"));
            assert!(e.message.contains("out of order"), "{e}");
            assert!(e.message.contains("segment 1 of video `v1` (line 1, frames 10-20)"), "{e}");
        }
        let e = lab("v1,10,20,reaching\nv1,19,25,moving\n");
        assert_eq!(at(&e), (Some("l.txt"), Some(2), Some("start_frame")));
        assert!(e.message.contains("overlaps segment 1 of video `v1` (line 1, frames 10-20) by 2 frames"), "{e}");
        // Labelled in two files: other segments are refused, the same segments recorded.
        let e = texts_err(&[], &[("l.txt", "v1,1,2,reaching\n"), ("m.txt", "v1,1,3,reaching\n")]);
        assert_eq!(at(&e), (Some("m.txt"), Some(1), Some("video_id")));
        assert!(e.message.contains("also labelled in l.txt (line 1)"), "{e}");
        let labelings = [("l.txt", "v1,1,2,reaching,x\n"), ("m.txt", "\nv1, 1, 2, reaching, x,\n")];
        let own: Vec<_> = labelings.iter().map(|(p, s)| (PathBuf::from(p), s.to_string())).collect();
        let ann = annotations_from_texts(Path::new("root"), &[], &own).unwrap();
        let repeated = QuirkKind::Repeated { path: "l.txt".into(), line: 1 };
        assert_eq!(
            ann.quirks.iter().map(|q| (q.line, &q.kind)).collect::<Vec<_>>(),
            [(1, &QuirkKind::NoActivityLabel), (2, &repeated)]
        );
    }

    #[test]
    fn bad_folders_and_large_files_are_refused() {
        let tmp = TempDir::new("cad120-annotations");
        let e = read_cad120_annotations(tmp.path(), 1 << 20).unwrap_err();
        assert!(e.message.contains("no labeling.txt or activityLabel.txt found"), "{e}");
        assert_eq!(e.path.as_deref(), Some(tmp.path()));
        let e = read_cad120_annotations(&tmp.path().join("none"), 1 << 20).unwrap_err();
        assert!(e.message.contains("cannot list"), "{e}");
        let e = read_cad120_annotations(Path::new("-"), 1 << 20).unwrap_err().to_string();
        assert!(e.contains("annotation folder cannot be read from standard input"), "{e}");
        let tmp = quirky_tree();
        let labeling = tmp.path().join(S1).join("labeling.txt");
        let len = fs::metadata(&labeling).unwrap().len();
        read_cad120_annotations(tmp.path(), len).unwrap();
        let e = read_cad120_annotations(tmp.path(), len - 1).unwrap_err();
        assert_eq!(e.path.as_deref(), Some(labeling.as_path()));
        // A bad line deep in the tree is named with its file.
        fs::write(tmp.path().join(S3).join("labeling.txt"), "v3,1,5,eating\nv3,2,9,moving\n").unwrap();
        let e = read_cad120_annotations(tmp.path(), 1 << 20).unwrap_err();
        assert_eq!((e.path, e.line), (Some(tmp.path().join(S3).join("labeling.txt")), Some(2)));
    }

    #[test]
    fn the_fixture_annotations_against_the_fixture_segment_features() {
        let ann = read_cad120_annotations(&fixtures().join("annotations"), 1 << 20).unwrap();
        assert_eq!(ann.videos.len(), 2);
        let a = ann.video("1204142858").unwrap();
        assert_eq!((a.subject.as_deref(), a.activity.as_deref()), (Some("Subject1"), Some("making_cereal")));
        assert_eq!(a.objects, ["bowl", "milk", "box"]);
        assert_eq!(a.segments.iter().map(|s| s.label).collect::<Vec<_>>(), [0, 1, 2, 6]);
        let gap = QuirkKind::Gap { segment: 3, from: 13, to: 16 };
        assert_eq!(
            ann.quirks.iter().map(|q| (q.video.as_str(), q.line, &q.kind)).collect::<Vec<_>>(),
            [("1204142858", 3, &gap)]
        );

        // The segment folder's annotations are found from it, and give the subjects as groups, objects included.
        let segments = fixtures().join("segments");
        let found = find_activity_labels(&segments).unwrap();
        assert_eq!(found, fs::canonicalize(fixtures()).unwrap());
        let opts = Cad120SegmentOptions {
            features: SegmentFeatures::SkeletonAndObjects,
            activity_labels: Some(found),
            ..Cad120SegmentOptions::default()
        };
        let ds = load_cad120_segments(&segments, &opts).unwrap();
        assert_eq!(ds.num_features(), 630 + 5 * 180);
        assert_eq!(ds.groups(), ["Subject1", "Subject3"]);
        assert_eq!(ds.folds(2, 0).unwrap(), [vec![1], vec![0]]);
        // Segment features: 1204142858 reaching, moving, pouring (placing has no file); 1130144242 null, drinking
        // (eating has no file).
        let check = cross_check_segments(&ds, &ann);
        assert_eq!((check.videos_in_both, check.segments_compared, check.segments_matched), (2, 5, 4));
        assert_eq!(
            check.report().lines().skip(2).collect::<Vec<_>>(),
            [
                "2 videos differ:",
                "  1130144242: 3 segments annotated, 2 with features (the last annotated, drinking, has no features); \
                 segment 2 is eating in the annotations, drinking in the segment data",
                "  1204142858: 4 segments annotated, 3 with features (the last annotated, placing, has no features)",
            ]
        );
    }

    #[test]
    fn activity_labels_are_found_beside_the_released_segment_folder() {
        let tmp = tree(&[
            ("CAD120/features_cad120_ground_truth_segmentation/features_binary_svm_format/v_1.txt", ""),
            ("CAD120/Subject1_annotations/making_cereal/activityLabel.txt", "v,cereal,subject1,\n"),
            ("a/b/c/segments/v_1.txt", ""),
            ("own/segments/activityLabel.txt", ""),
            ("own/Subject1_annotations/x/activityLabel.txt", ""),
        ]);
        let root = fs::canonicalize(tmp.path()).unwrap();
        let released = root.join("CAD120/features_cad120_ground_truth_segmentation/features_binary_svm_format");
        assert_eq!(find_activity_labels(&released), Some(root.join("CAD120")));
        // Nothing within the segment folder, its parent and grandparent.
        assert_eq!(find_activity_labels(&root.join("a/b/c/segments")), None);
        // The segment folder's own file first.
        assert_eq!(find_activity_labels(&root.join("own/segments")), Some(root.join("own/segments")));
        assert_eq!(find_activity_labels(&root.join("none")), None);
        assert_eq!(find_activity_labels(Path::new("-")), None);
    }
}
