//! `FrameSpec`: its defaults are the engine's, it survives serialisation bit for bit (the MPI
//! renderer broadcasts it), errors name the parameter, and the opacity factor gives exactly the
//! function that its file text gives.

use brickcast_exec::{FrameRequest, LevelChoice};
use brickcast_render::TransferFunction;
use brickcast_request::{
    scaled_text, CompositingSpec, FrameSpec, Param, RangeSpec, RequestError, TransferSpec,
};

#[test]
fn the_default_spec_is_the_default_frame() {
    assert_eq!(
        FrameSpec::default().build().unwrap(),
        FrameRequest::default()
    );
    // Every field may be left out of the JSON, meaning its default.
    let spec: FrameSpec = serde_json::from_str("{}").unwrap();
    assert_eq!(spec, FrameSpec::default());
}

#[test]
fn a_spec_survives_json_bit_for_bit() {
    let spec = FrameSpec {
        view: [0.1, 0.2, 0.30000000000000004],
        up: [0.0, 0.0, 1.0],
        size: [33, 17],
        step: 0.7,
        zoom: 1.0 / 3.0,
        focus: Some([1e-300, -2.5, 7.0]),
        azimuth: 12.3456789,
        crop: Some([0.0, 9.5, 1.0, 2.0, 3.0, 4.0]),
        perspective: Some(33.3),
        tf: TransferSpec::Points(vec![[0.0, 0.1, 0.2, 0.3, 0.0], [1.0, 1.0, 0.5, 0.25, 0.9]]),
        tf_range: Some(RangeSpec::Values([-1024.0, 3071.0])),
        opacity: 0.77,
        compositing: CompositingSpec::Ea,
        shading: true,
        shading_params: Some([0.2, 0.6, 0.4, 16.0]),
        background: Some([0.1, 0.2, 0.3]),
        lod: Some(1.5),
        mode: brickcast_exec::Mode::Program,
        group: 4,
        ..FrameSpec::default()
    };
    let text = serde_json::to_string(&spec).unwrap();
    let back: FrameSpec = serde_json::from_str(&text).unwrap();
    assert_eq!(back, spec);
    assert_eq!(back.build().unwrap(), spec.build().unwrap());
    assert!(text.contains("\"mode\":\"program\""), "{text}");
    // Unknown fields are refused, not ignored.
    assert!(serde_json::from_str::<FrameSpec>("{\"colour\": 1}").is_err());
}

#[test]
fn errors_name_the_parameter_as_each_front_end_spells_it() {
    let cases: Vec<(FrameSpec, Param, &str)> = vec![
        (
            FrameSpec {
                tf_range: Some(RangeSpec::Values([5.0, 5.0])),
                ..FrameSpec::default()
            },
            Param::TfRange,
            "LO must be below HI",
        ),
        (
            FrameSpec {
                step: 0.0,
                ..FrameSpec::default()
            },
            Param::Step,
            "positive",
        ),
        (
            FrameSpec {
                tf: TransferSpec::Name("no-such-map".into()),
                ..FrameSpec::default()
            },
            Param::Tf,
            "neither a named map",
        ),
        (
            FrameSpec {
                perspective: Some(180.0),
                ..FrameSpec::default()
            },
            Param::Perspective,
            "between 0 and 180",
        ),
        (
            FrameSpec {
                background: Some([2.0, 0.0, 0.0]),
                ..FrameSpec::default()
            },
            Param::Background,
            "[0, 1]",
        ),
        (
            FrameSpec {
                opacity: 1e9,
                ..FrameSpec::default()
            },
            Param::Opacity,
            "[0, 64]",
        ),
    ];
    for (spec, param, words) in cases {
        let e = spec.build().unwrap_err();
        assert!(
            matches!(&e, RequestError::Invalid { param: p, .. } if *p == param),
            "{e}"
        );
        let flag = e.spelled(Param::flag);
        let name = e.spelled(|p| p.name().to_string());
        assert!(
            flag.starts_with(&param.flag()) && flag.contains(words),
            "{flag}"
        );
        assert!(
            name.starts_with(param.name()) && name.contains(words),
            "{name}"
        );
    }
    let both = FrameSpec {
        level: Some(1),
        lod: Some(1.0),
        ..FrameSpec::default()
    };
    let e = both.build().unwrap_err();
    assert_eq!(
        e.spelled(Param::flag),
        "--level and --lod exclude each other"
    );
    assert_eq!(
        e.spelled(|p| p.name().into()),
        "level and lod exclude each other"
    );
    let lone = FrameSpec {
        shading_params: Some([0.3, 0.7, 0.3, 32.0]),
        ..FrameSpec::default()
    };
    assert_eq!(
        lone.build().unwrap_err().spelled(Param::flag),
        "--shading-params applies only with --shading or iso compositing"
    );
}

#[test]
fn the_opacity_factor_is_exactly_the_function_of_its_file_text() {
    // Clamped at one, with a point added where the scaled opacity crosses it.
    let text = scaled_text(&TransferFunction::Linear, 2.0);
    assert_eq!(
        text,
        "0.0 0.0 0.0 0.0 0.0\n0.5 1.0 0.5 0.5 0.5\n1.0 1.0 1.0 1.0 1.0\n"
    );
    let (parsed, _) = TransferFunction::parse(&text).unwrap();
    assert_eq!(parsed.eval(0.25).0, 0.5);
    assert_eq!(parsed.eval(0.75).0, 1.0);
    let bone = TransferFunction::named("bone").unwrap();
    let third = 1.0 / 3.0;
    let (parsed, _) = TransferFunction::parse(&scaled_text(&bone, third)).unwrap();
    for s in [0.0, 0.2, 0.5, 0.9, 1.0] {
        let want = bone.eval(s).0 * third;
        assert!((parsed.eval(s).0 - want).abs() < 1e-12, "{s}");
    }
    // The frame's function is the one the text (what the viewer's command line writes) gives.
    for k in [0.0, 0.37, 1.0, 3.5, 64.0] {
        let frame = FrameSpec {
            tf: TransferSpec::Name("bone".into()),
            opacity: k,
            ..FrameSpec::default()
        }
        .build()
        .unwrap();
        let want = if k == 1.0 {
            bone.clone()
        } else {
            TransferFunction::parse(&scaled_text(&bone, k)).unwrap().0
        };
        assert_eq!(frame.transfer, want, "{k}");
        assert_eq!(frame.level, LevelChoice::Fixed(0));
    }
}

#[test]
fn ranges_are_auto_full_or_numbers_and_only_auto_takes_the_store_default() {
    use brickcast_render::ValueRange;
    use brickcast_request::RangeOrigin;
    for (json, spec) in [
        (r#"{"tf_range":"auto"}"#, Some(RangeSpec::Auto)),
        (r#"{"tf_range":"full"}"#, Some(RangeSpec::Full)),
        (
            r#"{"tf_range":[1.5,9.0]}"#,
            Some(RangeSpec::Values([1.5, 9.0])),
        ),
        (r#"{}"#, None),
    ] {
        let s: FrameSpec = serde_json::from_str(json).unwrap();
        assert_eq!(s.tf_range, spec, "{json}");
        let back: FrameSpec = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }
    assert!(serde_json::from_str::<FrameSpec>(r#"{"tf_range":"most"}"#).is_err());
    assert_eq!("auto".parse::<RangeSpec>(), Ok(RangeSpec::Auto));
    assert_eq!("full".parse::<RangeSpec>(), Ok(RangeSpec::Full));
    assert_eq!(
        "-1,2".parse::<RangeSpec>(),
        Ok(RangeSpec::Values([-1.0, 2.0]))
    );
    assert_eq!(
        "ct-bone".parse::<RangeSpec>(),
        Ok(RangeSpec::Values(
            brickcast_request::ct_window("ct-bone").unwrap()
        ))
    );
    assert!("2,1".parse::<RangeSpec>().is_err());
    let auto = [10.0, 20.0];
    let with = |r: Option<RangeSpec>, tf: TransferSpec| FrameSpec {
        tf_range: r,
        tf,
        ..FrameSpec::default()
    };
    let file = TransferSpec::Text("range 0 5\n0 0\n1 1\n".into());
    let cases = [
        (
            with(None, TransferSpec::default()),
            RangeOrigin::Auto,
            Some([10.0, 20.0]),
        ),
        (
            with(Some(RangeSpec::Auto), file.clone()),
            RangeOrigin::Auto,
            Some([10.0, 20.0]),
        ),
        (
            with(Some(RangeSpec::Full), TransferSpec::default()),
            RangeOrigin::Full,
            None,
        ),
        (
            with(None, file.clone()),
            RangeOrigin::File,
            Some([0.0, 5.0]),
        ),
        (
            with(Some(RangeSpec::Values([1.0, 2.0])), file),
            RangeOrigin::Given,
            Some([1.0, 2.0]),
        ),
    ];
    for (spec, origin, range) in cases {
        assert_eq!(spec.range_origin().unwrap(), origin);
        let f = spec.build_for(auto).unwrap();
        assert_eq!(
            f.range,
            range.map(|[lo, hi]| ValueRange { lo, hi }),
            "{origin:?}"
        );
        // Without the store, an automatic range is the engine's default.
        let expect = if origin == RangeOrigin::Auto {
            None
        } else {
            f.range
        };
        assert_eq!(spec.build().unwrap().range, expect);
    }
}
