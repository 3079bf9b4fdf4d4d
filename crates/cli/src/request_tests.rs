//! The front ends build their frames through one layer (`brickcast_request::FrameSpec`): a
//! viewer message and the `brickcast render` command line the viewer prints for it build the
//! same `FrameRequest`, field for field. (Python's keywords against the same flags:
//! python/tests/test_request.py.)

use brickcast_exec::FrameRequest;
use brickcast_server::{check, presets, RenderMessage, StoreFacts, TF_FILE};
use clap::Parser;

use crate::args::{Cli, Command};
use crate::commands::options::frame_spec;

/// The frame `brickcast render` builds from `args` (after `render`).
fn cli_frame(args: &[String]) -> FrameRequest {
    let argv = ["brickcast", "render"].into_iter().map(String::from);
    let cli = Cli::try_parse_from(argv.chain(args.iter().cloned()))
        .unwrap_or_else(|e| panic!("{args:?}: {e}"));
    let Command::Render(a) = cli.command else {
        panic!("not a render command")
    };
    frame_spec(&a.view, Some(&a.exec))
        .build()
        .unwrap_or_else(|e| panic!("{args:?}: {e}"))
}

/// A viewer message with `fields` replacing the defaults of the page's first request.
fn message(fields: &[(&str, &str)]) -> RenderMessage {
    let mut m: serde_json::Value = serde_json::from_str(
        r#"{"type":"render","id":1,"store":0,"interactive":false,
        "camera":{"view":[0.3,-0.2,1],"up":[0,1,0],"width":40,"height":32,"zoom":1,"step":1},
        "tf":{"preset":"bone","range":[0,255],"opacity":1},"compositing":"ea",
        "shading":false,"level":0}"#,
    )
    .unwrap();
    for (path, value) in fields {
        let mut at = &mut m;
        for key in path.split('.') {
            at = &mut at[key];
        }
        *at = serde_json::from_str(value).unwrap();
    }
    serde_json::from_value(m).unwrap()
}

#[test]
fn a_viewer_message_and_its_command_line_build_the_same_frame() {
    let dir = tempfile::tempdir().unwrap();
    let tf = dir.path().join("ramp.tf");
    std::fs::write(
        &tf,
        "range 10 200\n0 0 0 0 0\n0.4 0.2 1 0.5 0\n1 0.9 1 1 1\n",
    )
    .unwrap();
    let presets = presets(std::slice::from_ref(&tf)).unwrap();
    let stores = [StoreFacts {
        path: "/data/v.bcs".into(),
        levels: 3,
        halo: 2,
        channels: 1,
    }];
    let cases: &[&[(&str, &str)]] = &[
        &[],
        &[("tf.preset", "\"viridis\""), ("tf.range", "[-5.5, 1e3]")],
        &[("tf.opacity", "0.37")],
        &[("tf.opacity", "3.5"), ("tf.preset", "\"ramp.tf\"")],
        &[("tf.preset", "\"ramp.tf\"")],
        &[
            ("camera.zoom", "2.75"),
            ("camera.step", "0.5"),
            ("camera.focus", "[10.25, 3, -4]"),
            ("camera.perspective", "35"),
            ("camera.crop", "[1, 30, 0, 20, 2.5, 9]"),
            ("camera.view", "[0.1, 0.2, 0.30000000000000004]"),
            ("camera.up", "[0, 0, 1]"),
        ],
        &[("compositing", "\"mip\""), ("level", "2")],
        &[("compositing", "\"minip\"")],
        &[("compositing", "\"average\"")],
        &[
            ("compositing", "\"attenuated_mip\""),
            ("attenuation", "0.125"),
        ],
        &[("compositing", "\"attenuated_mip\"")],
        &[
            ("compositing", "\"additive\""),
            ("tf.preset", "\"viridis\""),
        ],
        &[("shading", "true"), ("background", "[0.1, 0.2, 0.9]")],
    ];
    for fields in cases {
        let m = message(fields);
        let checked = check(&m, &stores, &presets).unwrap_or_else(|e| panic!("{fields:?}: {e}"));
        // The command line: an optional here-document (a scaled transfer function), then
        // `brickcast render STORE -o PNG FLAGS...`.
        let (file, line) = match checked.command.rsplit_once("EOF\n") {
            Some((doc, line)) => {
                let text = doc.split_once("<<'EOF'\n").unwrap().1;
                let path = dir.path().join(TF_FILE);
                std::fs::write(&path, text).unwrap();
                (Some(path), line)
            }
            None => (None, checked.command.as_str()),
        };
        let words: Vec<String> = line
            .split_whitespace()
            .skip(2)
            .map(|w| match &file {
                Some(p) if w == TF_FILE => p.display().to_string(),
                _ => w.to_string(),
            })
            .collect();
        assert_eq!(cli_frame(&words), checked.frame, "{fields:?}: {line}");
    }
}

#[test]
fn the_request_layer_names_the_cli_flag_in_errors() {
    let cli = Cli::try_parse_from([
        "brickcast",
        "render",
        "x.bcs",
        "--print-request",
        "--tf",
        "nope",
    ])
    .unwrap();
    let Command::Render(a) = cli.command else {
        panic!("not a render command")
    };
    let err = frame_spec(&a.view, Some(&a.exec)).build().unwrap_err();
    let line = err.spelled(brickcast_request::Param::flag);
    assert!(
        line.starts_with("--tf `nope`: neither a named map"),
        "{line}"
    );
}
