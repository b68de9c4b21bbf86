//! Host-side checks of firmware-sim: the suite format, the frames files, the trace comparison and the deadline check.
//! No emulator needed (the cross-target comparison is in `tests/tests/cross_target.rs`).

use firmware_sim::deadline;
use firmware_sim::run_host;
use firmware_sim::stream::{LoopSettings, Stream, encode_suite, frames_to_text, parse_frames_text};
use firmware_sim::synth::{self, random_stream};
use firmware_sim::trace::{self, ScenarioCost, TickCost};
use fw_common::input::Suite;

#[test]
fn suite_round_trips_through_the_firmware_parser() {
    let streams: Vec<Stream> = (0..4).map(random_stream).collect();
    let bytes = encode_suite(&streams).unwrap();
    let suite = Suite::parse(&bytes).unwrap();
    assert_eq!(usize::from(suite.count), streams.len());
    let max = streams.iter().map(|s| s.dims().unwrap().param_count()).max().unwrap();
    assert_eq!(suite.max_params as usize, max);
    for (s, parsed) in streams.iter().zip(suite.scenarios()) {
        let p = parsed.unwrap();
        assert_eq!(p.blob, &s.blob[..]);
        assert_eq!(p.frames as usize, s.frames.len());
        assert_eq!(
            (p.tick_hz, p.predict_every, p.width, p.horizon),
            (s.settings.tick_hz, s.settings.predict_every, s.settings.width, s.settings.horizon)
        );
        assert_eq!(p.last_action, s.settings.last_action);
        let mut buf = [0.0f32; fw_common::FRAME_CAP];
        for (i, f) in s.frames.iter().enumerate() {
            let got = p.frame(i, &mut buf).unwrap();
            assert_eq!(
                got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                f.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
        assert!(p.frame(s.frames.len(), &mut buf).is_none());
    }
}

#[test]
fn truncated_suite_is_an_input_error_not_a_panic() {
    let bytes = encode_suite(&[random_stream(1)]).unwrap();
    for cut in [0, 3, 10, 20, bytes.len() / 2, bytes.len() - 1] {
        let (trace, status) = run_host(&bytes[..cut]);
        assert_eq!(status, fw_common::suite::STATUS_BAD_INPUT, "cut at {cut}");
        assert!(trace.lines().any(|l| l.starts_with("F ")), "cut at {cut}: {trace}");
    }
}

#[test]
fn frames_text_accepts_decimal_hex_bits_commas_and_comments() {
    let f = parse_frames_text("# header\n1.5, -2 0x00000001\n\n  3e-40 0x7f7fffff # max\n", "t").unwrap();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0], vec![1.5, -2.0, f32::from_bits(1)]);
    assert_eq!(f[1][1], f32::MAX);
    let frames = synth::random_frames(5, 3, &mut synth::SplitMix::new(9), 1e3);
    assert_eq!(parse_frames_text(&frames_to_text(&frames), "t").unwrap(), frames);
    assert!(parse_frames_text("1.0 x\n", "t").is_err());
}

#[test]
fn host_run_is_deterministic_and_records_every_output() {
    let s = vec![random_stream(0), synth::paper_intention_stream(1, 3)];
    let bytes = encode_suite(&s).unwrap();
    let (a, status) = run_host(&bytes);
    assert_eq!(status, 0);
    assert_eq!(a, run_host(&bytes).0);
    for tag in ["U ", "S ", "P ", "B ", "X ", "Y ", "I ", "Z ", "D 0"] {
        assert!(a.lines().any(|l| l.starts_with(tag)), "no {tag:?} line");
    }
}

#[test]
fn comparison_names_the_first_differing_value() {
    let bytes = encode_suite(&[random_stream(0)]).unwrap();
    let (host, _) = run_host(&bytes);
    assert_eq!(trace::compare(&host, &host).unwrap(), trace::compare(&host, &host).unwrap());
    // Flip the lowest bit of the first beam's log_prob.
    let mut lines: Vec<String> = host.lines().map(str::to_string).collect();
    let i = lines.iter().position(|l| l.starts_with("B ")).unwrap();
    let mut f: Vec<String> = lines[i].split(' ').map(str::to_string).collect();
    let bits = u32::from_str_radix(&f[4], 16).unwrap() ^ 1;
    f[4] = format!("{bits:08x}");
    lines[i] = f.join(" ");
    let target = lines.join("\n");
    let m = trace::compare(&host, &target).unwrap_err();
    assert_eq!(m.field, format!("beam[{}].log_prob", f[2]));
    assert_eq!(m.tick, Some(f[1].parse().unwrap()));
    assert_eq!(m.scenario, Some(0));
    assert!(m.target.starts_with(&format!("0x{bits:08x}")), "{m}");
    // Cost lines are not compared; a missing output line is.
    let costless: String = host.lines().filter(|l| !l.starts_with("K ")).collect::<Vec<_>>().join("\n");
    assert!(trace::compare(&host, &costless).is_ok());
    let shorter: String = host.lines().filter(|l| !l.starts_with("Z ")).collect::<Vec<_>>().join("\n");
    assert!(trace::compare(&host, &shorter).is_err());
}

#[test]
fn deadline_check_counts_ticks_over_budget() {
    let t = |tick, step, predict| TickCost { tick, step, predict, ..TickCost::default() };
    let sc = ScenarioCost { index: 0, load: 0, ticks: vec![t(0, 1000, 0), t(1, 1000, 1_500_000), t(2, 1000, 0)] };
    let d = deadline::check(&sc, 120, 168e6, 1.0);
    assert_eq!(d.budget_cycles, 1.4e6);
    assert_eq!(d.worst, Some((1, 1_501_000)));
    assert_eq!(d.misses, vec![1]);
    let d = deadline::check(&sc, 5, 168e6, 2.0);
    assert!(d.misses.is_empty());
    assert!((d.utilisation() - 2.0 * 1_501_000.0 / 33.6e6).abs() < 1e-12);
}

#[test]
fn presets_and_capacities() {
    assert_eq!(LoopSettings::preset("cad120").unwrap().tick_hz, 5);
    assert_eq!(LoopSettings::preset("acticipate").unwrap().tick_hz, 120);
    assert!(LoopSettings::preset("other").is_none());
    for seed in 0..50 {
        let s = random_stream(seed);
        let d = s.dims().unwrap();
        assert!(
            usize::from(s.settings.width) <= fw_common::BEAMS_CAP
                && usize::from(s.settings.horizon) <= fw_common::HORIZON_CAP
        );
        assert!(usize::from(d.features) <= fw_common::FRAME_CAP);
        s.check().unwrap();
    }
}
