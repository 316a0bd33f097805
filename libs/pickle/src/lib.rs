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

/// The longest string or bytes value read.
pub const MAX_LEN: u64 = 256 << 20;
/// The most string and bytes content a pickle may make, memo copies included.
pub const MAX_BYTES: u64 = 1 << 30;
/// The deepest nesting of containers (a deeper pickle is refused: dropping a million nested
/// tuples would overflow the stack).
pub const MAX_DEPTH: u32 = 512;
/// The most values a pickle may make, memo copies included (repeated GETs of one big list
/// would otherwise grow without bound).
pub const MAX_VALUES: u64 = 4_000_000;
/// The most memo entries.
pub const MAX_MEMO: usize = 1 << 20;

/// The number of values in `v` (itself and everything in it) and their string and bytes
/// content: what a copy of it costs.
fn cost(v: &Value) -> (u64, u64) {
    let (mut n, mut bytes) = (0u64, 0u64);
    let mut todo = vec![v];
    while let Some(v) = todo.pop() {
        n += 1;
        match v {
            Value::Str(s) => bytes += s.len() as u64,
            Value::Bytes(b) => bytes += b.len() as u64,
            Value::Tuple(items) | Value::List(items) => todo.extend(items.iter()),
            Value::Dict(pairs) => {
                for (k, x) in pairs {
                    todo.push(k);
                    todo.push(x);
                }
            }
            Value::Object { func, args, state } => {
                todo.push(func);
                todo.push(args);
                if let Some(s) = state {
                    todo.push(s);
                }
            }
            _ => {}
        }
    }
    (n, bytes)
}

/// A value on the stack with its nesting depth (0: not a container).
type Item = (Value, u32);

struct Machine {
    stack: Vec<Item>,
    memo: std::collections::HashMap<usize, Item>,
    made: u64,
    made_bytes: u64,
}

impl Machine {
    fn pop(&mut self) -> std::result::Result<Item, String> {
        self.stack
            .pop()
            .ok_or_else(|| "stack underflow".to_string())
    }
    fn pop_mark(&mut self) -> std::result::Result<Vec<Item>, String> {
        let m = self
            .stack
            .iter()
            .rposition(|(v, _)| *v == Value::Mark)
            .ok_or("no MARK on the stack")?;
        let items = self.stack.split_off(m + 1);
        self.stack.pop();
        Ok(items)
    }
    /// Counts `n` new values against [`MAX_VALUES`].
    fn spend(&mut self, n: u64, at: usize) -> std::result::Result<(), String> {
        self.spend_cost((n, 0), at)
    }
    /// Counts new values and content bytes against [`MAX_VALUES`] and [`MAX_BYTES`].
    fn spend_cost(&mut self, (n, bytes): (u64, u64), at: usize) -> std::result::Result<(), String> {
        self.made = self.made.saturating_add(n);
        self.made_bytes = self.made_bytes.saturating_add(bytes);
        if self.made > MAX_VALUES || self.made_bytes > MAX_BYTES {
            return Err(format!(
                "the pickle makes more than {MAX_VALUES} values or {MAX_BYTES} bytes of strings (at byte {at}): refused"
            ));
        }
        Ok(())
    }
    /// Pushes a container of `items` built by `make`, one level deeper than the deepest.
    fn push_container(
        &mut self,
        items: Vec<Item>,
        at: usize,
        make: fn(Vec<Value>) -> Value,
    ) -> std::result::Result<(), String> {
        let depth = items.iter().map(|(_, d)| *d).max().unwrap_or(0) + 1;
        check_depth(depth, at)?;
        self.spend(1, at)?;
        self.stack
            .push((make(items.into_iter().map(|(v, _)| v).collect()), depth));
        Ok(())
    }
}

fn check_depth(depth: u32, at: usize) -> std::result::Result<(), String> {
    if depth > MAX_DEPTH {
        Err(format!(
            "containers nested deeper than {MAX_DEPTH} at byte {at}: refused"
        ))
    } else {
        Ok(())
    }
}

/// Decode one pickle (protocols 0-5); errors name the opcode and its offset. Bounded: strings
/// and bytes up to [`MAX_LEN`], nesting up to [`MAX_DEPTH`], [`MAX_VALUES`] values made (memo
/// copies included), [`MAX_MEMO`] memo entries; a crafted file is an error, never an abort.
pub fn unpickle(buf: &[u8]) -> std::result::Result<Value, String> {
    let mut r = Reader { buf, pos: 0 };
    let mut m = Machine {
        stack: Vec::new(),
        memo: std::collections::HashMap::new(),
        made: 0,
        made_bytes: 0,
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
            b'.' => {
                let (v, _) = m.pop()?;
                return Ok(v);
            }
            b'(' => m.stack.push((Value::Mark, 0)),
            0x8c => {
                let n = r.u8()? as usize;
                let s = String::from_utf8_lossy(r.take(n)?).into_owned();
                m.spend_cost((1, n as u64), at)?;
                m.stack.push((Value::Str(s), 0));
            }
            b'X' | 0x8d => {
                let n = r.uint(if op == b'X' { 4 } else { 8 })?;
                if n > MAX_LEN {
                    return Err(format!("string of {n} bytes at {at}"));
                }
                let s = String::from_utf8_lossy(r.take(n as usize)?).into_owned();
                m.spend_cost((1, n), at)?;
                m.stack.push((Value::Str(s), 0));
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
                let b = r.take(n as usize)?.to_vec();
                m.spend_cost((1, n), at)?;
                m.stack.push((Value::Bytes(b), 0));
            }
            0x94 | b'q' | b'r' => {
                let i = match op {
                    0x94 => m.memo.len(),
                    b'q' => r.uint(1)? as usize,
                    _ => r.uint(4)? as usize,
                };
                let top = m.stack.last().ok_or("PUT on an empty stack")?;
                if m.memo.len() >= MAX_MEMO && !m.memo.contains_key(&i) {
                    return Err(format!(
                        "more than {MAX_MEMO} memo entries at byte {at}: refused"
                    ));
                }
                // counted before the copy is made
                let c = cost(&top.0);
                m.spend_cost(c, at)?;
                let v = m.stack.last().cloned().ok_or("PUT on an empty stack")?;
                m.memo.insert(i, v);
            }
            b'h' | b'j' => {
                let i = r.uint(if op == b'h' { 1 } else { 4 })? as usize;
                let c = cost(&m.memo.get(&i).ok_or(format!("memo {i} unset at {at}"))?.0);
                // counted before the copy is made
                m.spend_cost(c, at)?;
                let v = m
                    .memo
                    .get(&i)
                    .cloned()
                    .ok_or(format!("memo {i} unset at {at}"))?;
                m.stack.push(v);
            }
            0x93 => {
                let (name, _) = m.pop()?;
                let (module, _) = m.pop()?;
                match (module, name) {
                    (Value::Str(a), Value::Str(b)) => m.stack.push((Value::Global(a, b), 0)),
                    _ => return Err(format!("STACK_GLOBAL with non-string names at {at}")),
                }
            }
            b'c' => {
                let a = r.line()?;
                let b = r.line()?;
                m.spend(1, at)?;
                m.stack.push((Value::Global(a, b), 0));
            }
            b'K' => m.stack.push((Value::Int(r.uint(1)? as i64), 0)),
            b'M' => m.stack.push((Value::Int(r.uint(2)? as i64), 0)),
            b'J' => m
                .stack
                .push((Value::Int(i64::from(r.uint(4)? as u32 as i32)), 0)),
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
                m.stack.push((Value::Int(v), 0));
            }
            b'G' => {
                let b = r.take(8)?;
                m.stack.push((
                    Value::Float(f64::from_be_bytes(b.try_into().map_err(|_| "float")?)),
                    0,
                ));
            }
            b'N' => m.stack.push((Value::None, 0)),
            0x88 => m.stack.push((Value::Bool(true), 0)),
            0x89 => m.stack.push((Value::Bool(false), 0)),
            b')' => m.push_container(Vec::new(), at, Value::Tuple)?,
            0x85..=0x87 => {
                let n = (op - 0x84) as usize;
                if m.stack.len() < n {
                    return Err("stack underflow".into());
                }
                let items = m.stack.split_off(m.stack.len() - n);
                m.push_container(items, at, Value::Tuple)?;
            }
            b't' => {
                let items = m.pop_mark()?;
                m.push_container(items, at, Value::Tuple)?;
            }
            b']' => m.push_container(Vec::new(), at, Value::List)?,
            b'l' => {
                let items = m.pop_mark()?;
                m.push_container(items, at, Value::List)?;
            }
            b'a' | b'e' => {
                let items = if op == b'a' {
                    vec![m.pop()?]
                } else {
                    m.pop_mark()?
                };
                let deepest = items.iter().map(|(_, d)| *d).max().unwrap_or(0);
                match m.stack.last_mut() {
                    Some((Value::List(l), d)) => {
                        *d = (*d).max(deepest + 1);
                        check_depth(*d, at)?;
                        l.extend(items.into_iter().map(|(v, _)| v));
                    }
                    _ => return Err(format!("APPEND to a non-list at {at}")),
                }
            }
            b'}' => m.push_container(Vec::new(), at, |_| Value::Dict(Vec::new()))?,
            b'd' | b's' | b'u' => {
                let items = match op {
                    b's' => {
                        let v = m.pop()?;
                        let k = m.pop()?;
                        vec![k, v]
                    }
                    _ => m.pop_mark()?,
                };
                if items.len() % 2 != 0 {
                    return Err(format!("odd number of dict items at {at}"));
                }
                let deepest = items.iter().map(|(_, d)| *d).max().unwrap_or(0);
                let mut pairs = Vec::with_capacity(items.len() / 2);
                let mut it = items.into_iter().map(|(v, _)| v);
                while let (Some(k), Some(v)) = (it.next(), it.next()) {
                    pairs.push((k, v));
                }
                if op == b'd' {
                    check_depth(deepest + 1, at)?;
                    m.spend(1, at)?;
                    m.stack.push((Value::Dict(pairs), deepest + 1));
                } else {
                    match m.stack.last_mut() {
                        Some((Value::Dict(dict), d)) => {
                            *d = (*d).max(deepest + 1);
                            check_depth(*d, at)?;
                            dict.extend(pairs);
                        }
                        _ => return Err(format!("SETITEM on a non-dict at {at}")),
                    }
                }
            }
            b'R' | 0x81 => {
                let (args, da) = m.pop()?;
                let (func, df) = m.pop()?;
                let depth = da.max(df) + 1;
                check_depth(depth, at)?;
                m.spend(1, at)?;
                m.stack.push((
                    Value::Object {
                        func: Box::new(func),
                        args: Box::new(args),
                        state: None,
                    },
                    depth,
                ));
            }
            b'b' => {
                let (st, ds) = m.pop()?;
                match m.stack.last_mut() {
                    Some((Value::Object { state, .. }, d)) => {
                        *d = (*d).max(ds + 1);
                        check_depth(*d, at)?;
                        *state = Some(Box::new(st));
                    }
                    _ => return Err(format!("BUILD on a non-object at {at}")),
                }
            }
            other => {
                return Err(format!(
                    "unsupported pickle opcode 0x{other:02x} at byte {at}"
                ));
            }
        }
        if m.stack.len() > 1_000_000 {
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
    // checked: a crafted shape must not wrap its element count around
    let n = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .and_then(|n| n.checked_mul(size).map(|b| (n, b)));
    let Some((_, bytes)) = n else {
        return Err(format!("array shape {shape:?} is too large"));
    };
    if raw.len() != bytes {
        return Err(format!(
            "array data has {} bytes, shape {shape:?} needs {bytes}",
            raw.len()
        ));
    }
    if *fortran && shape.len() > 2 {
        return Err(format!(
            "a Fortran-order array of shape {shape:?}: only 1-d and 2-d ones are read"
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

#[cfg(test)]
mod tests;
