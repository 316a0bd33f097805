//! Crafted pickles from issue #24 and byte-level fuzzing: each is an error (or a small
//! value), never an abort, under a 2 GiB address-space limit.

use super::*;
use proptest::prelude::*;

/// Caps this test process's address space (RLIMIT_AS), once: an allocation the bounds missed
/// aborts the test instead of taking the machine's memory.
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

fn p(body: &[u8]) -> Vec<u8> {
    let mut v = b"\x80\x04".to_vec();
    v.extend_from_slice(body);
    v
}

#[test]
fn a_memo_index_of_2_to_the_32_does_not_allocate_it() {
    memory_limit();
    // LONG_BINPUT 0xffffffff on None: the old reader resized its memo to 2^32 entries
    assert_eq!(unpickle(&p(b"Nr\xff\xff\xff\xff.")), Ok(Value::None));
    // and a GET of an index never PUT is an error naming it
    let e = unpickle(&p(b"Nj\x05\x00\x00\x00.")).unwrap_err();
    assert!(e.contains("memo 5 unset"), "{e}");
}

#[test]
fn repeated_gets_that_double_a_value_are_refused() {
    memory_limit();
    // t = (); 64 times: t = (t, t) through the memo: 2^64 values if copied
    let mut b = b")q\x00".to_vec();
    for _ in 0..64 {
        b.extend_from_slice(b"h\x00h\x00\x86q\x00");
    }
    b.push(b'.');
    let e = unpickle(&p(&b)).unwrap_err();
    assert!(e.contains("values"), "{e}");
    // the same with a big string: bytes are counted too
    let mut b = b"B\x00\x00\x10\x00".to_vec(); // 1 MiB of bytes
    b.extend(std::iter::repeat_n(b'x', 1 << 20));
    b.extend_from_slice(b"q\x00");
    for _ in 0..2000 {
        b.extend_from_slice(b"h\x00");
    }
    b.push(b'.');
    let e = unpickle(&p(&b)).unwrap_err();
    assert!(e.contains("bytes"), "{e}");
}

#[test]
fn a_million_nested_tuples_are_refused_not_a_stack_overflow() {
    memory_limit();
    let mut b = b")".to_vec();
    b.extend(std::iter::repeat_n(0x85u8, 1_000_000)); // TUPLE1
    b.push(b'.');
    let e = unpickle(&p(&b)).unwrap_err();
    assert!(e.contains("nested deeper"), "{e}");
    // lists grown by APPEND nest too
    let mut b = vec![b']'; 10_000];
    b.extend(std::iter::repeat_n(b'a', 9_999));
    b.push(b'.');
    let e = unpickle(&p(&b)).unwrap_err();
    assert!(e.contains("nested deeper"), "{e}");
    // 500 levels are fine
    let mut b = b")".to_vec();
    b.extend(std::iter::repeat_n(0x85u8, 500));
    b.push(b'.');
    assert!(unpickle(&p(&b)).is_ok());
}

/// A numpy array whose shape's product wraps around usize (2^32 x 2^32 x ... of f8), and a
/// Fortran-order 3-d one.
#[test]
fn array_shapes_that_overflow_are_errors() {
    memory_limit();
    let dtype = Value::Object {
        func: Box::new(Value::Global("numpy".into(), "dtype".into())),
        args: Box::new(Value::Tuple(vec![Value::Str("f8".into())])),
        state: Some(Box::new(Value::Tuple(vec![
            Value::Int(3),
            Value::Str("<".into()),
        ]))),
    };
    let array = |shape: Vec<i64>, fortran: bool, data: Vec<u8>| Value::Object {
        func: Box::new(Value::Global(
            "numpy.core.multiarray".into(),
            "_reconstruct".into(),
        )),
        args: Box::new(Value::Tuple(vec![])),
        state: Some(Box::new(Value::Tuple(vec![
            Value::Int(1),
            Value::Tuple(shape.into_iter().map(Value::Int).collect()),
            dtype.clone(),
            Value::Bool(fortran),
            Value::Bytes(data),
        ]))),
    };
    let e = ndarray(&array(vec![1 << 32, 1 << 32, 1 << 4], false, vec![0; 8])).unwrap_err();
    assert!(e.contains("too large"), "{e}");
    let e = ndarray(&array(vec![1 << 61, 8], false, vec![])).unwrap_err();
    assert!(e.contains("too large"), "{e}");
    let e = ndarray(&array(vec![2, 2, 2], true, vec![0; 64])).unwrap_err();
    assert!(e.contains("Fortran"), "{e}");
    let (shape, v) = ndarray(&array(
        vec![2, 2],
        true,
        [1.0f64, 2.0, 3.0, 4.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect(),
    ))
    .unwrap();
    assert_eq!((shape, v), (vec![2, 2], vec![1.0, 3.0, 2.0, 4.0]));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random bytes after a protocol header: an answer (Ok or Err), never a panic.
    #[test]
    fn random_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..400)) {
        memory_limit();
        let _ = unpickle(&p(&body));
    }

    /// Random sequences of real opcodes with small arguments (far more likely to build deep or
    /// repeated structures than random bytes): never a panic; any array in them decodes or
    /// errs.
    #[test]
    fn random_opcode_streams_never_panic(ops in proptest::collection::vec(prop_oneof![
        Just(b"(".to_vec()), Just(b")".to_vec()), Just(b"]".to_vec()), Just(b"}".to_vec()),
        Just(b"N".to_vec()), Just(b"\x85".to_vec()), Just(b"\x86".to_vec()), Just(b"\x87".to_vec()),
        Just(b"t".to_vec()), Just(b"l".to_vec()), Just(b"a".to_vec()), Just(b"e".to_vec()),
        Just(b"d".to_vec()), Just(b"s".to_vec()), Just(b"u".to_vec()), Just(b"R".to_vec()),
        Just(b"b".to_vec()), Just(b"\x93".to_vec()), Just(b"\x94".to_vec()),
        Just(b"K\x07".to_vec()), Just(b"\x8c\x03abc".to_vec()), Just(b"C\x02xy".to_vec()),
        (0u8..4).prop_map(|i| vec![b'q', i]), (0u8..4).prop_map(|i| vec![b'h', i]),
        Just(b"\x8a\x09\x01\x02\x03\x04\x05\x06\x07\x08\x09".to_vec()),
    ], 0..300)) {
        memory_limit();
        let mut b: Vec<u8> = ops.concat();
        b.push(b'.');
        if let Ok(v) = unpickle(&p(&b)) {
            let _ = ndarray(&v);
            let _ = v.as_f64_list();
        }
    }
}
