//! The CSV interchange format: one row per time step, any number of sequences per file.
//!
//! ```text
//! # name: cad120-like
//! # rate_hz: 5
//! # labels: reaching,moving,pouring
//! sequence,frame,label,group,f0,f1
//! video1,0,reaching,subject1,0.25,-1.5
//! video1,1,moving,subject1,0.5,-1.25
//! video2,0,pouring,subject2,1,2
//! ```
//!
//! * The header row is required. The columns `sequence`, `frame` and `label` are found by name, the optional
//!   `group` column likewise; every other column is a feature, in header order. Column order is free.
//! * Before the header, comment lines `# rate_hz: N`, `# name: TEXT` and `# labels: A,B,...` carry the data set's
//!   metadata (other `#` lines and blank lines are ignored anywhere). [`write_csv`] writes them (`rate_hz` for frame
//!   data only), so a written file reads back identically, including label names no frame uses.
//! * The index column is `frame` or `segment`, a non-negative integer; the rows of a sequence must be contiguous
//!   with strictly increasing indices (gaps are allowed; the numbers themselves are not kept). Its name says what a
//!   row is: a `frame` at the rate of `# rate_hz:` (or `--rate-hz`), or a `segment` (one sub-activity of its own
//!   duration, such as CAD-120's segment features), which has no rate: windows and horizons count segments.
//! * A label cell is a name. When a label list is known (from [`CsvOptions::labels`], else the `# labels:` line) a
//!   cell may also be an integer id below the list's length, and names outside the list are errors; otherwise the
//!   label names are collected in order of first appearance.
//! * An empty `group` cell means the sequence has no group.
//! * Cells are trimmed of surrounding spaces. A cell may be enclosed in double quotes to hold commas, `#` or
//!   surrounding spaces (`""` inside quotes is a quote); a quoted cell cannot span lines. Lines may end in CRLF.
//! * Feature values are decimal numbers; NaN and infinities are rejected.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use super::{DEFAULT_MAX_INPUT_BYTES, DataError, Dataset, Sequence, Step, fsutil};

/// Options for reading the CSV interchange format.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvOptions {
    /// Frame rate in Hz. `None` (the default): take it from the file's `# rate_hz:` line, and fail if there is none
    /// and the index column is `frame`. A value given here overrides the file's; it is refused for segment data.
    pub rate_hz: Option<f32>,
    /// The label vocabulary (label id = index). `None` (the default): the file's `# labels:` line, or else the
    /// names in order of first appearance. A list given here overrides the file's.
    pub labels: Option<Vec<String>>,
    /// Data set name. `None` (the default): the file's `# name:` line, or else the file stem (`stdin` for standard
    /// input).
    pub name: Option<String>,
    /// The largest file [`read_csv`] reads, in bytes (default [`DEFAULT_MAX_INPUT_BYTES`], 64 MiB): a larger file is
    /// refused before it is read, and a device or pipe once more than this has arrived.
    pub max_input_bytes: u64,
}

impl Default for CsvOptions {
    fn default() -> Self {
        CsvOptions { rate_hz: None, labels: None, name: None, max_input_bytes: DEFAULT_MAX_INPUT_BYTES }
    }
}

/// Reads a data set from a CSV file in the interchange format (see the module docs); `-` reads standard input. A
/// file over [`CsvOptions::max_input_bytes`] is an error naming it.
pub fn read_csv(path: &Path, opts: &CsvOptions) -> Result<Dataset, DataError> {
    let text = fsutil::read_text(path, opts.max_input_bytes)?;
    parse_csv(&text, path, opts)
}

/// Parses CSV text in the interchange format; `source` names the text in errors and gives the default data set name.
pub fn parse_csv(text: &str, source: &Path, opts: &CsvOptions) -> Result<Dataset, DataError> {
    let meta = read_metadata(text, source)?;
    let mut vocab = match (&opts.labels, &meta.labels) {
        (Some(list), _) => Vocabulary::fixed(list).map_err(|e| e.at_field("labels"))?,
        (None, Some((list, line))) => Vocabulary::fixed(list).map_err(|e| e.at_path(source).at_line(*line))?,
        (None, None) => Vocabulary::open(),
    };
    let table = parse_table(text, source, &INTERCHANGE, &mut vocab, None)?;
    let step = if table.segments {
        let given = match (opts.rate_hz, &meta.rate_hz) {
            (Some(_), _) => Some(DataError::new("--rate-hz given for segment data (its index column is `segment`)")),
            (None, Some((_, line))) => Some(
                DataError::new(
                    "a `# rate_hz:` line in segment data (its index column is `segment`): remove the line, or name the \
                     index column `frame` if the rows are frames",
                )
                .at_line(*line),
            ),
            (None, None) => None,
        };
        if let Some(e) = given {
            return Err(e.at_path(source).at_field("rate_hz"));
        }
        Step::Segment
    } else {
        let rate_hz = match (opts.rate_hz, &meta.rate_hz) {
            (Some(r), _) => r,
            (None, Some((r, _))) => *r,
            (None, None) => {
                return Err(DataError::new(
                    "frame rate unknown: give --rate-hz HZ or add a `# rate_hz: N` line before the header (or \
                     name the index column `segment` when each row is a segment)",
                )
                .at_path(source)
                .at_field("rate_hz"));
            }
        };
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(DataError::new(format!("frame rate must be positive and finite, not {rate_hz}"))
                .at_path(source)
                .at_field("rate_hz"));
        }
        Step::frames(rate_hz)
    };
    let name = opts.name.clone().or(meta.name).unwrap_or_else(|| file_stem(source));
    Ok(Dataset { name, step, feature_names: table.feature_names, label_names: vocab.names, sequences: table.sequences })
}

/// Writes a data set in the interchange format, atomically (a temporary file in the same directory is renamed over
/// `path`). Floats are printed in Rust's shortest round-trip form, so [`read_csv`] gives back the same bits.
///
/// Fails without writing when the data set is inconsistent ([`Dataset::validate`]) or holds a name the format
/// cannot carry: an empty sequence id or group, or any name with a line break.
pub fn write_csv(ds: &Dataset, path: &Path) -> Result<(), DataError> {
    ds.validate().map_err(|e| e.at_path(path))?;
    let text = format_csv(ds).map_err(|e| e.at_path(path))?;
    fsutil::write_atomic(path, text.as_bytes())
}

/// Renders a (valid) data set as interchange-format text.
fn format_csv(ds: &Dataset) -> Result<String, DataError> {
    let f = ds.num_features();
    let with_group = ds.sequences.iter().any(|s| s.group.is_some());
    let mut out = String::with_capacity(64 + ds.num_frames() * (f * 10 + 24));
    // `write!` to a String cannot fail; the results are ignored for that reason.
    let _ = writeln!(out, "# name: {}", quote(&ds.name, "name")?);
    if let Some(rate) = ds.step.rate_hz() {
        let _ = writeln!(out, "# rate_hz: {rate}");
    }
    out.push_str("# labels: ");
    push_record(&mut out, ds.label_names.iter().map(String::as_str), "label name")?;
    out.push('\n');
    let index = ds.step.unit();
    let fixed: &[&str] =
        if with_group { &["sequence", index, "label", "group"] } else { &["sequence", index, "label"] };
    push_record(&mut out, fixed.iter().copied().chain(ds.feature_names.iter().map(String::as_str)), "feature name")?;
    out.push('\n');
    for seq in &ds.sequences {
        if seq.id.is_empty() {
            return Err(DataError::new("empty sequence id cannot be written").at_field("sequence"));
        }
        let id = quote(&seq.id, "sequence")?;
        let group = match &seq.group {
            Some(g) if g.is_empty() => {
                return Err(DataError::new(format!("sequence `{}`: empty group name cannot be written", seq.id))
                    .at_field("group"));
            }
            Some(g) => quote(g, "group")?,
            None => Cow::Borrowed(""),
        };
        for (t, &label) in seq.labels.iter().enumerate() {
            let _ = write!(out, "{id},{t},{}", quote(&ds.label_names[usize::from(label)], "label")?);
            if with_group {
                let _ = write!(out, ",{group}");
            }
            for v in seq.frame(t, f) {
                let _ = write!(out, ",{v}");
            }
            out.push('\n');
        }
    }
    Ok(out)
}

/// Appends `cells` as one comma-separated record, quoting where needed.
fn push_record<'a>(out: &mut String, cells: impl Iterator<Item = &'a str>, what: &str) -> Result<(), DataError> {
    for (i, cell) in cells.enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push_str(&quote(cell, what)?);
    }
    Ok(())
}

/// `cell` as it must appear in a record: quoted when it holds a comma or quote, starts with `#`, is empty or has
/// surrounding white space (all of which the reader would otherwise change); line breaks cannot be represented.
fn quote<'a>(cell: &'a str, what: &str) -> Result<Cow<'a, str>, DataError> {
    if cell.contains(['\n', '\r']) {
        return Err(DataError::new(format!("{what} {cell:?} contains a line break and cannot be written")));
    }
    let needs = cell.is_empty() || cell.contains([',', '"']) || cell.starts_with('#') || cell.trim() != cell;
    Ok(if needs { Cow::Owned(format!("\"{}\"", cell.replace('"', "\"\""))) } else { Cow::Borrowed(cell) })
}

/// The file stem of `path`, the default name of what it holds; `stdin` for standard input (`-`).
pub(crate) fn file_stem(path: &Path) -> String {
    if fsutil::is_stdio(path) {
        return "stdin".into();
    }
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Which header names play which role; shared with the ACTICIPATE loader, which names its columns differently.
pub(crate) struct Schema {
    /// Accepted names of the sequence column, in order of preference.
    pub sequence: &'static [&'static str],
    /// Whether a sequence column is required (if not, every row belongs to the caller's default sequence).
    pub sequence_required: bool,
    /// Whether the `frame` column is required (if not and absent, frames are numbered by row).
    pub frame_required: bool,
    /// Whether the index column may be `segment` instead of `frame` (rows are segments, with no rate).
    pub segments_allowed: bool,
    /// Accepted names of the optional group column.
    pub group: &'static [&'static str],
}

const INTERCHANGE: Schema = Schema {
    sequence: &["sequence"],
    sequence_required: true,
    frame_required: true,
    segments_allowed: true,
    group: &["group"],
};

/// A label vocabulary: fixed (a given list; cells may be names or ids) or open (names collected as they appear).
pub(crate) struct Vocabulary {
    /// The label names; an id is an index.
    pub names: Vec<String>,
    index: HashMap<String, u16>,
    fixed: bool,
}

impl Vocabulary {
    /// A fixed vocabulary; fails on an empty list, duplicate or empty names, or more names than 16-bit ids.
    pub fn fixed(names: &[String]) -> Result<Self, DataError> {
        if names.is_empty() {
            return Err(DataError::new("label list is empty"));
        }
        if names.len() > usize::from(u16::MAX) + 1 {
            return Err(DataError::new(format!("{} labels do not fit 16-bit ids", names.len())));
        }
        let mut index = HashMap::new();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(DataError::new("label list contains an empty name"));
            }
            if index.insert(n.clone(), i as u16).is_some() {
                return Err(DataError::new(format!("label list names `{n}` twice")));
            }
        }
        Ok(Vocabulary { names: names.to_vec(), index, fixed: true })
    }

    /// An open vocabulary that grows in order of first appearance.
    pub fn open() -> Self {
        Vocabulary { names: Vec::new(), index: HashMap::new(), fixed: false }
    }

    /// The id of a label cell: a known name first; in a fixed vocabulary also an integer id.
    fn resolve(&mut self, cell: &str) -> Result<u16, String> {
        if let Some(&id) = self.index.get(cell) {
            return Ok(id);
        }
        if cell.is_empty() {
            return Err("empty label".into());
        }
        if self.fixed {
            return match cell.parse::<usize>() {
                Ok(id) if id < self.names.len() => Ok(id as u16),
                Ok(id) => Err(format!("label id {id} out of range ({} labels)", self.names.len())),
                Err(_) => Err(format!("unknown label `{cell}` (known: {})", self.names.join(", "))),
            };
        }
        if self.names.len() > usize::from(u16::MAX) {
            return Err("more than 65536 distinct labels".into());
        }
        let id = self.names.len() as u16;
        self.names.push(cell.to_string());
        self.index.insert(cell.to_string(), id);
        Ok(id)
    }
}

/// Data set metadata from the comment lines before the header.
#[derive(Debug, Default)]
pub(crate) struct Metadata {
    /// The rate and the line it came from.
    pub rate_hz: Option<(f32, usize)>,
    pub name: Option<String>,
    /// The label list and the line it came from.
    pub labels: Option<(Vec<String>, usize)>,
}

/// Whether a line carries nothing for the parser (blank or a `#` comment).
fn is_skipped(line: &str) -> bool {
    let t = line.trim_start();
    t.is_empty() || t.starts_with('#')
}

/// Reads the `# key: value` lines before the header; unknown keys and other comments are ignored.
pub(crate) fn read_metadata(text: &str, source: &Path) -> Result<Metadata, DataError> {
    let mut meta = Metadata::default();
    for (i, line) in text.lines().enumerate() {
        if !is_skipped(line) {
            break;
        }
        let Some(body) = line.trim_start().strip_prefix('#') else { continue };
        let Some((key, value)) = body.split_once(':') else { continue };
        let at = |e: String, key: &str| DataError::new(e).at_path(source).at_line(i + 1).at_field(key.to_string());
        let key = key.trim();
        let cells = || split_record(value).map_err(|e| at(e, key));
        match key {
            "rate_hz" => {
                let v = value.trim();
                meta.rate_hz = Some((v.parse::<f32>().map_err(|_| at(format!("`{v}` is not a number"), key))?, i + 1));
            }
            "name" => match cells()?.as_slice() {
                [one] => meta.name = Some(one.to_string()),
                _ => return Err(at("expected one value (quote a name holding commas)".into(), key)),
            },
            "labels" => meta.labels = Some((cells()?.into_iter().map(Cow::into_owned).collect(), i + 1)),
            _ => {}
        }
    }
    Ok(meta)
}

/// Splits one line into cells (see the module docs for the quoting rules).
pub(crate) fn split_record(line: &str) -> Result<Vec<Cow<'_, str>>, String> {
    let mut cells = Vec::new();
    let mut rest = line;
    loop {
        let trimmed = rest.trim_start();
        if let Some(quoted) = trimmed.strip_prefix('"') {
            let mut cell = String::new();
            let mut chars = quoted.char_indices();
            let after = loop {
                match chars.next() {
                    None => return Err("unterminated quoted field (a quoted field cannot span lines)".into()),
                    Some((i, '"')) => {
                        if quoted[i + 1..].starts_with('"') {
                            cell.push('"');
                            chars.next();
                        } else {
                            break &quoted[i + 1..];
                        }
                    }
                    Some((_, c)) => cell.push(c),
                }
            };
            cells.push(Cow::Owned(cell));
            let after = after.trim_start();
            match after.strip_prefix(',') {
                Some(next) => rest = next,
                None if after.is_empty() => return Ok(cells),
                None => return Err(format!("unexpected text `{after}` after a closing quote")),
            }
        } else {
            let (cell, next) = match rest.split_once(',') {
                Some((cell, next)) => (cell, Some(next)),
                None => (rest, None),
            };
            if cell.contains('"') {
                return Err(format!("stray quote in unquoted field `{}` (quote the whole field)", cell.trim()));
            }
            cells.push(Cow::Borrowed(cell.trim()));
            match next {
                Some(next) => rest = next,
                None => return Ok(cells),
            }
        }
    }
}

/// Rows parsed from one file: feature columns and the sequences they form.
pub(crate) struct Table {
    pub feature_names: Vec<String>,
    pub sequences: Vec<Sequence>,
    /// Whether the index column was `segment` (rows are segments).
    pub segments: bool,
}

/// The sequence being assembled from contiguous rows.
struct Open {
    seq: Sequence,
    last_frame: u64,
}

/// Parses the header and rows of `text` per `schema`, resolving labels through `vocab`. Rows without a sequence
/// column belong to `default_sequence` (which the schema must then allow).
pub(crate) fn parse_table(
    text: &str,
    source: &Path,
    schema: &Schema,
    vocab: &mut Vocabulary,
    default_sequence: Option<&str>,
) -> Result<Table, DataError> {
    let err = |line: usize, msg: String| DataError::new(msg).at_path(source).at_line(line);
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !is_skipped(l));
    let Some((header_line, header)) = lines.next() else {
        return Err(DataError::new("no header row (the file is empty)").at_path(source));
    };
    let columns: Vec<String> =
        split_record(header).map_err(|e| err(header_line, e))?.into_iter().map(Cow::into_owned).collect();
    for (i, c) in columns.iter().enumerate() {
        if c.is_empty() {
            return Err(err(header_line, format!("header column {} has no name", i + 1)));
        }
        if columns[..i].contains(c) {
            return Err(err(header_line, "duplicate column".into()).at_field(c.clone()));
        }
    }
    let find = |names: &[&str]| names.iter().find_map(|n| columns.iter().position(|c| c == n));
    let missing = |name: &str| err(header_line, format!("header has no `{name}` column")).at_field(name.to_string());
    let seq_col = find(schema.sequence);
    if seq_col.is_none() && (schema.sequence_required || default_sequence.is_none()) {
        return Err(missing(schema.sequence[0]));
    }
    let (frame_col, segments) = match (find(&["frame"]), schema.segments_allowed.then(|| find(&["segment"])).flatten())
    {
        (Some(_), Some(_)) => {
            return Err(err(header_line, "header has both `frame` and `segment` columns: keep one".into())
                .at_field("segment".to_string()));
        }
        (None, Some(c)) => (Some(c), true),
        (f, None) => (f, false),
    };
    if frame_col.is_none() && schema.frame_required {
        return Err(if schema.segments_allowed {
            err(header_line, "header has no `frame` column (or `segment`, when each row is a segment)".into())
                .at_field("frame".to_string())
        } else {
            missing("frame")
        });
    }
    let unit = if segments { "segment" } else { "frame" };
    let label_col = find(&["label"]).ok_or_else(|| missing("label"))?;
    let group_col = find(schema.group);
    let special = [seq_col, frame_col, Some(label_col), group_col];
    let feature_cols: Vec<usize> = (0..columns.len()).filter(|i| !special.contains(&Some(*i))).collect();
    if feature_cols.is_empty() {
        return Err(err(header_line, "header has no feature columns".into()));
    }

    let mut sequences: Vec<Sequence> = Vec::new();
    // Where each finished sequence's rows ended, to report a sequence that reappears later.
    let mut ended_at: HashMap<String, usize> = HashMap::new();
    let mut open: Option<Open> = None;
    let mut last_line = header_line;
    for (line_no, line) in lines {
        let cells = split_record(line).map_err(|e| err(line_no, e))?;
        if cells.len() != columns.len() {
            return Err(err(
                line_no,
                format!("expected {} fields as in the header, found {}", columns.len(), cells.len()),
            ));
        }
        let cell_err = |col: usize, msg: String| err(line_no, msg).at_field(columns[col].clone());
        let id: &str = match seq_col {
            Some(c) if cells[c].is_empty() => return Err(cell_err(c, "empty sequence id".into())),
            Some(c) => &cells[c],
            None => default_sequence.unwrap_or_default(),
        };
        let group = group_col.map(|c| &cells[c]).filter(|g| !g.is_empty()).map(|g| g.to_string());

        let cur = match open.take() {
            Some(o) if o.seq.id == id => open.insert(o),
            previous => {
                if let Some(done) = previous {
                    ended_at.insert(done.seq.id.clone(), last_line);
                    sequences.push(done.seq);
                }
                if let Some(&end) = ended_at.get(id) {
                    let msg =
                        format!("rows of sequence `{id}` are not contiguous (its earlier rows ended at line {end})");
                    return Err(match seq_col {
                        Some(c) => cell_err(c, msg),
                        None => err(line_no, msg),
                    });
                }
                let seq = Sequence {
                    id: id.to_string(),
                    group: group.clone(),
                    features: Vec::new(),
                    labels: Vec::new(),
                    observed: None,
                };
                open.insert(Open { seq, last_frame: 0 })
            }
        };

        if cur.seq.group != group {
            let c = group_col.unwrap_or_default();
            return Err(cell_err(
                c,
                format!(
                    "group `{}` differs from `{}` on earlier rows of sequence `{id}`",
                    group.as_deref().unwrap_or(""),
                    cur.seq.group.as_deref().unwrap_or("")
                ),
            ));
        }
        let frame = match frame_col {
            Some(c) => cells[c]
                .parse::<u64>()
                .map_err(|_| cell_err(c, format!("`{}` is not a {unit} number (a non-negative integer)", cells[c])))?,
            None => cur.seq.len() as u64,
        };
        if !cur.seq.is_empty() && frame <= cur.last_frame {
            return Err(cell_err(
                frame_col.unwrap_or_default(),
                format!(
                    "{unit} {frame} does not follow {unit} {} of sequence `{id}` ({unit}s must increase)",
                    cur.last_frame
                ),
            ));
        }
        cur.last_frame = frame;
        let label = vocab.resolve(&cells[label_col]).map_err(|e| cell_err(label_col, e))?;
        cur.seq.labels.push(label);
        for &c in &feature_cols {
            let cell = &cells[c];
            let v = cell.parse::<f32>().map_err(|_| cell_err(c, format!("`{cell}` is not a number")))?;
            if !v.is_finite() {
                return Err(cell_err(c, format!("`{cell}` is not a finite number")));
            }
            cur.seq.features.push(v);
        }
        last_line = line_no;
    }
    if let Some(done) = open {
        sequences.push(done.seq);
    }
    if sequences.is_empty() {
        return Err(DataError::new("no data rows after the header").at_path(source));
    }
    Ok(Table { feature_names: feature_cols.iter().map(|&c| columns[c].clone()).collect(), sequences, segments })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::fsutil::TempDir;

    fn parse(text: &str) -> Result<Dataset, DataError> {
        parse_csv(text, Path::new("t.csv"), &CsvOptions { rate_hz: Some(5.0), ..CsvOptions::default() })
    }

    fn parse_err(text: &str) -> DataError {
        parse(text).expect_err("must fail")
    }

    #[test]
    fn parses_sequences_labels_groups_and_features() {
        let text = "sequence,frame,label,group,gaze_x,joint_a\r\n\
                    v1,0,reach,s1,0.5,-1\r\n\
                    v1,3,move,s1,1.25,2e-3\r\n\
                    \r\n\
                    # a comment between rows\r\n\
                    v2,7,reach,,  4 ,5\r\n";
        let ds = parse(text).unwrap();
        assert_eq!(ds.name, "t");
        assert_eq!(ds.step, Step::frames(5.0));
        assert_eq!(ds.feature_names, ["gaze_x", "joint_a"]);
        assert_eq!(ds.label_names, ["reach", "move"]);
        assert_eq!(ds.sequences.len(), 2);
        let v1 = &ds.sequences[0];
        assert_eq!((v1.id.as_str(), v1.group.as_deref()), ("v1", Some("s1")));
        assert_eq!(v1.features, [0.5, -1.0, 1.25, 0.002]);
        assert_eq!(v1.labels, [0, 1]);
        let v2 = &ds.sequences[1];
        assert_eq!((v2.id.as_str(), v2.group.as_deref()), ("v2", None));
        assert_eq!(v2.features, [4.0, 5.0]);
        assert_eq!(v2.labels, [0]);
    }

    #[test]
    fn columns_are_found_by_name_in_any_order() {
        let ds = parse("a,label,frame,b,sequence\n1,x,0,2,s\n3,y,1,4,s\n").unwrap();
        assert_eq!(ds.feature_names, ["a", "b"]);
        assert_eq!(ds.sequences[0].features, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(ds.sequences[0].group, None);
    }

    #[test]
    fn a_segment_index_needs_no_rate_and_refuses_one() {
        let text = "sequence,segment,label,x\ns,0,a,1\ns,3,b,2\nt,0,a,3\n";
        let ds = parse_csv(text, Path::new("seg.csv"), &CsvOptions::default()).unwrap();
        assert_eq!(ds.step, Step::Segment);
        assert_eq!((ds.sequences.len(), ds.num_frames(), ds.feature_names.as_slice()), (2, 3, &["x".to_string()][..]));

        // A rate contradicts segments, from the file or the caller; each refusal names where.
        let err =
            parse_csv(&format!("# rate_hz: 5\n{text}"), Path::new("seg.csv"), &CsvOptions::default()).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (Some(1), Some("rate_hz")));
        let given = CsvOptions { rate_hz: Some(5.0), ..CsvOptions::default() };
        let err = parse_csv(text, Path::new("seg.csv"), &given).unwrap_err();
        assert!(err.message.contains("--rate-hz given for segment data"), "{err}");
        let err = parse_err("sequence,frame,segment,label,x\ns,0,0,a,1\n");
        assert!(err.message.contains("both `frame` and `segment`"), "{err}");
        // Messages speak of segments.
        let err = parse_err("sequence,segment,label,x\ns,2,a,1\ns,1,a,1\n");
        assert!(err.message.contains("segment 1 does not follow segment 2"), "{err}");
        // Frame data without a rate names the way out for segment data.
        let err =
            parse_csv("sequence,frame,label,x\ns,0,a,1\n", Path::new("f.csv"), &CsvOptions::default()).unwrap_err();
        assert!(err.message.contains("`segment`"), "{err}");
    }

    #[test]
    fn segment_data_round_trips_without_a_rate() {
        let ds =
            parse_csv("sequence,segment,label,x\ns,0,a,1.5\ns,1,b,2\n", Path::new("s.csv"), &CsvOptions::default())
                .unwrap();
        let text = format_csv(&ds).unwrap();
        assert!(!text.contains("rate_hz") && text.contains("sequence,segment,label,x"), "{text}");
        let back = parse_csv(&text, Path::new("s.csv"), &CsvOptions::default()).unwrap();
        assert_eq!(back.step, Step::Segment);
        assert_eq!(back.sequences, ds.sequences);
    }

    #[test]
    fn label_list_accepts_names_and_ids() {
        let opts = CsvOptions {
            rate_hz: Some(1.0),
            labels: Some(vec!["a".into(), "b".into(), "c".into()]),
            name: Some("given".into()),
            ..CsvOptions::default()
        };
        let ds = parse_csv("sequence,frame,label,x\ns,0,c,1\ns,1,0,1\ns,2,2,1\n", Path::new("d/x.csv"), &opts).unwrap();
        assert_eq!(ds.name, "given");
        assert_eq!(ds.label_names, ["a", "b", "c"]);
        assert_eq!(ds.sequences[0].labels, [2, 0, 2]);
        let err = parse_csv("sequence,frame,label,x\ns,0,a,1\ns,1,zz,1\n", Path::new("x.csv"), &opts).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (Some(3), Some("label")));
        assert!(err.message.contains("unknown label `zz`"), "{err}");
        let err = parse_csv("sequence,frame,label,x\ns,0,3,1\n", Path::new("x.csv"), &opts).unwrap_err();
        assert!(err.message.contains("label id 3 out of range"), "{err}");
        // Without a list, an integer is just a name.
        assert_eq!(parse("sequence,frame,label,x\ns,0,7,1\n").unwrap().label_names, ["7"]);
    }

    #[test]
    fn metadata_lines_give_rate_name_and_labels() {
        let text = "# name: \"demo, one\"\n# rate_hz: 120\n# a free comment: ignored\n# labels: p,q,r\n\
                    sequence,frame,label,x\ns,0,1,0.5\n";
        let ds = parse_csv(text, Path::new("m.csv"), &CsvOptions::default()).unwrap();
        assert_eq!(ds.name, "demo, one");
        assert_eq!(ds.step, Step::frames(120.0));
        assert_eq!(ds.label_names, ["p", "q", "r"]);
        assert_eq!(ds.sequences[0].labels, [1]);
        // Options override the file.
        let opts = CsvOptions {
            rate_hz: Some(2.0),
            labels: Some(vec!["r".into(), "q".into()]),
            name: None,
            ..CsvOptions::default()
        };
        let ds = parse_csv(text, Path::new("m.csv"), &opts).unwrap();
        assert_eq!((ds.step, ds.label_names.len(), ds.sequences[0].labels[0]), (Step::frames(2.0), 2, 1));
        let err =
            parse_csv("sequence,frame,label,x\ns,0,a,1\n", Path::new("m.csv"), &CsvOptions::default()).unwrap_err();
        assert_eq!(err.field.as_deref(), Some("rate_hz"));
        let err = parse_csv("# rate_hz: fast\nsequence,frame,label,x\n", Path::new("m.csv"), &CsvOptions::default())
            .unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (Some(1), Some("rate_hz")));
        let err =
            parse_csv("# rate_hz: -1\nsequence,frame,label,x\ns,0,a,1\n", Path::new("m.csv"), &CsvOptions::default())
                .unwrap_err();
        assert!(err.message.contains("positive"), "{err}");
    }

    #[test]
    fn quoted_fields() {
        let ds = parse("sequence,frame,label,\"x,1\"\n\"a \"\"b\"\", c\" , 0 ,\" lab \",1\n").unwrap();
        assert_eq!(ds.feature_names, ["x,1"]);
        assert_eq!(ds.sequences[0].id, "a \"b\", c");
        assert_eq!(ds.label_names, [" lab "]);
        let err = parse_err("sequence,frame,label,x\n\"open,0,a,1\n");
        assert_eq!(err.line, Some(2));
        assert!(err.message.contains("unterminated"), "{err}");
        assert!(parse_err("sequence,frame,label,x\nab\"c,0,a,1\n").message.contains("stray quote"));
        assert!(parse_err("sequence,frame,label,x\n\"a\"b,0,a,1\n").message.contains("after a closing quote"));
    }

    #[test]
    fn every_bad_input_is_located() {
        let cases: &[(&str, Option<usize>, Option<&str>, &str)] = &[
            ("", None, None, "no header"),
            ("\n# only comments\n", None, None, "no header"),
            ("sequence,frame,label,x\n", None, None, "no data rows"),
            ("frame,label,x\n", Some(1), Some("sequence"), "no `sequence` column"),
            ("sequence,label,x\n", Some(1), Some("frame"), "no `frame` column"),
            ("sequence,frame,x\n", Some(1), Some("label"), "no `label` column"),
            ("sequence,frame,label\n", Some(1), None, "no feature columns"),
            ("sequence,frame,label,x,x\n", Some(1), Some("x"), "duplicate column"),
            ("sequence,frame,label,,x\n", Some(1), None, "no name"),
            ("sequence,frame,label,x\ns,0,a\n", Some(2), None, "expected 4 fields"),
            ("sequence,frame,label,x\ns,0,a,1,2\n", Some(2), None, "found 5"),
            ("sequence,frame,label,x\ns,0,a,abc\n", Some(2), Some("x"), "not a number"),
            ("sequence,frame,label,x\ns,0,a,NaN\n", Some(2), Some("x"), "not a finite"),
            ("sequence,frame,label,x\ns,0,a,inf\n", Some(2), Some("x"), "not a finite"),
            ("sequence,frame,label,x\ns,0,a,1e39\n", Some(2), Some("x"), "not a finite"),
            ("sequence,frame,label,x\ns,0,a,\n", Some(2), Some("x"), "not a number"),
            ("sequence,frame,label,x\ns,0,,1\n", Some(2), Some("label"), "empty label"),
            ("sequence,frame,label,x\n,0,a,1\n", Some(2), Some("sequence"), "empty sequence id"),
            ("sequence,frame,label,x\ns,-1,a,1\n", Some(2), Some("frame"), "not a frame number"),
            ("sequence,frame,label,x\ns,1.5,a,1\n", Some(2), Some("frame"), "not a frame number"),
            ("sequence,frame,label,x\ns,2,a,1\ns,2,a,1\n", Some(3), Some("frame"), "does not follow frame 2"),
            ("sequence,frame,label,x\ns,2,a,1\ns,1,a,1\n", Some(3), Some("frame"), "frames must increase"),
            (
                "sequence,frame,label,x\ns,0,a,1\nt,0,a,1\n\ns,1,a,1\n",
                Some(5),
                Some("sequence"),
                "not contiguous (its earlier rows ended at line 2)",
            ),
            ("sequence,frame,label,group,x\ns,0,a,g1,1\ns,1,a,g2,1\n", Some(3), Some("group"), "differs"),
            ("sequence,frame,label,group,x\ns,0,a,g1,1\ns,1,a,,1\n", Some(3), Some("group"), "differs"),
        ];
        for &(text, line, field, msg) in cases {
            let err = parse_err(text);
            assert_eq!(err.path.as_deref(), Some(Path::new("t.csv")), "{text:?}");
            assert_eq!(err.line, line, "{text:?}: {err}");
            assert_eq!(err.field.as_deref(), field, "{text:?}: {err}");
            assert!(err.message.contains(msg), "{text:?}: {err}");
        }
    }

    #[test]
    fn unreadable_file_is_an_error_naming_it() {
        let dir = TempDir::new("csv");
        let path = dir.path().join("missing.csv");
        let err = read_csv(&path, &CsvOptions::default()).unwrap_err();
        assert_eq!(err.path.as_deref(), Some(path.as_path()));
        assert!(err.to_string().contains("missing.csv"));
    }

    #[test]
    fn files_over_the_limit_are_refused_naming_them_and_the_flag() {
        assert_eq!(CsvOptions::default().max_input_bytes, DEFAULT_MAX_INPUT_BYTES);
        let dir = TempDir::new("csv");
        let path = dir.path().join("big.csv");
        write_csv(&awkward(), &path).unwrap();
        let len = std::fs::metadata(&path).unwrap().len();
        let at = CsvOptions { max_input_bytes: len, ..CsvOptions::default() };
        assert_eq!(read_csv(&path, &at).unwrap(), awkward());
        let under = CsvOptions { max_input_bytes: len - 1, ..CsvOptions::default() };
        let err = read_csv(&path, &under).unwrap_err();
        assert_eq!(err.path.as_deref(), Some(path.as_path()));
        assert!(err.message.contains("raise it with --max-input-mib"), "{err}");
        if Path::new("/dev/zero").exists() {
            let small = CsvOptions { max_input_bytes: 1 << 20, ..CsvOptions::default() };
            let err = read_csv(Path::new("/dev/zero"), &small).unwrap_err().to_string();
            assert!(err.starts_with("/dev/zero: the input goes on past the limit of 1 MiB"), "{err}");
        }
        assert_eq!(file_stem(Path::new("-")), "stdin");
        assert_eq!(file_stem(Path::new("d/x.csv")), "x");
    }

    fn awkward() -> Dataset {
        Dataset {
            name: "odd, name".into(),
            step: Step::frames(29.97),
            feature_names: vec!["gaze_x".into(), "#hash".into(), " pad".into()],
            label_names: vec!["a,b".into(), "unused".into(), "q\"uote".into(), "7".into()],
            sequences: vec![
                Sequence {
                    id: "s 1".into(),
                    group: Some("g,1".into()),
                    features: vec![0.1, -0.0, f32::MIN_POSITIVE, 1e-45, f32::MAX, -3.4028235e38],
                    labels: vec![0, 3],
                    observed: None,
                },
                Sequence {
                    id: "#2".into(),
                    group: None,
                    features: vec![1.0 / 3.0, 2.5e-7, 123456.79],
                    labels: vec![2],
                    observed: None,
                },
            ],
        }
    }

    #[test]
    fn write_then_read_is_bit_identical() {
        let dir = TempDir::new("csv");
        let path = dir.path().join("round.csv");
        let ds = awkward();
        write_csv(&ds, &path).unwrap();
        let back = read_csv(&path, &CsvOptions::default()).unwrap();
        assert_eq!(back, ds);
        let bits =
            |d: &Dataset| d.sequences.iter().flat_map(|s| s.features.iter().map(|v| v.to_bits())).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&ds));
        assert_eq!(fsutil::sorted_entries(dir.path()).unwrap(), vec![path]);
    }

    #[test]
    fn written_text_is_exact() {
        let ds = Dataset {
            name: "tiny".into(),
            step: Step::frames(5.0),
            feature_names: vec!["f0".into(), "f1".into()],
            label_names: vec!["reaching".into(), "moving".into()],
            sequences: vec![Sequence {
                id: "v".into(),
                group: None,
                features: vec![0.1, 2.0, -1.5, 1e-7],
                labels: vec![1, 0],
                observed: None,
            }],
        };
        assert_eq!(
            format_csv(&ds).unwrap(),
            "# name: tiny\n# rate_hz: 5\n# labels: reaching,moving\nsequence,frame,label,f0,f1\nv,0,moving,0.1,2\nv,1,reaching,-1.5,0.0000001\n"
        );
    }

    #[test]
    fn unwritable_data_sets_are_rejected_before_writing() {
        let dir = TempDir::new("csv");
        let path = dir.path().join("bad.csv");
        let mut ds = awkward();
        ds.sequences[0].id = "two\nlines".into();
        assert!(write_csv(&ds, &path).unwrap_err().message.contains("line break"));
        let mut ds = awkward();
        ds.sequences[1].group = Some(String::new());
        assert_eq!(write_csv(&ds, &path).unwrap_err().field.as_deref(), Some("group"));
        let mut ds = awkward();
        ds.sequences[1].labels.push(0);
        assert!(write_csv(&ds, &path).is_err());
        assert!(!path.exists());
    }
}
