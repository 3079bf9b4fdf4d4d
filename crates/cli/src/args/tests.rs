//! Tests of the command-line syntax: value parsers, and options shared between subcommands.

use std::time::Duration;

use brickcast_render::Simd;

use super::*;

#[test]
fn sizes_accept_both_separators_and_refuse_zero_and_overflow() {
    assert_eq!(
        "24x20".parse::<Size>(),
        Ok(Size {
            width: 24,
            height: 20
        })
    );
    assert_eq!("8X9".parse::<Size>().unwrap().height, 9);
    assert_eq!(
        "0x10".parse::<Size>().unwrap_err(),
        "`0` is not a positive integer"
    );
    assert!("4294967296x1"
        .parse::<Size>()
        .unwrap_err()
        .contains("too large (at most 4294967295)"));
    assert_eq!(
        "10".parse::<Size>().unwrap_err(),
        "expected WxH, e.g. 512x512"
    );
}

#[test]
fn byte_sizes_are_exact_and_refuse_what_does_not_fit() {
    for (t, b) in [
        ("4096", 4096),
        ("64MiB", 64 << 20),
        ("100MB", 100_000_000),
        ("1.5GiB", 3 << 29),
        ("16kib", 16 << 10),
        ("18446744073709551615", u64::MAX),
    ] {
        assert_eq!(t.parse::<Bytes>(), Ok(Bytes(b)), "{t}");
    }
    for (t, why) in [
        ("99999999999999999999", "too large"),
        ("18446744073709551616", "too large"),
        ("17179869184GiB", "too large"),
        ("20000000000000000000.5", "too large"),
        ("0", "at least one byte"),
        ("0.1", "at least one byte"),
        ("lots", "expected a size"),
        ("5 parsecs", "unknown unit"),
        ("-5MB", "expected a size"),
    ] {
        let e = t.parse::<Bytes>().unwrap_err();
        assert!(e.contains(why), "{t}: {e}");
    }
}

#[test]
fn latencies_refuse_negative_nan_and_overlong_values() {
    assert_eq!(
        "2ms".parse::<Latency>(),
        Ok(Latency(Duration::from_millis(2)))
    );
    assert_eq!(
        "1.5s".parse::<Latency>(),
        Ok(Latency(Duration::from_millis(1500)))
    );
    // A bare number names no unit: refused, not taken as seconds.
    assert!("1"
        .parse::<Latency>()
        .unwrap_err()
        .contains("needs a unit: 1s, 1ms"));
    for (t, why) in [
        ("18446744073709551615s", "too long"),
        ("1e300", "unknown unit `e300`"),
        ("-1ms", "negative"),
        ("nan", "expected a duration"),
        ("5 fortnights", "unknown unit"),
    ] {
        let e = t.parse::<Latency>().unwrap_err();
        assert!(e.contains(why), "{t}: {e}");
    }
}

#[test]
fn lists_dims_ranges_and_shading_params() {
    assert_eq!("1, -2,3e1".parse::<Vector>(), Ok(Vector([1.0, -2.0, 30.0])));
    assert!("1,2".parse::<Vector>().unwrap_err().contains("expected 3"));
    assert_eq!("4,5,6".parse::<Dims>(), Ok(Dims([4, 5, 6])));
    assert_eq!(
        "-1,7,5".parse::<Dims>().unwrap_err(),
        "`-1` is not a positive integer"
    );
    assert!("1,0,1".parse::<Spacing>().is_err());
    assert_eq!("5,1".parse::<TfRange>().unwrap_err(), "LO must be below HI");
    assert!("1e308,1e309"
        .parse::<TfRange>()
        .unwrap_err()
        .contains("`1e309` is not a finite number"));
    assert!("0.3,0.7,0.3,0"
        .parse::<ShadingParams>()
        .unwrap_err()
        .contains("shininess"));
    assert!("-0.3,0.7,0.3,32"
        .parse::<ShadingParams>()
        .unwrap_err()
        .contains("non-negative"));
}

#[test]
fn counts_steps_and_fields_of_view() {
    assert_eq!(threads("0"), Ok(0));
    assert!(threads("1025").unwrap_err().contains("at most 1024"));
    assert_eq!(readers("0").unwrap_err(), "must be between 1 and 1024");
    assert!(groups("0").is_err());
    assert_eq!(whole_u32("-1").unwrap_err(), "must not be negative");
    assert_eq!(whole_u32("abc").unwrap_err(), "`abc` is not a whole number");
    assert_eq!(step("0.5"), Ok(0.5));
    for bad in ["0", "-1", "NaN", "inf", "1e-300"] {
        assert!(step(bad).is_err(), "{bad}");
    }
    assert!(field_of_view("180").is_err() && field_of_view("1e-300").is_ok());
    assert!(kernel("neon").unwrap_err().contains("unknown kernel"));
    assert_eq!(kernel("scalar"), Ok(Simd::Scalar));
}

#[test]
fn orbit_values() {
    assert_eq!(frames("36"), Ok(36));
    assert_eq!(frames("0").unwrap_err(), "`0` is not a positive integer");
    assert!(frames("-3").is_err());
    assert_eq!(fps("24"), Ok(24.0));
    assert_eq!(fps("29.97"), Ok(29.97));
    for bad in ["0", "-1", "1001", "nan", "0.001"] {
        assert!(fps(bad).is_err(), "{bad}");
    }
    assert_eq!("up".parse::<Axis>(), Ok(Axis::Up));
    assert_eq!("UP".parse::<Axis>(), Ok(Axis::Up));
    assert_eq!("0,0,-1".parse::<Axis>(), Ok(Axis::World([0.0, 0.0, -1.0])));
    assert_eq!(
        "0,-0,0".parse::<Axis>().unwrap_err(),
        "the axis must not be the zero vector"
    );
    assert!("down".parse::<Axis>().unwrap_err().contains("or `up`"));
}

/// `orbit` takes every option of `render` but those of its outputs (`-o`, `--out-npy`,
/// `--stats`, progressive passes), with the same help, default and value name, so the two
/// cannot drift apart.
#[test]
fn orbit_takes_the_render_options() {
    use clap::CommandFactory;
    let cli = Cli::command();
    let render = cli.find_subcommand("render").unwrap();
    let orbit = cli.find_subcommand("orbit").unwrap();
    let own = [
        "output",
        "out_npy",
        "stats",
        "progressive",
        "passes_dir",
        "stats_json",
        "physical_bound",
        "print_request",
    ];
    let describe = |a: &clap::Arg| {
        format!(
            "{:?} {:?} {:?} {:?}",
            a.get_long(),
            a.get_help().map(|h| h.to_string()),
            a.get_default_values(),
            a.get_value_names()
        )
    };
    let mut checked = 0;
    for a in render.get_arguments() {
        let id = a.get_id().as_str();
        if own.contains(&id) {
            continue;
        }
        let o = orbit
            .get_arguments()
            .find(|o| o.get_id() == a.get_id())
            .unwrap_or_else(|| panic!("orbit lacks render's --{id}"));
        assert_eq!(describe(o), describe(a), "--{id}");
        checked += 1;
    }
    assert!(checked > 30, "only {checked} options compared");
}

#[test]
fn long_text_is_clipped() {
    let long = "9".repeat(300);
    let c = clip(&long);
    assert_eq!(c.chars().count(), 40);
    assert!(c.ends_with('…'));
    let e = format!("{}x1", long).parse::<Size>().unwrap_err();
    assert!(e.len() < 100, "{e}");
}
