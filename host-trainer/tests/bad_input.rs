//! The classes of bad input, table-driven, through the real binary: for each, the exit status (2 for the command
//! line, 1 for an input file), one line on standard error naming the flag, file or line, no panic, no output file and
//! an old output left as it was. Every case runs verbose, so a command that trained even one epoch, or printed any
//! progress, before refusing would show a second line.

use std::path::Path;

mod common;
use common::{bin, p, scratch, stderr};

/// This suite's part of the scratch folders' names.
const SUITE: &str = "bad-input";

/// One bad request: its arguments (with the placeholders below), the exit status, and what its one line must say.
struct Case {
    args: &'static str,
    status: i32,
    says: &'static [&'static str],
}

const fn case(args: &'static str, status: i32, says: &'static [&'static str]) -> Case {
    Case { args, status, says }
}

/// Placeholders: `{out}` an existing output file holding `OLD`, `{new}` an output path that does not exist, `{dir}`
/// the scratch folder, `{csv}` a valid data file, `{model}` a trained model, `{end}` data with a label named END,
/// `{corrupt}` a model with one flipped weight byte, `{missing}` a path that does not exist.
const CASES: &[Case] = &[
    // Options out of range, named with their range, before any data is read or any epoch trained.
    case("cross-validate --horizon 17", 2, &["--horizon 17", "1..=16"]),
    case("cross-validate --beams 0", 2, &["--beams 0", "1..=32"]),
    case("cross-validate --hidden 64", 2, &["--hidden 64", "1..=32", "MAX_HIDDEN"]),
    case("cross-validate --embed 65", 2, &["--embed 65", "MAX_EMBED"]),
    case("cross-validate --window 65", 2, &["--window 65", "MAX_WINDOW"]),
    case("cross-validate --folds 1", 2, &["--folds 1", "at least 2"]),
    case("cross-validate --folds 5", 2, &["--folds 5", "only 4 groups"]),
    case("cross-validate --window 40", 2, &["--window 40", "no training window"]),
    case("cross-validate --features nosuch", 2, &["--features nosuch", "`nosuch`", "groups"]),
    case("cross-validate --features f1,nosuch", 2, &["--features f1,nosuch", "`nosuch`"]),
    case("cross-validate --data {csv} --rate-hz -1", 2, &["--rate-hz -1"]),
    case("cross-validate --data {csv} --labels a,b", 1, &["data.csv:5", "unknown label"]),
    case("train --clip -1 --out {out}", 2, &["--clip -1", "at least 0"]),
    case("train --clip nan --out {out}", 2, &["--clip NaN"]),
    case("train --epochs 0 --out {out}", 2, &["--epochs 0", "at least 1"]),
    case("train --horizon 1000 --out {out}", 2, &["--horizon 1000", "1..=16"]),
    case("train --dropout 1 --out {out}", 2, &["--dropout 1", "[0, 1)"]),
    case("train --lr 0 --out {out}", 2, &["--lr 0", "above 0"]),
    case("train --l2 -0.5 --out {out}", 2, &["--l2 -0.5"]),
    case("train --val-fraction 1 --out {out}", 2, &["--val-fraction 1", "[0, 1)"]),
    case("train --batch 0 --out {out}", 2, &["--batch 0"]),
    case("train --decoder-input scheduled --sampling-rate -1 --out {out}", 2, &["--sampling-rate -1"]),
    case("bench --epochs 0", 2, &["--epochs 0"]),
    case("--progress-every 0 cross-validate", 2, &["--progress-every 0"]),
    case("quantize --model {model} --weights int4 --out {out}", 2, &["--weights", "int4"]),
    // An option is checked before its data is read: with a missing data file the flag is still what is named.
    case("cross-validate --data {missing}/d.csv --horizon 17", 2, &["--horizon 17"]),
    case("train --data {missing}/d.csv --epochs 0 --out {out}", 2, &["--epochs 0"]),
    case("evaluate --model {missing}/m.model --beams 0", 2, &["--beams 0"]),
    case("predict --model {model} --beams 0", 2, &["--beams 0"]),
    case("experiment feature-importance --folds 9 --out {dir}", 2, &["--folds 9", "groups"]),
    case("experiment feature-importance --rate-hz -1 --out {dir}", 2, &["--rate-hz -1"]),
    case("plan --model {model} --coop {missing}/c.json --beams 40", 2, &["--beams 40"]),
    case("plan-beams --model {model} --coop {missing}/c.json --csv - --json", 2, &["standard output"]),
    case("--progress-every 0.001 cross-validate", 2, &["--progress-every 0.001"]),
    // Outputs checked before the work: a folder, a missing folder, an input.
    case("train --checkpoint - --out {out}", 2, &["--checkpoint -"]),
    case("evaluate --model {model} --plot {out}", 2, &["--plot", "is a file"]),
    case("coop --coop {missing}/c.json --out {dir}", 2, &["--out", "is a folder"]),
    case("upgrade {model} {missing}/n.model", 2, &["NEW", "does not exist"]),
    case("import --safetensors {missing}/m.safetensors --out {dir}", 2, &["--out", "is a folder"]),
    case("train --out {dir}", 2, &["--out", "is a folder"]),
    case("train --out {missing}/x.model", 2, &["--out", "does not exist"]),
    case("train --data {csv} --out {csv}", 2, &["--out", "is the --data file itself"]),
    case("train --out {out} --checkpoint {out}", 2, &["--checkpoint", "is the --out file itself"]),
    case("quantize --model {model} --out {model}", 2, &["--out", "is the --model file itself"]),
    case("generate --out {missing}/x.csv", 2, &["--out", "does not exist"]),
    case("export --model {model} --safetensors {model}", 2, &["--safetensors", "--model file itself"]),
    case("report --out {out} --epochs 1", 2, &["--out", "is a file, not a folder"]),
    case("report --folds 1 --out {dir}", 2, &["--folds 1"]),
    // The experiments check their own options and the data before the first training.
    case("experiment intention-over-time --trial nosuch --out {dir}", 2, &["--trial nosuch", "trial000"]),
    case("experiment decoding --decode-horizon 5 --out {dir}", 2, &["--decode-horizon 5", "1..=4"]),
    case("experiment beam-mass --beam-widths 1,0 --out {dir}", 2, &["--beam-widths 0"]),
    case("experiment prediction-length --horizons 2,17 --out {dir}", 2, &["--horizons 17"]),
    case("experiment context-size --curve-epochs 0 --out {dir}", 2, &["--curve-epochs 0"]),
    case("experiment feature-importance --intention-lr 0 --out {dir}", 2, &["--intention-lr 0"]),
    case("experiment beam-mass --threads 0 --out {dir}", 2, &["--threads 0"]),
    // Commands on a saved model.
    case("evaluate --model {model} --beams 33", 2, &["--beams 33"]),
    case("evaluate --model {model} --horizon 0", 2, &["--horizon 0"]),
    case("predict --model {model} --frame 100000", 2, &["--frame 100000", "frames"]),
    case("predict --model {model} --sequence nosuch", 2, &["--sequence nosuch"]),
    case("tune --outer 1", 2, &["--outer 1"]),
    case("experiment beam-mass --preset paper --out {dir}", 2, &["--preset applies to"]),
    case("check-data --cad120-annotations {dir}", 2, &["check-data: name the segment data"]),
    case("train --preset paper --features f1 --out {out}", 2, &["--preset paper", "--features"]),
    case("cross-validate --preset paper", 2, &["--feature-set", "no column of family `skel`"]),
    case("tune --grid {missing}/g.json", 1, &["g.json"]),
    case("tune --grid {model}", 1, &["m.model", "not a grid"]),
    case("train --config {csv} --out {out}", 1, &["data.csv", "not a configuration"]),
    // Input files: exit status 1, the file named.
    case("cross-validate --data {missing}/d.csv", 1, &["d.csv"]),
    case("train --data {end} --out {out}", 1, &["end.csv", "`END`"]),
    case("evaluate --model {corrupt}", 1, &["corrupt.model"]),
    case("evaluate --model {missing}/m.model", 1, &["m.model"]),
    // Reads are bounded: a device that never ends is refused at the limit, never read into all memory.
    case("inspect --model /dev/zero", 1, &["/dev/zero", "limit"]),
    case("evaluate --model {model} --data /dev/zero", 1, &["/dev/zero", "--max-input-mib"]),
    case("cross-validate --data /dev/zero --max-input-mib 1", 1, &["/dev/zero", "1 MiB"]),
    case("cross-validate --data {csv} --max-input-mib 0", 2, &["--max-input-mib 0"]),
    case("cross-validate --observed-labels recognized", 2, &["--observed-labels recognized", "--label-onehot"]),
    // The real CAD-120 experiment needs the segment data with every block, checked before any experiment runs.
    case("experiment real-cad120 --out {dir}", 2, &["--data segments.csv"]),
    case("experiment real-cad120 --data {csv} --feature-set skeleton --out {dir}", 2, &["leave out --features"]),
    case("experiment real-cad120 --data {csv} --real-beams 40 --out {dir}", 2, &["--real-beams 40"]),
    case("experiment real-cad120 --data {csv} --out {dir}", 1, &["data.csv", "`preset paper` setting"]),
    case("report --real-cad120 {csv} --out {dir}", 1, &["data.csv", "`preset paper` setting"]),
    case("cross-validate --cad120-segments {dir} --rate-hz 5", 2, &["--rate-hz applies to"]),
    case("report --real-beams 40 --out {dir}", 2, &["--real-cad120 FILE"]),
    // Segment data (index column `segment`) has no rate, and the intention experiments need one.
    case("cross-validate --data {seg} --rate-hz 5", 1, &["seg.csv", "--rate-hz given for segment data"]),
    case("experiment feature-importance --data {seg} --out {dir}", 1, &["seg", "need frame data"]),
    // A temperature: within the core's range, fitted only where there is something to fit it on.
    case("cross-validate --temperature 0", 2, &["--temperature", "`0`", "0.015625..=64"]),
    case("train --temperature hot --out {out}", 2, &["--temperature", "`hot`"]),
    case("cross-validate --temperature fit --val-fraction 0", 2, &["--temperature fit", "--val-fraction 0"]),
    case("train --kind intention --temperature fit --out {out}", 2, &["--temperature fit", "anticipation"]),
    case("run --temperature fit --val-fraction 0 --out {dir}", 2, &["--temperature fit", "--val-fraction 0"]),
];

fn expand(args: &str, d: &Path) -> Vec<String> {
    let sub = |s: &str| {
        s.replace("{out}", p(&d.join("out.model")))
            .replace("{dir}", p(d))
            .replace("{csv}", p(&d.join("data.csv")))
            .replace("{model}", p(&d.join("m.model")))
            .replace("{end}", p(&d.join("end.csv")))
            .replace("{seg}", p(&d.join("seg.csv")))
            .replace("{corrupt}", p(&d.join("corrupt.model")))
            .replace("{missing}", p(&d.join("missing")))
    };
    args.split(' ').map(sub).collect()
}

/// Every file in `d` with its bytes.
fn files(d: &Path) -> Vec<(String, Vec<u8>)> {
    let mut all: Vec<(String, Vec<u8>)> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    all.sort();
    all
}

#[test]
fn every_bad_request_is_refused_in_one_line_before_any_work() {
    let d = scratch(SUITE, "table");
    let ok = |args: &[&str]| {
        let o = bin().arg("--quiet").args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    };
    let csv = d.join("data.csv");
    ok(&["generate", "--out", p(&csv)]);
    ok(&["train", "--epochs", "1", "--out", p(&d.join("m.model"))]);
    let mut blob = std::fs::read(d.join("m.model")).unwrap();
    blob[40] ^= 0x10;
    std::fs::write(d.join("corrupt.model"), &blob).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(d.join("end.csv"), text.replacen(",0,", ",END,", 1).replace("# labels: ", "# labels: END,"))
        .unwrap();
    let segments: String = text
        .lines()
        .filter(|l| !l.starts_with("# rate_hz"))
        .map(|l| if l.starts_with("sequence,frame,") { l.replacen(",frame,", ",segment,", 1) } else { l.to_string() })
        .map(|l| l + "\n")
        .collect();
    std::fs::write(d.join("seg.csv"), segments).unwrap();
    ok(&["cross-validate", "--data", p(&d.join("seg.csv")), "--epochs", "1", "--folds", "2"]);
    std::fs::write(d.join("out.model"), b"OLD").unwrap();
    let before = files(&d);
    let mut failures = Vec::new();
    for c in CASES {
        let args = expand(c.args, &d);
        // Verbose: an epoch or a stage would print a line; the scratch folder is the working directory, so a
        // default output folder would land there too.
        let o = bin().arg("--verbose").args(&args).current_dir(&d).output().unwrap();
        let e = stderr(&o);
        let mut wrong = Vec::new();
        if o.status.code() != Some(c.status) {
            wrong.push(format!("exit {:?}, not {}", o.status.code(), c.status));
        }
        // The parser's own refusals (an unknown flag or value of a closed set) add the possible values or the usage
        // line and a pointer to --help after the error line, as every clap program does.
        let lines: Vec<&str> = e.trim_end().lines().collect();
        let parser = c.status == 2 && lines.last().is_some_and(|l| l.starts_with("For more information, try '--help'"));
        if e.contains("panicked") || !e.starts_with("error: ") || !(lines.len() == 1 || parser) {
            wrong.push("not one `error:` line".to_string());
        }
        wrong.extend(c.says.iter().filter(|s| !e.contains(**s)).map(|s| format!("`{s}` missing")));
        if !o.stdout.is_empty() {
            wrong.push(format!("stdout: {}", String::from_utf8_lossy(&o.stdout)));
        }
        if files(&d) != before || std::fs::read_dir(&d).unwrap().count() != before.len() {
            wrong.push("the scratch folder changed".to_string());
        }
        if !wrong.is_empty() {
            failures.push(format!("{}: {}\n    stderr: {e}", c.args, wrong.join("; ")));
        }
    }
    assert!(failures.is_empty(), "{} of {} cases:\n{}", failures.len(), CASES.len(), failures.join("\n"));
    std::fs::remove_dir_all(&d).unwrap();
}
