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
//! `activityLabel.txt` files, parsed here by hand.

use consistency_tests::shared;
use host_trainer::data::{CsvOptions, Dataset, SUB_ACTIVITIES, read_csv};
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
    assert_eq!((ds.name.as_str(), ds.rate_hz), ("cad120-segments", 1.0));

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
