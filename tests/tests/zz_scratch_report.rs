use host_trainer::data::{self, CsvOptions};
#[test]
fn print_report() {
    let root = consistency_tests::shared_root().join("data/cad120-real");
    let ann = data::cad120::read_cad120_annotations(&root.join("annotations"), data::DEFAULT_MAX_INPUT_BYTES).unwrap();
    let ds = data::read_csv(&root.join("segments.csv"), &CsvOptions::default()).unwrap();
    let check = data::cad120::cross_check_segments(&ds, &ann);
    eprint!("{ann}{check}");
    let fixtures = consistency_tests::repo_root().join("host-trainer/tests/fixtures/cad120/segments");
    let found = data::cad120::find_activity_labels(&fixtures);
    let opts = data::Cad120SegmentOptions {
        features: data::SegmentFeatures::SkeletonAndObjects,
        activity_labels: found,
        ..Default::default()
    };
    let ds = data::load_cad120_segments(&fixtures, &opts).unwrap();
    eprintln!("{:?} {}", ds.groups(), ds.num_features());
}
