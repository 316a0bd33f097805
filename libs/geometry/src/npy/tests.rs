//! The `.npy` reader on hostile bytes (issue #24): crafted headers and byte-level fuzzing of
//! a real `calib.npy` (tests/data, written by `generate.py`), each an error or a calibration,
//! never a panic or an abort, under a 2 GiB address-space limit.

use super::*;
use proptest::prelude::*;

/// The valid file NumPy 2 wrote (`tests/data/generate.py`).
const CALIB: &[u8] = include_bytes!("../../tests/data/calib.npy");

/// Caps this test process's address space once (RLIMIT_AS 2 GiB): an allocation the bounds
/// missed aborts the test instead of taking the machine's memory. (A copy of the pickle and
/// MCAP crates' helper: ten lines, not worth a shared crate that every test build must build.)
pub(crate) fn memory_limit() {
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

/// A v1 `.npy` with this header text (padded like NumPy) and these data bytes.
fn npy(header: &str, data: &[u8]) -> Vec<u8> {
    let mut h = header.to_owned();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(h.len() as u16).to_le_bytes());
    b.extend_from_slice(h.as_bytes());
    b.extend_from_slice(data);
    b
}

/// The pickle of the valid file.
fn pickle() -> &'static [u8] {
    let hlen = u16::from_le_bytes([CALIB[8], CALIB[9]]) as usize;
    &CALIB[10 + hlen..]
}

fn err(bytes: &[u8]) -> String {
    from_npy_bytes(bytes, 640, 480).unwrap_err()
}

#[test]
fn the_file_numpy_wrote_imports() {
    let cal = from_npy_bytes(CALIB, 640, 480).unwrap();
    let c = cal.camera("camera_1").unwrap();
    assert_eq!(c.k[(0, 2)], 321.25);
    assert_eq!(&c.dist[..5], &[0.11, -0.25, 0.001, -0.002, 0.07]);
    let h = parse_header("{'descr': '|O', 'fortran_order': False, 'shape': (), }").unwrap();
    assert_eq!(
        h,
        Header {
            descr: "|O".into(),
            fortran_order: false,
            shape: vec![]
        }
    );
}

/// The crafted headers: lengths past the file or over the cap, a dtype that is not an object,
/// shapes that overflow or hold more than one object, Fortran order, a file that ends after
/// its header; each error says where.
#[test]
fn crafted_headers_are_errors_naming_the_offset() {
    memory_limit();
    let mut b = CALIB[..200].to_vec();
    b[8..10].copy_from_slice(&0xffffu16.to_le_bytes());
    let e = err(&b);
    assert!(e.contains("at byte 8") && e.contains("over 10000"), "{e}");
    let mut b = CALIB[..100].to_vec();
    b[8..10].copy_from_slice(&9000u16.to_le_bytes());
    let e = err(&b);
    assert!(e.contains("at byte 8") && e.contains("truncated"), "{e}");
    // version 2: a u32 length of 4 GiB
    let mut b = b"\x93NUMPY\x02\x00\xff\xff\xff\xff".to_vec();
    b.extend_from_slice(&CALIB[10..]);
    let e = err(&b);
    assert!(e.contains("header length 4294967295"), "{e}");
    assert!(err(b"\x93NUMPY\x03\x00\x10\x00").contains("truncated"));
    assert!(err(b"\x93NUMPY\x07\x00\x10\x00{}").contains("version 7"));

    let e = err(&npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }",
        &[0; 24],
    ));
    assert!(e.contains("pickled object") && e.contains("<f8"), "{e}");
    let e = err(&npy(
        "{'descr': '|O', 'fortran_order': False, 'shape': (4294967296, 4294967296, 16), }",
        pickle(),
    ));
    assert!(e.contains("overflows") && e.contains("byte 10"), "{e}");
    let e = err(&npy(
        "{'descr': '|O', 'fortran_order': False, 'shape': (99999999999999999999999,), }",
        pickle(),
    ));
    assert!(e.contains("not a dimension"), "{e}");
    let e = err(&npy(
        "{'descr': '|O', 'fortran_order': True, 'shape': (2, 3), }",
        pickle(),
    ));
    assert!(
        e.contains("6 objects") && e.contains("fortran_order true"),
        "{e}"
    );
    // a 0-d array's order does not matter
    assert!(
        from_npy_bytes(
            &npy(
                "{'descr': '|O', 'fortran_order': True, 'shape': (), }",
                pickle()
            ),
            640,
            480
        )
        .is_ok()
    );
    for (header, want) in [
        ("{'descr': '|O', 'shape': (), }", "no `fortran_order`"),
        ("{'descr': '|O', 'descr': '|O', }", "twice"),
        (
            "{'descr': '|O', 'evil': __import__('os'), }",
            "unexpected header key `evil`",
        ),
        (
            "{'descr': '|O', 'fortran_order': 1, 'shape': () }",
            "neither True",
        ),
        (
            "{'descr': '|O', 'fortran_order': False, 'shape': (-1,), }",
            "not a dimension",
        ),
        ("[1, 2]", "not a dict"),
        (
            "{'descr': '|O', 'fortran_order': False, 'shape': ()} trailing",
            "after",
        ),
    ] {
        let e = err(&npy(header, pickle()));
        assert!(
            e.contains(want) && e.contains("at byte 10"),
            "{header}: {e}"
        );
    }
    let e = err(&npy(
        "{'descr': '|O', 'fortran_order': False, 'shape': (), }",
        &[],
    ));
    assert!(
        e.contains("ends after its header") && e.contains("at byte 128"),
        "{e}"
    );
    // a damaged pickle says where it starts
    let mut b = CALIB.to_vec();
    b.truncate(b.len() - 40);
    let e = err(&b);
    assert!(e.contains("the pickle at byte 128"), "{e}");
}

/// Every prefix of the valid file is an error (never a panic), and the file is named.
#[test]
fn every_truncation_is_an_error_naming_the_file() {
    memory_limit();
    for n in 0..CALIB.len() {
        assert!(from_npy_bytes(&CALIB[..n], 640, 480).is_err(), "{n} bytes");
    }
    let dir = std::env::temp_dir().join(format!("ff-npy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("calib.npy");
    std::fs::write(&file, &CALIB[..300]).unwrap();
    let e = import_calib_npy(&file, 640, 480).unwrap_err().to_string();
    assert!(e.contains("calib.npy") && e.contains("byte 128"), "{e}");
    // a huge (sparse) file is refused before it is read
    let f = std::fs::File::create(&file).unwrap();
    f.set_len(MAX_FILE * 64).unwrap();
    let e = import_calib_npy(&file, 640, 480).unwrap_err().to_string();
    assert!(
        e.contains("calib.npy") && e.contains("over 16777216 bytes"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A change to the valid file: a bit flip, a truncation, a huge number written or inserted,
/// bytes removed.
#[derive(Debug, Clone)]
pub(crate) enum Mutation {
    Flip(usize, u8),
    Truncate(usize),
    Overwrite(usize, [u8; 8]),
    Insert(usize, Vec<u8>),
    Remove(usize, usize),
}

pub(crate) fn mutation() -> impl Strategy<Value = Mutation> {
    let huge = prop_oneof![
        Just(u64::MAX),
        Just(u32::MAX as u64),
        Just(1 << 40),
        Just(0x7fff_ffff),
        any::<u64>()
    ];
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Mutation::Flip(i, x)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), huge.clone()).prop_map(|(i, v)| Mutation::Overwrite(i, v.to_le_bytes())),
        (any::<usize>(), huge).prop_map(|(i, v)| Mutation::Insert(i, v.to_le_bytes().to_vec())),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Mutation::Remove(i, n)),
    ]
}

pub(crate) fn apply(b: &mut Vec<u8>, m: &Mutation) {
    if b.is_empty() {
        return;
    }
    match m {
        Mutation::Flip(i, x) => {
            let n = b.len();
            b[i % n] ^= x;
        }
        Mutation::Truncate(i) => b.truncate(i % b.len()),
        Mutation::Overwrite(i, v) => {
            let at = i % b.len();
            for (k, byte) in v.iter().enumerate() {
                if let Some(slot) = b.get_mut(at + k) {
                    *slot = *byte;
                }
            }
        }
        Mutation::Insert(i, v) => {
            let at = i % (b.len() + 1);
            b.splice(at..at, v.iter().copied());
        }
        Mutation::Remove(i, n) => {
            let at = i % b.len();
            let end = (at + n).min(b.len());
            b.drain(at..end);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random bytes, with and without the magic: an answer, never a panic.
    #[test]
    fn random_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..800), magic in any::<bool>()) {
        memory_limit();
        let mut b = if magic { b"\x93NUMPY\x01\x00".to_vec() } else { Vec::new() };
        b.extend_from_slice(&body);
        let _ = from_npy_bytes(&b, 640, 480);
    }

    /// The valid file with up to 4 mutations (in the header, the pickle or the array data):
    /// a calibration or an error, never a panic; the header text fuzzed on its own too.
    #[test]
    fn mutated_files_never_panic(ms in proptest::collection::vec(mutation(), 1..5)) {
        memory_limit();
        let mut b = CALIB.to_vec();
        for m in &ms {
            apply(&mut b, m);
        }
        let _ = from_npy_bytes(&b, 640, 480);
        let mut h = b"{'descr': '|O', 'fortran_order': False, 'shape': (1, 2), }".to_vec();
        for m in &ms {
            apply(&mut h, m);
        }
        let _ = parse_header(&String::from_utf8_lossy(&h));
    }
}

/// A "billion laughs" YAML document: ten levels of aliases, each naming the one below ten
/// times (10^9 leaves if expanded), under `key`.
pub(crate) fn billion_laughs(key: &str) -> String {
    let mut y = String::from("a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]\n");
    for i in 1..10 {
        let refs = vec![format!("*a{}", i - 1); 10].join(", ");
        y += &format!("a{i}: &a{i} [{refs}]\n");
    }
    y + &format!("{key}: *a9\n")
}
