//! # feelforce-pickle: a small, safe reader of Python pickles
//!
//! Reads the pickles NumPy and Python's `pickle` write for the authors' files (`calib.npy`,
//! the per-video `.metadata` dicts, timestamp lists): dicts, lists, tuples, numbers, strings,
//! bytes, `numpy` arrays (`_reconstruct` + `BUILD`) and objects such as `pathlib.PosixPath`
//! (kept as their constructor name and arguments). It never calls anything: globals are only
//! names. Any other opcode is an error naming it and its byte offset.
#![warn(missing_docs)]

/// A pickled value.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    Dict(Vec<(Value, Value)>),
    Global(String, String),
    Object {
        func: Box<Value>,
        args: Box<Value>,
        state: Option<Box<Value>>,
    },
    Mark,
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(format!("truncated at byte {}", self.pos));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self) -> std::result::Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn uint(&mut self, n: usize) -> std::result::Result<u64, String> {
        let b = self.take(n)?;
        Ok(b.iter()
            .rev()
            .fold(0u64, |acc, &x| (acc << 8) | u64::from(x)))
    }
    fn line(&mut self) -> std::result::Result<String, String> {
        let rest = &self.buf[self.pos..];
        let n = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("unterminated line")?;
        let s = String::from_utf8_lossy(&rest[..n]).into_owned();
        self.pos += n + 1;
        Ok(s)
    }
}

const MAX_LEN: u64 = 1 << 30;

/// Decode one pickle (protocols 0-5); errors name the opcode and its offset.
pub fn unpickle(buf: &[u8]) -> std::result::Result<Value, String> {
    let mut r = Reader { buf, pos: 0 };
    let mut stack: Vec<Value> = Vec::new();
    let mut memo: Vec<Value> = Vec::new();
    let pop = |stack: &mut Vec<Value>| stack.pop().ok_or_else(|| "stack underflow".to_string());
    let pop_mark = |stack: &mut Vec<Value>| -> std::result::Result<Vec<Value>, String> {
        let m = stack
            .iter()
            .rposition(|v| *v == Value::Mark)
            .ok_or("no MARK on the stack")?;
        let items = stack.split_off(m + 1);
        stack.pop();
        Ok(items)
    };
    loop {
        let at = r.pos;
        let op = r.u8()?;
        match op {
            0x80 => {
                r.u8()?;
            }
            0x95 => {
                r.take(8)?;
            }
            b'.' => return pop(&mut stack),
            b'(' => stack.push(Value::Mark),
            0x8c => {
                let n = r.u8()? as usize;
                stack.push(Value::Str(String::from_utf8_lossy(r.take(n)?).into_owned()));
            }
            b'X' | 0x8d => {
                let n = r.uint(if op == b'X' { 4 } else { 8 })?;
                if n > MAX_LEN {
                    return Err(format!("string of {n} bytes at {at}"));
                }
                stack.push(Value::Str(
                    String::from_utf8_lossy(r.take(n as usize)?).into_owned(),
                ));
            }
            b'C' | b'B' | 0x8e => {
                let n = match op {
                    b'C' => r.uint(1)?,
                    b'B' => r.uint(4)?,
                    _ => r.uint(8)?,
                };
                if n > MAX_LEN {
                    return Err(format!("bytes of {n} at {at}"));
                }
                stack.push(Value::Bytes(r.take(n as usize)?.to_vec()));
            }
            0x94 => memo.push(stack.last().cloned().ok_or("MEMOIZE on an empty stack")?),
            b'q' | b'r' => {
                let i = r.uint(if op == b'q' { 1 } else { 4 })? as usize;
                let v = stack.last().cloned().ok_or("PUT on an empty stack")?;
                if memo.len() <= i {
                    memo.resize(i + 1, Value::None);
                }
                memo[i] = v;
            }
            b'h' | b'j' => {
                let i = r.uint(if op == b'h' { 1 } else { 4 })? as usize;
                stack.push(
                    memo.get(i)
                        .cloned()
                        .ok_or(format!("memo {i} unset at {at}"))?,
                );
            }
            0x93 => {
                let name = pop(&mut stack)?;
                let module = pop(&mut stack)?;
                match (module, name) {
                    (Value::Str(m), Value::Str(n)) => stack.push(Value::Global(m, n)),
                    _ => return Err(format!("STACK_GLOBAL with non-string names at {at}")),
                }
            }
            b'c' => {
                let m = r.line()?;
                let n = r.line()?;
                stack.push(Value::Global(m, n));
            }
            b'K' => stack.push(Value::Int(r.uint(1)? as i64)),
            b'M' => stack.push(Value::Int(r.uint(2)? as i64)),
            b'J' => stack.push(Value::Int(i64::from(r.uint(4)? as u32 as i32))),
            0x8a => {
                let n = r.u8()? as usize;
                let b = r.take(n)?;
                if n > 8 {
                    return Err(format!("integer of {n} bytes at {at}"));
                }
                let mut v: i64 = 0;
                for (i, &x) in b.iter().enumerate() {
                    v |= i64::from(x) << (8 * i);
                }
                if n > 0 && n < 8 && b[n - 1] & 0x80 != 0 {
                    v -= 1i64 << (8 * n);
                }
                stack.push(Value::Int(v));
            }
            b'G' => {
                let b = r.take(8)?;
                stack.push(Value::Float(f64::from_be_bytes(
                    b.try_into().map_err(|_| "float")?,
                )));
            }
            b'N' => stack.push(Value::None),
            0x88 => stack.push(Value::Bool(true)),
            0x89 => stack.push(Value::Bool(false)),
            b')' => stack.push(Value::Tuple(vec![])),
            0x85..=0x87 => {
                let n = (op - 0x84) as usize;
                if stack.len() < n {
                    return Err("stack underflow".into());
                }
                let items = stack.split_off(stack.len() - n);
                stack.push(Value::Tuple(items));
            }
            b't' => {
                let items = pop_mark(&mut stack)?;
                stack.push(Value::Tuple(items));
            }
            b']' => stack.push(Value::List(vec![])),
            b'l' => {
                let items = pop_mark(&mut stack)?;
                stack.push(Value::List(items));
            }
            b'a' | b'e' => {
                let items = if op == b'a' {
                    vec![pop(&mut stack)?]
                } else {
                    pop_mark(&mut stack)?
                };
                match stack.last_mut() {
                    Some(Value::List(l)) => l.extend(items),
                    _ => return Err(format!("APPEND to a non-list at {at}")),
                }
            }
            b'}' => stack.push(Value::Dict(vec![])),
            b'd' => {
                let items = pop_mark(&mut stack)?;
                let pairs = items
                    .chunks(2)
                    .filter(|c| c.len() == 2)
                    .map(|c| (c[0].clone(), c[1].clone()))
                    .collect();
                stack.push(Value::Dict(pairs));
            }
            b's' | b'u' => {
                let items = if op == b's' {
                    let v = pop(&mut stack)?;
                    let k = pop(&mut stack)?;
                    vec![k, v]
                } else {
                    pop_mark(&mut stack)?
                };
                if items.len() % 2 != 0 {
                    return Err(format!("odd SETITEMS at {at}"));
                }
                match stack.last_mut() {
                    Some(Value::Dict(d)) => {
                        d.extend(items.chunks(2).map(|c| (c[0].clone(), c[1].clone())))
                    }
                    _ => return Err(format!("SETITEM on a non-dict at {at}")),
                }
            }
            b'R' | 0x81 => {
                let args = pop(&mut stack)?;
                let func = pop(&mut stack)?;
                stack.push(Value::Object {
                    func: Box::new(func),
                    args: Box::new(args),
                    state: None,
                });
            }
            b'b' => {
                let st = pop(&mut stack)?;
                match stack.last_mut() {
                    Some(Value::Object { state, .. }) => *state = Some(Box::new(st)),
                    _ => return Err(format!("BUILD on a non-object at {at}")),
                }
            }
            other => {
                return Err(format!(
                    "unsupported pickle opcode 0x{other:02x} at byte {at}"
                ));
            }
        }
        if stack.len() > 1_000_000 {
            return Err("pickle stack too deep".into());
        }
    }
}

/// Decodes one element from its bytes (`true` = big-endian).
type Decode = fn(&[u8], bool) -> f64;

/// A numeric array decoded from a pickled `numpy.ndarray`: shape and values (row-major).
pub fn ndarray(v: &Value) -> std::result::Result<(Vec<usize>, Vec<f64>), String> {
    let Value::Object {
        func,
        state: Some(state),
        ..
    } = v
    else {
        return Err("not a numpy array".into());
    };
    if !matches!(&**func, Value::Global(_, n) if n == "_reconstruct") {
        return Err("not a numpy array".into());
    }
    let Value::Tuple(st) = &**state else {
        return Err("array state is not a tuple".into());
    };
    let [_, Value::Tuple(shape), dtype, Value::Bool(fortran), data] = &st[..] else {
        return Err("unexpected array state layout".into());
    };
    let shape: Vec<usize> = shape
        .iter()
        .map(|d| match d {
            Value::Int(n) if *n >= 0 => Ok(*n as usize),
            _ => Err("bad array shape".to_string()),
        })
        .collect::<std::result::Result<_, _>>()?;
    let Value::Object {
        args,
        state: dstate,
        ..
    } = dtype
    else {
        return Err("array without a dtype".into());
    };
    let Value::Tuple(dargs) = &**args else {
        return Err("bad dtype".into());
    };
    let Some(Value::Str(descr)) = dargs.first() else {
        return Err("bad dtype".into());
    };
    let big = matches!(dstate.as_deref(), Some(Value::Tuple(t)) if t.get(1) == Some(&Value::Str(">".into())));
    let Value::Bytes(raw) = data else {
        return Err(format!("array of dtype {descr} holds no raw data"));
    };
    let kind = descr.trim_start_matches(['<', '>', '=', '|']);
    let (size, conv): (usize, Decode) = match kind {
        "f8" => (8, |b, be| {
            let a: [u8; 8] = b.try_into().unwrap_or([0; 8]);
            if be {
                f64::from_be_bytes(a)
            } else {
                f64::from_le_bytes(a)
            }
        }),
        "f4" => (4, |b, be| {
            let a: [u8; 4] = b.try_into().unwrap_or([0; 4]);
            f64::from(if be {
                f32::from_be_bytes(a)
            } else {
                f32::from_le_bytes(a)
            })
        }),
        "i8" => (8, |b, be| {
            let a: [u8; 8] = b.try_into().unwrap_or([0; 8]);
            (if be {
                i64::from_be_bytes(a)
            } else {
                i64::from_le_bytes(a)
            }) as f64
        }),
        "i4" => (4, |b, be| {
            let a: [u8; 4] = b.try_into().unwrap_or([0; 4]);
            f64::from(if be {
                i32::from_be_bytes(a)
            } else {
                i32::from_le_bytes(a)
            })
        }),
        other => {
            return Err(format!(
                "unsupported array dtype `{other}` (expected f8, f4, i8 or i4)"
            ));
        }
    };
    let n: usize = shape.iter().product();
    if raw.len() != n * size {
        return Err(format!(
            "array data has {} bytes, shape {shape:?} needs {}",
            raw.len(),
            n * size
        ));
    }
    let mut vals: Vec<f64> = raw.chunks(size).map(|c| conv(c, big)).collect();
    if *fortran && shape.len() == 2 {
        let (r, c) = (shape[0], shape[1]);
        vals = (0..r * c).map(|i| vals[(i % c) * r + i / c]).collect();
    }
    Ok((shape, vals))
}

impl Value {
    /// The value under `key` of a dict with string keys.
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Dict(items) => items
                .iter()
                .find(|(k, _)| matches!(k, Value::Str(s) if s == key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// A number as `f64` (ints and floats).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }

    /// A list, tuple or 1-d numeric array of numbers as `f64`s.
    pub fn as_f64_list(&self) -> Option<Vec<f64>> {
        match self {
            Value::List(v) | Value::Tuple(v) => v.iter().map(Value::as_f64).collect(),
            Value::Object { .. } => ndarray(self)
                .ok()
                .filter(|(shape, _)| shape.len() <= 1)
                .map(|(_, v)| v),
            _ => None,
        }
    }
}
