//! HTTP/1.1 as the service speaks it: one request a connection (the response says `Connection: close`), a body
//! only with `Content-Length`, every size and wait bounded. Parsing the head is httparse's; this module bounds
//! what it is given and turns every way a request can be wrong into the status that says so.

use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

/// What one request may be.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// The request line and headers, bytes.
    pub head_bytes: usize,
    /// The body, bytes.
    pub body_bytes: usize,
    /// From the first byte read to the last: a client that sends slowly is cut off here.
    pub read_within: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self { head_bytes: 16 * 1024, body_bytes: 32 * 1024 * 1024, read_within: Duration::from_secs(10) }
    }
}

/// A connection the server reads from: a socket, or bytes in a test.
pub trait Conn: Read {
    /// Bounds the next read's wait.
    fn wait_at_most(&mut self, d: Duration) -> io::Result<()>;
}

impl Conn for std::net::TcpStream {
    fn wait_at_most(&mut self, d: Duration) -> io::Result<()> {
        self.set_read_timeout(Some(d.max(Duration::from_millis(1))))
    }
}

/// Bytes as a connection (tests and fuzzing): they arrive in pieces of `piece` bytes, then the peer closes.
#[derive(Debug, Clone)]
pub struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
    piece: usize,
}

impl<'a> Bytes<'a> {
    /// `data`, in pieces of at most `piece` bytes (at least 1).
    pub fn new(data: &'a [u8], piece: usize) -> Self {
        Self { data, at: 0, piece: piece.max(1) }
    }
}

impl Read for Bytes<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.piece.min(buf.len()).min(self.data.len() - self.at);
        buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

impl Conn for Bytes<'_> {
    fn wait_at_most(&mut self, _: Duration) -> io::Result<()> {
        Ok(())
    }
}

/// A parsed request.
#[derive(Debug, Clone, Default)]
pub struct Request {
    /// `GET`, `POST`, …
    pub method: String,
    /// The path, percent-decoded, without the query.
    pub path: String,
    /// The query's pairs, percent-decoded, in order.
    pub query: Vec<(String, String)>,
    /// Headers, names in lower case.
    pub headers: Vec<(String, String)>,
    /// The body.
    pub body: Vec<u8>,
}

impl Request {
    /// A header's value (names are case-insensitive).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }

    /// A query parameter's value.
    pub fn param(&self, key: &str) -> Option<&str> {
        self.query.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

/// A response.
#[derive(Debug, Clone)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// `Content-Type`.
    pub content_type: &'static str,
    /// Extra headers.
    pub headers: Vec<(&'static str, String)>,
    /// The body.
    pub body: Vec<u8>,
}

impl Response {
    /// A JSON body.
    pub fn json(status: u16, value: &serde_json::Value) -> Self {
        let mut body = serde_json::to_vec(value).unwrap_or_default();
        body.push(b'\n');
        Self { status, content_type: "application/json", headers: Vec::new(), body }
    }

    /// `{"error": message, "status": status}`.
    pub fn error(status: u16, message: &str) -> Self {
        Self::json(status, &serde_json::json!({"error": message, "status": status}))
    }

    /// Bytes of a given type.
    pub fn bytes(status: u16, content_type: &'static str, body: Vec<u8>) -> Self {
        Self { status, content_type, headers: Vec::new(), body }
    }

    /// This response with one more header.
    #[must_use]
    pub fn with(mut self, name: &'static str, value: String) -> Self {
        self.headers.push((name, value));
        self
    }
}

/// Why no request was read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadError {
    /// The peer closed the connection before sending anything (a health probe's connect, or the server's own wake).
    Closed,
    /// The request is wrong: answer with this status and message, then close.
    Bad(u16, String),
}

fn bad(status: u16, message: impl Into<String>) -> ReadError {
    ReadError::Bad(status, message.into())
}

/// Reads one request, within `limits`.
pub fn read_request(conn: &mut impl Conn, limits: &Limits) -> Result<Request, ReadError> {
    let started = Instant::now();
    let mut buf: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = [0u8; 8192];
    let head_end = loop {
        if let Some(i) = find_head_end(&buf) {
            break i;
        }
        if buf.len() > limits.head_bytes {
            return Err(bad(431, format!("request head longer than {} bytes", limits.head_bytes)));
        }
        let n = read_some(conn, &mut chunk, started, limits)?;
        if n == 0 {
            return Err(if buf.is_empty() { ReadError::Closed } else { bad(400, "connection closed mid-request") });
        }
        buf.extend_from_slice(&chunk[..n]);
    };
    if head_end > limits.head_bytes {
        return Err(bad(431, format!("request head longer than {} bytes", limits.head_bytes)));
    }
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut parsed = httparse::Request::new(&mut headers);
    match parsed.parse(&buf[..head_end]) {
        Ok(httparse::Status::Complete(_)) => {}
        Ok(httparse::Status::Partial) => return Err(bad(400, "incomplete request head")),
        Err(httparse::Error::TooManyHeaders) => return Err(bad(431, "more than 64 headers")),
        Err(e) => return Err(bad(400, format!("malformed request head: {e}"))),
    }
    let method = parsed.method.unwrap_or_default().to_owned();
    let target = parsed.path.unwrap_or_default();
    if parsed.version != Some(1) && parsed.version != Some(0) {
        return Err(bad(505, "only HTTP/1.0 and HTTP/1.1 are served"));
    }
    let mut out = Request { method, ..Request::default() };
    for h in parsed.headers.iter() {
        let value = std::str::from_utf8(h.value).map_err(|_| bad(400, format!("header {} is not UTF-8", h.name)))?;
        out.headers.push((h.name.to_ascii_lowercase(), value.trim().to_owned()));
    }
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    if !path.starts_with('/') {
        return Err(bad(400, format!("request target {target:?}: expected an absolute path")));
    }
    out.path = decode(path).ok_or_else(|| bad(400, format!("path {path:?}: bad percent-encoding")))?;
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let k = decode(&k.replace('+', " ")).ok_or_else(|| bad(400, format!("query {pair:?}: bad encoding")))?;
        let v = decode(&v.replace('+', " ")).ok_or_else(|| bad(400, format!("query {pair:?}: bad encoding")))?;
        out.query.push((k, v));
    }
    if out.header("transfer-encoding").is_some() {
        return Err(bad(501, "Transfer-Encoding is not supported; send the body with Content-Length"));
    }
    let length = match out.header("content-length") {
        None => 0,
        Some(v) => v.parse::<usize>().map_err(|_| bad(400, format!("Content-Length {v:?}: expected a number")))?,
    };
    if length > limits.body_bytes {
        return Err(bad(413, format!("body of {length} bytes; at most {} are taken", limits.body_bytes)));
    }
    let mut body = buf.split_off(head_end);
    if body.len() > length {
        return Err(bad(400, "more bytes than Content-Length (pipelined requests are not served)"));
    }
    body.reserve(length - body.len());
    while body.len() < length {
        let want = (length - body.len()).min(chunk.len());
        let n = read_some(conn, &mut chunk[..want], started, limits)?;
        if n == 0 {
            return Err(bad(400, format!("body ended after {} of {length} bytes", body.len())));
        }
        body.extend_from_slice(&chunk[..n]);
    }
    out.body = body;
    Ok(out)
}

fn read_some(conn: &mut impl Conn, chunk: &mut [u8], started: Instant, limits: &Limits) -> Result<usize, ReadError> {
    let left = limits.read_within.saturating_sub(started.elapsed());
    if left.is_zero() {
        return Err(bad(408, format!("request not received within {} s", limits.read_within.as_secs_f64())));
    }
    conn.wait_at_most(left).map_err(|e| bad(500, format!("socket: {e}")))?;
    match conn.read(chunk) {
        Ok(n) => Ok(n),
        Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
            Err(bad(408, format!("request not received within {} s", limits.read_within.as_secs_f64())))
        }
        Err(e) if e.kind() == io::ErrorKind::Interrupted => Ok(read_some(conn, chunk, started, limits)?),
        Err(_) => Err(ReadError::Closed),
    }
}

fn find_head_end(buf: &[u8]) -> Option<usize> {
    buf.windows(4).position(|w| w == b"\r\n\r\n").map(|i| i + 4)
}

/// Percent-decoding to UTF-8 (`None` for a bad escape or bytes that are not UTF-8).
pub fn decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The reason phrase of a status the service uses.
pub fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        201 => "Created",
        204 => "No Content",
        400 => "Bad Request",
        401 => "Unauthorized",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        409 => "Conflict",
        413 => "Content Too Large",
        415 => "Unsupported Media Type",
        422 => "Unprocessable Content",
        429 => "Too Many Requests",
        431 => "Request Header Fields Too Large",
        501 => "Not Implemented",
        503 => "Service Unavailable",
        505 => "HTTP Version Not Supported",
        _ => "Internal Server Error",
    }
}

/// Writes `r` and says the connection closes.
pub fn write_response(w: &mut impl Write, r: &Response) -> io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\nCache-Control: no-store\r\n\
         X-Content-Type-Options: nosniff\r\n",
        r.status,
        reason(r.status),
        r.content_type,
        r.body.len()
    );
    for (n, v) in &r.headers {
        head.push_str(n);
        head.push_str(": ");
        head.push_str(v);
        head.push_str("\r\n");
    }
    head.push_str("\r\n");
    w.write_all(head.as_bytes())?;
    w.write_all(&r.body)?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(bytes: &[u8], size: usize) -> Result<Request, ReadError> {
        read_request(&mut Bytes::new(bytes, size), &Limits { body_bytes: 64, ..Limits::default() })
    }

    #[test]
    fn a_request_in_any_pieces_is_the_same_request() {
        let raw = b"POST /v1/requests/r%20x?scene_id=a%2Fb&k=3 HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\n\r\nhello";
        for size in [1, 2, 7, 1000] {
            let r = read(raw, size).unwrap();
            assert_eq!((r.method.as_str(), r.path.as_str()), ("POST", "/v1/requests/r x"));
            assert_eq!(r.param("scene_id"), Some("a/b"));
            assert_eq!(r.param("k"), Some("3"));
            assert_eq!(r.header("HOST"), Some("x"));
            assert_eq!(r.body, b"hello");
        }
    }

    #[test]
    fn wrong_requests_get_the_status_that_says_why() {
        let status = |raw: &[u8]| match read(raw, 3) {
            Err(ReadError::Bad(s, _)) => s,
            other => panic!("{other:?}"),
        };
        assert_eq!(status(b"GET / HTTP/1.1\r\nContent-Length: 65\r\n\r\n"), 413);
        assert_eq!(status(b"GET / HTTP/1.1\r\nContent-Length: x\r\n\r\n"), 400);
        assert_eq!(status(b"GET / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"), 501);
        assert_eq!(status(b"GET / HTTP/1.1\r\nContent-Length: 4\r\n\r\nab"), 400);
        assert_eq!(status(b"GET /%zz HTTP/1.1\r\n\r\n"), 400);
        assert_eq!(status(b"NOT A REQUEST\r\n\r\n"), 400);
        assert_eq!(status(b"GET http://x/ HTTP/1.1\r\n\r\n"), 400);
        let long = format!("GET / HTTP/1.1\r\nX: {}\r\n\r\n", "a".repeat(20_000));
        assert_eq!(status(long.as_bytes()), 431);
        assert_eq!(read(b"", 3).unwrap_err(), ReadError::Closed);
    }

    proptest::proptest! {
        /// Whatever bytes arrive, the reader answers with a request or a status, and never panics.
        #[test]
        fn any_bytes_are_a_request_or_a_status(data in proptest::collection::vec(proptest::num::u8::ANY, 0..300)) {
            let mut with_head = b"POST /a HTTP/1.1\r\n".to_vec();
            with_head.extend_from_slice(&data);
            for bytes in [data.clone(), with_head] {
                if let Err(ReadError::Bad(s, m)) = read(&bytes, 5) {
                    proptest::prop_assert!((400..=505).contains(&s) && !m.is_empty());
                }
            }
        }
    }
}
