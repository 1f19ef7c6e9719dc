//! `dynabs funnels`: one funnel for debugging. On the paper's inspection map the robot cannot
//! stay at T2 inside T2 alone (no trajectory: exit 1), and can with T2's neighbours added
//! (a verified funnel: exit 0), as the paper reports; both write an SVG.

use std::path::PathBuf;
use std::process::Command;

fn funnels(args: &[&str], svg: &std::path::Path) -> (Option<i32>, String) {
    let mission = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/inspection");
    let out = Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .arg("funnels")
        .arg(&mission)
        .args(args)
        .arg("--svg")
        .arg(svg)
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .expect("runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).to_string(),
    )
}

#[test]
fn the_self_loop_at_t2_needs_the_neighbours() {
    let dir = std::env::temp_dir().join(format!("dynabs-funnels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let alone = dir.join("alone.svg");
    let (code, stdout) = funnels(&["--transition", "target2:target2"], &alone);
    assert_eq!(code, Some(1), "{stdout}");
    assert!(stdout.contains("no funnel"), "{stdout}");
    assert!(std::fs::read_to_string(&alone)
        .unwrap()
        .trim_end()
        .ends_with("</svg>"));
    let wide = dir.join("wide.svg");
    let (code, stdout) = funnels(
        &[
            "--transition",
            "target2:target2",
            "--allowed",
            "r12,target2,r23",
        ],
        &wide,
    );
    assert_eq!(code, Some(0), "{stdout}");
    assert!(stdout.contains("0 escapes"), "{stdout}");
    let (code, stdout) = funnels(&["--transition", "target2:nowhere"], &wide);
    assert_eq!(code, Some(2), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
