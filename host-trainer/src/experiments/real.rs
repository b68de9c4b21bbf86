//! The real CAD-120 data under the settings docs/results-cad120.md reports: each setting cross-validated by subject
//! over several training seeds, under the strict metric and the paper's protocol, beside the paper's Table I.

use super::{Cell, Experiment, Setup, Table, describe, mean_std, param};
use crate::crossval::{CvConfig, CvReport, cross_validate};
use crate::data::{Dataset, FeatureSet};
use crate::error::AppError;
use crate::eval::Calibration;
use crate::plot::{Chart, Series};
use crate::recognize::ObservedLabels;
use crate::train::TrainConfig;
use predictor_core::DecoderStart;

/// The paper's Table I: greedy F1 at steps 1 to 6 of its best model on CAD-120 (the README in
/// `../shared/data/cad120-real/` gives its protocol).
pub const PAPER_TABLE_I: [f64; 6] = [0.745, 0.634, 0.542, 0.474, 0.364, 0.186];

/// One setting of the real-data experiment: the inputs and how the model is trained.
#[derive(Clone, Debug)]
pub struct RealSetting {
    /// Its name in the tables.
    pub name: &'static str,
    /// The feature set (`paper`, `skeleton+objects`, `skeleton`).
    pub feature_set: &'static str,
    /// Whether the observed labels' one-hot is an input.
    pub label_onehot: bool,
    /// The labels the test windows observe.
    pub observed: ObservedLabels,
    /// The training configuration from the experiment's base.
    pub config: fn(&TrainConfig) -> TrainConfig,
}

/// The settings docs/results-cad120.md reports: the paper preset with the true and with the recognized observed
/// labels, `skeleton+objects` with the labels, and the skeleton alone without them (the PyTorch reference's inputs).
pub fn real_settings() -> Vec<RealSetting> {
    vec![
        RealSetting {
            name: "preset paper",
            feature_set: "paper",
            label_onehot: true,
            observed: ObservedLabels::Truth,
            config: |b| b.clone().paper_preset(),
        },
        RealSetting {
            name: "preset paper, recognized labels",
            feature_set: "paper",
            label_onehot: true,
            observed: ObservedLabels::Recognized,
            config: |b| b.clone().paper_preset(),
        },
        RealSetting {
            name: "skeleton+objects with labels",
            feature_set: "skeleton+objects",
            label_onehot: true,
            observed: ObservedLabels::Truth,
            config: |b| TrainConfig { decoder_start: DecoderStart::LastObserved, lr: 0.003, ..b.clone() },
        },
        RealSetting {
            name: "skeleton only",
            feature_set: "skeleton",
            label_onehot: false,
            observed: ObservedLabels::Truth,
            config: TrainConfig::clone,
        },
    ]
}

/// Parameters of [`real_cad120`].
#[derive(Clone, Debug)]
pub struct RealCad120Params {
    /// Training seeds (0 to 9); each gives one whole cross-validation.
    pub seeds: Vec<u64>,
    /// Beam width K (11).
    pub beams: usize,
    /// The settings ([`real_settings`]).
    pub settings: Vec<RealSetting>,
}

impl Default for RealCad120Params {
    fn default() -> Self {
        RealCad120Params { seeds: (0..10).collect(), beams: 11, settings: real_settings() }
    }
}

/// One setting's inputs and training configuration, built from the data.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The setting.
    pub setting: RealSetting,
    /// The data as the setting's model reads it (the feature set applied, the label one-hot appended).
    pub data: Dataset,
    /// The setting's training configuration (the seed is replaced by each of the experiment's).
    pub config: TrainConfig,
}

/// Builds every setting's inputs from `ds` (every block as `segments.csv` holds them), so that data without a
/// block is refused, naming `source` (the data's file) and the setting, before any training.
pub fn prepare(
    ds: &Dataset,
    source: &str,
    setup: &Setup,
    params: &RealCad120Params,
) -> Result<Vec<Prepared>, AppError> {
    if params.seeds.is_empty() {
        return Err(AppError::Usage("--seeds: give at least one training seed".into()));
    }
    ds.validate()?;
    params
        .settings
        .iter()
        .map(|setting| {
            let set = FeatureSet::parse(setting.feature_set).map_err(AppError::Internal)?;
            let pooled = set
                .apply(ds)
                .map_err(|e| AppError::Input(format!("{source}: the `{}` setting's feature set: {e}", setting.name)))?;
            let data = if setting.label_onehot { pooled.with_label_onehot() } else { pooled };
            Ok(Prepared { setting: setting.clone(), data, config: (setting.config)(&setup.train) })
        })
        .collect()
}

/// Mean and sample std of one number per seed.
fn over_seeds(reports: &[CvReport], f: &dyn Fn(&CvReport) -> f64) -> (f64, f64) {
    mean_std(&reports.iter().map(f).collect::<Vec<_>>())
}

/// The real CAD-120 segment data (`ds`, every block as `segments.csv` holds them) cross-validated by subject under
/// each setting for every seed: per step the paper's protocol and the strict metric, greedy and most probable beam,
/// oracle@K, the beams' mass, per-action F1, the recognizer's accuracy and the time taken, as mean ± std over seeds.
///
/// `prepared` is [`prepare`]'s output for `ds` (the caller checks it against the trainings in between).
pub fn real_cad120(
    ds: &Dataset,
    prepared: &[Prepared],
    setup: &Setup,
    params: &RealCad120Params,
) -> Result<Experiment, AppError> {
    let mut steps = Table::new(
        "f1-by-step",
        "Per-step F1 over the training seeds (mean and std of each seed's cross-validation)",
        &[
            "setting",
            "step",
            "paper Table I",
            "paper protocol greedy",
            "std",
            "paper protocol beam",
            "std",
            "strict greedy",
            "std",
            "strict beam",
            "std",
            "oracle",
            "std",
        ],
    );
    let mut summary = Table::new(
        "settings",
        "Each setting: inputs, beam mass, calibration errors of the next step and the beams (15 bins, pooled over \
         each seed's test folds), and recognition (mean and std over the training seeds)",
        &[
            "setting",
            "columns",
            "H",
            "E",
            "beam mass",
            "std",
            "next-step ECE",
            "std",
            "beam ECE",
            "std",
            "recognition accuracy",
            "std",
        ],
    );
    let mut classes = Table::new(
        "per-action-f1",
        "Per-action greedy F1, pooled over each seed's test folds and steps (mean and std over seeds)",
        &["setting", "action", "support", "greedy F1", "std"],
    );
    let mut findings = Vec::new();
    // Per setting, the calibration pooled over every seed's test folds (the reliability diagrams).
    let mut calibrations: Vec<(&str, Calibration, Calibration)> = Vec::new();
    let mut series = vec![Series::new(
        "paper (Table I)",
        PAPER_TABLE_I.iter().enumerate().map(|(i, &f)| ((i + 1) as f64, f)).collect(),
    )];
    for Prepared { setting, data, config: base } in prepared {
        let mut reports = Vec::with_capacity(params.seeds.len());
        for &seed in &params.seeds {
            let cv = CvConfig {
                folds: setup.folds,
                beams: params.beams,
                train: TrainConfig { seed, ..base.clone() },
                threads: setup.threads,
                fixed: Vec::new(),
                observed: setting.observed,
                temperature: crate::calibrate::TemperatureMode::None,
            };
            let name = format!("{} seed {seed}", setting.name);
            reports.push(cross_validate(data, &cv, &|f, s| setup.epoch(&format!("{name} fold {f}"), &cv.train, s))?);
        }
        let horizon = base.horizon;
        for i in 0..horizon {
            let (pg, pgs) = over_seeds(&reports, &|r| r.paper.greedy[i]);
            let (pb, pbs) = over_seeds(&reports, &|r| r.paper.beam[i]);
            let (sg, sgs) = over_seeds(&reports, &|r| r.steps[i].greedy.mean);
            let (sb, sbs) = over_seeds(&reports, &|r| r.steps[i].beam.mean);
            let (o, os) = over_seeds(&reports, &|r| r.steps[i].oracle.mean);
            steps.push(vec![
                Cell::from(setting.name),
                Cell::from(i + 1),
                PAPER_TABLE_I.get(i).map_or(Cell::Empty, |&p| Cell::from(p)),
                Cell::from(pg),
                Cell::from(pgs),
                Cell::from(pb),
                Cell::from(pbs),
                Cell::from(sg),
                Cell::from(sgs),
                Cell::from(sb),
                Cell::from(sbs),
                Cell::from(o),
                Cell::from(os),
            ]);
        }
        let paper_greedy: Vec<f64> = (0..horizon).map(|i| over_seeds(&reports, &|r| r.paper.greedy[i]).0).collect();
        series.push(Series::new(
            format!("{} (paper protocol, greedy)", setting.name),
            paper_greedy.iter().enumerate().map(|(i, &f)| ((i + 1) as f64, f)).collect(),
        ));
        let reached: Vec<String> = PAPER_TABLE_I
            .iter()
            .zip(&paper_greedy)
            .enumerate()
            .filter(|(_, (p, o))| o >= p)
            .map(|(i, _)| (i + 1).to_string())
            .collect();
        findings.push(format!(
            "{}: paper-protocol greedy F1 {} at steps 1-{}; at or above Table I at steps {}",
            setting.name,
            paper_greedy.iter().take(PAPER_TABLE_I.len()).map(|f| format!("{f:.3}")).collect::<Vec<_>>().join(" "),
            PAPER_TABLE_I.len().min(horizon),
            if reached.is_empty() { "none".to_string() } else { reached.join(", ") }
        ));
        calibrations.push((
            setting.name,
            Calibration::pooled(reports.iter().map(|r| &r.next_step_calibration)),
            Calibration::pooled(reports.iter().map(|r| &r.beam_calibration)),
        ));
        let (mass, mass_std) = over_seeds(&reports, &|r| r.beam_mass.mean);
        let (ece, ece_std) = over_seeds(&reports, &|r| r.next_step_ece);
        let (beam_ece, beam_ece_std) = over_seeds(&reports, &|r| r.beam_ece);
        let recognition = |r: &CvReport| {
            let accs: Vec<f64> = r.per_fold.iter().filter_map(|f| f.recognition.as_ref().map(|x| x.accuracy)).collect();
            if accs.is_empty() { f64::NAN } else { mean_std(&accs).0 }
        };
        let (rec, rec_std) = over_seeds(&reports, &recognition);
        // Time is reported as progress, not in the tables, which the same seeds reproduce byte for byte.
        if let Some(p) = &setup.progress {
            let (secs, _) = over_seeds(&reports, &|r| r.seconds);
            p.stage(format!("{}: {secs:.1} s per cross-validation", setting.name));
        }
        summary.push(vec![
            Cell::from(setting.name),
            Cell::from(data.num_features()),
            Cell::from(base.hidden),
            Cell::from(base.embed),
            Cell::from(mass),
            Cell::from(mass_std),
            Cell::from(ece),
            Cell::from(ece_std),
            Cell::from(beam_ece),
            Cell::from(beam_ece_std),
            Cell::from(rec),
            Cell::from(rec_std),
        ]);
        if let Some(first) = reports.first().and_then(|r| r.classes.as_ref()) {
            for (a, row) in first.greedy.iter().enumerate() {
                let (f1, f1_std) = over_seeds(&reports, &|r| {
                    r.classes.as_ref().and_then(|c| c.greedy.get(a)).map_or(f64::NAN, |c| c.f1)
                });
                classes.push(vec![
                    Cell::from(setting.name),
                    Cell::from(row.label.as_str()),
                    Cell::from(row.support as f64),
                    Cell::from(f1),
                    Cell::from(f1_std),
                ]);
            }
        }
    }
    let chart = Chart::line(
        "paper-protocol",
        "Greedy F1 under the paper's protocol against the paper's Table I",
        "prediction step (segments ahead)",
        "F1 (paper protocol)",
        series,
    )
    .with_y_range(0.0, 1.02);
    let next: Vec<(&str, &Calibration)> = calibrations.iter().map(|(n, c, _)| (*n, c)).collect();
    let beams: Vec<(&str, &Calibration)> = calibrations.iter().map(|(n, _, b)| (*n, b)).collect();
    let reliability = [
        Calibration::chart(
            "reliability-next-step",
            "Next-step calibration, pooled over the seeds' test folds",
            "top next action",
            &next,
        ),
        Calibration::chart(
            "reliability-beams",
            "Beam calibration, pooled over the seeds' test folds",
            "beams (whole futures)",
            &beams,
        ),
    ];
    let mut parameters = setup.params();
    parameters.retain(|p| p.name != "training seed");
    parameters.push(param("training seeds", format!("{:?}", params.seeds)));
    parameters.push(param("beams K", params.beams));
    Ok(Experiment {
        id: "real-cad120".into(),
        title: "The real CAD-120 data beside the paper's Table I".into(),
        paper: "Table I (anticipation F1 on CAD-120 against the number of steps ahead)".into(),
        method: format!(
            "Each setting is cross-validated by subject ({} folds) once per training seed, and each figure is the mean \
             and std over the seeds. The paper's protocol keeps the windows with two real segments ahead, scores END \
             as a class and pools the windows over the test folds; the strict metric scores the steps whose true \
             action is real and averages the folds. The preset's training settings came from a tune over all \
             subjects, so its figures are optimistic (`tune --preset paper` gives the nested ones), and it feeds \
             the ground-truth segmentation; the recognized variant feeds the labels the intention model, trained \
             on each fold's training subjects, recognizes.",
            setup.folds
        ),
        data: describe(ds),
        parameters,
        findings,
        tables: vec![steps, summary, classes],
        charts: [vec![chart], reliability.into()].concat(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Sequence, Step};

    /// Data in the released segment layout, a few columns per block: skeleton, 2 object slots, their relations.
    /// Each label is marked in one skeleton column, so the future is learnable.
    fn segments() -> Dataset {
        let mut names: Vec<String> = (0..4).map(|i| format!("skel_{i}")).collect();
        for slot in 0..2 {
            names.extend((0..2).map(|i| format!("obj{slot}_{i}")));
            names.extend((0..2).map(|i| format!("skelobj{slot}_{i}")));
            names.extend((0..2).map(|i| format!("objobj{slot}_{i}")));
        }
        let f = names.len();
        let seq = |i: usize| {
            let labels: Vec<u16> = (0..7).map(|t| ((t + i) % 3) as u16).collect();
            let features =
                labels.iter().flat_map(|&l| (0..f).map(move |c| if c == usize::from(l) { 1.0 } else { 0.0 })).collect();
            Sequence { id: format!("v{i}"), group: Some(format!("subject{}", i % 2)), features, labels, observed: None }
        };
        Dataset {
            name: "segments".into(),
            step: Step::Segment,
            feature_names: names,
            label_names: vec!["reaching".into(), "moving".into(), "placing".into()],
            sequences: (0..8).map(seq).collect(),
        }
    }

    #[test]
    fn every_setting_gives_its_rows_over_the_seeds() {
        let setup = Setup {
            train: TrainConfig { max_epochs: 2, patience: 0, horizon: 3, ..TrainConfig::default() },
            folds: 2,
            ..Setup::default()
        };
        let params = RealCad120Params { seeds: vec![0, 1], beams: 3, ..RealCad120Params::default() };
        let ds = segments();
        let prepared = prepare(&ds, "segments.csv", &setup, &params).unwrap();
        let e = real_cad120(&ds, &prepared, &setup, &params).unwrap();
        let steps = e.table("f1-by-step").unwrap();
        assert_eq!(steps.rows.len(), 4 * 3);
        // Table I beside the first six steps, empty past them (none here: N = 3).
        assert_eq!(steps.rows[0][2].num(), Some(0.745));
        let summary = e.table("settings").unwrap();
        let column = |r: usize, c: usize| summary.rows[r][c].num();
        // The paper set pools the 2 slots: 4 + 2 + 2 + 2 columns and 3 labels; the preset's H = 10, E = 20.
        assert_eq!((column(0, 1), column(0, 2), column(0, 3)), (Some(13.0), Some(10.0), Some(20.0)));
        assert_eq!(column(2, 1), Some(4.0 + 2.0 + 3.0));
        assert_eq!((column(3, 1), column(3, 2)), (Some(4.0), Some(20.0)));
        // Only the recognized setting has a recognition accuracy; every setting has its calibration errors.
        assert!(column(1, 10).is_some_and(|a| (0.0..=1.0).contains(&a)));
        assert!([0, 2, 3].iter().all(|&r| column(r, 10).is_none()));
        assert!((0..4).all(|r| [6, 8].iter().all(|&c| column(r, c).is_some_and(|e| (0.0..=1.0).contains(&e)))));
        // The reliability diagrams: the diagonal and one curve per setting.
        let names: Vec<&str> = e.charts.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["paper-protocol", "reliability-next-step", "reliability-beams"]);
        assert!(e.charts[1..].iter().all(|c| c.series.len() == 1 + 4));
        // Per action: every real action (END is not scored by the strict metric), for each setting.
        assert_eq!(e.table("per-action-f1").unwrap().rows.len(), 4 * 3);
        assert_eq!(e.findings.len(), 4);
        // The same seeds give the same figures.
        let again = real_cad120(&ds, &prepared, &setup, &params).unwrap();
        assert_eq!(again.table("f1-by-step").unwrap().rows, steps.rows);
    }

    #[test]
    fn no_seed_is_refused() {
        let params = RealCad120Params { seeds: Vec::new(), ..RealCad120Params::default() };
        assert!(matches!(prepare(&segments(), "s.csv", &Setup::default(), &params), Err(AppError::Usage(_))));
    }

    #[test]
    fn data_without_a_block_is_refused_naming_the_setting() {
        let mut ds = segments();
        let keep: Vec<usize> =
            (0..ds.feature_names.len()).filter(|&c| !ds.feature_names[c].starts_with("objobj")).collect();
        let f = ds.feature_names.len();
        ds.feature_names = keep.iter().map(|&c| ds.feature_names[c].clone()).collect();
        for s in &mut ds.sequences {
            s.features = (0..s.len())
                .flat_map(|t| keep.iter().map(move |&c| (t, c)))
                .map(|(t, c)| s.features[t * f + c])
                .collect();
        }
        let err = prepare(&ds, "s.csv", &Setup::default(), &RealCad120Params::default()).unwrap_err();
        assert!(err.to_string().contains("s.csv: the `preset paper` setting"), "{err}");
    }
}
