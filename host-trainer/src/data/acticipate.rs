//! ACTICIPATE-style trials (Duarte et al., "Action anticipation: reading the intentions of humans and robots",
//! RA-L 2018): gaze and body motion recorded at 120 Hz while a person places an object or gives it to someone on the
//! left, in the centre or on the right.
//!
//! Trials are CSV files read with the interchange parser ([`crate::data::csv`]) under different column names:
//!
//! * one file with a `trial` column (or `sequence`), one row per frame, trials contiguous; or
//! * a directory of CSV files, read in sorted file-name order; a file without a `trial` column is one trial whose id
//!   is the file stem.
//!
//! The `label` column holds each frame's action (a name from [`ACTIONS`] or its id by default; a trial may change
//! label from frame to frame). `frame` is optional (rows are numbered when it is absent) and so is `subject` (or
//! `group`), which becomes the trial's group. Every other column is a feature; name them with group prefixes,
//! e.g. `gaze_x`, `gaze_y`, `joint_rwrist_x`, so [`Dataset::select_features`] can pick modalities.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::csv::{Schema, Vocabulary, parse_table};
use super::{DEFAULT_MAX_INPUT_BYTES, DataError, Dataset, Step, fsutil};

/// The six ACTICIPATE actions; a label id is an index into this list.
pub const ACTIONS: [&str; 6] = ["place_left", "place_centre", "place_right", "give_left", "give_centre", "give_right"];

/// Options for [`load_acticipate`].
#[derive(Clone, Debug, PartialEq)]
pub struct ActicipateOptions {
    /// Frame rate in Hz (default 120).
    pub rate_hz: f32,
    /// The label vocabulary (default [`ACTIONS`]); label cells may be names from it or ids. `None`: names are
    /// collected in order of first appearance over all files.
    pub labels: Option<Vec<String>>,
    /// Data set name. `None` (the default): the file or directory stem (`stdin` for standard input).
    pub name: Option<String>,
    /// The largest trial file read, in bytes (default [`DEFAULT_MAX_INPUT_BYTES`], 64 MiB): a larger file is refused
    /// before it is read, and a device or pipe once more than this has arrived.
    pub max_input_bytes: u64,
}

impl Default for ActicipateOptions {
    fn default() -> Self {
        ActicipateOptions {
            rate_hz: 120.0,
            labels: Some(ACTIONS.iter().map(|s| s.to_string()).collect()),
            name: None,
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
        }
    }
}

const SCHEMA: Schema = Schema {
    sequence: &["trial", "sequence"],
    sequence_required: false,
    frame_required: false,
    segments_allowed: false,
    group: &["subject", "group"],
};

/// Loads ACTICIPATE-style trials from one CSV file or a directory of them (see the module docs); `-` reads one file
/// from standard input.
///
/// Every file must have the same feature columns; their order may differ, and features come out in the first
/// file's order. A trial id may appear in only one file.
pub fn load_acticipate(path: &Path, opts: &ActicipateOptions) -> Result<Dataset, DataError> {
    if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0) {
        return Err(
            DataError::new(format!("frame rate must be positive and finite, not {}", opts.rate_hz)).at_field("rate_hz")
        );
    }
    let files: Vec<PathBuf> = if !fsutil::is_stdio(path) && path.is_dir() {
        let files: Vec<PathBuf> = fsutil::sorted_entries(path)?
            .into_iter()
            .filter(|p| p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")))
            .collect();
        if files.is_empty() {
            return Err(DataError::new("no .csv trial files in this directory").at_path(path));
        }
        files
    } else {
        vec![path.to_path_buf()]
    };
    let mut vocab = match &opts.labels {
        Some(list) => Vocabulary::fixed(list).map_err(|e| e.at_field("labels"))?,
        None => Vocabulary::open(),
    };
    let mut feature_names: Vec<String> = Vec::new();
    let mut sequences = Vec::new();
    let mut trial_file: HashMap<String, PathBuf> = HashMap::new();
    for file in &files {
        let text = fsutil::read_text(file, opts.max_input_bytes)?;
        let stem = super::csv::file_stem(file);
        let table = parse_table(&text, file, &SCHEMA, &mut vocab, Some(&stem))?;
        let mut seqs = table.sequences;
        if feature_names.is_empty() {
            feature_names = table.feature_names;
        } else if table.feature_names != feature_names {
            let order = column_order(&feature_names, &table.feature_names).map_err(|e| e.at_path(file))?;
            let f = order.len();
            for seq in &mut seqs {
                seq.features = seq.features.chunks_exact(f).flat_map(|row| order.iter().map(|&i| row[i])).collect();
            }
        }
        for seq in seqs {
            if let Some(other) = trial_file.insert(seq.id.clone(), file.clone()) {
                return Err(DataError::new(format!("trial `{}` also appears in {}", seq.id, other.display()))
                    .at_path(file)
                    .at_field("trial"));
            }
            sequences.push(seq);
        }
    }
    let name = opts.name.clone().unwrap_or_else(|| super::csv::file_stem(path));
    Ok(Dataset { name, step: Step::frames(opts.rate_hz), feature_names, label_names: vocab.names, sequences })
}

/// For each wanted column, its index among `found`; fails naming a missing or extra column.
fn column_order(wanted: &[String], found: &[String]) -> Result<Vec<usize>, DataError> {
    let wanted_set: HashSet<&String> = wanted.iter().collect();
    if let Some(extra) = found.iter().find(|c| !wanted_set.contains(c)) {
        return Err(DataError::new("feature column not in the first file").at_field(extra.clone()));
    }
    wanted
        .iter()
        .map(|w| {
            found
                .iter()
                .position(|c| c == w)
                .ok_or_else(|| DataError::new("feature column of the first file is missing").at_field(w.clone()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fsutil::TempDir;
    use std::fs;

    #[test]
    fn one_file_with_trial_and_subject_columns() {
        let tmp = TempDir::new("acticipate");
        let path = tmp.path().join("session.csv");
        fs::write(
            &path,
            "trial,subject,label,gaze_x,gaze_y,joint_rwrist_x\n\
             t1,s1,give_left,0.1,0.2,0.3\n\
             t1,s1,give_left,0.4,0.5,0.6\n\
             t2,s2,2,1,2,3\n",
        )
        .unwrap();
        let ds = load_acticipate(&path, &ActicipateOptions::default()).unwrap();
        ds.validate().unwrap();
        assert_eq!(ds.name, "session");
        assert_eq!(ds.step, Step::frames(120.0));
        assert_eq!(ds.label_names, ACTIONS);
        assert_eq!(ds.feature_names, ["gaze_x", "gaze_y", "joint_rwrist_x"]);
        assert_eq!(ds.feature_groups(), ["gaze_", "joint_"]);
        assert_eq!(ds.sequences.len(), 2);
        let t1 = &ds.sequences[0];
        assert_eq!((t1.id.as_str(), t1.group.as_deref()), ("t1", Some("s1")));
        assert_eq!(t1.labels, [3, 3]);
        assert_eq!(t1.features, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
        let t2 = &ds.sequences[1];
        assert_eq!((t2.id.as_str(), t2.group.as_deref(), t2.labels.as_slice()), ("t2", Some("s2"), [2].as_slice()));
    }

    #[test]
    fn directory_of_trial_files_in_sorted_order() {
        let tmp = TempDir::new("acticipate");
        // Written out of order, with the columns of the second file permuted and a frame column in one only.
        fs::write(tmp.path().join("trial_b.csv"), "label,joint_x,gaze_x\nplace_right,1,2\nplace_right,3,4\n").unwrap();
        fs::write(
            tmp.path().join("trial_a.csv"),
            "frame,gaze_x,label,joint_x,subject\r\n10,0.5,place_left,-1,p7\r\n12,0.25,give_centre,-2,p7\r\n",
        )
        .unwrap();
        fs::write(tmp.path().join("notes.txt"), "not a trial").unwrap();
        let ds = load_acticipate(tmp.path(), &ActicipateOptions { name: Some("demo".into()), ..Default::default() })
            .unwrap();
        assert_eq!(ds.name, "demo");
        assert_eq!(ds.feature_names, ["gaze_x", "joint_x"]);
        let ids: Vec<&str> = ds.sequences.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["trial_a", "trial_b"]);
        let (a, b) = (&ds.sequences[0], &ds.sequences[1]);
        assert_eq!(a.group.as_deref(), Some("p7"));
        assert_eq!(a.labels, [0, 4]); // labelled per frame
        assert_eq!(a.features, [0.5, -1.0, 0.25, -2.0]);
        assert_eq!(b.group, None);
        assert_eq!(b.labels, [2, 2]);
        assert_eq!(b.features, [2.0, 1.0, 4.0, 3.0]); // reordered to the first file's columns
    }

    #[test]
    fn open_vocabulary_spans_files() {
        let tmp = TempDir::new("acticipate");
        fs::write(tmp.path().join("1.csv"), "label,x\nwave,1\n").unwrap();
        fs::write(tmp.path().join("2.csv"), "label,x\npoint,1\nwave,2\n").unwrap();
        let opts = ActicipateOptions { labels: None, ..Default::default() };
        let ds = load_acticipate(tmp.path(), &opts).unwrap();
        assert_eq!(ds.label_names, ["wave", "point"]);
        assert_eq!(ds.sequences[1].labels, [1, 0]);
    }

    #[test]
    fn bad_trials_are_located() {
        let tmp = TempDir::new("acticipate");
        let file = |name: &str, text: &str| {
            let p = tmp.path().join(name);
            fs::write(&p, text).unwrap();
            p
        };
        let p = file("u.csv", "label,x\nplace_left,1\nwave,2\n");
        let e = load_acticipate(&p, &ActicipateOptions::default()).unwrap_err();
        assert_eq!((e.path.as_deref(), e.line, e.field.as_deref()), (Some(p.as_path()), Some(3), Some("label")));
        let p = file("f.csv", "trial,label,x\nt,place_left,1\nt,place_left,oops\n");
        let e = load_acticipate(&p, &ActicipateOptions::default()).unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("x")));
        let p = file("n.csv", "trial,x\nt,1\n");
        assert_eq!(load_acticipate(&p, &ActicipateOptions::default()).unwrap_err().field.as_deref(), Some("label"));

        let dir = tmp.path().join("d");
        fs::create_dir(&dir).unwrap();
        let e = load_acticipate(&dir, &ActicipateOptions::default()).unwrap_err();
        assert!(e.message.contains("no .csv"), "{e}");
        fs::write(dir.join("a.csv"), "trial,label,x,y\nt1,0,1,2\n").unwrap();
        fs::write(dir.join("b.csv"), "trial,label,x,z\nt2,0,1,2\n").unwrap();
        let e = load_acticipate(&dir, &ActicipateOptions::default()).unwrap_err();
        assert_eq!((e.path, e.field.as_deref()), (Some(dir.join("b.csv")), Some("z")));
        fs::write(dir.join("b.csv"), "trial,label,x\nt2,0,1\n").unwrap();
        let e = load_acticipate(&dir, &ActicipateOptions::default()).unwrap_err();
        assert_eq!((e.path, e.field.as_deref()), (Some(dir.join("b.csv")), Some("y")));
        fs::write(dir.join("b.csv"), "trial,label,y,x\nt1,0,1,2\n").unwrap();
        let e = load_acticipate(&dir, &ActicipateOptions::default()).unwrap_err();
        assert!(e.message.contains("trial `t1` also appears in"), "{e}");
        let e = load_acticipate(&tmp.path().join("missing.csv"), &ActicipateOptions::default()).unwrap_err();
        assert!(e.message.contains("cannot read"), "{e}");
        let opts = ActicipateOptions { rate_hz: f32::NAN, ..Default::default() };
        assert_eq!(load_acticipate(&dir, &opts).unwrap_err().field.as_deref(), Some("rate_hz"));
    }

    #[test]
    fn trial_files_over_the_limit_are_refused_naming_them() {
        assert_eq!(ActicipateOptions::default().max_input_bytes, DEFAULT_MAX_INPUT_BYTES);
        let tmp = TempDir::new("acticipate");
        fs::write(tmp.path().join("a.csv"), "label,x\nplace_left,1\n").unwrap();
        fs::write(tmp.path().join("b.csv"), "label,x\nplace_left,1\nplace_left,2\n").unwrap();
        let len = fs::metadata(tmp.path().join("b.csv")).unwrap().len();
        let opts = ActicipateOptions { max_input_bytes: len, ..Default::default() };
        assert_eq!(load_acticipate(tmp.path(), &opts).unwrap().sequences.len(), 2);
        let opts = ActicipateOptions { max_input_bytes: len - 1, ..Default::default() };
        let e = load_acticipate(tmp.path(), &opts).unwrap_err();
        assert_eq!(e.path, Some(tmp.path().join("b.csv")));
        assert!(e.message.contains("--max-input-mib"), "{e}");
    }
}
