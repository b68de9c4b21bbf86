//! The real CAD-120 segment data in `../shared/data/cad120-real/` (beside the repository; CI has it, a fresh clone
//! does not, and then the test prints `SKIPPED` and passes; see `consistency_tests::shared`).
//!
//! `segments.csv` is that release's per-segment features converted to the CSV interchange format, so it is read with
//! the interchange reader, `host_trainer::data::read_csv`. The CAD-120 segment loader `load_cad120_segments` reads
//! the release's original layout instead (a folder of `<video_id>_<segment>.txt` files in
//! `features_binary_svm_format`), which this folder does not hold.
//!
//! The figures asserted were counted from the files with Python's `csv` module and with `awk`, independently of the
//! trainer's reader; the label sequences are also checked against the release's own `labeling.txt` and
//! `activityLabel.txt` files, parsed here by hand, and read with the trainer's annotation reader
//! `host_trainer::data::cad120::read_cad120_annotations` and its cross-check `cross_check_segments`.

use consistency_tests::shared;
use host_trainer::data::cad120::{QuirkKind, SegmentDifference, cross_check_segments, read_cad120_annotations};
use host_trainer::data::{CsvOptions, DEFAULT_MAX_INPUT_BYTES, Dataset, SUB_ACTIVITIES, Step, read_csv};
use host_trainer::recognize::ObservedLabels;
use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// Segments per sub-activity in `segments.csv`, in [`SUB_ACTIVITIES`] order (reaching .. cleaning).
const SEGMENTS_PER_LABEL: [usize; 10] = [280, 355, 32, 39, 32, 52, 184, 36, 164, 12];
/// (subject, videos, segments) in `segments.csv`.
const SUBJECTS: [(&str, usize, usize); 4] =
    [("subject1", 31, 295), ("subject3", 31, 319), ("subject4", 31, 276), ("subject5", 31, 296)];
/// Feature blocks: (name prefix, count of blocks `<prefix><k>_`, features per block), in column order.
const BLOCKS: [(&str, usize, usize); 4] = [("obj", 5, 180), ("skel", 1, 630), ("objobj", 20, 200), ("skelobj", 5, 400)];
/// Feature cells equal to 1 (all others are 0: the features are the release's binary form).
const ONES: usize = 1_729_353;
/// The videos whose last `labeling.txt` segment has no row in `segments.csv`, with that segment's sub-activity:
/// 1 191 annotated segments, 1 186 rows.
const LAST_SEGMENT_MISSING: [(&str, &str); 5] = [
    ("0129112342", "null"),
    ("0511141007", "null"),
    ("0511141231", "null"),
    ("1204173846", "placing"),
    ("1204174740", "placing"),
];

/// The label names of a sequence's segments.
fn label_names(ds: &Dataset, seq: usize) -> Vec<&str> {
    ds.sequences[seq].labels.iter().map(|&l| ds.label_names[usize::from(l)].as_str()).collect()
}

/// The subfolders of `dir`, sorted.
fn subfolders(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut dirs: Vec<_> = fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()).collect();
    dirs.sort();
    dirs
}

/// The comma-separated, trimmed fields of the non-empty lines of a file.
fn rows(path: &Path) -> Vec<Vec<String>> {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|f| f.trim().to_string()).collect())
        .collect()
}

#[test]
fn real_cad120_segments_hold_what_the_release_annotates() {
    let Some(csv) =
        shared("shared_cad120::real_cad120_segments_hold_what_the_release_annotates", "data/cad120-real/segments.csv")
    else {
        return;
    };
    let ds = read_csv(&csv, &CsvOptions::default()).unwrap();
    ds.validate().unwrap();
    assert_eq!((ds.name.as_str(), ds.step), ("cad120-segments", Step::frames(1.0)));

    // Size: 124 videos (one per sequence), 1 186 segments (one per step), 3 to 25 segments a video.
    assert_eq!(ds.sequences.len(), 124);
    assert_eq!(ds.num_frames(), 1186);
    let lengths: Vec<usize> = ds.sequences.iter().map(|s| s.len()).collect();
    assert_eq!((lengths.iter().min(), lengths.iter().max()), (Some(&3), Some(&25)));
    let ids: Vec<&str> = ds.sequences.iter().map(|s| s.id.as_str()).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "videos are sorted by id, each once");
    assert_eq!(ids[0], "0126141638");
    let first = ["moving", "placing", "reaching", "moving", "pouring", "moving", "placing", "reaching", "moving"];
    assert_eq!(label_names(&ds, 0), [&first[..], &["pouring", "moving", "placing"]].concat());

    // Labels: the ten sub-activities in CAD-120's id order, the trainer's own vocabulary, all used.
    assert_eq!(ds.label_names, SUB_ACTIVITIES);
    let mut per_label = [0usize; 10];
    for seq in &ds.sequences {
        for &l in &seq.labels {
            per_label[usize::from(l)] += 1;
        }
    }
    assert_eq!(per_label, SEGMENTS_PER_LABEL);

    // Subjects: four groups of 31 videos, so 4-fold cross-validation holds out one subject per fold.
    for (subject, videos, segments) in SUBJECTS {
        let of: Vec<_> = ds.sequences.iter().filter(|s| s.group.as_deref() == Some(subject)).collect();
        assert_eq!((of.len(), of.iter().map(|s| s.len()).sum::<usize>()), (videos, segments), "{subject}");
    }
    assert_eq!(ds.groups(), SUBJECTS.map(|s| s.0));
    let folds = ds.folds(4, 0).unwrap();
    assert!(folds.iter().all(|f| f.len() == 31), "{:?}", folds.iter().map(Vec::len).collect::<Vec<_>>());

    // Features: 7 530 columns in 31 blocks, 0/1 values.
    assert_eq!(ds.num_features(), 7530);
    let mut expected_names = Vec::new();
    for (prefix, blocks, size) in BLOCKS {
        for k in 0..blocks {
            let block = if blocks == 1 { prefix.to_string() } else { format!("{prefix}{k}") };
            expected_names.extend((0..size).map(|i| format!("{block}_{i}")));
        }
    }
    assert_eq!(ds.feature_names, expected_names);
    assert_eq!(ds.feature_groups().len(), 31);
    let all = ds.sequences.iter().flat_map(|s| s.features.iter());
    let (ones, others) =
        all.fold((0, 0), |(o, x), &v| (o + usize::from(v == 1.0), x + usize::from(v != 0.0 && v != 1.0)));
    assert_eq!((ones, others), (ONES, 0));

    // Against the release's annotation files: the same videos and subjects; each video's segments are its labelled
    // segments in order, but for five videos whose last one is missing.
    let Some(annotations) =
        shared("shared_cad120::real_cad120_segments_hold_what_the_release_annotates", "data/cad120-real/annotations")
    else {
        return;
    };
    let mut labelled: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut subject_of: BTreeMap<String, String> = BTreeMap::new();
    let mut folders = 0;
    for subject_dir in subfolders(&annotations) {
        for activity_dir in subfolders(&subject_dir) {
            folders += 1;
            for f in rows(&activity_dir.join("labeling.txt")) {
                labelled.entry(f[0].clone()).or_default().push(f[3].clone());
            }
            for f in rows(&activity_dir.join("activityLabel.txt")) {
                assert!(subject_of.insert(f[0].clone(), f[2].clone()).is_none(), "video {} listed twice", f[0]);
            }
        }
    }
    assert_eq!(folders, 40, "4 subjects x 10 activities");
    assert_eq!(labelled.values().map(Vec::len).sum::<usize>(), 1191);
    let csv_ids: BTreeSet<&str> = ids.iter().copied().collect();
    assert!(labelled.keys().map(String::as_str).eq(csv_ids.iter().copied()));
    assert!(subject_of.keys().map(String::as_str).eq(csv_ids.iter().copied()));
    let mut short = Vec::new();
    for (i, seq) in ds.sequences.iter().enumerate() {
        assert_eq!(seq.group.as_deref(), Some(subject_of[&seq.id].to_lowercase().as_str()), "video {}", seq.id);
        let (ours, theirs) = (label_names(&ds, i), &labelled[&seq.id]);
        assert!(theirs.starts_with(&ours.iter().map(|s| s.to_string()).collect::<Vec<_>>()), "video {}", seq.id);
        match theirs.len() - ours.len() {
            0 => {}
            1 => short.push((seq.id.as_str(), theirs[ours.len()].as_str())),
            n => panic!("video {}: {n} labelled segments missing", seq.id),
        }
    }
    assert_eq!(short, LAST_SEGMENT_MISSING);
}

/// (subject, videos, segments) in the annotation files: those of `segments.csv` and the five last segments without
/// features (three of subject5, two of subject3).
const ANNOTATED_SUBJECTS: [(&str, usize, usize); 4] =
    [("subject1", 31, 295), ("subject3", 31, 321), ("subject4", 31, 276), ("subject5", 31, 299)];

/// The quirks of the release's `labeling.txt` files: (file below `annotations/`, line, video, what).
fn release_quirks() -> Vec<(&'static str, usize, &'static str, QuirkKind)> {
    let gap = |segment, from, to| QuirkKind::Gap { segment, from, to };
    vec![
        ("Subject1_annotations/making_cereal/labeling.txt", 44, "1204142616", gap(8, 296, 306)),
        ("Subject3_annotations/having_meal/labeling.txt", 7, "0510142336", gap(7, 271, 278)),
        ("Subject3_annotations/taking_medicine/labeling.txt", 3, "1204174554", gap(3, 147, 246)),
        ("Subject3_annotations/unstacking_objects/labeling.txt", 23, "1204175712", gap(14, 564, 566)),
        ("Subject4_annotations/cleaning_objects/labeling.txt", 13, "0510172333", gap(13, 531, 535)),
        (
            "Subject4_annotations/unstacking_objects/labeling.txt",
            24,
            "1130151154",
            QuirkKind::SharedFrame { segment: 5, frame: 151 },
        ),
    ]
}

#[test]
fn real_cad120_annotations_are_read_and_cross_checked() {
    let context = "shared_cad120::real_cad120_annotations_are_read_and_cross_checked";
    let Some(root) = shared(context, "data/cad120-real/annotations") else {
        return;
    };
    let ann = read_cad120_annotations(&root, DEFAULT_MAX_INPUT_BYTES).unwrap_or_else(|e| panic!("{e}"));
    // Every file of the 40 folders (4 subjects x 10 activities) parses; each folder's two files list the same videos.
    assert_eq!((ann.activity_label_files.len(), ann.labeling_files.len()), (40, 40));
    assert_eq!((ann.videos.len(), ann.num_segments()), (124, 1191));
    for v in &ann.videos {
        let folder = v.labeling_file.as_deref().and_then(Path::parent);
        assert_eq!(v.activity_label_file.as_deref().and_then(Path::parent), folder, "video {}", v.id);
        let subject = v.subject.as_deref().unwrap_or_else(|| panic!("video {} has no subject", v.id));
        let subject_folder = folder.and_then(Path::parent).and_then(Path::file_name).unwrap().to_string_lossy();
        assert!(subject_folder.eq_ignore_ascii_case(&format!("{subject}_annotations")), "video {}", v.id);
        assert!((1..=5).contains(&v.objects.len()), "video {}", v.id);
        assert!(v.affordances.iter().all(|a| a.len() == v.objects.len()), "video {}", v.id);
    }
    for (subject, videos, segments) in ANNOTATED_SUBJECTS {
        let of: Vec<_> = ann.videos.iter().filter(|v| v.subject.as_deref() == Some(subject)).collect();
        assert_eq!((of.len(), of.iter().map(|v| v.segments.len()).sum::<usize>()), (videos, segments), "{subject}");
    }
    // The README's video left out of segments.csv is not in the annotation files either.
    assert!(ann.video("0505003751").is_none());
    // Accepted quirks: five gaps between segments and one frame shared by two segments; nothing else.
    let quirks: Vec<_> = ann
        .quirks
        .iter()
        .map(|q| (q.path.strip_prefix(&root).unwrap().to_str().unwrap(), q.line, q.video.as_str(), q.kind.clone()))
        .collect();
    assert_eq!(quirks, release_quirks());

    // Against segments.csv: the same 124 videos and subjects, the same labels in order; five videos differ, each by
    // a last annotated segment without features.
    let Some(csv) = shared(context, "data/cad120-real/segments.csv") else {
        return;
    };
    let ds = read_csv(&csv, &CsvOptions::default()).unwrap();
    let check = cross_check_segments(&ds, &ann);
    assert_eq!((check.videos_annotated, check.videos_with_features, check.videos_in_both), (124, 124, 124));
    assert_eq!((check.segments_annotated, check.segments_with_features), (1191, 1186));
    assert_eq!((check.segments_compared, check.segments_matched), (1186, 1186));
    let differences: Vec<(&str, &[SegmentDifference])> =
        check.differences.iter().map(|d| (d.video.as_str(), d.differences.as_slice())).collect();
    let last_missing = |annotated: usize, label: &str| SegmentDifference::SegmentCount {
        annotated,
        with_features: annotated - 1,
        extra: vec![label.to_string()],
    };
    let expected = [
        ("0129112342", 8, "null"),
        ("0511141007", 16, "null"),
        ("0511141231", 22, "null"),
        ("1204173846", 12, "placing"),
        ("1204174740", 11, "placing"),
    ];
    assert_eq!(expected.map(|(v, _, label)| (v, label)), LAST_SEGMENT_MISSING);
    let expected: Vec<_> = expected.iter().map(|&(v, n, label)| (v, vec![last_missing(n, label)])).collect();
    assert_eq!(differences, expected.iter().map(|(v, d)| (*v, d.as_slice())).collect::<Vec<_>>());
    assert_eq!(
        check.report(),
        "annotations: 124 videos, 1191 segments; segment data: 124 videos, 1186 segments\n\
         in both: 124 videos; 1186 of 1186 compared segments have the same label\n\
         5 videos differ:\n  \
         0129112342: 8 segments annotated, 7 with features (the last annotated, null, has no features)\n  \
         0511141007: 16 segments annotated, 15 with features (the last annotated, null, has no features)\n  \
         0511141231: 22 segments annotated, 21 with features (the last annotated, null, has no features)\n  \
         1204173846: 12 segments annotated, 11 with features (the last annotated, placing, has no features)\n  \
         1204174740: 11 segments annotated, 10 with features (the last annotated, placing, has no features)\n"
    );
}

/// The real data's main road: `skeleton+objects` (810 pooled columns) cross-validated by subject, with the paper's
/// protocol and the bigram baseline beside the strict metric. Deterministic (seed 0), a few seconds.
#[test]
fn real_cad120_cross_validates_by_subject_under_both_metrics() {
    let Some(path) = shared("real CAD-120 cross-validation", "data/cad120-real/segments.csv") else { return };
    let raw = read_csv(&path, &CsvOptions::default()).unwrap();
    let pooled = host_trainer::data::FeatureSet::parse("skeleton+objects").unwrap().apply(&raw).unwrap();
    assert_eq!(pooled.num_features(), 810);
    // With the observed labels as input and the decoder starting from the last one (the authors' setting; with the
    // default inputs the model does not beat the bigram at step 1 on this data).
    let ds = pooled.with_label_onehot();
    let train = host_trainer::train::TrainConfig {
        decoder_start: predictor_core::DecoderStart::LastObserved,
        lr: 0.003,
        ..Default::default()
    };
    let cfg = host_trainer::crossval::CvConfig { fixed: Vec::new(), train, ..Default::default() };
    let r = host_trainer::crossval::cross_validate(&ds, &cfg, &|_, _| {}).unwrap();
    // Four folds, one subject each.
    let groups: Vec<&str> = r.per_fold.iter().map(|f| f.test_groups[0].as_str()).collect();
    assert_eq!(groups, ["subject1", "subject3", "subject4", "subject5"]);
    // The paper keeps the windows with two real segments ahead: t from W - 1 to len - 3, len - W - 1 per video.
    let w = cfg.train.window;
    let kept: usize = ds.sequences.iter().map(|s| s.len().saturating_sub(w + 1)).sum();
    assert_eq!(r.paper.windows as usize, kept);
    // Our windows: len - W per video (t up to len - 2); the four videos of at most W segments give none.
    let ours: usize = r.per_fold.iter().map(|f| f.eval.windows).sum();
    assert_eq!(ours, ds.sequences.iter().map(|s| s.len().saturating_sub(w)).sum::<usize>());
    assert_eq!(r.short_sequences.len(), 4);
    // The learned model beats the label-only bigram at the first step under both metrics.
    assert!(r.steps[0].greedy.mean > r.baseline.f1[0].mean, "{:?} vs {:?}", r.steps[0].greedy, r.baseline.f1[0]);
    assert!(r.paper.greedy[0] > r.baseline.paper[0]);
    // Every F1 is a fraction.
    for x in r.paper.greedy.iter().chain(&r.paper.beam).chain(&r.baseline.paper) {
        assert!((0.0..=1.0).contains(x));
    }

    // The realistic variant: the same models observe the labels their recognizer (the intention model, trained on
    // each fold's training subjects) gives. It recognizes far above the most frequent label's share, and its
    // errors cost F1 at the first step, where the observed label matters most.
    let recognized = host_trainer::crossval::CvConfig { observed: ObservedLabels::Recognized, ..cfg.clone() };
    let q = host_trainer::crossval::cross_validate(&ds, &recognized, &|_, _| {}).unwrap();
    let mut counts = [0usize; 16];
    ds.sequences.iter().flat_map(|s| &s.labels).for_each(|&l| counts[usize::from(l)] += 1);
    let majority = *counts.iter().max().unwrap() as f64 / ds.num_frames() as f64;
    for f in &q.per_fold {
        let rec = f.recognition.as_ref().unwrap();
        assert!(rec.accuracy > majority + 0.2 && rec.accuracy < 1.0, "fold {}: {rec:?}, majority {majority}", f.fold);
    }
    assert_eq!(q.per_fold.iter().map(|f| f.recognition.as_ref().unwrap().steps).sum::<usize>(), ds.num_frames());
    assert!(q.steps[0].greedy.mean < r.steps[0].greedy.mean, "{:?} vs {:?}", q.steps[0].greedy, r.steps[0].greedy);
    // The targets are the truth either way: the same windows are scored.
    assert_eq!(q.paper.windows, r.paper.windows);
}
