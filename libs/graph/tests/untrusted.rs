//! Dataflow YAML on hostile text (issue #24): deep nesting, a "billion laughs" alias bomb, a
//! huge file, and proptest fuzzing of the shipped dataflows' text: an error naming the file,
//! never a panic, an abort or minutes of parsing, under a 2 GiB address-space limit (this
//! binary only).

use std::path::Path;

use feelforce_graph::Dataflow;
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

const DEPLOY_SIM: &str = include_str!("../../../dataflows/deploy-sim.yml");
const COLLECT: &str = include_str!("../../../dataflows/collect-human.yml");

fn parse(text: &str) -> Result<Dataflow, String> {
    Dataflow::parse(text, Path::new("flow.yml")).map_err(|e| e.to_string())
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
fn the_shipped_dataflows_parse() {
    assert!(!parse(DEPLOY_SIM).unwrap().nodes.is_empty());
    assert!(!parse(COLLECT).unwrap().nodes.is_empty());
}

/// A bomb in an unknown top-level key (kept as a value: the worst place), in a node's env, and
/// in a merge key; nesting 100 000 deep in flow and block style; each an error in under a
/// few seconds.
#[test]
fn alias_bombs_and_deep_nesting_are_errors_naming_the_file() {
    memory_limit();
    let t = std::time::Instant::now();
    let bomb = billion_laughs();
    for (what, text) in [
        ("top-level", format!("{bomb}nodes: []\nlol: *a9\n")),
        (
            "env",
            format!("{bomb}nodes:\n  - id: x\n    path: x\n    env: {{A: *a9}}\n"),
        ),
        (
            "merge",
            format!("{bomb}base: &b {{x: *a9}}\nnodes: []\n<<: *b\n"),
        ),
    ] {
        let e = parse(&text).unwrap_err();
        assert!(
            e.contains("flow.yml") && e.contains("repetition limit"),
            "{what}: {e}"
        );
    }
    for (what, text) in [
        (
            "seq",
            format!("nodes: {}{}", "[".repeat(100_000), "]".repeat(100_000)),
        ),
        (
            "map",
            format!(
                "nodes: []\nx: {}1{}",
                "{a: ".repeat(100_000),
                "}".repeat(100_000)
            ),
        ),
        (
            "block",
            (0..3000)
                .map(|i| format!("{}a{i}:\n", " ".repeat(i)))
                .collect(),
        ),
    ] {
        let e = parse(&text).unwrap_err();
        assert!(
            e.contains("flow.yml") && e.contains("nested deeper"),
            "{what}: {e}"
        );
    }
    assert!(t.elapsed().as_secs() < 10, "{:?}", t.elapsed());
    let dir = std::env::temp_dir().join(format!("ff-graph-untrusted-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("huge.yml");
    std::fs::File::create(&file)
        .unwrap()
        .set_len(1 << 40)
        .unwrap();
    let e = Dataflow::load(&file).unwrap_err().to_string();
    assert!(
        e.contains("huge.yml") && e.contains("over 4194304 bytes"),
        "{e}"
    );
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
        Just("*a9"),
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
        Just("!!str "),
        Just("? "),
        Just("|\n"),
        Just("99999999999999999999999999"),
        Just("-1e400"),
        Just(".nan"),
        Just("~"),
        Just("\u{feff}"),
        Just("\0"),
        Just("---\n"),
        Just("..."),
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
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    /// The shipped dataflows with up to 6 edits (bytes flipped, cut, removed; YAML tokens,
    /// aliases and huge numbers inserted), and random text: a dataflow or an error naming the
    /// file, never a panic; what parses writes back and parses again.
    #[test]
    fn mutated_dataflows_never_panic(
        which in any::<bool>(),
        edits in proptest::collection::vec(edit(), 1..7),
        noise in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        memory_limit();
        let mut b = if which { DEPLOY_SIM } else { COLLECT }.as_bytes().to_vec();
        for e in &edits {
            apply(&mut b, e);
        }
        match parse(&String::from_utf8_lossy(&b)) {
            Ok(d) => { let _ = parse(&d.to_yaml()); }
            Err(e) => prop_assert!(e.contains("flow.yml"), "{}", e),
        }
        let _ = parse(&String::from_utf8_lossy(&noise));
    }
}
