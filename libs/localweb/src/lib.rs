//! # localweb: who may use a feelforce page served on this machine
//!
//! The live view (`ff-view`) and the annotator (`feelforce annotate`) serve pages on
//! `127.0.0.1`. Binding to the loopback address keeps other machines out, not other web pages
//! open in the user's browser: any page can send a "simple" request (a GET, or a POST with a
//! `text/plain` body, `mode: "no-cors"`) to `http://127.0.0.1:<port>/` and, through DNS
//! rebinding, even read the answer. [`Access`] refuses every request that
//! - does not carry the page's random token (`?token=` in the URL the tool prints),
//! - names another host in `Host` than `127.0.0.1:<port>` or `localhost:<port>` (a rebound name
//!   arrives with the attacker's host name),
//! - comes from another origin (`Origin`, sent by browsers on cross-origin requests and on every
//!   POST),
//! - uses a method the route does not take, or posts a body that is not `application/json` (a
//!   cross-origin page cannot send that type without a preflight, which this server never
//!   answers).
#![warn(missing_docs)]

use std::io::Read;

pub use tiny_http;

/// A random token: 16 bytes of the kernel's randomness as hex.
pub fn random_token() -> String {
    let mut b = [0u8; 16];
    let read = std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut b));
    if read.is_err() {
        // no /dev/urandom: the clock's nanoseconds and the process id, still not guessable
        // from another page in the time it would have
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let mixed = t ^ ((std::process::id() as u128) << 64) ^ (b.as_ptr() as usize as u128);
        b = mixed.to_le_bytes();
    }
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Why a request was refused: an HTTP status and a sentence for the body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// 403, 405 or 415.
    pub status: u16,
    /// What was wrong and what to do.
    pub reason: &'static str,
}

/// The rules of one page: its port and token.
#[derive(Debug, Clone)]
pub struct Access {
    port: u16,
    token: String,
}

/// A header's value (case-insensitive name).
pub fn header(req: &tiny_http::Request, name: &str) -> Option<String> {
    req.headers()
        .iter()
        .find(|h| h.field.as_str().as_str().eq_ignore_ascii_case(name))
        .map(|h| h.value.as_str().to_owned())
}

/// The path of a request's URL, without the query.
pub fn path(req: &tiny_http::Request) -> &str {
    req.url().split('?').next().unwrap_or("")
}

impl Access {
    /// The rules for a page on `127.0.0.1:<port>` with this token.
    pub fn new(port: u16, token: impl Into<String>) -> Access {
        Access {
            port,
            token: token.into(),
        }
    }

    /// The token.
    pub fn token(&self) -> &str {
        &self.token
    }

    /// The URL to print: `http://127.0.0.1:<port>/?token=<token>`.
    pub fn url(&self) -> String {
        format!("http://127.0.0.1:{}/?token={}", self.port, self.token)
    }

    /// `Ok` when the request may be answered; GET and, where `post` is true, POST with an
    /// `application/json` body.
    pub fn check(&self, req: &tiny_http::Request, post: bool) -> Result<(), Refusal> {
        let method = req.method();
        let is_post = *method == tiny_http::Method::Post;
        if !(*method == tiny_http::Method::Get || (post && is_post)) {
            return Err(Refusal {
                status: 405,
                reason: if post {
                    "only GET and POST"
                } else {
                    "only GET"
                },
            });
        }
        let hosts = [
            format!("127.0.0.1:{}", self.port),
            format!("localhost:{}", self.port),
        ];
        match header(req, "host") {
            Some(h) if hosts.iter().any(|x| h.eq_ignore_ascii_case(x)) => {}
            _ => {
                return Err(Refusal {
                    status: 403,
                    reason: "wrong Host: open the page by the URL the tool prints",
                });
            }
        }
        if let Some(o) = header(req, "origin")
            && !hosts
                .iter()
                .any(|h| o.eq_ignore_ascii_case(&format!("http://{h}")))
        {
            return Err(Refusal {
                status: 403,
                reason: "requests from another origin are refused",
            });
        }
        let query = req.url().split_once('?').map_or("", |(_, q)| q);
        let given = query
            .split('&')
            .find_map(|kv| kv.strip_prefix("token="))
            .unwrap_or("");
        if !same(given.as_bytes(), self.token.as_bytes()) {
            return Err(Refusal {
                status: 403,
                reason: "missing or wrong token: use the URL the tool prints",
            });
        }
        if is_post {
            let json = header(req, "content-type").is_some_and(|c| {
                c.split(';')
                    .next()
                    .is_some_and(|t| t.trim().eq_ignore_ascii_case("application/json"))
            });
            if !json {
                return Err(Refusal {
                    status: 415,
                    reason: "a POST must send Content-Type: application/json",
                });
            }
        }
        Ok(())
    }
}

/// Byte equality that reads every byte (no early exit on the first difference).
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Answers with a body, its type, `Cache-Control: no-store` and `X-Content-Type-Options:
/// nosniff`; a client that went away is not an error.
pub fn respond(req: tiny_http::Request, status: u16, body: Vec<u8>, content_type: &str) {
    let mut resp = tiny_http::Response::from_data(body).with_status_code(status);
    for (k, v) in [
        ("Content-Type", content_type),
        ("Cache-Control", "no-store"),
        ("X-Content-Type-Options", "nosniff"),
        ("Referrer-Policy", "no-referrer"),
    ] {
        if let Ok(h) = tiny_http::Header::from_bytes(k, v) {
            resp = resp.with_header(h);
        }
    }
    let _ = req.respond(resp);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::net::TcpStream;

    fn status_of(access: &Access, server: &tiny_http::Server, raw: &str, post: bool) -> u16 {
        let port = server.server_addr().to_ip().unwrap().port();
        let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        s.write_all(raw.as_bytes()).unwrap();
        let req = server.recv().unwrap();
        let code = match access.check(&req, post) {
            Ok(()) => 200,
            Err(r) => r.status,
        };
        respond(req, code, Vec::new(), "text/plain");
        code
    }

    #[test]
    fn only_the_token_holder_on_this_host_gets_through() {
        let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
        let port = server.server_addr().to_ip().unwrap().port();
        let a = Access::new(port, "t0k");
        let host = format!("127.0.0.1:{port}");
        let r = |m: &str, p: &str, h: &str, extra: &str| {
            format!("{m} {p} HTTP/1.1\r\nHost: {h}\r\n{extra}Content-Length: 0\r\n\r\n")
        };
        let cases: Vec<(String, bool, u16)> = vec![
            (r("GET", "/?token=t0k", &host, ""), false, 200),
            (
                r("GET", "/x?a=1&token=t0k", &format!("localhost:{port}"), ""),
                false,
                200,
            ),
            (r("GET", "/", &host, ""), false, 403),
            (r("GET", "/?token=t0", &host, ""), false, 403),
            (r("GET", "/?token=t0kk", &host, ""), false, 403),
            (
                r("GET", "/?token=t0k", &format!("evil.example:{port}"), ""),
                false,
                403,
            ),
            (r("GET", "/?token=t0k", "127.0.0.1:1", ""), false, 403),
            (
                r(
                    "GET",
                    "/?token=t0k",
                    &host,
                    "Origin: http://evil.example\r\n",
                ),
                false,
                403,
            ),
            (
                r(
                    "GET",
                    "/?token=t0k",
                    &host,
                    &format!("Origin: http://{host}\r\n"),
                ),
                false,
                200,
            ),
            (r("POST", "/?token=t0k", &host, ""), false, 405),
            (r("DELETE", "/?token=t0k", &host, ""), true, 405),
            (
                r("POST", "/?token=t0k", &host, "Content-Type: text/plain\r\n"),
                true,
                415,
            ),
            (r("POST", "/?token=t0k", &host, ""), true, 415),
            (
                r(
                    "POST",
                    "/?token=t0k",
                    &host,
                    "Content-Type: application/json; charset=utf-8\r\n",
                ),
                true,
                200,
            ),
            (
                r("POST", "/", &host, "Content-Type: application/json\r\n"),
                true,
                403,
            ),
        ];
        for (raw, post, want) in cases {
            assert_eq!(status_of(&a, &server, &raw, post), want, "{raw}");
        }
    }

    #[test]
    fn tokens_are_random_and_long() {
        let (a, b) = (random_token(), random_token());
        assert_eq!(a.len(), 32);
        assert_ne!(a, b);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
    }
}
