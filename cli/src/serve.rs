//! `protograsp serve`: the browser viewer (`www/`) over HTTP on 127.0.0.1, with std::net only.
//!
//! GET and HEAD of files under the root (a directory gives its `index.html`), with MIME types
//! for the page's files (`application/wasm` included, which `WebAssembly.instantiateStreaming`
//! requires). Paths are percent-decoded and refused when they could leave the root (`..`,
//! backslashes, NUL, or a symbolic link out of it). Every response carries
//! `Cross-Origin-Opener-Policy: same-origin` and `Cross-Origin-Embedder-Policy: require-corp`,
//! which make the page cross-origin isolated: the viewer then cancels long work in its Web
//! Workers through a `SharedArrayBuffer` flag instead of restarting them. One thread per
//! connection, `Connection: close`.

use protograsp::{Error, ErrorKind};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Ipv4Addr, Shutdown, TcpListener, TcpStream};
use std::path::{Component, Path, PathBuf};
use std::time::Duration;

/// Largest request head accepted, bytes.
const MAX_HEAD: usize = 16 * 1024;

/// Serve `root` on `127.0.0.1:port` (0 picks a free port) until the process ends. The first
/// line on stdout is `serving http://127.0.0.1:PORT/`.
pub fn run(port: u16, root: &Path) -> Result<(), Error> {
    let (listener, root) = bind(port, root)?;
    let addr = listener
        .local_addr()
        .map_err(|e| Error::new(ErrorKind::Io, format!("serve: no local address: {e}")))?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "serving http://127.0.0.1:{}/", addr.port())
        .and_then(|_| out.flush())
        .map_err(|e| Error::new(ErrorKind::Io, format!("serve: stdout: {e}")))?;
    drop(out);
    serve(listener, &root)
}

/// Bind the listener and resolve the root directory (canonical path).
pub fn bind(port: u16, root: &Path) -> Result<(TcpListener, PathBuf), Error> {
    let root = root.canonicalize().map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("serve: root {}: {e}", root.display()),
        )
    })?;
    if !root.is_dir() {
        return Err(Error::new(
            ErrorKind::Io,
            format!("serve: root {} is not a directory", root.display()),
        ));
    }
    if !root.join("index.html").is_file() {
        eprintln!(
            "warning: {} has no index.html (build the page with scripts/build-web)",
            root.display()
        );
    }
    let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, port)).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("serve: cannot listen on 127.0.0.1:{port}: {e}"),
        )
    })?;
    Ok((listener, root))
}

/// Accept connections forever, one thread each.
pub fn serve(listener: TcpListener, root: &Path) -> Result<(), Error> {
    for conn in listener.incoming() {
        match conn {
            Ok(stream) => {
                let root = root.to_path_buf();
                let spawned = std::thread::Builder::new()
                    .name("serve".into())
                    .spawn(move || handle(stream, &root));
                if let Err(e) = spawned {
                    eprintln!("serve: cannot start a connection thread: {e}");
                }
            }
            Err(e) => eprintln!("serve: accept failed: {e}"),
        }
    }
    Ok(())
}

/// The MIME type of a file name by its extension.
pub fn mime(path: &Path) -> &'static str {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "html" | "htm" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" | "map" => "application/json",
        "wasm" => "application/wasm",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "ico" => "image/x-icon",
        "txt" | "md" | "pcd" | "obj" => "text/plain; charset=utf-8",
        "ts" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

fn percent_decode(s: &str) -> Option<Vec<u8>> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3)?;
            let v = u8::from_str_radix(std::str::from_utf8(hex).ok()?, 16).ok()?;
            out.push(v);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Some(out)
}

/// The file a request target names under `root`: Err(400) when malformed, Err(403) when it
/// could leave the root (`..`, backslash, NUL, a link out of the root), Err(404) when missing.
pub fn resolve(root: &Path, target: &str) -> Result<PathBuf, u16> {
    let path = target.split(['?', '#']).next().unwrap_or("");
    if !path.starts_with('/') {
        return Err(400);
    }
    let decoded = percent_decode(path)
        .and_then(|b| String::from_utf8(b).ok())
        .ok_or(400u16)?;
    if decoded.contains('\\') || decoded.contains('\0') {
        return Err(403);
    }
    let mut rel = PathBuf::new();
    for seg in decoded.split('/') {
        match seg {
            "" | "." => {}
            ".." => return Err(403),
            s => {
                let p = Path::new(s);
                if !matches!(p.components().next(), Some(Component::Normal(_)))
                    || p.components().count() != 1
                {
                    return Err(403);
                }
                rel.push(s);
            }
        }
    }
    let mut full = root.join(&rel);
    if full.is_dir() {
        full.push("index.html");
    }
    // Symbolic links must not lead out of the root.
    let canon = full.canonicalize().map_err(|_| 404u16)?;
    if !canon.starts_with(root) {
        return Err(403);
    }
    if !canon.is_file() {
        return Err(404);
    }
    Ok(canon)
}

fn status_text(code: u16) -> &'static str {
    match code {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        431 => "Request Header Fields Too Large",
        _ => "Internal Server Error",
    }
}

fn head(code: u16, mime: &str, len: u64, extra: &str) -> String {
    format!(
        "HTTP/1.1 {code} {}\r\nContent-Type: {mime}\r\nContent-Length: {len}\r\nCache-Control: no-cache\r\n\
         Cross-Origin-Opener-Policy: same-origin\r\nCross-Origin-Embedder-Policy: require-corp\r\n\
         Cross-Origin-Resource-Policy: same-origin\r\nX-Content-Type-Options: nosniff\r\n{extra}Connection: close\r\n\r\n",
        status_text(code)
    )
}

fn error(stream: &mut TcpStream, code: u16, body_too: bool) {
    let body = format!("{code} {}\n", status_text(code));
    let extra = if code == 405 {
        "Allow: GET, HEAD\r\n"
    } else {
        ""
    };
    let _ = stream
        .write_all(head(code, "text/plain; charset=utf-8", body.len() as u64, extra).as_bytes());
    if body_too {
        let _ = stream.write_all(body.as_bytes());
    }
    // Read what the client still sends (briefly) so closing does not reset the connection
    // before it has read the answer.
    let _ = stream.shutdown(Shutdown::Write);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(500)));
    let _ = std::io::copy(&mut stream.take(1 << 20), &mut std::io::sink());
}

/// Read the request head (up to the blank line): the request line, or the status to answer.
fn read_head(stream: &TcpStream) -> Result<String, u16> {
    let mut reader = BufReader::new(stream.take(MAX_HEAD as u64 + 1));
    let mut first = String::new();
    let mut total = 0;
    loop {
        let mut line = Vec::new();
        match reader.read_until(b'\n', &mut line) {
            Ok(0) => return Err(if total > MAX_HEAD { 431 } else { 400 }),
            Ok(n) => total += n,
            Err(_) => return Err(400),
        }
        if total > MAX_HEAD {
            return Err(431);
        }
        if first.is_empty() {
            first = String::from_utf8(line)
                .map_err(|_| 400u16)?
                .trim_end()
                .to_string();
            if first.is_empty() {
                return Err(400);
            }
        } else if line == b"\r\n" || line == b"\n" {
            return Ok(first);
        }
    }
}

fn handle(mut stream: TcpStream, root: &Path) {
    let _ = stream.set_read_timeout(Some(Duration::from_secs(10)));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(60)));
    let line = match read_head(&stream) {
        Ok(l) => l,
        Err(code) => return error(&mut stream, code, true),
    };
    let mut parts = line.split(' ');
    let (method, target) = match (parts.next(), parts.next(), parts.next()) {
        (Some(m), Some(t), Some(v)) if v.starts_with("HTTP/1.") => (m, t),
        _ => return error(&mut stream, 400, true),
    };
    let body = match method {
        "GET" => true,
        "HEAD" => false,
        _ => return error(&mut stream, 405, true),
    };
    let path = match resolve(root, target) {
        Ok(p) => p,
        Err(code) => return error(&mut stream, code, body),
    };
    let Ok(mut file) = std::fs::File::open(&path) else {
        return error(&mut stream, 404, body);
    };
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if stream
        .write_all(head(200, mime(&path), len, "").as_bytes())
        .is_err()
    {
        return;
    }
    if body {
        let _ = std::io::copy(&mut file, &mut stream);
    }
    let _ = stream.flush();
}
