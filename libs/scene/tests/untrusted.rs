//! The scene annotation on hostile text (issue #24): deep nesting, a "billion laughs" alias
//! bomb, a huge point list, a huge or endless file, and proptest fuzzing of a valid
//! annotation's text: an error naming the file, never a panic or an abort, under a 2 GiB
//! address-space limit (this binary only).

use std::path::Path;

use feelforce_scene::Annotation;
use feelforce_scene::annotation::{MAX_FILE_BYTES, MAX_POINTS};
use proptest::prelude::*;

/// Caps this test process's address space once (RLIMIT_AS 2 GiB): an allocation the bounds
/// missed aborts the test instead of taking the machine's memory. (Per-crate copy of the
/// pickle and MCAP crates' helper: ten lines, not worth a crate of its own.)
fn memory_limit() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let lim = libc::rlimit {
            rlim_cur: 2 << 30,
            rlim_max: libc::RLIM_INFINITY,
        };
        // SAFETY: setrlimit with a valid struct; lowering the soft limit is always allowed.
        unsafe { libc::setrlimit(libc::RLIMIT_AS, &lim) };
    });
}

const GOOD: &str = "version: 1\nsource: d.mcap\ncameras:\n  camera_1:\n    width: 640\n    height: 480\n    points:\n      - {name: a, u_px: 10, v_px: 20}\n      - {name: b, u_px: 30.5, v_px: 40, confidence: 0.3, needs_review: true}\n  camera_2:\n    width: 640\n    height: 480\n    points:\n      - {name: c, u_px: 1, v_px: 2}\n      - {name: a, u_px: 11, v_px: 21}\n";

fn parse(text: &str) -> Result<Annotation, String> {
    Annotation::from_yaml(text, Path::new("scene.yml")).map_err(|e| e.to_string())
}

/// Ten levels of aliases, each naming the one below ten times: 10^9 values if expanded.
fn billion_laughs() -> String {
    let mut y = String::from("a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]\n");
    for i in 1..10 {
        let refs = vec![format!("*a{}", i - 1); 10].join(", ");
        y += &format!("a{i}: &a{i} [{refs}]\n");
    }
    y
}

#[test]
fn crafted_annotations_are_errors_naming_the_file() {
    memory_limit();
    assert!(parse(GOOD).is_ok());
    let t = std::time::Instant::now();
    let bomb = billion_laughs();
    let points = format!(
        "version: 1\nsource: d.mcap\ncameras:\n  c:\n    width: 640\n    height: 480\n    points:\n{}",
        "      - {name: p, u_px: 1, v_px: 1}\n".repeat(100_000)
    );
    for (what, text, want) in [
        ("bomb as points", format!("{bomb}{}", GOOD.replace("points:\n      - {name: c, u_px: 1, v_px: 2}\n      - {name: a, u_px: 11, v_px: 21}\n", "points: *a9\n")), "scene.yml"),
        ("bomb as a name", format!("{bomb}{}", GOOD.replace("name: c,", "name: *a9,")), "scene.yml"),
        ("flow seqs", format!("version: 1\ncameras: {}{}", "[".repeat(100_000), "]".repeat(100_000)), "nested deeper"),
        ("flow maps", format!("version: 1\ncameras: {}1{}", "{a: ".repeat(100_000), "}".repeat(100_000)), "nested deeper"),
        ("100 000 points", points, &format!("at most {MAX_POINTS}")),
        ("huge number", GOOD.replace("u_px: 10", "u_px: 1e999"), "scene.yml"),
        ("huge size", GOOD.replace("width: 640", "width: 99999999999999999999"), "scene.yml"),
    ] {
        let e = parse(&text).unwrap_err();
        assert!(e.contains("scene.yml") && e.contains(want), "{what}: {e}");
    }
    assert!(t.elapsed().as_secs() < 10, "{:?}", t.elapsed());
    let dir = std::env::temp_dir().join(format!("ff-scene-untrusted-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("scene.yml");
    std::fs::File::create(&file)
        .unwrap()
        .set_len(1 << 40)
        .unwrap();
    let e = Annotation::load(&file).unwrap_err().to_string();
    assert!(
        e.contains("scene.yml") && e.contains(&format!("over {MAX_FILE_BYTES} bytes")),
        "{e}"
    );
    // an endless file whose size says 0
    let e = Annotation::load(Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/dev/zero") && e.contains("over"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What is done to a valid file's text.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Cut(usize),
    Insert(usize, &'static str),
    Remove(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let token = prop_oneof![
        Just("&a "),
        Just("*a"),
        Just("<<: *a\n"),
        Just("["),
        Just("{"),
        Just("]"),
        Just("}"),
        Just(": "),
        Just("\n- "),
        Just("\n  "),
        Just("\t"),
        Just("'"),
        Just("\""),
        Just("#"),
        Just("!!binary "),
        Just("? "),
        Just("|\n"),
        Just("99999999999999999999999"),
        Just("-1e400"),
        Just(".nan"),
        Just("~"),
        Just("\u{feff}"),
        Just("\0"),
        Just("../"),
        Just("<script>"),
        Just("---\n"),
    ];
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Edit::Flip(i, x)),
        any::<usize>().prop_map(Edit::Cut),
        (any::<usize>(), token).prop_map(|(i, t)| Edit::Insert(i, t)),
        (any::<usize>(), 1usize..40).prop_map(|(i, n)| Edit::Remove(i, n)),
    ]
}

fn apply(b: &mut Vec<u8>, e: &Edit) {
    if b.is_empty() {
        return;
    }
    let n = b.len();
    match e {
        Edit::Flip(i, x) => b[i % n] ^= x,
        Edit::Cut(i) => b.truncate(i % n),
        Edit::Insert(i, t) => {
            let at = i % (n + 1);
            b.splice(at..at, t.bytes());
        }
        Edit::Remove(i, k) => {
            let at = i % n;
            b.drain(at..(at + k).min(n));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, ..ProptestConfig::default() })]

    /// A valid annotation with up to 6 edits, and random text: an annotation (that writes back
    /// and parses again) or an error naming the file, never a panic.
    #[test]
    fn mutated_annotations_never_panic(
        edits in proptest::collection::vec(edit(), 1..7),
        noise in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        memory_limit();
        let mut b = GOOD.as_bytes().to_vec();
        for e in &edits {
            apply(&mut b, e);
        }
        match parse(&String::from_utf8_lossy(&b)) {
            Ok(a) => { parse(&a.to_yaml()).unwrap(); }
            Err(e) => prop_assert!(e.contains("scene.yml"), "{}", e),
        }
        let _ = parse(&String::from_utf8_lossy(&noise));
    }
}
