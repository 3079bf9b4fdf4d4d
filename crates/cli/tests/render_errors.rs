//! End-to-end tests of `brickcast render` with bad options, bad transfer-function files and outputs
//! that cannot be written: the error contract (one `brickcast: error:` line naming the file and the
//! problem, a non-zero exit, no panic, no output or hidden temporary file left behind).

mod common;

use common::*;

/// Transfer-function files that must be refused, and what the error must say.
fn bad_tf_files() -> Vec<(&'static str, &'static str, Vec<&'static str>)> {
    vec![
        ("opacity above 1", "0 0\n0.5 2\n", vec!["[0, 1]"]),
        ("negative position", "-0.5 0\n1 1\n", vec!["[0, 1]"]),
        ("unsorted", "0.5 0\n0.2 1\n", vec!["sorted"]),
        ("four numbers", "0 0 0 0\n", vec!["line 1", "4 numbers"]),
        ("six numbers", "0 0\n1 1 0.5 0.2 0.1 0.9\n", vec!["line 2"]),
        ("a word", "abc 1\n", vec!["line 1", "abc"]),
        (
            "range with one number",
            "range 5\n0 0\n1 1\n",
            vec!["range"],
        ),
        ("inverted range", "range 5 1\n0 0\n1 1\n", vec!["range"]),
        ("only a comment", "# nothing here\n", vec!["control point"]),
        ("empty", "", vec!["control point"]),
        ("colour above 1", "0 0 0 0 0\n1 1 1 2 1\n", vec!["[0, 1]"]),
    ]
}

#[test]
fn bad_render_options_fail_cleanly_and_write_nothing() {
    let setup = Case::new();
    let store = setup.input.join("s.bcs");
    generate(&store, [24, 20, 16], 8);
    let option_cases: Vec<(&str, Vec<&str>, Vec<&str>)> = vec![
        ("zero width", vec!["--size", "0x10"], vec!["--size", "0x10"]),
        ("zero height", vec!["--size", "10x0"], vec!["--size"]),
        (
            "size without x",
            vec!["--size", "10"],
            vec!["--size", "WxH"],
        ),
        (
            "size with a word",
            vec!["--size", "tenxten"],
            vec!["--size"],
        ),
        (
            "huge size",
            vec!["--size", "100000x100000"],
            vec!["image size"],
        ),
        ("zero view", vec!["--view", "0,0,0"], vec!["view"]),
        ("view of two numbers", vec!["--view", "1,0"], vec!["--view"]),
        ("NaN view", vec!["--view", "nan,0,1"], vec!["--view"]),
        ("zero up", vec!["--up", "0,0,0"], vec!["up"]),
        (
            "unknown map",
            vec!["--tf", "nosuchmap"],
            vec!["--tf", "nosuchmap"],
        ),
        (
            "inverted tf range",
            vec!["--tf-range", "5,1"],
            vec!["--tf-range", "5,1"],
        ),
        (
            "empty tf range",
            vec!["--tf-range", "3,3"],
            vec!["--tf-range"],
        ),
        (
            "tf range of one number",
            vec!["--tf-range", "3"],
            vec!["--tf-range"],
        ),
        (
            "wide perspective",
            vec!["--perspective", "200"],
            vec!["perspective", "200"],
        ),
        (
            "zero perspective",
            vec!["--perspective", "0"],
            vec!["perspective"],
        ),
        (
            "negative perspective (attached)",
            vec!["--perspective=-5"],
            vec!["perspective", "-5"],
        ),
        (
            "negative step (attached)",
            vec!["--step=-1"],
            vec!["step", "-1"],
        ),
        ("zero step", vec!["--step", "0"], vec!["step"]),
        ("NaN step", vec!["--step", "NaN"], vec!["step"]),
        (
            "unknown mode",
            vec!["--mode", "teleport"],
            vec!["--mode", "teleport"],
        ),
        (
            "unknown prefetch order",
            vec!["--prefetch", "sideways"],
            vec!["--prefetch", "sideways"],
        ),
        (
            "memory word",
            vec!["--memory", "lots"],
            vec!["--memory", "lots"],
        ),
        ("zero memory", vec!["--memory", "0"], vec!["--memory"]),
        ("zero groups", vec!["--group", "0"], vec!["--group"]),
        ("zero readers", vec!["--readers", "0"], vec!["--readers"]),
        (
            "directory as tf",
            vec!["--tf", "/"],
            vec!["transfer function"],
        ),
    ];
    let tf_cases = bad_tf_files();
    let mut failures = Failures::default();
    for (name, opts, want) in &option_cases {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &store, opts), want),
        );
    }
    for (name, text, want) in &tf_cases {
        let c = Case::new();
        let tf = s(&write(&c.input, "map.tf", text));
        let mut want_all = vec![tf.as_str()];
        want_all.extend(want.iter().copied());
        failures.check(
            &format!("tf file: {name}"),
            expect_clean_failure(
                &c,
                &render_all_outputs(&c, &store, &["--tf", &tf]),
                &want_all,
            ),
        );
    }
    failures.finish(option_cases.len() + tf_cases.len());
}

#[test]
fn negative_numbers_as_separate_arguments_fail_cleanly() {
    let setup = Case::new();
    let store = setup.input.join("s.bcs");
    generate(&store, [16, 16, 16], 8);
    let mut failures = Failures::default();
    let cases: [(&str, Vec<&str>, Vec<&str>); 2] = [
        ("--step -1", vec!["--step", "-1"], vec!["step", "-1"]),
        (
            "--perspective -5",
            vec!["--perspective", "-5"],
            vec!["perspective", "-5"],
        ),
    ];
    for (name, opts, want) in &cases {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &store, opts), want),
        );
    }
    failures.finish(cases.len());
}

#[test]
fn failing_secondary_outputs_leave_no_png() {
    let c = Case::new();
    let store = c.input.join("s.bcs");
    generate(&store, [16, 16, 16], 8);
    let missing = c.output.join("no-such-dir");
    let mut failures = Failures::default();
    for (name, opt, file) in [
        ("--out-npy", "--out-npy", "img.npy"),
        ("--stats-json", "--stats-json", "stats.json"),
    ] {
        let target = s(&missing.join(file));
        let mut args = strings(&["render", &s(&store), "-o", &s(&c.out("img.png"))]);
        args.extend(strings(&SMALL));
        args.extend(strings(&[opt, &target]));
        failures.check(
            name,
            expect_clean_failure(&c, &args, &[&target, "os error 2"]),
        );
    }
    failures.finish(2);
}
